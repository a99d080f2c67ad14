"""A lazily built, error-controlled cache of the sizing function over uv.

The frontal mesher asks for the target size (a world length) at about four
uv points per inserted point.  An exact natural-neighbor query walks the
background mesh and sums over its cavity, which on a background mesh made of
boundary sites only (long, skinny triangles) costs about 100 us in Python:
the sizing function then dominates the meshing time.  This cache answers
most queries from a tree over the uv box instead, in a couple of
microseconds, and sends the others to the exact function.  Positions are
uv; sizes, and every length compared with a size, are world lengths.

Leaves and error control
    A leaf is a uv rectangle whose four corners hold the exact size and its
    exact gradient (``size_grad``).  It is accepted only when

    * the estimated error of ``exp(bilinear(log h))`` is at most ``tol``
      (relative: ``|log h_cache - log h| <= log(1 + tol)``).  The estimate
      compares the exact derivatives at the corners with the secants of the
      bilinear interpolant: along an edge, the cubic Hermite curve through
      the end values and derivatives leaves the secant by at most
      ``4/27 (|p| + |q|)`` (``p``, ``q`` the end derivatives minus the
      secant's slope, times the edge length); the estimate is the worst u
      edge plus the worst v edge.  A kink or a steep change near a corner
      shows up as a derivative that disagrees with the secant, which value
      checks at midpoints miss.  Near a sizing site that does not fit the
      corners (below), a profile may bend at one point: each edge is then
      bounded by where its two end tangents meet, up to 1.7x more;
    * its longer side, in WORLD length with the surface metric
      (``sqrt(E) du`` and ``sqrt(G) dv`` at the corners), is at most
      ``max_leaf`` times the smallest corner size;
    * every sizing site (background vertex) in its closed box is reproduced
      within ``tol`` by the bilinear interpolant, and caps the rectangle at
      ``site_leaf`` times its size; sites just outside (within ``RING`` of
      the sides) must fit the nearest corner's first-order Taylor model
      within ``tol`` (a cone there could hide a bend between the corners);
      with sites further out but within half the larger uv side, the
      patch must match the exact size at the centre within ``tol``.

    Inside an accepted leaf the cache returns the Coons patch of the four
    Hermite edge curves (the bilinear interpolant plus each edge's Hermite
    deviation, blended across), in log h, kept within the corners' range
    like the bilinear interpolant (so a plateau of equal sizes stays exact).
    Its error is normally several times below the estimate: the plate's
    mean error is 2e-4, the 1:200 layer's 3e-5.

    A node that fails is split in two across the axis that needs it more
    (the larger error or world side): a four-way split costs the same five
    new corners as two such splits, and one axis often suffices (radial
    grading, a layer along a wall).  Corners are shared through one table of
    exact values keyed by integer lattice coordinates, so a refinement costs
    about one new exact evaluation per new rectangle.

Exact fallback
    A node becomes EXACT (every query inside goes to ``size``, the exact
    function) when it fails the checks although its sides are already about
    ``min_leaf`` times its size (a steep boundary layer), when the error
    estimate predicts leaves that small, when a corner has no gradient and
    it cannot be split further, and when a corner lies outside the domain
    (``outside``) once it is no larger than the sizes nearby (no query comes
    from outside, and inside a hole, an empty region of the background mesh
    crossed by huge circumcircles, exact evaluations are the most
    expensive).  Queries outside the box go to ``size`` too.

Laziness
    Nothing is evaluated up front: a node is examined the first time a query
    lands in it, and only the node holding the query is refined (its
    sibling waits for its own queries).  The root is a grid of cells of
    about ``max_leaf * hmax`` (world), so the tree is shallow.

Sites and small features
    Sibson's interpolant is smooth except at the sites (only C0 there), so a
    site is where a small feature hides.  A site inside a rectangle is a
    check point (its exact size is known for free) and caps the rectangle at
    ``site_leaf`` times its size: a size-0.01 site in a size-1 region lives
    in a leaf of at most 0.02 that must reproduce 0.01 at the site, and its
    cone is refined by the gradient test around it.  Leaving sites out of
    interpolated leaves altogether would refine every boundary site (where
    the sizing vertices sit) down to the exact fallback: on the benchmark
    plate, 550 boundary sites, several thousand more exact evaluations.

The interpolant is continuous inside a leaf; across leaves of different
levels it may jump by up to about ``tol`` (hanging corners).
"""

import math

import numpy as np

__all__ = ["SizeCache", "DEFAULT_TOL", "OutsideRaster"]

#: Default relative tolerance of the cached sizes (see the module text).
DEFAULT_TOL = 0.01

UNBUILT, SPLIT, LEAF, EXACT = 0, 1, 2, 3
#: Sites within this fraction of a node's larger uv side count as near it.
NEAR = 0.5
#: Near sites within this fraction of the node's sides (per axis) must fit
#: the nearest corner's Taylor model; the others make a would-be leaf check
#: its centre.  The Taylor test refused most of a surface of revolution's
#: leaves (OCC8842's cone: 19 700 of 26 200 queries exact) for sites up to
#: a side away whose cones never reached them; the centre value, one exact
#: evaluation, cut that to 700 with the same accuracy (the largest error
#: over every cached query 1.2 % either way).
RING = 0.1
#: Lattice levels beyond isotropic refinement to min_leaf, for nodes split
#: along one axis only.
EXTRA_DEPTH = 3
#: A node with a corner outside the domain answers exactly once its longer
#: world side is at most this times the smallest size of the sites near it.
OUTSIDE_LEAF = 1.0
#: A would-be leaf whose uv sides differ by more than this ratio is split
#: across the longer one (see SizeCache._build).
STRETCHED = 8.0
_C427 = 4.0 / 27.0
_NO_LEAF = (1.0, 0.0, 1.0, 0.0)  # an empty box: the fast path never matches


def _edge_error(p, q, kinked):
    """Largest deviation from the secant along an edge whose end
    derivatives differ from it by p (start) and -q (end), all in units of
    the secant's rise over the edge.

    A smooth profile is estimated by the cubic Hermite curve through the
    end data: at most 4/27 (|p| + |q|).  Near a cone (``kinked``) the
    profile may bend at one point: a convex or concave profile stays under
    its two end tangents, which meet p q / (p + q) off the secant; that is
    up to 1.7 times more."""
    e = _C427 * (abs(p) + abs(q))
    if kinked and p * q > 0.0:
        t = p * q / (p + q)
        if t < 0.0:
            t = -t
        if t > e:
            return t
    return e


class SizeCache:
    """Callable ``cache(u, v) -> size`` (world length) at a uv point.

    ``size(u, v)``: the exact sizing function (world length), used for the
    fallback; the cache never changes what it returns.  ``size_grad(u, v)``:
    ``(h, dh/du, dh/dv)`` exactly, or None where there is no gradient (at a
    site).  ``bounds = (umin, umax, vmin, vmax)``: the uv box cached;
    queries outside it go to ``size``.  ``metric(u, v) -> (E, F, G)``: the
    first fundamental form, None when uv is world.  ``sites``: iterable of
    ``(u, v, h)`` (uv and size of the points where the function is not
    smooth), or None.  ``site_scale = (su, sv)``: the plane the sites'
    natural neighbors live in, (su u, sv v) (the background mesh's
    ``scale``; default (1, 1), uv itself): what is near a node, and what is
    long in it, is measured there.  ``tol``, ``max_leaf``, ``min_leaf``, ``site_leaf``:
    see the module text (sizes relative, lengths in world units).
    ``hmax``/``hmin``: the largest/smallest size expected (world), for the
    root grid and the depth; by default from the sites, else from a few
    exact queries.
    """

    def __init__(self, size, size_grad, bounds, *, metric=None, sites=None,
                 tol=DEFAULT_TOL, max_leaf=8.0, min_leaf=0.5, site_leaf=2.0,
                 hmax=None, hmin=None, max_base=64, max_depth=24, outside=None,
                 site_scale=None):
        umin, umax, vmin, vmax = (float(b) for b in bounds)
        if not (umax > umin and vmax > vmin):
            raise ValueError(f"degenerate uv bounds {bounds!r}")
        if not (0.0 < tol < 1.0):
            raise ValueError(f"tol must be in (0, 1), got {tol!r}")
        if not (0.0 < min_leaf < max_leaf):
            raise ValueError("need 0 < min_leaf < max_leaf")
        self.size = size
        self.size_grad = size_grad
        self.outside = outside
        self.bounds = (umin, umax, vmin, vmax)
        self.metric = metric
        ssu, ssv = (1.0, 1.0) if site_scale is None else (float(x) for x in site_scale)
        if not (ssu > 0.0 and ssv > 0.0 and math.isfinite(ssu) and math.isfinite(ssv)):
            raise ValueError(f"site_scale must be two positive numbers, got {site_scale!r}")
        self._ss = (ssu, ssv)
        self.tol = tol
        self._ltol = math.log1p(tol)
        self.max_leaf = float(max_leaf)
        self.min_leaf = float(min_leaf)
        self.site_leaf = float(site_leaf)
        self.outside_leaf = OUTSIDE_LEAF
        eu, ev = 1e-9 * (umax - umin), 1e-9 * (vmax - vmin)
        site_list = []
        if sites is not None:
            for su, sv, sh in sites:
                su, sv, sh = float(su), float(sv), float(sh)
                if (umin - eu <= su <= umax + eu and vmin - ev <= sv <= vmax + ev
                        and sh > 0.0):
                    site_list.append((su, sv, sh, math.log(sh)))
        if hmax is None or hmin is None:
            hs = [s[2] for s in site_list]
            if not hs:
                hs = [float(size(umin + (umax - umin) * a, vmin + (vmax - vmin) * b))
                      for a in (0.25, 0.5, 0.75) for b in (0.25, 0.5, 0.75)]
            hmax = max(hs) if hmax is None else float(hmax)
            hmin = min(hs) if hmin is None else float(hmin)
        if not (0.0 < hmin <= hmax < math.inf):
            raise ValueError(f"bad size range hmin={hmin!r}, hmax={hmax!r}")
        # root grid: cells of about max_leaf * hmax in world length
        wu, wv = self._world_extent()
        cell = self.max_leaf * hmax
        nbu = min(max_base, max(1, math.ceil(wu / cell)))
        nbv = min(max_base, max(1, math.ceil(wv / cell)))
        depth = 1
        base_w = max(wu / nbu, wv / nbv)
        while base_w / (1 << depth) > 0.5 * self.min_leaf * hmin and depth < max_depth:
            depth += 1
        depth = min(depth + EXTRA_DEPTH, max_depth)   # room for one-axis splits
        self.nbu, self.nbv, self.depth = nbu, nbv, depth
        self._fu = (umax - umin) / (nbu << depth)   # uv step of the finest lattice
        self._fv = (vmax - vmin) / (nbv << depth)
        self._ibu = nbu / (umax - umin)
        self._ibv = nbv / (vmax - vmin)
        self._kstride = (nbv << depth) + 1
        nb = nbu * nbv
        self._kind = [UNBUILT] * nb
        self._child = [0] * nb          # first child id (SPLIT) or leaf data (LEAF)
        self._mu = [0.0] * nb
        self._mv = [0.0] * nb
        self._info = [(i << depth, j << depth, 0, 0) for j in range(nbv) for i in range(nbu)]
        self._all_sites = site_list
        self._sites = [None] * nb       # sites near the node (see _near), lazily
        self._eps = (eu, ev)
        self._lattice = {}
        self._geo = {}
        self._last = _NO_LEAF
        self._hmin = hmin
        self.n_grad = 0        # exact value + gradient evaluations (corners)
        self.n_center = 0      # exact values at would-be leaves' centres
        self.n_fallback = 0    # queries answered by the exact function
        self.n_leaves = 0
        self.n_exact_nodes = 0

    # ------------------------------------------------------------ geometry
    def _metric_at(self, u, v):
        if self.metric is None:
            return 1.0, 1.0
        e, _, g = self.metric(u, v)
        return math.sqrt(e if e > 0.0 else 0.0), math.sqrt(g if g > 0.0 else 0.0)

    def _world_extent(self):
        """Longest world length of a u line and of a v line over the box
        (trapezoid sums of sqrt(E) du and sqrt(G) dv on a 9 x 9 sample)."""
        umin, umax, vmin, vmax = self.bounds
        n = 9
        us = [umin + (umax - umin) * k / (n - 1) for k in range(n)]
        vs = [vmin + (vmax - vmin) * k / (n - 1) for k in range(n)]
        m = [[self._metric_at(u, v) for u in us] for v in vs]
        du, dv = (umax - umin) / (n - 1), (vmax - vmin) / (n - 1)
        wu = max(sum(0.5 * (row[k][0] + row[k + 1][0]) * du for k in range(n - 1))
                 for row in m)
        wv = max(sum(0.5 * (m[k][i][1] + m[k + 1][i][1]) * dv for k in range(n - 1))
                 for i in range(n))
        return wu, wv

    def _point(self, I, J):
        """(u, v, sqrt E, sqrt G, outside) at lattice point (I, J), kept:
        the geometry a node needs before any exact evaluation."""
        key = I * self._kstride + J
        p = self._geo.get(key)
        if p is None:
            umin, umax, vmin, vmax = self.bounds
            u = umin + I * self._fu
            v = vmin + J * self._fv
            if u > umax:
                u = umax
            if v > vmax:
                v = vmax
            se, sg = self._metric_at(u, v)
            out = self.outside is not None and bool(self.outside(u, v))
            p = self._geo[key] = (u, v, se, sg, out)
        return p

    def _corner(self, I, J):
        """(log h, dlog h/du, dlog h/dv) at lattice point (I, J), or None
        where the exact function has no gradient."""
        key = I * self._kstride + J
        lat = self._lattice
        if key in lat:
            return lat[key]
        u, v = self._point(I, J)[:2]
        self.n_grad += 1
        r = self.size_grad(u, v)
        out = None
        if r is not None:
            h, hu, hv = r
            if h > 0.0 and math.isfinite(h) and math.isfinite(hu) and math.isfinite(hv):
                out = (math.log(h), hu / h, hv / h)
        lat[key] = out
        return out

    # ------------------------------------------------------------ building
    def _near(self, sites, u0, v0, du, dv):
        """The sites within the box expanded by NEAR x its larger side on
        every side, measured in the plane of ``site_scale`` (isotropic
        there, where the natural-neighbor interpolant lives: a site's cone
        has the scale of its distance)."""
        ssu, ssv = self._ss
        r = NEAR * max(du * ssu, dv * ssv)
        ru, rv = r / ssu, r / ssv
        a, b, c, d = u0 - ru, u0 + du + ru, v0 - rv, v0 + dv + rv
        out = [s for s in sites if a <= s[0] <= b and c <= s[1] <= d]
        return out or None

    def _split(self, node, axis, sites):
        """Split ``node`` in two across ``axis`` (0: at its u midpoint, 1: at
        its v midpoint).  The children sit at offsets 0 and 1 (u) or 0 and
        2 (v) from the first child, so that one lookup formula,
        ``first + (u >= mu) + 2 (v >= mv)``, serves both (the unused split
        coordinate is +inf); the other two slots are never reached."""
        I0, J0, lu, lv = self._info[node]
        depth = self.depth
        nu, nv = 1 << (depth - lu), 1 << (depth - lv)
        kind = self._kind
        first = len(kind)
        umin, vmin = self.bounds[0], self.bounds[2]
        fu, fv = self._fu, self._fv
        kind[node] = SPLIT
        self._child[node] = first
        if axis == 0:
            nu >>= 1
            self._mu[node] = umin + (I0 + nu) * fu
            self._mv[node] = math.inf
            kids = ((I0, J0), (I0 + nu, J0), None, None)
            lu += 1
        else:
            nv >>= 1
            self._mu[node] = math.inf
            self._mv[node] = vmin + (J0 + nv) * fv
            kids = ((I0, J0), None, (I0, J0 + nv), None)
            lv += 1
        for kid in kids:
            kind.append(UNBUILT)
            self._child.append(0)
            self._mu.append(0.0)
            self._mv.append(0.0)
            if kid is None:
                self._info.append(None)
                self._sites.append(None)
                continue
            I, J = kid
            self._info.append((I, J, lu, lv))
            self._sites.append(
                self._near(sites, umin + I * fu, vmin + J * fv, nu * fu, nv * fv)
                if sites else None)

    def _exact(self, node):
        self._kind[node] = EXACT
        self.n_exact_nodes += 1

    def _refine(self, node, need_u, need_v, sites):
        """Split across the axis that needs it more (a larger error or world
        side), or the other one when that axis is at the finest lattice;
        EXACT when neither can be split."""
        _, _, lu, lv = self._info[node]
        can_u, can_v = lu < self.depth, lv < self.depth
        if can_u and (need_u >= need_v or not can_v):
            self._split(node, 0, sites)
        elif can_v:
            self._split(node, 1, sites)
        else:
            self._exact(node)

    def _build(self, node):
        """Decide what ``node`` is: a leaf, split, or exact (module text)."""
        I0, J0, lu, lv = self._info[node]
        depth = self.depth
        nu, nv = 1 << (depth - lu), 1 << (depth - lv)
        umin, vmin = self.bounds[0], self.bounds[2]
        du, dv = nu * self._fu, nv * self._fv
        u0, v0 = umin + I0 * self._fu, vmin + J0 * self._fv
        if lu == 0 and lv == 0:
            self._sites[node] = self._near(self._all_sites, u0, v0, du, dv)
        near = self._sites[node]
        sites = None
        if near:
            eu, ev = self._eps
            u1, v1 = u0 + du, v0 + dv
            sites = [s for s in near
                     if u0 - eu <= s[0] <= u1 + eu and v0 - ev <= s[1] <= v1 + ev]
        min_leaf = self.min_leaf
        pt = self._point
        p00, p10 = pt(I0, J0), pt(I0 + nu, J0)
        p01, p11 = pt(I0, J0 + nv), pt(I0 + nu, J0 + nv)
        wu = max(p00[2], p10[2], p01[2], p11[2]) * du     # world sides
        wv = max(p00[3], p10[3], p01[3], p11[3]) * dv
        if sites:
            hs = min(s[2] for s in sites)
            if max(wu, wv) > self.site_leaf * hs:
                if wu * wv <= (min_leaf * hs) ** 2:
                    self._exact(node)
                else:
                    self._refine(node, wu, wv, near)
                return
        if p00[4] or p10[4] or p01[4] or p11[4]:
            # a corner outside the domain: no query comes from there, and
            # its exact evaluation may be the most expensive of all (a hole
            # is an empty region of the background mesh, crossed by huge
            # circumcircles).  Split without evaluating anything while the
            # node is larger than the sizes nearby, then answer exactly.
            href = min(s[2] for s in near) if near else self._hmin
            if max(wu, wv) <= self.outside_leaf * href:
                self._exact(node)
            else:
                self._refine(node, wu, wv, near)
            return
        corner = self._corner
        c00 = corner(I0, J0)
        c10 = corner(I0 + nu, J0)
        c01 = corner(I0, J0 + nv)
        c11 = corner(I0 + nu, J0 + nv)
        if c00 is None or c10 is None or c01 is None or c11 is None:
            self._refine(node, wu, wv, near)
            return
        f00, f10, f01, f11 = c00[0], c10[0], c01[0], c11[0]
        hmin = math.exp(min(f00, f10, f01, f11))
        a, b, c, d = f00, f10 - f00, f01 - f00, f11 - f10 - f01 + f00
        ltol = self._ltol
        # sites: inside, the leaf must reproduce a site's own size; just
        # outside (within RING of the sides), the first-order Taylor model
        # of the nearest corner must reach it (a site that does not fit
        # marks a cone whose kink may hide between the corners); further
        # out, a would-be leaf checks its centre instead (below)
        esite = 0.0
        far = False
        if near:
            lo_r, hi_r = -RING, 1.0 + RING
            for su, sv, _, lh in near:
                s = (su - u0) / du
                t = (sv - v0) / dv
                if -1e-9 <= s <= 1.0 + 1e-9 and -1e-9 <= t <= 1.0 + 1e-9:
                    e = abs(lh - (a + b * s + t * (c + d * s)))
                elif lo_r <= s <= hi_r and lo_r <= t <= hi_r:
                    cc = (c00 if t < 0.5 else c01) if s < 0.5 else (c10 if t < 0.5 else c11)
                    e = abs(lh - (cc[0] + cc[1] * (su - u0 - (s >= 0.5) * du)
                                  + cc[2] * (sv - v0 - (t >= 0.5) * dv)))
                else:
                    far = True
                    continue
                if e > esite:
                    esite = e
        # edge estimates (log h): p = a - m and q = m - b, the corner
        # derivatives against the secant, times the edge length
        kinked = esite > 0.25 * ltol
        m = f10 - f00
        pb, qb = c00[1] * du - m, m - c10[1] * du
        m = f11 - f01
        pt, qt = c01[1] * du - m, m - c11[1] * du
        m = f01 - f00
        pl, ql = c00[2] * dv - m, m - c01[2] * dv
        m = f11 - f10
        pr, qr = c10[2] * dv - m, m - c11[2] * dv
        eb = _edge_error(pb, qb, kinked)
        et = _edge_error(pt, qt, kinked)
        el = _edge_error(pl, ql, kinked)
        er = _edge_error(pr, qr, kinked)
        e_u = eb if eb > et else et
        e_v = el if el > er else er
        err = e_u + e_v
        if esite > err:
            err = esite
        cap = self.max_leaf * hmin
        # a leaf long in uv across a side that is short in world (a strip
        # face, v across it) spans much of the uv plane where the
        # natural-neighbor interpolant lives: between corners that agree it
        # may rise and fall where neither corner's gradient looks
        # (CrankArm's BSpline Face40, a leaf 1/64 x 1 in uv: up to 0.156
        # inside, corners 0.139), so it is split across its long uv side
        # until its uv sides are within STRETCHED of each other (a leaf
        # long in uv and in world, a cone's, is left alone: the uv plane
        # and the world agree on what is far there).  Only while that side
        # can still split: splitting the other would stretch it further.
        pu, pv = du * self._ss[0], dv * self._ss[1]     # the sites' plane
        if err <= ltol and ((pu > STRETCHED * pv and wu < wv and lu < depth)
                            or (pv > STRETCHED * pu and wv < wu and lv < depth)):
            self._refine(node, du, dv, near)
            return
        if far and err <= ltol and wu <= cap and wv <= cap:
            # a site's cone near the leaf bends the function inside it where
            # the edge estimates do not look: the centre, where the patch is
            # furthest from its edges, must match the exact size
            x = (a + 0.5 * b + 0.5 * (c + 0.5 * d)
                 + 0.25 * (pb + 0.5 * (qb - pb) + 0.5 * (pt - pb + 0.5 * (qt - pt - qb + pb)))
                 + 0.25 * (pl + 0.5 * (ql - pl) + 0.5 * (pr - pl + 0.5 * (qr - pr - ql + pl))))
            lo, hi = min(f00, f10, f01, f11), max(f00, f10, f01, f11)
            x = lo if x < lo else (hi if x > hi else x)
            self.n_center += 1
            e = abs(x - math.log(self.size(u0 + 0.5 * du, v0 + 0.5 * dv)))
            if e > err:
                err = esite = e
        if err <= ltol and wu <= cap and wv <= cap:
            # Coons patch of the four cubic Hermite edge curves: the bilinear
            # interpolant plus, along each edge x in [0, 1], its Hermite
            # deviation x (1 - x) (p (1 - x) + q x), blended across
            self._kind[node] = LEAF
            self._child[node] = (u0, u0 + du, v0, v0 + dv, 1.0 / du, 1.0 / dv, a, b, c, d,
                                 pb, qb - pb, pt - pb, qt - pt - qb + pb,
                                 pl, ql - pl, pr - pl, qr - pr - ql + pl,
                                 min(f00, f10, f01, f11), max(f00, f10, f01, f11))
            self.n_leaves += 1
            return
        side = math.sqrt(wu * wv)
        if side <= min_leaf * hmin:
            self._exact(node)
            return
        if err > ltol:
            # each split across an axis cuts that axis' estimate about 4x:
            # if the leaves would end up below min_leaf x size (geometric
            # mean of the sides), answer this node exactly now
            levels = min(math.ceil(0.5 * math.log2(err / ltol)), 60)
            one_axis = esite <= e_u + e_v and (e_u > 3.0 * e_v or e_v > 3.0 * e_u)
            shrink = 2.0 ** (0.5 * levels if one_axis else levels)
            if side < min_leaf * hmin * shrink:
                self._exact(node)
                return
        if esite > e_u + e_v:
            # a site that does not fit: close in on it across the longer side
            need_u, need_v = wu, wv
        else:
            need_u = max(e_u / ltol, wu / cap)
            need_v = max(e_v / ltol, wv / cap)
        self._refine(node, need_u, need_v, near)

    # ------------------------------------------------------------ queries
    def __call__(self, u, v):
        """Target size (world length) at the uv point (u, v)."""
        L = self._last
        if L[0] <= u <= L[1] and L[2] <= v <= L[3]:
            s = (u - L[0]) * L[4]
            t = (v - L[2]) * L[5]
            x = (L[6] + s * L[7] + t * (L[8] + s * L[9])
                 + s * (1.0 - s) * (L[10] + s * L[11] + t * (L[12] + s * L[13]))
                 + t * (1.0 - t) * (L[14] + t * L[15] + s * (L[16] + t * L[17])))
            # within the corners' range, like the bilinear interpolant
            return math.exp(L[18] if x < L[18] else (L[19] if x > L[19] else x))
        umin, umax, vmin, vmax = self.bounds
        if not (umin <= u <= umax and vmin <= v <= vmax):
            self.n_fallback += 1
            return self.size(u, v)
        i = int((u - umin) * self._ibu)
        if i >= self.nbu:
            i = self.nbu - 1
        j = int((v - vmin) * self._ibv)
        if j >= self.nbv:
            j = self.nbv - 1
        node = j * self.nbu + i
        kind, child, mu, mv = self._kind, self._child, self._mu, self._mv
        while True:
            k = kind[node]
            if k == SPLIT:
                node = child[node] + (u >= mu[node]) + 2 * (v >= mv[node])
            elif k == LEAF:
                L = self._last = child[node]
                s = (u - L[0]) * L[4]
                t = (v - L[2]) * L[5]
                x = (L[6] + s * L[7] + t * (L[8] + s * L[9])
                     + s * (1.0 - s) * (L[10] + s * L[11] + t * (L[12] + s * L[13]))
                     + t * (1.0 - t) * (L[14] + t * L[15] + s * (L[16] + t * L[17])))
                # within the corners' range, like the bilinear interpolant
                return math.exp(L[18] if x < L[18] else (L[19] if x > L[19] else x))
            elif k == EXACT:
                self.n_fallback += 1
                return self.size(u, v)
            else:
                self._build(node)

    def stats(self):
        """Counters: exact gradient evaluations, fallback queries, leaves,
        exact nodes, nodes."""
        return dict(cache_exact_grad=self.n_grad, cache_fallback=self.n_fallback,
                    cache_center=self.n_center,
                    cache_leaves=self.n_leaves, cache_exact_nodes=self.n_exact_nodes,
                    cache_nodes=len(self._kind))


class OutsideRaster:
    """``raster(u, v)`` is True where the uv point is outside the domain
    bounded by ``loops`` (list of (k, 2) closed uv polygons: the outer loop
    and its holes, even-odd rule) by more than ``1e-6`` of the box extent;
    points on or next to the boundary are inside.

    A grid of at most ``max_cells`` per axis over ``bounds`` classifies
    cells by their centres (one numpy scanline per row); the cells a
    boundary segment passes through, and their neighbors, are decided per
    point: distance to the segments listed for the cell, then a ray cast
    over the segments of the row.  The resolution decides the speed, never
    the answer: 128 per axis builds 5x faster than 1024 on CrankArm's faces
    (0.27 s to 0.055 s for the model) with queries as fast (the cache asks
    about one lattice point per node).
    """

    def __init__(self, loops, bounds, max_cells=128):
        umin, umax, vmin, vmax = (float(b) for b in bounds)
        segs = []
        for lp in loops:
            a = np.asarray(lp, dtype=float)
            segs.append(np.column_stack([a, np.roll(a, -1, axis=0)]))
        seg = np.concatenate(segs)
        x0, y0, x1, y1 = seg.T
        length = np.hypot(x1 - x0, y1 - y0)
        cell = max(0.5 * float(np.min(length[length > 0])) if np.any(length > 0) else 0.0,
                   (umax - umin) / max_cells, (vmax - vmin) / max_cells)
        nu = max(1, min(max_cells, int(math.ceil((umax - umin) / cell))))
        nv = max(1, min(max_cells, int(math.ceil((vmax - vmin) / cell))))
        self.bounds = (umin, umax, vmin, vmax)
        self.nu, self.nv = nu, nv
        self._iu, self._iv = nu / (umax - umin), nv / (vmax - vmin)
        self._eps = 1e-6 * max(umax - umin, vmax - vmin)
        uc = umin + (np.arange(nu) + 0.5) / self._iu
        vc = vmin + (np.arange(nv) + 0.5) / self._iv
        lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
        # even-odd: centres with an odd number of crossings at or left of
        # them, all rows at once: each (segment, row) crossing toggles the
        # centres from the first one at or right of it onwards
        ja = np.searchsorted(vc, lo, side="left")     # rows with lo <= y < hi
        jb = np.searchsorted(vc, hi, side="left")
        cnt = np.maximum(jb - ja, 0)
        cs = np.repeat(np.arange(len(seg)), cnt)
        rj = np.arange(len(cs)) - np.repeat(np.cumsum(cnt) - cnt, cnt) + ja[cs]
        y = vc[rj]
        xc = x0[cs] + (y - y0[cs]) * (x1[cs] - x0[cs]) / (y1[cs] - y0[cs])
        toggle = np.zeros((nv, nu + 1), dtype=np.int64)
        np.add.at(toggle, (rj, np.searchsorted(uc, xc, side="left")), 1)
        inside = (np.cumsum(toggle[:, :nu], axis=1) % 2) == 1
        # boundary band: cells touched by a segment (sampled at half a cell)
        # and their neighbors, each with the segments that touched it
        n = np.maximum(1, np.ceil(length / (0.5 * cell)).astype(int))
        sid = np.repeat(np.arange(len(seg)), n + 1)
        start = np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
        t = (np.arange(len(sid)) - start) / n[sid]
        iu = np.clip(((x0[sid] + t * (x1 - x0)[sid] - umin) * self._iu).astype(int), 0, nu - 1)
        iv = np.clip(((y0[sid] + t * (y1 - y0)[sid] - vmin) * self._iv).astype(int), 0, nv - 1)
        cu, cv, cs = [], [], []
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                cu.append(iu + di)
                cv.append(iv + dj)
                cs.append(sid)
        cu, cv, cs = np.concatenate(cu), np.concatenate(cv), np.concatenate(cs)
        ok = (cu >= 0) & (cu < nu) & (cv >= 0) & (cv < nv)
        key = np.unique((cv[ok] * nu + cu[ok]).astype(np.int64) * len(seg) + cs[ok])
        cells, segids = key // len(seg), key % len(seg)
        first = np.flatnonzero(np.r_[True, cells[1:] != cells[:-1]])
        ids = segids.tolist()
        ends = first[1:].tolist() + [len(ids)]
        near = {c: ids[a:b] for c, a, b in zip(cells[first].tolist(), first.tolist(), ends)}
        state = np.where(inside, 0, 1).ravel()            # 0 inside, 1 outside
        state[cells[first]] = 2                            # decide per point
        state = state.tolist()
        self._state = state
        self._near = near
        self._seg = seg.tolist()
        rows = [[] for _ in range(nv)]
        j0 = np.clip(((lo - vmin) * self._iv).astype(int), 0, nv - 1)
        j1 = np.clip(((hi - vmin) * self._iv).astype(int), 0, nv - 1)
        for k, (a, b) in enumerate(zip(j0.tolist(), j1.tolist())):
            if lo[k] < hi[k]:
                for j in range(a, b + 1):
                    rows[j].append(k)
        self._rows = rows

    def cell_states(self):
        """(nv, nu) int8 array over the grid (row j: the j-th cell along v,
        column i along u; cell (i, j) is [umin + i du, umin + (i + 1) du] x
        [vmin + j dv, ...] with du = (umax - umin) / nu): 0 where the whole
        cell is inside, 1 where it is outside, 2 where its points must be
        decided one by one (the cells a loop segment touches, and their
        neighbors)."""
        return np.asarray(self._state, dtype=np.int8).reshape(self.nv, self.nu)

    def __call__(self, u, v):
        umin, umax, vmin, vmax = self.bounds
        if not (umin <= u <= umax and vmin <= v <= vmax):
            return True
        i = int((u - umin) * self._iu)
        j = int((v - vmin) * self._iv)
        if i >= self.nu:
            i = self.nu - 1
        if j >= self.nv:
            j = self.nv - 1
        c = j * self.nu + i
        st = self._state[c]
        if st < 2:
            return st == 1
        seg, eps2 = self._seg, self._eps * self._eps
        for k in self._near[c]:
            x0, y0, x1, y1 = seg[k]
            ex, ey = x1 - x0, y1 - y0
            ll = ex * ex + ey * ey
            t = ((u - x0) * ex + (v - y0) * ey) / ll if ll > 0.0 else 0.0
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            dx, dy = x0 + t * ex - u, y0 + t * ey - v
            if dx * dx + dy * dy <= eps2:
                return False                  # on the boundary
        crossings = 0
        for k in self._rows[j]:
            x0, y0, x1, y1 = seg[k]
            if (y0 <= v < y1) or (y1 <= v < y0):
                if x0 + (v - y0) * (x1 - x0) / (y1 - y0) > u:
                    crossings += 1
        return crossings % 2 == 0
