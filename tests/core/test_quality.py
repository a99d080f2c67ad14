"""Tests of sizingwb.core.quality against closed forms and independent
computations (law of cosines, Heron's formula)."""

import math

import numpy as np
import pytest

from sizingwb.core import quality as Q

EQ = np.array([[0, 0, 0], [1, 0, 0], [0.5, math.sqrt(3) / 2, 0]])
RIGHT = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]])
TRI = np.array([[0, 1, 2]])


def test_equilateral_and_right_isosceles():
    ang = Q.triangle_angles(EQ, TRI)
    assert np.allclose(ang, 60.0)
    assert Q.radius_ratio(EQ, TRI)[0] == pytest.approx(1.0)
    mn, mx = Q.min_max_angles(RIGHT, TRI)
    assert mn[0] == pytest.approx(45.0) and mx[0] == pytest.approx(90.0)
    # r = (a + b - c) / 2, R = c / 2 for a right triangle
    r, R = (2 - math.sqrt(2)) / 2, math.sqrt(2) / 2
    assert Q.radius_ratio(RIGHT, TRI)[0] == pytest.approx(2 * r / R)


def test_degenerate_triangles():
    p = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0]])
    t = np.array([[0, 1, 2], [0, 1, 3]])
    assert np.all(Q.radius_ratio(p, t) == 0.0)
    mn, _ = Q.min_max_angles(p, t)
    assert np.all(mn == 0.0)


def test_random_triangles_against_law_of_cosines_and_heron():
    rng = np.random.default_rng(7)
    p = rng.normal(size=(300, 3))
    t = np.arange(300).reshape(100, 3)
    ang = Q.triangle_angles(p, t)
    assert np.allclose(ang.sum(axis=1), 180.0)
    a = np.linalg.norm(p[t[:, 1]] - p[t[:, 2]], axis=1)
    b = np.linalg.norm(p[t[:, 2]] - p[t[:, 0]], axis=1)
    c = np.linalg.norm(p[t[:, 0]] - p[t[:, 1]], axis=1)
    alpha = np.degrees(np.arccos((b * b + c * c - a * a) / (2 * b * c)))
    assert np.allclose(ang[:, 0], alpha, atol=1e-8)
    s = 0.5 * (a + b + c)
    area = np.sqrt(s * (s - a) * (s - b) * (s - c))
    gamma = 2 * (area / s) / (a * b * c / (4 * area))
    assert np.allclose(Q.radius_ratio(p, t), gamma)
    # 2-D points work the same as z = 0
    assert np.allclose(Q.radius_ratio(p[:, :2], t),
                       Q.radius_ratio(np.column_stack([p[:, :2], 0 * p[:, 0]]), t))


def test_size_conformance_array_and_callable():
    # unit square split in two: edges 1, 1, 1, 1 and sqrt(2)
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    e = Q.unique_edges(t)
    assert len(e) == 5
    ratio, e2 = Q.size_conformance(p, t, np.full(5, 2.0))
    assert np.array_equal(e, e2)
    assert sorted(ratio.tolist()) == pytest.approx([0.5] * 4 + [math.sqrt(2) / 2])
    uv = p[:, :2] * 10.0  # the callable gets uv midpoints when uv is given
    seen = []

    def target(mid):
        seen.append(mid.copy())
        return np.ones(len(mid))

    ratio, _ = Q.size_conformance(p, t, target, uv=uv)
    assert seen[0].shape == (5, 2) and seen[0].max() == pytest.approx(10.0)
    with pytest.raises(ValueError):
        Q.size_conformance(p, t, np.ones(3))
    with pytest.raises(ValueError):
        Q.size_conformance(p, t, np.zeros(5))


def test_chordal_deviation_on_a_sphere():
    # a flat triangle with vertices on the unit sphere: the centroid's
    # distance to the sphere is 1 - |centroid|
    p = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    proj = lambda c: c / np.linalg.norm(c, axis=1)[:, None]
    dev = Q.chordal_deviation(p, TRI, proj)
    assert dev[0] == pytest.approx(1 - 1 / math.sqrt(3))
    dev2 = Q.chordal_deviation(p, TRI, np.array([[1, 1, 1]]) / math.sqrt(3))
    assert dev2[0] == pytest.approx(dev[0])
    with pytest.raises(ValueError):
        Q.chordal_deviation(p, TRI, np.zeros((2, 3)))


def test_report_fractions_and_worst():
    # one good and one sliver triangle
    p = np.array([[0, 0, 0], [1, 0, 0], [0.5, 0.866, 0], [0.5, 0.01, 0]], float)
    t = np.array([[0, 1, 2], [0, 1, 3]])
    rep = Q.report(p, t, target=np.ones(len(Q.unique_edges(t))))
    assert rep["n_triangles"] == 2
    assert rep["frac_min_angle_ok"] == pytest.approx(0.5)
    assert rep["min_angle"]["worst"][0] == 1
    assert rep["gamma"]["worst"][0] == 1
    assert rep["gamma"]["mean"] == pytest.approx(np.mean(Q.radius_ratio(p, t)))
    # edges: three of about length 1 (in the band), two of about 0.5 (out)
    ln = [np.linalg.norm(p[a] - p[b]) for a, b in Q.unique_edges(t)]
    assert rep["frac_size_ok"] == pytest.approx(np.mean([0.7 <= x <= 1.4 for x in ln]))
    assert rep["frac_size_ok"] == pytest.approx(0.6)
    assert sum(rep["hist_min_angle"][0]) == 2
    # max angles: about 60 deg (first bin) and 177.7 deg (last bin)
    counts, edges = rep["hist_max_angle"]
    assert edges[0] == 60.0 and edges[-1] == 180.0
    assert counts[0] == 1 and counts[-1] == 1 and sum(counts) == 2
    counts, edges = rep["hist_gamma"]
    assert sum(counts) == 2 and counts[-1] == 1 and counts[0] == 1
    ex = Q.report(p, t, exclude=np.array([False, True]))
    assert ex["n_measured"] == 1 and ex["frac_min_angle_ok"] == 1.0
    with pytest.raises(ValueError):
        Q.report(p, np.array([[0, 1, 7]]))


def tetrahedron():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    t = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    return p, t


def test_topology_checks():
    p, t = tetrahedron()
    edges, counts = Q.edge_use_counts(t)
    assert len(edges) == 6 and np.all(counts == 2)
    assert Q.is_watertight(t)
    assert Q.is_consistently_oriented(t)
    assert Q.euler_characteristic(t) == 2
    flipped = t.copy()
    flipped[0] = flipped[0, ::-1]
    assert Q.is_watertight(flipped) and not Q.is_consistently_oriented(flipped)
    open_ = t[:3]
    assert not Q.is_watertight(open_)
    assert Q.euler_characteristic(open_) == 1
    # outward orientation: positive enclosed volume
    v = np.einsum("ij,ij->i", p[t[:, 0]], np.cross(p[t[:, 1]], p[t[:, 2]])).sum() / 6
    assert v == pytest.approx(1 / 6)


def test_bad_shapes_raise():
    with pytest.raises(ValueError):
        Q.radius_ratio(np.zeros((3, 4)), TRI)
    with pytest.raises(ValueError):
        Q.radius_ratio(EQ, np.array([0, 1, 2]))
    with pytest.raises(TypeError):
        Q.radius_ratio(EQ, np.array([[0.5, 1, 2]]))


def test_self_intersections_finds_crossings_and_only_them():
    """Oracle: hand-made configurations.  A triangle through another's
    interior is one pair; a closed octahedron, two triangles sharing an edge
    (even folded flat onto each other) and two touching at a vertex are
    none; a triangle sharing a vertex with another but crossing it away from
    that vertex is one."""
    oct_p = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                     dtype=float)
    oct_t = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                      [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    assert len(Q.self_intersections(oct_p, oct_t)) == 0
    # a vertical triangle piercing a horizontal one
    p = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],
                  [0.5, 0.5, -1], [0.6, 0.5, 1], [0.5, 0.6, 1]], dtype=float)
    assert Q.self_intersections(p, np.array([[0, 1, 2], [3, 4, 5]])).tolist() == [[0, 1]]
    # folded flat over a shared edge: no crossing reported
    p2 = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, 0.8, 0]], dtype=float)
    assert len(Q.self_intersections(p2, np.array([[0, 1, 2], [0, 1, 3]]))) == 0
    # touching at a vertex only
    p3 = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [-1, 0, 0.5], [0, -1, 0.5]], dtype=float)
    assert len(Q.self_intersections(p3, np.array([[0, 1, 2], [0, 3, 4]]))) == 0
    # sharing vertex 0, but its opposite edge passes through the other
    p4 = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [1, 0.5, -1], [0.5, 1, 1]], dtype=float)
    assert Q.self_intersections(p4, np.array([[0, 1, 2], [0, 3, 4]])).tolist() == [[0, 1]]
    # octahedron plus the piercing pair, indices shifted: only that pair
    big_p = np.vstack([oct_p, p + 10.0])
    big_t = np.vstack([oct_t, np.array([[0, 1, 2], [3, 4, 5]]) + 6])
    assert Q.self_intersections(big_p, big_t).tolist() == [[8, 9]]


def test_self_intersections_ignore_coplanar_neighbors_at_a_vertex():
    """Two triangles of one plane sharing a vertex, side by side (their
    wedges at the vertex apart: no overlap, by construction in 2D), placed
    by random rotations, scales and shifts: never a crossing.  A segment in
    a triangle's plane gave u, v, t from round-off (the spring's planar
    Face5 was named as crossing itself).  The same pair with one triangle
    tilted through the other stays a crossing."""
    rng = np.random.default_rng(0)
    flat = np.array([[0.0, 0.0], [1.3959, 0.0], [0.8545, 1.3992],
                     [-0.0003, 2.1616], [-0.2458, 1.0706]])
    t = np.array([[0, 1, 2], [3, 4, 2]])
    for _ in range(200):
        rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        s, shift = rng.uniform(0.1, 100.0), rng.normal(size=3) * 50.0
        p = np.column_stack([flat, np.zeros(5)]) @ rot.T * s + shift
        assert len(Q.self_intersections(p, t)) == 0
        # a vertical triangle through the first one's interior, sharing
        # nothing: still found at every placement
        pierce = np.array([[0.8, 0.3, -1.0], [0.9, 0.4, 1.0], [0.7, 0.5, 1.0]]) @ rot.T * s + shift
        both = np.vstack([p, pierce])
        assert Q.self_intersections(both, np.array([[0, 1, 2], [5, 6, 7]])).tolist() == [[0, 1]]
