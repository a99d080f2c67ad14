"""Element quality and size-conformance measures of a triangle mesh.

Everything is vectorised numpy over world points ``xyz (n, 3)`` (or (n, 2))
and triangles ``(m, 3)`` of vertex indices. Angles are in degrees, lengths in
world units. ``gamma`` is the radius ratio ``2 r_in / R_circ`` (Gmsh's
"gamma"): 1 for an equilateral triangle, 0 for a degenerate one.

Topological checks (``edge_use_counts``, ``is_watertight``,
``is_consistently_oriented``, ``euler_characteristic``) need only the
triangles.
"""

import numpy as np

__all__ = [
    "self_intersections",
    "triangle_angles", "min_max_angles", "radius_ratio", "edges",
    "unique_edges", "edge_lengths", "size_conformance", "chordal_deviation",
    "histogram", "report", "edge_use_counts", "is_watertight",
    "is_consistently_oriented", "euler_characteristic",
]


def _points(points):
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"points must have shape (n, 2) or (n, 3), got {p.shape}")
    if p.shape[1] == 2:
        p = np.column_stack([p, np.zeros(len(p))])
    return p


def _triangles(triangles, n=None):
    t = np.asarray(triangles)
    if t.ndim != 2 or t.shape[1] != 3:
        raise ValueError(f"triangles must have shape (m, 3), got {t.shape}")
    if t.size and not np.issubdtype(t.dtype, np.integer):
        if not np.all(np.equal(np.mod(t, 1), 0)):
            raise TypeError("triangles must hold integer vertex indices")
        t = t.astype(np.int64)
    t = t.astype(np.int64, copy=False)
    if n is not None and t.size and (t.min() < 0 or t.max() >= n):
        raise ValueError("triangle vertex index out of range")
    return t


def _sides(points, triangles):
    p = _points(points)
    t = _triangles(triangles, len(p))
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    return a, b, c


def triangle_angles(points, triangles):
    """(m, 3) interior angles in degrees at the three vertices of each
    triangle (world space). A degenerate triangle gets NaN-free zeros/180s."""
    a, b, c = _sides(points, triangles)

    def angle(p, q, r):
        u = q - p
        w = r - p
        nu = np.linalg.norm(u, axis=1)
        nw = np.linalg.norm(w, axis=1)
        cross = np.linalg.norm(np.cross(u, w), axis=1)
        dot = np.einsum("ij,ij->i", u, w)
        ang = np.degrees(np.arctan2(cross, dot))
        return np.where((nu > 0) & (nw > 0), ang, 0.0)

    return np.column_stack([angle(a, b, c), angle(b, c, a), angle(c, a, b)])


def min_max_angles(points, triangles):
    """(min_angle, max_angle) per triangle, degrees, two (m,) arrays."""
    ang = triangle_angles(points, triangles)
    return ang.min(axis=1), ang.max(axis=1)


def radius_ratio(points, triangles):
    """(m,) radius ratio gamma = 2 r_in / R_circ (1 equilateral, 0 degenerate).

    With side lengths a, b, c and area A: r_in = 2A / (a + b + c),
    R_circ = abc / (4A), so gamma = 16 A^2 / (abc (a + b + c)).
    """
    a, b, c = _sides(points, triangles)
    la = np.linalg.norm(b - c, axis=1)
    lb = np.linalg.norm(c - a, axis=1)
    lc = np.linalg.norm(a - b, axis=1)
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)  # = 2A
    den = la * lb * lc * (la + lb + lc)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(den > 0, 4.0 * area2 ** 2 / np.where(den > 0, den, 1.0), 0.0)
    return np.clip(g, 0.0, 1.0)


def edges(triangles):
    """(3m, 2) directed edges (a->b, b->c, c->a) of the triangles."""
    t = _triangles(triangles)
    return np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])


def unique_edges(triangles):
    """(k, 2) undirected edges, each once, smaller index first, sorted."""
    e = np.sort(edges(triangles), axis=1)
    return np.unique(e, axis=0) if len(e) else e.reshape(0, 2)


def edge_lengths(points, edge_array):
    """(k,) world lengths of the (k, 2) edges."""
    p = _points(points)
    e = np.asarray(edge_array, dtype=np.int64)
    return np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1)


def size_conformance(points, triangles, target, uv=None):
    """(k,) ratio world edge length / target size at the edge midpoint, over
    the unique edges (also returned, second).

    ``target``: a (k,) array of sizes at the midpoints of
    ``unique_edges(triangles)``, or a callable. A callable gets the midpoints
    in uv as an (k, 2) array when ``uv`` (the (n, 2) parameters) is given,
    otherwise the world midpoints (k, 3); it returns (k,) sizes.
    """
    e = unique_edges(triangles)
    length = edge_lengths(points, e)
    if callable(target):
        base = _points(points) if uv is None else np.asarray(uv, dtype=float)
        mid = 0.5 * (base[e[:, 0]] + base[e[:, 1]])
        h = np.asarray(target(mid), dtype=float).reshape(-1)
    else:
        h = np.asarray(target, dtype=float).reshape(-1)
    if h.shape != (len(e),):
        raise ValueError(f"target must give one size per unique edge ({len(e)})")
    if np.any(~(h > 0)):
        raise ValueError("target sizes must be > 0")
    return length / h, e


def chordal_deviation(points, triangles, surface):
    """(m,) distance from each triangle's world centroid to the surface.

    ``surface``: (m, 3) surface points (e.g. the surface point at each
    triangle's uv centroid) or a callable taking the (m, 3) world centroids
    and returning (m, 3) surface points.
    """
    a, b, c = _sides(points, triangles)
    cen = (a + b + c) / 3.0
    s = surface(cen) if callable(surface) else surface
    s = np.asarray(s, dtype=float)
    if s.shape != cen.shape:
        raise ValueError(f"surface points must have shape {cen.shape}")
    return np.linalg.norm(cen - s, axis=1)


def histogram(values, bins=10, range=None):
    """(counts, edges) of ``values`` (numpy.histogram, NaNs dropped)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return np.histogram(v, bins=bins, range=range)


def _summary(v, worst="low", n_worst=10):
    v = np.asarray(v, dtype=float)
    if v.size == 0:
        return dict(min=np.nan, max=np.nan, mean=np.nan, p1=np.nan, p5=np.nan,
                    p50=np.nan, p95=np.nan, p99=np.nan, worst=[])
    order = np.argsort(v if worst == "low" else -v, kind="stable")
    p = np.percentile(v, [1, 5, 50, 95, 99])
    return dict(min=float(v.min()), max=float(v.max()), mean=float(v.mean()),
                p1=float(p[0]), p5=float(p[1]), p50=float(p[2]),
                p95=float(p[3]), p99=float(p[4]),
                worst=[int(i) for i in order[:n_worst]])


def report(points, triangles, target=None, uv=None, surface=None, chordal=None,
           exclude=None, min_angle_threshold=20.0, conformance_band=(0.7, 1.4),
           n_worst=10, bins=10):
    """Quality report (a dict of plain floats, lists and ints).

    Keys: ``n_triangles``, ``min_angle``, ``max_angle``, ``gamma`` (each a
    summary dict: min, max, mean, p1, p5, p50, p95, p99, worst = indices of the
    worst triangles), ``frac_min_angle_ok`` (fraction of triangles with min
    angle >= ``min_angle_threshold``), histograms ``hist_*`` as [counts,
    bin edges] (min angle over [0, 60] deg, max angle over [60, 180] deg,
    gamma over [0, 1], size ratio over [0, 2], chordal over its range); with ``target`` (see
    :func:`size_conformance`): ``size_ratio`` summary over unique edges and
    ``frac_size_ok`` (fraction within ``conformance_band``); with ``surface``
    (see :func:`chordal_deviation`) or ``chordal`` (the (m,) centroid to
    surface distances, world, computed by the caller): ``chordal`` summary.
    ``exclude``: a
    boolean mask or index array of triangles to leave out of the element
    statistics (e.g. the necessary zero-area triangles at poles); indices in
    ``worst`` still refer to the full triangle array.
    """
    t = _triangles(triangles, len(_points(points)))
    keep = np.ones(len(t), dtype=bool)
    if exclude is not None:
        ex = np.asarray(exclude)
        if ex.dtype == bool:
            if ex.shape != (len(t),):
                raise ValueError("exclude mask must have one entry per triangle")
            keep &= ~ex
        else:
            keep[ex.astype(np.int64)] = False
    idx = np.nonzero(keep)[0]
    mn, mx = min_max_angles(points, t[idx])
    g = radius_ratio(points, t[idx])

    def remap(s):
        s["worst"] = [int(idx[i]) for i in s["worst"]]
        return s

    out = dict(n_triangles=int(len(t)), n_measured=int(len(idx)))
    out["min_angle"] = remap(_summary(mn, "low", n_worst))
    out["max_angle"] = remap(_summary(mx, "high", n_worst))
    out["gamma"] = remap(_summary(g, "low", n_worst))
    out["frac_min_angle_ok"] = float(np.mean(mn >= min_angle_threshold)) if len(mn) else np.nan
    out["hist_min_angle"] = [a.tolist() for a in histogram(mn, bins, (0.0, 60.0))]
    out["hist_max_angle"] = [a.tolist() for a in histogram(mx, bins, (60.0, 180.0))]
    out["hist_gamma"] = [a.tolist() for a in histogram(g, bins, (0.0, 1.0))]
    if target is not None:
        ratio, _ = size_conformance(points, t, target, uv=uv)
        lo, hi = conformance_band
        s = _summary(ratio, "high", n_worst)
        s["worst_edges"] = s.pop("worst")
        out["size_ratio"] = s
        out["frac_size_ok"] = float(np.mean((ratio >= lo) & (ratio <= hi))) if len(ratio) else np.nan
        out["hist_size_ratio"] = [a.tolist() for a in histogram(ratio, bins, (0.0, 2.0))]
    if chordal is not None:
        dev = np.asarray(chordal, dtype=float).reshape(-1)
        if dev.shape != (len(t),):
            raise ValueError("chordal must hold one distance per triangle")
    elif surface is not None:
        dev = chordal_deviation(points, t, surface)
    if chordal is not None or surface is not None:
        out["chordal"] = _summary(dev, "high", n_worst)
        out["hist_chordal"] = [a.tolist() for a in histogram(dev, bins)]
    return out


# ------------------------------------------------------------------ topology
def edge_use_counts(triangles):
    """(edges (k, 2) undirected, counts (k,)): how many triangles use each."""
    e = np.sort(edges(triangles), axis=1)
    if len(e) == 0:
        return e.reshape(0, 2), np.zeros(0, dtype=np.int64)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    return uniq, counts


def is_watertight(triangles):
    """True when every edge is used by exactly two triangles (closed)."""
    _, c = edge_use_counts(triangles)
    return bool(len(c) > 0 and np.all(c == 2))


def is_consistently_oriented(triangles):
    """True when no directed edge occurs twice (neighbors traverse their
    shared edge in opposite directions) and no edge has > 2 triangles."""
    d = edges(triangles)
    if len(d) == 0:
        return True
    if len(np.unique(d, axis=0)) != len(d):
        return False
    _, c = edge_use_counts(triangles)
    return bool(np.all(c <= 2))


def euler_characteristic(triangles, n_vertices=None):
    """V - E + F with V the number of vertices used (or ``n_vertices``)."""
    t = _triangles(triangles)
    v = len(np.unique(t)) if n_vertices is None else int(n_vertices)
    return int(v - len(unique_edges(t)) + len(t))


def _segments_cross(p0, p1, a, b, c, eps=1e-9):
    """(k,) True where segment p0-p1 crosses the interior of triangle a-b-c
    (Moller-Trumbore; parameters strictly inside by ``eps``, so touching at
    a shared vertex or edge does not count).  A segment in the triangle's
    plane (the sine of its angle to the plane below ``eps``) does not cross
    it: its u, v, t would be ratios of round-off (two coplanar triangles of
    one planar face sharing a vertex came out crossing, 9 % of random
    placements)."""
    e1, e2, d = b - a, c - a, p1 - p0
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    # |det| = |d| |e1 x e2| sin(angle of d to the plane)
    scale = np.linalg.norm(d, axis=1) * np.linalg.norm(np.cross(e1, e2), axis=1)
    ok = (np.abs(det) > eps * scale) & (np.abs(det) > 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return ok & (u > eps) & (v > eps) & (u + v < 1 - eps) & (t > eps) & (t < 1 - eps)


def self_intersections(points, triangles, max_pairs=5000000):
    """Pairs (k, 2) of triangle indices (i < j) whose world triangles cross:
    an edge of one passes through the interior of the other.  Triangles
    sharing an edge are not tested (a fold there is no crossing); triangles
    sharing one vertex are, away from that vertex.  Candidates come from
    overlapping bounding boxes (a sweep along x); raises ValueError beyond
    ``max_pairs`` candidates."""
    p = _points(points)
    t = _triangles(triangles, len(p))
    if not len(t):
        return np.zeros((0, 2), dtype=np.int64)
    tp = p[t]
    lo, hi = tp.min(axis=1), tp.max(axis=1)
    pad = 1e-12 * max(1.0, float(np.abs(p).max()))
    lo, hi = lo - pad, hi + pad
    order = np.argsort(lo[:, 0], kind="stable")
    lo_x = lo[order, 0]
    end = np.searchsorted(lo_x, hi[order, 0], side="right")
    firsts, seconds = [], []
    total = 0
    for k in range(len(order)):
        cand = order[k + 1:end[k]]
        if not len(cand):
            continue
        i = order[k]
        keep = np.all(lo[cand] <= hi[i], axis=1) & np.all(hi[cand] >= lo[i], axis=1)
        cand = cand[keep]
        total += len(cand)
        if total > max_pairs:
            raise ValueError("self_intersections: more than %d candidate pairs" % max_pairs)
        firsts.append(np.full(len(cand), i, dtype=np.int64))
        seconds.append(cand)
    if not firsts:
        return np.zeros((0, 2), dtype=np.int64)
    pr = np.column_stack([np.concatenate(firsts), np.concatenate(seconds)])
    A, B = t[pr[:, 0]], t[pr[:, 1]]
    shared = (A[:, :, None] == B[:, None, :]).any(axis=2).sum(axis=1)
    pr, A, B = pr[shared < 2], A[shared < 2], B[shared < 2]
    hit = np.zeros(len(pr), dtype=bool)
    for X, Y in ((A, B), (B, A)):
        for k in range(3):
            hit |= _segments_cross(p[X[:, k]], p[X[:, (k + 1) % 3]],
                                   p[Y[:, 0]], p[Y[:, 1]], p[Y[:, 2]])
    out = np.sort(pr[hit], axis=1)
    return out[np.lexsort((out[:, 1], out[:, 0]))]
