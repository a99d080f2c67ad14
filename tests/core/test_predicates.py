"""Robust predicates: exact signs where naive floating point fails."""

from fractions import Fraction

import numpy as np
import pytest

from sizingwb.core.predicates import (incircle, incircle_batch, orient2d,
                                      orient2d_batch)


def orient_oracle(ax, ay, bx, by, cx, cy):
    ax, ay, bx, by, cx, cy = map(Fraction, (ax, ay, bx, by, cx, cy))
    d = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (d > 0) - (d < 0)


def incircle_oracle(ax, ay, bx, by, cx, cy, dx, dy):
    pts = [tuple(map(Fraction, p)) for p in ((ax, ay), (bx, by), (cx, cy))]
    dx, dy = Fraction(dx), Fraction(dy)
    rows = [(x - dx, y - dy, (x - dx) ** 2 + (y - dy) ** 2) for x, y in pts]
    (a, b, c), (d, e, f), (g, h, i) = rows
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    return (det > 0) - (det < 0)


def naive_orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def near_collinear_cases():
    """Kettner et al.'s classroom example: tiny perturbations of (0.5, 0.5)."""
    cases = []
    b, c = (12.0, 12.0), (24.0, 24.0)
    ulp = 2.0 ** -53
    for i in range(64):
        for j in range(64):
            cases.append((0.5 + i * ulp, 0.5 + j * ulp) + b + c)
    return cases


def test_orient2d_exact_on_near_collinear_points():
    cases = near_collinear_cases()
    wrong_naive = 0
    for case in cases:
        truth = orient_oracle(*case)
        assert np.sign(orient2d(*case)) == truth
        wrong_naive += np.sign(naive_orient(*case)) != truth
    # the test is meaningful only if naive evaluation does fail here
    assert wrong_naive > 100


def test_orient2d_exactly_collinear_is_zero():
    assert orient2d(0.1, 0.1, 0.3, 0.3, 0.7, 0.7) == orient_oracle(0.1, 0.1, 0.3, 0.3, 0.7, 0.7)
    assert orient2d(0.0, 0.0, 1.0, 1.0, 2.0, 2.0) == 0.0
    assert orient2d(1e300, 0.0, -1e300, 0.0, 0.0, 0.0) == 0.0
    assert orient2d(0.0, 0.0, 1.0, 0.0, 0.0, 1.0) > 0
    assert orient2d(0.0, 0.0, 0.0, 1.0, 1.0, 0.0) < 0


def test_incircle_exact_on_cocircular_and_near_cocircular_points():
    # exactly cocircular: unit-circle points with exact binary coordinates
    assert incircle(1.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0, -1.0) == 0.0
    assert incircle(0.0, 0.0, 4.0, 0.0, 4.0, 4.0, 0.0, 4.0) == 0.0  # square
    rng = np.random.default_rng(0)
    wrong_naive = 0
    for _ in range(3000):
        t = rng.random(3) * 2 * np.pi
        pts = [(np.cos(a), np.sin(a)) for a in np.sort(t)]
        a = rng.random() * 2 * np.pi
        d = (np.cos(a) * (1 + rng.integers(-3, 4) * 2.0 ** -52), np.sin(a))
        args = [c for p in pts for c in p] + list(d)
        truth = incircle_oracle(*args)
        assert np.sign(incircle(*args)) == truth
        ax, ay, bx, by, cx, cy, dx, dy = args
        naive = np.linalg.det(np.array([
            [ax - dx, ay - dy, (ax - dx) ** 2 + (ay - dy) ** 2],
            [bx - dx, by - dy, (bx - dx) ** 2 + (by - dy) ** 2],
            [cx - dx, cy - dy, (cx - dx) ** 2 + (cy - dy) ** 2]]))
        wrong_naive += np.sign(naive) != truth
    assert wrong_naive > 0


def test_batch_predicates_agree_with_scalar():
    cases = np.array(near_collinear_cases()[:500])
    got = np.sign(orient2d_batch(*cases.T))
    want = [orient_oracle(*c) for c in cases]
    assert list(got) == want
    rng = np.random.default_rng(1)
    grid = rng.integers(0, 4, size=(2000, 8)).astype(float) * 0.25
    got = np.sign(incircle_batch(*grid.T))
    want = [incircle_oracle(*c) for c in grid]
    assert list(got) == want
    assert (got == 0).sum() > 50   # many exactly cocircular on a grid


def test_predicates_reject_nan_in_exact_path():
    with pytest.raises(ValueError):
        orient2d(float("nan"), 0.0, 1.0, 0.0, 2.0, 0.0)
    with pytest.raises(ValueError):
        orient2d_batch(np.array([np.nan]), 0.0, 1.0, 0.0, 2.0, 0.0)
