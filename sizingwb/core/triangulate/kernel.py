"""Triangle data structure in uv: insertion, flips, point location, CDT.

Pure Python lists (no numpy on the hot path). Triangle ``t`` has vertices
``T[3t:3t+3]`` counter-clockwise in uv; ``N[3t+i]`` is the triangle across
the edge opposite vertex ``i`` (the edge from ``T[3t+(i+1)%3]`` to
``T[3t+(i+2)%3]``), -1 if none; ``C[3t+i]`` is True when that edge is a
constrained (boundary) segment, never flipped and never crossed.

Validity is kept with tolerant floating-point tests: a flip or an insertion
is only done when every triangle it creates has a uv orientation clearly
positive (larger than a rigorous multiple of its rounding error), so no
inverted triangle can appear whatever the metric. The constrained Delaunay
triangulation of the boundary nodes uses the exact ``core.predicates``.
"""

import random

from sizingwb.core.predicates import orient2d as _orient_exact

__all__ = ["TriMesh", "BoundaryRecoveryError"]

_NEXT = (1, 2, 0)
_PREV = (2, 0, 1)
# Relative tolerance for "clearly positive" orientations in the float tests.
_ORIENT_REL = 1e-12


class BoundaryRecoveryError(ValueError):
    """The boundary segments could not be recovered (they cross or overlap)."""


def orient(ax, ay, bx, by, cx, cy):
    """Twice the signed uv area of (a, b, c): > 0 counter-clockwise (float)."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


def clearly_ccw(ax, ay, bx, by, cx, cy):
    """True when (a, b, c) is counter-clockwise beyond any rounding doubt."""
    l1 = (bx - ax) * (cy - ay)
    l2 = (by - ay) * (cx - ax)
    return l1 - l2 > _ORIENT_REL * (abs(l1) + abs(l2)) + 1e-300


def _morton(ix, iy):
    """Interleave the bits of two 16-bit integers."""
    key = 0
    for b in range(16):
        key |= ((ix >> b) & 1) << (2 * b) | ((iy >> b) & 1) << (2 * b + 1)
    return key


def _brio_order(us, vs, umin, umax, vmin, vmax):
    """Biased randomized insertion order of the points (us[i], vs[i])."""
    n = len(us)
    idx = list(range(n))
    random.Random(n).shuffle(idx)
    su = 65535.0 / max(umax - umin, 1e-300)
    sv = 65535.0 / max(vmax - vmin, 1e-300)
    keys = [_morton(int((us[i] - umin) * su), int((vs[i] - vmin) * sv)) for i in range(n)]
    order = []
    lo, size = 0, 1
    while lo < n:
        chunk = idx[lo:lo + size]
        chunk.sort(key=keys.__getitem__)
        order.extend(chunk)
        lo += size
        size *= 2
    return order


class _Either:
    """Read-only view: True for the triangles marked in ``blocked`` (or
    None) or whose ``state`` is ``wall`` (``locate``'s two walls)."""

    __slots__ = ("blocked", "state", "wall")

    def __init__(self, blocked, state, wall):
        self.blocked = blocked
        self.state = state
        self.wall = wall

    def __getitem__(self, t):
        return bool((self.blocked is not None and self.blocked[t]) or self.state[t] == self.wall)


class TriMesh:
    """A triangulation of uv points with neighbor links and constraints."""

    def __init__(self):
        self.U = []
        self.V = []
        self.T = []
        self.N = []
        self.C = []
        self.VT = []  # one triangle incident to each vertex
        # Per-vertex metric (E, F, G) used by the metric Delaunay test.
        self.ME = []
        self.MF = []
        self.MG = []
        self.last = 0  # triangle where the last walk ended
        self.rng = random.Random(12345)

    # ----------------------------------------------------------- basics
    @property
    def ntri(self):
        return len(self.T) // 3

    def add_vertex(self, u, v, e=1.0, f=0.0, g=1.0):
        self.U.append(u)
        self.V.append(v)
        self.VT.append(-1)
        self.ME.append(e)
        self.MF.append(f)
        self.MG.append(g)
        return len(self.U) - 1

    def new_tri(self, a, b, c):
        t = len(self.T) // 3
        self.T.extend((a, b, c))
        self.N.extend((-1, -1, -1))
        self.C.extend((False, False, False))
        return t

    def _backlink(self, n, old, new):
        """In triangle n, redirect the neighbor link old -> new."""
        if n < 0:
            return
        N = self.N
        k = 3 * n
        if N[k] == old:
            N[k] = new
        elif N[k + 1] == old:
            N[k + 1] = new
        else:
            N[k + 2] = new

    def index_in(self, t, v):
        """Local index (0..2) of vertex v in triangle t."""
        T = self.T
        k = 3 * t
        if T[k] == v:
            return 0
        if T[k + 1] == v:
            return 1
        return 2

    def edge_index(self, t, a, b):
        """Local index of the edge (a, b) in t (the opposite vertex), or -1."""
        T = self.T
        k = 3 * t
        for i in range(3):
            x = T[k + _NEXT[i]]
            y = T[k + _PREV[i]]
            if (x == a and y == b) or (x == b and y == a):
                return i
        return -1

    # --------------------------------------------------------- topology ops
    def split(self, t, p):
        """Insert vertex p strictly inside triangle t: 1 -> 3 triangles.

        Returns the three triangle ids (t, t1, t2); in each, p is local
        vertex 2 and the edge opposite p is an old edge of t.
        """
        T, N, C = self.T, self.N, self.C
        k = 3 * t
        a, b, c = T[k], T[k + 1], T[k + 2]
        na, nb, nc = N[k], N[k + 1], N[k + 2]
        ca, cb, cc = C[k], C[k + 1], C[k + 2]
        t1 = self.new_tri(b, c, p)
        t2 = self.new_tri(c, a, p)
        T[k + 2] = p  # t = (a, b, p)
        N[k], N[k + 1], N[k + 2] = t1, t2, nc
        C[k], C[k + 1], C[k + 2] = False, False, cc
        k1 = 3 * t1
        N[k1], N[k1 + 1], N[k1 + 2] = t2, t, na
        C[k1 + 2] = ca
        k2 = 3 * t2
        N[k2], N[k2 + 1], N[k2 + 2] = t, t1, nb
        C[k2 + 2] = cb
        self._backlink(na, t, t1)
        self._backlink(nb, t, t2)
        VT = self.VT
        VT[a] = t
        VT[b] = t
        VT[c] = t1
        VT[p] = t
        return t, t1, t2

    def split_edge(self, t, i, p):
        """Insert p on the edge opposite local vertex i of t: 2 -> 4.

        Returns the four triangle ids; in each, the edge opposite p is an old
        edge. A constrained edge stays constrained in its two halves.
        """
        T, N, C = self.T, self.N, self.C
        k = 3 * t
        p0, p1, p2 = T[k + i], T[k + _NEXT[i]], T[k + _PREV[i]]
        tA, tB = N[k + _NEXT[i]], N[k + _PREV[i]]
        cA, cB = C[k + _NEXT[i]], C[k + _PREV[i]]
        cons = C[k + i]
        u = N[k + i]
        # t = (p0, p1, p), t' = (p0, p, p2)
        T[k], T[k + 1], T[k + 2] = p0, p1, p
        tq = self.new_tri(p0, p, p2)
        res = [t, tq]
        if u >= 0:
            ku = 3 * u
            j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
            q0 = T[ku + j]
            uA, uB = N[ku + _NEXT[j]], N[ku + _PREV[j]]
            cuA, cuB = C[ku + _NEXT[j]], C[ku + _PREV[j]]
            # u = (q0, p2, p), u' = (q0, p, p1)
            T[ku], T[ku + 1], T[ku + 2] = q0, p2, p
            uq = self.new_tri(q0, p, p1)
            res += [u, uq]
        else:
            uq = -1
        kq = 3 * tq
        N[k], N[k + 1], N[k + 2] = uq, tq, tB
        C[k], C[k + 1], C[k + 2] = cons, False, cB
        N[kq], N[kq + 1], N[kq + 2] = u, tA, t
        C[kq], C[kq + 1], C[kq + 2] = cons, cA, False
        self._backlink(tA, t, tq)
        if u >= 0:
            kuq = 3 * uq
            N[ku], N[ku + 1], N[ku + 2] = tq, uq, uB
            C[ku], C[ku + 1], C[ku + 2] = cons, False, cuB
            N[kuq], N[kuq + 1], N[kuq + 2] = t, uA, u
            C[kuq], C[kuq + 1], C[kuq + 2] = cons, cuA, False
            self._backlink(uA, u, uq)
            self.VT[q0] = u
        VT = self.VT
        VT[p0] = t
        VT[p1] = t
        VT[p2] = tq
        VT[p] = t
        return res

    def flip(self, t, i):
        """Flip the edge opposite local vertex i of t (caller checked it).

        With t = (p0, p1, p2) and u = (q0, p2, p1) across (p1, p2), the result
        is t = (p0, p1, q0) and u = (q0, p2, p0). Returns u.
        """
        T, N, C = self.T, self.N, self.C
        k = 3 * t
        u = N[k + i]
        ku = 3 * u
        j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
        p0, p1, p2 = T[k + i], T[k + _NEXT[i]], T[k + _PREV[i]]
        q0 = T[ku + j]
        tA, tB = N[k + _NEXT[i]], N[k + _PREV[i]]
        cA, cB = C[k + _NEXT[i]], C[k + _PREV[i]]
        uA, uB = N[ku + _NEXT[j]], N[ku + _PREV[j]]
        cuA, cuB = C[ku + _NEXT[j]], C[ku + _PREV[j]]
        T[k], T[k + 1], T[k + 2] = p0, p1, q0
        N[k], N[k + 1], N[k + 2] = uA, u, tB
        C[k], C[k + 1], C[k + 2] = cuA, False, cB
        T[ku], T[ku + 1], T[ku + 2] = q0, p2, p0
        N[ku], N[ku + 1], N[ku + 2] = tA, t, uB
        C[ku], C[ku + 1], C[ku + 2] = cA, False, cuB
        self._backlink(uA, u, t)
        self._backlink(tA, t, u)
        VT = self.VT
        VT[p0] = t
        VT[p1] = t
        VT[q0] = t
        VT[p2] = u
        return u

    def flip_is_valid(self, t, i):
        """True when the quad around the edge opposite i of t is strictly
        convex, so that flipping it gives two counter-clockwise triangles."""
        N = self.N
        k = 3 * t
        u = N[k + i]
        if u < 0 or self.C[k + i]:
            return False
        T, U, V = self.T, self.U, self.V
        ku = 3 * u
        j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
        p0, p1, p2 = T[k + i], T[k + _NEXT[i]], T[k + _PREV[i]]
        q0 = T[ku + j]
        return (clearly_ccw(U[p0], V[p0], U[p1], V[p1], U[q0], V[q0]) and
                clearly_ccw(U[q0], V[q0], U[p2], V[p2], U[p0], V[p0]))

    # ------------------------------------------------------------ Delaunay
    def incircle_metric(self, a, b, c, d):
        """> 0 when d is inside the circle through counter-clockwise a, b, c,
        measured in the metric averaged over the four vertices (see module
        text: the sign equals that of the incircle test after mapping uv
        linearly into the metric's Euclidean space)."""
        ME, MF, MG = self.ME, self.MF, self.MG
        e = ME[a] + ME[b] + ME[c] + ME[d]
        f = MF[a] + MF[b] + MF[c] + MF[d]
        g = MG[a] + MG[b] + MG[c] + MG[d]
        U, V = self.U, self.V
        dx, dy = U[d], V[d]
        ax, ay = U[a] - dx, V[a] - dy
        bx, by = U[b] - dx, V[b] - dy
        cx, cy = U[c] - dx, V[c] - dy
        al = e * ax * ax + 2.0 * f * ax * ay + g * ay * ay
        bl = e * bx * bx + 2.0 * f * bx * by + g * by * by
        cl = e * cx * cx + 2.0 * f * cx * cy + g * cy * cy
        bc = bx * cy - cx * by
        ca = cx * ay - ax * cy
        ab = ax * by - bx * ay
        det = al * bc + bl * ca + cl * ab
        bound = al * abs(bc) + bl * abs(ca) + cl * abs(ab)
        return det - 1e-9 * bound

    def incircle_uv(self, a, b, c, d):
        """> 0 when d is clearly inside the uv circle through a, b, c."""
        U, V = self.U, self.V
        dx, dy = U[d], V[d]
        ax, ay = U[a] - dx, V[a] - dy
        bx, by = U[b] - dx, V[b] - dy
        cx, cy = U[c] - dx, V[c] - dy
        al = ax * ax + ay * ay
        bl = bx * bx + by * by
        cl = cx * cx + cy * cy
        bc = bx * cy - cx * by
        ca = cx * ay - ax * cy
        ab = ax * by - bx * ay
        det = al * bc + bl * ca + cl * ab
        bound = al * abs(bc) + bl * abs(ca) + cl * abs(ab)
        return det - 1e-9 * bound

    def legalize(self, p, stack, metric=True, changed=None, max_flips=10000):
        """Lawson flips around the new vertex p.

        ``stack`` holds (t, i) with T[3t+i] == p: the edge opposite p in t is
        checked with the empty-circle test and flipped when it fails and the
        flip is valid. With ``metric`` the test is done in the metric stored
        at p (one constant metric for the whole insertion, which keeps the
        flip sequence finite as in the uv case); otherwise in uv. Triangles
        touched are added to ``changed`` (a set) when given. Returns the
        number of flips.
        """
        T, N, C, U, V = self.T, self.N, self.C, self.U, self.V
        if metric:
            e, f, g = self.ME[p], self.MF[p], self.MG[p]
            f2 = 2.0 * f
        else:
            e, f2, g = 1.0, 0.0, 1.0
        px, py = U[p], V[p]
        flips = 0
        rel = _ORIENT_REL
        while stack:
            t, i = stack.pop()
            k = 3 * t
            if T[k + i] != p:
                continue
            u = N[k + i]
            if u < 0 or C[k + i]:
                continue
            ku = 3 * u
            j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
            q0 = T[ku + j]
            p1, p2 = T[k + _NEXT[i]], T[k + _PREV[i]]
            # incircle(p, p1, p2; q0) in the metric, relative to q0
            dx, dy = U[q0], V[q0]
            ax, ay = px - dx, py - dy
            bx, by = U[p1] - dx, V[p1] - dy
            cx, cy = U[p2] - dx, V[p2] - dy
            al = e * ax * ax + f2 * ax * ay + g * ay * ay
            bl = e * bx * bx + f2 * bx * by + g * by * by
            cl = e * cx * cx + f2 * cx * cy + g * cy * cy
            bc = bx * cy - cx * by
            ca = cx * ay - ax * cy
            ab = ax * by - bx * ay
            det = al * bc + bl * ca + cl * ab
            if det <= 0.0 or det <= 1e-9 * (al * abs(bc) + bl * abs(ca) + cl * abs(ab)):
                continue
            # validity: (p, p1, q0) and (q0, p2, p) clearly counter-clockwise
            # (relative to q0: p -> a, p1 -> b, p2 -> c)
            l1 = ax * by
            l2 = ay * bx
            if not (l1 - l2 > rel * (abs(l1) + abs(l2)) + 1e-300):
                continue
            l1 = cx * ay
            l2 = cy * ax
            if not (l1 - l2 > rel * (abs(l1) + abs(l2)) + 1e-300):
                continue
            self.flip(t, i)
            flips += 1
            # t = (p, p1, q0): edge opposite p is local 0;
            # u = (q0, p2, p): edge opposite p is local 2.
            stack.append((t, 0))
            stack.append((u, 2))
            if changed is not None:
                changed.add(u)
            if flips >= max_flips:
                break
        return flips

    # ------------------------------------------------------ point location
    def locate(self, x, y, t=None, blocked=None, max_steps=None, state=None, wall=None,
               constrained=True):
        """Walk from triangle t to the triangle containing (x, y).

        Returns ``(t, code)``: code 0 strictly inside, 1 + i when (x, y) is
        (nearly) on the edge opposite local vertex i, -1 when the walk would
        leave the triangulation or cross a constrained edge or a triangle
        marked in ``blocked`` (a list/bytearray indexed by triangle; the walk
        never enters a triangle with a true entry there). ``state`` and
        ``wall`` (both or neither): a list indexed by triangle and a value;
        the walk never enters a triangle n with ``state[n] == wall`` either
        (a plain list read, where a ``blocked`` view costs a call per step).
        ``constrained=False``: the walk crosses constrained edges too (it
        then ends at -1 only outside the triangulation).
        """
        T, N, C, U, V = self.T, self.N, self.C, self.U, self.V
        nt = len(T) // 3
        if t is None or t < 0 or t >= nt:
            t = self.last
        if max_steps is None:
            max_steps = 4 * nt + 100
        rnd = self.rng.random
        for _ in range(max_steps):
            k = 3 * t
            a, b, c = T[k], T[k + 1], T[k + 2]
            ax, ay, bx, by, cx, cy = U[a], V[a], U[b], V[b], U[c], V[c]
            o0 = (cx - bx) * (y - by) - (cy - by) * (x - bx)  # edge opposite a
            o1 = (ax - cx) * (y - cy) - (ay - cy) * (x - cx)  # opposite b
            o2 = (bx - ax) * (y - ay) - (by - ay) * (x - ax)  # opposite c
            s = rnd() * 3.0
            if o0 >= 0.0 and o1 >= 0.0 and o2 >= 0.0:
                # inside or on the boundary of t
                self.last = t
                tol = 1e-10 * abs(o0 + o1 + o2)
                if o0 <= tol:
                    return t, 1
                if o1 <= tol:
                    return t, 2
                if o2 <= tol:
                    return t, 3
                return t, 0
            order = (0, 1, 2) if s < 1.0 else ((1, 2, 0) if s < 2.0 else (2, 0, 1))
            os_ = (o0, o1, o2)
            for i in order:
                if os_[i] < 0.0:
                    n = N[k + i]
                    if (n < 0 or (constrained and C[k + i])
                            or (state is not None and state[n] == wall)
                            or (blocked is not None and blocked[n])):
                        continue
                    t = n
                    break
            else:
                # every edge the point lies beyond is a wall
                self.last = t
                return t, -1
        if state is not None:
            blocked = _Either(blocked, state, wall)
        return self._locate_scan(x, y, nt, blocked)

    def _locate_scan(self, x, y, nt, blocked):
        """Walk did not converge (should not happen): scan."""
        T, U, V = self.T, self.U, self.V
        for t in range(nt):
            if blocked is not None and blocked[t]:
                continue
            k = 3 * t
            a, b, c = T[k], T[k + 1], T[k + 2]
            if (orient(U[a], V[a], U[b], V[b], x, y) >= 0 and
                    orient(U[b], V[b], U[c], V[c], x, y) >= 0 and
                    orient(U[c], V[c], U[a], V[a], x, y) >= 0):
                return self.locate(x, y, t, blocked, max_steps=20)
        return self.last, -1

    def tris_around(self, v):
        """List of triangles incident to vertex v (any order)."""
        start = self.VT[v]
        T, N = self.T, self.N
        out = [start]
        seen = {start}
        stack = [start]
        while stack:
            t = stack.pop()
            k = 3 * t
            i = 0 if T[k] == v else (1 if T[k + 1] == v else 2)
            for e in (_NEXT[i], _PREV[i]):
                n = N[k + e]
                if n >= 0 and n not in seen:
                    seen.add(n)
                    out.append(n)
                    stack.append(n)
        return out

    def find_edge(self, a, b):
        """(t, i) with edge (a, b) opposite local vertex i of t, or None."""
        for t in self.tris_around(a):
            i = self.edge_index(t, a, b)
            if i >= 0:
                return t, i
        return None

    # ------------------------------------------------- constrained Delaunay
    def build_cdt(self, nodes, segments):
        """Constrained Delaunay triangulation (uv) of fixed nodes.

        ``nodes``: list of (u, v, E, F, G); they get ids 0..n-1. Four box
        corners get ids n..n+3. ``segments``: list of (a, b) node ids. Every
        segment becomes an edge marked constrained. Raises
        BoundaryRecoveryError when a node lies on another segment or two
        segments cross.
        """
        us = [p[0] for p in nodes]
        vs = [p[1] for p in nodes]
        umin, umax, vmin, vmax = min(us), max(us), min(vs), max(vs)
        w = max(umax - umin, vmax - vmin)
        m = 2.0 * w
        for p in nodes:
            self.add_vertex(*p)
        c0 = self.add_vertex(umin - m, vmin - m)
        c1 = self.add_vertex(umax + m, vmin - m)
        c2 = self.add_vertex(umax + m, vmax + m)
        c3 = self.add_vertex(umin - m, vmax + m)
        t0 = self.new_tri(c0, c1, c2)
        t1 = self.new_tri(c0, c2, c3)
        # t0 = (c0, c1, c2): edge opposite c1 is (c2, c0) shared with t1.
        self.N[3 * t0 + 1] = t1
        # t1 = (c0, c2, c3): edge opposite c3 is (c0, c2).
        self.N[3 * t1 + 2] = t0
        self.VT[c0] = t0
        self.VT[c1] = t0
        self.VT[c2] = t0
        self.VT[c3] = t1
        t = t0
        # BRIO order (random rounds of doubling size, each sorted along a
        # Morton curve): loop order along straight sides makes Lawson
        # insertion quadratic, a plain random order makes the walks long.
        order = _brio_order(us, vs, umin, umax, vmin, vmax)
        for p in order:
            x, y = self.U[p], self.V[p]
            t, code = self._locate_exact(x, y, t)
            if code == 0:
                tris = self.split(t, p)
                stack = [(tt, 2) for tt in tris]
            else:
                i = code - 1
                tris = self.split_edge(t, i, p)
                stack = []
                for tt in tris:
                    stack.append((tt, self._opposite_local(tt, p)))
            self.legalize(p, stack, metric=False)
            t = self.VT[p]
        for a, b in segments:
            self._recover_segment(a, b)
        return (c0, c1, c2, c3)

    def _opposite_local(self, t, p):
        """Local index of vertex p in t."""
        return self.index_in(t, p)

    def _locate_exact(self, x, y, t):
        """Exact walk (core.predicates) used while building the CDT.

        Returns (t, code) as ``locate`` with exact on-edge detection; the
        box is convex so the walk always succeeds.
        """
        T, N, U, V = self.T, self.N, self.U, self.V
        rnd = self.rng.random
        for _ in range(10 * (len(T) // 3) + 100):
            k = 3 * t
            a, b, c = T[k], T[k + 1], T[k + 2]
            o = (_orient_exact(U[b], V[b], U[c], V[c], x, y),
                 _orient_exact(U[c], V[c], U[a], V[a], x, y),
                 _orient_exact(U[a], V[a], U[b], V[b], x, y))
            s = int(rnd() * 3.0)
            moved = False
            for r in range(3):
                i = (s + r) % 3
                if o[i] < 0:
                    t = N[k + i]
                    moved = True
                    break
            if not moved:
                zeros = [i for i in range(3) if o[i] == 0]
                if len(zeros) >= 2:
                    raise ValueError(f"duplicate boundary node at ({x}, {y})")
                if zeros:
                    return t, 1 + zeros[0]
                return t, 0
        raise RuntimeError("point location did not converge")

    def _crossing_edges(self, a, b):
        """Edges (x, y) whose interior the open segment a-b crosses, in order
        from a to b. Raises BoundaryRecoveryError if a node lies on a-b."""
        U, V, T, N = self.U, self.V, self.T, self.N
        ax, ay, bx, by = U[a], V[a], U[b], V[b]
        start = None
        for t in self.tris_around(a):
            k = 3 * t
            i = self.index_in(t, a)
            x, y = T[k + _NEXT[i]], T[k + _PREV[i]]
            ox = _orient_exact(ax, ay, bx, by, U[x], V[x])
            oy = _orient_exact(ax, ay, bx, by, U[y], V[y])
            for w, ow in ((x, ox), (y, oy)):
                if ow == 0 and w != b:
                    # w on the line a-b: is it between a and b?
                    dot = (U[w] - ax) * (bx - ax) + (V[w] - ay) * (by - ay)
                    if dot > 0:
                        raise BoundaryRecoveryError(
                            f"boundary node {w} lies on boundary segment "
                            f"({a}, {b})")
            if ox < 0 < oy:
                start = (t, i)
                break
        if start is None:
            raise BoundaryRecoveryError(f"cannot recover segment ({a}, {b})")
        edges = []
        t, i = start
        guard = 0
        while True:
            guard += 1
            if guard > 10 * (len(T) // 3) + 10:
                raise BoundaryRecoveryError(f"segment ({a}, {b}) walk failed")
            k = 3 * t
            x, y = T[k + _NEXT[i]], T[k + _PREV[i]]
            if self.C[k + i]:
                raise BoundaryRecoveryError(
                    f"boundary segment ({a}, {b}) crosses another segment")
            edges.append((x, y))
            u = N[k + i]
            ku = 3 * u
            j = 0 if N[ku] == t else (1 if N[ku + 1] == t else 2)
            q = T[ku + j]
            if q == b:
                return edges
            oq = _orient_exact(ax, ay, bx, by, U[q], V[q])
            if oq == 0:
                raise BoundaryRecoveryError(
                    f"boundary node {q} lies on boundary segment ({a}, {b})")
            # u = (q, y, x) in ccw order; the segment leaves through (q, y) or (x, q)
            if oq < 0:
                # q right of a->b: exit through edge (q, y), opposite x in u
                t, i = u, self.index_in(u, x)
            else:
                t, i = u, self.index_in(u, y)

    def _recover_segment(self, a, b):
        U, V = self.U, self.V
        found = self.find_edge(a, b)
        if found is None:
            queue = self._crossing_edges(a, b)
            ax, ay, bx, by = U[a], V[a], U[b], V[b]
            guard = 0
            limit = 50 * (len(queue) + 1) ** 2 + 1000
            while queue:
                guard += 1
                if guard > limit:
                    raise BoundaryRecoveryError(
                        f"segment ({a}, {b}) could not be recovered")
                x, y = queue.pop(0)
                f = self.find_edge(x, y)
                if f is None:
                    continue
                t, i = f
                k = 3 * t
                u = self.N[k + i]
                ku = 3 * u
                j = 0 if self.N[ku] == t else (1 if self.N[ku + 1] == t else 2)
                p0 = self.T[k + i]
                q0 = self.T[ku + j]
                p1, p2 = self.T[k + _NEXT[i]], self.T[k + _PREV[i]]
                convex = (_orient_exact(U[p0], V[p0], U[p1], V[p1], U[q0], V[q0]) > 0 and
                          _orient_exact(U[q0], V[q0], U[p2], V[p2], U[p0], V[p0]) > 0)
                if not convex:
                    queue.append((x, y))
                    continue
                self.flip(t, i)
                if p0 in (a, b) or q0 in (a, b):
                    continue
                o1 = _orient_exact(ax, ay, bx, by, U[p0], V[p0])
                o2 = _orient_exact(ax, ay, bx, by, U[q0], V[q0])
                if (o1 > 0 > o2) or (o1 < 0 < o2):
                    queue.append((p0, q0))
            found = self.find_edge(a, b)
            if found is None:
                raise BoundaryRecoveryError(f"segment ({a}, {b}) not recovered")
        t, i = found
        self.C[3 * t + i] = True
        u = self.N[3 * t + i]
        if u >= 0:
            j = self.edge_index(u, a, b)
            self.C[3 * u + j] = True

    # ---------------------------------------------------------------- export
    def interior_flags(self):
        """bytearray: 1 for triangles inside the domain (odd number of
        constrained edges crossed from the box), 0 outside."""
        nt = self.ntri
        depth = [-1] * nt
        N, C = self.N, self.C
        # Region 0 starts at any triangle touching the box corner region.
        start = self.VT[len(self.U) - 1]
        frontier = [start]
        depth[start] = 0
        level = 0
        while frontier:
            nxt = []
            stack = list(frontier)
            while stack:
                t = stack.pop()
                k = 3 * t
                for i in range(3):
                    n = N[k + i]
                    if n < 0 or depth[n] >= 0:
                        continue
                    if C[k + i]:
                        nxt.append(n)
                    else:
                        depth[n] = level
                        stack.append(n)
            level += 1
            frontier = []
            for n in nxt:
                if depth[n] < 0:
                    depth[n] = level
                    frontier.append(n)
        return bytearray(1 if (d % 2 == 1) else 0 for d in depth)
