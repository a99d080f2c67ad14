"""Proximity sizes (core/sources/proximity.py): distances to polylines and
face widths, against oracles computed another way (dense resampling of the
segments, analytic distances of parallel lines and concentric circles)."""

import math

import numpy as np

from sizingwb.core.sources.proximity import (PROXIMITY_FACTOR, distances_to_polyline,
                                             face_widths, proximity_target)


def _dense(polyline, n=4000):
    """The polyline resampled at n points per segment (oracle)."""
    q = np.asarray(polyline, float)
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.concatenate([a + s * (b - a) for a, b in zip(q[:-1], q[1:])])


def test_distances_match_brute_force_on_random_polylines():
    rng = np.random.default_rng(3)
    for _ in range(5):
        poly = np.cumsum(rng.normal(size=(7, 3)), axis=0)
        pts = rng.normal(size=(40, 3)) * 3
        d = distances_to_polyline(pts, poly)
        oracle = np.linalg.norm(pts[:, None, :] - _dense(poly)[None, :, :], axis=2).min(axis=1)
        assert np.all(d <= oracle + 1e-12)
        np.testing.assert_allclose(d, oracle, atol=2e-3)


def test_feet_only_drops_points_beyond_the_ends():
    line = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    pts = np.array([[5.0, 1, 0], [-3.0, 4, 0], [12.0, 0, 1], [0.0, 2, 0]])
    d = distances_to_polyline(pts, line, feet_only=True)
    assert d[0] == 1.0
    assert np.isinf(d[1]) and np.isinf(d[2])
    assert d[3] == 2.0    # across from the end point itself: a foot (t = 0)
    np.testing.assert_allclose(distances_to_polyline(pts, line)[1:3], [5.0, math.sqrt(5)])


def test_strip_width_between_its_long_edges_only():
    """A 40 x 0.5 strip: the long edges are 0.5 apart along their length;
    the short end edges share vertices with both and are never compared."""
    w = 0.5
    corners = [(0, 0), (40, 0), (40, w), (0, w)]
    edges = []
    for a, b in zip(corners, corners[1:] + corners[:1]):
        t = np.linspace(0, 1, 17)[:, None]
        edges.append(np.c_[np.array(a) + t * (np.array(b) - np.array(a)), np.zeros(17)])
    ends = [(0, 1), (1, 2), (2, 3), (3, 0)]
    widths = face_widths(edges, edges, ends, limit=2.0)
    np.testing.assert_allclose(widths[0], w)
    np.testing.assert_allclose(widths[2], w)
    assert np.isinf(widths[1]).all() and np.isinf(widths[3]).all()
    # wider than the limit: not needed, not reported
    assert all(np.isinf(x).all() for x in face_widths(edges, edges, ends, limit=w))


def test_annulus_width_is_the_radial_gap():
    """A chamfer ring: two concentric circles (radii 10 and 10.4) with no
    shared vertex; their polylines from 2000 points, widths at 50 samples."""
    def circle(r, n):
        a = np.linspace(0, 2 * np.pi, n)
        return np.c_[r * np.cos(a), r * np.sin(a), np.zeros(n)]
    samples = [circle(10.0, 50), circle(10.4, 50)]
    polys = [circle(10.0, 2000), circle(10.4, 2000)]
    widths = face_widths(samples, polys, [(0, 0), (1, 1)], limit=3.0)
    for w in widths:
        np.testing.assert_allclose(w, 0.4, atol=1e-4)


def test_target_gives_twenty_degrees_for_facing_nodes_and_skips_slivers():
    w = np.array([0.5, 0.001])
    t = proximity_target(w, floor=0.05)
    assert t[0] == PROXIMITY_FACTOR * 0.5
    # facing nodes d apart across a strip w wide: right triangles of
    # smallest angle atan(w / d)
    assert math.degrees(math.atan(w[0] / t[0])) > 20.0
    assert np.isinf(t[1])
