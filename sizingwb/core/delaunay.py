"""Incremental Delaunay triangulation in the plane (Watson 1981, Bowyer 1981).

Points are inserted one at a time.  The triangles whose circumcircle
strictly contains the new point form its *cavity*; they are removed and the
cavity is re-triangulated as a fan from the new point.  The cavity of a point
is also exactly the set of triangles that define its natural neighbors, so
:meth:`Delaunay.cavity` serves natural-neighbor interpolation and the
background mesh's epsilon test as well as insertion.

The convex hull is closed by *ghost triangles*: triangles with the symbolic
vertex ``GHOST`` (-1) at position 2, one per hull edge.  A ghost triangle
``(a, b, GHOST)`` is in conflict with a point p when p lies strictly to the
left of a->b (outside the hull) or on the open segment ab.  With ghosts the
triangulation stays a true Delaunay triangulation of the inserted points, with
no super-triangle vertices to bias it.

All predicates are the exact ones of :mod:`sizingwb.core.predicates`, so the
triangulation stays valid on cocircular and collinear input (grids, circles).

Storage is flat Python lists (faster than numpy for this scalar work):
``_tv[3t + i]`` is vertex i of triangle t (counter-clockwise) and
``_tn[3t + i]`` the triangle across the edge opposite that vertex.
"""

import math
import random

import numpy as np

from .predicates import incircle_exact, orient2d_exact

GHOST = -1
_DEAD = -2

_CCW_BOUND = 3.3306690738754716e-16
_ICC_BOUND = 1.1102230246251577e-15

__all__ = ["Delaunay", "DuplicatePointError", "GHOST", "validate_points",
           "spatial_order"]


class DuplicatePointError(ValueError):
    """A point coincides exactly with a vertex already in the triangulation."""

    def __init__(self, x, y, vertex):
        super().__init__(
            "duplicate point (%r, %r): coincides with vertex %d" % (x, y, vertex))
        self.vertex = vertex


def validate_points(points, name="points"):
    """Return points as a float (n, 2) array, or raise ValueError/TypeError.

    Rejects wrong shapes, NaN or inf coordinates, fewer than three points and
    point sets that are all collinear (no triangulation exists).
    """
    try:
        arr = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError("%s must be an (n, 2) array of numbers: %s" % (name, exc))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError("%s must have shape (n, 2), got %s" % (name, arr.shape))
    if not np.all(np.isfinite(arr)):
        bad = int(np.nonzero(~np.all(np.isfinite(arr), axis=1))[0][0])
        raise ValueError("%s contains NaN or inf (first at row %d)" % (name, bad))
    if len(arr) < 3:
        raise ValueError("%s: need at least 3 points, got %d" % (name, len(arr)))
    return arr


def _hilbert_keys(xy, bits=16):
    """Hilbert-curve index of each point of (n, 2) xy on a 2^bits grid."""
    lo = xy.min(axis=0)
    span = float((xy.max(axis=0) - lo).max()) or 1.0
    side = (1 << bits) - 1
    q = np.floor((xy - lo) / span * side).astype(np.int64)
    x, y = q[:, 0].copy(), q[:, 1].copy()
    d = np.zeros(len(xy), dtype=np.int64)
    s = 1 << (bits - 1)
    while s > 0:
        rx = ((x & s) > 0).astype(np.int64)
        ry = ((y & s) > 0).astype(np.int64)
        d += s * s * ((3 * rx) ^ ry)
        # rotate the quadrant so the curve stays continuous
        flip = ry == 0
        swap_and_mirror = flip & (rx == 1)
        x = np.where(swap_and_mirror, s - 1 - x, x)
        y = np.where(swap_and_mirror, s - 1 - y, y)
        x, y = np.where(flip, y, x), np.where(flip, x, y)
        s >>= 1
    return d


def spatial_order(xy, seed=0):
    """Biased randomized insertion order (Amenta et al.) with Hilbert rounds.

    Random rounds of doubling size keep the expected cavity size constant;
    sorting each round along a Hilbert curve keeps point location walks short.
    Returns a permutation of range(len(xy)).
    """
    n = len(xy)
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    rounds = []
    end = n
    while end > 64:
        start = end // 2
        rounds.append(perm[start:end])
        end = start
    rounds.append(perm[:end])
    rounds.reverse()
    out = []
    for idx in rounds:
        keys = _hilbert_keys(xy[idx]) if len(idx) > 1 else np.zeros(1, np.int64)
        out.append(idx[np.argsort(keys, kind="stable")])
    return np.concatenate(out)


class GridIndex:
    """A uniform g x g cell index over the uv box from ``lo`` spanning
    (sx, sy): cell i * g + j holds u in [lo_u + i sx / g, ...) and v in
    [lo_v + j sy / g, ...); points outside the box fall in the nearest
    border cell."""

    def __init__(self, lo, sx, sy, g):
        self.lo = (float(lo[0]), float(lo[1]))
        self.g = int(g)
        self.scale = (g / sx if sx > 0 else 1.0, g / sy if sy > 0 else 1.0)

    def cell(self, px, py):
        """Cell index of one point (floats)."""
        g = self.g
        i = int((px - self.lo[0]) * self.scale[0])
        j = int((py - self.lo[1]) * self.scale[1])
        i = 0 if i < 0 else (g - 1 if i >= g else i)
        j = 0 if j < 0 else (g - 1 if j >= g else j)
        return i * g + j

    def cells(self, qx, qy):
        """Cell index of each query point (numpy arrays)."""
        g = self.g
        i = np.clip(((qx - self.lo[0]) * self.scale[0]).astype(np.int64), 0, g - 1)
        j = np.clip(((qy - self.lo[1]) * self.scale[1]).astype(np.int64), 0, g - 1)
        return i * g + j


class OwnerGrid(GridIndex):
    """A uniform g x g grid over points (px, py) whose every cell names one
    of their ``ids`` (a point in that cell, else the one of the nearest
    filled cell): a start for walks near any query.  g grows as the square
    root of the point count (at most 1024)."""

    def __init__(self, px, py, ids):
        lo = (float(px.min()), float(py.min()))
        g = int(max(1, min(1024, math.sqrt(len(ids) / 2.0))))
        super().__init__(lo, float(px.max()) - lo[0], float(py.max()) - lo[1], g)
        owner = np.full(g * g, -1, dtype=np.int64)
        owner[self.cells(px, py)] = ids
        owner = owner.reshape(g, g)
        while (owner < 0).any():
            filled = owner.copy()
            for shift, axis in ((1, 0), (-1, 0), (1, 1), (-1, 1)):
                src = np.roll(owner, shift, axis=axis)
                take = (filled < 0) & (src >= 0)
                filled[take] = src[take]
            owner = filled
        self.owner = owner.ravel()


class VertexGrid(OwnerGrid):
    """A uniform grid over the vertices: every cell names a nearby vertex.

    Point location starts its walk from that vertex's triangle, so walks stay
    short for random query order.  Cells without a vertex borrow one from the
    nearest filled cell.  A grid built earlier stays usable after later
    insertions (vertices never disappear), it only gets less sharp.
    """

    def __init__(self, x, y, vt):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        vt = np.asarray(vt, dtype=np.int64)
        ids = np.nonzero(vt >= 0)[0]
        self.n_at_build = int(len(ids))
        super().__init__(x[ids], y[ids], ids)
        self.owner_list = self.owner.tolist()


class Delaunay:
    """Delaunay triangulation of points in uv, built and grown incrementally.

    Parameters
    ----------
    points : (n, 2) array-like
        Initial points (uv).  Vertex i of the triangulation is ``points[i]``.
    on_duplicate : {"error", "merge"}
        What to do with an initial point that coincides exactly with an
        earlier one.  ``"error"`` raises :class:`DuplicatePointError`;
        ``"merge"`` leaves the duplicate out of the triangulation and records
        ``vertex_map[i] = j``, j the lowest index of the points it coincides
        with.
    seed : int
        Seed of the randomized insertion order (results are deterministic).
    """

    def __init__(self, points, on_duplicate="error", seed=0):
        if on_duplicate not in ("error", "merge"):
            raise ValueError("on_duplicate must be 'error' or 'merge'")
        arr = validate_points(points)
        self._x = []
        self._y = []
        self._tv = []
        self._tn = []
        self._vt = []
        self._free = []
        self._last = 0
        self._last_cell = -1
        self._n_inserted = 0
        self._grid = None
        self._version = 0
        self._cache = None
        self._vmap = []
        self._rand = random.Random(seed)
        self._build(arr, on_duplicate, seed)

    # ------------------------------------------------------------ building
    def _build(self, arr, on_duplicate, seed):
        n = len(arr)
        # exact duplicates are found up front so that the lowest index wins
        _, first, inverse = np.unique(arr, axis=0, return_index=True, return_inverse=True)
        keep = first[inverse.ravel()]
        dup = np.nonzero(keep != np.arange(n))[0]
        if len(dup) and on_duplicate == "error":
            i = int(dup[0])
            raise DuplicatePointError(arr[i, 0], arr[i, 1], int(keep[i]))
        self._vmap = keep.tolist()
        skip = set(dup.tolist())
        self._x = arr[:, 0].tolist()
        self._y = arr[:, 1].tolist()
        self._vt = [-1] * n
        order = [i for i in spatial_order(arr, seed).tolist() if i not in skip]
        # first three points that are not collinear start the triangulation
        x, y = self._x, self._y
        i0 = order[0]
        i1 = next((i for i in order if x[i] != x[i0] or y[i] != y[i0]), None)
        i2 = None
        if i1 is not None:
            for i in order:
                if orient2d_exact(x[i0], y[i0], x[i1], y[i1], x[i], y[i]) != 0:
                    i2 = i
                    break
        if i2 is None:
            raise ValueError("points are all collinear (or coincident): "
                             "no triangulation exists")
        if orient2d_exact(x[i0], y[i0], x[i1], y[i1], x[i2], y[i2]) < 0:
            i1, i2 = i2, i1
        self._start_triangle(i0, i1, i2)
        used = {i0, i1, i2}
        for i in order:
            if i not in used:
                self._insert_vertex(i)

    def _start_triangle(self, a, b, c):
        # triangle 0 = (a, b, c); ghosts 1..3 across its edges
        self._tv = [a, b, c, c, b, GHOST, a, c, GHOST, b, a, GHOST]
        # neighbors: t0 opposite a -> ghost across (b, c) = 1, etc.
        self._tn = [1, 2, 3,
                    2, 3, 0,   # ghost (c, b): opp c -> ghost sharing b (3), opp b -> ghost sharing c (2)
                    3, 1, 0,
                    1, 2, 0]
        # fix the ghost ring explicitly: ghost (p, q, G) has opp p the ghost
        # starting at q and opp q the ghost ending at p.
        ghosts = {1: (c, b), 2: (a, c), 3: (b, a)}
        start = {p: t for t, (p, q) in ghosts.items()}
        end = {q: t for t, (p, q) in ghosts.items()}
        for t, (p, q) in ghosts.items():
            self._tn[3 * t] = start[q]
            self._tn[3 * t + 1] = end[p]
            self._tn[3 * t + 2] = 0
        self._vt[a] = self._vt[b] = self._vt[c] = 0
        self._last = 0
        self._n_inserted = 3

    # ------------------------------------------------------------ predicates
    def _orient(self, a, b, px, py):
        x, y = self._x, self._y
        ax, ay, bx, by = x[a], y[a], x[b], y[b]
        detleft = (ax - px) * (by - py)
        detright = (ay - py) * (bx - px)
        det = detleft - detright
        if abs(det) > _CCW_BOUND * (abs(detleft) + abs(detright)):
            return det
        return float(orient2d_exact(ax, ay, bx, by, px, py))

    def _ghost_conflict(self, t, px, py):
        """True when ghost triangle t = (a, b, GHOST) is in conflict with the
        point: strictly outside the hull edge a->b, or on its open segment.
        (Finite triangles are tested inline in :meth:`_cavity_with_boundary`.)"""
        tv = self._tv
        a = tv[3 * t]
        b = tv[3 * t + 1]
        o = self._orient(a, b, px, py)
        if o > 0:
            return True
        if o < 0:
            return False
        x, y = self._x, self._y
        ax, ay, bx, by = x[a], y[a], x[b], y[b]
        if ax != bx:
            return min(ax, bx) < px < max(ax, bx)
        return min(ay, by) < py < max(ay, by)

    # ------------------------------------------------------------ location
    def locate(self, px, py, start=None):
        """Triangle whose closure contains (px, py) (uv).

        Walks from ``start`` (default: the last triangle touched) across
        edges that separate the current triangle from the point.  Returns a
        finite triangle id, or a ghost triangle id whose hull edge has the
        point strictly outside.  The visibility walk terminates on Delaunay
        triangulations (Edelsbrunner 1990).
        """
        tv, tn = self._tv, self._tn
        if start is None:
            t = self._start_near(px, py)
        else:
            t = start
        if tv[3 * t] == _DEAD:
            t = self._any_live()
        if tv[3 * t + 2] == GHOST:
            t = tn[3 * t + 2]
        came = -1
        rnd = self._rand.random
        x, y = self._x, self._y
        for _ in range(4 * len(tv) + 16):
            b3 = 3 * t
            v0, v1, v2 = tv[b3], tv[b3 + 1], tv[b3 + 2]
            k = 0 if rnd() < 0.5 else 1   # randomized edge order
            moved = False
            for j in range(3):
                i = (j + k) % 3
                nb = tn[b3 + i]
                if nb == came:
                    continue
                if i == 0:
                    a, b = v1, v2
                elif i == 1:
                    a, b = v2, v0
                else:
                    a, b = v0, v1
                ax, ay, bx, by = x[a], y[a], x[b], y[b]
                detleft = (ax - px) * (by - py)
                detright = (ay - py) * (bx - px)
                det = detleft - detright
                if abs(det) <= _CCW_BOUND * (abs(detleft) + abs(detright)):
                    det = orient2d_exact(ax, ay, bx, by, px, py)
                if det < 0:
                    came = t
                    t = nb
                    moved = True
                    break
            if not moved:
                # the edge we came through cannot separate us from the point
                self._last = t
                return t
            if tv[3 * t + 2] == GHOST:
                self._last = tn[3 * t + 2]
                return t
        raise RuntimeError("point location did not terminate (corrupt mesh)")

    def grid(self):
        """The :class:`VertexGrid`, rebuilt when the vertex count doubled."""
        g = self._grid
        if g is None or self._n_inserted > 2 * g.n_at_build:
            g = self._grid = VertexGrid(self._x, self._y, self._vt)
        return g

    def _start_near(self, px, py):
        """A live triangle near (px, py): the last one if in the same cell."""
        g = self.grid()
        c = g.cell(px, py)
        if c == self._last_cell and self._tv[3 * self._last] != _DEAD:
            return self._last
        self._last_cell = c
        t = self._vt[g.owner_list[c]]
        return t if t >= 0 else self._last

    def start_triangles(self, qx, qy):
        """Start triangles for batched walks to the (m,) query arrays."""
        g = self.grid()
        vt = self.arrays()["vt"]
        return vt[g.owner[g.cells(qx, qy)]]

    def _any_live(self):
        for t in range(len(self._tv) // 3):
            if self._tv[3 * t] != _DEAD:
                return t
        raise RuntimeError("empty triangulation")

    def _check_duplicate(self, t, px, py):
        tv = self._tv
        x, y = self._x, self._y
        for i in range(3):
            v = tv[3 * t + i]
            if v != GHOST and x[v] == px and y[v] == py:
                raise DuplicatePointError(px, py, v)

    # ------------------------------------------------------------ cavity
    def cavity(self, px, py, start=None):
        """Triangles whose circumcircle strictly contains (px, py) (uv).

        Returns a list of triangle ids (finite and ghost), without changing
        the triangulation.  Raises :class:`DuplicatePointError` when the point
        coincides with a vertex (its cavity is empty).
        """
        if not (math.isfinite(px) and math.isfinite(py)):
            raise ValueError("point (%r, %r) is not finite" % (px, py))
        t0 = self.locate(px, py, start)
        if self._tv[3 * t0 + 2] != GHOST:
            self._check_duplicate(t0, px, py)
        return self._cavity_with_boundary(t0, px, py)[0]

    def _cavity_with_boundary(self, t0, px, py):
        """Cavity triangles grown from t0 and its boundary edges.

        Returns (cavity list, boundary list of (e0, e1, outside, inside))
        where e0->e1 has the cavity on its left.  The incircle filter is
        inlined: this is the hot loop of insertion and interpolation.
        """
        tv, tn = self._tv, self._tn
        x, y = self._x, self._y
        cav = [t0]
        inside = {t0}
        rejected = set()
        edges = []
        stack = [t0]
        ghost_conflict = self._ghost_conflict
        while stack:
            t = stack.pop()
            b3 = 3 * t
            for i in range(3):
                nb = tn[b3 + i]
                if nb in inside:
                    continue
                if nb in rejected:
                    hit = False
                else:
                    n3 = 3 * nb
                    c = tv[n3 + 2]
                    if c == GHOST:
                        hit = ghost_conflict(nb, px, py)
                    else:
                        a = tv[n3]
                        b = tv[n3 + 1]
                        adx = x[a] - px
                        ady = y[a] - py
                        bdx = x[b] - px
                        bdy = y[b] - py
                        cdx = x[c] - px
                        cdy = y[c] - py
                        alift = adx * adx + ady * ady
                        blift = bdx * bdx + bdy * bdy
                        clift = cdx * cdx + cdy * cdy
                        det = (alift * (bdx * cdy - cdx * bdy) + blift * (cdx * ady - adx * cdy)
                               + clift * (adx * bdy - bdx * ady))
                        # Shewchuk's permanent is at most (ab + bc + ca) of the
                        # lifts (Cauchy-Schwarz: |bdx cdy| + |cdx bdy| <=
                        # (blift + clift) / 2), so this bound is still rigorous
                        # and needs no abs() calls
                        perm = alift * blift + blift * clift + clift * alift
                        if abs(det) > _ICC_BOUND * perm:
                            hit = det > 0
                        else:
                            hit = incircle_exact(x[a], y[a], x[b], y[b], x[c], y[c],
                                                 px, py) > 0
                if hit:
                    inside.add(nb)
                    cav.append(nb)
                    stack.append(nb)
                else:
                    rejected.add(nb)
                    edges.append((tv[b3 + (i + 1) % 3], tv[b3 + (i + 2) % 3], nb, t))
        return cav, edges

    def cavity_boundary(self, cav):
        """Boundary edges of a cavity, counter-clockwise around it.

        Returns a list of (a, b, outside_triangle, cavity_triangle): the edge
        a->b has the cavity on its left.
        """
        tv, tn = self._tv, self._tn
        inside = set(cav)
        out = []
        for t in cav:
            b3 = 3 * t
            for i in range(3):
                nb = tn[b3 + i]
                if nb not in inside:
                    out.append((tv[b3 + (i + 1) % 3], tv[b3 + (i + 2) % 3], nb, t))
        return out

    # ------------------------------------------------------------ insertion
    def insert(self, px, py, cavity=None):
        """Insert the point (px, py) (uv) and return its vertex index.

        ``cavity`` may be the list returned by :meth:`cavity` for the same
        point when nothing changed in between (saves the search).  Raises
        :class:`DuplicatePointError` for a point that is already a vertex and
        ``ValueError`` for a non-finite point.
        """
        px = float(px)
        py = float(py)
        if not (math.isfinite(px) and math.isfinite(py)):
            raise ValueError("point (%r, %r) is not finite" % (px, py))
        self._x.append(px)
        self._y.append(py)
        self._vt.append(-1)
        i = len(self._x) - 1
        self._vmap.append(i)
        try:
            self._insert_vertex(i, cavity)
        except Exception:
            self._x.pop()
            self._y.pop()
            self._vt.pop()
            self._vmap.pop()
            raise
        return i

    def _insert_vertex(self, p, cav=None):
        x, y = self._x, self._y
        px, py = x[p], y[p]
        tv, tn = self._tv, self._tn
        if cav is None:
            t0 = self.locate(px, py)
            if tv[3 * t0 + 2] != GHOST:
                self._check_duplicate(t0, px, py)
            cav, edges = self._cavity_with_boundary(t0, px, py)
        else:
            edges = self.cavity_boundary(cav)
        nnew = len(edges)
        # reuse the cavity slots, then free slots, then grow
        ids = list(cav)
        free = self._free
        while len(ids) < nnew:
            if free:
                ids.append(free.pop())
            else:
                ids.append(len(tv) // 3)
                tv.extend((_DEAD, _DEAD, _DEAD))
                tn.extend((-1, -1, -1))
        for t in ids[nnew:]:
            tv[3 * t] = _DEAD
            free.append(t)
        ids = ids[:nnew]
        start_of = {}
        end_of = {}
        for k in range(nnew):
            e0, e1 = edges[k][0], edges[k][1]
            start_of[e0] = ids[k]
            end_of[e1] = ids[k]
        vt = self._vt
        for k in range(nnew):
            e0, e1, nb, _ = edges[k]
            t = ids[k]
            b3 = 3 * t
            n_opp_e0 = start_of[e1]   # across (e1, p)
            n_opp_e1 = end_of[e0]     # across (p, e0)
            if e0 == GHOST:
                tv[b3], tv[b3 + 1], tv[b3 + 2] = e1, p, GHOST
                tn[b3], tn[b3 + 1], tn[b3 + 2] = n_opp_e1, nb, n_opp_e0
            elif e1 == GHOST:
                tv[b3], tv[b3 + 1], tv[b3 + 2] = p, e0, GHOST
                tn[b3], tn[b3 + 1], tn[b3 + 2] = nb, n_opp_e0, n_opp_e1
            else:
                tv[b3], tv[b3 + 1], tv[b3 + 2] = e0, e1, p
                tn[b3], tn[b3 + 1], tn[b3 + 2] = n_opp_e0, n_opp_e1, nb
                vt[e0] = t
                vt[e1] = t
                vt[p] = t
                self._last = t
            # the outside neighbor's slot across (e1, e0) is the one opposite
            # its third vertex (found by vertex, since slot ids are reused)
            nb3 = 3 * nb
            v = tv[nb3]
            if v != e0 and v != e1:
                tn[nb3] = t
            elif tv[nb3 + 1] != e0 and tv[nb3 + 1] != e1:
                tn[nb3 + 1] = t
            else:
                tn[nb3 + 2] = t
        self._n_inserted += 1
        self._version += 1
        self._cache = None

    # ------------------------------------------------------------ export
    @property
    def vertex_map(self):
        """(n,) int array: the vertex each point became (itself unless merged)."""
        return np.asarray(self._vmap, dtype=np.int64)

    @property
    def n_vertices(self):
        """Number of vertices (including merged duplicates' slots)."""
        return len(self._x)

    @property
    def points(self):
        """(n, 2) float array of vertex coordinates (uv)."""
        return np.column_stack([np.asarray(self._x), np.asarray(self._y)])

    def arrays(self):
        """Numpy views of the whole structure, cached until the next insert.

        Returns a dict with ``tv`` (T, 3) vertex ids (GHOST = -1),
        ``tn`` (T, 3) neighbor ids, ``live`` (T,) bool, ``ghost`` (T,) bool,
        ``x``, ``y`` (n,) coordinates and ``vt`` (n,) one incident finite
        triangle per vertex (-1 for merged duplicates).
        """
        if self._cache is None:
            tv = np.asarray(self._tv, dtype=np.int64).reshape(-1, 3)
            tn = np.asarray(self._tn, dtype=np.int64).reshape(-1, 3)
            live = tv[:, 0] != _DEAD
            self._cache = {
                "tv": tv, "tn": tn, "live": live,
                "ghost": live & (tv[:, 2] == GHOST),
                "x": np.asarray(self._x, dtype=float),
                "y": np.asarray(self._y, dtype=float),
                "vt": np.asarray(self._vt, dtype=np.int64),
            }
        return self._cache

    @property
    def triangles(self):
        """(m, 3) int array of finite triangles, counter-clockwise."""
        a = self.arrays()
        keep = a["live"] & ~a["ghost"]
        return a["tv"][keep].copy()

    def hull(self):
        """Vertex indices of the convex hull, counter-clockwise."""
        a = self.arrays()
        ghosts = a["tv"][a["ghost"]]
        nxt = {int(q): int(p) for p, q, _ in ghosts}  # ghost (p, q) runs clockwise
        start = int(ghosts[0, 0])
        out = [start]
        v = nxt[start]
        while v != start:
            out.append(v)
            v = nxt[v]
        return out

    def is_ghost(self, t):
        """True when triangle id t is a ghost (outside the hull)."""
        return self._tv[3 * t + 2] == GHOST

    def triangle(self, t):
        """The three vertex ids of triangle t (GHOST for the infinite one)."""
        return tuple(self._tv[3 * t:3 * t + 3])
