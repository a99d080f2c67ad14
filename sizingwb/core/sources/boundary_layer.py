"""Boundary-layer sizing vertices (paper, section "Boundary Layers", eq. 6-7).

For every boundary vertex P_b of a boundary-layer edge two sizing vertices
are proposed on the line normal to the boundary (Figure 4):

* the *layer* vertex ``P_c = P_b + N_b * beta`` with size ``d_c = alpha``,
* the *transition* vertex ``P_t = P_b + N_b * (beta + chi)`` with size
  ``d_t`` (the user's ``d_global``, else the mean world length of the
  boundary segments that are not boundary layers).

Natural-neighbor interpolation between the boundary row, the P_c row and the
P_t row then gives about alpha up to the distance beta and a growth towards
d_t over the next chi.

Differences from the paper, all because our faces are curved and their
parametrisation is not isotropic (sizes and distances are world lengths):

* N_b is the *metric* normal in uv: the uv direction orthogonal, in the first
  fundamental form at P_b, to the bisector of the two adjacent boundary
  segments (each normalised to world length 1 first, so it is the true angle
  bisector; for equal segments it is eq. 7's ``P_b1 - P_b0``).  It points to
  the left of the loop's travel direction: outer loops run counter-clockwise
  and holes clockwise, so the face is always on the left (eq. 7's matrix is
  the same rotation for the opposite orientation).
* "P_b + N_b * beta" is a point at *world* distance beta along the uv ray:
  the ray's length is integrated with the metric (``_geometry.march``).

Spacing ("no closer than d_global"): transition vertices are proposed at
boundary nodes about d_t apart along the edge (world arc length), layer
vertices about ``L_c = min(d_t, max(alpha, sqrt(beta * max(chi, beta)) / 2))``
apart.  Why: the Delaunay circumcircle through two neighboring P_c (L_c
apart) and a P_t (chi further in) dips ``L_c^2 / (4 chi)`` below the P_c
row, and inside it the large d_t leaks into the layer; with
``L_c = sqrt(beta chi) / 2`` (chi >= beta) the leak stays within the outer
sixteenth of the layer (the paper: "for very large transitions ... it may
be necessary to insert P_c at closer intervals").  A short transition
(chi < beta) keeps ``L_c = beta / 2``: there d_t is close to the layer's
outer size (chi = (d_t - alpha) / (growth - 1)), so what leaks differs
little from the layer's own sizes, and sqrt(beta chi) / 2 would only
multiply the P_c rows.  The background mesh
is Delaunay in uv, so where the parametrisation squeezes the boundary's
direction relative to the normal one (ratio q < 1 of world per uv length),
the leak grows by 1/q^2: both spacings shrink by q.  ``every_node=True``
proposes both vertices at every boundary node instead (the paper's "inserting
all vertices").

Opposing layers: P_t never lies within beta + chi (world, 3D distance) of
another boundary edge; chi is cut back iteratively until it does not, and d_t
re-interpolated linearly between d_c and d_t by the reduced chi.  We read
the radius beta + chi as the *cut-back* one (the requirement is re-checked
with each new chi): P_t then stops where it is as far from the other edge as
from its own, the middle of a parallel gap, and the sizes still grow at the
user's rate from both walls towards the middle.  Read with the user's full
beta + chi (``fixed_radius=True``) the requirement cannot be met in gaps
narrower than 2 beta + chi; those P_t are dropped and the whole gap gets
alpha.  A layer vertex is likewise kept no closer to another edge than to its
own (the middle of a gap narrower than 2 beta; its P_t is then dropped).
"Another edge" is a boundary segment *facing* the ray: its inward normal
makes more than about 96 degrees with the ray (``FACING_COS``).  Segments of
the same wall, and walls meeting it at a right angle or wider, do not count,
so convex corners keep their layers while channels, gaps and acute wedges are
cut.

Insertion: transition vertices first, then layer vertices, each group in
coarse-to-fine order along its edge (every 2^k-th node before the ones
between), each through ``BackgroundMesh.insert_if_changes`` (the epsilon
test, 5 % in the paper).  P_t first so that each P_c is judged against a field
that already knows the transition; coarse-to-fine so that each vertex is
judged with neighbors on both sides (inserted in sequence, every vertex would
only see one side and pass the test).

The layer edges must be discretised at about alpha: the boundary vertices
carry the mean length of their boundary segments, and a coarse layer edge
pulls the size at the wall above alpha.
"""

import math
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from ._geometry import (as_surface, check_epsilon, march, metric_left_normal,
                        metric_norm, point_segment_distance)

__all__ = ["BoundaryLayer", "LayerEdge", "LayerCandidates", "LayerPlan",
           "LayerReport", "layer_thickness", "transition_thickness",
           "plan_boundary_layers", "add_boundary_layers",
           "LAYER", "TRANSITION", "FACING_COS"]

LAYER = "layer"
TRANSITION = "transition"
FACING_COS = -0.1
_CUT_ITERATIONS = 40


def _positive(name, value):
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise TypeError("%s must be a number, got %r" % (name, value))
    if not math.isfinite(x) or x <= 0.0:
        raise ValueError("%s must be a finite length > 0, got %r" % (name, value))
    return x


# ---------------------------------------------------------------- parameters
def layer_thickness(first_size, layers):
    """beta (world) for ``layers`` uniform elements of size ``first_size``.

    The layer is "several layers of small, uniformly sized elements", so
    beta = layers * alpha.
    """
    alpha = _positive("first_size", first_size)
    return _layers_checked(layers) * alpha


def _layers_checked(layers):
    if isinstance(layers, bool) or not isinstance(layers, (Integral, float)):
        raise TypeError("layers must be a whole number, got %r" % (layers,))
    if layers != int(layers):
        raise ValueError("layers must be a whole number, got %r" % (layers,))
    if layers < 1:
        raise ValueError("layers must be >= 1, got %r" % (layers,))
    return int(layers)


def _growth_checked(growth):
    try:
        g = float(growth)
    except (TypeError, ValueError):
        raise TypeError("growth must be a number, got %r" % (growth,))
    if not math.isfinite(g) or g <= 1.0:
        raise ValueError("growth ratio must be > 1 (e.g. 2 for 2:1), got %r" % (growth,))
    return g


def transition_thickness(first_size, growth, d_t):
    """chi (world) for sizes growing from ``first_size`` to ``d_t`` at ratio ``growth``.

    Neighboring elements of a geometric progression alpha, alpha g, alpha g^2,
    ... up to d_t = alpha g^m fill ``chi = sum_{k<m} alpha g^k =
    alpha (g^m - 1) / (g - 1) = (d_t - alpha) / (g - 1)`` (m real).  The same
    chi comes out of the size field itself: natural-neighbor interpolation
    between P_c and P_t grows linearly, d(x) = alpha + (d_t - alpha) x / chi,
    and elements laid through a linear field with slope s have the constant
    size ratio 1 + s; 1 + s = g gives that chi.  Returns 0 when d_t <= alpha
    (no transition is needed).
    """
    alpha = _positive("first_size", first_size)
    g = _growth_checked(growth)
    d_t = _positive("d_t", d_t)
    return max(0.0, (d_t - alpha) / (g - 1.0))


@dataclass(frozen=True)
class BoundaryLayer:
    """A boundary-layer specification (all lengths world, model units).

    ``first_size`` is alpha, the element size at the boundary.  Give the
    layer thickness beta either as ``thickness`` or as ``layers`` (a number
    of elements, beta = layers * alpha), and the transition thickness chi
    either as ``transition`` or as a maximum ``growth`` ratio (> 1; chi =
    (d_t - alpha) / (growth - 1), see :func:`transition_thickness`).
    """
    first_size: float
    thickness: float = None
    transition: float = None
    layers: int = None
    growth: float = None

    def __post_init__(self):
        _positive("first_size", self.first_size)
        if (self.thickness is None) == (self.layers is None):
            raise ValueError("give exactly one of thickness (beta) and layers")
        if (self.transition is None) == (self.growth is None):
            raise ValueError("give exactly one of transition (chi) and growth")
        if self.thickness is not None:
            _positive("thickness", self.thickness)
        else:
            _layers_checked(self.layers)
        if self.transition is not None:
            _positive("transition", self.transition)
        else:
            _growth_checked(self.growth)

    def resolve(self, d_t):
        """(alpha, beta, chi) in world lengths for the interior size ``d_t``."""
        alpha = float(self.first_size)
        if self.thickness is not None:
            beta = float(self.thickness)
        else:
            beta = layer_thickness(alpha, self.layers)
        if self.transition is not None:
            chi = float(self.transition)
        else:
            chi = transition_thickness(alpha, self.growth, d_t)
        return alpha, beta, chi


@dataclass(frozen=True)
class LayerEdge:
    """The segments of one loop that carry a boundary layer.

    Segment j of a loop with k nodes runs from node j to node (j + 1) % k.
    ``segments=None`` means the whole loop.
    """
    loop: int
    segments: tuple
    layer: BoundaryLayer

    def __post_init__(self):
        if not isinstance(self.layer, BoundaryLayer):
            raise TypeError("layer must be a BoundaryLayer, got %r" % (type(self.layer).__name__,))
        if isinstance(self.loop, bool) or not isinstance(self.loop, Integral):
            raise TypeError("loop must be an int index, got %r" % (self.loop,))
        if self.segments is not None:
            segs = tuple(int(s) for s in np.atleast_1d(np.asarray(self.segments)).ravel())
            if not segs:
                raise ValueError("a layer edge needs at least one segment")
            object.__setattr__(self, "segments", segs)


# ---------------------------------------------------------------- results
@dataclass
class LayerCandidates:
    """Proposed sizing vertices of one kind (arrays of equal length n).

    uv (n, 2) positions, size (n,) world sizes, distance (n,) world distance
    from P_b along the normal, origin (n, 2) the P_b in uv, cut (n,) True where
    the distance was cut back by an opposing boundary, order (n,) insertion
    order key, inserted (n,) filled in by :func:`add_boundary_layers`.
    """
    uv: np.ndarray
    size: np.ndarray
    distance: np.ndarray
    origin: np.ndarray
    cut: np.ndarray
    order: np.ndarray
    inserted: np.ndarray = None

    def __len__(self):
        return len(self.size)


@dataclass
class LayerPlan:
    """Everything :func:`plan_boundary_layers` proposes (nothing inserted)."""
    d_t: float
    layer: LayerCandidates
    transition: LayerCandidates
    layer_nodes: int
    dropped_layer: int = 0
    dropped_transition: int = 0
    params: list = field(default_factory=list)


@dataclass
class LayerReport:
    """Counts of proposed vs inserted vertices (the epsilon filter's effect)."""
    plan: LayerPlan
    epsilon: float
    inserted_layer: int
    inserted_transition: int

    @property
    def proposed_layer(self):
        return len(self.plan.layer)

    @property
    def proposed_transition(self):
        return len(self.plan.transition)

    @property
    def proposed(self):
        return self.proposed_layer + self.proposed_transition

    @property
    def inserted(self):
        return self.inserted_layer + self.inserted_transition

    def summary(self):
        p = self.plan
        return ("boundary layers: %d layer nodes; layer vertices %d inserted of %d "
                "proposed, transition vertices %d of %d (epsilon %.3g); %d transition "
                "distances cut back, %d dropped; d_t = %.6g"
                % (p.layer_nodes, self.inserted_layer, self.proposed_layer,
                   self.inserted_transition, self.proposed_transition, self.epsilon,
                   int(p.transition.cut.sum()), p.dropped_transition, p.d_t))


# ---------------------------------------------------------------- geometry
def _check_loops(loops):
    out = []
    try:
        items = list(loops)
    except TypeError:
        raise TypeError("loops must be a sequence of (k, 2) uv arrays")
    if not items:
        raise ValueError("loops is empty: give every boundary loop of the face")
    for i, loop in enumerate(items):
        arr = np.asarray(loop, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 3:
            raise ValueError("loop %d must be a (k >= 3, 2) uv array, got shape %s"
                             % (i, arr.shape))
        if not np.all(np.isfinite(arr)):
            raise ValueError("loop %d contains NaN or inf" % i)
        out.append(arr)
    return out


def _chains(segments, k):
    """Contiguous runs of segment indices (cyclic, mod k) as node index lists.

    Returns a list of (nodes, closed); a closed chain covers the whole loop.
    """
    segs = sorted(set(segments))
    if len(segs) == k:
        return [(list(range(k)), True)]
    present = set(segs)
    starts = [s for s in segs if (s - 1) % k not in present]
    chains = []
    for s in starts:
        nodes = [s]
        j = s
        while j in present:
            j = (j + 1) % k
            nodes.append(j)
        chains.append((nodes, False))
    return chains


def _stations(arc, spacing, closed, total):
    """Indices into arc (cumulative world length) about ``spacing`` apart."""
    if closed:
        n = max(1, int(math.floor(total / spacing + 1e-9)))
        targets = total * np.arange(n) / n
    else:
        n = max(1, int(math.floor(arc[-1] / spacing + 1e-9)))
        targets = arc[-1] * np.arange(n + 1) / n
    idx = np.clip(np.searchsorted(arc, targets), 0, len(arc) - 1)
    prev = np.maximum(idx - 1, 0)
    idx = np.where(np.abs(arc[prev] - targets) < np.abs(arc[idx] - targets), prev, idx)
    return np.unique(idx)


def _coarse_to_fine(count):
    """Order keys for stations 0..count-1: every 2^k-th first (bit levels)."""
    i = np.arange(count)
    level = np.zeros(count, dtype=np.int64)
    if count:
        level[0] = 64
        rest = i[1:]
        level[1:] = np.log2(rest & -rest).astype(np.int64)
    return -level


def _world_directions(surface, uv, dirs, step):
    """Unit world vectors of uv directions (forward difference over ``step``)."""
    a = surface.xyz(uv)
    b = surface.xyz(uv + step[:, None] * dirs)
    d = b - a
    n = np.linalg.norm(d, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / n[:, None]


class _Walls:
    """All boundary segments in world, with their inward directions."""

    def __init__(self, surface, loops, xyz, seg_len):
        a, b, mid, tang, step = [], [], [], [], []
        for loop, p, lens in zip(loops, xyz, seg_len):
            a.append(p)
            b.append(np.roll(p, -1, axis=0))
            nxt = np.roll(loop, -1, axis=0)
            mid.append(0.5 * (loop + nxt))
            tang.append(nxt - loop)
            step.append(1e-3 * lens)
        self.a = np.concatenate(a)
        self.b = np.concatenate(b)
        mid = np.concatenate(mid)
        tang = np.concatenate(tang)
        step = np.concatenate(step)
        inward = metric_left_normal(surface.metric(mid), tang)
        good = np.all(np.isfinite(inward), axis=1) & (step > 0)
        inward[~good] = 0.0
        self.inward = np.zeros((len(mid), 3))
        if good.any():
            self.inward[good] = _world_directions(surface, mid[good], inward[good], step[good])

    def facing_distance(self, p, ray, limit):
        """Distance (m,) from world points p to the segments facing the rays.

        Only distances below ``limit`` (m,) matter: larger ones may come
        back as inf.  Points are taken in spatially sorted chunks and each
        chunk only meets the segments whose bounding box is within reach.
        """
        out = np.full(len(p), np.inf)
        if not len(p):
            return out
        lo, hi = np.minimum(self.a, self.b), np.maximum(self.a, self.b)
        span = np.ptp(p, axis=0).max()
        cell = max(span / 64.0, 1e-300)
        key = np.floor((p - p.min(axis=0)) / cell).astype(np.int64)
        order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))
        for s in range(0, len(p), 64):
            e = order[s:s + 64]
            reach = float(limit[e].max())
            plo, phi = p[e].min(axis=0) - reach, p[e].max(axis=0) + reach
            near = np.nonzero(np.all((hi >= plo) & (lo <= phi), axis=1))[0]
            if not len(near):
                continue
            facing = ray[e] @ self.inward[near].T < FACING_COS
            d = point_segment_distance(p[e], self.a[near], self.b[near])
            d[~facing] = np.inf
            out[e] = d.min(axis=1)
        return out


def _node_normals(surface, loop, nodes):
    """Metric left normals (unit world length, uv) at loop nodes (bisector)."""
    k = len(loop)
    nodes = np.asarray(nodes)
    p = loop[nodes]
    nxt = loop[(nodes + 1) % k] - p
    prv = p - loop[(nodes - 1) % k]
    efg = surface.metric(p)
    ln, lp = metric_norm(efg, nxt), metric_norm(efg, prv)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = nxt / ln[:, None] + prv / lp[:, None]
    n = metric_left_normal(efg, t)
    bad = ~np.all(np.isfinite(n), axis=1)
    if bad.any():   # a cusp (the loop turns back): use the next segment alone
        t[bad] = nxt[bad]
        n[bad] = metric_left_normal(efg[bad], nxt[bad])
    # (world length per uv length along the boundary) / (the same across it)
    with np.errstate(invalid="ignore", divide="ignore"):
        stretch = (metric_norm(efg, t) / np.linalg.norm(t, axis=1)
                   * np.linalg.norm(n, axis=1))
    return n, stretch


# ---------------------------------------------------------------- planning
def plan_boundary_layers(surface, loops, layer_edges, d_global=None, bounds=None,
                         every_node=False, inside=None, fixed_radius=False,
                         march_steps=8):
    """Propose the layer (P_c) and transition (P_t) vertices; insert nothing.

    Parameters
    ----------
    surface : Surface or object with xyz, normal, metric callables
    loops : sequence of (k, 2) uv arrays
        Every boundary loop of the face (outer counter-clockwise, holes
        clockwise), closed implicitly.  Needed for the opposing-layer check.
    layer_edges : sequence of :class:`LayerEdge`
    d_global : float, optional
        Interior size d_t (world).  Default: mean world length of the
        boundary segments that are not boundary layers.
    bounds : (umin, umax, vmin, vmax), optional
        The background mesh's uv box.  A ray leaving it has crossed the
        face's boundary: its distance is halved until it stays inside, then
        the opposing-edge rule applies.
    every_node : bool
        Propose at every boundary node instead of the spacing rule.
    inside : callable uv (m, 2) -> (m,) bool, optional
        The face's trimming; candidates outside are dropped.
    fixed_radius : bool
        Opposing layers: False (default) keeps P_t at least beta + chi' (the
        cut-back distance) from facing edges; True keeps it at least the
        user's full beta + chi away, and drops it where that is impossible
        (gaps narrower than 2 beta + chi).

    Returns a :class:`LayerPlan`.
    """
    surface = as_surface(surface)
    loops = _check_loops(loops)
    try:
        layer_edges = list(layer_edges)
    except TypeError:
        raise TypeError("layer_edges must be a sequence of LayerEdge")
    for e in layer_edges:
        if not isinstance(e, LayerEdge):
            raise TypeError("layer_edges must hold LayerEdge objects, got %r"
                            % (type(e).__name__,))
        if not 0 <= e.loop < len(loops):
            raise ValueError("layer edge loop index %d out of range (%d loops)"
                             % (e.loop, len(loops)))
        k = len(loops[e.loop])
        if e.segments is not None and not all(0 <= s < k for s in e.segments):
            raise ValueError("layer edge segment index out of range for loop %d "
                             "(%d segments)" % (e.loop, k))

    xyz = [surface.xyz(loop) for loop in loops]
    seg_len = [np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1) for p in xyz]
    is_layer = [np.zeros(len(loop), dtype=bool) for loop in loops]
    for e in layer_edges:
        segs = range(len(loops[e.loop])) if e.segments is None else e.segments
        is_layer[e.loop][list(segs)] = True
    if d_global is not None:
        d_t = _positive("d_global", d_global)
    else:
        rest = np.concatenate([s[~m] for s, m in zip(seg_len, is_layer)])
        if not len(rest):
            raise ValueError("every boundary segment is a boundary layer: give d_global")
        d_t = float(rest.mean())

    walls = _Walls(surface, loops, xyz, seg_len)
    groups = {LAYER: [], TRANSITION: []}
    params = []
    layer_nodes = set()
    for ei, e in enumerate(layer_edges):
        alpha, beta, chi = e.layer.resolve(d_t)
        params.append((alpha, beta, chi))
        loop = loops[e.loop]
        k = len(loop)
        segs = range(k) if e.segments is None else e.segments
        l_c = 0.5 * math.sqrt(beta * max(chi, beta))
        for ci, (nodes, closed) in enumerate(_chains(segs, k)):
            nodes = np.asarray(nodes)
            layer_nodes.update((e.loop, int(n)) for n in nodes)
            lens = seg_len[e.loop][nodes[:-1]] if not closed else seg_len[e.loop][nodes]
            arc = np.concatenate([[0.0], np.cumsum(lens)])[:len(nodes)]
            total = float(lens.sum())
            normal, stretch = _node_normals(surface, loop, nodes)
            # the background mesh is Delaunay in uv: where uv squeezes the
            # tangent direction more than the normal one, rows look farther
            # apart along the boundary than across it, so both come closer
            ratio = float(np.clip(np.nanmin(stretch), 0.05, 1.0))
            spacing_c = min(d_t, max(alpha, ratio * l_c))
            spacing_t = max(alpha, ratio * d_t)
            for kind, spacing in ((TRANSITION, spacing_t), (LAYER, spacing_c)):
                if kind == TRANSITION and chi <= 0.0:
                    continue
                if every_node:
                    pick = np.arange(len(nodes))
                else:
                    pick = _stations(arc, spacing, closed, total)
                sel = nodes[pick]
                n = len(sel)
                groups[kind].append(dict(
                    origin=loop[sel], normal=normal[pick],
                    alpha=np.full(n, alpha), beta=np.full(n, beta),
                    chi=np.full(n, chi), d_t=np.full(n, d_t),
                    order=np.column_stack([_coarse_to_fine(n), np.full(n, ei),
                                           np.full(n, ci), np.arange(n)])))

    layer, dropped_c = _place(surface, walls, groups[LAYER], LAYER, bounds, inside,
                              march_steps, fixed_radius)
    trans, dropped_t = _place(surface, walls, groups[TRANSITION], TRANSITION, bounds,
                              inside, march_steps, fixed_radius)
    return LayerPlan(d_t=d_t, layer=layer, transition=trans, layer_nodes=len(layer_nodes),
                     dropped_layer=dropped_c, dropped_transition=dropped_t, params=params)


def _cat(groups, key, width=None):
    if not groups:
        return np.zeros((0,) if width is None else (0, width))
    return np.concatenate([g[key] for g in groups])


def _place(surface, walls, groups, kind, bounds, inside, steps, fixed_radius):
    """March the rays of one kind, cut back against facing walls, size them."""
    origin = _cat(groups, "origin", 2)
    normal = _cat(groups, "normal", 2)
    alpha, beta, chi = (_cat(groups, k) for k in ("alpha", "beta", "chi"))
    d_t = _cat(groups, "d_t")
    order = np.concatenate([g["order"] for g in groups]) if groups else np.zeros((0, 4), int)
    n0 = len(origin)
    if n0 == 0:
        empty = np.zeros(0)
        return LayerCandidates(np.zeros((0, 2)), empty, empty, np.zeros((0, 2)),
                               np.zeros(0, dtype=bool), np.zeros(0, dtype=np.int64)), 0
    keep = np.all(np.isfinite(normal), axis=1)
    full = beta + chi if kind == TRANSITION else beta.copy()
    dist = full.copy()
    step = 1e-3 * np.minimum(alpha, beta)
    ray = np.zeros((n0, 3))
    ray[keep] = _world_directions(surface, origin[keep], normal[keep], step[keep])
    uv = origin.copy()
    ok = keep.copy()
    cut = np.zeros(n0, dtype=bool)
    active = keep.copy()
    for _ in range(_CUT_ITERATIONS):
        idx = np.nonzero(active)[0]
        if not len(idx):
            break
        uv[idx], reached = march(surface.metric, origin[idx], normal[idx], dist[idx],
                                 bounds, steps)
        excess = np.empty(len(idx))
        # a ray leaving the uv bounds crossed the face's boundary: step back
        excess[~reached] = 0.5 * dist[idx[~reached]]
        r = idx[reached]
        wall = walls.facing_distance(surface.xyz(uv[r]), ray[r], full[r])
        if kind == TRANSITION and fixed_radius:
            # P_t never within the user's full beta + chi of a facing edge
            excess[reached] = full[r] - wall
        else:
            # never within beta + chi' (the cut-back distance) of a facing
            # edge: no closer to it than to its own edge.  For parallel walls
            # half the excess lands on the middle of the gap in one step.
            excess[reached] = 0.5 * (dist[r] - wall)
        floor = beta[idx] if kind == TRANSITION else np.zeros(len(idx))
        bad = excess > 1e-9 * full[idx]
        active[:] = False
        if not bad.any():
            break
        j = idx[bad]
        cut[j] = True
        dist[j] = np.maximum(dist[j] - excess[bad], floor[bad])
        gone = dist[j] <= floor[bad] + 1e-9 * full[j]
        ok[j[gone]] = False
        active[j[~gone]] = True
    else:
        ok[active] = False  # did not converge: drop rather than guess
    if inside is not None and ok.any():
        ins = np.asarray(inside(uv[ok]), dtype=bool)
        ok[np.nonzero(ok)[0][~ins]] = False
    if kind == TRANSITION:
        reduced = np.where(chi > 0, (dist - beta) / np.where(chi > 0, chi, 1.0), 0.0)
        size = alpha + (d_t - alpha) * reduced
    else:
        size = alpha.copy()
    ok &= np.isfinite(size) & (size > 0)
    dropped = int(n0 - ok.sum())
    order = order[ok]
    rank = np.lexsort(order.T[::-1])
    sel = np.nonzero(ok)[0][rank]
    return LayerCandidates(uv=uv[sel], size=size[sel], distance=dist[sel],
                           origin=origin[sel], cut=cut[sel],
                           order=np.arange(len(sel))), dropped


# ---------------------------------------------------------------- insertion
def add_boundary_layers(background, surface, loops, layer_edges, d_global=None,
                        epsilon=0.05, every_node=False, inside=None, fixed_radius=False):
    """Insert boundary-layer sizing vertices into ``background``.

    The boundary vertices must already be in ``background``.  Proposes as
    :func:`plan_boundary_layers`, then inserts the transition vertices
    (source ``"transition"``) and the layer vertices (source ``"layer"``)
    through ``background.insert_if_changes(..., epsilon)``.  ``epsilon=0``
    inserts every proposal.  Returns a :class:`LayerReport`.
    """
    epsilon = check_epsilon(background, epsilon)
    plan = plan_boundary_layers(surface, loops, layer_edges, d_global=d_global,
                                bounds=background.bounds, every_node=every_node,
                                inside=inside, fixed_radius=fixed_radius)
    counts = {}
    for kind, cand in ((TRANSITION, plan.transition), (LAYER, plan.layer)):
        ins = np.zeros(len(cand), dtype=bool)
        for i, ((u, v), s) in enumerate(zip(cand.uv, cand.size)):
            if epsilon == 0:
                n = len(background)
                background.add_vertex(u, v, s, kind)
                ins[i] = len(background) > n
            else:
                ins[i] = background.insert_if_changes(u, v, s, epsilon, kind)
        cand.inserted = ins
        counts[kind] = int(ins.sum())
    return LayerReport(plan=plan, epsilon=float(epsilon),
                       inserted_layer=counts[LAYER], inserted_transition=counts[TRANSITION])
