"""Curvature sizing vertices (paper, section "Surface Curvature", eq. 8-10).

The maximum element size for a maximum spanning angle phi is

    d_phi = 2 r_c sin(phi / 2)                                   (eq. 8)

with the radius of curvature estimated from two surface points A, B a chord
h apart and their unit normals (exact on spheres and cylinders):

    r_c = (h / 2) / sqrt((1 - N_A . N_B) / 2)                    (eq. 9)

Where to put the vertices: a quadtree over the uv rectangle, rooted on an
N x M grid of points (N, M <= 10; the longer world extent gets 10 points, the
shorter one proportionally fewer, at least 2).  A cell spans the angle
arccos(min N_i . N_j) over its four corners.  A cell is split while that
angle *exceeds* phi (the paper's text says "less than"; splitting flat cells
and keeping curved ones whole would be backwards), limited by ``min_size``
(a cell is not split when its longest side is shorter than 2 min_size, world)
and ``max_depth``.  Every leaf proposes a vertex at its uv centroid with size
``min(f * d_phi, d_before)`` (f from the leaf's principal curvature ratio,
see below), d_before being the background mesh's size there
before any curvature vertex was added (one batched ``sizes_at`` call), and
the vertex goes in only if it changes the size by more than epsilon
(``BackgroundMesh.insert_if_changes``).

r_c of a leaf: the paper takes the corner pair with the minimum dot product.
That pair is ambiguous on a cylinder (an edge and a diagonal tie) and on a
saddle the diagonal mixes both principal curvatures, so we take the smallest
eq. 9 radius over the six corner pairs, which is the pair along the direction
of largest curvature.  Pairs with equal normals give r_c = inf; a plane gets
d_phi = inf everywhere, its proposals equal the current size, and nothing is
inserted.

d_phi is the paper's *maximum* element size; the sizing function is the
*target* (median) edge length, and a mesh sized to a target has edges and
circumradii up to about 1.35 times it (the longest edge of a triangle is
1.03 times the size at the median, 1.33 at the 99th percentile, measured on
a sphere).  So a leaf proposes ``f * d_phi`` with f below 1, chosen by the
leaf's principal curvature ratio |k2| / |k1| (``anisotropic_fraction``):

* TARGET_FRACTION (0.8) at |k2| = |k1| (a sphere, an umbilic point): every
  edge direction spans the full |S t| L = L / r, so the realized spanning
  angle (the largest angle between the normals at two nodes of a triangle)
  is the longest edge's, and 0.8 gives median 0.84 phi, p99 1.09 phi on a
  sphere from the front and the smoothing alone (Gmsh at the same
  settings: 0.90 and 1.47).  p99 <= phi would need f = 0.73 and then the
  median falls to 0.77 phi: with this triangulator's edge spread (p99 /
  median of the longest edge over the size, 1.29) no isotropic size
  reaches both p99 <= phi and median >= 0.8 phi there.  So the
  triangulator's final pass splits the interior edges that span more than
  phi where the size asked for less than their d_phi (``Domain``'s
  ``max_spanning_angle``, which the mesher sets from this plan's phi and
  min_size): sphere 0.83 / 0.98 phi (372 -> 420 triangles), the bump's
  p99 1.13 -> 0.99 phi.  A larger fraction then trades splits for
  triangles: at 0.85 / 0.9 (sphere / cylinder) trj7 had 6 % fewer
  triangles and a mean gamma 0.009 lower (each split leaves four
  triangles around a new vertex of valence 4, which smoothing does not
  mend), at 0.9 / 0.95 CrankArm's 1.16x Gmsh's triangles for 0.011; kept
  at 0.8 / 0.85 for the quality.  The
  chordal deviation of a triangle's centroid stays within 1.5 times the
  sagitta of a d_phi chord, r (1 - cos(phi / 2)) (measured in
  tests/cad/test_mesh.py; with 1.0 the worst triangles reach 1.4 times
  that);
* CYLINDER_FRACTION (0.85) at k2 = 0 (a cylinder, a cone, a fillet):
  an edge at the angle a to the k1 direction spans
  L sqrt(k1^2 cos^2 a + k2^2 sin^2 a), and of a triangle's three edges 60
  degrees apart usually none lies along k1, so the realized angle is 0.90
  (median) of the longest edge's and the long edges rarely lie along k1.
  On the torus R 10, r 3 (|k2| / |k1| 0 to 0.43) 0.8 everywhere gave median
  0.75 phi with p99 0.93 phi; 0.87 at k2 = 0 reached p99 0.99 phi and the
  Figure 9 bump's p99 1.07, so 0.85 (torus: median 0.76-0.77, p99 0.96-0.97,
  4 % to 8 % fewer triangles; bench/spanning_angle.py);
* linear between (saddles count by |k2|).

What makes the median realized angle low, measured per triangle on the
cases of bench/spanning_angle.py (sizes at centroids against 0.8 x the
eq. 8 size from OCC's curvature there, and against the realized edges):
the fraction itself (linear), the edge directions off k1 (0.85-0.91 at the
median on the torus and the models), and on the models the sizes that
spread from smaller ones nearby (size over target 0.75-0.91 at the median,
lowest within one target of a boundary: the edges' grading, see
``cad/edges.py``; since the grading below, the models' medians rose from
0.58 to 0.72 phi on trj7 and hammer).  The epsilon filter is not among them: epsilon 0, 0.05
and 0.2 changed the median by under 1 % (trj7, torus); its sizes err
small by up to epsilon where the target varies.  The leaves' eq. 9 radii
agree with OCC's at their centroids within 1 % (median).

Sizes are world lengths: eq. 10 rescales d_phi into uv for a mesher working
in isotropic parametric space.  Our background mesh stores world sizes and
the triangulator measures with the surface metric, so d_phi itself is stored.

Proposals are inserted in increasing size: a small curvature size then
spreads into flatter surroundings only until the flatter proposals, judged
after it, restore the size they had before.

Grading (``grading=g``, what ``SizingField`` passes: ``api.FACE_GRADING``,
1.5; it was the edges' growth ratio 1.25 until issue 14; not in the
paper).  The paper's size before is the
background mesh's interpolation of the boundary sizes, and natural
neighbors spread a small boundary size (a fillet's, set on the shared edge
by the fillet's curvature) over the whole neighboring face: on trj7's
Face27 the interpolated size was 0.74 at the median against a curvature
target of 1.13 and boundary sizes of 1.07 (2 201 triangles, Gmsh 807).
With grading the size before is at least ``graded_size``: the smallest
d_v + lip |X - X_v| over the sizing vertices v already in the mesh
(boundary, layer, transition), lip = 2 (g - 1) / (g + 1), capped at the
global size -- the cone the edges' own grading uses, which is what the
paper's transition vertices P_t do for boundary layers (the size grows
from alpha to d_t over chi = (d_t - alpha) / (growth - 1)).  A leaf
whose curvature does not bind then proposes that larger size and the
epsilon filter inserts it where the interpolation is more than epsilon
below (source ``"transition"``).  Face27: 1 159 triangles; whole models
5 to 31 % fewer triangles (hammer 27 219 to 18 691, as1-oc-214 49 206
to 38 424; bench/models.py, README), the max chordal deviation still
within Gmsh's, the mean gamma 0.001 to 0.012 lower (more of the
triangles now sit at the boundary).  At g = 1.5 instead of 1.25 the graded
floor also lifts more of what natural neighbors carry from a fine edge
across a narrow face (bug24595's Face19: 0.29 at mid-width of a 1.6 wide
strip between edges sized 0.038 and 1.6): 3 to 8 % fewer triangles on
CrankArm, trj7 and bug24595 (``api.FACE_GRADING``).
"""

import math
from dataclasses import dataclass

import numpy as np

from .. import background as _background
from ._geometry import as_surface, check_epsilon

__all__ = ["CurvaturePlan", "CurvatureReport", "spanning_angle_size",
           "radius_from_normals", "grid_shape", "plan_curvature",
           "add_curvature_vertices", "curvature_target", "check_quadtree_grid",
           "CURVATURE", "MIN_GRID", "MAX_GRID", "TARGET_FRACTION",
           "CYLINDER_FRACTION", "anisotropic_fraction", "curvature_ratio",
           "graded_size", "TRANSITION"]

CURVATURE = "curvature"
#: Source of the proposals the grading raises above the interpolated size
#: where curvature does not bind (``grading=``; the boundary layers' name).
TRANSITION = "transition"
#: Root grid points of the quadtree along u and along v (the paper: "a
#: maximum value for N or M defined as 10"; two points make one cell).
MIN_GRID, MAX_GRID = 2, 10
#: Target size over the maximum size d_phi of eq. 8 where the surface bends
#: equally in every direction (umbilic, |k2| = |k1|: spheres; see the
#: module text).
TARGET_FRACTION = 0.8
#: Target size over d_phi where the surface bends in one direction only
#: (|k2| = 0: cylinders, cones, the flanks of fillets); between the two the
#: fraction is linear in |k2| / |k1| (:func:`anisotropic_fraction`).
CYLINDER_FRACTION = 0.85
_PAIRS = ((0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3))


def _check_phi(phi):
    try:
        p = float(phi)
    except (TypeError, ValueError):
        raise TypeError("phi (maximum spanning angle, degrees) must be a number, got %r"
                        % (phi,))
    if not (0.0 < p < 180.0):
        raise ValueError("phi (maximum spanning angle) must be in (0, 180) degrees, got %r"
                         % (phi,))
    return math.radians(p)


def check_quadtree_grid(grid, what="quadtree_grid"):
    """``grid`` as ``(N, M)`` whole numbers with MIN_GRID <= N, M <= MAX_GRID
    (2 and 10), or None for None (the grid chosen per face by
    :func:`grid_shape`); ValueError / TypeError otherwise.  The one rule of
    the API, the document objects and the task panel."""
    if grid is None:
        return None
    try:
        vals = [float(k) for k in grid]
    except (TypeError, ValueError):
        raise TypeError("%s must be (N, M), two whole numbers, got %r" % (what, grid))
    if len(vals) != 2 or not all(math.isfinite(k) and k == int(k) for k in vals) or not all(
            MIN_GRID <= k <= MAX_GRID for k in vals):
        raise ValueError("%s must be (N, M) with %d <= N, M <= %d, got %r"
                         % (what, MIN_GRID, MAX_GRID, grid))
    return int(vals[0]), int(vals[1])


def spanning_angle_size(r_c, phi):
    """d_phi = 2 r_c sin(phi / 2) (eq. 8); r_c world, phi degrees in (0, 180)."""
    return 2.0 * np.asarray(r_c, dtype=float) * math.sin(0.5 * _check_phi(phi))


def anisotropic_fraction(ratio):
    """Target size over d_phi (eq. 8) for the principal curvature ratio
    ``ratio`` = |k2| / |k1| in [0, 1] (|k1| >= |k2|; NaN counts as 1):
    TARGET_FRACTION at 1 (a sphere), CYLINDER_FRACTION at 0 (a cylinder),
    linear between.  Why (the module text has the measurements): an element
    edge in the world direction t spans |S t| L, S the shape operator, and
    |S t|^2 = k1^2 cos^2 + k2^2 sin^2 of its angle to the k1 direction, so
    only edges along k1 span the full phi of eqs. 8-9; on a sphere every
    edge does."""
    r = np.asarray(ratio, dtype=float)
    r = np.clip(np.where(np.isfinite(r), r, 1.0), 0.0, 1.0)
    return CYLINDER_FRACTION + (TARGET_FRACTION - CYLINDER_FRACTION) * r


def curvature_ratio(k1, k2):
    """|k2| / |k1| with |k1| >= |k2| (either order accepted); 1 where both
    vanish or are not finite (the conservative end of
    :func:`anisotropic_fraction`)."""
    a, b = np.abs(np.asarray(k1, dtype=float)), np.abs(np.asarray(k2, dtype=float))
    hi, lo = np.maximum(a, b), np.minimum(a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(hi > 0, lo / np.where(hi > 0, hi, 1.0), 1.0)
    return np.where(np.isfinite(r), r, 1.0)


def curvature_target(r_c, phi, ratio=1.0):
    """Target element size (world) where curvature binds:
    ``anisotropic_fraction(ratio) * d_phi`` (eq. 8), ``ratio`` = |k2| / |k1|
    of the surface there; the default 1 gives ``TARGET_FRACTION * d_phi``
    (an umbilic point, the conservative end); a curve's own curvature
    uses ratio 0 (it bends along itself only, ``cad/edges.py``)."""
    return anisotropic_fraction(ratio) * spanning_angle_size(r_c, phi)


def radius_from_normals(h, dot):
    """r_c = (h/2) / sqrt((1 - N_A.N_B)/2) (eq. 9); inf where the normals agree.

    ``h`` the world chords between A and B, ``dot`` N_A . N_B (unit normals).
    """
    h = np.asarray(h, dtype=float)
    s = np.sqrt(np.maximum(0.0, 0.5 * (1.0 - np.asarray(dot, dtype=float))))
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(s > 1e-12, 0.5 * h / np.where(s > 1e-12, s, 1.0), np.inf)
    return r


def _check_bounds(bounds):
    try:
        umin, umax, vmin, vmax = (float(b) for b in bounds)
    except (TypeError, ValueError):
        raise TypeError("bounds must be (umin, umax, vmin, vmax)")
    if not all(math.isfinite(b) for b in (umin, umax, vmin, vmax)) or not (
            umax > umin and vmax > vmin):
        raise ValueError("bounds must be finite with umax > umin and vmax > vmin, got %r"
                         % (bounds,))
    return umin, umax, vmin, vmax


def grid_shape(surface, bounds, max_points=MAX_GRID):
    """(N, M) grid points along u and v, from the world extents (metric).

    World extents: mean sqrt(E) times the u range, mean sqrt(G) times the v
    range, sampled on a 5 x 5 grid.  The longer extent gets ``max_points``.
    """
    umin, umax, vmin, vmax = _check_bounds(bounds)
    s = (np.arange(5) + 0.5) / 5
    uu, vv = np.meshgrid(umin + s * (umax - umin), vmin + s * (vmax - vmin), indexing="ij")
    efg = as_surface(surface).metric(np.column_stack([uu.ravel(), vv.ravel()]))
    lu = np.sqrt(np.maximum(efg[:, 0], 0)).mean() * (umax - umin)
    lv = np.sqrt(np.maximum(efg[:, 2], 0)).mean() * (vmax - vmin)
    if not (lu > 0 or lv > 0):
        return max_points, max_points
    big = max(lu, lv)

    def count(length):
        return int(min(max_points, max(2, round(max_points * length / big))))
    return count(lu), count(lv)


@dataclass
class CurvaturePlan:
    """Quadtree leaves (nothing inserted).

    centroid (n, 2) uv, d_phi (n,) world (inf on flat leaves), r_c (n,)
    world, angle (n,) spanned angle in radians, depth (n,) quadtree level,
    inside (n,) the trimming mask; grid the root grid points (N, M);
    normal_calls the number of batched normal evaluations (one per level);
    ratio (n,) |k2| / |k1| of the leaf (``_cell_ratio``), which sets its
    target fraction (:func:`anisotropic_fraction`); min_size (world) the
    floor the plan was made with.
    """
    centroid: np.ndarray
    d_phi: np.ndarray
    r_c: np.ndarray
    angle: np.ndarray
    depth: np.ndarray
    inside: np.ndarray
    grid: tuple
    normal_calls: int
    phi: float
    ratio: np.ndarray = None
    min_size: float = 0.0


@dataclass
class CurvatureReport:
    """Counts: leaves, proposals inside the trimming, inserted vertices."""
    plan: CurvaturePlan
    epsilon: float
    proposed: int
    inserted: int
    size: np.ndarray
    inserted_mask: np.ndarray

    def summary(self):
        p = self.plan
        return ("curvature (phi %.4g deg): grid %dx%d, %d leaves (max depth %d), "
                "%d inside, %d inserted (epsilon %.3g), %d normal calls"
                % (p.phi, p.grid[0], p.grid[1], len(p.depth),
                   int(p.depth.max()) if len(p.depth) else 0, self.proposed,
                   self.inserted, self.epsilon, p.normal_calls))


def _cell_ratio(p, n):
    """(|k2| / |k1|, |k1|) of quadtree cells from their corner points ``p``
    and unit normals ``n`` (both (c, 4, 3), corners counter-clockwise from
    (u, v)).

    Differences over the cell give X_u, X_v, N_u, N_v; the first and second
    fundamental forms I = [X_a . X_b], II = -[X_a . N_b] (symmetrized) give
    the shape operator I^-1 II, whose eigenvalues are the principal
    curvatures.  Exact on spheres (N = X / r) and cylinders; ratio 1 (the
    conservative end) and |k1| 0 (no say) where I is singular (a pole);
    ratio 1 where nothing bends."""
    xu = 0.5 * ((p[:, 1] - p[:, 0]) + (p[:, 2] - p[:, 3]))
    xv = 0.5 * ((p[:, 3] - p[:, 0]) + (p[:, 2] - p[:, 1]))
    nu = 0.5 * ((n[:, 1] - n[:, 0]) + (n[:, 2] - n[:, 3]))
    nv = 0.5 * ((n[:, 3] - n[:, 0]) + (n[:, 2] - n[:, 1]))

    def dot(a, b):
        return np.einsum("ij,ij->i", a, b)
    e, f, g = dot(xu, xu), dot(xu, xv), dot(xv, xv)
    l, m, nn = -dot(xu, nu), -0.5 * (dot(xu, nv) + dot(xv, nu)), -dot(xv, nv)
    det_i = e * g - f * f
    ok = det_i > 1e-12 * np.maximum(e * g, 1e-300)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_gauss = (l * nn - m * m) / det_i
        k_mean = 0.5 * (e * nn - 2.0 * f * m + g * l) / det_i
        disc = np.sqrt(np.maximum(k_mean * k_mean - k_gauss, 0.0))
    ratio = curvature_ratio(k_mean + disc, k_mean - disc)
    k1 = np.abs(k_mean) + disc
    return np.where(ok, ratio, 1.0), np.where(ok & np.isfinite(k1), k1, 0.0)


class _Corners:
    """Normals and points at quadtree corners on an integer lattice, cached."""

    def __init__(self, surface, origin, step, width):
        self.surface, self.origin, self.step, self.width = surface, origin, step, width
        self.keys = np.zeros(0, dtype=np.int64)
        self.normal = np.zeros((0, 3))
        self.xyz = np.zeros((0, 3))
        self.calls = 0

    def get(self, iu, iv):
        key = iu * self.width + iv
        need = np.setdiff1d(np.unique(key), self.keys, assume_unique=True)
        if len(need):
            uv = self.origin + np.column_stack([need // self.width, need % self.width]) * self.step
            n = np.asarray(self.surface.normal(uv), dtype=float)
            p = np.asarray(self.surface.xyz(uv), dtype=float)
            self.calls += 1
            n = n / np.linalg.norm(n, axis=1)[:, None]
            keys = np.concatenate([self.keys, need])
            rank = np.argsort(keys)
            self.keys = keys[rank]
            self.normal = np.concatenate([self.normal, n])[rank]
            self.xyz = np.concatenate([self.xyz, p])[rank]
        pos = np.searchsorted(self.keys, key)
        return self.normal[pos], self.xyz[pos]


def plan_curvature(surface, bounds, phi, inside=None, min_size=0.0, max_depth=6,
                   grid=None):
    """Build the quadtree and size its leaves (eq. 8, 9); insert nothing.

    ``bounds`` the uv rectangle (umin, umax, vmin, vmax); ``phi`` the
    maximum spanning angle in degrees, in (0, 180); ``inside(uv) -> bool``
    the trimming (default: everything inside); ``min_size`` world;
    ``max_depth`` quadtree levels below the root grid; ``grid`` (N, M)
    overrides :func:`grid_shape`.
    """
    surface = as_surface(surface)
    phi_rad = _check_phi(phi)
    umin, umax, vmin, vmax = _check_bounds(bounds)
    try:
        min_size = float(min_size)
    except (TypeError, ValueError):
        raise TypeError("min_size must be a number, got %r" % (min_size,))
    if not (min_size >= 0.0 and math.isfinite(min_size)):
        raise ValueError("min_size must be a finite length >= 0, got %r" % (min_size,))
    if isinstance(max_depth, bool) or int(max_depth) != max_depth or not 0 <= max_depth <= 20:
        raise ValueError("max_depth must be a whole number in [0, 20], got %r" % (max_depth,))
    max_depth = int(max_depth)
    if grid is None:
        nu, nv = grid_shape(surface, bounds)
    else:
        nu, nv = check_quadtree_grid(grid, "grid")
    scale = 1 << max_depth
    step = np.array([(umax - umin) / ((nu - 1) * scale), (vmax - vmin) / ((nv - 1) * scale)])
    width = (nv - 1) * scale + 1
    corners = _Corners(surface, np.array([umin, vmin]), step, width)

    iu, iv = np.meshgrid(np.arange(nu - 1) * scale, np.arange(nv - 1) * scale, indexing="ij")
    cu, cv = iu.ravel(), iv.ravel()
    leaves = []
    min_dot_floor = math.cos(phi_rad)
    for depth in range(max_depth + 1):
        if not len(cu):
            break
        h = scale >> depth
        qu = np.stack([cu, cu + h, cu + h, cu], axis=1)
        qv = np.stack([cv, cv, cv + h, cv + h], axis=1)
        n, p = corners.get(qu.ravel(), qv.ravel())
        n = n.reshape(-1, 4, 3)
        p = p.reshape(-1, 4, 3)
        dots = np.stack([np.einsum("ij,ij->i", n[:, a], n[:, b]) for a, b in _PAIRS], axis=1)
        chords = np.stack([np.linalg.norm(p[:, a] - p[:, b], axis=1) for a, b in _PAIRS], axis=1)
        dots = np.clip(dots, -1.0, 1.0)
        r_c = radius_from_normals(chords, dots).min(axis=1)
        min_dot = dots.min(axis=1)
        side = chords[:, :4].max(axis=1)
        split = (min_dot < min_dot_floor) & (side >= 2.0 * min_size)
        if depth == max_depth:
            split[:] = False
        stay = ~split
        ratio, k1 = _cell_ratio(p[stay], n[stay])
        # eq. 9 on the six corner pairs sees |S t| along their directions
        # only, up to cos 22.5 deg = 0.92 of k1 when k1 runs between them
        # (splinecage's leaves: radii 15 % above OCC's at the 90th
        # percentile); the shape operator's |k1| sees every direction
        with np.errstate(divide="ignore"):
            r_k1 = np.where(k1 > 0, 1.0 / np.where(k1 > 0, k1, 1.0), np.inf)
        leaves.append((cu[stay], cv[stay], np.full(stay.sum(), depth),
                       np.minimum(r_c[stay], r_k1), np.arccos(min_dot[stay]), h, ratio))
        hh = h // 2
        su, sv = cu[split], cv[split]
        cu = np.concatenate([su, su + hh, su, su + hh])
        cv = np.concatenate([sv, sv, sv + hh, sv + hh])

    cen, dep, rad, ang, rat = [], [], [], [], []
    for lu, lv, d, r, a, h, q in leaves:
        cen.append(np.column_stack([lu + 0.5 * h, lv + 0.5 * h]) * step + [umin, vmin])
        dep.append(d)
        rad.append(r)
        ang.append(a)
        rat.append(q)
    centroid = np.concatenate(cen)
    r_c = np.concatenate(rad)
    d_phi = 2.0 * r_c * math.sin(0.5 * phi_rad)
    if inside is None:
        mask = np.ones(len(centroid), dtype=bool)
    else:
        mask = np.asarray(inside(centroid), dtype=bool).reshape(-1)
        if mask.shape != (len(centroid),):
            raise ValueError("inside(uv) must return one bool per point")
    return CurvaturePlan(centroid=centroid, d_phi=d_phi, r_c=r_c,
                         angle=np.concatenate(ang), depth=np.concatenate(dep),
                         inside=mask, grid=(nu, nv), normal_calls=corners.calls,
                         phi=float(phi), ratio=np.concatenate(rat), min_size=min_size)


def graded_size(background, surface, uv, lip, cap=np.inf):
    """(m,) world sizes at uv points (m, 2): min over the background mesh's
    vertices v (corners excluded) of d_v + lip |X - X_v| (world chord), and
    ``cap``: the largest size that grows from every sizing vertex by at
    most ``lip`` per unit length (the edges' grading rule, ``cad/edges.py``)."""
    uv = np.asarray(uv, dtype=float).reshape(-1, 2)
    keep = np.asarray(background.sources) != "corner"
    out = np.full(len(uv), float(cap))
    if not len(uv) or not keep.any():
        return out
    src = np.asarray(surface.xyz(np.asarray(background.points)[keep]), dtype=float)
    d_src = np.asarray(background.sizes, dtype=float)[keep]
    x = np.asarray(surface.xyz(uv), dtype=float)
    for k in range(0, len(x), 512):
        dist = np.linalg.norm(x[k:k + 512, None, :] - src[None], axis=2)
        out[k:k + 512] = np.minimum(out[k:k + 512], (d_src[None] + lip * dist).min(axis=1))
    return out


def add_curvature_vertices(background, surface, phi, bounds=None, inside=None,
                           min_size=0.0, max_depth=6, grid=None, epsilon=0.05,
                           floor=None, grading=None, max_size=np.inf):
    """Insert curvature sizing vertices (source ``"curvature"``) into ``background``.

    ``bounds`` defaults to the background mesh's uv bounds.  Each leaf inside
    the trimming proposes ``min(anisotropic_fraction(ratio) * d_phi, size
    before)`` (world, ratio = |k2| / |k1| of the leaf); proposals go
    through ``background.insert_if_changes(..., epsilon)`` in increasing
    size.  The background mesh must already hold the boundary vertices.
    No proposal is below ``min_size`` (world): where the curvature radius
    vanishes (a cone's apex) that is the size asked for. ``floor``: optional
    ``floor(uv (m, 2)) -> (m,)`` world sizes, a further lower bound per
    point (the caller's, e.g. near poles).
    ``grading``: None (the paper: the size before is the interpolated
    one) or a growth ratio g > 1: the size before is then at least
    :func:`graded_size` with lip 2 (g - 1) / (g + 1), capped at
    ``max_size`` (world; the global size), so that a small boundary size
    spreads into the face no further than it grows at the rate g, as the
    edges' sizes do (a fillet's small boundary sizes otherwise shrink a flat
    neighbor's whole interior: trj7's Face27, interpolated 0.74 at the
    median against its curvature target 1.13).
    Returns a :class:`CurvatureReport`.
    """
    epsilon = check_epsilon(background, epsilon)
    plan = plan_curvature(surface, background.bounds if bounds is None else bounds, phi,
                          inside=inside, min_size=min_size, max_depth=max_depth, grid=grid)
    idx = np.nonzero(plan.inside)[0]
    uv = plan.centroid[idx]
    if len(idx) >= _background.BATCH_MIN:
        before = background.sizes_at(uv)
    else:
        before = np.array([background.size_at(u, v) for u, v in uv.tolist()], dtype=float)
    current = before
    if grading is not None and len(idx):
        g = float(grading)
        if not (g > 1.0 and math.isfinite(g)):
            raise ValueError("grading must be a growth ratio > 1, got %r" % (grading,))
        graded = graded_size(background, as_surface(surface), uv, 2.0 * (g - 1.0) / (g + 1.0),
                             cap=max_size)
        before = np.maximum(before, graded)
    target = anisotropic_fraction(plan.ratio[idx]) * plan.d_phi[idx]
    # r_c -> 0 at a cone's apex: the spanning angle alone would ask for
    # sizes down to round-off (and interpolated sizes of either sign)
    size = np.maximum(np.minimum(target, before), min_size)
    if floor is not None and len(uv):
        low = np.asarray(floor(uv), dtype=float).reshape(-1)
        if low.shape != size.shape:
            raise ValueError("floor(uv) must return one size per point")
        size = np.maximum(size, np.nan_to_num(low, nan=0.0))
    good = np.isfinite(size) & (size > 0)
    idx, uv, size, before, target, current = (idx[good], uv[good], size[good], before[good],
                                              target[good], current[good])
    # every leaf is judged, also where curvature does not bind (its proposal
    # is then the size before): a smaller curvature size inserted nearby
    # has spread over it, and the filter puts the size before back where
    # it is now more than epsilon off (the paper's rule; skipping such
    # leaves left sizes 10 % off d_before in the flat part of Figure 9)
    rank = np.argsort(size, kind="stable")
    mask = np.zeros(len(plan.centroid), dtype=bool)
    # insert_if_changes on each in turn, with batched interpolation
    # with grading, a proposal that curvature does not bind is the
    # grading's (a transition, the boundary layers' name)
    source = np.full(len(size), CURVATURE, dtype=object)
    if grading is not None:
        source[target > before] = TRANSITION
    mask[idx[rank]] = background.insert_many_if_changes(uv[rank], size[rank], epsilon,
                                                        source[rank].tolist(),
                                                        current=current[rank])
    full = np.full(len(plan.centroid), np.nan)
    full[idx] = size
    return CurvatureReport(plan=plan, epsilon=epsilon, proposed=len(idx),
                           inserted=int(mask.sum()), size=full, inserted_mask=mask)
