"""Fine *display* triangulations of CAD faces, with uv per node.

`display_mesh(face)` returns a triangulation of the real trimmed face for
drawing fields over it (the sizing-function overlay): world points, the uv of
every node on the face's surface, and triangles facing along the face's
outward normal.  It is for display, not analysis: no quality guarantee beyond
"no edge longer than asked for".

How it is built:

1. OCC's own triangulation (``face.tessellate``), which honours the trimming
   loops.  Its nodes' uv come from ``face.getUVNodes()`` (the triangulation's
   stored uv), matched to the tessellation's points in world space; points
   without a match fall back to projecting onto the surface.
2. Periodic surfaces: a node on the seam gets one u only, so each triangle's
   corners are unwrapped by whole periods to lie together, then shifted into
   the face's uv bounds.  No triangle spans a period in uv.
3. Poles (degenerated edges, e.g. a sphere's): a pole has no single uv; a
   triangle corner at a pole takes the free coordinate of its other corners.
4. Refinement by splitting edges at their uv midpoints (2-, 3- or 4-way
   triangle splits), new nodes evaluated on the surface, until no edge is
   longer than ``max_edge`` nor, with ``size_fn``, than ``size_ratio`` times
   the smaller ``size_fn`` value at its ends, within a triangle budget.

Units: world lengths (model units, mm in FreeCAD); uv is OCC's parameter space.
"""

import importlib
import math

import numpy as np

importlib.import_module("FreeCAD")  # before Part: the other order crashes 0.20
importlib.import_module("Part")

__all__ = ["DisplayMesh", "display_mesh", "display_mesh_shape", "refine_at_levels",
           "triangle_areas", "triangle_normals"]


class DisplayMesh:
    """A display triangulation of one face.

    ``xyz`` (n, 3) world points on the surface, ``uv`` (n, 2) their face
    parameters (inside the face's uv bounds), ``triangles`` (m, 3) int node
    indices, counter-clockwise seen from outside the face (the face's outward
    normal), ``normals`` (n, 3) unit outward normals, ``values`` (n,) the
    ``size_fn`` values at the nodes (None without ``size_fn``).

    Unpacks as ``xyz, uv, triangles = display_mesh(face)``.
    """

    __slots__ = ("xyz", "uv", "triangles", "normals", "values")

    def __init__(self, xyz, uv, triangles, normals, values=None):
        self.xyz = xyz
        self.uv = uv
        self.triangles = triangles
        self.normals = normals
        self.values = values

    def __iter__(self):
        return iter((self.xyz, self.uv, self.triangles))

    def __len__(self):
        return 3

    def area(self):
        """Sum of the world areas of the triangles."""
        return float(triangle_areas(self.xyz, self.triangles).sum())

    def __repr__(self):
        return "<DisplayMesh %d nodes, %d triangles>" % (len(self.xyz), len(self.triangles))


def triangle_normals(xyz, triangles):
    """Unnormalised normals (m, 3) of triangles: (b - a) x (c - a), world."""
    a, b, c = (xyz[triangles[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def triangle_areas(xyz, triangles):
    """World areas (m,) of triangles (m, 3) over points xyz (n, 3)."""
    return 0.5 * np.linalg.norm(triangle_normals(xyz, triangles), axis=1)


def _empty():
    return DisplayMesh(np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 3), dtype=int),
                       np.zeros((0, 3)))


# ----------------------------------------------------------------------------
# 1. OCC tessellation and uv per node
# ----------------------------------------------------------------------------

def _tessellate(face, deflection):
    points, tris = face.tessellate(deflection)
    xyz = np.array([(p.x, p.y, p.z) for p in points], dtype=float).reshape(-1, 3)
    tri = np.array(tris, dtype=np.int64).reshape(-1, 3)
    return xyz, tri


def _match_points(query, ref, tol):
    """Index into `ref` of a point within `tol` of each `query` point, -1 if
    none.  Grid hashing (two staggered grids of cell 4 tol), vectorised."""
    out = np.full(len(query), -1, dtype=np.int64)
    if len(ref) == 0 or len(query) == 0:
        return out
    h = 4.0 * tol
    origin = np.minimum(query.min(axis=0), ref.min(axis=0))
    for shift in (0.0, 0.5):
        todo = np.flatnonzero(out < 0)
        if len(todo) == 0:
            break
        kq = np.floor((query[todo] - origin) / h + shift).astype(np.int64)
        kr = np.floor((ref - origin) / h + shift).astype(np.int64)
        _, inv = _unique_rows(np.vstack([kr, kq]))
        cell_ref = np.full(inv.max() + 1, -1, dtype=np.int64)
        cell_ref[inv[:len(ref)]] = np.arange(len(ref))
        cand = cell_ref[inv[len(ref):]]
        ok = cand >= 0
        ok[ok] = np.linalg.norm(query[todo[ok]] - ref[cand[ok]], axis=1) <= tol
        out[todo[ok]] = cand[ok]
    return out


def _node_uv(face, surface, domain, xyz):
    """uv (n, 2) of the tessellation points xyz (n, 3)."""
    uv = np.full((len(xyz), 2), np.nan)
    try:
        uv_nodes = np.array(face.getUVNodes(), dtype=float).reshape(-1, 2)
    except Exception:  # not triangulated, or an older FreeCAD
        uv_nodes = np.zeros((0, 2))
    if len(uv_nodes):
        ref = domain.xyz(uv_nodes)
        j = _match_points(xyz, ref, 1e-5 * domain.scale)
        uv[j >= 0] = uv_nodes[j[j >= 0]]
    Vector = importlib.import_module("FreeCAD").Vector
    for i in np.flatnonzero(np.isnan(uv[:, 0])):
        uv[i] = surface.parameter(Vector(*xyz[i]))
    return uv


# ----------------------------------------------------------------------------
# 2./3. seams and poles: per-triangle corner uv, then unique nodes
# ----------------------------------------------------------------------------

def _pole_axes(domain, tol):
    """[(xyz (3,), free axis, fixed value)] for the face's poles."""
    out = []
    for le, p in domain.poles:
        a, b = le.uv_start(), le.uv_end()
        free = int(np.argmax(np.abs(b - a)))
        out.append((p, free, float(a[1 - free])))
    return out


def _corner_uv(domain, xyz, uv, tri):
    """Corner uv (m, 3, 2) per triangle, unwrapped across seams, poles fixed."""
    c = uv[tri].copy()
    b = domain.bounds
    lo = np.array([b[0], b[2]])
    hi = np.array([b[1], b[3]])
    ext = hi - lo
    for ax, period in enumerate(domain.periods):
        if not period:
            continue
        col = c[:, :, ax]
        col[:, 1:] -= period * np.round((col[:, 1:] - col[:, :1]) / period)
        tol = 1e-7 * period
        below = lo[ax] - tol - col.min(axis=1)
        k = np.where(below > 0, np.ceil(below / period), 0.0)
        col += (k * period)[:, None]
        above = col.max(axis=1) - (hi[ax] + tol)
        k = np.where(above > 0, np.ceil(above / period), 0.0)
        col -= (k * period)[:, None]
    tol = 1e-6 * domain.scale
    for p, free, fixed in _pole_axes(domain, tol):
        at_pole = np.linalg.norm(xyz[tri] - p, axis=2) <= tol       # (m, 3)
        n_other = 3 - at_pole.sum(axis=1)
        fix = at_pole & (n_other > 0)[:, None]
        if not fix.any():
            continue
        other = np.where(at_pole, 0.0, c[:, :, free]).sum(axis=1) / np.maximum(n_other, 1)
        c[:, :, free] = np.where(fix, other[:, None], c[:, :, free])
        c[:, :, 1 - free] = np.where(fix, fixed, c[:, :, 1 - free])
    return np.clip(c, lo - 1e-12 * ext, hi + 1e-12 * ext)


def _unique_rows(a):
    """(first, inverse) of the distinct rows of the int array `a` (k, c):
    like np.unique(axis=0) with return_index/return_inverse, but sorting with
    lexsort (much faster than numpy's structured-row unique)."""
    if len(a) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.lexsort(a.T[::-1])
    s = a[order]
    new = np.ones(len(a), dtype=bool)
    new[1:] = np.any(s[1:] != s[:-1], axis=1)
    group = np.cumsum(new) - 1
    inv = np.empty(len(a), dtype=np.int64)
    inv[order] = group
    return order[new], inv


def _unique_nodes(node_index, corner_uv, bounds):
    """Nodes = distinct (tessellation node, uv) pairs; returns uv (n, 2),
    triangles (m, 3)."""
    m = len(corner_uv)
    u0, u1, v0, v1 = bounds
    q = np.array([max(u1 - u0, 1e-300), max(v1 - v0, 1e-300)]) * 1e-10
    flat_uv = corner_uv.reshape(-1, 2)
    key = np.column_stack([node_index.reshape(-1),
                           np.round(flat_uv / q).astype(np.int64)])
    first, inv = _unique_rows(key)
    return flat_uv[first], inv.reshape(m, 3)


# ----------------------------------------------------------------------------
# 4. refinement
# ----------------------------------------------------------------------------

def _edges(tri):
    """Unique edges (ne, 2) and the edge id of triangle side k = (t[k], t[k+1])."""
    sides = np.sort(np.stack([tri, np.roll(tri, -1, axis=1)], axis=2).reshape(-1, 2), axis=1)
    n = int(tri.max()) + 1 if len(tri) else 1
    keys, inv = np.unique(sides[:, 0] * n + sides[:, 1], return_inverse=True)
    return np.column_stack([keys // n, keys % n]), inv.reshape(-1, 3)


# Rotation that brings a triangle's marked sides into the canonical places:
# one marked side -> side 0; two -> sides 0 and 1; indexed by the mark code
# m0 + 2 m1 + 4 m2 (side k joins corners k and k + 1).
_ROTATE = np.array([0, 0, 1, 0, 2, 2, 1, 0])


def _split(tri, te, xyz, mid):
    """Children of every triangle, splitting the sides whose edge has a new
    midpoint node (mid[edge] >= 0): one side -> 2 children, two -> 3 (the
    remaining quad cut along its shorter world diagonal), three -> 4."""
    code = (mid[te] >= 0) @ np.array([1, 2, 4])
    r = _ROTATE[code]
    idx = (np.arange(3)[None, :] + r[:, None]) % 3
    tri = np.take_along_axis(tri, idx, axis=1)
    te = np.take_along_axis(te, idx, axis=1)
    code = (mid[te] >= 0) @ np.array([1, 2, 4])
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    m0, m1, m2 = mid[te[:, 0]], mid[te[:, 1]], mid[te[:, 2]]
    out = [tri[code == 0]]
    s = code == 1
    out += [np.column_stack([a[s], m0[s], c[s]]), np.column_stack([m0[s], b[s], c[s]])]
    s = np.flatnonzero(code == 3)
    out.append(np.column_stack([m0[s], b[s], m1[s]]))
    a_m1 = np.linalg.norm(xyz[a[s]] - xyz[m1[s]], axis=1)
    m0_c = np.linalg.norm(xyz[m0[s]] - xyz[c[s]], axis=1)
    t = s[a_m1 < m0_c]
    out += [np.column_stack([a[t], m0[t], m1[t]]), np.column_stack([a[t], m1[t], c[t]])]
    t = s[a_m1 >= m0_c]
    out += [np.column_stack([a[t], m0[t], c[t]]), np.column_stack([m0[t], m1[t], c[t]])]
    s = code == 7
    out += [np.column_stack([a[s], m0[s], m2[s]]), np.column_stack([m0[s], b[s], m1[s]]),
            np.column_stack([m1[s], c[s], m2[s]]), np.column_stack([m0[s], m1[s], m2[s]])]
    return np.vstack(out)


def _refine(domain, uv, tri, max_edge, size_fn, size_ratio, min_edge, max_triangles):
    """Split every edge longer than its target at its uv midpoint, a few
    rounds, until none is too long or the triangle budget is spent.  Edges
    within their target are never split, so slivers are not cut across."""
    def excess(edges, length, values, tri, te):
        target = np.full(len(edges), np.inf if max_edge is None else float(max_edge))
        if values is not None:
            target = np.minimum(target, size_ratio * np.minimum(values[edges[:, 0]],
                                                                values[edges[:, 1]]))
        return length / np.maximum(target, min_edge)
    return _split_rounds(domain, uv, tri, excess, size_fn, max_triangles)


def _split_rounds(domain, uv, tri, excess_fn, size_fn, max_triangles, values=None,
                  rounds=40):
    """Split, round after round, every edge whose ``excess_fn(edges (k, 2),
    world lengths (k,), node values or None, triangles (m, 3), edge ids of
    the triangles' sides (m, 3)) (k,)`` exceeds 1 at its uv
    midpoint (the most excessive first when the triangle budget runs out).
    Returns (uv, xyz, triangles, values)."""
    xyz = domain.xyz(uv)
    if values is None and size_fn is not None:
        values = np.asarray(size_fn(uv), dtype=float)
    for _ in range(rounds):
        edges, te = _edges(tri)
        length = np.linalg.norm(xyz[edges[:, 0]] - xyz[edges[:, 1]], axis=1)
        excess = excess_fn(edges, length, values, tri, te)
        mark = excess > 1.0
        n_mark = int(mark.sum())
        if n_mark == 0:
            break
        room = max_triangles - len(tri)
        if room < 2:
            break
        if 2 * n_mark > room:  # a split edge adds about two triangles
            keep = np.argsort(-excess)[:room // 2]
            mark = np.zeros_like(mark)
            mark[keep] = True
            n_mark = len(keep)
        mid = np.full(len(edges), -1, dtype=np.int64)
        mid[mark] = len(uv) + np.arange(n_mark)
        new_uv = 0.5 * (uv[edges[mark, 0]] + uv[edges[mark, 1]])
        uv = np.vstack([uv, new_uv])
        xyz = np.vstack([xyz, domain.xyz(new_uv)])
        tri = _split(tri, te, xyz, mid)
        if values is not None:
            values = np.concatenate([values, np.asarray(size_fn(new_uv), dtype=float)])
    return uv, xyz, tri, values


def refine_at_levels(mesh, domain, size_fn, levels, max_length, max_triangles):
    """Refine a :class:`DisplayMesh` with ``values`` (positive sizes from
    `size_fn`) where iso-lines at `levels` cross it: every triangle whose
    node values straddle a level has its sides split at their uv midpoints
    until its longest side is at most ``min(max_length, level)`` long
    (world), within about `max_triangles` triangles.  Marching triangles on
    the result then follows the level set closely, without the kinks of a coarse triangulation.  Returns a new
    DisplayMesh (the same one when nothing is split)."""
    lv = np.sort(np.asarray(list(levels), dtype=float))
    if len(lv) == 0 or len(mesh.triangles) == 0 or mesh.values is None:
        return mesh

    def excess(edges, length, values, tri, te):
        v = values[tri]
        lo, hi = v.min(axis=1), v.max(axis=1)
        # the smallest level in (lo, hi] of each triangle, if any
        k = np.minimum(np.searchsorted(lv, lo, side="right"), len(lv) - 1)
        level = lv[k]
        crossed = (lo < level) & (level <= hi)
        longest = length[te].max(axis=1)
        tri_excess = np.where(crossed, longest / np.minimum(float(max_length), level), 0.0)
        # every side of a crossed triangle that is too long: the children
        # stay well shaped (no slivers cut along the line)
        out = np.zeros(len(edges))
        np.maximum.at(out, te.ravel(), np.repeat(tri_excess, 3))
        return out

    n0 = len(mesh.triangles)
    uv, xyz, tri, values = _split_rounds(domain, mesh.uv, mesh.triangles, excess, size_fn,
                                         int(max_triangles), values=mesh.values, rounds=12)
    if len(tri) == n0:
        return mesh
    return DisplayMesh(xyz, uv, tri, domain.normal(uv), values)


# ----------------------------------------------------------------------------
# public
# ----------------------------------------------------------------------------

def _positive_or_none(x, what):
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError("%s must be a number, got %r" % (what, x))
    if not (v > 0 and math.isfinite(v)):
        raise ValueError("%s must be a positive finite number, got %r" % (what, x))
    return v


def display_mesh(face, deflection=None, *, domain=None, max_edge=None, size_fn=None,
                 size_ratio=2.0, min_edge=None, max_triangles=20000):
    """A fine display triangulation of the trimmed `face` (a Part.Face).

    Parameters (lengths are world units)
    ----------
    deflection : float or None
        Chordal deflection of OCC's tessellation; default 2e-3 of the face's
        bounding-box diagonal.
    domain : FaceDomain or None
        The face's :class:`~sizingwb.cad.face.FaceDomain` if already built.
    max_edge : float or None
        Split edges longer than this (world chord length).
    size_fn : callable or None
        ``size_fn(uv (k, 2)) -> (k,)`` world lengths (e.g. a sizing function's
        batched ``sizes_at``), evaluated once per node; edges longer than
        ``size_ratio`` times the smaller value at their ends are split too.
        The values are returned in ``.values``.
    min_edge : float or None
        Edges at most this long are never split (default: 1/500 of the
        face's diagonal).
    max_triangles : int
        Refinement stops before exceeding about this many triangles.

    Returns a :class:`DisplayMesh` (unpacks as ``xyz, uv, triangles``).
    Raises TypeError for a non-face and
    :class:`~sizingwb.cad.face.FaceDomainError` when the face's loops
    cannot be built.
    """
    if getattr(face, "ShapeType", None) != "Face":
        raise TypeError("display_mesh needs a Part.Face, got %r"
                        % getattr(face, "ShapeType", type(face).__name__))
    if domain is None:
        from .face import FaceDomain
        domain = FaceDomain(face)
    deflection = _positive_or_none(deflection, "deflection") or 2e-3 * domain.scale
    max_edge = _positive_or_none(max_edge, "max_edge")
    min_edge = _positive_or_none(min_edge, "min_edge") or domain.scale / 500.0
    size_ratio = _positive_or_none(size_ratio, "size_ratio")
    if size_fn is not None and not callable(size_fn):
        raise TypeError("size_fn must be callable (uv -> sizes)")
    max_triangles = int(max_triangles)
    if max_triangles < 1:
        raise ValueError("max_triangles must be >= 1")

    xyz0, tri0 = _tessellate(face, deflection)
    if len(tri0) == 0:
        return _empty()
    surface = face.Surface
    uv0 = _node_uv(face, surface, domain, xyz0)
    corners = _corner_uv(domain, xyz0, uv0, tri0)
    uv, tri = _unique_nodes(tri0, corners, domain.bounds)
    # Keep OCC's orientation only where it agrees with the outward normal.
    xyz = domain.xyz(uv)
    cen = corners.mean(axis=1)
    flip = np.einsum("ij,ij->i", triangle_normals(xyz, tri), domain.normal(cen)) < 0
    tri[flip] = tri[flip][:, ::-1]
    uv, xyz, tri, values = _refine(domain, uv, tri, max_edge, size_fn, size_ratio,
                                   min_edge, max_triangles)
    return DisplayMesh(xyz, uv, tri, domain.normal(uv), values)


def display_mesh_shape(shape, deflection=None, **kwargs):
    """Display meshes of every face of `shape` (list of DisplayMesh, one per
    face in ``shape.Faces`` order); `deflection` defaults to 1e-3 of the
    shape's diagonal, other keywords as :func:`display_mesh`."""
    faces = getattr(shape, "Faces", None)
    if faces is None:
        raise TypeError("display_mesh_shape needs a Part.Shape")
    if deflection is None:
        deflection = 1e-3 * (float(shape.BoundBox.DiagonalLength) or 1.0)
    return [display_mesh(f, deflection, **kwargs) for f in faces]
