"""Linear and natural-neighbor interpolation over a Delaunay triangulation (uv).

Linear interpolation (paper, equation 1) weights the three vertices of the
Delaunay triangle containing the query with their barycentric coordinates.

Natural-neighbor interpolation (equations 3 and 4) weights every vertex of
the query's *cavity* (the triangles whose circumcircle strictly contains it)
with Sibson's local coordinate: the area its Voronoi cell loses when the query
is inserted, over the area of the query's own cell.

The areas are computed the way Watson (1994) suggests, from circumcenters of
the conflicting triangles only, without assembling any Voronoi polygon.  The
Voronoi cell of a vertex v is the fan of the circumcenters of its triangles;
split at the edge midpoints it contributes, per triangle t = (v, w1, w2)
counter-clockwise with circumcenter c_t, the signed area

    Q(v, t) = [(w1 - w2) x (c_t - v)] / 4.

Inserting the query p removes the cavity triangles and adds the fan
(e0, e1, p) over the cavity boundary, so the area v loses is

    stolen(v) = sum_{t in cavity, v in t} Q(v, t) - sum_{new t', v in t'} Q(v, t')

and only triangles that actually exist enter (for a query strictly inside the
hull no new triangle is degenerate), which keeps the evaluation stable when
the query lies on an edge or close to a circumcircle.  Coordinates are taken
relative to the query for accuracy.

Both interpolators return NaN outside the convex hull of the data sites (the
Voronoi cell of an outside query is unbounded).  On the hull boundary the
natural-neighbor coordinates reduce to linear interpolation along the hull
edge, which is what is returned there.
"""

import math

import numpy as np

from .delaunay import GHOST, Delaunay, GridIndex, OwnerGrid, validate_points
from .predicates import incircle, incircle_batch, orient2d, orient2d_batch

__all__ = ["LinearInterpolator", "NaturalNeighborInterpolator", "interpolate_batch",
           "sibson_weights", "sibson_weights_batch",
           "barycentric_weights", "barycentric_weights_batch",
           "locate_batch"]


# ---------------------------------------------------------------- scalar path
def _barycentric(tri, t, px, py):
    a, b, c = tri.triangle(t)
    x, y = tri._x, tri._y
    ax, ay, bx, by, cx, cy = x[a], y[a], x[b], y[b], x[c], y[c]
    det = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    wa = ((bx - px) * (cy - py) - (by - py) * (cx - px)) / det
    wb = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) / det
    return [a, b, c], [wa, wb, 1.0 - wa - wb]


def _on_hull_edge(tri, t, px, py):
    """True when the point (in the closure of finite t) lies on a hull edge."""
    tv, tn = tri._tv, tri._tn
    for i in range(3):
        if tv[3 * tn[3 * t + i] + 2] == GHOST:
            a = tv[3 * t + (i + 1) % 3]
            b = tv[3 * t + (i + 2) % 3]
            if tri._orient(a, b, px, py) == 0:
                return True
    return False


def barycentric_weights(tri, px, py):
    """Barycentric weights of (px, py) in its Delaunay triangle (equation 1).

    Returns (vertex ids, weights) or None outside the convex hull.
    """
    t = tri.locate(px, py)
    if tri.is_ghost(t):
        return None
    return _barycentric(tri, t, px, py)


def sibson_weights(tri, px, py):
    """Sibson natural-neighbor coordinates of the point (px, py) (uv).

    Returns (vertex ids, weights): weights >= 0 summing to 1, one entry per
    natural neighbor, or None outside the convex hull.
    """
    t0 = tri.locate(px, py)
    if tri.is_ghost(t0):
        return None
    x, y, tv = tri._x, tri._y, tri._tv
    for i in range(3):
        v = tv[3 * t0 + i]
        if x[v] == px and y[v] == py:
            return [v], [1.0]
    if _on_hull_edge(tri, t0, px, py):
        return _barycentric(tri, t0, px, py)
    cav, boundary = tri._cavity_with_boundary(t0, px, py)
    return sibson_from_cavity(tri, px, py, cav, boundary)


def sibson_value_static(tri, px, py, values):
    """Natural-neighbor value at (px, py) through the static cache, or None
    when the cache is not active yet or the query needs the general path
    (outside the hull, at a site, on a hull edge, degenerate fan)."""
    cache = _static_cache(tri)
    if cache is None:
        return None
    t0 = cache.starts.locate(px, py)
    if tri.is_ghost(t0) or _on_hull_edge(tri, t0, px, py):
        return None
    x, y, tv = tri._x, tri._y, tri._tv
    for i in range(3):
        v = tv[3 * t0 + i]
        if x[v] == px and y[v] == py:
            return values[v]
    return cache.value(px, py, t0, values)


#: Queries on an unchanged triangulation before its per-triangle terms are
#: precomputed (building them costs about as much as this many queries).
STATIC_AFTER = 256


def _static_cache(tri, now=False):
    """The :class:`_StaticSibson` of ``tri`` once it has stopped changing;
    ``now``: build it at once (a caller that knows the triangulation is
    final, e.g. :class:`SibsonGradient`, which shares it with the value
    path)."""
    version = tri._version
    state = getattr(tri, "_sibson_static", None)
    if state is None or state[0] != version:
        state = (version, 1, None)
        tri._sibson_static = state
        if not now:
            return None
    _, count, cache = state
    if cache is None:
        if count < STATIC_AFTER and not now:
            tri._sibson_static = (version, count + 1, None)
            return None
        cache = _StaticSibson(tri)
        tri._sibson_static = (version, count + 1, cache)
    return cache


class _StartGrid(GridIndex):
    """Start triangles for the scalar walks on a triangulation that no
    longer changes: a uniform g x g grid over its vertices' box (uv) whose
    every cell holds the triangle containing the cell's centre (located once,
    in one batch).  A walk from there crosses only the triangles between the
    centre and the query; from a vertex it may cross a whole face's fan of
    long, skinny background triangles (about 100 steps, 100 us, on the M6
    screw's faces).  The answer does not depend on the start (the triangle
    whose closure holds the query)."""

    def __init__(self, tri, a):
        x, y = a["x"], a["y"]
        has = a["vt"] >= 0
        xs, ys = x[has], y[has]
        nfin = int(np.count_nonzero(a["live"] & ~a["ghost"]))
        g = int(max(1, min(START_GRID_MAX, math.sqrt(nfin))))
        lo = (float(xs.min()), float(ys.min()))
        super().__init__(lo, float(xs.max()) - lo[0], float(ys.max()) - lo[1], g)
        self.tri = tri
        c = (np.arange(g) + 0.5)
        cu = self.lo[0] + c / self.scale[0]
        cv = self.lo[1] + c / self.scale[1]
        uu, vv = np.meshgrid(cu, cv, indexing="ij")       # cell i * g + j
        t = locate_batch(tri, np.column_stack([uu.ravel(), vv.ravel()]))
        gh = a["ghost"][t]
        t[gh] = a["tn"][t[gh], 2]                         # across the hull edge
        self.start = t.tolist()

    def locate(self, px, py):
        """:meth:`Delaunay.locate` of (px, py), started from its cell."""
        return self.tri.locate(px, py, self.start[self.cell(px, py)])


#: Cells per axis of a :class:`_StartGrid` at most (it has about one cell
#: per triangle below that).
START_GRID_MAX = 64


class _StaticSibson:
    """Per-triangle circumcircles and Sibson terms of a triangulation that no
    longer changes (a background mesh while a face is being meshed).

    The old-triangle term Q(v, t) = (w1 - w2) x (c_t - v) does not depend on
    the query, so it is computed once per triangle (relative to a vertex, for
    accuracy).  The cavity is grown with a plain floating-point circumcircle
    test: a triangle whose circle passes within rounding of the query adds a
    term that vanishes there, so the interpolant stays continuous and the
    exact predicate is not needed for *interpolation* (insertion still uses
    it).
    """

    def __init__(self, tri):
        a = tri.arrays()
        tv, live, ghost, x, y = a["tv"], a["live"], a["ghost"], a["x"], a["y"]
        fin = live & ~ghost
        v = np.where(fin[:, None], tv, 0)
        ax, ay = x[v[:, 0]], y[v[:, 0]]
        bx, by = x[v[:, 1]] - ax, y[v[:, 1]] - ay
        cx, cy = x[v[:, 2]] - ax, y[v[:, 2]] - ay
        with np.errstate(divide="ignore", invalid="ignore"):
            d = 2.0 * (bx * cy - by * cx)
            lb, lc = bx * bx + by * by, cx * cx + cy * cy
            ox = (cy * lb - by * lc) / d          # circumcenter relative to vertex 0
            oy = (bx * lc - cx * lb) / d
        r2 = np.where(fin, ox * ox + oy * oy, -1.0)   # ghosts never conflict here
        # Q(v, t) with v = vertex 0, 1, 2 (relative coordinates, vertex 0 at 0)
        q0 = (bx - cx) * oy - (by - cy) * ox
        q1 = cx * (oy - by) - cy * (ox - bx)
        q2 = -bx * (oy - cy) + by * (ox - cx)
        self.tri = tri
        self.starts = _StartGrid(tri, a)
        self.ox = np.where(fin, ax + ox, 0.0).tolist()
        self.oy = np.where(fin, ay + oy, 0.0).tolist()
        self.r2 = r2.tolist()
        self.q = np.column_stack([q0, q1, q2]).ravel().tolist()

    def value(self, px, py, t0, values):
        """Sum of Sibson weight x values[v] at (px, py), for a query strictly
        inside the hull and not at a site: the areas of
        :func:`sibson_from_cavity`, summed straight into two totals (no
        per-vertex table; clipping rounding negatives per vertex is not
        needed for a value).  None when the float circle test left out a
        triangle the query sits on the edge of (a degenerate new fan): the
        caller then takes the exact path."""
        tri = self.tri
        tv, tn, x, y = tri._tv, tri._tn, tri._x, tri._y
        ox, oy, r2, q = self.ox, self.oy, self.r2, self.q
        inside = {t0}
        stack = [t0]
        total = 0.0
        acc = 0.0
        while stack:
            t = stack.pop()
            b3 = 3 * t
            for i in range(3):
                w = q[b3 + i]
                total += w
                acc += w * values[tv[b3 + i]]
                nb = tn[b3 + i]
                if nb in inside:
                    continue
                dx = px - ox[nb]
                dy = py - oy[nb]
                if dx * dx + dy * dy < r2[nb]:
                    inside.add(nb)
                    stack.append(nb)
                    continue
                e0 = tv[b3 + (i + 1) % 3]
                e1 = tv[b3 + (i + 2) % 3]
                e0x, e0y = x[e0] - px, y[e0] - py
                e1x, e1y = x[e1] - px, y[e1] - py
                d = 2.0 * (e0x * e1y - e0y * e1x)
                if d == 0.0:
                    return None
                l0 = e0x * e0x + e0y * e0y
                l1 = e1x * e1x + e1y * e1y
                cx = (e1y * l0 - e0y * l1) / d
                cy = (e0x * l1 - e1x * l0) / d
                w0 = e1x * (cy - e0y) - e1y * (cx - e0x)
                w1 = e0x * (cy - e1y) - e0y * (cx - e1x)
                total += w1 - w0
                acc += w1 * values[e1] - w0 * values[e0]
        return acc / total


class SibsonGradient:
    """Natural-neighbor value *and gradient* at uv points, on a triangulation
    that no longer changes and with fixed vertex values.

    ``SibsonGradient(tri, values)(px, py)`` returns ``(f, df/du, df/dv)`` or
    None where the interpolant has no gradient or the query needs the
    general path: at a data site (Sibson's interpolant is only C0 there),
    outside the convex hull or on a hull edge, or for a degenerate new fan.
    The value is the sum of :meth:`_StaticSibson.value` (same cavity, same
    float circle test; totals summed per triangle, so it equals the value
    path to rounding, not bit for bit).

    The gradient is exact (not a finite difference).  Write ``T`` for the
    area of the query's Voronoi cell after its insertion and ``A_i`` for the
    part of it taken from site i, so ``f = sum_i A_i f_i / T``.  Moving the
    query p moves only the Voronoi edges between p and its natural
    neighbors, so ``grad A_i = l_i (m_i - p) / |x_i - p|`` (l_i and m_i the
    length and midpoint of the edge between the cells of p and of x_i) and

        grad f = sum_i (f_i - f) grad A_i / T.

    Each Voronoi edge of p joins the circumcenters of two new fan triangles
    (one per cavity boundary edge), and its integral splits into one term
    per end point, so every boundary edge contributes to its two end
    vertices without pairing them up: relative to p, with the edge's
    circumcenter c = x_i / 2 + t_i perp(x_i), the term is
    +-(t_i / 2) (c + x_i / 2).
    """

    def __init__(self, tri, values):
        st = _static_cache(tri, now=True)
        tv, tn = tri._tv, tri._tn
        q = st.q
        n = len(tv) // 3
        vals = [float(f) for f in values]
        if len(vals) < tri.n_vertices:
            raise ValueError("one value per vertex is needed")
        qs, qv, rec = [], [], []
        for t in range(n):
            b = 3 * t
            a0, a1, a2 = tv[b], tv[b + 1], tv[b + 2]
            if st.r2[t] < 0.0 or min(a0, a1, a2) < 0:   # ghost or dead: never in a cavity
                qs.append(0.0)
                qv.append(0.0)
            else:
                qs.append(q[b] + q[b + 1] + q[b + 2])
                qv.append(q[b] * vals[a0] + q[b + 1] * vals[a1] + q[b + 2] * vals[a2])
            rec.append(((tn[b], a1, a2), (tn[b + 1], a2, a0), (tn[b + 2], a0, a1)))
        self.tri = tri
        self.version = tri._version
        self._starts = st.starts
        self.values = vals
        self._qs, self._qv, self._rec = qs, qv, rec
        self._circ = list(zip(st.ox, st.oy, st.r2))

    def value(self, px, py):
        """The natural-neighbor value alone at (px, py): the sums of
        :meth:`__call__` without the gradient (per-triangle terms with the
        values folded in, so cheaper than :meth:`_StaticSibson.value`); a
        site's own value at a site; None outside the hull, on a hull edge
        or for a degenerate fan (the caller takes the general path)."""
        tri = self.tri
        if tri._version != self.version:
            raise RuntimeError("the triangulation changed after SibsonGradient was built")
        t0 = self._starts.locate(px, py)
        if tri.is_ghost(t0) or _on_hull_edge(tri, t0, px, py):
            return None
        x, y, tv = tri._x, tri._y, tri._tv
        values = self.values
        for i in range(3):
            v = tv[3 * t0 + i]
            if x[v] == px and y[v] == py:
                return values[v]
        qs, qv, rec, circ = self._qs, self._qv, self._rec, self._circ
        inside = {t0}
        stack = [t0]
        pop, push, add = stack.pop, stack.append, inside.add
        total = acc = 0.0
        while stack:
            t = pop()
            total += qs[t]
            acc += qv[t]
            for nb, e0, e1 in rec[t]:
                if nb in inside:
                    continue
                ox, oy, r2 = circ[nb]
                dx = px - ox
                dy = py - oy
                if dx * dx + dy * dy < r2:
                    add(nb)
                    push(nb)
                    continue
                e0x = x[e0] - px
                e0y = y[e0] - py
                e1x = x[e1] - px
                e1y = y[e1] - py
                cr = e0x * e1y - e0y * e1x
                if cr == 0.0:
                    return None
                l0 = e0x * e0x + e0y * e0y
                l1 = e1x * e1x + e1y * e1y
                dot = e0x * e1x + e0y * e1y
                ih = 0.5 / cr
                s0 = l0 * (l1 - dot) * ih
                s1 = l1 * (dot - l0) * ih
                total += s0 - s1 - 2.0 * cr
                acc += (s0 - cr) * values[e1] - (s1 + cr) * values[e0]
        return acc / total

    def __call__(self, px, py):
        tri = self.tri
        if tri._version != self.version:
            raise RuntimeError("the triangulation changed after SibsonGradient was built")
        px, py = float(px), float(py)
        t0 = self._starts.locate(px, py)
        if tri.is_ghost(t0) or _on_hull_edge(tri, t0, px, py):
            return None
        x, y, tv = tri._x, tri._y, tri._tv
        for i in range(3):
            v = tv[3 * t0 + i]
            if x[v] == px and y[v] == py:
                return None
        values = self.values
        qs, qv, rec, circ = self._qs, self._qv, self._rec, self._circ
        # the cavity: triangles whose circumcircle holds p (flood fill),
        # and its boundary edges e0 -> e1 (cavity on the left)
        inside = {t0}
        stack = [t0]
        edges = []
        pop, push, add, edge = stack.pop, stack.append, inside.add, edges.append
        total = acc = 0.0
        while stack:
            t = pop()
            total += qs[t]
            acc += qv[t]
            for r in rec[t]:
                nb = r[0]
                if nb in inside:
                    continue
                ox, oy, r2 = circ[nb]
                dx = px - ox
                dy = py - oy
                if dx * dx + dy * dy < r2:
                    add(nb)
                    push(nb)
                else:
                    edge(r)
        gtx = gty = gax = gay = 0.0
        for _, e0, e1 in edges:
            # new fan triangle (e0, e1, p), all relative to p, c its
            # circumcenter: c = e0/2 + t0 perp(e0) = e1/2 + t1 perp(e1).
            # The fan terms of _subtract_new_fan are w0 = e1 x c + d/2 and
            # w1 = e0 x c - d/2, with e0 x c = t0 |e0|^2, e1 x c = t1 |e1|^2.
            e0x = x[e0] - px
            e0y = y[e0] - py
            e1x = x[e1] - px
            e1y = y[e1] - py
            cr = e0x * e1y - e0y * e1x
            if cr == 0.0:
                return None
            l0 = e0x * e0x + e0y * e0y
            l1 = e1x * e1x + e1y * e1y
            dot = e0x * e1x + e0y * e1y
            ih = 0.5 / cr
            t0 = (l1 - dot) * ih
            t1 = (dot - l0) * ih
            cx = (e1y * l0 - e0y * l1) * ih
            cy = (e0x * l1 - e1x * l0) * ih
            s0 = l0 * t0
            s1 = l1 * t1
            f0 = values[e0]
            f1 = values[e1]
            total += s0 - s1 - 2.0 * cr
            acc += (s0 - cr) * f1 - (s1 + cr) * f0
            # The Voronoi edge of e0 with p starts at c (counter-clockwise),
            # that of e1 ends there; the end point term of
            # l_i (m_i - p) / |x_i - p| is (t_i / 2) (c + x_i / 2).
            a0 = 0.5 * t0
            a1 = 0.5 * t1
            b0 = f0 * a0
            b1 = f1 * a1
            gtx += (a0 - a1) * cx + 0.5 * (a0 * e0x - a1 * e1x)
            gty += (a0 - a1) * cy + 0.5 * (a0 * e0y - a1 * e1y)
            gax += (b0 - b1) * cx + 0.5 * (b0 * e0x - b1 * e1x)
            gay += (b0 - b1) * cy + 0.5 * (b0 * e0y - b1 * e1y)
        f = acc / total
        # total and acc carry 4x the areas (see _StaticSibson), the end
        # point terms 1x: scale T accordingly
        area = 0.25 * total
        return f, (gax - f * gtx) / area, (gay - f * gty) / area


def _subtract_new_fan(stolen, x, y, px, py, edges):
    """Subtract from ``stolen`` the area terms of the new fan (e0, e1, p) over
    the cavity boundary edges; False (nothing usable) when a fan triangle is
    degenerate."""
    for e in edges:
        e0, e1 = e[0], e[1]
        e0x, e0y = x[e0] - px, y[e0] - py
        e1x, e1y = x[e1] - px, y[e1] - py
        d = 2.0 * (e0x * e1y - e0y * e1x)
        if d == 0.0:
            return False
        l0 = e0x * e0x + e0y * e0y
        l1 = e1x * e1x + e1y * e1y
        ox = (e1y * l0 - e0y * l1) / d
        oy = (e0x * l1 - e1x * l0) / d
        stolen[e0] -= e1x * (oy - e0y) - e1y * (ox - e0x)
        stolen[e1] += e0x * (oy - e1y) - e0y * (ox - e1x)
    return True


def _normalized(stolen):
    """(vertex ids, weights): the stolen areas, rounding negatives clipped,
    scaled to sum 1 (equation 4)."""
    ids = list(stolen)
    w = [max(stolen[v], 0.0) for v in ids]
    total = math.fsum(w)
    return ids, [wi / total for wi in w]


def sibson_from_cavity(tri, px, py, cav, boundary):
    """Sibson coordinates of (px, py) from its cavity and cavity boundary.

    ``cav`` and ``boundary`` are what :meth:`Delaunay._cavity_with_boundary`
    returns for a point strictly inside the hull and not at a vertex; the same
    cavity can then be handed to :meth:`Delaunay.insert`.
    """
    x, y, tv = tri._x, tri._y, tri._tv
    stolen = {}
    for t in cav:
        b3 = 3 * t
        a, b, c = tv[b3], tv[b3 + 1], tv[b3 + 2]
        ax, ay = x[a] - px, y[a] - py
        bx, by = x[b] - px, y[b] - py
        cx, cy = x[c] - px, y[c] - py
        bax, bay = bx - ax, by - ay
        cax, cay = cx - ax, cy - ay
        d = 2.0 * (bax * cay - bay * cax)
        lb = bax * bax + bay * bay
        lc = cax * cax + cay * cay
        ox = ax + (cay * lb - bay * lc) / d
        oy = ay + (bax * lc - cax * lb) / d
        # Q(v, t) = (w1 - w2) x (c_t - v), the factor 1/4 dropped
        qa = (bx - cx) * (oy - ay) - (by - cy) * (ox - ax)
        qb = (cx - ax) * (oy - by) - (cy - ay) * (ox - bx)
        qc = (ax - bx) * (oy - cy) - (ay - by) * (ox - cx)
        stolen[a] = stolen.get(a, 0.0) + qa
        stolen[b] = stolen.get(b, 0.0) + qb
        stolen[c] = stolen.get(c, 0.0) + qc
    if not _subtract_new_fan(stolen, x, y, px, py, boundary):
        raise ValueError("point (%r, %r) lies on a cavity boundary edge: not strictly "
                         "inside the convex hull" % (px, py))
    return _normalized(stolen)


# ---------------------------------------------------------------- batched path
_NEXT1 = np.array([1, 2, 0])
_NEXT2 = np.array([2, 0, 1])


_CCW_BOUND = (3.0 + 16.0 * 2.0 ** -53) * 2.0 ** -53


def _orient_rows(ax, ay, bx, by, cx, cy):
    """:func:`orient2d_batch` of (k, 3) edge arrays against (k,) points c
    (exact signs), without broadcasting the points out first."""
    cxc, cyc = cx[:, None], cy[:, None]
    detleft = (ax - cxc) * (by - cyc)
    detright = (ay - cyc) * (bx - cxc)
    det = detleft - detright
    unsure = ~(np.abs(det) > _CCW_BOUND * (np.abs(detleft) + np.abs(detright)))
    if unsure.any():
        r, c = np.nonzero(unsure)
        det[r, c] = orient2d_batch(ax[r, c], ay[r, c], bx[r, c], by[r, c], cx[r], cy[r])
    return det


class _TriangleGrid(OwnerGrid):
    """A uniform grid over a triangulation's box whose every cell names a
    finite triangle near it (one whose centroid is in the cell, else the
    nearest filled cell's): start triangles for batched walks, shorter than
    from a vertex when the triangles are long and the vertices sit on the
    box's rim (a background mesh of boundary sites)."""

    def __init__(self, a):
        tv, x, y = a["tv"], a["x"], a["y"]
        fin = np.nonzero(a["live"] & ~a["ghost"])[0]
        v = tv[fin]
        cx = (x[v[:, 0]] + x[v[:, 1]] + x[v[:, 2]]) / 3.0
        cy = (y[v[:, 0]] + y[v[:, 1]] + y[v[:, 2]]) / 3.0
        super().__init__(cx, cy, fin)

    def start(self, qx, qy):
        return self.owner[self.cells(qx, qy)]


def _triangle_grid(tri, a):
    """The :class:`_TriangleGrid` of ``tri``, rebuilt after any change."""
    state = getattr(tri, "_triangle_grid", None)
    if state is None or state[0] != tri._version:
        state = tri._triangle_grid = (tri._version, _TriangleGrid(a))
    return state[1]


def locate_batch(tri, uv):
    """Containing triangle of every query point (visibility walks in lock-step).

    Returns (m,) triangle ids: finite triangles whose closure contains the
    point, or ghost triangles for points outside the convex hull.
    """
    a = tri.arrays()
    tv, tn, ghost, x, y = a["tv"], a["tn"], a["ghost"], a["x"], a["y"]
    qx, qy = uv[:, 0], uv[:, 1]
    cur = _triangle_grid(tri, a).start(qx, qy)
    active = np.arange(len(uv))
    for _ in range(len(tv) + 8):
        if not len(active):
            return cur
        if len(active) <= LOCATE_TAIL:
            _walk_tail(tri, a, cur, active.tolist(), qx, qy)
            return cur
        t = cur[active]
        v = tv[t]
        # the three edges at once: edge i runs from vertex i+1 to vertex i+2
        xv, yv = x[v], y[v]
        o = _orient_rows(xv[:, _NEXT1], yv[:, _NEXT1], xv[:, _NEXT2], yv[:, _NEXT2],
                         qx[active], qy[active])
        k = np.argmin(o, axis=1)
        move = o[np.arange(len(active)), k] < 0
        nxt = tn[t[move], k[move]]
        cur[active[move]] = nxt
        active = active[move][~ghost[nxt]]
    raise RuntimeError("batched point location did not terminate")


#: Below this many active queries (point location) or frontier pairs
#: (cavity growth), a lock-step batch finishes its stragglers one at a time
#: in Python: a numpy round costs tens of microseconds whatever its size,
#: and a few long walks or long, skinny cavities (a background mesh of
#: boundary sites) kept batches going for hundreds of rounds (piattello's
#: faces: a median 28 rounds to locate a face's queries, at most 1207, at
#: 3.6 steps a query).  The tails take the batch's steps in the batch's
#: order, so the answers are the same to the bit.  The values were chosen
#: on piattello's queries (locate and growth 1.34 -> 1.08 s CPU); a walk
#: step is cheaper in Python than a cavity test.
LOCATE_TAIL = 24
GROW_TAIL = 8


def _walk_tail(tri, a, cur, rows, qx, qy):
    """Finish the batched walks of queries ``rows`` from ``cur`` in place,
    one at a time, with the lock-step rule (cross the edge of most negative
    orientation, the first of equals; stop in a ghost triangle)."""
    tv, tn, x, y = tri._tv, tri._tn, tri._x, tri._y
    ghost = a["ghost"]
    limit = len(tv) // 3 + 8
    for r in rows:
        px, py = float(qx[r]), float(qy[r])
        t = int(cur[r])
        for _ in range(limit):
            b3 = 3 * t
            best, k = 0.0, -1
            for i in range(3):
                ea, eb = tv[b3 + (i + 1) % 3], tv[b3 + (i + 2) % 3]
                # the batch's own value: the filtered float, or the exact sign
                det = orient2d(x[ea], y[ea], x[eb], y[eb], px, py)
                if det < best:
                    best, k = det, i
            if k < 0:
                break
            t = tn[b3 + k]
            if ghost[t]:
                break
        else:
            raise RuntimeError("batched point location did not terminate")
        cur[r] = t


def _check_queries(uv):
    arr = np.asarray(uv, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError("query points must have shape (m, 2), got %s" % (arr.shape,))
    if not np.all(np.isfinite(arr)):
        raise ValueError("query points contain NaN or inf")
    return arr


def _barycentric_batch(a, t, qx, qy):
    v = a["tv"][t]
    x, y = a["x"], a["y"]
    ax, ay, bx, by, cx, cy = x[v[:, 0]], y[v[:, 0]], x[v[:, 1]], y[v[:, 1]], x[v[:, 2]], y[v[:, 2]]
    det = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    wa = ((bx - qx) * (cy - qy) - (by - qy) * (cx - qx)) / det
    wb = ((cx - qx) * (ay - qy) - (cy - qy) * (ax - qx)) / det
    return v, np.column_stack([wa, wb, 1.0 - wa - wb])


def barycentric_weights_batch(tri, uv):
    """Barycentric weights for (m, 2) queries.

    Returns (qidx, vidx, w) flat arrays: query index, vertex id, weight.
    Queries outside the convex hull have no entry.
    """
    uv = _check_queries(uv)
    a = tri.arrays()
    t = locate_batch(tri, uv)
    inside = np.nonzero(~a["ghost"][t])[0]
    v, w = _barycentric_batch(a, t[inside], uv[inside, 0], uv[inside, 1])
    return np.repeat(inside, 3), v.ravel(), w.ravel()


def _grow_cavities(a, q0, t0, qx, qy, cells=1 << 25):
    """Cavities of the queries q0 (in lock-step breadth-first growth).

    Queries go in chunks whose (query, triangle) state table has at most
    ``cells`` entries, so memory stays bounded however large the cavities
    (long skinny background triangles have huge circumcircles).  Returns
    (cq, ct): every (query, cavity triangle) pair, and (bq, bt, bi): every
    cavity boundary edge as (query, cavity triangle, edge slot).
    """
    tv, tn, ghost, x, y = a["tv"], a["tn"], a["ghost"], a["x"], a["y"]
    ntri = len(tv)
    chunk = max(1, min(len(q0), cells // max(ntri, 1)))
    out = [[], [], [], [], []]
    for s in range(0, len(q0), chunk):
        qs, ts = q0[s:s + chunk], t0[s:s + chunk]
        local = np.arange(len(qs))
        # 0 untested, 1 tested and not in the cavity, 2 in the cavity
        state = np.zeros(len(qs) * ntri, dtype=np.int8)
        state[local * ntri + ts] = 2
        cav_l, cav_t = [local], [ts]
        fl, ft = local, ts
        while len(fl):
            cl, ct = np.repeat(fl, 3), tn[ft].ravel()
            keep = ~ghost[ct]
            cl, ct = cl[keep], ct[keep]
            key = cl * ntri + ct
            fresh = state[key] == 0
            key, first = np.unique(key[fresh], return_index=True)
            if not len(key):
                break
            cl, ct = cl[fresh][first], ct[fresh][first]
            v = tv[ct]
            det = incircle_batch(x[v[:, 0]], y[v[:, 0]], x[v[:, 1]], y[v[:, 1]],
                                 x[v[:, 2]], y[v[:, 2]], qx[qs[cl]], qy[qs[cl]])
            hit = det > 0
            state[key] = np.where(hit, 2, 1)
            fl, ft = cl[hit], ct[hit]
            cav_l.append(fl)
            cav_t.append(ft)
            if 0 < len(fl) <= GROW_TAIL:
                _grow_tail(a, state, ntri, fl, ft, qx[qs], qy[qs], cav_l, cav_t)
                break
        cl, ct = np.concatenate(cav_l), np.concatenate(cav_t)
        nb = tn[ct]
        bnd = ghost[nb] | (state[cl[:, None] * ntri + nb] != 2)
        r, i = np.nonzero(bnd)
        for lst, val in zip(out, (qs[cl], ct, qs[cl[r]], ct[r], i)):
            lst.append(val)
    if not out[0]:
        e = np.zeros(0, dtype=np.int64)
        return e, e, e, e, e
    return tuple(np.concatenate(lst) for lst in out)


def _grow_tail(a, state, ntri, fl, ft, qx, qy, cav_l, cav_t):
    """Finish the lock-step growth of the cavities whose frontier is
    (fl, ft) (local query, triangle), one query at a time with the batch's
    rounds: each round tests the untested finite neighbors of the frontier
    in increasing triangle id and keeps the hits as the next frontier.
    Appends each query's rounds to cav_l / cav_t and marks ``state`` as the
    batch does (2 in the cavity, 1 tested and out), so a query's cavity
    triangles come in the order the batch gives them."""
    tv = a["tv"].tolist()
    tn = a["tn"].tolist()
    ghost = a["ghost"]
    x, y = a["x"], a["y"]
    rows = fl.tolist()
    tris = ft.tolist()
    k = 0
    while k < len(rows):
        q = rows[k]
        front = []
        while k < len(rows) and rows[k] == q:
            front.append(tris[k])
            k += 1
        base = q * ntri
        px, py = float(qx[q]), float(qy[q])
        while front:
            cand = sorted({nb for t in front for nb in tn[t]
                           if not ghost[nb] and state[base + nb] == 0})
            front = []
            for t in cand:
                va, vb, vc = tv[t]
                if incircle(x[va], y[va], x[vb], y[vb], x[vc], y[vc], px, py) > 0:
                    state[base + t] = 2
                    front.append(t)
                else:
                    state[base + t] = 1
            if front:
                cav_l.append(np.full(len(front), q, dtype=np.int64))
                cav_t.append(np.array(front, dtype=np.int64))


def sibson_weights_batch(tri, uv, aggregate=True):
    """Sibson coordinates for (m, 2) queries, vectorised over all of them.

    Returns (qidx, vidx, w) flat arrays: query index, vertex id, weight;
    the weights of one query sum to 1.  With ``aggregate`` each (query,
    vertex) pair appears once with a weight >= 0; without it a vertex may
    appear several times with partial (possibly negative) areas, which is
    cheaper and sums to the same interpolated values.  Queries outside the
    convex hull have no entry.
    """
    uv = _check_queries(uv)
    a = tri.arrays()
    tv, tn, ghost, x, y = a["tv"], a["tn"], a["ghost"], a["x"], a["y"]
    m = len(uv)
    t_loc = locate_batch(tri, uv)
    inside = ~ghost[t_loc]
    qx, qy = uv[:, 0], uv[:, 1]

    # queries at a data site or on the hull boundary: linear weights there
    special = np.zeros(m, dtype=bool)
    iq = np.nonzero(inside)[0]
    v3 = tv[t_loc[iq]]
    at_site = np.zeros(len(iq), dtype=bool)
    for i in range(3):
        at_site |= (x[v3[:, i]] == qx[iq]) & (y[v3[:, i]] == qy[iq])
        nb_ghost = ghost[tn[t_loc[iq], i]]
        if nb_ghost.any():
            p, q = v3[:, (i + 1) % 3], v3[:, (i + 2) % 3]
            s = np.nonzero(nb_ghost)[0]
            o = orient2d_batch(x[p[s]], y[p[s]], x[q[s]], y[q[s]], qx[iq[s]], qy[iq[s]])
            at_site[s[o == 0]] = True
    special[iq[at_site]] = True
    sq = np.nonzero(special)[0]
    sv, sw = _barycentric_batch(a, t_loc[sq], qx[sq], qy[sq])

    q0 = np.nonzero(inside & ~special)[0]
    cq, ct, bq, bt, bi = _grow_cavities(a, q0, t_loc[q0], qx, qy)
    px, py = qx[cq], qy[cq]

    # old cavity triangles: Q(v, t) for each of the three vertices
    v = tv[ct]
    ax, ay = x[v[:, 0]] - px, y[v[:, 0]] - py
    bx, by = x[v[:, 1]] - px, y[v[:, 1]] - py
    cx, cy = x[v[:, 2]] - px, y[v[:, 2]] - py
    bax, bay, cax, cay = bx - ax, by - ay, cx - ax, cy - ay
    d = 2.0 * (bax * cay - bay * cax)
    lb = bax * bax + bay * bay
    lc = cax * cax + cay * cay
    ox = ax + (cay * lb - bay * lc) / d
    oy = ay + (bax * lc - cax * lb) / d
    q_old = np.column_stack([
        (bx - cx) * (oy - ay) - (by - cy) * (ox - ax),
        (cx - ax) * (oy - by) - (cy - ay) * (ox - bx),
        (ax - bx) * (oy - cy) - (ay - by) * (ox - cx)])

    # boundary edges (e0, e1) of each cavity
    e0 = tv[bt, (bi + 1) % 3]
    e1 = tv[bt, (bi + 2) % 3]
    e0x, e0y = x[e0] - qx[bq], y[e0] - qy[bq]
    e1x, e1y = x[e1] - qx[bq], y[e1] - qy[bq]
    d = 2.0 * (e0x * e1y - e0y * e1x)
    l0 = e0x * e0x + e0y * e0y
    l1 = e1x * e1x + e1y * e1y
    ox = (e1y * l0 - e0y * l1) / d
    oy = (e0x * l1 - e1x * l0) / d
    q_e0 = -(e1x * (oy - e0y) - e1y * (ox - e0x))
    q_e1 = e0x * (oy - e1y) - e0y * (ox - e1x)

    qidx = np.concatenate([np.repeat(cq, 3), bq, bq])
    vidx = np.concatenate([v.ravel(), e0, e1])
    w = np.concatenate([q_old.ravel(), q_e0, q_e1])
    if aggregate:
        # one entry per (query, vertex), rounding negatives clipped
        key = qidx * len(x) + vidx
        ukey, inv = np.unique(key, return_inverse=True)
        w = np.maximum(np.bincount(inv.ravel(), weights=w), 0.0)
        qidx, vidx = ukey // len(x), ukey % len(x)
    total = np.bincount(qidx, weights=w, minlength=m)
    w = w / total[qidx]
    return (np.concatenate([qidx, np.repeat(sq, 3)]),
            np.concatenate([vidx, sv.ravel()]),
            np.concatenate([w, sw.ravel()]))


def _vertex_index(tri, a):
    """(sorted x + iy of the live vertices, their ids) of ``tri``, rebuilt
    after any change: which queries sit exactly on a vertex."""
    state = getattr(tri, "_vertex_index", None)
    if state is None or state[0] != tri._version:
        ids = np.nonzero(a["vt"] >= 0)[0]
        z = a["x"][ids] + 1j * a["y"][ids]
        order = np.argsort(z, kind="stable")
        state = tri._vertex_index = (tri._version, z[order], ids[order])
    return state[1], state[2]


def _vertices_at(tri, a, uv):
    """(m,) the live vertex at each uv point exactly, or -1."""
    zs, ids = _vertex_index(tri, a)
    out = np.full(len(uv), -1, dtype=np.int64)
    if not len(zs) or not len(uv):
        return out
    zq = uv[:, 0] + 1j * uv[:, 1]
    k = np.minimum(np.searchsorted(zs, zq), len(zs) - 1)
    hit = zs[k] == zq
    out[hit] = ids[k[hit]]
    return out


def interpolate_batch(tri, uv, values, method="natural", chunk=8192):
    """Interpolated ``values`` (one per vertex) at (m, 2) uv points, NaN
    outside the hull.  Queries are handled ``chunk`` at a time and reduced
    at once, so memory stays bounded even where cavities are huge.

    A query exactly at a vertex takes that vertex's value without a walk
    (the interpolant's value there; the weights gave it only to rounding,
    within 1e-12 relative, e.g. 1 - wa - wb when the vertex is a
    triangle's second or third), and the batched walk
    to the boundary nodes of a face (all of them sites) took 55 lock-step
    rounds a face on the M6 screw, 6 % of its one-core run."""
    uv = _check_queries(uv)
    values = np.asarray(values, dtype=float)
    out = np.full(len(uv), np.nan)
    a = tri.arrays()
    for s in range(0, len(uv), chunk):
        part = uv[s:s + chunk]
        res = out[s:s + chunk]
        at = _vertices_at(tri, a, part)
        site = at >= 0
        res[site] = values[at[site]]
        rest = np.nonzero(~site)[0]
        if not len(rest):
            continue
        part = part[rest]
        if method == "linear":
            qidx, vidx, w = barycentric_weights_batch(tri, part)
        else:
            qidx, vidx, w = sibson_weights_batch(tri, part, aggregate=False)
        hit = np.bincount(qidx, minlength=len(part)) > 0
        res[rest[hit]] = np.bincount(qidx, weights=w * values[vidx],
                                     minlength=len(part))[hit]
    return out


# ---------------------------------------------------------------- classes
class _Interpolator:
    _scalar = None
    _method = None

    def __init__(self, points, values, triangulation=None):
        if triangulation is None:
            triangulation = Delaunay(validate_points(points))
        elif not isinstance(triangulation, Delaunay):
            raise TypeError("triangulation must be a sizingwb.core.delaunay.Delaunay")
        self.tri = triangulation
        vals = np.asarray(values, dtype=float)
        if vals.ndim != 1 or len(vals) != triangulation.n_vertices:
            raise ValueError("values must have shape (%d,), got %s"
                             % (triangulation.n_vertices, vals.shape))
        if not np.all(np.isfinite(vals)):
            raise ValueError("values contain NaN or inf")
        self.values = vals
        self._vals_list = vals.tolist()

    @property
    def points(self):
        return self.tri.points

    def weights(self, u, v):
        """(vertex indices, weights) at the uv point (u, v).

        Outside the convex hull: two empty arrays.
        """
        r = type(self)._scalar(self.tri, float(u), float(v))
        if r is None:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return np.asarray(r[0], dtype=np.int64), np.asarray(r[1], dtype=float)

    def value(self, u, v):
        """Interpolated value at one uv point (fast scalar path); NaN outside."""
        u, v = float(u), float(v)
        if self._method == "natural":
            fast = sibson_value_static(self.tri, u, v, self._vals_list)
            if fast is not None:
                return fast
        r = type(self)._scalar(self.tri, u, v)
        if r is None:
            return math.nan
        vals = self._vals_list
        return math.fsum(vals[i] * w for i, w in zip(*r))

    def __call__(self, uv):
        """Interpolated values at (m, 2) uv points; NaN outside the hull."""
        return interpolate_batch(self.tri, uv, self.values, self._method)


class LinearInterpolator(_Interpolator):
    """Barycentric interpolation in the containing Delaunay triangle (eq. 1).

    ``LinearInterpolator(points, values)`` triangulates the (n, 2) uv points;
    ``triangulation=`` shares an existing :class:`Delaunay`.  Calling it on
    (m, 2) points returns (m,) values, NaN outside the convex hull.
    """
    _scalar = staticmethod(barycentric_weights)
    _method = "linear"


class NaturalNeighborInterpolator(_Interpolator):
    """Sibson natural-neighbor interpolation (equations 3 and 4).

    Same interface as :class:`LinearInterpolator`.  C1 away from the data
    sites, reproduces linear functions exactly, equals the data at the sites.
    """
    _scalar = staticmethod(sibson_weights)
    _method = "natural"
