"""6-node triangles: shape-function derivatives and the scaled Jacobian."""

import numpy as np

from sizingwb.core import quadratic as qd


def _tria6(corners, bulge=None):
    """(1, 6, 3) element with midside nodes at the chord midpoints, each
    moved by ``bulge[k]`` (a 3-vector) when given (edges 12, 23, 31)."""
    c = np.asarray(corners, dtype=float)
    mids = np.array([(c[0] + c[1]) / 2, (c[1] + c[2]) / 2, (c[2] + c[0]) / 2])
    if bulge is not None:
        mids = mids + np.asarray(bulge, dtype=float)
    return np.vstack([c, mids])[None]


def test_derivatives_sum_to_zero_and_reproduce_a_quadratic_field():
    rng = np.random.default_rng(1)
    s = rng.random((50, 2)) * 0.5
    dxi, deta = qd.shape_derivatives(s[:, 0], s[:, 1])
    assert np.allclose(dxi.sum(axis=1), 0) and np.allclose(deta.sum(axis=1), 0)
    # the field f = 1 + 2 xi - eta + 3 xi^2 + xi eta at the six nodes,
    # differentiated exactly
    nodes = np.array([(0, 0), (1, 0), (0, 1), (0.5, 0), (0.5, 0.5), (0, 0.5)])
    f = lambda x, y: 1 + 2 * x - y + 3 * x * x + x * y  # noqa: E731
    fn = f(nodes[:, 0], nodes[:, 1])
    assert np.allclose(dxi @ fn, 2 + 6 * s[:, 0] + s[:, 1])
    assert np.allclose(deta @ fn, -1 + s[:, 0])


def test_straight_element_has_constant_jacobian_twice_its_area():
    p6 = _tria6([(0, 0, 0), (3, 0, 1), (0, 2, 0.5)])
    area = 0.5 * np.linalg.norm(np.cross(p6[0, 1] - p6[0, 0], p6[0, 2] - p6[0, 0]))
    j = qd.jacobians(p6)
    assert np.allclose(j, 2 * area)
    assert np.allclose(qd.scaled_jacobian(p6), 1.0)


def test_jacobian_integrates_to_the_area_of_a_curved_element():
    # edge 12 bulged outward by b: the parabolic segment adds 2/3 chord b
    b, chord = 0.3, 2.0
    p6 = _tria6([(0, 0, 0), (chord, 0, 0), (0, 2, 0)], bulge=[(0, -b, 0), (0, 0, 0), (0, 0, 0)])
    # exact for a quadratic integrand: the 3-point edge-midpoint rule
    mid = np.array([(0.5, 0.0), (0.5, 0.5), (0.0, 0.5)])
    area = qd.jacobians(p6, mid).mean() * 0.5
    assert abs(area - (0.5 * chord * 2 + 2.0 / 3.0 * chord * b)) < 1e-12
    sj = qd.scaled_jacobian(p6)[0]
    assert 0 < sj < 1


def test_folded_element_is_flagged_inverted():
    corners = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    # midside node 12 pushed past the opposite corner: the element folds
    bad = _tria6(corners, bulge=[(0, 1.2, 0), (0, 0, 0), (0, 0, 0)])
    good = _tria6(corners, bulge=[(0, 0.1, 0), (0, 0, 0), (0, 0, 0)])
    sj = qd.scaled_jacobian(np.vstack([bad, good]))
    assert sj[0] <= 0 < sj[1] < 1


def test_lattice_has_the_corners_and_midsides():
    s = qd.sample_points(4)
    assert len(s) == 15
    for p in [(0, 0), (1, 0), (0, 1), (0.5, 0), (0.5, 0.5), (0, 0.5)]:
        assert np.min(np.linalg.norm(s - p, axis=1)) < 1e-12
