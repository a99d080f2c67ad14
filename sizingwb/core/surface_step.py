"""One damped Gauss-Newton step towards the foot of the perpendicular from
world points to a parametric surface (pure numpy)."""

import numpy as np

__all__ = ["gauss_newton_step"]


def gauss_newton_step(su, sv, r):
    """(m, 2) uv steps minimising |r - su du - sv dv| for each row: the
    first derivatives su, sv (m, 3) of the surface and the residuals
    r = target - point (m, 3), world units.  The normal equations are damped
    by 1e-9 of the metric's trace (degenerate metrics at poles); a step
    that is not finite is 0."""
    e = np.einsum("ij,ij->i", su, su)
    f = np.einsum("ij,ij->i", su, sv)
    g = np.einsum("ij,ij->i", sv, sv)
    a = np.einsum("ij,ij->i", su, r)
    b = np.einsum("ij,ij->i", sv, r)
    lam = 1e-9 * (e + g) + 1e-300
    det = (e + lam) * (g + lam) - f * f
    with np.errstate(divide="ignore", invalid="ignore"):
        du = ((g + lam) * a - f * b) / det
        dv = ((e + lam) * b - f * a) / det
    step = np.column_stack([du, dv])
    step[~np.isfinite(step).all(axis=1)] = 0.0
    return step
