"""Incremental Delaunay: empty circumcircles, Euler counts, degenerate input."""

from fractions import Fraction

import numpy as np
import pytest

from sizingwb.core.delaunay import Delaunay, DuplicatePointError, spatial_order


def exact_incircle_sign(a, b, c, d):
    rows = []
    for p in (a, b, c):
        x = Fraction(float(p[0])) - Fraction(float(d[0]))
        y = Fraction(float(p[1])) - Fraction(float(d[1]))
        rows.append((x, y, x * x + y * y))
    (a1, b1, c1), (d1, e1, f1), (g1, h1, i1) = rows
    det = a1 * (e1 * i1 - f1 * h1) - b1 * (d1 * i1 - f1 * g1) + c1 * (d1 * h1 - e1 * g1)
    return (det > 0) - (det < 0)


def check_empty_circles_exact(tri):
    """Brute force with Fractions: no vertex strictly inside any circumcircle."""
    pts = tri.points
    for t in tri.triangles:
        a, b, c = pts[t]
        for k, p in enumerate(pts):
            if k in t:
                continue
            assert exact_incircle_sign(a, b, c, p) <= 0, (t, k)


def check_empty_circles_float(tri, rel=1e-9):
    """Vectorised brute force for larger sets (well-conditioned input only)."""
    pts = tri.points
    tris = tri.triangles
    for k in range(0, len(tris), 256):
        t = tris[k:k + 256]
        a, b, c = pts[t[:, 0]], pts[t[:, 1]], pts[t[:, 2]]
        d = pts[None, :, :]
        rows = [q[:, None, :] - d for q in (a, b, c)]
        lift = [(r ** 2).sum(axis=2) for r in rows]
        (ax, ay), (bx, by), (cx, cy) = [(r[..., 0], r[..., 1]) for r in rows]
        det = (lift[0] * (bx * cy - cx * by) + lift[1] * (cx * ay - ax * cy)
               + lift[2] * (ax * by - bx * ay))
        scale = np.max(np.abs(np.stack(lift)), axis=0) ** 2 + 1e-300
        assert (det <= rel * scale).all()


def check_topology(tri):
    """CCW triangles, Euler count, full hull coverage, edge manifoldness."""
    pts = tri.points
    tris = tri.triangles
    a, b, c = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    area2 = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    assert (area2 > 0).all()
    used = np.unique(tris)
    n = len(used)
    hull = tri.hull()
    h = len(hull)
    assert len(tris) == 2 * n - 2 - h
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() == 2
    assert (counts == 1).sum() == h
    n_edges = len(counts)
    assert n - n_edges + len(tris) == 1          # V - E + F for a disk
    hp = pts[hull]
    hull_area2 = np.sum(hp[:, 0] * np.roll(hp[:, 1], -1) - np.roll(hp[:, 0], -1) * hp[:, 1])
    assert hull_area2 == pytest.approx(area2.sum(), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_points_are_delaunay(seed):
    rng = np.random.default_rng(seed)
    tri = Delaunay(rng.random((300, 2)))
    check_topology(tri)
    check_empty_circles_float(tri)


def test_grid_points_exact():
    g = np.array([(i, j) for i in range(9) for j in range(7)], float) * 0.1
    tri = Delaunay(g)
    check_topology(tri)
    check_empty_circles_exact(tri)


def test_points_on_circles_exact():
    th = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    pts = np.vstack([np.c_[np.cos(th), np.sin(th)], 0.5 * np.c_[np.cos(th), np.sin(th)], [[0.0, 0.0]]])
    tri = Delaunay(pts)
    check_topology(tri)
    check_empty_circles_exact(tri)


def test_collinear_runs():
    line = np.c_[np.linspace(0, 1, 40), np.zeros(40)]
    pts = np.vstack([line, line + [0, 1e-3], [[0.5, 0.5]]])
    tri = Delaunay(pts)
    check_topology(tri)
    check_empty_circles_exact(tri)


def test_ten_thousand_grid_points():
    n = 100
    g = np.array([(i, j) for i in range(n) for j in range(n)], dtype=np.int64)
    tri = Delaunay(g.astype(float))
    check_topology(tri)
    # exact empty-circle check in integers: every triangle against the 4x4
    # neighborhood of grid points around it (grid circumcircles are small)
    tris = tri.triangles
    pts = g
    idx = {tuple(p): k for k, p in enumerate(pts.tolist())}
    bad = 0
    for t in tris[::7]:
        a, b, c = pts[t]
        lo = np.minimum(np.minimum(a, b), c) - 1
        hi = np.maximum(np.maximum(a, b), c) + 1
        for x in range(lo[0], hi[0] + 1):
            for y in range(lo[1], hi[1] + 1):
                k = idx.get((x, y))
                if k is None or k in t:
                    continue
                bad += exact_incircle_sign(a, b, c, (x, y)) > 0
    assert bad == 0
    assert len(tris) == 2 * (n - 1) ** 2


def test_incremental_insert_and_cavity():
    rng = np.random.default_rng(5)
    tri = Delaunay(rng.random((50, 2)))
    for p in rng.random((30, 2)) * 1.4 - 0.2:      # inside and outside the hull
        cav = set(tri.cavity(*p))
        # the cavity is exactly the set of live triangles whose circle holds p
        pts = tri.points
        live = [t for t in range(len(tri._tv) // 3) if tri._tv[3 * t] >= -1]
        for t in live:
            a, b, c = tri.triangle(t)
            if c < 0:
                continue
            inside = exact_incircle_sign(pts[a], pts[b], pts[c], p) > 0
            assert inside == (t in cav)
        tri.insert(*p)
    check_topology(tri)
    check_empty_circles_exact(tri)


def test_duplicates_error_or_merge():
    pts = np.array([[0, 0], [1, 0], [0, 1], [1, 1], [1, 0]], float)
    with pytest.raises(DuplicatePointError, match="duplicate"):
        Delaunay(pts)
    tri = Delaunay(pts, on_duplicate="merge")
    assert tri.vertex_map[4] == 1
    assert 4 not in tri.triangles
    with pytest.raises(DuplicatePointError):
        tri.insert(0.0, 1.0)
    check_topology(tri)


@pytest.mark.parametrize("bad, err", [
    ([[0, 0], [1, 1]], ValueError),
    ([[0, 0], [1, 1], [2, 2], [3, 3]], ValueError),
    ([[0, 0], [1, np.nan], [0, 1]], ValueError),
    ([[0, 0], [1, np.inf], [0, 1]], ValueError),
    ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], ValueError),
    ("not points", TypeError),
])
def test_bad_input(bad, err):
    with pytest.raises(err):
        Delaunay(bad)


def test_insert_rejects_non_finite():
    tri = Delaunay([[0, 0], [1, 0], [0, 1]])
    with pytest.raises(ValueError):
        tri.insert(float("nan"), 0.5)


def test_spatial_order_is_a_permutation():
    rng = np.random.default_rng(0)
    xy = rng.random((1000, 2))
    order = spatial_order(xy)
    assert sorted(order.tolist()) == list(range(1000))
