"""Frontal-Delaunay point insertion in the surface metric (Rebay 1993 style).

Start: the constrained Delaunay triangulation (uv) of the fixed boundary
nodes. Every triangle is classified by the ratio of its circumradius, measured
in the metric, to the circumradius of the equilateral triangle of the target
size: ``ratio = sqrt(3) R_M / h`` (1 for a perfect element). Triangles with
ratio below ``limit`` are *done*; the others *wait*. A waiting triangle with a
*front* edge (a boundary segment or an edge shared with a done triangle) is
*active*. Active triangles sit in a priority queue ordered first by size bin
(smallest sizes first, the paper's advice for large transitions) and within a
bin by ratio (worst first). The front edge of the popped triangle gets a new
point on its metric bisector, placed like Rebay's point so that the new
element has the target size but stays inside the circumcircle of the popped
triangle. The target size is a weighted harmonic mean of the sizing function
at the front edge's end points, at the new point and at the new element's
centroid, so small regions are not missed under large elements. The point is
inserted (split + Lawson flips with the metric empty-circle test) unless it
falls outside the domain or too near an existing vertex or a boundary segment
(measured in the metric); then the popped triangle is marked done instead.
Periodic faces (``seams`` given): the lattice should grow from the seam, so
that it meets itself across the seam in world; grown from the other
boundaries as well, its rows reach the seam's fixed nodes out of step and
leave a line of poor elements on both sides of it. So every vertex carries a
lineage: 1 for the nodes of the other boundary segments and for the points
inserted from fronts that touch them, 0 otherwise. The other segments still
give their first row in the normal order (the elements on a boundary are best
made from it), but a front edge with a lineage-1 end is *late*: it waits
behind every other front of its size bin (the queue key is size bin, late,
ratio). The seam's lattice then sweeps the face and the mismatch is confined
to two rows along the other boundaries, as in Gmsh's mesh of a cylinder.
When the caller gives the surface map, each point is first moved (two Newton
steps) to where its world point has the height over the world front edge that
the metric placement meant, so the lattice does not drift where the metric
varies.

Termination: each pop either inserts a point (at most ``max_points``) or
marks one triangle done for good; a triangle only returns to the queue when an
insertion rebuilt it. The triangulation is valid after every step, so there is
never a leftover polygon to close.
"""

import heapq
import math

import numpy as np

from .kernel import clearly_ccw

__all__ = ["FrontalMesher"]

_SQRT3 = math.sqrt(3.0)
_NEXT = (1, 2, 0)
_PREV = (2, 0, 1)

WAIT, ACTIVE, DONE, OUTSIDE = 0, 1, 2, 3

#: Nearest vertex distance (x the size) that refuses a refinement point.
REFINE_NEAR = 0.5
#: The final pass's spanning-angle split (``_refine_spanning``) is refused
#: by a vertex nearer than this times the split edge's world length.
SPANNING_NEAR = 0.25

#: A sizing vertex inside a triangle overrides the sampled size queries
#: (vertices, centroid) when it asks for less than 1 / SITE_MISS of what
#: they found: the queries then missed a small-size region.  Nearer sizes
#: are the sizing function's own variation, which the queries follow.
SITE_MISS = 2.0


class FrontalMesher:
    """State of one frontal-Delaunay run on a ``TriMesh`` (see module text).

    ``mesh``: TriMesh whose first ``nfixed`` vertices are the boundary nodes
    and whose constrained edges are the boundary segments. ``inside``: per
    triangle 1 inside the domain. ``size``: scalar sizing function (world
    length). ``grid``: MetricGrid. ``H``: list of sizes at the existing
    vertices. ``poles``: set of (min, max) vertex pairs that are pole
    segments. ``seams``: set of (min, max) vertex pairs that are seam
    segments (a periodic face cut open): when given, fronts grown from the
    other boundary segments wait (see the module text). ``d1``: optional
    scalar surface map ``d1(u, v) -> (xyz, xu, xv)``; when given, front
    points are corrected onto their world position (see ``_world_apex``).
    """

    def __init__(self, mesh, inside, size, grid, H, poles=(), limit=1.3,
                 min_dist=0.7, min_bnd_dist=0.55, bin_ratio=1.5,
                 max_points=None, growth=None, refine_limit=1.5,
                 final_limit=1.3, d1=None, seams=(), sites=None, spanning=None):
        self.m = mesh
        # (normal, phi, min_size): the final pass's spanning-angle check
        # (see _refine_spanning); normal batched uv (m, 2) -> (m, 3), phi
        # radians, min_size world
        self.spanning = spanning
        self.sites = _Sites(sites) if sites is not None and len(sites) else None
        self._on_boundary = None   # see _boundary_uv
        self.H = H
        self.poles = set(poles)
        # Lineage per vertex (None without seams): 1 for the nodes of the
        # boundary segments that are not seams or poles and for the points
        # inserted from fronts with a lineage-1 end (see the module text).
        self.L = None
        seams = set(seams)
        if seams:
            L = [1] * len(H)
            for a, b in list(seams) + list(self.poles):
                L[a] = L[b] = 0
            self.L = L
        self.seams_and_poles = seams | self.poles
        self.d1 = d1
        self._world = {}
        self._centroid = None  # (a, b, h): see _advance and classify
        self.size = size
        self.grid = grid
        self.limit = limit
        self.min_dist = min_dist
        self.min_bnd_dist = min_bnd_dist
        self.inv_log_bin = 1.0 / math.log(bin_ratio)
        self.max_points = max_points
        self.growth = growth
        self.refine_limit = refine_limit
        self.final_limit = final_limit
        nt = mesh.ntri
        self.ST = [DONE if inside[t] else OUTSIDE for t in range(nt)]
        self.VER = [0] * nt
        self.heap = []
        self.stats = dict(inserted=0, rejected_outside=0, rejected_near=0,
                          rejected_edge=0, pops=0, flips=0, size_calls=0)

    # ------------------------------------------------------------ helpers
    def _size(self, u, v):
        h = self.size(u, v)
        self.stats["size_calls"] += 1
        if not (h > 0.0 and h < math.inf):
            raise ValueError(f"size({u!r}, {v!r}) returned {h!r}; the sizing "
                             "function must be finite and > 0")
        return float(h)

    def _ratio(self, t):
        """(ratio, h) of triangle t: sqrt(3) * metric circumradius / size."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        k = 3 * t
        a, b, c = T[k], T[k + 1], T[k + 2]
        ME, MF, MG, H = m.ME, m.MF, m.MG, self.H
        e = (ME[a] + ME[b] + ME[c]) * (1.0 / 3.0)
        f = (MF[a] + MF[b] + MF[c]) * (1.0 / 3.0)
        g = (MG[a] + MG[b] + MG[c]) * (1.0 / 3.0)
        ax, ay = U[a], V[a]
        x1, y1 = U[b] - ax, V[b] - ay
        x2, y2 = U[c] - ax, V[c] - ay
        x3, y3 = x2 - x1, y2 - y1
        l1 = e * x1 * x1 + 2.0 * f * x1 * y1 + g * y1 * y1
        l2 = e * x2 * x2 + 2.0 * f * x2 * y2 + g * y2 * y2
        l3 = e * x3 * x3 + 2.0 * f * x3 * y3 + g * y3 * y3
        det = e * g - f * f
        area2 = (x1 * y2 - x2 * y1) * math.sqrt(det if det > 0.0 else 0.0)
        h = 3.0 / (1.0 / H[a] + 1.0 / H[b] + 1.0 / H[c])
        if area2 <= 0.0:
            return math.inf, h
        # R = l1 l2 l3 / (4 A) with lengths; area2 = 2 A
        r = math.sqrt(l1 * l2 * l3) / (2.0 * area2)
        return _SQRT3 * r / h, h

    def classify(self, t, centroid=None):
        """Set ST[t] to DONE or WAIT from its ratio (:meth:`_ratio`); the
        centroid size is queried only for a triangle that would otherwise be
        done. Returns DONE, or (ratio, h) of a waiting triangle.  (The ratio
        is computed inline: this runs for every triangle an insertion
        changes.)  ``centroid``: ((a, b, c), h), the size h known at the
        centroid of the triangle of those vertices (the front's new
        element: :meth:`_advance` asked for it), used instead of a query
        when t is that triangle."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        k = 3 * t
        a, b, c = T[k], T[k + 1], T[k + 2]
        ME, MF, MG, H = m.ME, m.MF, m.MG, self.H
        e = (ME[a] + ME[b] + ME[c]) * (1.0 / 3.0)
        f = (MF[a] + MF[b] + MF[c]) * (1.0 / 3.0)
        g = (MG[a] + MG[b] + MG[c]) * (1.0 / 3.0)
        ua, va, ub, vb, uc, vc = U[a], V[a], U[b], V[b], U[c], V[c]
        x1, y1 = ub - ua, vb - va
        x2, y2 = uc - ua, vc - va
        x3, y3 = x2 - x1, y2 - y1
        l1 = e * x1 * x1 + 2.0 * f * x1 * y1 + g * y1 * y1
        l2 = e * x2 * x2 + 2.0 * f * x2 * y2 + g * y2 * y2
        l3 = e * x3 * x3 + 2.0 * f * x3 * y3 + g * y3 * y3
        det = e * g - f * f
        ia, ib, ic = 1.0 / H[a], 1.0 / H[b], 1.0 / H[c]
        h = 3.0 / (ia + ib + ic)
        area2 = (x1 * y2 - x2 * y1) * math.sqrt(det if det > 0.0 else 0.0)
        if area2 <= 0.0:
            self.ST[t] = WAIT
            return math.inf, h
        # R = l1 l2 l3 / (4 A) with lengths; area2 = 2 A
        ratio = _SQRT3 * (math.sqrt(l1 * l2 * l3) / (2.0 * area2)) / h
        limit = self.limit
        if ratio < limit:
            if (centroid is not None and a in centroid[0] and b in centroid[0]
                    and c in centroid[0]):
                hc = centroid[1]
            else:
                hc = self._size((ua + ub + uc) / 3.0, (va + vb + vc) / 3.0)
            # weighted harmonic mean: vertices weight 1 each, centroid 3
            h2 = 6.0 / (ia + ib + ic + 3.0 / hc)
            if ratio * h / h2 < limit:
                # the sampled queries may all miss a small size: a sizing
                # vertex inside the triangle has the last word; only one
                # asking for at most ratio h / limit can (the margin covers
                # the rounding of that quotient)
                sites = self.sites
                if sites is None:
                    self.ST[t] = DONE
                    return DONE
                hs, j = sites.smallest_inside(ua, va, ub, vb, uc, vc,
                                              below=ratio * h / limit * (1.0 + 1e-9))
                if not (ratio * h / hs >= limit and
                        (SITE_MISS * hs < h2 or j in sites.missed)):
                    self.ST[t] = DONE
                    return DONE
                sites.missed.add(j)
                h2 = hs
            ratio = ratio * h / h2
            h = h2
        self.ST[t] = WAIT
        return ratio, h

    def _site_size(self, a, b, c):
        """(h, j): the smallest size h of the sizing vertices (``sites``)
        strictly inside the uv triangle of vertices a, b, c
        (counter-clockwise) and its index j; (inf, -1) when none."""
        if self.sites is None:
            return math.inf, -1
        U, V = self.m.U, self.m.V
        return self.sites.smallest_inside(U[a], V[a], U[b], V[b], U[c], V[c])

    def _refine_for_site(self, t, limit, world=None):
        """Triangle t is about to be given up (its frontal point refused)
        or the final pass found it too large, while a sizing vertex inside
        it asks for less than 1 / SITE_MISS of what the sampled queries
        found (its vertex sizes; once so, the sizing vertex is *missed* for
        good, ``_Sites.missed``): insert t's circumcenter (or its longest edge's midpoint, :meth:`_refine`)
        without asking the sizing function whether t is too large, until
        the triangle at the sizing vertex has its size.  Returns the
        changed set, or None."""
        m = self.m
        k = 3 * t
        a, b, c = m.T[k], m.T[k + 1], m.T[k + 2]
        hs, j = self._site_size(a, b, c)
        if j < 0:
            return None
        ratio, h = self._ratio(t)
        if not ratio * h / hs > limit or ratio == math.inf:
            return None
        missed = self.sites.missed
        if j not in missed:
            if not SITE_MISS * hs < h:
                return None
            missed.add(j)
        return self._refine(t, limit, (ratio * h / hs, hs), world, force=True)

    def _front_edge(self, t):
        """(i, late): local index of a front edge of t (a boundary segment
        or an edge next to a done triangle), -1 if none, preferring boundary
        segments, then edges that are not late. An edge next to a done
        triangle is late when one of its ends has lineage 1 (see ``seams``
        and the module text); boundary segments never are."""
        m = self.m
        k = 3 * t
        C, N, ST = m.C, m.N, self.ST
        best = -1
        late = -1
        L = self.L
        T = m.T
        for i in range(3):
            if C[k + i]:
                return i, 0
            n = N[k + i]
            if n >= 0 and ST[n] == DONE:
                if L is not None and (L[T[k + _NEXT[i]]] or L[T[k + _PREV[i]]]):
                    late = i
                elif best < 0:
                    best = i
        if best >= 0:
            return best, 0
        return late, 1

    def activate(self, t, ratio, h):
        """Queue waiting triangle t if it has a front edge."""
        if self.L is None:
            # no lineage: a front edge is never late
            m = self.m
            if _plain_front_edge(m.C, m.N, self.ST, 3 * t) < 0:
                return
            late = 0
        else:
            i, late = self._front_edge(t)
            if i < 0:
                return
        self.ST[t] = ACTIVE
        b = int(math.floor(math.log(h) * self.inv_log_bin))
        heapq.heappush(self.heap, (b, late, -ratio, self.VER[t], t))

    def adopt(self):
        """Give a state to the triangles and vertices that another pass
        (the optimiser's edge splits) added to the mesh, so that the front
        stays usable on it."""
        for t in range(len(self.ST), self.m.ntri):
            self._touch(t)
        L = self.L
        if L is not None and len(L) < len(self.m.U):
            L.extend([0] * (len(self.m.U) - len(L)))

    def _touch(self, t):
        VER = self.VER
        if t >= len(VER):
            VER.extend([0] * (t + 1 - len(VER)))
            self.ST.extend([WAIT] * (t + 1 - len(self.ST)))
        VER[t] += 1

    # ------------------------------------------------------------- the run
    def start(self):
        """Classify the initial triangles and queue the active ones."""
        ST = self.ST
        waiting = []
        for t in range(self.m.ntri):
            if ST[t] == OUTSIDE:
                continue
            r = self.classify(t)
            if r != DONE:
                waiting.append((t, r))
        for t, (ratio, h) in waiting:
            self.activate(t, ratio, h)

    def run(self):
        """Insert points until no triangle is active. Returns stats dict."""
        self.start()
        heap = self.heap
        ST, VER = self.ST, self.VER
        stats = self.stats
        max_points = self.max_points
        L, C, N = self.L, self.m.C, self.m.N
        while heap:
            _, _, _, ver, t = heapq.heappop(heap)
            if ST[t] != ACTIVE or VER[t] != ver:
                continue
            stats["pops"] += 1
            if L is None:
                i = _plain_front_edge(C, N, ST, 3 * t)
            else:
                i = self._front_edge(t)[0]
            if i < 0:
                ST[t] = WAIT
                continue
            if max_points is not None and stats["inserted"] >= max_points:
                self._mark_done(t)
                continue
            changed = self._advance(t, i)
            if changed is None and self.refine_limit is not None:
                changed = self._refine(t, self.refine_limit)
            if changed is None and self.sites is not None:
                changed = self._refine_for_site(t, self.limit)
            if changed is None:
                self._mark_done(t)
            elif t not in changed and ST[t] == ACTIVE:
                r = self.classify(t)
                if r != DONE:
                    self.activate(t, r[0], r[1])
        return stats

    def _mark_done(self, t):
        self.ST[t] = DONE
        self.VER[t] += 1
        m = self.m
        k = 3 * t
        for i in range(3):
            n = m.N[k + i]
            if n >= 0 and self.ST[n] == WAIT:
                r = self._ratio(n)
                self.activate(n, r[0], r[1])

    def _place(self, t, i, h):
        """Point on the metric bisector of the front edge i of t (Rebay)."""
        m = self.m
        T, U, V = m.T, m.U, m.V
        k = 3 * t
        a, b, c = T[k + _NEXT[i]], T[k + _PREV[i]], T[k + i]
        ME, MF, MG = m.ME, m.MF, m.MG
        e = 0.5 * (ME[a] + ME[b])
        f = 0.5 * (MF[a] + MF[b])
        g = 0.5 * (MG[a] + MG[b])
        au, av = U[a], V[a]
        eu, ev = U[b] - au, V[b] - av
        mu, mv = au + 0.5 * eu, av + 0.5 * ev
        if (min(a, b), max(a, b)) in self.poles:
            # Pole segment: zero world length. Step off it along the uv
            # normal by the equilateral height, measured in the metric.
            nu, nv = -ev, eu
            ln = math.sqrt(e * nu * nu + 2.0 * f * nu * nv + g * nv * nv)
            d = 0.5 * _SQRT3 * h / ln
            return mu + d * nu, mv + d * nv
        al = e * eu + f * ev
        be = f * eu + g * ev
        l2 = eu * al + ev * be
        det = e * g - f * f
        if l2 <= 0.0 or det <= 0.0:
            return None
        s = 1.0 / math.sqrt(det * l2)
        nu, nv = -be * s, al * s  # unit metric normal, left of a -> b
        p = 0.5 * math.sqrt(l2)
        # third vertex in (along, normal) metric coordinates about the midpoint
        cu, cv = U[c] - mu, V[c] - mv
        yc = (e * cu + f * cv) * nu + (f * cu + g * cv) * nv
        xc = (cu * al + cv * be) / math.sqrt(l2)
        rho = h / _SQRT3
        if p > h:
            # A front edge much longer than the target (a coarse fixed
            # boundary): step in by the target height so that the interior
            # still gets refined; the element on the long edge is the best
            # the fixed boundary allows.
            d = 0.5 * _SQRT3 * h
            if yc > 0.0:
                q = (xc * xc + yc * yc - p * p) / (2.0 * yc)
                top = q + math.sqrt(p * p + q * q)  # far side of t's circumcircle
                if d > 0.9 * top:
                    d = 0.9 * top
            return mu + d * nu, mv + d * nv
        if rho < p:
            rho = p
        if yc > 0.0:
            q = (xc * xc + yc * yc - p * p) / (2.0 * yc)
            if q > 0.0:
                lim = (p * p + q * q) / (2.0 * q)
                if rho > lim:
                    rho = lim
        d = rho + math.sqrt(max(rho * rho - p * p, 0.0))
        return mu + d * nu, mv + d * nv

    def _advance(self, t, i):
        """Try to insert the point for front edge i of t.

        Returns the set of triangles changed, or None when rejected."""
        m = self.m
        T, U, V, H = m.T, m.U, m.V, self.H
        k = 3 * t
        a, b = T[k + _NEXT[i]], T[k + _PREV[i]]
        ha, hb = H[a], H[b]
        h0 = 2.0 / (1.0 / ha + 1.0 / hb)
        hcap = math.inf
        if self.growth is not None:
            e = 0.5 * (m.ME[a] + m.ME[b])
            f = 0.5 * (m.MF[a] + m.MF[b])
            g = 0.5 * (m.MG[a] + m.MG[b])
            du, dv = U[b] - U[a], V[b] - V[a]
            la = math.sqrt(max(e * du * du + 2 * f * du * dv + g * dv * dv, 0.0))
            if (min(a, b), max(a, b)) not in self.poles:
                hcap = self.growth * la
                if hcap < h0:
                    h0 = hcap
        x = self._place(t, i, h0)
        if x is None:
            return None
        hx = self._size(x[0], x[1])
        hc = self._size((U[a] + U[b] + x[0]) / 3.0, (V[a] + V[b] + x[1]) / 3.0)
        x_hc = x
        # weighted harmonic mean: edge ends 1 each, new point 1, centroid 2
        h = 5.0 / (1.0 / ha + 1.0 / hb + 1.0 / hx + 2.0 / hc)
        if h > hcap:
            h = hcap
        if abs(h - h0) > 0.1 * h0:
            x = self._place(t, i, h)
            if x is None:
                return None
            hx = self._size(x[0], x[1])
        if self.d1 is not None:
            x = self._world_apex(a, b, x)
        xu, xv = x
        s, code = m.locate(xu, xv, t, state=self.ST, wall=OUTSIDE)
        if code < 0:
            self.stats["rejected_outside"] += 1
            return None
        if code > 0 and m.C[3 * s + code - 1]:
            self.stats["rejected_edge"] += 1
            return None
        E, F, G = self.grid.at(xu, xv)
        # The near test uses the mean of the element size and the size at
        # the new point: where the size grows fast across the front (a
        # boundary layer's transition) the new row is spaced for its own
        # height, not copied from the finer row below. The size at the new
        # point alone (max) coarsens too eagerly and leaves slivers.
        hn = 0.5 * (h + min(hx, hcap))
        if self._too_close(s, xu, xv, E, F, G, hn):
            self.stats["rejected_near"] += 1
            return None
        if code > 0:
            # on an interior edge: both triangles must become valid
            j = code - 1
            if not self._edge_split_ok(s, j, xu, xv):
                self.stats["rejected_edge"] += 1
                return None
        lin = 0
        L = self.L
        if L is not None:
            if m.C[k + i]:
                lin = 0 if ((min(a, b), max(a, b)) in self.seams_and_poles) else 1
            else:
                lin = L[a] | L[b]
        # the new element on the front edge has its centroid where hc was
        # asked (unless the point moved since): classify reuses it
        self._centroid = (a, b, hc) if x is x_hc else None
        # under the gradation cap the new vertex carries the capped size, so
        # the next layer grows from it by at most ``growth``
        return self._insert(s, code, xu, xv, E, F, G, min(hx, hcap), lin)

    def _insert(self, s, code, xu, xv, E, F, G, hx, lineage=0):
        """Insert (xu, xv) found in triangle s (``code`` 0: inside, k > 0:
        on edge k - 1), carrying size hx (and ``lineage``, see ``L``);
        legalise, reclassify and requeue the changed triangles. Returns the
        set of triangles changed."""
        m, H = self.m, self.H
        p = m.add_vertex(xu, xv, E, F, G)
        H.append(hx)
        memo = self._centroid
        self._centroid = None
        if memo is not None:
            memo = ((memo[0], memo[1], p), memo[2])
        if self.L is not None:
            self.L.append(lineage)
        if code == 0:
            tris = m.split(s, p)
        else:
            tris = m.split_edge(s, code - 1, p)
            self.stats["edge_splits"] = self.stats.get("edge_splits", 0) + 1
        VER, ST = self.VER, self.ST
        grow = len(m.T) // 3 - len(VER)
        if grow > 0:
            VER.extend([0] * grow)
            ST.extend([WAIT] * grow)
        for tt in tris:
            VER[tt] += 1
        changed = set(tris)
        # in each new triangle p is local vertex 2, except the second and
        # fourth of an edge split, where it is 1 (``split``, ``split_edge``)
        if code == 0:
            stack = [(tt, 2) for tt in tris]
        else:
            stack = [(tt, 2 if n % 2 == 0 else 1) for n, tt in enumerate(tris)]
        self.stats["flips"] += m.legalize(p, stack, metric=True, changed=changed)
        self.stats["inserted"] += 1
        for tt in changed:
            VER[tt] += 1
        classify, activate = self.classify, self.activate
        waiting = []
        for tt in changed:
            r = classify(tt, memo)
            if r != DONE:
                waiting.append((tt, r))
        for tt, (ratio, hh) in waiting:
            activate(tt, ratio, hh)
        # neighbors of new done triangles may have become active
        N = m.N
        for tt in changed:
            if ST[tt] != DONE:
                continue
            kk = 3 * tt
            for n in (N[kk], N[kk + 1], N[kk + 2]):
                if n >= 0 and ST[n] == WAIT and n not in changed:
                    r = self._ratio(n)
                    activate(n, r[0], r[1])
        return changed

    def inside_flags(self):
        """bytearray: 1 for each triangle in the domain, 0 outside."""
        return bytearray(0 if s == OUTSIDE else 1 for s in self.ST)

    def refine_all(self, inside, xyz=None, passes=3):
        """After optimisation (which moves vertices for shape, not size):
        insert the circumcenter of every domain triangle still larger than
        ``final_limit`` (see :meth:`_refine`), for up to ``passes`` sweeps.
        With ``xyz`` (the batched uv -> world map) the circumradius is the
        world triangle's, exact where the metric grid is not (near poles).
        Vertex sizes are those computed at insertion (smoothing moves
        vertices by a fraction of an edge). Returns the number inserted."""
        limit = self.final_limit
        if limit is None:
            return 0
        m = self.m
        ST, VER = self.ST, self.VER
        for t, flag in enumerate(inside):
            if t < len(ST):
                ST[t] = DONE if flag else OUTSIDE
        count = 0
        for _ in range(passes):
            world = None
            big = []
            if xyz is None:
                for t in range(m.ntri):
                    if ST[t] != OUTSIDE:
                        r = self._ratio(t)
                        if r[0] > limit:
                            big.append((t, VER[t], r))
            else:
                p = np.asarray(xyz(np.column_stack([m.U, m.V])), dtype=float)
                world = (p[:, 0].tolist(), p[:, 1].tolist(), p[:, 2].tolist())
                ratio, h = _world_ratios(m, self.H, p)
                for t in np.nonzero(ratio > limit)[0].tolist():
                    if ST[t] != OUTSIDE:
                        big.append((t, VER[t], (float(ratio[t]), float(h[t]))))
            done = 0
            if self.spanning is not None and world is not None:
                # before the size splits: p holds every vertex yet
                done += self._refine_spanning(p)
            for t, ver, r in big:
                if (self.max_points is not None and
                        self.stats["inserted"] >= self.max_points):
                    break
                if (ST[t] != OUTSIDE and VER[t] == ver and
                        self._refine(t, limit, r, world) is not None):
                    done += 1
            done += self._refine_sites(limit)
            # insertions queue their changed triangles: nothing more to run
            self.heap.clear()
            count += done
            if not done:
                break
        for t in range(m.ntri):
            if ST[t] != OUTSIDE:
                ST[t] = DONE
        return count

    def _refine_spanning(self, p):
        """The final pass's check of the spanning angle (paper, eqs. 8-9:
        the normals at the two ends of an element edge differ by at most
        phi): every unconstrained domain edge whose end normals differ by
        theta > phi is split at its uv midpoint, worst first, when its
        target size (the mean of its end sizes) is below the edge's own
        d_phi (eq. 9's r_c from those normals in eq. 8: length x sin(phi /
        2) / sin(theta / 2)).  The size targets a fraction of d_phi
        (``sources/curvature``); this bounds the tail the triangulator's
        edge spread leaves above it.  Edges whose size asks for d_phi or
        more are left (the sizing function does not follow the curvature
        there: a size set on purpose), as are the edges shorter than twice
        the sizing function's floor (``min_size``: their halves would be
        below it), the boundary segments (fixed) and ends without a normal
        (a pole).  ``p``: (n, 3) world points of the current vertices.
        Returns the number inserted."""
        normal, phi, floor = self.spanning
        m = self.m
        nv = len(p)
        nrm = np.asarray(normal(np.column_stack([m.U, m.V])), dtype=float).reshape(nv, 3)
        norm = np.linalg.norm(nrm, axis=1)
        ok = norm > 0.5
        nrm = nrm / np.where(ok, norm, 1.0)[:, None]
        T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
        inside = np.array(self.ST) != OUTSIDE
        C = np.asarray(m.C, dtype=bool).reshape(-1, 3)
        H = np.asarray(self.H, dtype=float)
        cos_phi, sin_phi2 = math.cos(phi), math.sin(0.5 * phi)
        cand = []    # (cos theta, triangle, local edge, world length)
        for j in range(3):
            a, b = T[:, _NEXT[j]], T[:, _PREV[j]]
            cos = np.einsum("ij,ij->i", nrm[a], nrm[b])
            d = p[a] - p[b]
            ln = np.sqrt(np.einsum("ij,ij->i", d, d))
            # d_phi of the edge itself: eq. 9's r_c from its end normals a
            # chord ln apart in eq. 8, ln sin(phi / 2) / sin(theta / 2)
            sin_half = np.sqrt(np.maximum(0.5 * (1.0 - cos), 0.0))
            asked = 0.5 * (H[a] + H[b]) * sin_half < ln * sin_phi2
            # each interior edge once: from the triangle with a < b
            sel = np.nonzero(inside & ~C[:, j] & ok[a] & ok[b] & (cos < cos_phi) & asked
                             & (ln > 2.0 * floor) & (a < b))[0]
            cand += [(float(cos[t]), int(t), j, float(ln[t])) for t in sel.tolist()]
        if not cand:
            return 0
        cand.sort()
        ST, VER = self.ST, self.VER
        ver = {c[1]: VER[c[1]] for c in cand}
        U, V, Tl = m.U, m.V, m.T
        done = 0
        for _, t, j, length in cand:
            if self.max_points is not None and self.stats["inserted"] >= self.max_points:
                break
            if ST[t] == OUTSIDE or VER[t] != ver[t]:
                continue
            a, b = Tl[3 * t + _NEXT[j]], Tl[3 * t + _PREV[j]]
            # the midpoint is half the edge from its ends; only a vertex much
            # nearer (a flat neighbor) refuses it
            out = self._try_point(t, 0.5 * (U[a] + U[b]), 0.5 * (V[a] + V[b]), math.inf,
                                  math.inf, self.final_limit, at=(t, j + 1), force=True,
                                  near=SPANNING_NEAR * length)
            if out:
                done += 1
                self.stats["spanning_splits"] = self.stats.get("spanning_splits", 0) + 1
        return done

    def _refine_sites(self, limit, rounds=60):
        """The final pass's check of the sizing vertices: every triangle
        that contains one and is too large for its size is refined
        (:meth:`_refine_for_site`), round after round until none is (at
        most ``rounds``: each round refines a triangle once, and the
        elements at a sizing vertex may have to shrink tenfold).  Returns
        the number of points inserted.  Edges are measured in the metric
        (the caller's world points do not cover the points it inserts)."""
        if self.sites is None:
            return 0
        m = self.m
        ST = self.ST
        # first the triangles at the sizing vertices, then the changed ones
        todo = set()
        sites = self.sites
        t = None
        # the walks must not change the mesh's own random stream (the
        # meshes without a sizing vertex to refine stay as they were)
        state = m.rng.getstate()
        # a sizing vertex at a boundary node (the background mesh's
        # boundary vertices) is never strictly inside a triangle: its walks
        # end on the boundary, often against a constrained edge, and were
        # retried from random triangles (piattello's ring faces: 10 walks a
        # site across the mesh, a third of the face's meshing time)
        on_boundary = self._boundary_uv()
        for j in sites.order:
            if (sites.u[j], sites.v[j]) in on_boundary:
                continue
            # across constrained edges: from the last site's triangle the
            # walk may have to pass a hole or the outside (it was retried
            # from random triangles: on the M6 screw's thread faces 2 000
            # walks of 220 us, 28 % of their meshing time)
            s, code = m.locate(sites.u[j], sites.v[j], t, constrained=False)
            if code < 0:
                continue
            t = s
            if code == 0 and ST[s] != OUTSIDE:
                todo.add(s)
        m.rng.setstate(state)
        done = 0
        for _ in range(rounds):
            more = 0
            changed = set()
            for t in sorted(todo):
                if self.max_points is not None and self.stats["inserted"] >= self.max_points:
                    break
                if t < m.ntri and ST[t] != OUTSIDE:
                    out = self._refine_for_site(t, limit)
                    if out is not None:
                        more += 1
                        changed |= out
            todo = changed
            # the insertions queued their changed triangles: nothing to run
            self.heap.clear()
            for tt in range(m.ntri):
                if ST[tt] != OUTSIDE:
                    ST[tt] = DONE
            done += more
            if not more:
                break
        return done

    def _boundary_uv(self):
        """The set of (u, v) of the vertices on constrained edges (the
        boundary nodes; the front never moves or splits them), kept."""
        if self._on_boundary is None:
            m = self.m
            T, C, U, V = m.T, m.C, m.U, m.V
            out = set()
            for k in range(len(C)):
                if C[k]:
                    # edge k % 3 of triangle k // 3 lies opposite its local vertex
                    b3 = k - k % 3
                    for w in (T[b3 + (k + 1) % 3], T[b3 + (k + 2) % 3]):
                        out.add((U[w], V[w]))
            self._on_boundary = out
        return self._on_boundary

    def _refine(self, t, limit, ratio_h=None, world=None, force=False):
        """Fallback for a popped triangle whose frontal point was rejected:
        when it is still much too large (ratio above ``limit``), insert
        its metric circumcenter (Delaunay refinement). The circumcircle is
        empty, so the new point is a circumradius (> 0.8 h) from every vertex;
        it is refused like a frontal point when it falls outside the domain or
        near a boundary segment. Without it, fronts that meet leave holes
        with edges up to 1.8 h. ``ratio_h``: (ratio, h) when the caller
        measured it (world); else :meth:`_ratio`. When the circumcenter is
        refused (typically next to a pole, where uv circumcenters mean
        nothing), the longest unconstrained edge (world length with
        ``world`` = (X, Y, Z) lists, else metric) is split at its uv
        midpoint instead. Returns the changed set, or None."""
        ratio, h = self._ratio(t) if ratio_h is None else ratio_h
        if not ratio > limit or ratio == math.inf:
            return None
        m = self.m
        T, U, V = m.T, m.U, m.V
        k = 3 * t
        a, b, c = T[k], T[k + 1], T[k + 2]
        e = (m.ME[a] + m.ME[b] + m.ME[c]) * (1.0 / 3.0)
        f = (m.MF[a] + m.MF[b] + m.MF[c]) * (1.0 / 3.0)
        g = (m.MG[a] + m.MG[b] + m.MG[c]) * (1.0 / 3.0)
        pu, pv = U[b] - U[a], V[b] - V[a]
        qu, qv = U[c] - U[a], V[c] - V[a]
        # x - a = y with p^T M y = |p|_M^2 / 2 and q^T M y = |q|_M^2 / 2
        a1, b1 = e * pu + f * pv, f * pu + g * pv
        a2, b2 = e * qu + f * qv, f * qu + g * qv
        r1 = 0.5 * (pu * a1 + pv * b1)
        r2 = 0.5 * (qu * a2 + qv * b2)
        det = a1 * b2 - a2 * b1
        out = None
        if det != 0.0:
            xu = U[a] + (r1 * b2 - r2 * b1) / det
            xv = V[a] + (a1 * r2 - a2 * r1) / det
            out = self._try_point(t, xu, xv, ratio, h, limit, force=force)
        if out is None:
            out = self._split_longest(t, ratio, h, limit, world, force=force)
        return out or None

    def _try_point(self, t, xu, xv, ratio, h, limit, at=None, force=False, near=None):
        """Insert the refinement point (xu, xv) of triangle t: the changed
        set; None when the point is refused (outside, on a boundary segment,
        too near a vertex); False when t is not too large after all.
        ``at``: (s, code) when the caller located it.  ``force``: (ratio, h)
        come from a sizing vertex (:meth:`_refine_for_site`): t is too
        large whatever the sizing function says near the new point.
        ``near``: the world distance within which a vertex refuses the
        point (default REFINE_NEAR times the size there)."""
        m = self.m
        if at is None:
            s, code = m.locate(xu, xv, t, state=self.ST, wall=OUTSIDE)
        else:
            s, code = at
        if code < 0 or (code > 0 and m.C[3 * s + code - 1]):
            self.stats["rejected_outside"] += 1
            return None
        hx = self._size(xu, xv)
        # judged against the mean of the vertex sizes (arithmetic) and the
        # size at the new point: across a steep gradient the harmonic vertex
        # mean of _ratio calls well-sized triangles too large
        T, H = m.T, self.H
        k = 3 * t
        hm = 0.5 * ((H[T[k]] + H[T[k + 1]] + H[T[k + 2]]) / 3.0 + hx)
        if force:
            hm = min(hm, h)
        elif not ratio * h / hm > limit:
            return False
        E, F, G = self.grid.at(xu, xv)
        # a refinement point sits a circumradius or half a long edge from
        # the vertices it serves; only much nearer vertices refuse it
        if near is None:
            near = hm * REFINE_NEAR
        if self._too_close(s, xu, xv, E, F, G, near / self.min_dist):
            self.stats["rejected_near"] += 1
            return None
        if code > 0 and not self._edge_split_ok(s, code - 1, xu, xv):
            self.stats["rejected_edge"] += 1
            return None
        self.stats["refined"] = self.stats.get("refined", 0) + 1
        return self._insert(s, code, xu, xv, E, F, G, hx)

    def _split_longest(self, t, ratio, h, limit, world, force=False):
        """Split the longest unconstrained edge of t at its uv midpoint."""
        m = self.m
        T, U, V, C = m.T, m.U, m.V, m.C
        k = 3 * t
        best, jbest = -1.0, -1
        for j in range(3):
            if C[k + j]:
                continue
            a, b = T[k + _NEXT[j]], T[k + _PREV[j]]
            if world is not None:
                X, Y, Z = world
                ln = (X[a] - X[b]) ** 2 + (Y[a] - Y[b]) ** 2 + (Z[a] - Z[b]) ** 2
            else:
                du, dv = U[b] - U[a], V[b] - V[a]
                e = 0.5 * (m.ME[a] + m.ME[b])
                f = 0.5 * (m.MF[a] + m.MF[b])
                g = 0.5 * (m.MG[a] + m.MG[b])
                ln = e * du * du + 2.0 * f * du * dv + g * dv * dv
            if ln > best:
                best, jbest = ln, j
        if jbest < 0:
            return None
        a, b = T[k + _NEXT[jbest]], T[k + _PREV[jbest]]
        xu, xv = 0.5 * (U[a] + U[b]), 0.5 * (V[a] + V[b])
        out = self._try_point(t, xu, xv, ratio, h, limit, at=(t, jbest + 1), force=force)
        return out or None

    # ------------------------------------------------ world apex correction
    def _xyz(self, v):
        """World point of vertex v (cached)."""
        p = self._world.get(v)
        if p is None:
            p = self._world[v] = self.d1(self.m.U[v], self.m.V[v])[0]
        return p

    def _world_apex(self, a, b, x):
        """Move the uv point x placed for front edge (a, b) so that its world
        point lies exactly where the placement meant it: on the plane through
        the world midpoint of a-b normal to a-b, at the world distance from
        that midpoint that x has in the edge's metric. Returns x unchanged
        for pole segments and when the move would exceed 2 % of the height.

        The placement measures in the metric of the edge's ends; where the
        metric varies (curved or unevenly parametrised surfaces) that is off
        by O(h |grad M|), a small but systematic error that lets the ideal
        lattice drift, so fronts from different places meet out of step and
        leave lines of poor elements. Two Newton steps on the world
        conditions remove it.
        """
        if (min(a, b), max(a, b)) in self.poles:
            return x
        m = self.m
        U, V, ME, MF, MG = m.U, m.V, m.ME, m.MF, m.MG
        e = 0.5 * (ME[a] + ME[b])
        f = 0.5 * (MF[a] + MF[b])
        g = 0.5 * (MG[a] + MG[b])
        x0, y0 = x
        du = x0 - 0.5 * (U[a] + U[b])
        dv = y0 - 0.5 * (V[a] + V[b])
        d2 = e * du * du + 2.0 * f * du * dv + g * dv * dv
        if not d2 > 0.0:
            return x
        pa, pb = self._xyz(a), self._xyz(b)
        mx, my, mz = (0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1]),
                      0.5 * (pa[2] + pb[2]))
        ex, ey, ez = pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2]
        u, v = x0, y0
        d1 = self.d1
        for _ in range(2):
            p, su, sv = d1(u, v)
            rx, ry, rz = p[0] - mx, p[1] - my, p[2] - mz
            f1 = rx * ex + ry * ey + rz * ez  # along the edge: 0 wanted
            f2 = rx * rx + ry * ry + rz * rz - d2  # squared height: d2 wanted
            j11 = su[0] * ex + su[1] * ey + su[2] * ez
            j12 = sv[0] * ex + sv[1] * ey + sv[2] * ez
            j21 = 2.0 * (rx * su[0] + ry * su[1] + rz * su[2])
            j22 = 2.0 * (rx * sv[0] + ry * sv[1] + rz * sv[2])
            det = j11 * j22 - j12 * j21
            if not (det != 0.0 and math.isfinite(det)):
                return x
            u -= (f1 * j22 - f2 * j12) / det
            v -= (j11 * f2 - j21 * f1) / det
        cu, cv = u - x0, v - y0
        # The correction is second order (about 0.3 % of the height on the
        # splinecage face). More than 2 % means the metric varies too much
        # across the element for the metric height to mean anything (near a
        # sphere's poles) or that Newton wandered: keep the metric point.
        if not (e * cu * cu + 2.0 * f * cu * cv + g * cv * cv <= 4e-4 * d2):
            return x
        return u, v

    def _edge_split_ok(self, s, j, xu, xv):
        """True when putting (xu, xv) on edge j of s leaves the four new
        triangles clearly counter-clockwise."""
        m = self.m
        T, N, U, V = m.T, m.N, m.U, m.V
        k = 3 * s
        u = N[k + j]
        if u < 0 or self.ST[u] == OUTSIDE:
            return False
        p0, p1, p2 = T[k + j], T[k + _NEXT[j]], T[k + _PREV[j]]
        ku = 3 * u
        i = 0 if N[ku] == s else (1 if N[ku + 1] == s else 2)
        q0 = T[ku + i]
        return (clearly_ccw(U[p0], V[p0], U[p1], V[p1], xu, xv) and
                clearly_ccw(U[p0], V[p0], xu, xv, U[p2], V[p2]) and
                clearly_ccw(U[q0], V[q0], U[p2], V[p2], xu, xv) and
                clearly_ccw(U[q0], V[q0], xu, xv, U[p1], V[p1]))

    def _too_close(self, s, xu, xv, E, F, G, h):
        """True when (xu, xv) is within min_dist*h (metric at x) of a vertex
        of s or of its neighbors, or within min_bnd_dist*h of a boundary
        segment of those triangles."""
        m = self.m
        T, N, C, U, V = m.T, m.N, m.C, m.U, m.V
        d2min = (self.min_dist * h) ** 2
        b2min = (self.min_bnd_dist * h) ** 2
        ks = 3 * s
        tris = [s, N[ks], N[ks + 1], N[ks + 2]]
        ST = self.ST
        for tt in tris:
            if tt < 0 or ST[tt] == OUTSIDE:
                continue
            k = 3 * tt
            for j in range(3):
                v = T[k + j]
                du, dv = U[v] - xu, V[v] - xv
                if E * du * du + 2.0 * F * du * dv + G * dv * dv < d2min:
                    return True
                if C[k + j]:
                    a, b = T[k + _NEXT[j]], T[k + _PREV[j]]
                    if (min(a, b), max(a, b)) in self.poles:
                        continue
                    if _seg_dist2(U[a], V[a], U[b], V[b], xu, xv, E, F, G) < b2min:
                        return True
        return False


class _Sites:
    """The sizing vertices (u, v, h) in a uniform uv bucket grid, for
    "which of them lie inside this triangle" (about one per bucket)."""

    def __init__(self, sites):
        s = np.asarray(sites, dtype=float).reshape(-1, 3)
        s = s[np.isfinite(s).all(axis=1) & (s[:, 2] > 0.0)]
        self.u, self.v, self.h = s[:, 0].tolist(), s[:, 1].tolist(), s[:, 2].tolist()
        n = len(self.h)
        self.u0, self.v0 = (float(s[:, 0].min()), float(s[:, 1].min())) if n else (0.0, 0.0)
        du = float(np.ptp(s[:, 0])) if n else 1.0
        dv = float(np.ptp(s[:, 1])) if n else 1.0
        k = max(1, int(math.sqrt(max(n, 1))))
        self.nu = k if du > 0.0 else 1
        self.nv = k if dv > 0.0 else 1
        self.su = du / self.nu if du > 0.0 else 1.0
        self.sv = dv / self.nv if dv > 0.0 else 1.0
        cells = {}
        for i in range(n):
            key = (self._iu(self.u[i]), self._iv(self.v[i]))
            cells.setdefault(key, []).append(i)
        self.cells = cells
        #: smallest size per bucket, and over all sites
        self.cmin = {key: min(self.h[i] for i in idx) for key, idx in cells.items()}
        self.hmin = min(self.h) if n else math.inf
        # bucket by bucket, snaking: consecutive sites lie close together
        #: indices of the sites the sampled queries missed (see SITE_MISS)
        self.missed = set()
        self.order = [i for a, b in sorted(cells, key=lambda c: (c[0], c[1] if c[0] % 2 == 0
                                                                   else -c[1]))
                      for i in cells[(a, b)]]

    def _iu(self, u):
        return min(self.nu - 1, max(0, int((u - self.u0) / self.su)))

    def _iv(self, v):
        return min(self.nv - 1, max(0, int((v - self.v0) / self.sv)))

    def smallest_inside(self, ax, ay, bx, by, cx, cy, below=math.inf):
        """(h, index) of the smallest site strictly inside the
        counter-clockwise triangle a, b, c (a site on an edge or a vertex
        does not count: boundary nodes are vertices), or (inf, -1).  With
        ``below``: only sites with h < below count (the caller's answer
        does not change for larger ones), so buckets whose smallest size is
        not below it are skipped."""
        if not below > self.hmin:
            return math.inf, -1
        lo_u, hi_u = min(ax, bx, cx), max(ax, bx, cx)
        lo_v, hi_v = min(ay, by, cy), max(ay, by, cy)
        if (hi_u < self.u0 or hi_v < self.v0 or lo_u > self.u0 + self.nu * self.su
                or lo_v > self.v0 + self.nv * self.sv):
            return math.inf, -1
        i0, i1 = self._iu(lo_u), self._iu(hi_u)
        j0, j1 = self._iv(lo_v), self._iv(hi_v)
        U, V, H, cells, cmin = self.u, self.v, self.h, self.cells, self.cmin
        best, which = below, -1
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                key = (i, j)
                if not cmin.get(key, math.inf) < best:
                    continue
                for k in cells[key]:
                    x, y = U[k], V[k]
                    if not (lo_u < x < hi_u and lo_v < y < hi_v) or H[k] >= best:
                        continue
                    if ((bx - ax) * (y - ay) - (by - ay) * (x - ax) > 0.0
                            and (cx - bx) * (y - by) - (cy - by) * (x - bx) > 0.0
                            and (ax - cx) * (y - cy) - (ay - cy) * (x - cx) > 0.0):
                        best, which = H[k], k
        if which < 0:
            return math.inf, -1
        return best, which


def _world_ratios(m, H, p):
    """(ratio, h) arrays over the triangles of TriMesh m like
    ``FrontalMesher._ratio``, with the world circumradius from the world
    points p (n, 3): exact where the metric grid is not (near poles). A
    degenerate world triangle gets ratio inf."""
    T = np.asarray(m.T, dtype=np.int64).reshape(-1, 3)
    a, b, c = p[T[:, 0]], p[T[:, 1]], p[T[:, 2]]
    u, v = b - a, c - a
    w = v - u
    area2 = np.linalg.norm(np.cross(u, v), axis=1)
    h = 3.0 / (1.0 / np.asarray(H, dtype=float)[T]).sum(axis=1)
    prod = np.sqrt((u * u).sum(1) * (v * v).sum(1) * (w * w).sum(1))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(area2 > 0.0, _SQRT3 * prod / (2.0 * area2) / h, np.inf)
    return ratio, h


def _plain_front_edge(C, N, ST, k):
    """``FrontalMesher._front_edge`` without lineage (none is late), for the
    triangle whose entries start at k = 3 t in the mesh's C and N lists:
    the local index of its first boundary segment, else of its first edge
    next to a done triangle, else -1."""
    if C[k]:
        return 0
    if C[k + 1]:
        return 1
    if C[k + 2]:
        return 2
    n = N[k]
    if n >= 0 and ST[n] == DONE:
        return 0
    n = N[k + 1]
    if n >= 0 and ST[n] == DONE:
        return 1
    n = N[k + 2]
    if n >= 0 and ST[n] == DONE:
        return 2
    return -1


def _seg_dist2(ax, ay, bx, by, x, y, E, F, G):
    """Squared metric distance from (x, y) to segment a-b (constant metric)."""
    eu, ev = bx - ax, by - ay
    pu, pv = x - ax, y - ay
    ee = E * eu * eu + 2.0 * F * eu * ev + G * ev * ev
    if ee <= 0.0:
        return E * pu * pu + 2.0 * F * pu * pv + G * pv * pv
    s = (E * eu * pu + F * (eu * pv + ev * pu) + G * ev * pv) / ee
    if s < 0.0:
        s = 0.0
    elif s > 1.0:
        s = 1.0
    du, dv = pu - s * eu, pv - s * ev
    return E * du * du + 2.0 * F * du * dv + G * dv * dv
