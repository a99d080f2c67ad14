"""Coin3D (pivy) scene graphs that draw sizing functions on the CAD faces.

The sizing function d = f(u, v) of every face is drawn on the real 3D face:

* "Contours": a per-vertex coloured surface on a fine display triangulation
  of the face (:func:`sizingwb.cad.display.display_mesh`), coloured by
  log(size), with iso-lines at round levels on top;
* "Background mesh": the edges of the background triangles, mapped to 3D
  through the surface and subdivided so they follow it;
* "Sizing vertices": the background mesh's vertices as points, one colour per
  source (boundary, layer, transition, curvature).

Each mode sits under its own named ``SoSwitch`` (:data:`SWITCH_NAMES`) so it
can be toggled with :func:`set_modes`.  The coloured surface is drawn with a
polygon offset that puts it in front of the CAD face but behind the CAD
edges; lines and points are lifted off the face along its outward normal by a
small fraction of the model size (iso-lines < background mesh < points), so
nothing z-fights.  The offset alone cannot keep the surface in front of the
part's *own* faces on curved faces (two tessellations of one surface differ
by their chordal deflection, in either direction): the field's view provider
therefore hides the covered parts' faces while the overlay shows, and the
"Background mesh" and "Sizing vertices" modes draw the faces shaded
themselves (:data:`FACES_NAME`).

Face sizings are duck-typed: anything with ``face`` (Part.Face), ``domain``
(a :class:`~sizingwb.cad.face.FaceDomain`), ``sizes_at(uv (m, 2)) -> (m,)``
(world lengths), ``background_points`` (n, 2), ``background_triangles``
(k, 3) and ``sources`` (n,) -- e.g. :class:`sizingwb.api.FaceSizing`.  An
entry with ``ok == False`` or no domain is skipped and reported.

Needs pivy (FreeCAD's Coin bindings), not a running GUI; attaching to a 3D
view is :func:`show_overlay`.
"""

import time

import numpy as np
from pivy import coin

from ..cad.display import display_mesh, refine_at_levels
from .colors import LogScale, nice_levels, source_color
from .nodes import (add_colors, base_color, coordinates, f32, indexed_triangles,
                    light_model, line_set, unpickable)

#: Relative size difference treated as "on the iso-level" (log space).
LEVEL_SNAP = 1e-6
#: An iso-level is drawn on a face only if it lies inside the face's range of
#: sizes by more than this fraction at both ends: a level at (or within
#: interpolation round-off of) a size the field saturates at -- the global
#: size, the minimum size -- would trace rounding noise along the plateau's
#: edge as a staircase.
ISO_MARGIN = 0.03

__all__ = ["MODES", "ROOT_NAME", "SWITCH_NAMES", "build_overlay", "set_modes",
           "visible_modes", "find_node", "iso_segments", "iso_polylines",
           "chain_segments", "show_overlay", "face_levels", "ISO_MARGIN",
           "remove_overlay", "face_display_mesh", "FACES_NAME", "PLAIN_NAME"]

MODES = ("Contours", "Background mesh", "Sizing vertices")
ROOT_NAME = "SizingOverlay"
SWITCH_NAMES = {"Contours": "SizingOverlay_Contours",
                "Background mesh": "SizingOverlay_BackgroundMesh",
                "Sizing vertices": "SizingOverlay_SizingVertices"}
SURFACE_NAME = "SizingOverlay_Surface"
ISOLINES_NAME = "SizingOverlay_IsoLines"
#: Switch of the shaded (uncoloured) faces under the background mesh and the
#: sizing vertices, shown when those modes are on without the contours.
FACES_NAME = "SizingOverlay_Faces"
#: Faces drawn shaded in every mode (faces of a hidden part the field does
#: not cover).
PLAIN_NAME = "SizingOverlay_PlainFaces"
#: FreeCAD's default shape colour.
FACE_COLOR = (0.8, 0.8, 0.8)

# Normal offsets as fractions of the model's bounding-box diagonal.  The
# surface is not lifted but drawn with a polygon offset smaller than the one
# FreeCAD's own faces use (1, 1): it covers the CAD face while the CAD edges
# stay on top (a lifted surface hides them in dashes).
_LIFT = {"surface": 0.0, "lines": 9e-4, "mesh": 1.1e-3, "points": 1.6e-3}
_POLYGON_OFFSET = (0.5, 0.5)
# Iso-lines below this colour-map position are drawn light (viridis is dark there).
_DARK_END = 0.35


# ----------------------------------------------------------------------------
# data: display meshes, iso-lines, background edges
# ----------------------------------------------------------------------------

def _check_modes(modes):
    modes = tuple(modes)
    for m in modes:
        if m not in MODES:
            raise ValueError("unknown overlay mode %r (modes: %s)" % (m, ", ".join(MODES)))
    return modes


def _usable(fs):
    if getattr(fs, "ok", True) is False or getattr(fs, "domain", None) is None:
        return getattr(fs, "error", None) or "no sizing function"
    return None


def face_display_mesh(fs, deflection=None, max_edge=None, size_ratio=3.0,
                      min_edge=None, max_triangles=6000, adaptive=True):
    """Display mesh of one face sizing with the sizes at its nodes.

    With `adaptive`, edges longer than `size_ratio` times the local size are
    split as well (each new node's size is asked for once, in one batched
    ``sizes_at`` per refinement round); otherwise one ``sizes_at`` call on
    all nodes.  Returns (DisplayMesh with ``.values`` = sizes, number of
    ``sizes_at`` calls)."""
    calls = [0]

    def sizes(uv):
        calls[0] += 1
        return np.asarray(fs.sizes_at(uv), dtype=float)

    mesh = display_mesh(fs.face, deflection, domain=fs.domain, max_edge=max_edge,
                        size_fn=sizes if adaptive else None, size_ratio=size_ratio,
                        min_edge=min_edge, max_triangles=max_triangles)
    if not adaptive and len(mesh.uv):
        mesh.values = sizes(mesh.uv)
    elif mesh.values is None:
        mesh.values = np.zeros(0)
    return mesh, calls[0]


def iso_segments(points, values, triangles, levels, return_keys=False):
    """Iso-lines of a piecewise-linear field in log space (marching triangles).

    `points` (n, d) (world xyz or any coordinates), `values` (n,) positive
    sizes, `triangles` (m, 3), `levels` (k,) positive sizes.  On every
    triangle edge whose ends lie on opposite sides of a level (a node exactly
    at a level counts as above it), the crossing of log(values) is
    interpolated linearly.  Returns (segments (s, 2, d), level index (s,)),
    and with `return_keys` also (s, 2) int keys naming the mesh edge each
    end lies on (equal keys at the same level = the same point).
    """
    points = np.asarray(points, dtype=float)
    values = np.asarray(values, dtype=float)
    triangles = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    levels = np.atleast_1d(np.asarray(levels, dtype=float))
    if len(values) != len(points):
        raise ValueError("values (%d) and points (%d) differ in length"
                         % (len(values), len(points)))
    if np.any(levels <= 0) or np.any(values[np.isfinite(values)] <= 0):
        raise ValueError("iso-levels and values must be positive sizes")
    d = points.shape[1]
    out, idx, keys = [np.zeros((0, 2, d))], [np.zeros(0, dtype=np.int64)], \
        [np.zeros((0, 2), dtype=np.int64)]
    if len(triangles):
        logv = np.log(values)
        ia, ib = triangles, np.roll(triangles, -1, axis=1)      # edge k: corner k -> k+1
        ekey = np.minimum(ia, ib) * len(points) + np.maximum(ia, ib)
        for k, level in enumerate(np.log(levels)):
            # a size within rounding of the level counts as on it (above):
            # a plateau at exactly a level (the global size) must not draw
            # its rounding noise as contours
            f = logv - level
            f[np.abs(f) < LEVEL_SNAP] = 0.0
            fa, fb = f[ia], f[ib]                               # (m, 3)
            cross = (fa >= 0) != (fb >= 0)
            has = cross.sum(axis=1) == 2                        # 0 or 2 for finite values
            if not has.any():
                continue
            c = cross[has]
            # interpolate from the edge's lower-numbered node, so both
            # triangles of an edge compute the very same point
            lo_a = ia[has] < ib[has]
            ga = np.where(lo_a, fa[has], fb[has])
            gb = np.where(lo_a, fb[has], fa[has])
            na = np.where(lo_a, ia[has], ib[has])
            nb = np.where(lo_a, ib[has], ia[has])
            with np.errstate(invalid="ignore", divide="ignore"):
                w = np.where(c, ga / (ga - gb), 0.0)
            p = points[na] + (points[nb] - points[na]) * w[:, :, None]
            order = np.argsort(~c, axis=1, kind="stable")[:, :2]  # the two crossed edges
            out.append(np.take_along_axis(p, order[:, :, None], axis=1))
            idx.append(np.full(len(order), k, dtype=np.int64))
            keys.append(np.take_along_axis(ekey[has], order, axis=1))
    res = (np.concatenate(out), np.concatenate(idx))
    return res + (np.concatenate(keys),) if return_keys else res


def chain_segments(keys):
    """Join segments sharing end keys into polylines.

    `keys` (s, 2): the end keys of each segment (as from
    :func:`iso_segments`, one level at a time).  Returns a list of
    polylines, each a list of (segment, end) steps: the polyline's points
    are end `end` of segment `segment`, in order.  Every segment is used
    exactly once; closed loops repeat their first point at the end."""
    keys = np.asarray(keys, dtype=np.int64).reshape(-1, 2)
    at = {}
    for s, (a, b) in enumerate(keys.tolist()):
        at.setdefault(a, []).append((s, 0))
        at.setdefault(b, []).append((s, 1))
    used = np.zeros(len(keys), dtype=bool)

    def walk(s, end):
        """Steps from segment s leaving through its end `end`."""
        steps = []
        while True:
            used[s] = True
            steps.append((s, end))
            nxt = [(t, e) for t, e in at[int(keys[s, end])] if not used[t]]
            if not nxt:
                return steps
            s, e = nxt[0]
            end = 1 - e
    lines = []
    # open chains first (start at an end used once), then closed loops
    starts = [v[0] for v in at.values() if len(v) == 1] + [(s, 0) for s in range(len(keys))]
    for s, e in starts:
        if used[s]:
            continue
        steps = walk(s, 1 - e)
        lines.append([(s, e)] + steps)
    return lines


def iso_polylines(points, values, triangles, levels):
    """Iso-lines as polylines: list of (points (k, d), level index)."""
    seg, lev, keys = iso_segments(points, values, triangles, levels, return_keys=True)
    out = []
    for k in np.unique(lev):
        sel = np.flatnonzero(lev == k)
        for line in chain_segments(keys[sel]):
            s = np.array([sel[a] for a, _ in line])
            e = np.array([b for _, b in line])
            out.append((seg[s, e], int(k)))
    return out


def face_levels(levels, values, margin=ISO_MARGIN):
    """The iso-`levels` (world lengths) to draw on a face whose sizes at its
    display nodes are `values`: those strictly inside (min (1 + margin),
    max / (1 + margin)).  Levels at the ends of the range -- where the field
    sits at a clamp (global size, minimum size) or at a plateau -- are left
    out, so no iso-line traces interpolation noise.  Returns a list."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if len(v) == 0:
        return []
    lo, hi = float(v.min()) * (1.0 + margin), float(v.max()) / (1.0 + margin)
    return [float(x) for x in levels if lo < float(x) < hi]


def _unique_edges(triangles):
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                triangles[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def _near_loops(domain, uv, tol):
    """Points (m,) within `tol` (uv, relative to the bounds' extent) of a
    trimming loop polyline."""
    u0, u1, v0, v1 = domain.bounds
    s = np.array([max(u1 - u0, 1e-300), max(v1 - v0, 1e-300)])
    q = uv / s
    near = np.zeros(len(uv), dtype=bool)
    for lp in domain.loops:
        a = lp.uv / s
        b = np.roll(a, -1, axis=0)
        ab = b - a
        den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        for lo in range(0, len(q), 4096):
            qq = q[lo:lo + 4096, None, :]
            t = np.clip(np.einsum("mij,ij->mi", qq - a[None], ab) / den, 0.0, 1.0)
            dist = np.linalg.norm(qq - (a[None] + t[:, :, None] * ab[None]), axis=2)
            near[lo:lo + 4096] |= dist.min(axis=1) <= tol
    return near


def background_segments(fs, lift, pieces=None):
    """World polylines of the background mesh's edges on the face.

    Each background edge is cut into `pieces` straight pieces in uv (default
    12, or 4 on a plane where only the clipping needs them), mapped
    through the surface and lifted by `lift` along the normal.  A piece is
    kept when its midpoint is inside the trimmed domain or on its boundary
    (within 1e-6 of the uv extent): edges to the corner nodes and across
    holes are clipped at that resolution.  Returns segments (s, 2, 3)."""
    dom = fs.domain
    pts = np.asarray(fs.background_points, dtype=float)
    tri = np.asarray(fs.background_triangles, dtype=np.int64).reshape(-1, 3)
    if len(tri) == 0:
        return np.zeros((0, 2, 3))
    e = _unique_edges(tri)
    if pieces is None:
        pieces = 4 if getattr(dom, "evaluator_kind", None) == "plane" else 12
    t = np.linspace(0.0, 1.0, pieces + 1)
    a, b = pts[e[:, 0]], pts[e[:, 1]]
    uv = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]          # (ne, p+1, 2)
    mid = 0.5 * (uv[:, 1:] + uv[:, :-1]).reshape(-1, 2)
    keep = dom.inside(mid)
    keep[~keep] = _near_loops(dom, mid[~keep], 1e-6)
    flat = uv.reshape(-1, 2)
    xyz = dom.xyz(flat) + lift * dom.normal(flat)
    xyz = xyz.reshape(len(e), pieces + 1, 3)
    seg = np.stack([xyz[:, :-1], xyz[:, 1:]], axis=2).reshape(-1, 2, 3)
    return seg[keep]


def sizing_vertices(fs, lift):
    """World points (k, 3) of the non-corner sizing vertices, lifted by
    `lift` along the normal, and their sources (k,)."""
    pts = np.asarray(fs.background_points, dtype=float)
    src = np.asarray(fs.sources).astype(str)
    keep = src != "corner"
    pts, src = pts[keep], src[keep]
    if len(pts) == 0:
        return np.zeros((0, 3)), src
    dom = fs.domain
    return dom.xyz(pts) + lift * dom.normal(pts), src


# ----------------------------------------------------------------------------
# Coin nodes
# ----------------------------------------------------------------------------

def _switch(name, visible):
    sw = coin.SoSwitch()
    sw.setName(name)
    sw.whichChild = coin.SO_SWITCH_ALL if visible else coin.SO_SWITCH_NONE
    return sw


def surface_node(xyz, normals, colors, triangles, lit=False, polygon_offset=None,
                 per_face=False, name=SURFACE_NAME, overall=False):
    """A separator drawing triangles with per-vertex colours (per-triangle
    with `per_face`); its face set is named `name` (None: unnamed).

    `lit=False` (default) draws the colours as they are (BASE_COLOR), so the
    surface matches the legend exactly; `lit=True` shades them (Phong,
    per-vertex normals, two-sided; without `normals` Coin computes them,
    smooth up to a 0.5 rad crease).  `overall`: one colour (``colors[0]``)
    for everything."""
    sep = coin.SoSeparator()
    if polygon_offset is not None:
        off = coin.SoPolygonOffset()
        off.factor, off.units = (float(x) for x in polygon_offset)
        sep.addChild(off)
    hints = coin.SoShapeHints()
    hints.vertexOrdering = coin.SoShapeHints.COUNTERCLOCKWISE
    hints.shapeType = coin.SoShapeHints.UNKNOWN_SHAPE_TYPE
    hints.creaseAngle = 0.5
    sep.addChild(hints)
    sep.addChild(light_model(lit))
    sep.addChild(coordinates(xyz))
    if lit and normals is not None:
        nrm = coin.SoNormal()
        nrm.vector.setValues(0, len(normals), f32(normals))
        sep.addChild(nrm)
        nb = coin.SoNormalBinding()
        nb.value = coin.SoNormalBinding.PER_VERTEX_INDEXED
        sep.addChild(nb)
    if overall:
        add_colors(sep, np.asarray(colors, dtype=float)[:1], coin.SoMaterialBinding.OVERALL)
    else:
        add_colors(sep, colors, coin.SoMaterialBinding.PER_FACE if per_face
                   else coin.SoMaterialBinding.PER_VERTEX_INDEXED)
    faces = indexed_triangles(triangles)
    if name:
        faces.setName(name)
    sep.addChild(faces)
    return sep


def lines_node(segments, color, width=1.5, name=None):
    """A separator drawing segments (s, 2, 3), or polylines (a list of
    (k, 3) arrays), in one colour (unlit)."""
    sep = coin.SoSeparator()
    if name:
        sep.setName(name)
    sep.addChild(light_model())
    style = coin.SoDrawStyle()
    style.lineWidth = float(width)
    sep.addChild(style)
    sep.addChild(base_color(color))
    if isinstance(segments, np.ndarray):
        flat = segments.reshape(-1, 3)
        counts = [2] * len(segments)
    else:
        flat = np.vstack(segments) if len(segments) else np.zeros((0, 3))
        counts = [len(p) for p in segments]
    sep.addChild(coordinates(flat))
    sep.addChild(line_set(counts))
    return sep


def points_node(points, colors, size=5.0):
    """A separator drawing points (k, 3) with per-point colours (k, 3)."""
    sep = coin.SoSeparator()
    sep.addChild(light_model())
    style = coin.SoDrawStyle()
    style.pointSize = float(size)
    sep.addChild(style)
    add_colors(sep, colors, coin.SoMaterialBinding.PER_VERTEX)
    sep.addChild(coordinates(points))
    ps = coin.SoPointSet()
    ps.numPoints = len(points)
    sep.addChild(ps)
    return sep


# ----------------------------------------------------------------------------
# the overlay
# ----------------------------------------------------------------------------

def _area(face):
    try:
        return max(float(face.Area), 0.0)
    except Exception:
        return 0.0


def _model_diagonal(entries):
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for fs in entries:
        bb = fs.face.BoundBox
        lo = np.minimum(lo, (bb.XMin, bb.YMin, bb.ZMin))
        hi = np.maximum(hi, (bb.XMax, bb.YMax, bb.ZMax))
    d = float(np.linalg.norm(hi - lo)) if np.all(np.isfinite(lo)) else 1.0
    return d if d > 0 else 1.0


def build_overlay(face_sizings, levels=None, modes=("Contours",), *, scale=None,
                  n_levels=7, lit=False, build_modes=MODES, deflection=None,
                  max_edge=None, size_ratio=3.0, max_triangles=8000,
                  total_triangles=150000, adaptive=True, surface_lift=None,
                  polygon_offset=_POLYGON_OFFSET, plain_faces=(), iso_length=None,
                  iso_triangles=3000):
    """Scene graph of the sizing functions of `face_sizings` (an iterable of
    face sizings, e.g. a built :class:`sizingwb.api.SizingField`).

    levels : iso-levels (world lengths); default :func:`nice_levels` of the
             drawn range, at most `n_levels`.
    modes : the modes visible at first (subset of :data:`MODES`).
    scale : a :class:`~sizingwb.gui.colors.LogScale` fixing the colour range;
            default the range of the sizes on the display nodes.
    lit : shade the coloured surface (default: flat, exact legend colours).
    build_modes : the modes built at all (others get empty switches).
    deflection, max_edge : display-mesh chordal deflection and longest edge
             (world); default 1e-3 and 1/40 of the model's diagonal.
    size_ratio, adaptive : see :func:`face_display_mesh`.
    surface_lift, polygon_offset : how the coloured surface is kept in front
             of the CAD face: a lift along the normal (fraction of the
             diagonal, default 0) and a Coin polygon offset (factor, units),
             default (0.5, 0.5); None for no offset.
    max_triangles, total_triangles : refinement budget per face and for the
             model; a face's share of the total follows its area (at least
             400 triangles, at most `max_triangles`).
    iso_length, iso_triangles : display triangles crossed by an iso-line
             have their sides split until the longest is at most
             min(iso_length, level) long (world; default 1/400 of the
             diagonal), with at most `iso_triangles` more triangles per face
             (0: no such refinement).
    plain_faces : (Part.Face, rgb) pairs drawn shaded in every mode: the
             faces of a part whose own faces are hidden that the field does
             not cover.

    Iso-lines are drawn face by face at the `levels` strictly inside that
    face's range of sizes (:func:`face_levels`).  Under the background mesh
    and the sizing vertices (without the contours) the faces are drawn
    shaded in the part's grey (switch :data:`FACES_NAME`), so every mode
    also reads with the part's own faces hidden.

    Returns (root SoSeparator named :data:`ROOT_NAME`, info dict with
    "faces", "faces_drawn", "skipped" [(name, reason)], "nodes",
    "triangles", "sizes_at_calls", "dmin", "dmax", "scale", "levels",
    "face_levels" (per drawn face: name, dmin, dmax of the sizes at its
    display nodes, the levels drawn on it and the level index of each of
    its iso-lines), "iso_segments", "background_segments", "sizing_vertices" and timings
    "time_mesh_s" (display meshes and sizes), "time_coin_s", "time_total_s").
    """
    t_start = time.perf_counter()
    visible = _check_modes(modes)
    build_modes = _check_modes(build_modes)
    entries, skipped = [], []
    n_input = 0
    for i, fs in enumerate(face_sizings):
        n_input += 1
        name = getattr(fs, "name", "Face%d" % (i + 1))
        why = _usable(fs)
        if why:
            skipped.append((name, why))
        else:
            entries.append((name, fs))
    diag = _model_diagonal([fs for _, fs in entries]) if entries else 1.0
    deflection = deflection or 1e-3 * diag
    max_edge = max_edge or diag / 40.0
    lift = {k: v * diag for k, v in _LIFT.items()}
    if surface_lift is not None:
        lift["surface"] = float(surface_lift) * diag
    areas = np.array([_area(fs.face) for _, fs in entries])
    share = total_triangles * areas / max(float(areas.sum()), 1e-300)
    budgets = np.clip(share, 400, max(400, int(max_triangles))).astype(int)

    meshes, mesh_names, calls = [], [], 0
    for (name, fs), budget in zip(entries, budgets):
        if "Contours" not in build_modes:
            break
        try:
            mesh, c = face_display_mesh(fs, deflection, max_edge, size_ratio,
                                        diag / 2000.0, int(budget), adaptive)
        except Exception as exc:  # one bad face must not kill the overlay
            skipped.append((name, "display mesh failed: %s" % exc))
            continue
        calls += c
        if len(mesh.triangles):
            meshes.append(mesh)
            mesh_names.append((name, fs))

    all_values = np.concatenate([m.values for m in meshes]) if meshes else np.zeros(0)
    if scale is None:
        if len(all_values) and np.any(np.isfinite(all_values) & (all_values > 0)):
            scale = LogScale.of(all_values)
        else:
            sizes = [np.asarray(fs.background_sizes)[4:] for _, fs in entries
                     if len(getattr(fs, "background_sizes", ())) > 4]
            scale = LogScale.of(np.concatenate(sizes)) if sizes else LogScale(1.0, 1.0)
    if levels is None:
        levels = nice_levels(scale.dmin, scale.dmax, n_levels)
    levels = [float(x) for x in levels]
    # Finer display triangles where the iso-lines run, so they come out smooth.
    if iso_length is None:
        iso_length = diag / 400.0
    if iso_length and iso_triangles:
        for i, ((name, fs), m) in enumerate(zip(mesh_names, meshes)):
            lv = face_levels(levels, m.values)
            if not lv:
                continue

            def sizes(uv, fs=fs):
                return np.asarray(fs.sizes_at(uv), dtype=float)
            before = len(m.uv)
            meshes[i] = refine_at_levels(m, fs.domain, sizes, lv, iso_length,
                                         len(m.triangles) + int(iso_triangles))
            calls += int(len(meshes[i].uv) > before)
    t_mesh = time.perf_counter()

    root = coin.SoSeparator()
    root.setName(ROOT_NAME)
    root.addChild(unpickable())
    info = {"faces": n_input,
            "faces_drawn": len(meshes), "skipped": skipped, "sizes_at_calls": calls,
            "scale": scale, "dmin": scale.dmin, "dmax": scale.dmax, "levels": levels,
            "nodes": 0, "triangles": 0, "iso_segments": 0, "background_segments": 0,
            "sizing_vertices": 0}

    # Contours: one face set and two line sets for all faces.
    sw = _switch(SWITCH_NAMES["Contours"], "Contours" in visible)
    root.addChild(sw)
    faces_sw = _switch(FACES_NAME, _faces_visible(visible))
    if meshes:
        offs = np.cumsum([0] + [len(m.xyz) for m in meshes])
        xyz = np.vstack([m.xyz for m in meshes])
        nrm = np.vstack([m.normals for m in meshes])
        vals = np.concatenate([m.values for m in meshes])
        tri = np.vstack([m.triangles + o for m, o in zip(meshes, offs[:-1])])
        surf = xyz + lift["surface"] * nrm
        sw.addChild(surface_node(surf, nrm, scale.colors(vals), tri, lit=lit,
                                 polygon_offset=polygon_offset))
        # Iso-lines face by face, each at the levels strictly inside that
        # face's range (see face_levels).  Polylines, not loose segments:
        # GL drops segments shorter than a pixel, which breaks iso-lines on
        # fine meshes into dashes.
        polys, per_face = [], []
        for (name, _), m in zip(mesh_names, meshes):
            lv = face_levels(levels, m.values)
            per_face.append({"name": name, "dmin": float(np.min(m.values)),
                             "dmax": float(np.max(m.values)), "levels": lv})
            if not lv:
                continue
            index = [levels.index(x) for x in lv]
            for p, k in iso_polylines(m.xyz + lift["lines"] * m.normals, m.values,
                                      m.triangles, lv):
                polys.append((p, index[k]))
                per_face[-1].setdefault("lines", []).append(index[k])
        light_level = scale.t(np.asarray(levels)) < _DARK_END
        lines = coin.SoSeparator()
        lines.setName(ISOLINES_NAME)
        lines.addChild(lines_node([p for p, k in polys if not light_level[k]],
                                  (0.05, 0.05, 0.05), 1.5))
        lines.addChild(lines_node([p for p, k in polys if light_level[k]],
                                  (0.95, 0.95, 0.95), 1.5))
        sw.addChild(lines)
        # The same faces shaded in the part's grey, under the background
        # mesh and the sizing vertices (the part's own faces may be hidden).
        faces_sw.addChild(surface_node(xyz, nrm, np.tile(FACE_COLOR, (1, 1)), tri, lit=True,
                                       polygon_offset=(1.0, 1.0), overall=True,
                                       name=None))
        info.update(nodes=int(len(xyz)), triangles=int(len(tri)),
                    iso_segments=int(sum(len(p) - 1 for p, _ in polys)),
                    iso_polylines=len(polys), face_levels=per_face)
    root.addChild(faces_sw)
    plain = coin.SoSeparator()
    plain.setName(PLAIN_NAME)
    for face, rgb in plain_faces:
        try:
            pts, tris = face.tessellate(deflection)
        except Exception:
            continue
        if not len(tris):
            continue
        p = np.array([(q.x, q.y, q.z) for q in pts], dtype=float)
        plain.addChild(surface_node(p, None, np.array([rgb], dtype=float),
                                    np.array(tris, dtype=np.int64), lit=True,
                                    polygon_offset=(1.0, 1.0), overall=True, name=None))
    root.addChild(plain)

    sw = _switch(SWITCH_NAMES["Background mesh"], "Background mesh" in visible)
    root.addChild(sw)
    if "Background mesh" in build_modes and entries:
        segs = [background_segments(fs, lift["mesh"]) for _, fs in entries]
        seg = np.concatenate(segs) if segs else np.zeros((0, 2, 3))
        sw.addChild(lines_node(seg, (0.15, 0.15, 0.45), 1.0))
        info["background_segments"] = int(len(seg))

    sw = _switch(SWITCH_NAMES["Sizing vertices"], "Sizing vertices" in visible)
    root.addChild(sw)
    if "Sizing vertices" in build_modes and entries:
        got = [sizing_vertices(fs, lift["points"]) for _, fs in entries]
        pts = np.vstack([g[0] for g in got])
        src = np.concatenate([g[1] for g in got])
        cols = np.array([source_color(s) for s in src], dtype=float).reshape(-1, 3)
        sw.addChild(points_node(pts, cols, 4.0))
        info["sizing_vertices"] = int(len(pts))
        info["sources"] = {s: int(np.sum(src == s)) for s in np.unique(src)}

    t_end = time.perf_counter()
    info["time_mesh_s"] = t_mesh - t_start
    info["time_coin_s"] = t_end - t_mesh
    info["time_total_s"] = t_end - t_start
    return root, info


# ----------------------------------------------------------------------------
# modes and nodes
# ----------------------------------------------------------------------------

def find_node(root, name):
    """The first node named `name` below (or at) `root`, or None."""
    sa = coin.SoSearchAction()
    sa.setName(coin.SbName(name))
    sa.setInterest(coin.SoSearchAction.FIRST)
    sa.setSearchingAll(True)
    sa.apply(root)
    path = sa.getPath()
    return None if path is None else path.getTail()


def set_modes(root, modes):
    """Show exactly the display `modes` (subset of :data:`MODES`) of an
    overlay built by :func:`build_overlay`."""
    modes = _check_modes(modes)
    for mode, name in SWITCH_NAMES.items():
        sw = find_node(root, name)
        if sw is not None:
            sw.whichChild = coin.SO_SWITCH_ALL if mode in modes else coin.SO_SWITCH_NONE
    sw = find_node(root, FACES_NAME)
    if sw is not None:
        sw.whichChild = coin.SO_SWITCH_ALL if _faces_visible(modes) else coin.SO_SWITCH_NONE


def _faces_visible(modes):
    """Whether the shaded faces show: some mode on, the contours off."""
    return bool(modes) and "Contours" not in modes


def visible_modes(root):
    """The display modes currently shown by an overlay."""
    out = []
    for mode, name in SWITCH_NAMES.items():
        sw = find_node(root, name)
        if sw is not None and sw.whichChild.getValue() == coin.SO_SWITCH_ALL:
            out.append(mode)
    return tuple(out)


# ----------------------------------------------------------------------------
# attaching to a 3D view
# ----------------------------------------------------------------------------

def remove_overlay(view):
    """Remove the overlay and legend from `view`'s scene graph; returns the
    number of nodes removed."""
    from .legend import detach_legend
    sg = view.getSceneGraph()
    removed = 0
    while True:
        node = find_node(sg, ROOT_NAME)
        if node is None:
            break
        k = sg.findChild(node)
        if k < 0:
            break
        sg.removeChild(k)
        removed += 1
    return removed + int(detach_legend(view))


def show_overlay(view, face_sizings, levels=None, modes=("Contours",), title="Size",
                 units="mm", **kwargs):
    """Build the overlay of `face_sizings` (see :func:`build_overlay`) and
    put it, with its colour legend, into `view`'s scene graph (a FreeCAD 3D
    view, e.g. ``Gui.ActiveDocument.ActiveView``), replacing an earlier
    one.  Returns the info dict of :func:`build_overlay` (plus "root" and
    "legend", the attached nodes)."""
    from .legend import attach_legend
    root, info = build_overlay(face_sizings, levels=levels, modes=modes, **kwargs)
    remove_overlay(view)
    view.getSceneGraph().addChild(root)
    info["root"] = root
    info["legend"] = attach_legend(view, info["levels"], info["scale"], title, units=units)
    return info
