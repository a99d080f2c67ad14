"""Analytic test surfaces and domains for the triangulator tests.

Each case gives uv boundary loops discretised by the sizing function (world
arc length measured on the analytic surface by dense sampling), the metric
computed from the analytic derivatives, and the xyz map used by the tests to
measure quality in world space independently of the triangulator.
"""

import math

import numpy as np

from sizingwb.core.triangulate import Domain


def world_polyline_length(xyz, p, q, n=400):
    """World length of the uv straight segment p -> q (dense chord sum)."""
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    uv = (1 - t) * np.asarray(p, float) + t * np.asarray(q, float)
    x = xyz(uv)
    return float(np.sum(np.linalg.norm(np.diff(x, axis=0), axis=1)))


def discretize_segment(p, q, size, xyz, n=2000, min_nodes=1):
    """Nodes on uv segment p -> q (p included, q excluded) so that the world
    spacing follows size(u, v): equal increments of the integral of ds / h."""
    p = np.asarray(p, float)
    q = np.asarray(q, float)
    t = np.linspace(0.0, 1.0, n + 1)
    uv = (1 - t)[:, None] * p + t[:, None] * q
    x = xyz(uv)
    ds = np.linalg.norm(np.diff(x, axis=0), axis=1)
    mid = 0.5 * (uv[1:] + uv[:-1])
    h = np.array([size(float(a), float(b)) for a, b in mid])
    phi = np.concatenate([[0.0], np.cumsum(ds / h)])
    k = max(min_nodes, int(round(phi[-1])))
    targets = np.linspace(0.0, phi[-1], k + 1)[:-1]
    ts = np.interp(targets, phi, t)
    return (1 - ts)[:, None] * p + ts[:, None] * q


def polygon_loop(corners, size, xyz, n=2000, seam_sides=None):
    """Closed loop through uv corners, each side discretised by size.

    With ``seam_sides`` (indices of sides, side i from corner i to i + 1)
    returns (loop, mask) where mask flags the segments on those sides."""
    out = []
    for i in range(len(corners)):
        out.append(discretize_segment(corners[i], corners[(i + 1) % len(corners)],
                                      size, xyz, n))
    loop = np.concatenate(out)
    if seam_sides is None:
        return loop
    mask = np.concatenate([np.full(len(side), i in seam_sides) for i, side in enumerate(out)])
    return loop, mask


def circle_loop(cx, cy, r, size, clockwise=False, n=2000):
    """Circle in a plane (uv = xy) discretised by size; clockwise for holes."""
    a = np.linspace(0.0, 2.0 * np.pi, n + 1)
    if clockwise:
        a = -a
    pts = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
    ds = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    mid = 0.5 * (pts[1:] + pts[:-1])
    h = np.array([size(float(u), float(v)) for u, v in mid])
    phi = np.concatenate([[0.0], np.cumsum(ds / h)])
    k = max(3, int(round(phi[-1])))
    targets = np.linspace(0.0, phi[-1], k + 1)[:-1]
    aa = np.interp(targets, phi, a)
    return np.column_stack([cx + r * np.cos(aa), cy + r * np.sin(aa)])


class Surface:
    """An analytic parametric surface: xyz, metric and derivative maps."""

    def __init__(self, xyz, du, dv):
        self.xyz = xyz
        self._du = du
        self._dv = dv

    def metric(self, uv):
        uv = np.asarray(uv, float)
        a = self._du(uv)
        b = self._dv(uv)
        return np.column_stack([np.einsum("ij,ij->i", a, a),
                                np.einsum("ij,ij->i", a, b),
                                np.einsum("ij,ij->i", b, b)])

    def d1_at(self, u, v):
        """Scalar (xyz, xu, xv) as 3-tuples (the triangulator's Domain.d1)."""
        uv = np.array([[u, v]], float)
        return (tuple(self.xyz(uv)[0].tolist()), tuple(self._du(uv)[0].tolist()),
                tuple(self._dv(uv)[0].tolist()))


def plane():
    z = lambda uv: np.zeros(len(uv))
    return Surface(lambda uv: np.column_stack([uv[:, 0], uv[:, 1], z(uv)]),
                   lambda uv: np.tile([1.0, 0.0, 0.0], (len(uv), 1)),
                   lambda uv: np.tile([0.0, 1.0, 0.0], (len(uv), 1)))


def cylinder(r):
    return Surface(
        lambda uv: np.column_stack([r * np.cos(uv[:, 0]), r * np.sin(uv[:, 0]), uv[:, 1]]),
        lambda uv: np.column_stack([-r * np.sin(uv[:, 0]), r * np.cos(uv[:, 0]), 0 * uv[:, 0]]),
        lambda uv: np.tile([0.0, 0.0, 1.0], (len(uv), 1)))


def sphere(R):
    def xyz(uv):
        u, v = uv[:, 0], uv[:, 1]
        return R * np.column_stack([np.cos(v) * np.cos(u), np.cos(v) * np.sin(u), np.sin(v)])

    def du(uv):
        u, v = uv[:, 0], uv[:, 1]
        return R * np.column_stack([-np.cos(v) * np.sin(u), np.cos(v) * np.cos(u), 0 * u])

    def dv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return R * np.column_stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)])

    return Surface(xyz, du, dv)


def torus(R, r):
    def xyz(uv):
        u, v = uv[:, 0], uv[:, 1]
        w = R + r * np.cos(v)
        return np.column_stack([w * np.cos(u), w * np.sin(u), r * np.sin(v)])

    def du(uv):
        u, v = uv[:, 0], uv[:, 1]
        w = R + r * np.cos(v)
        return np.column_stack([-w * np.sin(u), w * np.cos(u), 0 * u])

    def dv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([-r * np.sin(v) * np.cos(u), -r * np.sin(v) * np.sin(u),
                                r * np.cos(v)])

    return Surface(xyz, du, dv)


def warped():
    """A smooth BSpline-like patch with a non-isotropic, non-orthogonal
    parametrisation on [0, 1]^2: x = u + 0.8 u^2, y = v + 0.4 sin(2u) + 0.5 v^2,
    z = 0.3 sin(3u) cos(2v)."""
    def xyz(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([u + 0.8 * u * u, v + 0.4 * np.sin(2 * u) + 0.5 * v * v,
                                0.3 * np.sin(3 * u) * np.cos(2 * v)])

    def du(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([1 + 1.6 * u, 0.8 * np.cos(2 * u),
                                0.9 * np.cos(3 * u) * np.cos(2 * v)])

    def dv(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([0 * u, 1 + v, -0.6 * np.sin(3 * u) * np.sin(2 * v)])

    return Surface(xyz, du, dv)


def uneven_plane():
    """The plane z = 0 with an uneven, non-orthogonal parametrisation on
    [0, 1]^2: x = u + 0.8 u^2, y = v + 0.4 sin(2u) + 0.5 v^2 (the metric
    varies by about 3x, the surface is flat: an exact equilateral lattice
    exists in world)."""
    def xyz(uv):
        u, v = uv[:, 0], uv[:, 1]
        return np.column_stack([u + 0.8 * u * u, v + 0.4 * np.sin(2 * u) + 0.5 * v * v,
                                0 * u])

    def du(uv):
        u = uv[:, 0]
        return np.column_stack([1 + 1.6 * u, 0.8 * np.cos(2 * u), 0 * u])

    def dv(uv):
        v = uv[:, 1]
        return np.column_stack([0 * v, 1 + v, 0 * v])

    return Surface(xyz, du, dv)


# ------------------------------------------------------------------ domains
def plate_with_holes(h=lambda u, v: 0.03 + 0.04 * u):
    """Plane [0, 2] x [0, 1] with a round and a square hole; graded size."""
    s = plane()
    outer = polygon_loop([(0, 0), (2, 0), (2, 1), (0, 1)], h, s.xyz)
    hole1 = circle_loop(0.5, 0.5, 0.2, h, clockwise=True)
    hole2 = polygon_loop([(1.2, 0.3), (1.2, 0.7), (1.6, 0.7), (1.6, 0.3)], h, s.xyz)
    area = 2.0 - math.pi * 0.04 - 0.16
    return s, Domain([outer, hole1, hole2], h, metric=None, xyz=s.xyz), area


def cylinder_domain(r=2.0, height=3.0, h=lambda u, v: 0.12 + 0.04 * v, seams=True):
    """Lateral face of a cylinder cut open at u = 0 / 2 pi: the sides
    u = 2 pi and u = 0 are the seam (marked unless ``seams`` is False)."""
    s = cylinder(r)
    outer, mask = polygon_loop([(0, 0), (2 * np.pi, 0), (2 * np.pi, height), (0, height)],
                               h, s.xyz, seam_sides=(1, 3))
    return (s, Domain([outer], h, metric=s.metric, xyz=s.xyz,
                      seam_segments=[mask] if seams else None), 2 * np.pi * height)


def sphere_domain(R=1.0, h=lambda u, v: 0.06, pole_nodes=8):
    """Sphere cut open at u = 0 / 2 pi; bottom and top sides are poles with
    ``pole_nodes`` segments each."""
    s = sphere(R)
    hp = -np.pi / 2
    left = discretize_segment((0, np.pi / 2), (0, hp), h, s.xyz)
    right = discretize_segment((2 * np.pi, hp), (2 * np.pi, np.pi / 2), h, s.xyz)
    bottom = np.column_stack([np.linspace(0, 2 * np.pi, pole_nodes + 1)[:-1],
                              np.full(pole_nodes, hp)])
    top = np.column_stack([np.linspace(2 * np.pi, 0, pole_nodes + 1)[:-1],
                           np.full(pole_nodes, -hp)])
    outer = np.concatenate([bottom, right, top, left])
    nb, nr, nt = len(bottom), len(right), len(top)
    mask = np.zeros(len(outer), dtype=bool)
    mask[:nb] = True                      # bottom segments (the last one
    mask[nb + nr:nb + nr + nt] = True     # of each ends at the corner)
    return (s, Domain([outer], h, metric=s.metric, xyz=s.xyz, pole_segments=[mask],
                      seam_segments=[~mask]), 2 * np.pi * np.pi)


def torus_domain(R=3.0, r=1.0, h=lambda u, v: 0.15):
    s = torus(R, r)
    outer, mask = polygon_loop([(0, 0), (2 * np.pi, 0), (2 * np.pi, 2 * np.pi),
                                (0, 2 * np.pi)], h, s.xyz, seam_sides=(0, 1, 2, 3))
    return (s, Domain([outer], h, metric=s.metric, xyz=s.xyz, seam_segments=[mask]),
            4 * np.pi * np.pi)


def warped_domain(h=lambda u, v: 0.03 + 0.03 * v):
    s = warped()
    outer = polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], h, s.xyz)
    return s, Domain([outer], h, metric=s.metric, xyz=s.xyz), 1.0


def graded_domain(alpha=0.001, hmax=0.2):
    """Boundary layer: size alpha at v = 0 growing with ratio 2 per element
    (h = alpha + v) up to hmax = 200 alpha, on the unit square."""
    h = lambda u, v: min(hmax, alpha + max(v, 0.0))
    s = plane()
    outer = polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], h, s.xyz, n=20000)
    return s, Domain([outer], h, xyz=s.xyz), 1.0, h


def uneven_plane_domain(h=0.04):
    """The unit uv square on ``uneven_plane`` with a uniform world size and
    the scalar surface map, so that front points can be placed in world."""
    s = uneven_plane()
    size = lambda u, v: h
    outer = polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], size, s.xyz)
    return s, Domain([outer], size, metric=s.metric, xyz=s.xyz, d1=s.d1_at), 1.0
