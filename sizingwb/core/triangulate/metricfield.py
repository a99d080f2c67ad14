"""The surface metric sampled once on a uv grid, read back with plain floats.

The triangulator asks for the metric one point at a time; calling a batched
numpy metric on (1, 2) arrays costs tens of microseconds per call. Instead the
metric is evaluated once, batched, on an ``n x n`` grid over the uv bounds and
interpolated bilinearly in pure Python (a few microseconds, exact for a
constant or bilinear metric). Where E*G - F^2 vanishes (poles) the form is
regularised so that it stays positive definite; see ``MetricGrid``.
"""

import math

import numpy as np

__all__ = ["MetricGrid"]


class MetricGrid:
    """Bilinear interpolant of the first fundamental form (E, F, G) over uv.

    ``metric`` is the batched ``metric(uv (m, 2)) -> (m, 3)`` or None
    (identity); ``grid``, optional, the same on a tensor grid:
    ``grid(us, vs) -> (len(vs) * len(us), 3)`` in ``numpy.meshgrid(us, vs)``
    order (a surface that evaluates lines of the grid at once). ``bounds = (umin, umax, vmin, vmax)``. Queries outside the
    bounds are clamped to the border cells (the triangulator never asks far
    outside). ``regularise`` is the fraction of the largest eigenvalue added
    to both diagonal terms where the form is (nearly) singular, so that the
    uv -> metric map stays invertible at poles. ``uniform`` is True when the
    sampled form is constant (planes, cylinders).
    """

    def __init__(self, metric, bounds, n=65, regularise=1e-4, grid=None):
        umin, umax, vmin, vmax = (float(b) for b in bounds)
        if not (umax > umin and vmax > vmin):
            raise ValueError(f"degenerate uv bounds {bounds!r}")
        self.constant = metric is None
        self.u0, self.v0 = umin, vmin
        n = max(2, int(n))
        self.nx = self.ny = n
        self.du = (umax - umin) / (n - 1)
        self.dv = (vmax - vmin) / (n - 1)
        self.idu = 1.0 / self.du
        self.idv = 1.0 / self.dv
        if metric is None:
            efg = np.tile([1.0, 0.0, 1.0], (n * n, 1))
        else:
            us = np.linspace(umin, umax, n)
            vs = np.linspace(vmin, vmax, n)
            if grid is not None:
                efg = np.asarray(grid(us, vs), dtype=float)
            else:
                uu, vv = np.meshgrid(us, vs)  # row j = v index, column i = u index
                uv = np.column_stack([uu.ravel(), vv.ravel()])
                efg = np.asarray(metric(uv), dtype=float)
            if efg.shape != (n * n, 3):
                raise ValueError("metric(uv) must return an (m, 3) array "
                                 f"(E, F, G); got shape {efg.shape}")
            if not np.all(np.isfinite(efg)):
                raise ValueError("metric(uv) returned non-finite values")
            e, f, g = efg[:, 0], efg[:, 1], efg[:, 2]
            if np.any(e < 0) or np.any(g < 0):
                raise ValueError("metric(uv) returned negative E or G")
            lam = 0.5 * (e + g) + np.sqrt(0.25 * (e - g) ** 2 + f * f)
            if not np.all(lam > 0):
                raise ValueError("metric(uv) vanishes identically somewhere")
            det = e * g - f * f
            # Regularise only where the form is nearly singular (poles).
            weak = det < (regularise * lam) ** 2 * 4.0
            add = np.where(weak, regularise * lam, 0.0)
            efg = np.column_stack([e + add, f, g + add])
        #: the (n * n, 3) samples as an array, for whole-grid sums
        #: (``efg[:, 0]`` holds the same floats as ``E``)
        self.efg = efg
        self.E = efg[:, 0].tolist()
        self.F = efg[:, 1].tolist()
        self.G = efg[:, 2].tolist()
        self.scale = float(np.sqrt(np.max(efg[:, 0] + efg[:, 2])))
        # constant form (planes, cylinders): straight uv segments are then
        # geodesics and uv placement in the metric is exact
        spread = float(np.max(np.ptp(efg, axis=0)))
        self.uniform = spread <= 1e-9 * float(np.max(np.abs(efg)))
        if self.uniform and not self.constant:
            efg0 = (self.E[0], self.F[0], self.G[0])
            self.at = lambda u, v: efg0  # the hot path: skip the bilinear read

    def at(self, u, v):
        """(E, F, G) at uv point (u, v) as three Python floats."""
        if self.constant:
            return 1.0, 0.0, 1.0
        nx = self.nx
        fx = (u - self.u0) * self.idu
        fy = (v - self.v0) * self.idv
        i = int(fx)
        j = int(fy)
        if i < 0:
            i = 0
        elif i > nx - 2:
            i = nx - 2
        if j < 0:
            j = 0
        elif j > self.ny - 2:
            j = self.ny - 2
        tx = fx - i
        ty = fy - j
        if tx < 0.0:
            tx = 0.0
        elif tx > 1.0:
            tx = 1.0
        if ty < 0.0:
            ty = 0.0
        elif ty > 1.0:
            ty = 1.0
        k = j * nx + i
        w00 = (1.0 - tx) * (1.0 - ty)
        w10 = tx * (1.0 - ty)
        w01 = (1.0 - tx) * ty
        w11 = tx * ty
        k1 = k + nx
        E = self.E
        F = self.F
        G = self.G
        return (E[k] * w00 + E[k + 1] * w10 + E[k1] * w01 + E[k1 + 1] * w11,
                F[k] * w00 + F[k + 1] * w10 + F[k1] * w01 + F[k1 + 1] * w11,
                G[k] * w00 + G[k + 1] * w10 + G[k1] * w01 + G[k1 + 1] * w11)

    def at_many(self, uv):
        """(m, 3) array of (E, F, G) at the uv points (same interpolant)."""
        uv = np.asarray(uv, dtype=float)
        return np.array([self.at(float(u), float(v)) for u, v in uv])


def metric_length(e, f, g, du, dv):
    """Length sqrt(E du^2 + 2 F du dv + G dv^2) of a uv step in the metric."""
    q = e * du * du + 2.0 * f * du * dv + g * dv * dv
    return math.sqrt(q) if q > 0.0 else 0.0
