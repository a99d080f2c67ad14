"""The parameter-space domain of one CAD face: `FaceDomain`.

A `FaceDomain` wraps a `Part.Face` and gives the meshing layers what they need
without FreeCAD types:

* the trimming loops in uv, built from the edges' pcurves (never by projecting
  3D points): outer loop counter-clockwise, holes clockwise, *in uv*, after the
  face orientation is accounted for;
* seams (an edge occurring twice in one loop, with two pcurves) and poles
  (degenerated edges: a uv segment that maps to one world point);
* vectorised surface evaluation: `xyz(uv)`, `normal(uv)`, `metric(uv)` on
  (m, 2) uv arrays, closed form in numpy for planes, cylinders, cones, spheres,
  tori and non-periodic (rational) BSplines, OCC per point otherwise; plus
  scalar `*_at(u, v)` versions (pure-Python closed forms, else OCC).  Every
  closed form is checked against OCC at a few points when the domain is built
  and replaced by OCC evaluation if it disagrees;
* `inside(uv)` and `sample_interior(n, rng)`.

Orientation convention.  OCC parameterises a face by its surface S(u, v); its
natural normal is Su x Sv.  A face whose `Orientation` is "Reversed" has the
opposite outward normal.  The loops here are always counter-clockwise in uv
(outer) so that a triangulator can work in one convention; `normal(uv)` always
returns the *outward* normal (flipped for reversed faces).  Triangles that are
counter-clockwise in uv therefore face along Su x Sv: for a face with
`reversed == True`, a mesher must flip them to face outward.

Units: uv is OCC's parameter space; xyz and every length are world units.
"""

import importlib
import itertools
import math

import numpy as np

from ..core.surface_step import gauss_newton_step
from .topology import ShapeRegistry

# FreeCAD must be loaded before Part (the other order crashes 0.20); nothing
# here names them, faces arrive already built.
importlib.import_module("FreeCAD")
importlib.import_module("Part")


class FaceDomainError(ValueError):
    """The loops of a face cannot be built (missing pcurve, open loop, ...).

    `face_name` names the face so the caller can report it and skip it.
    """

    def __init__(self, face_name, reason):
        super().__init__("face %s: %s" % (face_name, reason))
        self.face_name = face_name
        self.reason = reason


# ----------------------------------------------------------------------------
# Surface evaluators: (u, v) arrays -> P, Su, Sv, each (m, 3), world units.
# ----------------------------------------------------------------------------

class _OccEvaluator:
    """Per-point OCC evaluation (any surface type)."""

    kind = "occ"

    def __init__(self, surface):
        self._s = surface

    def d1(self, u, v):
        value, dn = self._s.value, self._s.getDN
        rows = []
        for ui, vi in zip(u.tolist(), v.tolist()):
            p = value(ui, vi)
            a = dn(ui, vi, 1, 0)
            b = dn(ui, vi, 0, 1)
            rows.append((p.x, p.y, p.z, a.x, a.y, a.z, b.x, b.y, b.z))
        out = np.array(rows, dtype=float).reshape(len(rows), 9)
        return out[:, 0:3], out[:, 3:6], out[:, 6:9]

    def d1_at(self, u, v):
        s = self._s
        p, a, b = s.value(u, v), s.getDN(u, v, 1, 0), s.getDN(u, v, 0, 1)
        return (p.x, p.y, p.z), (a.x, a.y, a.z), (b.x, b.y, b.z)


class _FaceEvaluator(_OccEvaluator):
    """Per-point evaluation through the face (when Face.Surface disagrees)."""

    kind = "face"

    def __init__(self, face):
        self._f = face

    def d1(self, u, v):
        rows = []
        for ui, vi in zip(u.tolist(), v.tolist()):
            (p, a, b) = self.d1_at(ui, vi)
            rows.append(p + a + b)
        out = np.array(rows, dtype=float).reshape(len(rows), 9)
        return out[:, 0:3], out[:, 3:6], out[:, 6:9]

    def d1_at(self, u, v):
        f = self._f
        p = f.valueAt(u, v)
        a, b = f.derivative1At(u, v)
        return (p.x, p.y, p.z), (a.x, a.y, a.z), (b.x, b.y, b.z)


def _vec(p):
    return np.array([p.x, p.y, p.z], dtype=float)


def _fc_vector(x):
    import FreeCAD
    return FreeCAD.Vector(float(x[0]), float(x[1]), float(x[2]))


class _Frame:
    """Origin and axes recovered from OCC evaluations (handles indirect axes)."""

    def __init__(self, o, x, y, z):
        self.o, self.x, self.y, self.z = o, x, y, z

    def tuples(self):
        """(o, x, y, z) as float tuples, for the scalar paths."""
        return tuple(tuple(float(c) for c in a) for a in (self.o, self.x, self.y, self.z))

    def orthonormal(self, tol=1e-9):
        a = np.array([self.x, self.y, self.z])
        return np.allclose(a @ a.T, np.eye(3), atol=tol)


def _radial(frame, u):
    """cos(u) X + sin(u) Y and its u-derivative, (m, 3) each."""
    c, s = np.cos(u)[:, None], np.sin(u)[:, None]
    return c * frame.x + s * frame.y, -s * frame.x + c * frame.y


class _PlaneEvaluator:
    kind = "plane"

    def __init__(self, surface):
        o = _vec(surface.value(0.0, 0.0))
        self.f = _Frame(o, _vec(surface.value(1.0, 0.0)) - o,
                        _vec(surface.value(0.0, 1.0)) - o, None)
        self.f.z = np.cross(self.f.x, self.f.y)

    def d1(self, u, v):
        f = self.f
        p = f.o + u[:, None] * f.x + v[:, None] * f.y
        return p, np.broadcast_to(f.x, p.shape), np.broadcast_to(f.y, p.shape)

    def d1_at(self, u, v):
        o, x, y, _ = self.t
        return ((o[0] + u * x[0] + v * y[0], o[1] + u * x[1] + v * y[1],
                 o[2] + u * x[2] + v * y[2]), x, y)


class _CylinderEvaluator:
    # S = O + r (cos u X + sin u Y) + v Z
    kind = "cylinder"

    def __init__(self, surface):
        r = float(surface.Radius)
        p0 = _vec(surface.value(0.0, 0.0))
        o = 0.5 * (p0 + _vec(surface.value(math.pi, 0.0)))
        y = (_vec(surface.value(0.5 * math.pi, 0.0)) - o) / r
        self.r = r
        self.f = _Frame(o, (p0 - o) / r, y, _vec(surface.value(0.0, 1.0)) - p0)

    def d1(self, u, v):
        f, r = self.f, self.r
        rad, drad = _radial(f, u)
        p = f.o + r * rad + v[:, None] * f.z
        return p, r * drad, np.broadcast_to(f.z, p.shape)

    def d1_at(self, u, v):
        o, x, y, z = self.t
        r = self.r
        c, s = math.cos(u), math.sin(u)
        rad = [c * x[k] + s * y[k] for k in range(3)]
        p = tuple(o[k] + r * rad[k] + v * z[k] for k in range(3))
        su = tuple(r * (c * y[k] - s * x[k]) for k in range(3))
        return p, su, z


class _ConeEvaluator:
    # S = O + (R + v sin a)(cos u X + sin u Y) + v cos a Z
    kind = "cone"

    def __init__(self, surface):
        rr = float(surface.Radius)
        a = float(surface.SemiAngle)
        self.rr, self.sa, self.ca = rr, math.sin(a), math.cos(a)
        p0 = _vec(surface.value(0.0, 0.0))
        if rr > 0:
            o = 0.5 * (p0 + _vec(surface.value(math.pi, 0.0)))
            x = (p0 - o) / rr
            y = (_vec(surface.value(0.5 * math.pi, 0.0)) - o) / rr
        else:  # reference circle is the apex: read the axes one unit along v
            q0 = _vec(surface.value(0.0, 1.0))
            qh = _vec(surface.value(math.pi, 1.0))
            o = p0
            c = 0.5 * (q0 + qh)
            x = (q0 - c) / self.sa
            y = (_vec(surface.value(0.5 * math.pi, 1.0)) - c) / self.sa
        z = (_vec(surface.value(0.0, 1.0)) - p0 - self.sa * x) / self.ca
        self.f = _Frame(o, x, y, z)

    def d1(self, u, v):
        f = self.f
        rad, drad = _radial(f, u)
        rv = (self.rr + v * self.sa)[:, None]
        p = f.o + rv * rad + (v * self.ca)[:, None] * f.z
        return p, rv * drad, self.sa * rad + self.ca * f.z

    def d1_at(self, u, v):
        o, x, y, z = self.t
        c, s = math.cos(u), math.sin(u)
        rad = [c * x[k] + s * y[k] for k in range(3)]
        rv = self.rr + v * self.sa
        p = tuple(o[k] + rv * rad[k] + v * self.ca * z[k] for k in range(3))
        su = tuple(rv * (c * y[k] - s * x[k]) for k in range(3))
        sv = tuple(self.sa * rad[k] + self.ca * z[k] for k in range(3))
        return p, su, sv


class _SphereEvaluator:
    # S = O + r cos v (cos u X + sin u Y) + r sin v Z
    kind = "sphere"

    def __init__(self, surface):
        r = float(surface.Radius)
        p0 = _vec(surface.value(0.0, 0.0))
        o = 0.5 * (p0 + _vec(surface.value(math.pi, 0.0)))
        self.r = r
        self.f = _Frame(o, (p0 - o) / r,
                        (_vec(surface.value(0.5 * math.pi, 0.0)) - o) / r,
                        (_vec(surface.value(0.0, 0.5 * math.pi)) - o) / r)

    def d1(self, u, v):
        f, r = self.f, self.r
        rad, drad = _radial(f, u)
        cv, sv = np.cos(v)[:, None], np.sin(v)[:, None]
        p = f.o + r * (cv * rad + sv * f.z)
        return p, r * cv * drad, r * (-sv * rad + cv * f.z)

    def d1_at(self, u, v):
        o, x, y, z = self.t
        r = self.r
        c, s = math.cos(u), math.sin(u)
        cv, sv = math.cos(v), math.sin(v)
        rad = [c * x[k] + s * y[k] for k in range(3)]
        p = tuple(o[k] + r * (cv * rad[k] + sv * z[k]) for k in range(3))
        su = tuple(r * cv * (c * y[k] - s * x[k]) for k in range(3))
        sv_ = tuple(r * (cv * z[k] - sv * rad[k]) for k in range(3))
        return p, su, sv_


class _TorusEvaluator:
    # S = O + (R + r cos v)(cos u X + sin u Y) + r sin v Z
    kind = "torus"

    def __init__(self, surface):
        big, small = float(surface.MajorRadius), float(surface.MinorRadius)
        p0 = _vec(surface.value(0.0, 0.0))
        o = 0.5 * (p0 + _vec(surface.value(math.pi, 0.0)))
        x = (p0 - o) / (big + small)
        y = (_vec(surface.value(0.5 * math.pi, 0.0)) - o) / (big + small)
        z = (_vec(surface.value(0.0, 0.5 * math.pi)) - o - big * x) / small
        self.big, self.small = big, small
        self.f = _Frame(o, x, y, z)

    def d1(self, u, v):
        f, big, small = self.f, self.big, self.small
        rad, drad = _radial(f, u)
        cv, sv = np.cos(v)[:, None], np.sin(v)[:, None]
        rv = big + small * cv
        p = f.o + rv * rad + small * sv * f.z
        return p, rv * drad, small * (-sv * rad + cv * f.z)

    def d1_at(self, u, v):
        o, x, y, z = self.t
        c, s = math.cos(u), math.sin(u)
        cv, sv = math.cos(v), math.sin(v)
        rad = [c * x[k] + s * y[k] for k in range(3)]
        rv = self.big + self.small * cv
        p = tuple(o[k] + rv * rad[k] + self.small * sv * z[k] for k in range(3))
        su = tuple(rv * (c * y[k] - s * x[k]) for k in range(3))
        sv_ = tuple(self.small * (cv * z[k] - sv * rad[k]) for k in range(3))
        return p, su, sv_


def _basis_d1(knots, p, n_poles, t):
    """Nonzero B-spline basis functions of degree p and their derivatives at
    t (m,): returns (first index (m,), N (m, p+1), dN (m, p+1)).

    The Cox-de Boor triangle (The NURBS Book, A2.2 and A2.3) with each of its
    rows as one numpy operation over r: the same floating-point operations
    as the scalar recursion, so the same values bit for bit, in p steps
    instead of p^2 (degree 6 faces are common in IGES files)."""
    m = len(t)
    span = np.clip(np.searchsorted(knots, t, side="right") - 1, p, n_poles - 1)
    steps = np.arange(1, p + 1)
    # left[j - 1] = t - knots[span + 1 - j], right[j - 1] = knots[span + j] - t
    left = t - knots[span[None, :] + 1 - steps[:, None]]
    right = knots[span[None, :] + steps[:, None]] - t
    N = np.ones((1, m))
    lower = N
    for j in range(1, p + 1):
        if j == p:
            lower = N
        R = right[:j]                     # right[r + 1], r = 0 .. j-1
        L = left[j - 1::-1]               # left[j - r]
        den = R + L
        temp = np.divide(N, den, out=np.zeros((j, m)), where=den != 0)
        nxt = np.empty((j + 1, m))
        nxt[:j] = R * temp
        lt = L * temp
        nxt[0] = 0.0 + nxt[0]             # saved = 0 for r = 0
        nxt[1:j] = lt[:j - 1] + nxt[1:j]  # saved + right * temp
        nxt[j] = lt[j - 1]
        N = nxt
    dN = np.zeros((p + 1, m))
    if p > 0:
        if p == 1:
            lower = np.ones((1, m))
        r = np.arange(p + 1)[:, None]
        # r >= 1: + p lower[r-1] / (knots[span+r] - knots[span-p+r])
        den = knots[span + r[1:]] - knots[span - p + r[1:]]
        dN[1:] = p * np.divide(lower, den, out=np.zeros((p, m)), where=den != 0)
        # r <= p-1: - p lower[r] / (knots[span+r+1] - knots[span-p+r+1])
        den = knots[span + r[:-1] + 1] - knots[span - p + r[:-1] + 1]
        dN[:-1] -= p * np.divide(lower, den, out=np.zeros((p, m)), where=den != 0)
    return span - p, N.T, dN.T


class _BSplineEvaluator:
    """Closed-form (numpy) evaluation of a non-periodic, possibly rational,
    BSpline surface; the scalar path stays with OCC."""

    kind = "bspline"

    def __init__(self, surface):
        if surface.isUPeriodic() or surface.isVPeriodic():
            raise ValueError("periodic BSpline: use OCC")
        self._occ = _OccEvaluator(surface)
        self.p, self.q = int(surface.UDegree), int(surface.VDegree)
        self.ku = np.repeat(np.array(surface.getUKnots(), float),
                            np.array(surface.getUMultiplicities(), int))
        self.kv = np.repeat(np.array(surface.getVKnots(), float),
                            np.array(surface.getVMultiplicities(), int))
        poles = np.array([[tuple(P) for P in row] for row in surface.getPoles()], float)
        w = np.array(surface.getWeights(), float).reshape(poles.shape[:2])
        self.nu, self.nv = poles.shape[:2]
        if len(self.ku) != self.nu + self.p + 1 or len(self.kv) != self.nv + self.q + 1:
            raise ValueError("unexpected knot vector length")
        self.pw = np.concatenate([poles * w[..., None], w[..., None]], axis=2)

    def d1(self, u, v):
        """(P, Su, Sv) at the (m,) uv arrays: OCC per point for a few
        points (the closed form costs a few hundred microseconds a call
        whatever m, OCC a few per point), else :meth:`closed_form`."""
        if len(u) <= OCC_BELOW:
            return self._occ.d1(u, v)
        return self.closed_form(u, v)

    def closed_form(self, u, v):
        """(P, Su, Sv) at the (m,) uv arrays, in numpy."""
        out = [np.empty((len(u), 3)) for _ in range(3)]
        step = 8192
        for s in range(0, len(u), step):
            iu, nu_, du_ = _basis_d1(self.ku, self.p, self.nu, u[s:s + step])
            iv, nv_, dv_ = _basis_d1(self.kv, self.q, self.nv, v[s:s + step])
            a = iu[:, None] + np.arange(self.p + 1)
            b = iv[:, None] + np.arange(self.q + 1)
            g = self.pw[a[:, :, None], b[:, None, :]]  # (m, p+1, q+1, 4)
            # contract over the v index, then the u index (batched matmul)
            tv = np.matmul(nv_[:, None, None, :], g)[:, :, 0, :]   # (m, p+1, 4)
            tdv = np.matmul(dv_[:, None, None, :], g)[:, :, 0, :]
            A = np.matmul(nu_[:, None, :], tv)[:, 0, :]
            Au = np.matmul(du_[:, None, :], tv)[:, 0, :]
            Av = np.matmul(nu_[:, None, :], tdv)[:, 0, :]
            w = A[:, 3:4]
            P = A[:, :3] / w
            out[0][s:s + step] = P
            out[1][s:s + step] = (Au[:, :3] - P * Au[:, 3:4]) / w
            out[2][s:s + step] = (Av[:, :3] - P * Av[:, 3:4]) / w
        return out[0], out[1], out[2]

    def d1_at(self, u, v):
        return self._occ.d1_at(u, v)

    def grid_d1(self, us, vs):
        """(P, Su, Sv), each (len(vs), len(us), 3), on the tensor grid of the
        u values ``us`` and v values ``vs``: the basis functions once per
        line, then dense products (a 65 x 65 metric grid in about a
        millisecond instead of ten)."""
        def dense(knots, p, n, t):
            first, N, dN = _basis_d1(knots, p, n, t)
            B = np.zeros((len(t), n))
            D = np.zeros((len(t), n))
            cols = first[:, None] + np.arange(p + 1)
            rows = np.arange(len(t))[:, None]
            B[rows, cols] = N
            D[rows, cols] = dN
            return B, D
        Bu, Du = dense(self.ku, self.p, self.nu, np.asarray(us, dtype=float))
        Bv, Dv = dense(self.kv, self.q, self.nv, np.asarray(vs, dtype=float))
        T = np.tensordot(Bu, self.pw, axes=(1, 0))       # (nu_pts, poles v, 4)
        Tu = np.tensordot(Du, self.pw, axes=(1, 0))
        # (v, u, 4); tensordot is a matrix product, the plain einsum of
        # the same contraction a loop (half of a 65 x 65 grid's time)
        A = np.tensordot(Bv, T, axes=(1, 1))
        Au = np.tensordot(Bv, Tu, axes=(1, 1))
        Av = np.tensordot(Dv, T, axes=(1, 1))
        w = A[..., 3:4]
        P = A[..., :3] / w
        return P, (Au[..., :3] - P * Au[..., 3:4]) / w, (Av[..., :3] - P * Av[..., 3:4]) / w


#: A BSpline face evaluates this many points or fewer per point through OCC.
OCC_BELOW = 32


_ANALYTIC = {
    "Plane": _PlaneEvaluator,
    "Cylinder": _CylinderEvaluator,
    "Cone": _ConeEvaluator,
    "Sphere": _SphereEvaluator,
    "Toroid": _TorusEvaluator,
    "BSplineSurface": _BSplineEvaluator,
}


def _probe_points(face, n=5):
    u0, u1, v0, v1 = face.ParameterRange
    rng = np.random.default_rng(12345)
    return (u0 + (u1 - u0) * rng.random(n), v0 + (v1 - v0) * rng.random(n))


def _agrees(ev, face, scale):
    """True when `ev` reproduces face.valueAt / derivative1At at a few points."""
    u, v = _probe_points(face)
    try:
        p, su, sv = getattr(ev, "closed_form", ev.d1)(u, v)
    except Exception:
        return False
    ref = _FaceEvaluator(face)
    q, qu, qv = ref.d1(u, v)
    try:
        one = np.array(ev.d1_at(float(u[0]), float(v[0])))
    except Exception:
        return False
    if np.abs(one - np.array([q[0], qu[0], qv[0]])).max() > 1e-9 * max(scale, 1.0, float(np.abs(qu).max()), float(np.abs(qv).max())):
        return False
    tol = 1e-9 * max(scale, 1.0)
    dscale = max(1.0, float(np.abs(qu).max()), float(np.abs(qv).max()))
    return (np.abs(p - q).max() <= tol
            and np.abs(su - qu).max() <= 1e-9 * dscale
            and np.abs(sv - qv).max() <= 1e-9 * dscale)


def _make_evaluator(face, scale):
    """Fastest evaluator that agrees with OCC on this face."""
    try:
        surface = face.Surface
    except Exception:
        return _FaceEvaluator(face)
    cls = _ANALYTIC.get(type(surface).__name__)
    if cls is not None:
        try:
            ev = cls(surface)
            frame = getattr(ev, "f", None)
            if frame is not None:
                ev.t = frame.tuples()
            if (frame is None or frame.orthonormal()) and _agrees(ev, face, scale):
                return ev
        except Exception:
            pass
    ev = _OccEvaluator(surface)
    if _agrees(ev, face, scale):
        return ev
    return _FaceEvaluator(face)


# ----------------------------------------------------------------------------
# Loops
# ----------------------------------------------------------------------------

class LoopEdge:
    """One occurrence of an edge in a trimming loop.

    `edge` is the Part.Edge as found in the face's wire; `pcurve` its Geom2d
    curve on this face (for a seam, the pcurve of *this* occurrence), or a
    :class:`ProjectedPcurve` when the face has none or a bad one.  The loop
    runs along the pcurve from edge parameter `t_start` to `t_end` (t_start >
    t_end when it runs against the edge's parameterisation).  `shift` is a
    (du, dv) multiple of the periods added to the pcurve to make the loop
    continuous.  `snap_start` / `snap_end` are the uv offsets (within the
    model's tolerance) that make this occurrence start and end exactly at the
    loop's junction points; they are blended linearly along the occurrence.
    `seam`: the edge occurs twice in this face; `degenerated`: the edge is a
    pole (its whole uv segment maps to one world point).
    """

    def __init__(self, edge, pcurve, t_start, t_end, seam, degenerated):
        self.edge = edge
        self.pcurve = pcurve
        self.t_start = float(t_start)
        self.t_end = float(t_end)
        self.seam = bool(seam)
        self.degenerated = bool(degenerated)
        self.shift = np.zeros(2)
        self.snap_start = np.zeros(2)
        self.snap_end = np.zeros(2)

    def raw_uv(self, t):
        """uv (k, 2) on the pcurve plus the period shift, without snapping."""
        self._detached()
        t = np.atleast_1d(np.asarray(t, dtype=float))
        c = self.pcurve
        out = np.empty((len(t), 2))
        for i, ti in enumerate(t):
            p = c.value(float(ti))
            out[i] = (p.x, p.y)
        return out + self.shift

    def uv(self, t):
        """uv (k, 2) on this occurrence's pcurve at edge parameters `t`
        (shifted by periods and snapped onto the loop's junction points)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = self.raw_uv(t)
        if self.snap_start.any() or self.snap_end.any():
            span = self.t_end - self.t_start
            s = (t - self.t_start) / span if span != 0 else np.zeros(len(t))
            s = np.clip(s, 0.0, 1.0)[:, None]
            out = out + (1.0 - s) * self.snap_start + s * self.snap_end
        return out

    def __getstate__(self):
        # pickled (a worker's result) without its Part objects: what is used
        # once the loops are built (the end points) is kept as numbers
        state = self.__dict__.copy()
        if self.pcurve is not None:
            state["_ends"] = (self.uv_start(), self.uv_end())
            state["_tolerance"] = self.tolerance()
        state["edge"] = state["pcurve"] = None
        return state

    def _detached(self):
        if self.pcurve is None:
            raise RuntimeError("this loop edge came from a worker process without its "
                               "pcurve; only its end points are known")

    def uv_start(self):
        if self.pcurve is None and "_ends" in self.__dict__:
            return self._ends[0].copy()
        return self.uv([self.t_start])[0]

    def uv_end(self):
        if self.pcurve is None and "_ends" in self.__dict__:
            return self._ends[1].copy()
        return self.uv([self.t_end])[0]

    def tolerance(self):
        """Largest BRep tolerance (world) of the edge and its vertices."""
        if self.edge is None and "_tolerance" in self.__dict__:
            return self._tolerance
        tol = 0.0
        try:
            tol = float(self.edge.Tolerance)
            for v in self.edge.Vertexes:
                tol = max(tol, float(v.Tolerance))
        except Exception:
            pass
        return tol

    def sample_params(self):
        """Edge parameters, in loop order, to draw this pcurve as a polyline."""
        name = type(self.pcurve).__name__
        n = 1 if name == "Line2d" else 32
        if name.startswith("BSpline"):
            try:
                n = int(min(256, max(32, 4 * self.pcurve.NbKnots)))
            except Exception:
                pass
        elif name == "ProjectedPcurve":
            n = 64
        return np.linspace(self.t_start, self.t_end, n + 1)


class _UV:
    __slots__ = ("x", "y")

    def __init__(self, x, y):
        self.x, self.y = x, y


class ProjectedPcurve:
    """A pcurve built by projecting the edge's 3D curve onto the surface.

    ``value(t)`` (t an edge parameter) projects the 3D point ``edge.valueAt(t)``
    with OCC (``Surface.parameter``) and picks, on a periodic surface, the
    period whose uv is nearest the polyline through the samples taken when
    it was built (so the pcurve is continuous).  Used when a face has no
    pcurve for an edge or one that leaves the edge's 3D curve by more than the
    model's tolerance."""

    def __init__(self, edge, surface, periods, samples=65, tolerance=None):
        self.edge = edge
        self.surface = surface
        self.periods = periods
        t0, t1 = float(edge.FirstParameter), float(edge.LastParameter)
        self.first, self.last = t0, t1
        ts = np.linspace(t0, t1, samples)
        uv = np.empty((samples, 2))
        prev = None
        worst = 0.0
        for i, t in enumerate(ts.tolist()):
            q = self._project(t)
            if prev is not None:
                q = self._unwrap(q, prev)
            uv[i] = q
            prev = q
            if tolerance is not None:
                c, x = edge.valueAt(t), surface.value(float(q[0]), float(q[1]))
                worst = max(worst, (c - x).Length)
        if tolerance is not None and not worst <= tolerance:
            raise ValueError("the edge's 3D curve is %.3g away from the surface "
                             "(tolerance %.3g)" % (worst, tolerance))
        self._ts, self._uv = ts, uv

    def _project(self, t):
        u, v = self.surface.parameter(self.edge.valueAt(float(t)))
        return np.array([u, v], dtype=float)

    def _unwrap(self, q, ref):
        for k, per in enumerate(self.periods):
            if per:
                q[k] += per * round((ref[k] - q[k]) / per)
        return q

    def value(self, t):
        t = float(t)
        guess = np.array([np.interp(t, self._ts, self._uv[:, 0]),
                          np.interp(t, self._ts, self._uv[:, 1])])
        try:
            q = self._unwrap(self._project(t), guess)
        except Exception:
            q = guess
        return _UV(float(q[0]), float(q[1]))


class Loop:
    """A closed trimming loop in uv.

    `edges`: the LoopEdge occurrences in loop order.  `uv` (n, 2): a polyline
    through the pcurves (closed implicitly: segment i joins node i to node
    (i+1) % n).  `segment_edge` (n,): index into `edges` of segment i.
    `pole` (n,): True on segments of degenerated edges.  `area`: signed
    shoelace area in uv (> 0 for the outer loop).  `max_gap`: the largest uv
    gap between consecutive pcurve ends (before joining them).
    """

    def __init__(self, edges, outer, uv, segment_edge, max_gap):
        self.edges = edges
        self.outer = bool(outer)
        self.uv = uv
        self.segment_edge = segment_edge
        self.pole = np.array([edges[k].degenerated for k in segment_edge], dtype=bool)
        self.max_gap = float(max_gap)
        self.area = signed_area(uv)


def signed_area(uv):
    """Shoelace signed area of the closed polygon `uv` (n, 2); > 0 if CCW."""
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _orientation_forward(shape):
    return shape.Orientation == "Forward"


#: OCC gives an unbounded direction (a cone's or a plane's) as +-2e100
UNBOUNDED = 1e100


def _normal_range(surface, face_range):
    """(u0, u1, v0, v1): in each direction that is not periodic, the face's
    ``ParameterRange`` within the surface's own range (``Surface.bounds()``,
    where finite); infinite in a periodic direction.  Past a cone's apex the
    surface goes on (the other nappe) with its normal turned round, so the
    face's end is the limit, not the surface's."""
    out = [-math.inf, math.inf, -math.inf, math.inf]
    try:
        b = [float(x) for x in surface.bounds()]
        periodic = (surface.isUPeriodic(), surface.isVPeriodic())
    except Exception:
        b, periodic = list(out), (False, False)
    for k in (0, 1):
        if periodic[k]:
            continue
        lo, hi = float(face_range[2 * k]), float(face_range[2 * k + 1])
        if abs(b[2 * k]) < UNBOUNDED:
            lo = max(lo, b[2 * k])
        if abs(b[2 * k + 1]) < UNBOUNDED:
            hi = min(hi, b[2 * k + 1])
        if math.isfinite(lo) and math.isfinite(hi) and lo < hi:
            out[2 * k], out[2 * k + 1] = lo, hi
    return tuple(out)


def _wire_occurrences(wire):
    """Every edge occurrence of `wire` through the wire's own iterator
    (``SubShapes``), orientations composed with the wire's.  FreeCAD 0.20
    lists a seam edge twice there, once per orientation; FreeCAD 1.0 lists
    each edge once.  Falls back to ``wire.Edges`` when the iterator is
    unavailable."""
    try:
        subs = [s for s in wire.SubShapes if s.ShapeType == "Edge"]
    except Exception:
        subs = []
    return subs if subs else list(wire.Edges)


def complete_occurrences(face, wire, edges):
    """What OCC's listings of `wire`'s edge occurrences may have dropped:
    returns (`edges` with each edge of ``wire.Edges`` it lacks appended,
    [the reversed occurrence of each seam edge of `face` listed once]).

    OCC's wire explorer (``OrderedEdges``) drops occurrences where the wire
    passes a vertex more than twice: a torus loop through the corner where
    its u and v seams meet passes it four times and loses a seam
    occurrence (and on fuzz seed 340 it lists 3 of 12).  FreeCAD 1.0's
    ``SubShapes`` lists each edge once.  A seam is used twice by its face,
    once per pcurve (OCC picks the pcurve by the edge's orientation), so a
    seam edge listed once may have lost its other use.  That is only a
    candidate: an edge lying on a surface's seam may also be used once (by
    each of two faces sharing the surface, or where the face's boundary runs
    along part of the seam), and isSeam cannot tell; `FaceDomain` tries the
    candidates only when OCC's listing does not close, fewest first.  The
    order does not matter: `FaceDomain._chain` orders occurrences by their
    uv ends."""
    edges = list(edges)
    reg = ShapeRegistry()
    uses = []
    for e in edges:
        k = reg.add(e)
        if k == len(uses):
            uses.append(0)
        uses[k] += 1
    try:
        listed = list(wire.Edges)
    except Exception:
        listed = []
    for e in listed:
        if reg.find(e) is None:
            reg.add(e)
            uses.append(1)
            edges.append(e)
    others = None
    reversals = []
    for k, n in enumerate(uses):
        e = reg.items[k]
        if n != 1 or e.Degenerated or e.Orientation not in ("Forward", "Reversed"):
            continue
        try:
            seam = bool(e.isSeam(face))
        except Exception:
            seam = False
        if not seam:
            continue
        if others is None:
            others = ShapeRegistry()
            for w in face.Wires:
                if not w.isSame(wire):
                    for o in w.Edges:
                        others.add(o)
        if others.find(e) is None:
            reversals.append(e.reversed())
    return edges, reversals


class FaceDomain:
    """The uv domain and surface evaluation of one `Part.Face`.

    Attributes
    ----------
    face : Part.Face
    name : str                      used in error messages
    reversed : bool                 the face is "Reversed": outward normal is
                                    -(Su x Sv); see the module docstring
    loops : list[Loop]              loops[0] is the outer loop (CCW in uv),
                                    the others holes (CW in uv)
    poles : list[(LoopEdge, xyz)]   degenerated edges and their world point
    bounds : (umin, umax, vmin, vmax) uv box containing every loop
    periods : (pu or None, pv or None)
    evaluator_kind : str            "plane", "cylinder", "cone", "sphere",
                                    "torus", "bspline", "occ" or "face"
    scale : float                   bounding-box diagonal of the face (world)
    """

    def __init__(self, face, name=None, project=False):
        if not hasattr(face, "ShapeType") or face.ShapeType != "Face":
            raise TypeError("FaceDomain needs a Part.Face, got %r"
                            % getattr(face, "ShapeType", type(face).__name__))
        self.face = face
        self.name = name or "Face(hash=%d)" % face.hashCode()
        self.reversed = face.Orientation == "Reversed"
        self.project = bool(project)
        #: messages about repairs made while building the loops (a pcurve
        #: built by projection, a gap closed within tolerance), for reports
        self.warnings = []
        try:
            self.scale = float(face.BoundBox.DiagonalLength) or 1.0
            surface = face.Surface
            self.periods = (surface.UPeriod() if surface.isUPeriodic() else None,
                            surface.VPeriod() if surface.isVPeriodic() else None)
        except Exception as ex:
            raise FaceDomainError(self.name, "surface unreadable (%s)" % ex)
        self._surface = surface
        self._ev = _make_evaluator(face, self.scale)
        self.evaluator_kind = self._ev.kind
        self.normal_range = _normal_range(surface, face.ParameterRange)
        self.loops = self._build_loops()
        self.poles = [(le, _vec(le.edge.Vertexes[0].Point))
                      for lp in self.loops for le in lp.edges if le.degenerated]
        pts = np.vstack([lp.uv for lp in self.loops])
        u0, u1, v0, v1 = face.ParameterRange
        self.bounds = (min(u0, pts[:, 0].min()), max(u1, pts[:, 0].max()),
                       min(v0, pts[:, 1].min()), max(v1, pts[:, 1].max()))
        self.include(pts)
        self._segs = None

    def __getstate__(self):
        # a worker's result travels without Part objects; attach() gives
        # them back in the receiving process
        state = self.__dict__.copy()
        state["face"] = state["_surface"] = state["_ev"] = None
        state.pop("_d1_last", None)
        return state

    def attach(self, face):
        """Re-attach this process's Part.Face to a domain pickled in a
        worker (same face, loaded from the same shape): the surface and its
        evaluator are set up again; the loops keep their uv."""
        self.face = face
        self._surface = face.Surface
        self._ev = _make_evaluator(face, self.scale)
        self._d1_last = None
        if self._ev.kind != self.evaluator_kind:
            raise RuntimeError("face %s: evaluator %s after the copy, %s before"
                               % (self.name, self._ev.kind, self.evaluator_kind))
        return self

    #: relative margin (of the extent on each axis) by which `bounds` cover
    #: every point given to `include`: round-off in pcurve evaluation never
    #: puts a boundary point outside them
    BOUNDS_MARGIN = 1e-6

    def include(self, uv):
        """Widen `bounds` so that they cover the uv points (m, 2) with a
        margin of BOUNDS_MARGIN of the extent on each axis."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        u0, u1, v0, v1 = self.bounds
        if len(uv):
            u0, u1 = min(u0, uv[:, 0].min()), max(u1, uv[:, 0].max())
            v0, v1 = min(v0, uv[:, 1].min()), max(v1, uv[:, 1].max())
        mu = self.BOUNDS_MARGIN * max(u1 - u0, 1e-300)
        mv = self.BOUNDS_MARGIN * max(v1 - v0, 1e-300)
        b = self.bounds
        self.bounds = (min(b[0], u0 - mu) if len(uv) else b[0] - mu,
                       max(b[1], u1 + mu) if len(uv) else b[1] + mu,
                       min(b[2], v0 - mv) if len(uv) else b[2] - mv,
                       max(b[3], v1 + mv) if len(uv) else b[3] + mv)
        self._segs = None
        return self.bounds

    # -- loops ---------------------------------------------------------------

    def _projected(self, e, why):
        """A ProjectedPcurve for edge `e`, recording `why` as a warning."""
        try:
            pc = ProjectedPcurve(e, self._surface, self.periods,
                                 tolerance=10.0 * max(float(e.Tolerance), 1e-7 * self.scale))
        except Exception as ex:
            raise FaceDomainError(self.name, "%s, and projecting the 3D curve failed (%s)"
                                  % (why, ex))
        if not self.project:
            self.warnings.append("%s: pcurve built by projecting the 3D curve" % why)
        return pc, pc.first, pc.last

    def _pcurve_deviation(self, e, pcurve, first, last):
        """Largest world distance between S(pcurve(t)) and the edge's 3D
        curve at a few parameters (edge parameters mapped linearly onto the
        pcurve's range)."""
        e0, e1 = float(e.FirstParameter), float(e.LastParameter)
        worst = 0.0
        for s in (0.0, 0.25, 0.5, 0.75, 1.0):
            tp = first + s * (last - first)
            te = e0 + s * (e1 - e0)
            q = pcurve.value(tp)
            x = self._ev.d1_at(float(q.x), float(q.y))[0]
            c = e.valueAt(te)
            worst = max(worst, math.sqrt((x[0] - c.x) ** 2 + (x[1] - c.y) ** 2
                                         + (x[2] - c.z) ** 2))
        return worst

    @staticmethod
    def _listed_edges(wire):
        """The wire's edge occurrences as OCC lists them: the longer of the
        wire explorer's (``OrderedEdges``) and the wire iterator's."""
        try:
            edges = wire.OrderedEdges
        except Exception:
            edges = []
        every = _wire_occurrences(wire)
        return list(every if len(edges) < len(every) else edges)

    def _occurrences(self, edges):
        """LoopEdges (pcurve, traversal and seam flag each) of the edge
        occurrences `edges`, unordered."""
        face = self.face
        # INTERNAL / EXTERNAL edges lie on the face but bound nothing
        edges = [e for e in edges if e.Orientation in ("Forward", "Reversed")]
        if not edges:
            raise FaceDomainError(self.name, "empty wire")
        occ = []
        for k, e in enumerate(edges):
            res = None
            why = None
            if self.project and not e.Degenerated:
                why = "Edge of the wire #%d" % (k + 1)
            else:
                try:
                    res = face.curveOnSurface(e)
                except Exception as ex:
                    why = "no pcurve for an edge (%s)" % ex
                if not res and why is None:
                    why = "an edge has no pcurve on the face"
            if res and not e.Degenerated:
                try:
                    dev = self._pcurve_deviation(e, *res)
                except Exception:
                    dev = 0.0
                allowed = 10.0 * max(float(e.Tolerance), 1e-7 * self.scale)
                if not dev <= allowed:
                    why = ("an edge's pcurve leaves its 3D curve by %.3g (> %.3g)"
                           % (dev, allowed))
                    try:
                        res = self._projected(e, why)
                    except FaceDomainError:
                        # the 3D curve is off the surface too: the pcurve is
                        # the face's own boundary, keep it
                        self.warnings.append("%s; kept (the 3D curve is not on the "
                                             "surface either)" % why)
            if not res:
                if e.Degenerated:
                    raise FaceDomainError(self.name, why or "a degenerated edge has no pcurve")
                res = self._projected(e, why)
            pcurve, first, last = res
            # Edges explored from the face carry the face orientation composed
            # in; traverse them as in the forward face so loops are CCW in uv.
            forward = _orientation_forward(e) != self.reversed
            t0, t1 = (first, last) if forward else (last, first)
            try:
                seam = bool(e.isSeam(face))
            except Exception:
                seam = False
            occ.append(LoopEdge(e, pcurve, t0, t1, seam, e.Degenerated))
        return occ

    def _uv_tolerance(self, occ):
        """The exact-model closure tolerance in uv: 1e-5 of the uv diagonal."""
        u0, u1, v0, v1 = self.face.ParameterRange
        ext = math.hypot(u1 - u0, v1 - v0)
        return max(1e-9, 1e-5 * ext)

    def _world_gap(self, a, b):
        """World length of the straight uv segment from `a` to `b` (2,),
        measured with the metric at three points along it (an upper bound of
        the 3D gap the segment closes)."""
        d = np.asarray(b, float) - np.asarray(a, float)
        if not d.any():
            return 0.0
        pts = np.array([a + s * d for s in (0.0, 0.5, 1.0)])
        try:
            m = self.metric(pts)
        except Exception:
            return math.inf
        q = m[:, 0] * d[0] ** 2 + 2.0 * m[:, 1] * d[0] * d[1] + m[:, 2] * d[1] ** 2
        return float(np.sqrt(np.maximum(q, 0.0)).max())

    #: A junction whose uv gap exceeds this multiple of the exact-model uv
    #: tolerance (1e-5 of the uv diagonal) never closes by world tolerance.
    MAX_UV_GAP = 100.0

    def _closes(self, a, b, end, start, uv_tol):
        """True when the junction from `a`'s end (uv `end`) to `b`'s start
        (uv `start`) closes within tolerance: in uv within the exact-model
        `uv_tol`, or, when the uv gap is below MAX_UV_GAP x `uv_tol`, in the
        world within twice the largest BRep tolerance of the two edges and
        their vertices (each pcurve end may be anywhere in its vertex's
        tolerance sphere).  Returns (ok, uv gap, world gap)."""
        gap = float(np.hypot(*(start - end)))
        if gap <= uv_tol:
            return True, gap, 0.0
        if gap > self.MAX_UV_GAP * uv_tol:
            # at a pole a whole period of u has no world length: a gap that
            # large in uv is a loop out of order, whatever the metric says
            return False, gap, self._world_gap(end, start)
        world = self._world_gap(end, start)
        tol = max(a.tolerance(), b.tolerance(), 1e-7 * self.scale)
        return world <= 2.0 * tol, gap, world

    def _chain(self, occ):
        """Order occurrences so each starts where the previous ends (in uv),
        shifting pcurves by whole periods where needed, then snap every
        junction closed.  Returns (occ, gap), gap the largest uv gap closed.

        A junction closes when its uv gap is below the exact-model tolerance
        or its world length (through the metric) is within the BRep
        tolerances of the edges and vertices involved (see `_closes`);
        otherwise FaceDomainError names the gap."""
        tol = self._uv_tolerance(occ)
        pu, pv = self.periods

        def best_shift(a, b):
            """Period shift s making b + s closest to a; returns (dist, s)."""
            d = a - b
            s = np.zeros(2)
            if pu:
                s[0] = pu * round(d[0] / pu)
            if pv:
                s[1] = pv * round(d[1] / pv)
            return float(np.hypot(*(d - s))), s

        rest = list(occ[1:])
        chain = [occ[0]]
        while rest:
            last = chain[-1]
            end = last.uv_end()
            plain = [float(np.hypot(*(end - le.uv_start()))) for le in rest]
            if self._closes(last, rest[0], end, rest[0].uv_start(), tol)[0]:
                k, s = 0, np.zeros(2)  # keep the wire explorer's order when it fits
            else:
                k = int(np.argmin(plain))
                d, s = plain[k], np.zeros(2)
                if not self._closes(last, rest[k], end, rest[k].uv_start(), tol)[0]:
                    # maybe a pcurve stored one period away
                    shifted = [best_shift(end, le.uv_start()) for le in rest]
                    k2 = int(np.argmin([c[0] for c in shifted]))
                    if shifted[k2][0] < d:
                        k, s = k2, shifted[k2][1]
            le = rest.pop(k)
            le.shift = le.shift + s
            chain.append(le)
        gaps, worst = [], None
        n = len(chain)
        for i in range(n):
            a, b = chain[i], chain[(i + 1) % n]
            end, start = a.uv_end(), b.uv_start()
            ok, gap, world = self._closes(a, b, end, start, tol)
            gaps.append(gap)
            if not ok and (worst is None or gap > worst[0]):
                worst = (gap, world, max(a.tolerance(), b.tolerance()))
        if worst is not None:
            raise FaceDomainError(
                self.name, "loop does not close in uv (gap %.3g > %.3g; world gap %.3g "
                "> 2 x tolerance %.3g)" % (worst[0], tol, worst[1], worst[2]))
        # close every junction exactly, at the uv whose surface point is
        # nearest the edges' shared 3D vertex (the edge nodes are shared by
        # the faces: trust the geometry)
        closed = 0
        for i in range(n):
            a, b = chain[i], chain[(i + 1) % n]
            end, start = a.uv_end(), b.uv_start()
            if not (end - start).any():
                continue
            j = self._junction_uv(a, b, end, start)
            a.snap_end = a.snap_end + (j - end)
            b.snap_start = b.snap_start + (j - start)
            if gaps[i] > tol:
                closed += 1
        if closed:
            self.warnings.append("%d loop gap(s) up to %.3g in uv closed within the model's "
                                 "tolerance" % (closed, max(gaps)))
        return chain, max(gaps)

    def _junction_uv(self, a, b, end, start):
        """The uv, among the two pcurve ends and their midpoint, whose surface
        point is nearest the 3D point where edge `b` starts."""
        cands = [end, start, 0.5 * (end + start)]
        try:
            c = b.edge.valueAt(b.t_start) if not b.degenerated else a.edge.valueAt(a.t_end)
            target = np.array([c.x, c.y, c.z])
            x = self.xyz(np.array(cands))
            k = int(np.argmin(np.linalg.norm(x - target, axis=1)))
        except Exception:
            k = 2
        return np.asarray(cands[k], dtype=float)

    #: most subsets of seam reversals `_closed_loop` tries
    MAX_COMPLETIONS = 64

    def _closed_loop(self, wire):
        """`_chain` of the wire's occurrences.  When they do not close: with
        the edges OCC's listing dropped put back, and then with each subset
        of the candidate seam reversals, fewest first (see
        :func:`complete_occurrences`); the first that closes is the loop."""
        n_warnings = len(self.warnings)
        listed = self._listed_edges(wire)
        try:
            return self._chain(self._occurrences(listed))
        except FaceDomainError as first:
            edges, reversals = complete_occurrences(self.face, wire, listed)
            tries = 0
            for r in range(len(reversals) + 1):
                for extra in itertools.combinations(reversals, r):
                    if r == 0 and len(edges) == len(listed):
                        continue
                    tries += 1
                    if tries > self.MAX_COMPLETIONS:
                        raise first from None
                    del self.warnings[n_warnings:]
                    try:
                        return self._chain(self._occurrences(edges + list(extra)))
                    except FaceDomainError:
                        pass
            del self.warnings[n_warnings:]
            raise first from None

    def _build_loops(self):
        face = self.face
        try:
            wires = face.Wires
            outer = face.OuterWire
        except Exception as ex:
            raise FaceDomainError(self.name, "wires unreadable (%s)" % ex)
        if not wires:
            raise FaceDomainError(self.name, "face has no wire")
        loops = []
        for w in wires:
            if not any(e.Orientation in ("Forward", "Reversed") for e in w.Edges):
                self.warnings.append("a wire of internal edges ignored (the mesh does not "
                                     "follow it)")
                continue
            occ, gap = self._closed_loop(w)
            uv, seg = [], []
            for k, le in enumerate(occ):
                pts = le.uv(le.sample_params()[:-1])
                uv.append(pts)
                seg.extend([k] * len(pts))
            uv = np.vstack(uv)
            if len(uv) < 3 and not any(le.degenerated for le in occ):
                raise FaceDomainError(self.name, "loop with fewer than 3 uv points")
            loops.append(Loop(occ, w.isSame(outer), uv, np.array(seg, dtype=int), gap))
        if not loops:
            raise FaceDomainError(self.name, "face has no boundary wire")
        # The outer loop encloses the others, so it has the largest uv area.
        # OCC's OuterWire is a heuristic (it picked a small closed BSpline hole
        # on a cylinder whose boundary runs along the seam): the area decides.
        k = int(np.argmax([abs(lp.area) for lp in loops]))
        if sum(lp.outer for lp in loops) == 1 and not loops[k].outer:
            self.warnings.append("OCC's outer wire is not the largest loop in uv: the "
                                 "largest is taken as the outer loop")
        for i, lp in enumerate(loops):
            lp.outer = i == k
        loops.sort(key=lambda lp: not lp.outer)
        if loops[0].area <= 0:
            raise FaceDomainError(self.name, "outer loop is not counter-clockwise in uv "
                                  "(area %.3g)" % loops[0].area)
        for lp in loops[1:]:
            if lp.area >= 0:
                raise FaceDomainError(self.name, "hole loop is not clockwise in uv "
                                      "(area %.3g)" % lp.area)
        return loops

    # -- evaluation (vectorised) -------------------------------------------

    @staticmethod
    def _split(uv):
        uv = np.asarray(uv, dtype=float)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValueError("uv must have shape (m, 2), got %r" % (uv.shape,))
        return uv[:, 0], uv[:, 1]

    def d1(self, uv):
        """(xyz, xu, xv), each (m, 3) world units, at uv (m, 2).

        The last call's points and values are kept: the mesher asks for the
        points of a batch and then for their normals (:meth:`normal`), both
        through here, and on a BSpline face each evaluation costs a few
        hundred microseconds whatever the batch size.  The same uv bytes
        give the same values (the evaluation is deterministic), returned as
        fresh copies, so callers may change them."""
        u, v = self._split(uv)
        key = (u.tobytes(), v.tobytes())
        last = self.__dict__.get("_d1_last")
        if last is not None and last[0] == key:
            p, su, sv = last[1]
            return p.copy(), su.copy(), sv.copy()
        p, su, sv = self._ev.d1(u, v)
        p, su, sv = np.asarray(p), np.asarray(su), np.asarray(sv)
        self._d1_last = (key, (p.copy(), su.copy(), sv.copy()))
        return p, su, sv

    def xyz(self, uv):
        """World points (m, 3) of uv (m, 2)."""
        return self.d1(uv)[0]

    def metric_grid(self, us, vs):
        """:meth:`metric` on the tensor grid of the u values ``us`` and the v
        values ``vs``: (len(vs) * len(us), 3), row j * len(us) + i at
        (us[i], vs[j]) (``numpy.meshgrid(us, vs)`` order)."""
        grid = getattr(self._ev, "grid_d1", None)
        if grid is None:
            uu, vv = np.meshgrid(np.asarray(us, dtype=float), np.asarray(vs, dtype=float))
            return self.metric(np.column_stack([uu.ravel(), vv.ravel()]))
        _, su, sv = grid(us, vs)
        su = su.reshape(-1, 3)
        sv = sv.reshape(-1, 3)
        return np.stack([np.einsum("ij,ij->i", su, su),
                         np.einsum("ij,ij->i", su, sv),
                         np.einsum("ij,ij->i", sv, sv)], axis=1)

    def metric(self, uv):
        """First fundamental form (E, F, G) as (m, 3) at uv (m, 2):
        E = xu.xu, F = xu.xv, G = xv.xv (world length squared per uv^2)."""
        _, su, sv = self.d1(uv)
        return np.stack([np.einsum("ij,ij->i", su, su),
                         np.einsum("ij,ij->i", su, sv),
                         np.einsum("ij,ij->i", sv, sv)], axis=1)

    def surface_distance(self, xyz, uv0, iterations=4, exact_max=2000):
        """(m,) world distance from points ``xyz`` (m, 3) to the face's
        surface, starting from uv guesses ``uv0`` (m, 2).

        Damped Gauss-Newton steps (batched) move each guess towards the foot
        of the perpendicular, a step being kept only where it brings the
        surface point closer, so every value is an upper bound of the true
        distance. The largest values are then replaced by OCC's exact
        projection (``Surface.parameter``), in decreasing order, until the
        next upper bound is below the largest exact one (at most
        ``exact_max`` projections): the maximum is exact even near poles and
        seams, where uv guesses are poor."""
        xyz = np.asarray(xyz, dtype=float).reshape(-1, 3)
        uv = np.array(uv0, dtype=float).reshape(-1, 2)
        p, su, sv = (np.array(a, dtype=float) for a in self.d1(uv))
        d = np.linalg.norm(xyz - p, axis=1)
        for _ in range(iterations):
            step = gauss_newton_step(su, sv, xyz - p)
            trial = uv + step
            pt, sut, svt = self.d1(trial)
            dt = np.linalg.norm(xyz - pt, axis=1)
            better = dt < d
            uv[better], p[better], su[better], sv[better] = (
                trial[better], pt[better], sut[better], svt[better])
            d[better] = dt[better]
        surface = self.face.Surface
        worst = 0.0
        for i in np.argsort(-d)[:exact_max].tolist():
            if d[i] <= worst:
                break
            x = xyz[i]
            try:
                u, v = surface.parameter(_fc_vector(x))
                q = surface.value(u, v)
                di = math.sqrt((x[0] - q.x) ** 2 + (x[1] - q.y) ** 2 + (x[2] - q.z) ** 2)
            except Exception:
                di = d[i]
            d[i] = min(d[i], di)
            worst = max(worst, d[i])
        return d

    def normal(self, uv):
        """Unit outward normals (m, 3) at uv (m, 2) (face orientation applied).

        Where xu x xv vanishes (poles, apexes) the normal is the limit taken
        from a point nudged towards the middle of the parameter range.  A uv
        point past the surface's own range in a direction that is not
        periodic (the bounds' margin past a sphere's pole) whose normal
        faces against the normal at the range's end takes the end's: past
        a pole xu turns round and xu x xv points into the solid.  Elsewhere
        past the range (a BSpline's extrapolation by the margin) the value
        is kept."""
        uv = np.array(uv, dtype=float)
        n = self._normal_raw(uv)        # checks uv's shape
        if len(uv):
            inside = self._clamp_to_surface(uv)
            moved = np.nonzero((inside != uv).any(axis=1))[0]
            if len(moved):
                end = self._normal_raw(inside[moved])
                turned = np.einsum("ij,ij->i", n[moved], end) < 0.0
                n[moved[turned]] = end[turned]
        return n

    def _normal_raw(self, uv):
        """:meth:`normal` without the check past the surface's range."""
        _, su, sv = self.d1(uv)
        n = np.cross(su, sv)
        ln = np.linalg.norm(n, axis=1)
        ref = np.linalg.norm(su, axis=1) * np.linalg.norm(sv, axis=1)
        bad = ~(ln > 1e-12 * np.maximum(ref, 1e-300)) | (ln == 0)
        if bad.any():
            u0, u1, v0, v1 = self.bounds
            mid = np.array([0.5 * (u0 + u1), 0.5 * (v0 + v1)])
            q = uv[bad]
            q = q + 1e-7 * (mid - q) + 1e-9 * np.array([u1 - u0, v1 - v0])
            _, a, b = self.d1(q)
            n[bad] = np.cross(a, b)
            ln[bad] = np.linalg.norm(n[bad], axis=1)
        n = n / ln[:, None]
        return -n if self.reversed else n

    # -- evaluation (scalar) -----------------------------------------------

    def d1_at(self, u, v):
        """(xyz, xu, xv) at one uv point, as 3-tuples of floats (world)."""
        return self._ev.d1_at(float(u), float(v))

    def xyz_at(self, u, v):
        """World point of (u, v) as a tuple (x, y, z)."""
        return self._ev.d1_at(float(u), float(v))[0]

    def metric_at(self, u, v):
        """(E, F, G) at one uv point, as floats."""
        _, a, b = self._ev.d1_at(float(u), float(v))
        return (a[0] * a[0] + a[1] * a[1] + a[2] * a[2],
                a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
                b[0] * b[0] + b[1] * b[1] + b[2] * b[2])

    def _clamp_to_surface(self, uv):
        """A float copy of uv (m, 2) with each coordinate clamped to
        ``normal_range`` (the surface's own range where it is not
        periodic)."""
        uv = np.array(uv, dtype=float)
        u0, u1, v0, v1 = self.normal_range
        np.clip(uv[:, 0], u0, u1, out=uv[:, 0])
        np.clip(uv[:, 1], v0, v1, out=uv[:, 1])
        return uv

    def normal_at(self, u, v):
        """Unit outward normal at one uv point, as a tuple (see :meth:`normal`
        for points past the surface's range)."""
        r = self.normal_range
        if not (r[0] <= u <= r[1] and r[2] <= v <= r[3]):
            return tuple(float(c) for c in self.normal(np.array([[u, v]], float))[0])
        _, a, b = self._ev.d1_at(float(u), float(v))
        n = (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
        ln = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if not ln > 1e-12 * math.sqrt((a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
                                      * (b[0] ** 2 + b[1] ** 2 + b[2] ** 2)) or ln == 0:
            return tuple(float(c) for c in self.normal(np.array([[u, v]], float))[0])
        k = -1.0 / ln if self.reversed else 1.0 / ln
        return (n[0] * k, n[1] * k, n[2] * k)

    # -- domain --------------------------------------------------------------

    def _segments(self):
        if self._segs is None:
            a = np.vstack([lp.uv for lp in self.loops])
            b = np.vstack([np.roll(lp.uv, -1, axis=0) for lp in self.loops])
            self._segs = (a, b)
        return self._segs

    def inside(self, uv):
        """Boolean mask (m,): uv points inside the trimmed domain (even-odd
        rule over the loop polylines; points on a loop are undefined)."""
        u, v = self._split(uv)
        a, b = self._segments()
        out = np.zeros(len(u), dtype=bool)
        chunk = max(1, 2_000_000 // max(1, len(a)))
        for s in range(0, len(u), chunk):
            pu = u[s:s + chunk, None]
            pv = v[s:s + chunk, None]
            ay, by = a[None, :, 1], b[None, :, 1]
            straddle = (ay > pv) != (by > pv)
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = a[None, :, 0] + (pv - ay) * (b[None, :, 0] - a[None, :, 0]) / (by - ay)
            cross = straddle & (pu < xc)
            out[s:s + chunk] = (np.count_nonzero(cross, axis=1) % 2) == 1
        return out

    def sample_interior(self, n, rng=None):
        """`n` uv points (n, 2) uniformly distributed *in uv* over the
        trimmed domain: rejection sampling in `bounds`, and where few points
        fall inside (RASTER_BELOW), in the cells of a raster of `bounds`
        that are not wholly outside; on a sliver that rejection sampling
        cannot hit, the rest are found near the loops (inside, but not
        uniform)."""
        if n < 0:
            raise ValueError("n must be >= 0")
        rng = np.random.default_rng(rng)
        u0, u1, v0, v1 = self.bounds
        got = []
        total = tried = 0
        raster = None
        for _ in range(1000):
            if total >= n:
                break
            m = max(64, 2 * (n - total))
            if raster is None and tried and total < self.RASTER_BELOW * tried:
                # the box's points still to test, times the segments each
                rate = max(total, 0.5) / tried
                if (n - total) / rate * len(self._segments()[0]) > self.RASTER_WORK:
                    raster = self._sampling_cells()
                    if raster is None:
                        break
            if raster is None:
                q = np.column_stack([u0 + (u1 - u0) * rng.random(m),
                                     v0 + (v1 - v0) * rng.random(m)])
                q = q[self.inside(q)]
                tried += m
            else:
                q = self._sample_cells(raster, m, rng)
            got.append(q)
            total += len(q)
        pts = np.vstack(got) if got else np.zeros((0, 2))
        if len(pts) < n:
            # a sliver covers almost none of its uv box: sample near the
            # loops instead, stepping inward from random boundary points
            pts = np.vstack([pts, self._sample_near_loops(n - len(pts), rng)])
        if len(pts) < n:
            raise ValueError("face %s: could not sample %d interior points" % (self.name, n))
        return pts[:n]

    #: sample_interior draws its points from the raster cells that are not
    #: wholly outside once fewer than this share of the box's points fell
    #: inside (piattello's ring faces took 40 rounds of thousands of points
    #: against their thousands of segments: 400 points on each of its 313
    #: faces 3.3 s, 0.8 s through the raster; where most of the box is
    #: inside, building the raster costs more than the test it saves:
    #: CrankArm 0.06 s against 0.12 s).
    RASTER_BELOW = 0.25
    #: ... and the box's points still to test times the loop segments
    #: exceed this (about 10 ms of the even-odd test).
    RASTER_WORK = 3e6

    def _sampling_cells(self):
        """(cell states (nv, nu) flattened, the indices of the cells not
        wholly outside, nu, nv) of an :class:`OutsideRaster` of the loops
        over `bounds`; None when every cell is outside."""
        from ..core.triangulate.sizecache import OutsideRaster
        states = OutsideRaster([lp.uv for lp in self.loops], self.bounds).cell_states()
        nv, nu = states.shape
        flat = states.ravel()
        cand = np.flatnonzero(flat != 1)
        return (flat, cand, nu, nv) if len(cand) else None

    def _sample_cells(self, raster, m, rng):
        """The inside ones of `m` points drawn uniformly over the raster's
        cells that are not wholly outside (uniform over those cells, so the
        inside ones are uniform over the domain); a cell wholly inside keeps
        its points untested, only the boundary band takes the exact test."""
        flat, cand, nu, nv = raster
        u0, u1, v0, v1 = self.bounds
        c = cand[rng.integers(len(cand), size=m)]
        q = np.column_stack([u0 + ((c % nu) + rng.random(m)) * ((u1 - u0) / nu),
                             v0 + ((c // nu) + rng.random(m)) * ((v1 - v0) / nv)])
        keep = flat[c] == 0
        band = np.flatnonzero(flat[c] == 2)
        if len(band):
            keep[band] = self.inside(q[band])
        return q[keep]

    def _sample_near_loops(self, n, rng):
        """Up to `n` inside points found by stepping from random points of
        the loop polylines along the segment's normals (both sides, lengths
        from 1e-1 down to 1e-9 of the segment); for slivers, not uniform."""
        a, b = self._segments()
        if not len(a) or n <= 0:
            return np.zeros((0, 2))
        d = b - a
        ln = np.hypot(d[:, 0], d[:, 1])
        ok = ln > 0
        a, d, ln = a[ok], d[ok], ln[ok]
        if not len(a):
            return np.zeros((0, 2))
        nrm = np.column_stack([-d[:, 1], d[:, 0]]) / ln[:, None]
        got, total = [], 0
        for _ in range(20):
            if total >= n:
                break
            m = max(64, 4 * (n - total))
            k = rng.integers(len(a), size=m)
            t = rng.random(m)[:, None]
            step = (10.0 ** -rng.uniform(1, 9, m)) * ln[k] * rng.choice([-1.0, 1.0], m)
            q = a[k] + t * d[k] + step[:, None] * nrm[k]
            q = q[self.inside(q)]
            got.append(q)
            total += len(q)
        return np.vstack(got) if got else np.zeros((0, 2))

    def metric_area(self):
        """World area of the trimmed face: midpoint rule for the integral of
        sqrt(EG - F^2) over a 200 x 200 uv grid masked by `inside`.
        For tests and diagnostics (coarse, about 1 %)."""
        u0, u1, v0, v1 = self.bounds
        k = 200
        du, dv = (u1 - u0) / k, (v1 - v0) / k
        gu, gv = np.meshgrid(u0 + du * (np.arange(k) + 0.5), v0 + dv * (np.arange(k) + 0.5))
        q = np.column_stack([gu.ravel(), gv.ravel()])
        q = q[self.inside(q)]
        m = self.metric(q)
        return float(np.sum(np.sqrt(np.maximum(m[:, 0] * m[:, 2] - m[:, 1] ** 2, 0.0))) * du * dv)
