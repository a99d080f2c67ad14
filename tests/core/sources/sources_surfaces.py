"""Analytic test surfaces (uv -> world) with hand-written derivatives.

Each factory returns a ``Surface`` whose normal and metric come from the
analytic partial derivatives x_u, x_v, plus the exact facts a test checks
against (radii, principal curvatures).  Independent of the code under test.
"""

import numpy as np

from sizingwb.core.sources import Surface


def _from_partials(point, xu, xv):
    """A Surface from callables uv -> point, x_u, x_v (each (m, 3))."""
    def normal(uv):
        uv = np.asarray(uv, dtype=float)
        n = np.cross(xu(uv), xv(uv))
        return n / np.linalg.norm(n, axis=1)[:, None]

    def metric(uv):
        uv = np.asarray(uv, dtype=float)
        a, b = xu(uv), xv(uv)
        return np.column_stack([(a * a).sum(1), (a * b).sum(1), (b * b).sum(1)])

    def xyz(uv):
        return point(np.asarray(uv, dtype=float))

    return Surface(xyz, normal, metric)


def plane(scale_u=1.0, scale_v=1.0):
    """x = (su u, sv v, 0): a plane with a stretched parametrisation."""
    def point(uv):
        return np.column_stack([scale_u * uv[:, 0], scale_v * uv[:, 1], np.zeros(len(uv))])

    def xu(uv):
        return np.tile([scale_u, 0.0, 0.0], (len(uv), 1))

    def xv(uv):
        return np.tile([0.0, scale_v, 0.0], (len(uv), 1))
    return _from_partials(point, xu, xv)


def cylinder(r):
    """u = angle (rad), v = height: x = (r cos u, r sin u, v); radius r."""
    def point(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([r * np.cos(u), r * np.sin(u), v])

    def xu(uv):
        u = uv[:, 0]
        return np.column_stack([-r * np.sin(u), r * np.cos(u), np.zeros(len(u))])

    def xv(uv):
        return np.tile([0.0, 0.0, 1.0], (len(uv), 1))
    return _from_partials(point, xu, xv)


def sphere(r):
    """u = longitude, v = latitude (rad): radius r (keep |v| < pi/2)."""
    def point(uv):
        u, v = uv[:, 0], uv[:, 1]
        return r * np.column_stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)])

    def xu(uv):
        u, v = uv[:, 0], uv[:, 1]
        return r * np.column_stack([-np.cos(v) * np.sin(u), np.cos(v) * np.cos(u),
                                    np.zeros(len(u))])

    def xv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return r * np.column_stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)])
    return _from_partials(point, xu, xv)


def torus(big_r, r):
    """u around the axis, v around the tube: x = ((R + r cos v) cos u, ..., r sin v)."""
    def point(uv):
        u, v = uv[:, 0], uv[:, 1]
        w = big_r + r * np.cos(v)
        return np.column_stack([w * np.cos(u), w * np.sin(u), r * np.sin(v)])

    def xu(uv):
        u, v = uv[:, 0], uv[:, 1]
        w = big_r + r * np.cos(v)
        return np.column_stack([-w * np.sin(u), w * np.cos(u), np.zeros(len(u))])

    def xv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([-r * np.sin(v) * np.cos(u), -r * np.sin(v) * np.sin(u),
                                r * np.cos(v)])
    return _from_partials(point, xu, xv)


def cone(half_angle=0.5):
    """x = (v sin a cos u, v sin a sin u, v cos a): a cone with its apex at
    v = 0, where its curvature radius (v tan a, normal section along the
    parallel) vanishes."""
    sa, ca = np.sin(half_angle), np.cos(half_angle)

    def point(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([v * sa * np.cos(u), v * sa * np.sin(u), v * ca])

    def xu(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([-v * sa * np.sin(u), v * sa * np.cos(u), 0 * u])

    def xv(uv):
        u = uv[:, 0]
        return np.column_stack([sa * np.cos(u), sa * np.sin(u), np.full(len(u), ca)])

    return _from_partials(point, xu, xv)


def warped(amp=0.15):
    """A non-isotropic, gently curved patch on [0, 1]^2 (BSpline-like).

    x = 2u + 0.6 u^2 + 0.3 u v, y = v + 0.4 v^2, z = amp sin(pi u) sin(pi v):
    the uv grid is stretched unevenly in both directions and sheared.
    """
    pi = np.pi

    def point(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([2 * u + 0.6 * u * u + 0.3 * u * v, v + 0.4 * v * v,
                                amp * np.sin(pi * u) * np.sin(pi * v)])

    def xu(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([2 + 1.2 * u + 0.3 * v, np.zeros(len(u)),
                                amp * pi * np.cos(pi * u) * np.sin(pi * v)])

    def xv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([0.3 * u, 1 + 0.8 * v,
                                amp * pi * np.sin(pi * u) * np.cos(pi * v)])
    return _from_partials(point, xu, xv)


def rectangle_loop(u0, u1, v0, v1, n_bottom, n_side, n_top=None):
    """A counter-clockwise uv rectangle: bottom (n_bottom segments), right,
    top and left; returns (loop (k, 2), bottom segment indices)."""
    n_top = n_bottom if n_top is None else n_top
    b = np.column_stack([np.linspace(u0, u1, n_bottom + 1)[:-1], np.full(n_bottom, v0)])
    r = np.column_stack([np.full(n_side, u1), np.linspace(v0, v1, n_side + 1)[:-1]])
    t = np.column_stack([np.linspace(u1, u0, n_top + 1)[:-1], np.full(n_top, v1)])
    lft = np.column_stack([np.full(n_side, u0), np.linspace(v1, v0, n_side + 1)[:-1]])
    return np.concatenate([b, r, t, lft]), np.arange(n_bottom)
