"""The workbench's own triangulator: one face domain in uv, sized in world.

Algorithm (frontal-Delaunay in the surface metric, after Rebay 1993 and the
Riemannian parametric-space meshing of Tristano, Owen & Canann 1998):

1. Constrained Delaunay triangulation (in uv, exact predicates) of the fixed
   boundary nodes inside a box; boundary segments are recovered by flips and
   marked constrained; triangles outside the outer loop or inside holes are
   dropped by parity of constrained edges crossed (``kernel``).
2. The surface metric (E, F, G) is sampled once, batched, on a uv grid and
   read back bilinearly with plain floats (``metricfield``). Lengths are
   ``|du|_M = sqrt(E du^2 + 2F du dv + G dv^2)``.
3. Frontal point insertion (``frontal``): triangles too large for the sizing
   function (metric circumradius over target) form a front ordered by size
   bins, smallest first (the paper's advice); each front edge gets a point on
   its metric bisector at the target distance; the size is a weighted mean of
   queries at the edge ends, the new point and the new element's centroid.
   Points go in by splitting and Lawson flips with the metric empty-circle
   test. Points outside the domain or too close (metric) to a vertex or a
   boundary segment are rejected. On a periodic face the front starts at
   the seam (``Domain.seam_segments``).
   Size queries go through a lazily built, error-controlled cache of the
   sizing function (``sizecache``) when the domain offers the gradient
   (``Domain.size_grad``); ``size_cache=False`` asks the exact function.
   With the surface map (``Domain.d1``) each point is first moved onto
   its intended world position. The mesh is valid after every step, so
   there is no leftover polygon; the loop terminates (see ``frontal``).
4. Optimisation (``optimize``): quality-driven edge swaps and metric
   ideal-point smoothing, measured on world triangles when ``xyz`` is given;
   boundary nodes never move.

Periodic faces arrive cut open along the seam, so planar meshing of the uv
polygon is right. Pole segments (flagged by the caller) get exactly one
triangle each, whose apex is placed along the uv normal by the metric height.

Entry point: :func:`triangulate` with a :class:`Domain`.
"""

from dataclasses import dataclass, field
import math
import time

import numpy as np

from .domain import Domain, signed_area
from .kernel import TriMesh, BoundaryRecoveryError
from .metricfield import MetricGrid
from .frontal import FrontalMesher
from .optimize import Optimizer
from .sizecache import DEFAULT_TOL, OutsideRaster, SizeCache

__all__ = ["Domain", "TriangulationResult", "triangulate",
           "BoundaryRecoveryError", "signed_area"]


@dataclass
class TriangulationResult:
    """Output of :func:`triangulate`.

    ``uv``: (n, 2) points in uv; the first ``n_boundary`` are the boundary
    nodes exactly as given, in loop order. ``triangles``: (m, 3) int indices,
    counter-clockwise in uv. ``stats``: counts and timings (seconds).
    """

    uv: np.ndarray
    triangles: np.ndarray
    n_boundary: int
    stats: dict = field(default_factory=dict)


def triangulate(domain, *, limit=1.3, optimise=True, rounds=3,
                max_points=None, metric_grid=65, growth=2.0,
                boundary_factor=1.2, refine_limit=None, final_limit=1.3,
                size_cache=True, size_tol=DEFAULT_TOL, world_apex=True,
                seam_first="auto"):
    """Mesh ``domain`` (a :class:`Domain`); returns a TriangulationResult.

    ``limit``: a triangle whose metric circumradius is below ``limit`` times
    that of the equilateral triangle of the target size is accepted.
    ``max_points``: hard cap on inserted interior points (None: about 50x
    the estimated count, never unbounded). ``metric_grid``: samples per side
    of the metric grid. ``growth``: optional cap on the target size relative
    to the front edge length (a gradation limit), None for none.
    ``boundary_factor``: the size used at a boundary node is capped at this
    multiple of the mean metric length of its segments (None: no cap).
    ``refine_limit``: a front triangle whose frontal point is refused gets
    its circumcenter instead while its ratio exceeds this (None: never).
    ``final_limit``: after optimisation, every triangle whose ratio still
    exceeds this gets its circumcenter (None: no final pass); 1.3 keeps
    circumradii within 1.3 x the equilateral's of the target, which the
    curvature sizing relies on for its chordal bound.
    ``size_cache``: answer the interior size queries from a
    :class:`~.sizecache.SizeCache` (relative tolerance ``size_tol``) when
    the domain gives ``size_grad``; False queries ``domain.size`` exactly
    (boundary node sizes are always exact).
    ``world_apex``: when the domain gives ``d1`` and the metric is not
    constant, correct each front point onto its world position (see
    ``FrontalMesher._world_apex``).
    ``seam_first``: when the domain marks seam segments and this is True,
    fronts grown from the other boundary segments wait behind all else in
    their size bin, so the lattice grows from the seam and meets itself
    across it; False grows it from every boundary at once; "auto" chooses
    seam first when the seam is long enough to pay (see
    ``_seam_first_pays``).
    Raises ValueError/TypeError for bad input (see ``Domain.check``) and
    ``BoundaryRecoveryError`` (a ValueError) for crossing boundary loops.
    """
    if not isinstance(domain, Domain):
        raise TypeError("triangulate() needs a Domain")
    if not domain._checked:
        domain.check()
    if not (limit > 1.0):
        raise ValueError("limit must be > 1")
    if seam_first not in (True, False, "auto"):
        raise ValueError(f"seam_first must be True, False or 'auto', not {seam_first!r}")
    t0 = time.perf_counter()
    loops = domain.loops
    nodes_uv = domain.boundary_nodes()
    nb = len(nodes_uv)
    u0, v0 = nodes_uv.min(axis=0)
    u1, v1 = nodes_uv.max(axis=0)
    pad = 1e-9 * max(u1 - u0, v1 - v0)
    grid = MetricGrid(domain.metric, (u0 - pad, u1 + pad, v0 - pad, v1 + pad),
                      n=metric_grid,
                      grid=domain.metric_grid if domain.metric is not None else None)
    nodes = []
    for u, v in nodes_uv.tolist():
        nodes.append((u, v) + tuple(grid.at(u, v)))
    segments = []
    poles = set()
    seams = set()
    off = 0
    for loop, pmask, smask in zip(loops, domain.pole_segments, domain.seam_segments):
        k = len(loop)
        for j in range(k):
            a, b = off + j, off + (j + 1) % k
            segments.append((a, b))
            if pmask[j]:
                poles.add((min(a, b), max(a, b)))
            elif smask[j]:
                seams.add((min(a, b), max(a, b)))
        off += k
    mesh = TriMesh()
    mesh.build_cdt(nodes, segments)
    inside = mesh.interior_flags()
    t1 = time.perf_counter()

    # sizes at the boundary nodes (batched when the caller offers it)
    if domain.sizes is not None:
        hb = np.asarray(domain.sizes(nodes_uv), dtype=float).reshape(-1)
        if hb.shape != (nb,):
            raise ValueError("sizes(uv) must return (m,) values")
        H = hb.tolist()
    else:
        H = [float(domain.size(u, v)) for u, v in nodes_uv.tolist()]
    for i, h in enumerate(H):
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"size at boundary node {i} is {h!r}; the sizing "
                             "function must be finite and > 0")
    seg_len = [0.0 if (min(a, b), max(a, b)) in poles else _metric_length(nodes[a], nodes[b])
               for a, b in segments]
    if boundary_factor is not None:
        # A boundary node cannot carry elements much larger than its fixed
        # segments: cap its size by boundary_factor x the mean metric length
        # of its (non-pole) segments, so a finely divided boundary grades.
        seglen = [0.0] * nb
        segcnt = [0] * nb
        for (a, b), ln in zip(segments, seg_len):
            if (min(a, b), max(a, b)) in poles:
                continue
            for w in (a, b):
                seglen[w] += ln
                segcnt[w] += 1
        for w in range(nb):
            if segcnt[w]:
                cap = boundary_factor * seglen[w] / segcnt[w]
                if 0.0 < cap < H[w]:
                    H[w] = cap
    if seams and seam_first == "auto":
        seam_first = _seam_first_pays(segments, seg_len, seams, poles)
    size = domain.size
    cache = None
    if size_cache and domain.size_grad is not None:
        hs = list(H)
        if domain.size_sites is not None and len(domain.size_sites):
            hs += domain.size_sites[:, 2].tolist()
        box = (u0 - pad, u1 + pad, v0 - pad, v1 + pad)
        cache = SizeCache(domain.size, domain.size_grad, box,
                          metric=None if grid.constant else grid.at,
                          sites=domain.size_sites, tol=size_tol,
                          hmax=max(hs), hmin=min(hs), outside=OutsideRaster(loops, box),
                          site_scale=domain.size_scale)
        size = cache
    H += [1.0] * 4  # box corners (outside the domain, never used)
    if max_points is None:
        # estimate the element count from boundary sizes; the cap is generous
        hmin = min(H[:nb])
        area_w = _world_area_estimate(grid, nodes_uv, domain.area())
        max_points = int(50 * area_w / (0.433 * hmin * hmin)) + 10 * nb + 1000
        max_points = min(max_points, 20_000_000)
    d1 = domain.d1 if world_apex and not grid.uniform else None
    spanning = None
    if (domain.max_spanning_angle is not None and domain.normal is not None
            and domain.xyz is not None and final_limit is not None):
        spanning = (domain.normal, math.radians(domain.max_spanning_angle),
                    domain.min_size or 0.0)
    front = FrontalMesher(mesh, inside, size, grid, H, poles=poles,
                          limit=limit, max_points=max_points, growth=growth,
                          refine_limit=refine_limit, final_limit=final_limit, d1=d1,
                          seams=seams if seam_first else (), sites=domain.size_sites,
                          spanning=spanning)
    fstats = front.run()
    t2 = time.perf_counter()
    inside = front.inside_flags()
    ostats = {}
    polish = optimise and rounds > 0

    def optimiser():
        return Optimizer(mesh, inside, nb + 4, grid, xyz=domain.xyz, poles=poles,
                         sizes=front.H, size=size, d1=domain.d1, normal=domain.normal,
                         normal_at=domain.normal_at)

    # Smoothing moves vertices for shape, not size: the final pass catches
    # what grew too large. It runs before the last round, so that round
    # polishes around its points; what that round lets grow again is split
    # once more, without smoothing after.
    if polish:
        ostats = optimiser().run(rounds=max(rounds - 1, 1))
        front.adopt()
    extra = front.refine_all(inside, xyz=domain.xyz)
    ostats["refined_after"] = extra
    if extra:
        inside = front.inside_flags()
    if polish and rounds > 1:
        # the first run split the long edges already
        more = optimiser().run(rounds=1, split=False)
        front.adopt()
        for key, n in more.items():
            ostats[key] = ostats.get(key, 0) + n
        more = front.refine_all(inside, xyz=domain.xyz)
        ostats["refined_after"] += more
        if more:
            inside = front.inside_flags()
    if polish and ostats["refined_after"]:
        # points inserted after the last polish (Delaunay in uv) may invert
        # an element on the surface next to a pole: lift those only
        ostats["invalid_left"] = optimiser().repair()
        front.adopt()
    t3 = time.perf_counter()

    tri = np.asarray(mesh.T, dtype=np.int64).reshape(-1, 3)
    tri = tri[np.frombuffer(bytes(inside), dtype=np.uint8).astype(bool)]
    # drop the four box corners (ids nb..nb+3) from the numbering
    if np.any((tri >= nb) & (tri < nb + 4)):
        raise RuntimeError("internal error: a domain triangle uses a box corner")
    tri = np.where(tri >= nb + 4, tri - 4, tri)
    uv = np.column_stack([mesh.U, mesh.V])
    uv = np.concatenate([uv[:nb], uv[nb + 4:]])
    uv[:nb] = nodes_uv  # boundary nodes exactly as given
    stats = dict(fstats)
    if cache is not None:
        stats.update(cache.stats())
    stats.update(ostats)
    stats.update(time_cdt=t1 - t0, time_front=t2 - t1, time_optimise=t3 - t2,
                 time_total=t3 - t0, n_points=len(uv), n_triangles=len(tri))
    return TriangulationResult(uv=uv, triangles=tri, n_boundary=nb, stats=stats)


#: "auto" grows a periodic face's lattice from its seam when the seam (one
#: copy) is at least this fraction of the face's other boundary length.
SEAM_FIRST_RATIO = 0.3


def _seam_first_pays(segments, seg_len, seams, poles):
    """Whether the lattice should grow from the seam (see ``triangulate``).

    Grown from the seam, the lattice meets the other boundaries out of step
    (a defect band as long as they are); grown from them, it meets both
    sides of the seam out of step (twice the seam's length) and its fronts
    also meet each other somewhere (a band about as long as one of them).
    Seam first pays once the seam (one copy, S) reaches a fraction of the
    other boundary length O between 1/4 and 3/8 (that meeting band costs
    between half and all of a boundary band): SEAM_FIRST_RATIO. Measured on
    cylinders: S/O = 0.48 gains 0.0015 in mean gamma, 0.2 and 0.12 lose up
    to 0.006."""
    s_len = o_len = 0.0
    for (a, b), ln in zip(segments, seg_len):
        key = (min(a, b), max(a, b))
        if key in seams:
            s_len += 0.5 * ln
        elif key not in poles:
            o_len += ln
    return o_len == 0.0 or s_len >= SEAM_FIRST_RATIO * o_len


def _metric_length(na, nb):
    """Length of the uv segment between two nodes (u, v, E, F, G) in the
    mean of their metrics."""
    ua, va, ea, fa, ga = na
    ub, vb, eb, fb, gb = nb
    du, dv = ub - ua, vb - va
    e, f, g = 0.5 * (ea + eb), 0.5 * (fa + fb), 0.5 * (ga + gb)
    return math.sqrt(max(e * du * du + 2 * f * du * dv + g * dv * dv, 0.0))


def _world_area_estimate(grid, nodes_uv, area_uv):
    """Rough world area: uv area times the mean sqrt(det M) over the grid."""
    # the grid's array, not its lists: converting 3 x 4225 floats back
    # cost about 1 ms a face
    e, f, g = grid.efg[:, 0], grid.efg[:, 1], grid.efg[:, 2]
    j = float(np.mean(np.sqrt(np.maximum(e * g - f * f, 0.0))))
    return max(area_uv, 0.0) * max(j, 1e-300)
