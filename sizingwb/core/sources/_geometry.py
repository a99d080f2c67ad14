"""Shared surface helpers for the sizing sources (uv in, world lengths out).

A :class:`Surface` is three vectorised callables on (m, 2) uv arrays:
``xyz -> (m, 3)`` world points, ``normal -> (m, 3)`` unit normals and
``metric -> (m, 3)`` the first fundamental form (E, F, G).  Anything with
those three methods (``sizingwb.cad.face.FaceDomain``) can be passed where a
Surface is expected; :func:`as_surface` adapts it.

Lengths in uv are measured with the metric,
``|d|_M = sqrt(E du^2 + 2F du dv + G dv^2)`` (a world length).
"""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..delaunay import spatial_order

__all__ = ["Surface", "as_surface", "plane_surface", "metric_norm",
           "metric_left_normal", "march", "loop_segment_lengths",
           "insert_boundary_vertices", "point_segment_distance", "check_epsilon"]


@dataclass(frozen=True)
class Surface:
    """A parametric surface given by vectorised callables on (m, 2) uv.

    ``xyz(uv) -> (m, 3)`` world points, ``normal(uv) -> (m, 3)`` unit
    normals, ``metric(uv) -> (m, 3)`` first fundamental form (E, F, G).
    """
    xyz: Callable
    normal: Callable
    metric: Callable


def as_surface(obj):
    """``obj`` as a :class:`Surface` (it needs callables xyz, normal, metric)."""
    if isinstance(obj, Surface):
        return obj
    try:
        xyz, normal, metric = obj.xyz, obj.normal, obj.metric
    except AttributeError:
        raise TypeError("surface must provide xyz(uv), normal(uv) and metric(uv) "
                        "callables, got %r" % (type(obj).__name__,))
    if not (callable(xyz) and callable(normal) and callable(metric)):
        raise TypeError("surface.xyz, .normal and .metric must be callable")
    return Surface(xyz, normal, metric)


def plane_surface():
    """The plane z = 0 with x = u, y = v: uv lengths are world lengths."""
    def xyz(uv):
        uv = np.asarray(uv, dtype=float)
        return np.column_stack([uv[:, 0], uv[:, 1], np.zeros(len(uv))])

    def normal(uv):
        n = np.zeros((len(uv), 3))
        n[:, 2] = 1.0
        return n

    def metric(uv):
        m = np.zeros((len(uv), 3))
        m[:, 0] = m[:, 2] = 1.0
        return m

    return Surface(xyz, normal, metric)


def metric_norm(efg, d):
    """World lengths |d|_M of uv vectors d (m, 2) under metrics efg (m, 3)."""
    e, f, g = efg[:, 0], efg[:, 1], efg[:, 2]
    du, dv = d[:, 0], d[:, 1]
    q = e * du * du + 2.0 * f * du * dv + g * dv * dv
    return np.sqrt(np.maximum(q, 0.0))


def metric_left_normal(efg, t):
    """Unit (world length 1) uv directions metric-orthogonal to tangents t.

    For a uv tangent t the result n satisfies n^T M t = 0, |n|_M = 1 and
    det[t, n] > 0 (n points to the left of the travel direction in uv, and
    therefore in the tangent plane too, since M is positive definite).
    """
    e, f, g = efg[:, 0], efg[:, 1], efg[:, 2]
    w = np.column_stack([e * t[:, 0] + f * t[:, 1], f * t[:, 0] + g * t[:, 1]])
    n = np.column_stack([-w[:, 1], w[:, 0]])
    length = metric_norm(efg, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return n / length[:, None]


def _ray_exit(origin, direction, bounds):
    """Largest tau >= 0 with origin + tau * direction inside the uv bounds."""
    umin, umax, vmin, vmax = bounds
    tau = np.full(len(origin), np.inf)
    for k, (lo, hi) in enumerate(((umin, umax), (vmin, vmax))):
        d = direction[:, k]
        with np.errstate(divide="ignore", invalid="ignore"):
            t_hi = np.where(d > 0, (hi - origin[:, k]) / d, np.inf)
            t_lo = np.where(d < 0, (lo - origin[:, k]) / d, np.inf)
        tau = np.minimum(tau, np.minimum(t_hi, t_lo))
    return np.maximum(tau, 0.0)


def march(metric, origin, direction, distance, bounds=None, steps=8, iterations=5):
    """Points at world distance ``distance`` along straight uv rays.

    ``origin`` (m, 2) and ``direction`` (m, 2) uv; ``distance`` (m,) world
    lengths.  The ray's length is integrated with the metric re-evaluated at
    ``steps`` midpoints (so a cylinder's or sphere's stretching is honored),
    and the uv parameter solved by Newton's method.  Returns
    ``(uv (m, 2), ok (m,))``; ``ok`` is False where the ray leaves ``bounds``
    (umin, umax, vmin, vmax) before reaching the distance (uv then clipped).
    """
    origin = np.asarray(origin, dtype=float)
    direction = np.asarray(direction, dtype=float)
    distance = np.asarray(distance, dtype=float)
    m = len(origin)
    if m == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=bool)
    tau_max = np.full(m, np.inf) if bounds is None else _ray_exit(origin, direction, bounds)
    speed0 = metric_norm(metric(origin), direction)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.minimum(np.nan_to_num(distance / speed0, nan=0.0, posinf=0.0), tau_max)
    frac = (np.arange(steps) + 0.5) / steps
    for _ in range(iterations):
        pts = origin[:, None, :] + (tau[:, None] * frac)[:, :, None] * direction[:, None, :]
        ends = origin + tau[:, None] * direction
        both = np.concatenate([pts.reshape(-1, 2), ends])
        dirs = np.concatenate([np.repeat(direction, steps, axis=0), direction])
        speed = metric_norm(metric(both), dirs)
        mean = speed[:m * steps].reshape(m, steps).mean(axis=1)
        length = tau * mean
        end = speed[m * steps:]
        # at a pole the end speed can vanish: fall back on the mean speed
        end = np.where(end > 1e-3 * mean, end, mean)
        with np.errstate(divide="ignore", invalid="ignore"):
            tau = np.clip(np.nan_to_num(tau - (length - distance) / end, nan=0.0),
                          0.0, tau_max)
    uv = origin + tau[:, None] * direction
    # reached: the last Newton step moved the point by a negligible length
    pts = origin[:, None, :] + (tau[:, None] * frac)[:, :, None] * direction[:, None, :]
    speed = metric_norm(metric(pts.reshape(-1, 2)), np.repeat(direction, steps, axis=0))
    length = tau * speed.reshape(m, steps).mean(axis=1)
    ok = np.abs(length - distance) <= 1e-6 * np.maximum(distance, 1e-300)
    return uv, ok


def loop_segment_lengths(surface, loop_uv):
    """World (3D chord) lengths (k,) of the k segments of a closed uv loop."""
    p = surface.xyz(np.asarray(loop_uv, dtype=float))
    return np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)


def insert_boundary_vertices(background, surface, loops, source="boundary"):
    """Insert every loop node with size = mean world length of its two segments.

    This is the caller's first step in the paper ("Background Mesh"); the
    sources in this package assume it has been done.  The nodes go in a
    biased randomized order (``delaunay.spatial_order``): inserted one after
    the other along a straight wall, every cavity would reach back over the
    whole wall.  Returns the number of nodes offered.
    """
    uv, sizes = [], []
    for loop in loops:
        loop = np.asarray(loop, dtype=float)
        seg = loop_segment_lengths(surface, loop)
        uv.append(loop)
        sizes.append(0.5 * (seg + np.roll(seg, 1)))
    uv = np.concatenate(uv)
    sizes = np.concatenate(sizes)
    for i in spatial_order(uv):
        background.add_vertex(uv[i, 0], uv[i, 1], sizes[i], source)
    return len(uv)


def point_segment_distance(p, a, b):
    """Euclidean distances (m, s) from points p (m, 3) to segments a-b (s, 3)."""
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)
    ap = p[:, None, :] - a[None, :, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.einsum("mij,ij->mi", ap, ab) / ab2[None, :]
    t = np.clip(np.nan_to_num(t), 0.0, 1.0)
    closest = a[None, :, :] + t[:, :, None] * ab[None, :, :]
    return np.linalg.norm(p[:, None, :] - closest, axis=2)


def check_epsilon(background, epsilon):
    """The epsilon of a source's insertion filter, as a float in [0, 1);
    the background mesh must already hold the boundary vertices."""
    if len(background) == 0:
        raise ValueError("insert the boundary vertices into the background mesh first")
    try:
        epsilon = float(epsilon)
    except (TypeError, ValueError):
        raise TypeError("epsilon must be a number, got %r" % (epsilon,))
    if not 0.0 <= epsilon < 1.0:
        raise ValueError("epsilon must be in [0, 1), got %r" % (epsilon,))
    return epsilon
