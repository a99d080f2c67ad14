"""The sizing-function overlay: Coin builders (headless, pivy) and the real
FreeCAD GUI under Xvfb (screenshots checked pixel by pixel).

Screenshots are kept in ``out/screenshots/`` (gitignored) as artifacts:
``overlay_before.png`` (the model alone), ``overlay_contours.png`` (contours,
iso-lines, legend), ``overlay_modes.png`` (background mesh and sizing
vertices), ``overlay_lit.png`` (shaded contours) and ``overlay_layer.png``
(a boundary layer on one edge, sizes 1:250, with the sizing vertices).
"""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)
import _screenshot  # noqa: E402

HAVE_FREECAD = importlib.util.find_spec("FreeCAD") is not None
HAVE_PIVY = importlib.util.find_spec("pivy") is not None


# --- headless: the builders ---------------------------------------------------

needs_coin = pytest.mark.skipif(not (HAVE_FREECAD and HAVE_PIVY),
                                reason="needs FreeCAD (Part) and pivy")


def _grid(n=12):
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    pts = np.column_stack([x.ravel(), y.ravel(), np.zeros(n * n)])
    tri = []
    for j in range(n - 1):
        for i in range(n - 1):
            a = j * n + i
            tri += [[a, a + 1, a + n + 1], [a, a + n + 1, a + n]]
    return pts, np.array(tri)


@needs_coin
def test_iso_segments_lie_on_the_level_sets_of_a_log_linear_field():
    from sizingwb.gui.overlay import iso_segments
    pts, tri = _grid()
    a = np.array([1.3, -0.7, 0.0])
    values = 2.0 * np.exp(pts @ a)                   # log(values) is linear
    levels = [1.5, 2.0, 3.0]
    seg, k = iso_segments(pts, values, tri, levels)
    assert len(seg) > 0
    ends = seg.reshape(-1, 3)
    lev = np.repeat(np.log(np.array(levels)[k]), 2)
    # linear interpolation of a linear function is exact
    assert np.allclose(np.log(2.0) + ends @ a, lev, atol=1e-9)
    # oracle: one segment per triangle whose value range straddles the level
    lv = np.log(values)[tri]
    for j, L in enumerate(np.log(levels)):
        expect = np.sum((lv.min(axis=1) < L) & (lv.max(axis=1) > L))
        assert np.sum(k == j) == expect


@needs_coin
def test_iso_polylines_join_segments_into_one_closed_curve():
    from sizingwb.gui.overlay import iso_polylines, iso_segments
    pts, tri = _grid(25)
    r2 = (pts[:, 0] - 0.5) ** 2 + (pts[:, 1] - 0.45) ** 2
    values = np.exp(r2)
    level = math.exp(0.3 ** 2)                     # a circle of radius 0.3, inside
    seg, _ = iso_segments(pts, values, tri, [level])
    polys = iso_polylines(pts, values, tri, [level])
    assert len(polys) == 1
    line, k = polys[0]
    assert k == 0
    assert np.allclose(line[0], line[-1])          # closed
    assert len(line) - 1 == len(seg)               # every segment used once
    steps = np.linalg.norm(np.diff(line, axis=0), axis=1)
    assert steps.max() < 2 * math.sqrt(2) / 24      # consecutive points are neighbors
    # two levels crossing the grid's boundary: open polylines, one per level
    polys = iso_polylines(pts, np.exp(pts[:, 0]), tri, [math.exp(0.3), math.exp(0.7)])
    assert sorted(k for _, k in polys) == [0, 1]
    for line, _ in polys:
        assert abs(line[0, 1] - line[-1, 1]) > 0.99  # runs from y = 0 to y = 1


@needs_coin
def test_iso_segments_rejects_bad_input():
    from sizingwb.gui.overlay import iso_segments
    pts, tri = _grid(3)
    with pytest.raises(ValueError):
        iso_segments(pts, np.ones(len(pts)), tri, [0.0])
    with pytest.raises(ValueError):
        iso_segments(pts, np.ones(len(pts) - 1), tri, [1.0])


def _texts(node):
    from pivy import coin
    sa = coin.SoSearchAction()
    sa.setType(coin.SoText2.getClassTypeId())
    sa.setInterest(coin.SoSearchAction.ALL)
    sa.setSearchingAll(True)
    sa.apply(node)
    paths = sa.getPaths()
    out = []
    for i in range(paths.getLength()):
        t = coin.cast(paths[i].getTail(), "SoText2")
        out.append(t.string.getValues()[0])
    return out


@pytest.fixture(scope="module")
def plate_sizings():
    if not (HAVE_FREECAD and HAVE_PIVY):
        pytest.skip("needs FreeCAD (Part) and pivy")
    importlib.import_module("FreeCAD")  # before Part
    from sizingwb.cad import shapes
    shape = shapes.plate_with_holes()
    # a graded stand-in: sizes shrink towards x = 0, a 1:20 range
    return shape, _screenshot.standin_face_sizings(
        shape, 1.0, graded=lambda p: 0.05 + 0.95 * p[0] / 20.0)


@needs_coin
def test_build_overlay_nodes_modes_and_colours(plate_sizings):
    from pivy import coin
    from sizingwb.gui import overlay
    from sizingwb.gui.colors import VIRIDIS, LogScale
    shape, sizings = plate_sizings
    root, info = overlay.build_overlay(sizings, modes=("Contours",))
    assert info["faces"] == info["faces_drawn"] == len(shape.Faces)
    assert info["skipped"] == []
    assert info["iso_segments"] > 0 and info["background_segments"] > 0
    assert info["sizing_vertices"] == sum(len(s.sources) - 4 for s in sizings)
    for name in (overlay.ROOT_NAME, overlay.SURFACE_NAME, overlay.ISOLINES_NAME,
                 *overlay.SWITCH_NAMES.values()):
        assert overlay.find_node(root, name) is not None, name
    assert overlay.visible_modes(root) == ("Contours",)
    overlay.set_modes(root, ("Background mesh", "Sizing vertices"))
    assert overlay.visible_modes(root) == ("Background mesh", "Sizing vertices")
    with pytest.raises(ValueError):
        overlay.set_modes(root, ("Nope",))

    # One colour per node, all on the colour map, spanning all of it.
    surf = overlay.find_node(root, overlay.SURFACE_NAME)
    n_idx = surf.coordIndex.getNum()
    assert n_idx == 4 * info["triangles"]
    sa = coin.SoSearchAction()
    sa.setNode(surf)
    sa.setSearchingAll(True)
    sa.apply(root)
    sep = coin.cast(sa.getPath().getNodeFromTail(1), "SoSeparator")
    mat = [coin.cast(sep.getChild(i), "SoMaterial") for i in range(sep.getNumChildren())
           if sep.getChild(i).isOfType(coin.SoMaterial.getClassTypeId())][0]
    cols = np.array([tuple(c.getValue()) for c in mat.diffuseColor.getValues()])
    assert len(cols) == info["nodes"]
    scale = info["scale"]
    assert isinstance(scale, LogScale)
    assert scale.dmax / scale.dmin > 5.0             # the graded field is drawn
    # the whole colour map is used (ends of the range are reached)
    close, t = _screenshot.colormap_match(np.round(cols * 255).reshape(1, -1, 3), VIRIDIS,
                                          tol=0.02)
    assert close.all()
    assert t.min() < 0.05 and t.max() > 0.95


@needs_coin
def test_legend_labels_levels_and_units():
    from sizingwb.gui import legend
    from sizingwb.gui.colors import LogScale, format_size
    scale = LogScale(0.05, 20.0)
    node = legend.build_legend(scale, [0.1, 1.0, 10.0, 50.0], title="Size", units="mm")
    texts = _texts(node)
    assert "Size [mm]" in texts
    for v in (0.1, 1.0, 10.0):
        assert format_size(v) in texts
    assert format_size(50.0) not in texts           # outside the range: dropped


@needs_coin
def test_overlay_draws_every_face_of_as1(shared_models_dir):
    """The overlay of as1-oc-214 (160 faces) from the real macro API draws
    every face, with contours on it (its timing: bench/display_overlay.py)."""
    path = shared_models_dir / "as1-oc-214.stp"
    if not path.exists():
        pytest.skip("%s is absent" % path)
    importlib.import_module("FreeCAD")  # before Part
    import Part
    import sizingwb
    from sizingwb.gui.overlay import build_overlay
    shape = Part.read(str(path))
    field = sizingwb.SizingField(shape, global_size=8.0).build()
    assert field.failed == []
    root, info = build_overlay(list(field), modes=("Contours",))
    assert info["faces_drawn"] == info["faces"] == len(shape.Faces)
    assert info["skipped"] == []
    assert info["triangles"] >= len(shape.Faces) and info["nodes"] > 0
    assert info["sizes_at_calls"] >= len(shape.Faces)


# --- the real GUI ---------------------------------------------------------------

BODY = r'''
import os, sys
import FreeCAD, FreeCADGui as Gui
import Part
from pivy import coin

MODEL, OUTDIR = @MODEL@, @OUTDIR@
doc = FreeCAD.newDocument("OverlayTest")
obj = doc.addObject("Part::Feature", "Model")
obj.Shape = Part.read(MODEL)
doc.recompute()
Gui.updateGui()
view = Gui.ActiveDocument.ActiveView
view.viewIsometric()
Gui.SendMsgToActiveView("ViewFit")
Gui.updateGui()

def bbox(node):
    vp = view.getViewer().getSoRenderManager().getViewportRegion()
    a = coin.SoGetBoundingBoxAction(vp)
    a.apply(node)
    b = a.getBoundingBox()
    return [list(b.getMin().getValue()), list(b.getMax().getValue())]

sg = view.getSceneGraph()
result["bbox_before"] = bbox(sg)
view.saveImage(os.path.join(OUTDIR, "overlay_before.png"), 800, 600, "White")

import sizingwb
from sizingwb.gui import overlay, legend
# the real macro API, no stand-in: the test checks the classes it drew
field = sizingwb.SizingField(obj.Shape, global_size=25.0, max_spanning_angle=30.0)
field.build()
sizings = list(field)
result["field"] = "%s.%s" % (type(field).__module__, type(field).__name__)
result["sizings"] = sorted({"%s.%s" % (type(s).__module__, type(s).__name__) for s in sizings})
result["curvature_faces"] = sum(1 for s in sizings if s.curvature_report is not None)

info = overlay.show_overlay(view, sizings, modes=("Contours",), title="Size", units="mm")
Gui.updateGui()
result["bbox_after"] = bbox(sg)
result["found"] = {n: overlay.find_node(sg, n) is not None
                   for n in (overlay.ROOT_NAME, overlay.SURFACE_NAME, overlay.ISOLINES_NAME,
                             legend.LEGEND_NAME, *overlay.SWITCH_NAMES.values())}
result["legend_type"] = info["legend"].getTypeId().getName().getString()
result["info"] = {k: v for k, v in info.items() if k not in ("root", "legend", "scale")}
result["legend_texts"] = []
sa = coin.SoSearchAction()
sa.setType(coin.SoText2.getClassTypeId())
sa.setInterest(coin.SoSearchAction.ALL)
sa.setSearchingAll(True)
sa.apply(sg)
for i in range(sa.getPaths().getLength()):
    t = coin.cast(sa.getPaths()[i].getTail(), "SoText2")
    result["legend_texts"].append(t.string.getValues()[0])
view.saveImage(os.path.join(OUTDIR, "overlay_contours.png"), 800, 600, "White")

overlay.set_modes(info["root"], ("Background mesh", "Sizing vertices"))
result["modes"] = list(overlay.visible_modes(info["root"]))
view.saveImage(os.path.join(OUTDIR, "overlay_modes.png"), 800, 600, "White")

info2 = overlay.show_overlay(view, sizings, modes=("Contours",), lit=True)
result["roots_after_replace"] = sum(
    1 for k in range(sg.getNumChildren())
    if sg.getChild(k).getName().getString() in (overlay.ROOT_NAME, legend.LEGEND_NAME))
view.saveImage(os.path.join(OUTDIR, "overlay_lit.png"), 800, 600, "White")
result["removed"] = overlay.remove_overlay(view)
result["found_after_remove"] = overlay.find_node(sg, overlay.ROOT_NAME) is not None

# A boundary layer on a circular edge of the large cylinder: sizes 1:250.
cyl = max((f for f in obj.Shape.Faces if type(f.Surface).__name__ == "Cylinder"),
          key=lambda f: f.Area)
edge = [e for e in cyl.Edges if type(e.Curve).__name__ == "Circle"][0]
field = sizingwb.SizingField(obj.Shape, global_size=25.0, max_spanning_angle=30.0)
field.add_boundary_layer([edge], first_size=0.1, layers=6, growth=1.6)
field.build()
info3 = overlay.show_overlay(view, list(field), modes=("Contours", "Sizing vertices"))
result["layer_range"] = [info3["dmin"], info3["dmax"]]
result["layer_sources"] = info3.get("sources", {})
view.saveImage(os.path.join(OUTDIR, "overlay_layer.png"), 800, 600, "White")
'''

@pytest.mark.gui
@_gui.NEEDS_GUI
def test_overlay_in_the_gui(run_freecad, fc_user_home, repo_root, shared_models_dir):
    from sizingwb.gui.colors import VIRIDIS  # numpy only
    model = _gui.sample_model(shared_models_dir)
    outdir = _gui.screenshot_dir(repo_root, *("overlay_%s.png" % name for name in
                                              ("before", "contours", "modes", "lit", "layer")))
    body = _gui.fill(BODY, MODEL=str(model), OUTDIR=str(outdir))
    run = run_freecad(body, home=fc_user_home, gui=True, timeout=240)
    run.assert_clean()
    r = run.result
    print("\nfield:", r["field"], "| legend node:", r["legend_type"], "| overlay:",
          {k: r["info"][k] for k in ("faces", "faces_drawn", "nodes", "triangles",
                                     "iso_segments", "levels", "time_total_s")})
    # drawn from the real macro API (no stand-in field)
    assert r["field"] == "sizingwb.api.SizingField", r["field"]
    assert r["sizings"] == ["sizingwb.api.FaceSizing"], r["sizings"]
    assert r["curvature_faces"] > 0
    assert all(r["found"].values()), r["found"]
    assert r["info"]["faces_drawn"] == r["info"]["faces"] > 0
    assert r["modes"] == ["Background mesh", "Sizing vertices"]
    assert r["roots_after_replace"] == 2          # one overlay, one legend
    assert r["removed"] == 2 and not r["found_after_remove"]
    assert "Size [mm]" in r["legend_texts"]
    # The legend does not change what "fit all" sees.
    before, after = np.array(r["bbox_before"]), np.array(r["bbox_after"])
    diag = np.linalg.norm(before[1] - before[0])
    assert np.abs(after - before).max() < 0.01 * diag, (before, after)

    img0 = _screenshot.read_png(outdir / "overlay_before.png")
    img = _screenshot.read_png(outdir / "overlay_contours.png")
    h, w = img.shape[:2]
    assert (h, w) == (600, 800)
    c0, c1, r0, r1 = __import__("sizingwb.gui.legend", fromlist=["x"]).bar_pixel_box(w, h)

    # Overlay colours: many colour-map pixels outside the legend, none before.
    outside = np.ones((h, w), dtype=bool)
    outside[:, :c1 + 120] = False
    close0, _ = _screenshot.colormap_match(img0, VIRIDIS)
    close, t = _screenshot.colormap_match(img, VIRIDIS)
    model_px = outside & ~np.all(img0 > 245, axis=2)   # where the model was drawn
    frac = close[model_px].mean()
    print("colour-map pixels on the model: %.1f %% (before: %.1f %%)"
          % (100 * frac, 100 * close0[model_px].mean()))
    assert close0[model_px].mean() < 0.02
    assert frac > 0.5
    spread = t[model_px & close]
    assert np.percentile(spread, 95) - np.percentile(spread, 5) > 0.3  # a gradient, not one colour

    # Legend: the bar is colour-map colours, from t = 0 at the bottom to 1 at the top.
    bar = close[r0 + 3:r1 - 3, c0 + 3:c1 - 3]
    assert bar.mean() > 0.9
    tb = t[r0 + 3:r1 - 3, c0 + 3:c1 - 3]
    ok_rows = bar.mean(axis=1) > 0.5              # skip rows crossed by tick marks
    rows = np.array([np.median(tb[i][bar[i]]) for i in np.flatnonzero(ok_rows)])
    assert ok_rows.mean() > 0.8
    assert rows[0] > 0.9 and rows[-1] < 0.1 and np.all(np.diff(rows) <= 0.02)
    # Dark label pixels just right of the bar (and above it: the title).
    dark = _screenshot.dark_mask(img) & ~_screenshot.dark_mask(img0)
    labels = dark[r0:r1, c1 + 4:c1 + 90].sum()
    title = dark[max(0, r0 - 40):r0, c0:c0 + 110].sum()
    print("legend: %d label pixels, %d title pixels" % (labels, title))
    assert labels > 60 and title > 20

    # Lit variant: the surface still uses the colour map (shaded) over the model.
    lit = _screenshot.read_png(outdir / "overlay_lit.png")
    assert not np.array_equal(lit, img)
    modes = _screenshot.read_png(outdir / "overlay_modes.png")
    assert close[model_px].mean() > _screenshot.colormap_match(modes, VIRIDIS)[0][model_px].mean()

    # the boundary-layer field: a 1:250 range on the legend
    lo, hi = r["layer_range"]
    print("boundary layer: sizes %.3g .. %.3g, sources %s" % (lo, hi, r["layer_sources"]))
    assert hi / lo > 100
    assert r["layer_sources"].get("layer", 0) > 0
    layer = _screenshot.read_png(outdir / "overlay_layer.png")
    assert _screenshot.colormap_match(layer, VIRIDIS)[0][model_px].mean() > 0.5


def test_plateau_at_a_level_draws_no_contour():
    """A field equal to an iso-level up to rounding (the global size over a
    whole face) must not draw its rounding noise as contour lines."""
    import numpy as np
    from sizingwb.gui.overlay import iso_segments
    rng = np.random.default_rng(0)
    pts = rng.random((400, 2))
    from sizingwb.core.delaunay import Delaunay
    tri = Delaunay(pts).triangles
    values = 20.0 * (1.0 + rng.choice([-1, 1], 400) * 1e-12)
    seg, _ = iso_segments(pts, values, tri, [20.0])
    assert len(seg) == 0
    values[:200] = 10.0       # a real step still gives contours
    seg, _ = iso_segments(pts, values, tri, [15.0])
    assert len(seg) > 0
