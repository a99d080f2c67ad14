"""Robust geometric predicates in the plane (uv space).

``orient2d`` and ``incircle`` return a float whose *sign* is always exact:
a fast floating-point evaluation is accepted when it is larger than a
rigorous bound on its rounding error (Shewchuk 1997, the "A" bounds);
otherwise the determinant is recomputed exactly with Python integers on
the binary values of the floats.  The magnitude is only meaningful in
the filtered case; callers must rely on the sign alone.

The batched variants take numpy arrays and return arrays with the same
sign guarantee: only the few entries the filter cannot certify go through
the exact path.
"""

import numpy as np

_EPS = 2.0 ** -53
# Shewchuk's error bound coefficients for the first-stage filters.
_CCW_BOUND = (3.0 + 16.0 * _EPS) * _EPS
_ICC_BOUND = (10.0 + 96.0 * _EPS) * _EPS

__all__ = [
    "orient2d", "incircle", "orient2d_batch", "incircle_batch",
    "orient2d_exact", "incircle_exact",
]


def _as_integers(values):
    """Scale finite floats by one power of two so that all become integers.

    Returns the integers; the common scale factor is positive, so signs of
    homogeneous polynomials are preserved.
    """
    ratios = [float(v).as_integer_ratio() for v in values]
    den = max(d for _, d in ratios)  # all denominators are powers of two
    return [n * (den // d) for n, d in ratios]


def _sgn(d):
    return 1 if d > 0 else (-1 if d < 0 else 0)


def orient2d_exact(ax, ay, bx, by, cx, cy):
    """Exact sign (-1, 0, 1) of the orientation determinant of a, b, c."""
    # Two points sharing a coordinate (an axis-parallel edge, a point level
    # with a vertex: the usual degenerate cases) make the determinant a
    # product of two differences, and the sign of a float difference is
    # exact.  (NaN and inf go on to the integer path, which refuses them.)
    t = ax + ay + bx + by + cx + cy
    if t - t == 0.0:
        if ax == bx:
            return _sgn(ax - cx) * _sgn(by - ay)
        if ay == by:
            return _sgn(ay - cy) * _sgn(ax - bx)
        if cx == ax:
            return -_sgn(ay - cy) * _sgn(bx - ax)
        if cy == ay:
            return _sgn(ax - cx) * _sgn(by - ay)
        if cx == bx:
            return _sgn(ax - bx) * _sgn(by - cy)
        if cy == by:
            return -_sgn(ay - by) * _sgn(bx - cx)
    ax, ay, bx, by, cx, cy = _as_integers((ax, ay, bx, by, cx, cy))
    det = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (det > 0) - (det < 0)


def incircle_exact(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact sign (-1, 0, 1) of the incircle determinant of a, b, c, d."""
    ax, ay, bx, by, cx, cy, dx, dy = _as_integers(
        (ax, ay, bx, by, cx, cy, dx, dy))
    adx, ady = ax - dx, ay - dy
    bdx, bdy = bx - dx, by - dy
    cdx, cdy = cx - dx, cy - dy
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    det = (alift * (bdx * cdy - cdx * bdy)
           + blift * (cdx * ady - adx * cdy)
           + clift * (adx * bdy - bdx * ady))
    return (det > 0) - (det < 0)


def orient2d(ax, ay, bx, by, cx, cy):
    """Orientation of the triangle a, b, c (uv coordinates).

    Returns a float > 0 if a, b, c turn counter-clockwise, < 0 if clockwise
    and 0.0 if they are exactly collinear.  The sign is exact for all finite
    float input; the magnitude (twice the signed area) only when the fast
    path is certain.
    """
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    if abs(det) > _CCW_BOUND * (abs(detleft) + abs(detright)):
        return det
    return float(orient2d_exact(ax, ay, bx, by, cx, cy))


def incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """Position of d relative to the circle through a, b, c (uv).

    For a, b, c counter-clockwise: > 0 if d is strictly inside the circle,
    < 0 if strictly outside, 0.0 if exactly on it (the sign flips for a
    clockwise triangle).  Sign exact for all finite float input.
    """
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    bc = bdx * cdy - cdx * bdy
    ca = cdx * ady - adx * cdy
    ab = adx * bdy - bdx * ady
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    det = alift * bc + blift * ca + clift * ab
    permanent = ((abs(bdx * cdy) + abs(cdx * bdy)) * alift
                 + (abs(cdx * ady) + abs(adx * cdy)) * blift
                 + (abs(adx * bdy) + abs(bdx * ady)) * clift)
    if abs(det) > _ICC_BOUND * permanent:
        return det
    return float(incircle_exact(ax, ay, bx, by, cx, cy, dx, dy))


def _check_finite(*arrays):
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise ValueError("predicate input contains NaN or inf")


def orient2d_batch(ax, ay, bx, by, cx, cy):
    """Vectorised :func:`orient2d` over numpy arrays (broadcasting).

    Returns a float array with the exact sign of each determinant.
    """
    ax, ay, bx, by, cx, cy = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (ax, ay, bx, by, cx, cy)))
    detleft = (ax - cx) * (by - cy)
    detright = (ay - cy) * (bx - cx)
    det = detleft - detright
    # written as a negation so that NaN counts as unsure and is reported
    unsure = ~(np.abs(det) > _CCW_BOUND * (np.abs(detleft) + np.abs(detright)))
    if np.any(unsure):
        _check_finite(ax, ay, bx, by, cx, cy)
        det = det.copy()
        for i in zip(*np.nonzero(unsure)):
            det[i] = orient2d_exact(ax[i], ay[i], bx[i], by[i], cx[i], cy[i])
    return det


def incircle_batch(ax, ay, bx, by, cx, cy, dx, dy):
    """Vectorised :func:`incircle` over numpy arrays (broadcasting)."""
    ax, ay, bx, by, cx, cy, dx, dy = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (ax, ay, bx, by, cx, cy, dx, dy)))
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    alift = adx * adx + ady * ady
    blift = bdx * bdx + bdy * bdy
    clift = cdx * cdx + cdy * cdy
    det = (alift * (bdx * cdy - cdx * bdy) + blift * (cdx * ady - adx * cdy)
           + clift * (adx * bdy - bdx * ady))
    permanent = ((np.abs(bdx * cdy) + np.abs(cdx * bdy)) * alift
                 + (np.abs(cdx * ady) + np.abs(adx * cdy)) * blift
                 + (np.abs(adx * bdy) + np.abs(bdx * ady)) * clift)
    unsure = ~(np.abs(det) > _ICC_BOUND * permanent)
    if np.any(unsure):
        _check_finite(ax, ay, bx, by, cx, cy, dx, dy)
        det = det.copy()
        for i in zip(*np.nonzero(unsure)):
            det[i] = incircle_exact(ax[i], ay[i], bx[i], by[i], cx[i], cy[i],
                                    dx[i], dy[i])
    return det
