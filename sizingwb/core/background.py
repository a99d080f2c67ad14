"""The background mesh: sizing vertices in uv and the sizing function over them.

Section "Background Mesh" of the paper: a Delaunay triangulation in the
parameter space holds *sizing vertices*, each carrying a target element size
(a world length).  The sizing function ``d = f(u, v)`` interpolates those sizes,
by natural-neighbor (Sibson) interpolation by default or linearly (equation 1)
for comparison.

Four bounding corner nodes sit on the given uv bounds expanded by a margin, so
that every query inside the bounds lies inside the triangulation.  A corner's
size is the size of the inserted vertex nearest to it (distances measured in uv
normalised by the bounds' extent on each axis), so corners never introduce a
size that no real sizing vertex asked for.
"""

import math

import numpy as np

from .delaunay import GHOST, Delaunay, DuplicatePointError
from .interpolation import (SibsonGradient, barycentric_weights, interpolate_batch,
                            sibson_from_cavity, sibson_value_static, sibson_weights,
                            _on_hull_edge, _barycentric)

__all__ = ["BackgroundMesh", "METHODS"]

METHODS = ("natural", "linear")
CORNER = "corner"
#: Below this many proposals, :meth:`BackgroundMesh.insert_many_if_changes`
#: judges them one at a time (and the sources take their sizes before from
#: scalar queries): a batched query costs a millisecond or two whatever its
#: size, and tracking which proposals an insertion touched costs about
#: 100 us an insertion, more than the exact test it saves when most
#: proposals are inserted (small faces).
BATCH_MIN = 32
#: Vertex sizes whose spread is within this fraction of the largest make a
#: uniform sizing function (``_uniform_size``).
UNIFORM_TOL = 1e-12


def _check_scale(scale):
    if scale is None:
        return 1.0, 1.0
    try:
        su, sv = (float(x) for x in scale)
    except (TypeError, ValueError):
        raise TypeError("scale must be (su, sv), got %r" % (scale,))
    if not (su > 0.0 and sv > 0.0 and math.isfinite(su) and math.isfinite(sv)):
        raise ValueError("scale factors must be positive and finite, got %r" % (scale,))
    return su, sv


def _check_size(size):
    try:
        s = float(size)
    except (TypeError, ValueError):
        raise TypeError("size must be a number, got %r" % (size,))
    if not math.isfinite(s) or s <= 0.0:
        raise ValueError("size must be a finite positive length, got %r" % (size,))
    return s


class BackgroundMesh:
    """Sizing vertices in uv with a Delaunay background mesh over them.

    Parameters
    ----------
    bounds : (umin, umax, vmin, vmax)
        The uv box queries may come from.  Queries outside it raise
        ``ValueError`` (a relative tolerance of 1e-9 of the extent is allowed).
    interpolation : {"natural", "linear"}
        Default method of :meth:`size_at` and :meth:`sizes_at`.
    margin : float
        Corner nodes are placed at the bounds expanded by this fraction of the
        extent on each axis.
    scale : (su, sv), optional
        Positive factors of the plane the Delaunay triangulation and the
        interpolation live in: a uv point (u, v) sits at (su u, sv v) there.
        Every argument and result stays in uv; only which vertices are
        natural neighbors, and with what weights, changes.  A face's typical
        world length per uv unit along u and v (``sqrt(E)``, ``sqrt(G)``)
        makes natural neighbors near in world, not only in uv (a cylinder's
        u is in radians, its v in mm).  Default (1, 1): the paper's uv.
    """

    def __init__(self, bounds, interpolation="natural", margin=0.05, scale=None):
        try:
            umin, umax, vmin, vmax = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise TypeError("bounds must be (umin, umax, vmin, vmax)")
        if not all(math.isfinite(b) for b in (umin, umax, vmin, vmax)):
            raise ValueError("bounds must be finite, got %r" % (bounds,))
        if not (umax > umin and vmax > vmin):
            raise ValueError("bounds must have umax > umin and vmax > vmin, got %r"
                             % (bounds,))
        self._method = self._check_method(interpolation)
        self.bounds = (umin, umax, vmin, vmax)
        su, sv = _check_scale(scale)
        self._scale = (su, sv)
        du, dv = umax - umin, vmax - vmin
        self._tol = (1e-9 * du, 1e-9 * dv)
        mu, mv = margin * du, margin * dv
        # from here on: the scaled plane
        self._extent = (du * su, dv * sv)
        corners = [((umin - mu) * su, (vmin - mv) * sv), ((umax + mu) * su, (vmin - mv) * sv),
                   ((umax + mu) * su, (vmax + mv) * sv), ((umin - mu) * su, (vmax + mv) * sv)]
        self._tri = Delaunay(corners)
        self._sizes = [math.nan] * 4
        self._sources = [CORNER] * 4
        # per corner: (normalised distance, index) of its nearest sizing vertex
        self._corner_best = [(math.inf, -1)] * 4
        self._array_cache = None
        self._gradient = None
        self._uniform = None

    def _to_plane(self, u, v):
        """The scaled plane's point of the uv point (u, v)."""
        su, sv = self._scale
        return u * su, v * sv

    def _to_plane_rows(self, uv):
        """:meth:`_to_plane` of (m, 2) uv rows."""
        su, sv = self._scale
        if su == 1.0 and sv == 1.0:
            return uv
        return uv * np.array([su, sv])

    # ------------------------------------------------------------ validation
    @staticmethod
    def _check_method(method):
        if method not in METHODS:
            raise ValueError("interpolation must be one of %s, got %r" % (METHODS, method))
        return method

    def _check_point(self, u, v):
        umin, umax, vmin, vmax = self.bounds
        tu, tv = self._tol
        if not (math.isfinite(u) and math.isfinite(v)):
            raise ValueError("uv point (%r, %r) is not finite" % (u, v))
        if not (umin - tu <= u <= umax + tu and vmin - tv <= v <= vmax + tv):
            raise ValueError("uv point (%r, %r) is outside the background mesh "
                             "bounds %r" % (u, v, self.bounds))

    def _check_points(self, uv):
        uv = np.asarray(uv, dtype=float)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise ValueError("uv must have shape (m, 2), got %s" % (uv.shape,))
        if not np.all(np.isfinite(uv)):
            raise ValueError("uv contains NaN or inf")
        umin, umax, vmin, vmax = self.bounds
        tu, tv = self._tol
        out = ((uv[:, 0] < umin - tu) | (uv[:, 0] > umax + tu)
               | (uv[:, 1] < vmin - tv) | (uv[:, 1] > vmax + tv))
        if out.any():
            k = int(np.nonzero(out)[0][0])
            raise ValueError("%d uv point(s) outside the background mesh bounds %r, "
                             "first (%r, %r)" % (out.sum(), self.bounds, uv[k, 0], uv[k, 1]))
        return uv

    def _require_vertices(self):
        if len(self._sizes) == 4:
            raise ValueError("the background mesh has no sizing vertex yet")

    # ------------------------------------------------------------ vertices
    def _update_corners(self, u, v, i):
        """Vertex i at (u, v) is new: a corner it is nearer to than the
        corner's nearest vertex so far takes vertex i's size."""
        du, dv = self._extent
        for k in range(4):
            cu, cv = self._tri._x[k], self._tri._y[k]
            d = math.hypot((u - cu) / du, (v - cv) / dv)
            if d < self._corner_best[k][0]:
                self._corner_best[k] = (d, i)
                self._sizes[k] = self._sizes[i]

    def _changed(self):
        self._array_cache = None
        self._gradient = None
        self._uniform = None

    def _uniform_size(self):
        """The one size every vertex carries (corners included), or None.
        Every interpolant here is a convex combination of vertex sizes, so
        the sizing function is that size everywhere inside the bounds.
        Sizes within UNIFORM_TOL (relative) of each other count as one (a
        closed edge's segments, equal up to round-off: the sphere's seam),
        and the function is then the largest of them."""
        h = getattr(self, "_uniform", None)
        if h is None:
            s = self._sizes
            hi = max(s)
            h = self._uniform = hi if len(s) > 4 and hi - min(s) <= UNIFORM_TOL * hi else False
        return h if h is not False else None

    def _add(self, u, v, size, source, cavity=None):
        """Insert or merge; returns (index, changed): changed is False when
        (u, v) is an existing vertex whose size is already <= ``size``."""
        try:
            i = self._tri.insert(u, v, cavity=cavity)
        except DuplicatePointError as exc:
            i = exc.vertex
            if i < 4:
                raise ValueError("a sizing vertex cannot sit on a corner node")
            if not size < self._sizes[i]:
                return i, False
            self._sizes[i] = size
            # the invariant: a corner's size is its nearest vertex's
            for k in range(4):
                if self._corner_best[k][1] == i:
                    self._sizes[k] = size
            self._changed()
            return i, True
        self._sizes.append(size)
        self._sources.append(str(source))
        self._update_corners(u, v, i)
        self._changed()
        return i, True

    def add_vertex(self, u, v, size, source="boundary"):
        """Insert a sizing vertex at uv (u, v) with target ``size`` (world).

        Returns its index.  A vertex at exactly the same uv as an existing
        one keeps the smaller of the two sizes (and so do the corners whose
        nearest vertex it is) and returns the existing index.
        """
        u, v, size = float(u), float(v), _check_size(size)
        self._check_point(u, v)
        return self._add(*self._to_plane(u, v), size, source)[0]

    def _weights_and_cavity(self, u, v, method):
        """Weights at the scaled point (u, v) and, for the natural method, the
        cavity to reuse."""
        tri = self._tri
        if method == "linear":
            return barycentric_weights(tri, u, v), None
        t0 = tri.locate(u, v)
        x, y = tri._x, tri._y
        for vid in tri.triangle(t0):
            if vid != GHOST and x[vid] == u and y[vid] == v:
                return ([vid], [1.0]), None
        if _on_hull_edge(tri, t0, u, v):
            return _barycentric(tri, t0, u, v), None
        cav, boundary = tri._cavity_with_boundary(t0, u, v)
        return sibson_from_cavity(tri, u, v, cav, boundary), cav

    def _interpolate(self, weights):
        ids, w = weights
        sizes = self._sizes
        return math.fsum(sizes[i] * wi for i, wi in zip(ids, w))

    def would_change(self, u, v, size, epsilon=0.05):
        """The paper's insertion test at uv (u, v) for a proposed ``size``.

        True when the currently interpolated size differs from ``size`` by
        more than ``epsilon * size`` (and always while the mesh is empty).
        The paper: the vertex "is only inserted if the interpolated element
        size at the new vertex is different by more than a predefined
        percentage, epsilon, from the new element size, d_i": the
        percentage is of the new size d_i.
        """
        return self._decide(float(u), float(v), _check_size(size), epsilon)[0]

    def _decide(self, u, v, size, epsilon):
        """(change, cavity) at the uv point (u, v); the cavity, in the scaled
        plane, is for the insertion to reuse."""
        if not (0.0 <= float(epsilon) < 1.0):
            raise ValueError("epsilon must be in [0, 1), got %r" % (epsilon,))
        self._check_point(u, v)
        if len(self._sizes) == 4:
            return True, None
        weights, cav = self._weights_and_cavity(*self._to_plane(u, v), self._method)
        current = self._interpolate(weights)
        return abs(current - size) > epsilon * size, cav

    def insert_if_changes(self, u, v, size, epsilon=0.05, source="boundary"):
        """Insert a sizing vertex only if it changes the size by > epsilon
        (:meth:`would_change`).

        The cavity found for the interpolation is reused for the insertion,
        as the paper suggests.  Returns True when a vertex was inserted or
        an existing vertex at (u, v) got the smaller ``size``; False when
        nothing changed (the test failed, or the vertex at (u, v) already
        has a size <= ``size``).
        """
        u, v, size = float(u), float(v), _check_size(size)
        change, cav = self._decide(u, v, size, epsilon)
        if not change:
            return False
        return self._add(*self._to_plane(u, v), size, source, cavity=cav)[1]

    def insert_many_if_changes(self, uv, sizes, epsilon=0.05, source="boundary",
                               current=None):
        """:meth:`insert_if_changes` on each (uv[k], sizes[k]) in turn (uv,
        world sizes); returns the (m,) bool mask of what it returned.

        The same decisions in the same order, but the interpolated size each
        test needs is taken from one batched query over all the points
        (``current``: those sizes, when the caller has just computed them on
        this mesh), and recomputed exactly only for the points an earlier
        insertion may have changed: those inside a circumcircle of a
        triangle the insertion removed or created, or of a triangle around a
        vertex whose size changed (a corner node taking a new nearest
        vertex's size, a merged vertex).  Elsewhere the natural neighbors,
        their positions and their sizes are the same.  Most proposals of a
        source are rejected, so this saves a point location, cavity and
        Sibson sum per rejected proposal.  Values may differ from the
        one-at-a-time path by rounding only (a batched sum in another
        order); ``epsilon = 0``, where rounding decides, takes that path.
        The points must lie strictly inside the corner nodes' hull
        (any point within the bounds does).  ``source``: one string, or one
        per point.
        """
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        sizes = np.asarray(sizes, dtype=float).reshape(-1)
        if len(sizes) != len(uv):
            raise ValueError("need one size per uv point")
        m = len(uv)
        out = np.zeros(m, dtype=bool)
        if not (0.0 <= float(epsilon) < 1.0):
            raise ValueError("epsilon must be in [0, 1), got %r" % (epsilon,))
        if m == 0:
            return out
        sz = [_check_size(s) for s in sizes.tolist()]
        srcs = [str(source)] * m if isinstance(source, str) else [str(x) for x in source]
        if len(srcs) != m:
            raise ValueError("need one source per uv point (or one for all)")
        uv = self._check_points(uv)
        uvl = uv.tolist()
        # epsilon = 0 decides on rounding noise (a proposal equal to the
        # size before): there only the one-at-a-time path gives its answers
        if self._method != "natural" or len(self._sizes) == 4 or m < BATCH_MIN or epsilon == 0:
            for k in range(m):
                out[k] = self.insert_if_changes(uvl[k][0], uvl[k][1], sz[k], epsilon, srcs[k])
            return out
        eps = float(epsilon)
        if current is None:
            cur = self.sizes_at(uv).tolist()
        else:
            cur = np.asarray(current, dtype=float).reshape(-1).tolist()
            if len(cur) != m:
                raise ValueError("current must give one size per uv point")
        dirty = [False] * m
        xy = self._to_plane_rows(uv)     # the scaled plane, where circles live
        xyl = xy.tolist()
        su = np.argsort(xy[:, 0], kind="stable")
        us = xy[su, 0]
        vs = xy[su, 1]
        du, dv = self._extent
        slack = 1e-9 * max(du, dv)
        tri = self._tri
        for k in range(m):
            u, v = uvl[k]
            size = sz[k]
            if dirty[k]:
                change, cav = self._decide(u, v, size, eps)
            else:
                change, cav = abs(cur[k] - size) > eps * size, None
            if not change:
                continue
            u, v = xyl[k]
            edges = None
            if cav is not None:
                edges = tri.cavity_boundary(cav)
            else:
                t0 = tri.locate(u, v)
                simple = not tri.is_ghost(t0) and not _on_hull_edge(tri, t0, u, v)
                if simple:
                    x, y = tri._x, tri._y
                    simple = not any(vid != GHOST and x[vid] == u and y[vid] == v
                                     for vid in tri.triangle(t0))
                if simple:
                    cav, edges = tri._cavity_with_boundary(t0, u, v)
            disks = [] if cav is None else [self._disks(cav, edges, u, v)]
            n_before = len(self._sizes)
            corners = self._sizes[:4]
            i, changed = self._add(u, v, size, srcs[k], cavity=cav)
            out[k] = changed
            if not changed:
                continue
            # vertices whose size changed: corners, or the merged vertex
            for w in range(4):
                if self._sizes[w] != corners[w]:
                    disks.append(self._vertex_disks(w))
            if i < n_before:
                disks.append(self._vertex_disks(i))
            elif cav is None:
                disks.append(None)     # inserted through another path: be safe
            if any(dk is None for dk in disks):
                # a change that may reach anywhere: refresh the rest at once
                if k + 1 < m:
                    cur[k + 1:] = self.sizes_at(uv[k + 1:]).tolist()
                    dirty[k + 1:] = [False] * (m - k - 1)
                continue
            disks = [dk for dk in disks if len(dk[0])]
            if not disks:
                continue
            cx = np.concatenate([dk[0] for dk in disks])
            cy = np.concatenate([dk[1] for dk in disks])
            r = np.concatenate([dk[2] for dk in disks]) * (1.0 + 1e-6) + slack
            a = int(np.searchsorted(us, float((cx - r).min()), side="left"))
            b = int(np.searchsorted(us, float((cx + r).max()), side="right"))
            if a >= b:
                continue
            qu, qv = us[a:b, None], vs[a:b, None]
            hit = (((qu - cx) ** 2 + (qv - cy) ** 2) <= r * r).any(axis=1)
            for j in su[a:b][hit].tolist():
                dirty[j] = True
        return out

    def _circles(self, pts):
        """(cx, cy, r) of the circumcircles of rows (ax, ay, bx, by, cx, cy);
        None when one is degenerate."""
        if not pts:
            z = np.zeros(0)
            return z, z, z
        p = np.array(pts)
        ax, ay = p[:, 0], p[:, 1]
        bx, by = p[:, 2] - ax, p[:, 3] - ay
        cx, cy = p[:, 4] - ax, p[:, 5] - ay
        d = 2.0 * (bx * cy - by * cx)
        if not np.all(d != 0.0):
            return None
        lb = bx * bx + by * by
        lc = cx * cx + cy * cy
        ox = (cy * lb - by * lc) / d
        oy = (bx * lc - cx * lb) / d
        r = np.hypot(ox, oy)
        if not np.all(np.isfinite(r)):
            return None
        return ax + ox, ay + oy, r

    def _disks(self, cav, edges, px, py):
        """Circumcircles (cx, cy, r) of the cavity's finite triangles and of
        the fan that replaces them around (px, py), or None (degenerate).
        Ghost triangles are left out: they conflict only with points on or
        outside the hull."""
        tv, x, y = self._tri._tv, self._tri._x, self._tri._y
        pts = []
        for t in cav:
            a, b, c = tv[3 * t], tv[3 * t + 1], tv[3 * t + 2]
            if c != GHOST:
                pts.append((x[a], y[a], x[b], y[b], x[c], y[c]))
        for e in edges:
            e0, e1 = e[0], e[1]
            if e0 != GHOST and e1 != GHOST:
                pts.append((x[e0], y[e0], x[e1], y[e1], px, py))
        return self._circles(pts)

    def _vertex_disks(self, w):
        """Circumcircles of the finite triangles around vertex w (the
        region where w is a natural neighbor), or None when the walk
        around it fails."""
        tri = self._tri
        tv, tn, x, y = tri._tv, tri._tn, tri._x, tri._y
        t0 = tri._vt[w]
        if t0 < 0:
            return None
        pts = []
        t = t0
        for _ in range(len(tv)):
            b3 = 3 * t
            if tv[b3] == w:
                j = 0
            elif tv[b3 + 1] == w:
                j = 1
            elif tv[b3 + 2] == w:
                j = 2
            else:
                return None
            a, b, c = tv[b3], tv[b3 + 1], tv[b3 + 2]
            if a != GHOST and b != GHOST and c != GHOST:
                pts.append((x[a], y[a], x[b], y[b], x[c], y[c]))
            t = tn[b3 + (j + 1) % 3]
            if t == t0:
                return self._circles(pts)
        return None

    # ------------------------------------------------------------ the sizing function
    def size_at(self, u, v, method=None):
        """Target element size (world length) at the uv point (u, v)."""
        method = self._method if method is None else self._check_method(method)
        u, v = float(u), float(v)
        self._check_point(u, v)
        self._require_vertices()
        h = self._uniform_size()
        if h is not None:
            return h
        u, v = self._to_plane(u, v)
        if method == "linear":
            weights = barycentric_weights(self._tri, u, v)
        else:
            g = self._gradient
            if g is not None and g.version == self._tri._version:
                # a mesh that stopped changing (a face being meshed)
                fast = g.value(u, v)
                if fast is not None:
                    return fast
            fast = sibson_value_static(self._tri, u, v, self._sizes)
            if fast is not None:
                return fast
            weights = sibson_weights(self._tri, u, v)
        return self._interpolate(weights)

    def size_and_gradient(self, u, v):
        """``(size, d size/du, d size/dv)`` of the natural-neighbor sizing
        function at the uv point (u, v) (size in world length, derivatives per
        uv unit), or None where it has no gradient: at a sizing vertex (the
        interpolant is only continuous there) or on a degenerate query.  A
        uniform function (every vertex the same size) is (size, 0, 0)
        everywhere.

        Meant for a background mesh that no longer changes (a face being
        meshed): the first call after a change precomputes per-triangle
        terms, about the cost of a few hundred queries.  Always natural
        neighbor, whatever the default method.
        """
        u, v = float(u), float(v)
        self._check_point(u, v)
        self._require_vertices()
        h = self._uniform_size()
        if h is not None:
            # constant: no cavity to walk (a sphere's seam-only background
            # mesh is a strip whose circumcircles hold hundreds of triangles)
            return h, 0.0, 0.0
        g = self._gradient
        if g is None or g.version != self._tri._version:
            g = self._gradient = SibsonGradient(self._tri, self._sizes)
        r = g(*self._to_plane(u, v))
        su, sv = self._scale
        if r is None or (su == 1.0 and sv == 1.0):
            return r
        return r[0], r[1] * su, r[2] * sv

    def clamp(self, uv):
        """(m, 2) uv points moved onto the bounds where they lie outside
        (for callers whose points may stray a hair off the box, such as
        points on a boundary loop or edge midpoints)."""
        umin, umax, vmin, vmax = self.bounds
        return np.clip(np.asarray(uv, dtype=float), (umin, vmin), (umax, vmax))

    def sizes_at(self, uv, method=None):
        """Target sizes (world lengths) at (m, 2) uv points, vectorised."""
        method = self._method if method is None else self._check_method(method)
        uv = self._check_points(uv)
        self._require_vertices()
        h = self._uniform_size()
        if h is not None:
            # one size at every vertex (the two spheres' faces: their 576
            # curvature proposals took a third of each face's build)
            return np.full(len(uv), h)
        return interpolate_batch(self._tri, self._to_plane_rows(uv), self.sizes, method)

    __call__ = size_at

    # ------------------------------------------------------------ export
    @property
    def interpolation(self):
        """The default interpolation method, "natural" or "linear"."""
        return self._method

    @property
    def scale(self):
        """(su, sv): the scaled plane's factors (see the class text)."""
        return self._scale

    @property
    def triangulation(self):
        """The underlying :class:`~sizingwb.core.delaunay.Delaunay`, in the
        scaled plane (its points are ``points * scale``)."""
        return self._tri

    def _arrays(self):
        if self._array_cache is None:
            self._array_cache = (np.asarray(self._sizes, dtype=float),
                                 np.asarray(self._sources, dtype=object))
        return self._array_cache

    @property
    def points(self):
        """(n, 2) uv positions of all vertices, the four corners first."""
        su, sv = self._scale
        if su == 1.0 and sv == 1.0:
            return self._tri.points
        return self._tri.points / np.array([su, sv])

    @property
    def sizes(self):
        """(n,) target sizes (world lengths) of all vertices."""
        return self._arrays()[0]

    @property
    def sources(self):
        """(n,) rule that placed each vertex ("corner", "boundary", ...)."""
        return self._arrays()[1]

    @property
    def triangles(self):
        """(m, 3) background triangles (counter-clockwise, in uv)."""
        return self._tri.triangles

    def __len__(self):
        """Number of sizing vertices, corners excluded."""
        return len(self._sizes) - 4
