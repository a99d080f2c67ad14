"""Mesh optimisation after the front: edge swaps and smoothing.

Both work in uv and keep every triangle clearly counter-clockwise in uv; the
boundary nodes never move. Element shape is measured with the shape measure
``q = 4 sqrt(3) A / (l1^2 + l2^2 + l3^2)`` (1 for equilateral, 0 degenerate):
on the world triangle when world points are available, otherwise in the
surface metric averaged over the triangle's vertices.

* Swaps: an interior edge is flipped when that raises the worse of its two
  triangles (ties broken by the better one), unless the new edge leaves the
  surface (spans more than about 40 degrees of its normal curvature, see
  CHORD_MIN) further than the old one.
* Smoothing: each free vertex is moved towards the mean of the "ideal" apexes
  of its ring edges (the apex making each ring edge an equilateral triangle
  in the local metric). Under a locally constant metric this is the metric
  analogue of Laplacian smoothing that respects grading. A move is kept only
  when the worst element of the ring does not get worse.

With the sizes at the vertices (``sizes``), neither operation may push an
edge further out of the size band [SIZE_LO, SIZE_HI] x the target (the mean
of its ends' sizes), lengths measured like the shape: a swap's new edge must
be no further out of the band than the edge it replaces, and a move may not
take a ring edge further out than it was. Shape comes first for elements
worse than Q_SHAPE_FIRST, and where the sizes at an edge's ends differ by
more than SIZE_STEP (a fast grading) the edge is not held to a band. Shape-only smoothing otherwise
shortens edges next to the boundary band to about 0.63 of the size (the
cylinder bench case) to gain a little shape elsewhere.
"""

import math

from .kernel import clearly_ccw

__all__ = ["Optimizer"]

_NEXT = (1, 2, 0)
_PREV = (2, 0, 1)
_Q = 4.0 * math.sqrt(3.0)
_COMPASS = ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0),
            (0.7071, 0.7071), (-0.7071, 0.7071), (0.7071, -0.7071), (-0.7071, -0.7071))

#: Edge length band (times the target size) that the optimiser keeps edges
#: in when it knows the sizes: the bench's size conformance band, a little
#: inside it since the target here is the mean of the end sizes.
SIZE_LO, SIZE_HI = 0.72, 1.38
#: The size guard is off for edges whose end sizes differ by more than this
#: factor, and for elements worse than Q_SHAPE_FIRST (shape comes first).
SIZE_STEP = 1.25
Q_SHAPE_FIRST = 0.6
#: An interior edge longer than SIZE_SPLIT x the size at its midpoint is split
#: when no new edge gets shorter than SPLIT_MIN_EDGE x the mean size of its ends.
SIZE_SPLIT = 1.4
SPLIT_MIN_EDGE = 0.7
#: A swap may not create an edge that spans a large angle of the surface's
#: normal curvature and so cuts through the solid (unless the edge it
#: replaces is worse): a world chord shorter than CHORD_MIN x its length in
#: the surface metric (0.98 is about 40 degrees of a circle) is the cheap
#: filter, its sag along the surface normal (SAG_MAX) the verdict.  On a narrow strip of
#: a curved face (the M6 screw's thread crest: 0.125 mm wide on a 3 mm
#: radius, elements of 1.3 mm) every triangle is a sliver in the surface's
#: metric, and the world shape measure alone preferred triangles reaching a
#: quarter turn ahead across the bore; they folded over their neighbours and
#: Gmsh refused the surface as self-intersecting.
CHORD_MIN = 0.98
#: chord_ratio gives no verdict where the ends' metric coefficients E or G
#: differ by more than this fraction of their sum.
METRIC_SAME = 0.1
#: The chord test is a cheap filter; the verdict is the chord's sag along
#: the surface normal over its length (normal_sag), refused above SAG_MAX
#: (0.088 is an edge spanning 40 degrees of a circle) when the replaced edge
#: sags less.
SAG_MAX = 0.088
#: Smoothing leaves a vertex alone when its ideal point is nearer than this
#: fraction of its size (metric).
STILL = 0.03


def _pole_lines(mesh, poles):
    """{vertex: (du, dv)}: the unit uv direction of the pole line through
    each end of a pole segment (see ``Optimizer._pole_ccw``)."""
    out = {}
    U, V = mesh.U, mesh.V
    for a, b in poles:
        du, dv = U[b] - U[a], V[b] - V[a]
        ln = math.hypot(du, dv)
        if ln > 0.0:
            out[a] = out[b] = (du / ln, dv / ln)
    return out


class Optimizer:
    """Swaps and smoothing on a TriMesh (see module text).

    ``inside``: per triangle truthy for triangles in the domain; ``fixed``:
    number of leading vertices that never move (boundary nodes and box
    corners); ``grid``: MetricGrid; ``xyz``: optional batched world map;
    ``sizes``: optional list of target sizes per vertex (see module text);
    ``size``: optional sizing function size(u, v), for splitting long edges;
    ``normal``: optional batched ``normal(uv (m, 2)) -> (m, 3)``, the unit
    surface normal along Su x Sv (with ``xyz``: a world triangle facing
    against the mean normal of its vertices is invalid, see :meth:`q3`);
    ``normal_at``: optional scalar ``normal_at(u, v) -> (nx, ny, nz)``, the
    same normal at one point (trial positions; else ``normal`` on one row).
    """

    def __init__(self, mesh, inside, fixed, grid, xyz=None, poles=(), sizes=None,
                 size=None, d1=None, normal=None, normal_at=None):
        self.m = mesh
        self.normal = normal if xyz is not None else None
        self.normal_at = normal_at if self.normal is not None else None
        self.NX = self.NY = self.NZ = None
        self.d1 = d1            # scalar (u, v) -> (xyz, xu, xv), for one point
        self.H = sizes
        self.size = size
        self.inside = inside
        self.fixed = fixed
        self.grid = grid
        self.xyz = xyz
        self.poles = set(poles)
        self._pole_line = _pole_lines(mesh, self.poles)
        self.X = self.Y = self.Z = None
        self._ring_cache = None
        self._touched = set()   # vertices of flipped edges (swap_pass)
        self._moved = []        # vertices moved by the last smooth_pass
        if xyz is not None:
            self._eval_xyz_all()

    def _eval_xyz_all(self):
        import numpy as np
        m = self.m
        uv = np.column_stack([m.U, m.V])
        p = np.asarray(self.xyz(uv), dtype=float)
        if p.shape != (len(m.U), 3):
            raise ValueError(f"xyz(uv) must return (m, 3), got {p.shape}")
        self.X, self.Y, self.Z = p[:, 0].tolist(), p[:, 1].tolist(), p[:, 2].tolist()
        if self.normal is not None:
            n = self._normals(uv)
            self.NX, self.NY, self.NZ = n[:, 0].tolist(), n[:, 1].tolist(), n[:, 2].tolist()

    def _normals(self, uv):
        """(m, 3) unit normals (along Su x Sv) at uv (m, 2); rows that are
        not finite become 0 (no orientation verdict from that vertex)."""
        import numpy as np
        n = np.asarray(self.normal(np.asarray(uv, dtype=float).reshape(-1, 2)), dtype=float)
        if n.shape != (len(n), 3):
            raise ValueError(f"normal(uv) must return (m, 3), got {n.shape}")
        return np.where(np.isfinite(n), n, 0.0)

    def _normal_one(self, u, v):
        if self.normal_at is not None:
            nx, ny, nz = self.normal_at(u, v)
            nx, ny, nz = float(nx), float(ny), float(nz)
            if math.isfinite(nx) and math.isfinite(ny) and math.isfinite(nz):
                return nx, ny, nz
            # not finite: no orientation verdict, as in _normals
            return (nx if math.isfinite(nx) else 0.0, ny if math.isfinite(ny) else 0.0,
                    nz if math.isfinite(nz) else 0.0)
        n = self._normals([[u, v]])[0]
        return float(n[0]), float(n[1]), float(n[2])

    # ------------------------------------------------------------ quality
    def q3(self, a, b, c):
        """Shape measure of triangle (a, b, c) (see module text)."""
        m = self.m
        U, V = m.U, m.V
        au, av = U[a], V[a]
        x1, y1 = U[b] - au, V[b] - av
        x2, y2 = U[c] - au, V[c] - av
        auv = x1 * y2 - x2 * y1
        if auv <= 0.0:
            return -1.0
        if self._pole_line and not self._pole_ccw(a, b, c):
            return -1.0
        X = self.X
        if X is not None:
            Y, Z = self.Y, self.Z
            ux, uy, uz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
            vx, vy, vz = X[c] - X[a], Y[c] - Y[a], Z[c] - Z[a]
            wx, wy, wz = vx - ux, vy - uy, vz - uz
            cx = uy * vz - uz * vy
            cy = uz * vx - ux * vz
            cz = ux * vy - uy * vx
            s = (ux * ux + uy * uy + uz * uz + vx * vx + vy * vy + vz * vz +
                 wx * wx + wy * wy + wz * wz)
            a2 = math.sqrt(cx * cx + cy * cy + cz * cz)
            if s > 0.0 and a2 > 1e-9 * s:
                NX = self.NX
                if NX is not None:
                    NY, NZ = self.NY, self.NZ
                    if (cx * (NX[a] + NX[b] + NX[c]) + cy * (NY[a] + NY[b] + NY[c]) +
                            cz * (NZ[a] + NZ[b] + NZ[c])) <= 0.0:
                        return -1.0
                return 0.5 * _Q * a2 / s
        ME, MF, MG = m.ME, m.MF, m.MG
        e = ME[a] + ME[b] + ME[c]
        f = MF[a] + MF[b] + MF[c]
        g = MG[a] + MG[b] + MG[c]
        x3, y3 = x2 - x1, y2 - y1
        s = (e * (x1 * x1 + x2 * x2 + x3 * x3) +
             2.0 * f * (x1 * y1 + x2 * y2 + x3 * y3) +
             g * (y1 * y1 + y2 * y2 + y3 * y3))
        det = e * g - f * f
        if s <= 0.0 or det <= 0.0:
            return 0.0
        return 0.5 * _Q * auv * math.sqrt(det) / s

    def _pole_ccw(self, a, b, c):
        """False when triangle (a, b, c), counter-clockwise in uv, has one
        pole vertex and is inverted on the surface.

        A pole is one world point spread along a uv line, so the uv
        position of its vertex says nothing about the triangle's world
        orientation: near the pole the surface is polar coordinates about
        it, the angle along the pole line, and the world triangle (pole, x,
        y) is counter-clockwise exactly when x -> y turns the same way as
        along the line.  That is the uv orientation with the pole vertex
        moved onto its line abreast of the opposite edge (the projection of
        the edge's midpoint).  Without this test an edge swap next to a
        sphere's pole accepted a triangle whose world shape was fine but
        whose normal pointed into the solid."""
        line = self._pole_line
        if a in line:
            p, x, y = a, b, c
        elif b in line:
            p, x, y = b, c, a
        elif c in line:
            p, x, y = c, a, b
        else:
            return True
        if x in line or y in line:
            return True  # a pole segment's own triangle (zero world area)
        return self._pole_cross(p, x, y)[0] > 0.0

    def _pole_cross(self, p, x, y):
        """(cross, |x - p'| |y - p'|) in uv, p' the pole vertex p moved onto
        its line abreast of edge x-y (see :meth:`_pole_ccw`)."""
        du, dv = self._pole_line[p]
        U, V = self.m.U, self.m.V
        pu, pv = U[p], V[p]
        s = (0.5 * (U[x] + U[y]) - pu) * du + (0.5 * (V[x] + V[y]) - pv) * dv
        pu += s * du
        pv += s * dv
        return ((U[x] - pu) * (V[y] - pv) - (V[x] - pv) * (U[y] - pu),
                math.hypot(U[x] - pu, V[x] - pv) * math.hypot(U[y] - pu, V[y] - pv))

    def _pole_sine(self, a, b, c):
        """The sine of the angle at the pole vertex of triangle (a, b, c) as
        :meth:`_pole_ccw` judges it (negative: inverted on the surface), or
        None without exactly one pole vertex."""
        line = self._pole_line
        for p, x, y in ((a, b, c), (b, c, a), (c, a, b)):
            if p in line:
                if x in line or y in line:
                    return None
                cross, norm = self._pole_cross(p, x, y)
                return cross / norm if norm > 0.0 else None
        return None

    def qt(self, t):
        T = self.m.T
        k = 3 * t
        return self.q3(T[k], T[k + 1], T[k + 2])

    # -------------------------------------------------------------- sizes
    def size_dev(self, a, b):
        """How far edge a-b lies outside the size band (0 inside it), as a
        relative length; measured in world when world points are known.
        0 where the sizes at its ends differ by more than SIZE_STEP (a fast
        grading: the target along the edge is no single number)."""
        return self._dev(self._length(a, b), a, b)

    def _dev(self, ln, a, b):
        """size_dev of an edge a-b of length ln."""
        H = self.H
        ha, hb = H[a], H[b]
        if ha > SIZE_STEP * hb or hb > SIZE_STEP * ha:
            return 0.0
        r = ln / (0.5 * (ha + hb))
        if r < SIZE_LO:
            return SIZE_LO - r
        if r > SIZE_HI:
            return r / SIZE_HI - 1.0
        return 0.0

    # -------------------------------------------------------------- swaps
    def _qcache(self):
        """Q: the shape measure of every triangle (2.0 outside the domain),
        all at once (:meth:`q_all`)."""
        import numpy as np
        m = self.m
        q = self.q_all()
        ins = np.array(self.inside[:m.ntri], dtype=bool)
        self.Q = np.where(ins, q, 2.0).tolist()

    def q_all(self):
        """(ntri,) array: :meth:`q3` of every triangle, vectorized with the
        same operations in the same order (so the same floats)."""
        import numpy as np
        m = self.m
        T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
        a, b, c = T[:, 0], T[:, 1], T[:, 2]
        U = np.asarray(m.U, dtype=float)
        V = np.asarray(m.V, dtype=float)
        au, av = U[a], V[a]
        x1, y1 = U[b] - au, V[b] - av
        x2, y2 = U[c] - au, V[c] - av
        auv = x1 * y2 - x2 * y1
        out = np.full(len(T), np.nan)
        todo = auv > 0.0
        out[~todo] = -1.0
        X = self.X
        with np.errstate(invalid="ignore", divide="ignore"):
            if X is not None:
                X = np.asarray(X, dtype=float)
                Y = np.asarray(self.Y, dtype=float)
                Z = np.asarray(self.Z, dtype=float)
                ux, uy, uz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
                vx, vy, vz = X[c] - X[a], Y[c] - Y[a], Z[c] - Z[a]
                wx, wy, wz = vx - ux, vy - uy, vz - uz
                cx = uy * vz - uz * vy
                cy = uz * vx - ux * vz
                cz = ux * vy - uy * vx
                sw = (ux * ux + uy * uy + uz * uz + vx * vx + vy * vy + vz * vz +
                      wx * wx + wy * wy + wz * wz)
                a2 = np.sqrt(cx * cx + cy * cy + cz * cz)
                world = todo & (sw > 0.0) & (a2 > 1e-9 * sw)
                out[world] = (0.5 * _Q * a2[world]) / sw[world]
                if self.NX is not None:
                    NX = np.asarray(self.NX, dtype=float)
                    NY = np.asarray(self.NY, dtype=float)
                    NZ = np.asarray(self.NZ, dtype=float)
                    dot = (cx * (NX[a] + NX[b] + NX[c]) + cy * (NY[a] + NY[b] + NY[c]) +
                           cz * (NZ[a] + NZ[b] + NZ[c]))
                    out[world & (dot <= 0.0)] = -1.0
                todo = todo & ~world
            ME = np.asarray(m.ME, dtype=float)
            MF = np.asarray(m.MF, dtype=float)
            MG = np.asarray(m.MG, dtype=float)
            e = ME[a] + ME[b] + ME[c]
            f = MF[a] + MF[b] + MF[c]
            g = MG[a] + MG[b] + MG[c]
            x3, y3 = x2 - x1, y2 - y1
            sm = (e * (x1 * x1 + x2 * x2 + x3 * x3) +
                  2.0 * f * (x1 * y1 + x2 * y2 + x3 * y3) +
                  g * (y1 * y1 + y2 * y2 + y3 * y3))
            det = e * g - f * f
            bad = todo & ((sm <= 0.0) | (det <= 0.0))
            out[bad] = 0.0
            good = todo & ~bad
            out[good] = (0.5 * _Q * auv[good] * np.sqrt(det[good])) / sm[good]
        return out

    def swap_pass(self, good=0.8):
        """One sweep of quality-improving flips over the triangles whose shape
        measure is below ``good``; returns the flip count."""
        m = self.m
        T, N, C = m.T, m.N, m.C
        inside = self.inside
        Q = self.Q
        flips = 0
        touched = self._touched
        for t in range(m.ntri):
            if Q[t] >= good:
                continue
            for i in range(3):
                k = 3 * t
                u = N[k + i]
                if u < 0 or C[k + i] or not inside[u]:
                    continue
                ku = 3 * u
                j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
                p0, p1, p2 = T[k + i], T[k + _NEXT[i]], T[k + _PREV[i]]
                q0 = T[ku + j]
                qa, qb = Q[t], Q[u]
                na, nb = self.q3(p0, p1, q0), self.q3(q0, p2, p0)
                old_lo, old_hi = min(qa, qb), max(qa, qb)
                new_lo, new_hi = min(na, nb), max(na, nb)
                if new_lo > old_lo + 1e-6 or (new_lo > old_lo - 1e-9 and
                                              new_hi > old_hi + 1e-6):
                    if (self.H is not None and old_lo >= Q_SHAPE_FIRST and
                            self.size_dev(p0, q0) > self.size_dev(p1, p2) + 1e-9):
                        continue
                    if (self.X is not None and self.chord_ratio(p0, q0) < CHORD_MIN and
                            self.normal_sag(p0, q0) > max(SAG_MAX, self.normal_sag(p1, p2))):
                        continue
                    if m.flip_is_valid(t, i):
                        m.flip(t, i)
                        Q[t], Q[u] = na, nb
                        flips += 1
                        touched.update((p0, p1, p2, q0))
                        if na >= good:
                            break
        if flips:
            self._ring_cache = None
        return flips

    # ---------------------------------------------------------- smoothing
    def _rings(self):
        """Per free vertex: list of interior triangles around it (kept until
        a swap or split changes the connectivity; moves do not)."""
        if self._ring_cache is not None:
            return self._ring_cache
        self._ring_cache = self._build_rings()
        return self._ring_cache

    def _build_rings(self):
        """The rings (:class:`_Rings`: v -> list of triangles, ascending),
        and, in
        ``_ring_flat``, the same as two flat arrays (vertex, triangle)
        sorted by vertex, for the vectorized sweeps."""
        import numpy as np
        m = self.m
        T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
        ins = np.array(self.inside[:m.ntri], dtype=bool)
        tri = np.repeat(np.arange(m.ntri), 3).reshape(-1, 3)[ins].ravel()
        ver = T[ins].ravel()
        keep = ver >= self.fixed
        tri, ver = tri[keep], ver[keep]
        order = np.argsort(ver, kind="stable")  # triangles ascending per vertex
        ver, tri = ver[order], tri[order]
        self._ring_flat = (ver, tri)
        return _Rings(ver, tri, len(m.U))

    def ideal_moves(self, relax=1.0, good=0.995, active=None):
        """The candidate moves of :meth:`smooth_pass`, vectorized: dict
        v -> (u, v) new uv position for each free vertex (in ``active``
        when given) whose ring has an element with shape measure below
        ``good`` and whose ideal point (the mean over its ring of the apex
        of the equilateral element on the opposite edge, in the vertex's
        metric; scaled by ``relax``) is not within STILL x its size of
        where it is; ascending v. The sums run in the ring order, so the
        floats are those of the scalar loop."""
        import numpy as np
        self._rings()
        ver, tri = self._ring_flat
        if active is not None:
            ver_sel = np.fromiter(active, dtype=np.int64, count=len(active))
            pick = np.isin(ver, ver_sel)
            ver, tri = ver[pick], tri[pick]
        if not len(ver):
            return {}
        m = self.m
        T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
        U = np.asarray(m.U, dtype=float)
        V = np.asarray(m.V, dtype=float)
        Q = np.asarray(self.Q, dtype=float)
        first = np.concatenate([[True], ver[1:] != ver[:-1]])
        starts = np.flatnonzero(first)
        group = np.cumsum(first) - 1
        verts = ver[starts]
        ng = len(verts)
        # the vertices with a poor element in the ring and a metric
        poor = np.minimum.reduceat(Q[tri], starts) < good
        e = np.asarray(m.ME, dtype=float)[verts]
        f = np.asarray(m.MF, dtype=float)[verts]
        g = np.asarray(m.MG, dtype=float)[verts]
        det = e * g - f * f
        use_v = poor & (det > 0.0)
        Tt = T[tri]
        i = np.argmax(Tt == ver[:, None], axis=1)
        rows = np.arange(len(tri))
        b = Tt[rows, (i + 1) % 3]
        c = Tt[rows, (i + 2) % 3]
        eu, ev = U[c] - U[b], V[c] - V[b]
        ee, ff, gg = e[group], f[group], g[group]
        al = ee * eu + ff * ev
        be = ff * eu + gg * ev
        l2 = eu * al + ev * be
        use = use_v[group] & (l2 > 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            sv_ = (0.5 * math.sqrt(3.0)) / np.sqrt(det)
            s = sv_[group]
            cu = U[b] + 0.5 * eu - be * s
            cv = V[b] + 0.5 * ev + al * s
            gu = group[use]
            n = np.bincount(gu, minlength=ng)
            su = np.bincount(gu, weights=cu[use], minlength=ng)
            sv = np.bincount(gu, weights=cv[use], minlength=ng)
            uv0, vv0 = U[verts], V[verts]
            du = relax * (su / n - uv0)
            dv = relax * (sv / n - vv0)
            ok = use_v & (n > 0)
            if self.H is not None:
                Hv = np.asarray(self.H, dtype=float)[verts]
                still = STILL * STILL
                ok &= ~(e * du * du + 2.0 * f * du * dv + g * dv * dv < still * Hv * Hv)
        nu = (uv0 + du)[ok].tolist()
        nv = (vv0 + dv)[ok].tolist()
        return dict(zip(verts[ok].tolist(), zip(nu, nv)))

    def smooth_pass(self, relax=1.0, good=0.995, active=None):
        """One sweep of ideal-point smoothing of the vertices whose ring has
        an element with shape measure below ``good`` (only those in
        ``active`` when given); returns the number of moves and leaves the
        moved vertices in ``self._moved``."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        ME, MF, MG = m.ME, m.MF, m.MG
        rings = self._rings()
        self._moved = moved_list = []
        cand = self.ideal_moves(relax, good, active)
        if not cand:
            return 0
        verts = list(cand)
        xyz_new = None
        if self.xyz is not None:
            import numpy as np
            uv = np.array([cand[v] for v in verts], dtype=float)
            p = np.asarray(self.xyz(uv), dtype=float)
            xyz_new = p.tolist()
            nrm_new = self._normals(uv).tolist() if self.NX is not None else None
        grid = self.grid
        moved = 0
        X, Y, Z = self.X, self.Y, self.Z
        NX, NY, NZ = self.NX, self.NY, self.NZ
        Q = self.Q
        for idx, v in enumerate(verts):
            tris = rings[v]
            old = min([Q[t] for t in tris])
            guard = self.H is not None and old >= Q_SHAPE_FIRST
            ou, ov = U[v], V[v]
            oe, of, og = ME[v], MF[v], MG[v]
            nu, nv = cand[v]
            U[v], V[v] = nu, nv
            ME[v], MF[v], MG[v] = grid.at(nu, nv)
            ox = oy = oz = None
            if X is not None:
                ox, oy, oz = X[v], Y[v], Z[v]
                X[v], Y[v], Z[v] = xyz_new[idx]
                if NX is not None:
                    onrm = (NX[v], NY[v], NZ[v])
                    NX[v], NY[v], NZ[v] = nrm_new[idx]
            ok = True
            new = 2.0
            qs = []
            for t in tris:
                k = 3 * t
                a, b, c = T[k], T[k + 1], T[k + 2]
                if not clearly_ccw(U[a], V[a], U[b], V[b], U[c], V[c]):
                    ok = False
                    break
                q = self.q3(a, b, c)
                qs.append(q)
                if q < new:
                    new = q
            if ok and new >= old and guard:
                nbrs = set()
                for t in tris:
                    nbrs.update(T[3 * t:3 * t + 3])
                nbrs.discard(v)
                for w in nbrs:
                    d1 = self.size_dev(v, w)
                    if d1 > 1e-9 and d1 > self._dev_before(v, w, ou, ov, oe, of, og,
                                                           ox, oy, oz) + 1e-9:
                        ok = False
                        break
            if ok and new >= old:
                moved += 1
                moved_list.append(v)
                for t, q in zip(tris, qs):
                    Q[t] = q
            else:
                U[v], V[v] = ou, ov
                ME[v], MF[v], MG[v] = oe, of, og
                if X is not None:
                    X[v], Y[v], Z[v] = ox, oy, oz
                    if NX is not None:
                        NX[v], NY[v], NZ[v] = onrm
        return moved

    # -------------------------------------------------------------- splits
    def split_pass(self):
        """Split at its uv midpoint each interior edge longer than SIZE_SPLIT
        x the size at that midpoint (``size``), where the sizes at its ends
        agree within SIZE_STEP, when the four new elements keep q >=
        Q_SHAPE_FIRST and the new edges are not shorter than SPLIT_MIN_EDGE
        x the mean size of their ends (smoothing then spaces the new
        vertex). Typical case: the
        one element in a right-angled corner of the boundary, whose long
        edge is sqrt(2) x the segments. Returns the split count."""
        m = self.m
        T, N, U, V = m.T, m.N, m.U, m.V
        inside, H, Q = self.inside, self.H, self.Q
        size = self.size
        cand = self._split_candidates()
        done = 0
        for t, a, b in cand:
            i = m.edge_index(t, a, b)
            if i < 0:
                continue  # the edge went with an earlier split
            k = 3 * t
            u = N[k + i]
            ku = 3 * u
            j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
            c, d = T[k + i], T[ku + j]
            mu, mv = 0.5 * (U[a] + U[b]), 0.5 * (V[a] + V[b])
            hm = float(size(mu, mv))
            if not self._length(a, b) > SIZE_SPLIT * hm:
                continue
            p = m.add_vertex(mu, mv, *self.grid.at(mu, mv))
            H.append(hm)
            if self.X is not None:
                x = self._xyz_one(mu, mv)
                self.X.append(x[0])
                self.Y.append(x[1])
                self.Z.append(x[2])
                if self.NX is not None:
                    n = self._normal_one(mu, mv)
                    self.NX.append(n[0])
                    self.NY.append(n[1])
                    self.NZ.append(n[2])
            ok = all(self._length(p, w) >= SPLIT_MIN_EDGE * 0.5 * (hm + H[w])
                     for w in (a, b, c, d))
            qs = [self.q3(a, p, c), self.q3(p, b, c), self.q3(b, p, d), self.q3(p, a, d)]
            if not (ok and min(qs) >= Q_SHAPE_FIRST):
                # drop the unused vertex again (it is the last one)
                for lst in (U, V, m.VT, m.ME, m.MF, m.MG, H):
                    lst.pop()
                if self.X is not None:
                    self.X.pop()
                    self.Y.pop()
                    self.Z.pop()
                    if self.NX is not None:
                        self.NX.pop()
                        self.NY.pop()
                        self.NZ.pop()
                continue
            tris = m.split_edge(t, i, p)
            self._touched.update((a, b, c, d, p))
            for tt in tris:
                if tt >= len(inside):
                    inside.append(1)
                    Q.append(0.0)
            for tt in tris:
                Q[tt] = self.qt(tt)
            done += 1
        if done:
            self._ring_cache = None
        return done

    def _split_candidates(self):
        """(t, a, b) for each interior edge a-b (once, from the triangle t
        with the smaller id; ascending t, then local index) whose end sizes
        agree within SIZE_STEP and whose length (:meth:`_length`, the same
        floats) exceeds 0.95 SIZE_SPLIT x their mean: the edges
        :meth:`split_pass` then tests at their midpoint size."""
        import numpy as np
        m = self.m
        nt = m.ntri
        T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
        N = np.asarray(m.N, dtype=np.int64).reshape(-1, 3)
        C = np.asarray(m.C, dtype=bool).reshape(-1, 3)
        ins = np.array(self.inside[:nt], dtype=bool)
        tt = np.arange(nt)[:, None]
        nb = np.where(N >= 0, N, 0)
        keep = ins[:, None] & (N >= tt) & ~C & ins[nb] & (N >= 0)
        t_idx, i_idx = np.nonzero(keep)  # row-major: ascending t, then i
        a = T[t_idx, (i_idx + 1) % 3]
        b = T[t_idx, (i_idx + 2) % 3]
        H = np.asarray(self.H, dtype=float)
        ha, hb = H[a], H[b]
        same = ~((ha > SIZE_STEP * hb) | (hb > SIZE_STEP * ha))
        t_idx, a, b, ha, hb = t_idx[same], a[same], b[same], ha[same], hb[same]
        if self.X is not None:
            X = np.asarray(self.X, dtype=float)
            Y = np.asarray(self.Y, dtype=float)
            Z = np.asarray(self.Z, dtype=float)
            dx, dy, dz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
            ln = np.sqrt(dx * dx + dy * dy + dz * dz)
        else:
            U = np.asarray(m.U, dtype=float)
            V = np.asarray(m.V, dtype=float)
            du, dv = U[b] - U[a], V[b] - V[a]
            ME = np.asarray(m.ME, dtype=float)
            MF = np.asarray(m.MF, dtype=float)
            MG = np.asarray(m.MG, dtype=float)
            e = 0.5 * (ME[a] + ME[b])
            f = 0.5 * (MF[a] + MF[b])
            g = 0.5 * (MG[a] + MG[b])
            ln = np.sqrt(np.maximum(e * du * du + 2.0 * f * du * dv + g * dv * dv, 0.0))
        long = ln > 0.95 * SIZE_SPLIT * 0.5 * (ha + hb)
        return list(zip(t_idx[long].tolist(), a[long].tolist(), b[long].tolist()))

    def chord_ratio(self, a, b):
        """World chord of edge a-b over its length in the surface metric
        (mean of its ends' metrics); 1 on a flat face, about
        2 sin(x / 2) / x for an edge spanning an angle x of a circle; 1 when
        either length is zero, and where the ends' metrics differ by more
        than METRIC_SAME (relative; near a sphere's pole the uv line's image
        bends along the surface, a latitude circle, and the ratio would
        call that curvature).  Needs the world points."""
        m = self.m
        ea, eb, ga, gb = m.ME[a], m.ME[b], m.MG[a], m.MG[b]
        # where the metric varies along the edge (near a pole) the ratio
        # measures the parametrization, not the surface: no verdict
        if (abs(ea - eb) > METRIC_SAME * (ea + eb) or
                abs(ga - gb) > METRIC_SAME * (ga + gb)):
            return 1.0
        du, dv = m.U[b] - m.U[a], m.V[b] - m.V[a]
        e = 0.5 * (ea + eb)
        f = 0.5 * (m.MF[a] + m.MF[b])
        g = 0.5 * (ga + gb)
        lm2 = e * du * du + 2.0 * f * du * dv + g * dv * dv
        X, Y, Z = self.X, self.Y, self.Z
        dx, dy, dz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
        lw2 = dx * dx + dy * dy + dz * dz
        if not (lm2 > 0.0 and lw2 > 0.0):
            return 1.0
        return math.sqrt(lw2 / lm2)

    def normal_sag(self, a, b):
        """How far the world chord a-b leaves the surface: the distance,
        along the surface normal at the edge's uv midpoint, from the chord's
        midpoint to the surface point there, over the chord's length (about
        x / 8 for an edge spanning an angle x of a circle in a normal
        section; the bend of the uv line's image along the surface, as of a
        latitude circle near a pole, does not count).  0 where the normal is
        undefined (a pole).  Needs the world points and the map."""
        import numpy as np
        m = self.m
        mu, mv = 0.5 * (m.U[a] + m.U[b]), 0.5 * (m.V[a] + m.V[b])
        eps = 1e-4 * (abs(m.U[b] - m.U[a]) + abs(m.V[b] - m.V[a])) + 1e-12
        p = np.asarray(self.xyz(np.array([[mu, mv], [mu + eps, mv], [mu, mv + eps]])),
                       dtype=float)
        n = np.cross(p[1] - p[0], p[2] - p[0])
        X, Y, Z = self.X, self.Y, self.Z
        c = np.array([X[a] + X[b], Y[a] + Y[b], Z[a] + Z[b]]) * 0.5
        chord = math.sqrt((X[b] - X[a]) ** 2 + (Y[b] - Y[a]) ** 2 + (Z[b] - Z[a]) ** 2)
        nn = float(np.linalg.norm(n))
        if not (nn > 0.0 and chord > 0.0):
            return 0.0
        return abs(float(np.dot(p[0] - c, n))) / (nn * chord)

    def _length(self, a, b):
        """Length of edge a-b (world when known, else metric)."""
        X = self.X
        if X is not None:
            Y, Z = self.Y, self.Z
            dx, dy, dz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
            return math.sqrt(dx * dx + dy * dy + dz * dz)
        m = self.m
        du, dv = m.U[b] - m.U[a], m.V[b] - m.V[a]
        e = 0.5 * (m.ME[a] + m.ME[b])
        f = 0.5 * (m.MF[a] + m.MF[b])
        g = 0.5 * (m.MG[a] + m.MG[b])
        return math.sqrt(max(e * du * du + 2.0 * f * du * dv + g * dv * dv, 0.0))

    # ------------------------------------------------------- worst elements
    def worst_pass(self, iters=12, only_invalid=False):
        """Pattern search for the free vertices of elements worse than
        Q_SHAPE_FIRST: each is moved (8 directions, the step halved when no
        direction helps) to raise the worst shape measure of its ring.
        Ideal-point smoothing cannot lift such an element when the ideal
        points of the ring disagree (a row of a fast grading meeting a row
        twice as fine: 19.6 deg on the 1:200 model). Elements on a pole
        segment (zero world area by construction) are neither targets nor
        counted in a ring. Returns the number of vertices moved."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        ME, MF, MG = m.ME, m.MF, m.MG
        Q, inside, fixed = self.Q, self.inside, self.fixed
        verts = []
        for t in range(m.ntri):
            if (inside[t] and Q[t] < (0.0 if only_invalid else Q_SHAPE_FIRST)
                    and not self._on_pole(t)):
                verts.extend(v for v in T[3 * t:3 * t + 3] if v >= fixed)
        if not verts:
            return 0
        rings = self._rings()
        X, Y, Z = self.X, self.Y, self.Z
        NX, NY, NZ = self.NX, self.NY, self.NZ
        grid = self.grid
        moved = 0
        for v in dict.fromkeys(verts):
            tris = rings.get(v)
            if not tris:
                continue
            # a pole's element has no world shape: it must stay valid in uv
            # but does not count
            counted = [j for j, t in enumerate(tris) if not self._on_pole(t)]
            if not counted:
                continue
            # a ring holding an invalid element climbs a graded measure
            # (_graded): the shape measure stays -1 under every small step
            # until the element is valid, so it could never be lifted
            graded = min([Q[tris[j]] for j in counted]) < 0.0
            if graded:
                best = min([self._graded(tris[j], Q[tris[j]]) for j in counted])
            else:
                best = min([Q[tris[j]] for j in counted])
            step = 0.2 * min(math.hypot(U[w] - U[v], V[w] - V[v])
                             for t in tris for w in T[3 * t:3 * t + 3] if w != v)
            gained = False
            for _ in range(iters):
                found = False
                for du, dv in _COMPASS:
                    ou, ov = U[v], V[v]
                    old = (ME[v], MF[v], MG[v])
                    U[v], V[v] = ou + step * du, ov + step * dv
                    ME[v], MF[v], MG[v] = grid.at(U[v], V[v])
                    if X is not None:
                        oxyz = (X[v], Y[v], Z[v])
                        X[v], Y[v], Z[v] = self._xyz_one(U[v], V[v])
                        if NX is not None:
                            onrm = (NX[v], NY[v], NZ[v])
                            NX[v], NY[v], NZ[v] = self._normal_one(U[v], V[v])
                    qs = self._ring_q(tris)
                    if qs is not None:
                        score = (min([self._graded(tris[j], qs[j]) for j in counted]) if graded
                                 else min([qs[j] for j in counted]))
                    if qs is not None and score > best + 1e-9:
                        best = score
                        for t, q in zip(tris, qs):
                            Q[t] = q
                        found = gained = True
                        break
                    U[v], V[v] = ou, ov
                    ME[v], MF[v], MG[v] = old
                    if X is not None:
                        X[v], Y[v], Z[v] = oxyz
                        if NX is not None:
                            NX[v], NY[v], NZ[v] = onrm
                if not found:
                    step *= 0.5
                elif graded and best < 0.0:
                    step *= 2.0   # still invalid: the way out may be long
            moved += gained
        return moved

    def _graded(self, t, q):
        """``q`` (triangle t's shape measure) where it is valid.  For an
        invalid element, a measure in [-1.5, -1] rising as it turns towards
        valid: inverted about a pole, -1 + sine / 2 (the angle at the pole
        vertex, :meth:`_pole_sine`); otherwise inverted in the world only
        (counter-clockwise in uv, its world normal against its vertices'
        normals), -1 + cos / 2; -2 when neither can be measured."""
        if q >= 0.0:
            return q
        X, NX = self.X, self.NX
        if X is None or NX is None:
            return -2.0
        T = self.m.T
        a, b, c = T[3 * t], T[3 * t + 1], T[3 * t + 2]
        if self._pole_line and not self._pole_ccw(a, b, c):
            sine = self._pole_sine(a, b, c)
            return -2.0 if sine is None else -1.0 + 0.5 * sine
        Y, Z, NY, NZ = self.Y, self.Z, self.NY, self.NZ
        ux, uy, uz = X[b] - X[a], Y[b] - Y[a], Z[b] - Z[a]
        vx, vy, vz = X[c] - X[a], Y[c] - Y[a], Z[c] - Z[a]
        cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
        nx, ny, nz = NX[a] + NX[b] + NX[c], NY[a] + NY[b] + NY[c], NZ[a] + NZ[b] + NZ[c]
        ln = math.sqrt((cx * cx + cy * cy + cz * cz) * (nx * nx + ny * ny + nz * nz))
        if not ln > 0.0:
            return -2.0
        return -1.0 + 0.5 * max(-1.0, min(1.0, (cx * nx + cy * ny + cz * nz) / ln))

    def _neighbors(self, verts):
        """The vertices of the rings of ``verts`` (a set)."""
        import numpy as np
        self._rings()
        ver, tri = self._ring_flat
        if not verts or not len(ver):
            return set()
        pick = np.isin(ver, np.fromiter(verts, dtype=np.int64, count=len(verts)))
        T = np.asarray(self.m.T, dtype=np.int64).reshape(-1, 3)
        return set(np.unique(T[tri[pick]]).tolist())

    def _on_pole(self, t):
        """True when triangle t has a pole segment as an edge."""
        poles = self.poles
        if not poles:
            return False
        T = self.m.T
        a, b, c = T[3 * t], T[3 * t + 1], T[3 * t + 2]
        return ((min(a, b), max(a, b)) in poles or (min(b, c), max(b, c)) in poles
                or (min(c, a), max(c, a)) in poles)

    def _ring_q(self, tris):
        """Shape measures of tris, or None when one is not clearly ccw."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        qs = []
        for t in tris:
            k = 3 * t
            a, b, c = T[k], T[k + 1], T[k + 2]
            if not clearly_ccw(U[a], V[a], U[b], V[b], U[c], V[c]):
                return None
            qs.append(self.q3(a, b, c))
        return qs

    def _xyz_one(self, u, v):
        if self.d1 is not None:
            p = self.d1(u, v)[0]
            return float(p[0]), float(p[1]), float(p[2])
        import numpy as np
        p = np.asarray(self.xyz(np.array([[u, v]])), dtype=float)[0]
        return float(p[0]), float(p[1]), float(p[2])

    def _dev_before(self, v, w, ou, ov, oe, of, og, ox, oy, oz):
        """size_dev of edge v-w with v at its old position."""
        if ox is not None:
            dx, dy, dz = self.X[w] - ox, self.Y[w] - oy, self.Z[w] - oz
            ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        else:
            m = self.m
            du, dv = m.U[w] - ou, m.V[w] - ov
            e = 0.5 * (m.ME[w] + oe)
            f = 0.5 * (m.MF[w] + of)
            g = 0.5 * (m.MG[w] + og)
            ln = math.sqrt(max(e * du * du + 2.0 * f * du * dv + g * dv * dv, 0.0))
        return self._dev(ln, v, w)

    def repair(self):
        """Lift the elements that are invalid (inverted in uv, on the
        surface, or about a pole): the pattern search on their free
        vertices, then a swap pass.  Nothing changes on a mesh without
        one.  Returns the number of invalid elements left."""
        self._qcache()
        Q, inside = self.Q, self.inside
        if not any(inside[t] and Q[t] < 0.0 for t in range(self.m.ntri)):
            return 0
        self.worst_pass(only_invalid=True)
        self.swap_pass()
        return sum(1 for t in range(self.m.ntri) if inside[t] and self.Q[t] < 0.0)

    def run(self, rounds=3, split=True):
        """Alternate swaps and smoothing, with one split pass after the
        first round when sizes are known (and ``split``), then a pattern
        search on the worst elements and a last swap pass; returns a small
        stats dict."""
        stats = dict(swaps=0, moves=0, splits=0)
        self._qcache()
        # After the first sweep only vertices next to a move or a flip can
        # move differently: their ideal points and ring shapes are unchanged
        active = None
        for r in range(rounds):
            self._touched = set()
            stats["swaps"] += self.swap_pass()
            if active is not None:
                active |= self._touched
            stats["moves"] += self.smooth_pass(active=active)
            active = self._neighbors(self._moved)
            if r == 0 and split and self.H is not None and self.size is not None:
                self._touched = set()
                n = self.split_pass()
                stats["splits"] += n
                if n:
                    active = self._neighbors(self._moved) | self._touched
        stats["worst_moves"] = self.worst_pass()
        stats["swaps"] += self.swap_pass()
        return stats


class _Rings:
    """Per free vertex v, ``rings[v]``: the list of interior triangles
    around it (ascending), sliced on demand from the flat arrays (vertex,
    triangle) sorted by vertex; ``v in rings`` and ``rings.get(v)`` as for
    a dict (the sweeps read a few rings, building them all cost more)."""

    def __init__(self, ver, tri, nv):
        import numpy as np
        first = np.concatenate([[True], ver[1:] != ver[:-1]]) if len(ver) else \
            np.zeros(0, dtype=bool)
        starts = np.flatnonzero(first)
        ends = np.concatenate([starts[1:], [len(ver)]]).astype(np.int64)
        lo = np.full(nv, -1, dtype=np.int64)
        hi = np.full(nv, -1, dtype=np.int64)
        lo[ver[starts]] = starts
        hi[ver[starts]] = ends
        self._lo, self._hi = lo.tolist(), hi.tolist()
        self._tri = tri.tolist()

    def __contains__(self, v):
        return 0 <= v < len(self._lo) and self._lo[v] >= 0

    def __getitem__(self, v):
        if v not in self:
            raise KeyError(v)
        return self._tri[self._lo[v]:self._hi[v]]

    def get(self, v, default=None):
        return self[v] if v in self else default
