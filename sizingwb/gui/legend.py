"""An on-screen colour legend for sizing-function overlays (Coin3D, pivy).

The legend is drawn in screen space: its own ``SoOrthographicCamera``
(``viewportMapping = LEAVE_ALONE``, so x and y in [-1, 1] span the whole
viewport whatever its aspect) and an ``SoAnnotation`` (drawn last, over the
model).  It shows a vertical colour bar on the left edge of the view, coloured
on the same log scale as the overlay, with tick marks and ``SoText2`` labels
at the iso-levels, and a title with the units, e.g. "Size [mm]".

Where FreeCAD's ``SoSkipBoundingGroup`` node is registered (a running GUI),
the legend sits in one set to exclude its bounding box, so "fit all" ignores
it.

Layout constants are in normalised viewport coordinates (x, y in [-1, 1]);
:data:`BAR_BOX` is exported so tests can find the bar's pixels.
"""

import numpy as np
from pivy import coin

from .colors import LogScale, colormap, format_size
from .nodes import add_colors, base_color, coordinates, light_model, line_set, unpickable

__all__ = ["LEGEND_NAME", "BAR_BOX", "build_legend", "attach_legend", "detach_legend",
           "bar_pixel_box"]

LEGEND_NAME = "SizingLegend"
#: The colour bar: (x0, x1, y0, y1) in normalised viewport coordinates.
BAR_BOX = (-0.965, -0.915, -0.70, 0.62)
_TICK = 0.018
_LABEL_DX = 0.03
_TITLE_Y = 0.72
_PANEL = (-0.985, -0.70, -0.78, 0.80)


def bar_pixel_box(width, height):
    """The colour bar's pixel box (col0, col1, row0, row1) in an image of
    `width` x `height` pixels (row 0 at the top)."""
    x0, x1, y0, y1 = BAR_BOX
    c0 = int(round((x0 + 1) / 2 * width))
    c1 = int(round((x1 + 1) / 2 * width))
    r0 = int(round((1 - y1) / 2 * height))
    r1 = int(round((1 - y0) / 2 * height))
    return c0, c1, r0, r1


def _as_scale(colors):
    if hasattr(colors, "t") and hasattr(colors, "dmin") and hasattr(colors, "dmax"):
        return colors  # a LogScale, a LinearScale
    try:
        lo, hi = colors
    except (TypeError, ValueError):
        raise TypeError("colors must be a LogScale or a (dmin, dmax) pair, got %r" % (colors,))
    return LogScale(lo, hi)


def _text(x, y, string, color=(0.0, 0.0, 0.0)):
    sep = coin.SoSeparator()
    sep.addChild(base_color(color))
    tr = coin.SoTranslation()
    tr.translation = (float(x), float(y), 0.0)
    sep.addChild(tr)
    txt = coin.SoText2()
    txt.string = string
    txt.justification = coin.SoText2.LEFT
    sep.addChild(txt)
    return sep


def _skip_bounding_group():
    """FreeCAD's SoSkipBoundingGroup set to exclude its bbox, or None."""
    try:
        t = coin.SoType.fromName(coin.SbName("SoSkipBoundingGroup"))
        if t.isBad():
            return None
        node = coin.cast(t.createInstance(), "SoGroup")
        node.set("mode EXCLUDE_BBOX")
        return node
    except Exception:
        return None


def build_legend(scale, levels, title="Size", units="mm", table=None, steps=64,
                 font_size=14.0):
    """A screen-space legend node (named :data:`LEGEND_NAME`).

    scale : LogScale or (dmin, dmax), the overlay's colour range (world);
            or a LinearScale (quality measures).
    table : the colour table (default viridis).
    levels : sizes labelled on the bar (those outside the range are dropped;
             none left: the two ends are labelled).
    title, units : the heading, drawn as "title [units]".
    """
    scale = _as_scale(scale)
    x0, x1, y0, y1 = BAR_BOX
    root = coin.SoSeparator()
    root.setName(LEGEND_NAME)
    cam = coin.SoOrthographicCamera()
    cam.viewportMapping = coin.SoCamera.LEAVE_ALONE
    cam.position = (0.0, 0.0, 5.0)
    cam.height = 2.0
    cam.nearDistance = 1.0
    cam.farDistance = 10.0
    root.addChild(cam)
    root.addChild(unpickable())
    root.addChild(light_model())
    ann = coin.SoAnnotation()
    root.addChild(ann)

    # A light, slightly transparent panel keeps labels readable on any background.
    panel = coin.SoSeparator()
    pm = coin.SoMaterial()
    pm.diffuseColor = (1.0, 1.0, 1.0)
    pm.transparency = 0.25
    panel.addChild(pm)
    px0, px1, py0, py1 = _PANEL
    panel.addChild(coordinates([[px0, py0, -0.5], [px1, py0, -0.5], [px1, py1, -0.5],
                                [px0, py1, -0.5]]))
    pf = coin.SoFaceSet()
    pf.numVertices = 4
    panel.addChild(pf)
    ann.addChild(panel)

    # The bar: `steps` quads, colours per vertex at their log position.
    bar = coin.SoSeparator()
    bar.setName(LEGEND_NAME + "_Bar")
    t = np.linspace(0.0, 1.0, steps + 1)
    y = y0 + t * (y1 - y0)
    pts = np.zeros((2 * (steps + 1), 3), dtype=np.float32)
    pts[0::2, 0], pts[1::2, 0] = x0, x1
    pts[0::2, 1] = pts[1::2, 1] = y
    cols = np.repeat(colormap(t, table), 2, axis=0)
    add_colors(bar, cols, coin.SoMaterialBinding.PER_VERTEX_INDEXED)
    bar.addChild(coordinates(pts))
    quads = []
    for k in range(steps):
        a = 2 * k
        quads += [a, a + 1, a + 3, a + 2, -1]
    fs = coin.SoIndexedFaceSet()
    fs.coordIndex.setValues(0, len(quads), quads)
    bar.addChild(fs)
    ann.addChild(bar)

    # Frame, ticks and labels.
    lv = [float(v) for v in levels if scale.dmin * (1 - 1e-9) <= float(v) <= scale.dmax * (1 + 1e-9)]
    if not lv:
        lv = [scale.dmin, scale.dmax]
    ty = y0 + scale.t(np.array(lv)) * (y1 - y0)
    lines = coin.SoSeparator()
    lines.addChild(base_color((0.0, 0.0, 0.0)))
    ld = coin.SoDrawStyle()
    ld.lineWidth = 1.0
    lines.addChild(ld)
    seg = [[x0, y0, 0.1], [x1, y0, 0.1], [x1, y1, 0.1], [x0, y1, 0.1], [x0, y0, 0.1]]
    counts = [5]
    for yy in ty:
        seg += [[x0, yy, 0.1], [x1 + _TICK, yy, 0.1]]
        counts.append(2)
    lines.addChild(coordinates(seg))
    lines.addChild(line_set(counts))
    ann.addChild(lines)

    labels = coin.SoSeparator()
    labels.setName(LEGEND_NAME + "_Labels")
    font = coin.SoFont()
    font.name = "sans"
    font.size = float(font_size)
    labels.addChild(font)
    # SoText2 puts its baseline at the point: centre the digits on the tick.
    for v, yy in zip(lv, ty):
        labels.addChild(_text(x1 + _LABEL_DX, yy - 0.015, format_size(v)))
    heading = "%s [%s]" % (title, units) if units else str(title)
    labels.addChild(_text(x0, _TITLE_Y, heading))
    ann.addChild(labels)

    holder = _skip_bounding_group()
    if holder is None:
        return root
    holder.setName(LEGEND_NAME)
    root.setName(LEGEND_NAME + "_Content")
    holder.addChild(root)
    return holder


def attach_legend(view, levels, colors, title="Size", units="mm", **kwargs):
    """Put a legend (see :func:`build_legend`; `colors` is the overlay's
    LogScale or a (dmin, dmax) pair) into `view`'s scene graph, replacing an
    earlier one.  Returns the node added."""
    detach_legend(view)
    node = build_legend(colors, levels, title=title, units=units, **kwargs)
    view.getSceneGraph().addChild(node)
    return node


def detach_legend(view):
    """Remove every legend from `view`'s scene graph; True if one was there."""
    sg = view.getSceneGraph()
    found = False
    for k in range(sg.getNumChildren() - 1, -1, -1):
        child = sg.getChild(k)
        if child.getName().getString() == LEGEND_NAME:
            sg.removeChild(k)
            found = True
    return found
