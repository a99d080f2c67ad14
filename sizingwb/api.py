"""The macro API: sizing fields on CAD faces, reachable with ``import sizingwb``.

::

    import sizingwb
    field = sizingwb.SizingField(shape_or_faces, global_size=5.0, min_size=None,
                                 max_spanning_angle=None,   # degrees, None = off
                                 epsilon=0.05, interpolation="natural")
    field.add_boundary_layer(edges, first_size=0.05, layers=5, growth=2.0)
    field.build()
    fs = field.face(0)                  # one entry per face, in the order given
    fs.size_at(u, v); fs.sizes_at(uv_array)
    fs.background_points, fs.background_triangles, fs.background_sizes
    fs.sources                          # rule that placed each sizing vertex

Faces and edges may be Part objects or ``(document_object, "Face3")`` pairs
(the form FreeCAD selections give).  Every size is a world length in model
units (mm in FreeCAD); positions handed to ``size_at`` are the face's (u, v).

Pipeline per face (paper, "Background Mesh"; design.md "Data flow"): the
shared :class:`~sizingwb.cad.edges.EdgeMesh` discretises every edge once; the
face's boundary nodes in uv go into a :class:`BackgroundMesh` with the mean
length of their adjacent segments; boundary-layer and curvature sources then
add vertices through the epsilon filter.
"""

import math
import time

import numpy as np

from .core.background import METHODS, BackgroundMesh
from .core.delaunay import spatial_order
from .core.sources.boundary_layer import BoundaryLayer, LayerEdge, add_boundary_layers
from .core.sources.curvature import add_curvature_vertices, check_quadtree_grid
from .budget import Budget
from .errors import BuildCancelled, FaceBudgetExceeded, SizingError
from . import mesher as _mesher
from .mesher import MeshResult

__all__ = ["SizingField", "FaceSizing", "SizingError", "BuildCancelled",
           "estimate_edge_nodes", "mesh", "MeshResult"]

#: Refuse to discretise more edge nodes than this (an absurd size, not a mesh).
MAX_EDGE_NODES = 2_000_000


def _length(value, what, allow_none=False):
    if value is None and allow_none:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError("%s must be a number (a world length), got %r" % (what, value))
    if not (math.isfinite(v) and v > 0):
        raise ValueError("%s must be a positive finite length, got %r" % (what, value))
    return v


#: Curvature sizes within this many pole sizes (world) of a pole are held at
#: the pole's size (see _pole_floor).
POLE_REACH = 10.0


def _pole_floor(boundary, domain):
    """Lower bound for curvature sizes near the face's poles, or None.

    At a pole where the surface is not smooth (a cone's apex) the normal
    turns all the way round within any neighborhood, so no element size
    meets the spanning angle and eq. 8 asks for ever smaller elements
    (r_c -> 0). The fan of pole segments fixes the elements at the pole to
    the size of its nodes; within POLE_REACH such sizes of the pole point
    (world), curvature asks for no less. A sphere's pole nodes already carry
    its curvature size, so there it changes nothing."""
    pts, sizes = [], []
    for lp in boundary.loops:
        if not lp.pole.any():
            continue
        k = np.nonzero(lp.pole)[0]
        pts.append(lp.xyz[k])
        sizes.append(lp.sizes[k])
    if not pts:
        return None
    pts = np.concatenate(pts)
    sizes = np.concatenate(sizes)

    def floor(uv):
        x = np.asarray(domain.xyz(uv), dtype=float)
        d = np.linalg.norm(x[:, None, :] - pts[None, :, :], axis=2)
        near = d < POLE_REACH * sizes[None, :]
        return np.where(near, sizes[None, :], 0.0).max(axis=1)

    return floor


#: Relative distance (of the bounds' extent) outside a face's uv bounds that a
#: size query may be and still be answered (clamped onto the bounds).
ROUNDOFF = 1e-6


def _clamp_roundoff(bounds, uv):
    """uv (m, 2) with points outside ``bounds`` by at most ROUNDOFF of the
    extent moved onto them; points further out are left (the background mesh
    refuses them with a ValueError naming the point)."""
    uv = np.array(uv, dtype=float).reshape(-1, 2)
    u0, u1, v0, v1 = bounds
    tu, tv = ROUNDOFF * (u1 - u0), ROUNDOFF * (v1 - v0)
    for k, (lo, hi, t) in enumerate(((u0, u1, tu), (v0, v1, tv))):
        c = uv[:, k]
        near = ((c < lo) & (c >= lo - t)) | ((c > hi) & (c <= hi + t))
        if near.any():
            c[near] = np.clip(c[near], lo, hi)
    return uv


class _BudgetedSurface:
    """The face domain's surface callables (xyz, normal, metric, d1),
    checking a face budget at each call; everything else is the domain's."""

    def __init__(self, domain, budget):
        self._domain = domain
        self._budget = budget

    def __getattr__(self, name):
        return getattr(self._domain, name)

    def xyz(self, uv):
        self._budget.check()
        return self._domain.xyz(uv)

    def normal(self, uv):
        self._budget.check()
        return self._domain.normal(uv)

    def metric(self, uv):
        self._budget.check()
        return self._domain.metric(uv)

    def d1(self, uv):
        self._budget.check()
        return self._domain.d1(uv)


def _face_grading(edge_mesh):
    """The ``grading`` argument of add_curvature_vertices (FACE_GRADING)."""
    if FACE_GRADING is True:
        return edge_mesh.growth_ratio
    return FACE_GRADING or None


def _reason(exc):
    """A one-line reason for a face failure (the face name is added by the
    caller when the message does not carry it)."""
    reason = getattr(exc, "reason", None)
    if reason:
        return str(reason)
    msg = str(exc) or type(exc).__name__
    if not isinstance(exc, (ValueError, FaceBudgetExceeded)):
        msg = "%s: %s" % (type(exc).__name__, msg)
    return msg


#: Growth ratio of the sizes spreading from the sizing vertices into a face
#: (``add_curvature_vertices(grading=)``, with a spanning angle): a number
#: > 1, True for the edges' ``growth_ratio`` (1.25), False for the paper's
#: rule (the interpolated size before curvature, unbounded spread of small
#: boundary sizes; about 1.3x the triangles on hammer and as1, see
#: docs/architecture.md).
#:
#: 1.5 (lip = 2 (g - 1) / (g + 1) = 0.4), faster than the edges' 1.25
#: (lip 0.22): natural neighbors carry a fine edge's size far into the
#: face beside it (bug24595's Face19, a 1.6 mm wide strip along a 12 mm
#: thread edge at min size 0.038 beside an r = 0.064 fillet: 0.29 at
#: mid-width against 1.6 on the far edge; 2 833 triangles, Gmsh 361), and
#: at lip 0.22 the graded floor lifts little of it.  Curvature still caps
#: every leaf.  Measured with h = diagonal / 40, min h / 100, phi = 20
#: against Gmsh 4.15 (one thread), triangles 1.25 -> 1.5 (Gmsh): CrankArm
#: 12 080 -> 11 666 (8 280), bug24595 33 676 -> 31 156 (18 822), trj7
#: 12 440 -> 11 648 (9 298).  Faster costs the size conformity that
#: tests/cad/test_mesh.py bars at 90 % of edges within their target's
#: range: the M6 screw's solid at h = diagonal / 25 had 93.0 % at 1.25,
#: 91.7 % at 1.5, 89.0 % at 2 and 89.3 % at 3 (3, the triangulator's
#: gradation cap, gave CrankArm 11 076, bug24595 26 550, trj7 10 906).
FACE_GRADING = 1.5

#: A face whose area is below this fraction of its bounding box diagonal
#: squared is a zero-area face: it has nothing to mesh.
ZERO_AREA = 1e-12


def estimate_edge_nodes(faces, size):
    """Rough count of edge nodes at a uniform ``size``: the faces' edge
    lengths over ``size``, halved since an edge usually bounds two faces."""
    return 0.5 * sum(e.Length for f in faces for e in f.Edges) / size


#: The edge mesh's per-edge jobs go to the build's workers from this many
#: edges (below it the pool costs more than the jobs: about 1 ms an edge),
#: in EDGE_CHUNKS chunks per worker (one job per edge spent more on the
#: pool's traffic than on the job).
EDGE_JOBS_MIN = 64
EDGE_CHUNKS = 8


def _edge_chunk_job(edge_mesh, k, arg):
    """Worker job: ``function(edge_mesh, i, a)`` for each (i, a) of a chunk."""
    function, chunk = arg
    return [function(edge_mesh, i, a) for i, a in chunk]


def _edge_mapper(workers, cancel):
    """An EdgeMesh ``mapper`` running its per-edge jobs in chunks on
    ``workers`` forked processes (:func:`sizingwb.parallel.run_jobs`, this
    process being one); the chunks a pool could not run are run here, so
    an error in a job is raised as in a serial build."""
    from . import parallel

    def mapper(edge_mesh, function, jobs):
        n = len(jobs)
        k = max(1, min(n, EDGE_CHUNKS * workers)) if n >= EDGE_JOBS_MIN else 1
        bounds = [n * c // k for c in range(k + 1)]
        chunks = [jobs[bounds[c]:bounds[c + 1]] for c in range(k)]
        out = [None] * k
        if k > 1:
            try:
                for c, values in parallel.run_jobs(
                        edge_mesh, [(_edge_chunk_job, c, (function, ch))
                                    for c, ch in enumerate(chunks)], workers, cancel=cancel):
                    out[c] = values
            except parallel.ParallelUnavailable:
                pass
        for c, ch in enumerate(chunks):
            if out[c] is None:
                out[c] = _edge_chunk_job(edge_mesh, c, (function, ch))
        return [v for values in out for v in values]
    return mapper


class FaceSizing:
    """The sizing function of one face: ``d = f(u, v)`` in world lengths.

    Attributes: ``name``, ``face`` (Part.Face), ``domain``
    (:class:`~sizingwb.cad.face.FaceDomain`), ``boundary``
    (:class:`~sizingwb.cad.edges.FaceBoundary`), ``background``
    (:class:`BackgroundMesh`), ``layer_report`` and ``curvature_report``
    (None when that source is off), ``error`` (a message when the face was
    skipped because its loops could not be built; the rest is then None),
    ``build_time`` (s), ``warnings`` (messages about repairs: a gap closed
    within tolerance, a pcurve built by projection, the fallback route),
    ``estimate`` (the mesher's expected triangle count, kept by the build:
    :func:`sizingwb.mesher.stored_estimate`).
    """

    def __init__(self, name, face):
        self.name = name
        self.face = face
        self.domain = None
        self.boundary = None
        self.background = None
        self.layer_report = None
        self.curvature_report = None
        self.error = None
        self.build_time = 0.0
        self.warnings = []
        self.estimate = None   # (key, expected triangles): mesher.store_estimate

    @property
    def ok(self):
        """True when the face has a sizing function."""
        return self.background is not None

    def __getstate__(self):
        # a worker's result travels without its Part objects (see attach)
        state = self.__dict__.copy()
        state["face"] = None
        return state

    def attach(self, face):
        """Give a FaceSizing that came from a worker process (pickled
        without Part objects) this process's ``face`` again; returns self
        (unchanged when it has that face already: it was built here)."""
        if self.face is face:
            return self
        self.face = face
        if self.domain is not None:
            self.domain.attach(face)
        return self

    def _bg(self):
        if self.background is None:
            raise SizingError("face %s has no sizing function: %s"
                              % (self.name, self.error or "field not built"))
        return self.background

    def size_at(self, u, v, method=None):
        """Target size (world length) at the face's uv point (u, v); a point
        outside the bounds by round-off (ROUNDOFF of the extent) is clamped."""
        bm = self._bg()
        u, v = _clamp_roundoff(bm.bounds, np.array([[float(u), float(v)]]))[0]
        return bm.size_at(u, v, method)

    def sizes_at(self, uv, method=None):
        """Target sizes (world lengths) at (m, 2) uv points (batched); points
        outside the bounds by round-off are clamped."""
        bm = self._bg()
        return bm.sizes_at(_clamp_roundoff(bm.bounds, uv), method)

    @property
    def background_points(self):
        """(n, 2) uv positions of the background mesh's vertices."""
        return self._bg().points

    @property
    def background_triangles(self):
        """(m, 3) Delaunay triangles of the background mesh (uv)."""
        return self._bg().triangles

    @property
    def background_sizes(self):
        """(n,) sizes (world) at the background vertices."""
        return self._bg().sizes

    @property
    def sources(self):
        """(n,) rule per background vertex: corner, boundary, layer,
        transition or curvature."""
        return self._bg().sources

    def __repr__(self):
        if self.ok:
            return "<FaceSizing %s: %d sizing vertices>" % (self.name, len(self.background))
        return "<FaceSizing %s: %s>" % (self.name, self.error or "not built")


class SizingField:
    """Neighborhood-based sizing functions on CAD faces (Owen & Saigal).

    Parameters
    ----------
    shape_or_faces : Part.Shape, Part.Face, document object, selection pairs
        The faces to size, in order (a solid means all its faces).
    global_size : float
        d_global, the largest element size (world length).
    min_size : float or None
        Lower bound of the sizing function (world length): curvature sizes
        and boundary sizes are kept above it; curvature uses global/1000
        when it is None.  The sizing function never exceeds global_size.
    max_spanning_angle : float or None
        phi in degrees, 0 < phi < 180; None switches curvature sizing off.
    epsilon : float
        The insertion filter: a vertex is added only if it changes the
        interpolated size by more than this fraction (paper: 5 %).
    interpolation : {"natural", "linear"}
    quadtree_grid : (N, M) or None
        Root grid of the curvature quadtree, 2 <= N, M <= 10 (checked
        here); None chooses it from each face's aspect.
    heal : bool
        Repair an invalid shape first with FreeCAD's own tools
        (:func:`sizingwb.cad.heal.heal_shape`: ``fix``, ``sewShape``,
        ``removeSplitter`` where safe); what changed is in ``heal_report``.
        Valid shapes are left alone.
    proximity : bool
        Cap the boundary sizes of faces narrower than the size at
        ``PROXIMITY_FACTOR`` times their width (``core/sources/proximity.py``):
        chamfer rings and fillet strips then keep angles above about 20
        degrees, at the cost of finer neighbors.  Default True.
    face_budget : float or None
        Seconds each face may take to build (and, in :func:`mesh`, to
        mesh); a face that runs out is a recorded failure naming the budget,
        never a hang.  None: no limit.
    """

    def __init__(self, shape_or_faces, global_size=5.0, min_size=None,
                 max_spanning_angle=None, epsilon=0.05, interpolation="natural",
                 quadtree_grid=None, heal=False, face_budget=None, proximity=True):
        from .cad.selection import faces_from_selection
        self.global_size = _length(global_size, "global_size")
        self.min_size = _length(min_size, "min_size", allow_none=True)
        if self.min_size is not None and self.min_size > self.global_size:
            raise ValueError("min_size (%g) must not exceed global_size (%g)"
                             % (self.min_size, self.global_size))
        if max_spanning_angle is not None:
            try:
                phi = float(max_spanning_angle)
            except (TypeError, ValueError):
                raise TypeError("max_spanning_angle must be a number of degrees")
            if not (0.0 < phi < 180.0):
                raise ValueError("max_spanning_angle must be in (0, 180) degrees, got %r"
                                 % (max_spanning_angle,))
            max_spanning_angle = phi
        self.max_spanning_angle = max_spanning_angle
        try:
            self.epsilon = float(epsilon)
        except (TypeError, ValueError):
            raise TypeError("epsilon must be a number, got %r" % (epsilon,))
        if not (0.0 <= self.epsilon < 1.0):
            raise ValueError("epsilon must be in [0, 1), got %r" % (epsilon,))
        if interpolation not in METHODS:
            raise ValueError("interpolation must be one of %s, got %r" % (METHODS, interpolation))
        self.interpolation = interpolation
        self.quadtree_grid = check_quadtree_grid(quadtree_grid)
        self.proximity = bool(proximity)
        self.face_budget = None if face_budget is None else _length(face_budget,
                                                                     "face_budget")
        self.heal_report = None
        if heal and getattr(shape_or_faces, "ShapeType", None) not in (None, "Face") \
                and getattr(shape_or_faces, "Faces", None):
            from .cad.heal import heal_shape
            shape_or_faces, self.heal_report = heal_shape(shape_or_faces)
        named = faces_from_selection(shape_or_faces)
        self.face_names = [n for n, _ in named]
        self.input_faces = [f for _, f in named]
        self.layers = []          # [(edge name, Part.Edge, BoundaryLayer)]
        self.faces = []
        self.edge_mesh = None
        self.build_time = 0.0
        #: processes the last build used, and why it ran serially if the
        #: worker pool could not be used (None otherwise)
        self.workers = 1
        self.parallel_note = None

    # ------------------------------------------------------------ input
    def add_boundary_layer(self, edges, first_size, layers=None, growth=None,
                           thickness=None, transition=None):
        """Put a boundary layer on ``edges`` (on the field's faces).

        ``first_size`` is alpha; give ``layers`` or ``thickness`` (beta) and
        ``growth`` (> 1) or ``transition`` (chi), world lengths.  Returns the
        :class:`BoundaryLayer` specification.
        """
        from .cad.selection import edges_from_selection
        alpha = _length(first_size, "first_size")
        if self.min_size is not None and alpha < self.min_size:
            raise ValueError("first_size (%g) is below min_size (%g)" % (alpha, self.min_size))
        if alpha >= self.global_size:
            raise ValueError("first_size (%g) must be smaller than global_size (%g)"
                             % (alpha, self.global_size))
        spec = BoundaryLayer(first_size=alpha, thickness=thickness, transition=transition,
                             layers=layers, growth=growth)
        named = edges_from_selection(edges, self.input_faces)
        for name, edge in named:
            self.layers.append((name, edge, spec))
        self.faces = []
        return spec

    # ------------------------------------------------------------ build
    def build(self, progress=None, cancel=None, max_triangles=_mesher.MAX_TRIANGLES,
              workers=None, executor=None):
        """Build every face's sizing function; returns self.

        ``progress(done, total, face_name)`` is called after each face;
        ``cancel()`` returning True stops with :class:`BuildCancelled` and
        leaves the field unbuilt.  A face whose loops cannot be built is
        reported in ``face(i).error`` and skipped (see :attr:`failed`).
        Before any work, refuses (:class:`SizingError`, with the count) a
        global size whose mesh would have more than ``max_triangles``
        triangles even if every element had the global size (None: no
        limit): the faces' area over the equilateral triangle's.

        ``workers``: processes building faces at once (None: every core
        when there are at least :data:`sizingwb.parallel.AUTO_MIN_FACES`
        faces; 1: serial, in this process); ``executor``: any
        ``concurrent.futures.Executor`` to run the face jobs instead (a
        ``dask.distributed`` client's ``get_executor()``).  The edges are
        discretised here first, so the result does not depend on either.
        """
        from . import parallel
        t0 = time.perf_counter()
        if max_triangles is not None:
            area = sum(f.Area for f in self.input_faces)
            least = area / (math.sqrt(3.0) / 4.0 * self.global_size ** 2)
            if least > max_triangles:
                raise SizingError(
                    "global size %g would give at least %.3g triangles on these faces "
                    "(%.4g of area; limit %d): refusing; raise the size or max_triangles"
                    % (self.global_size, least, area, max_triangles))
        smallest = min([self.global_size] + [spec.first_size for _, _, spec in self.layers]
                       + ([self.min_size] if self.min_size else []))
        est = estimate_edge_nodes(self.input_faces, smallest)
        if est > MAX_EDGE_NODES:
            raise SizingError("sizes down to %g would put about %.3g nodes on the edges "
                              "(limit %d): the size is absurd for this model"
                              % (smallest, est, MAX_EDGE_NODES))
        total = len(self.input_faces)
        n = parallel.resolve_workers(workers, total, total >= parallel.AUTO_MIN_FACES,
                                     executor)
        self._build_edges(workers=n if parallel.forks(executor) else 1, cancel=cancel)
        self.parallel_note = None
        faces = None
        if n > 1:
            try:
                faces = self._build_parallel(n, executor, progress, cancel)
            except parallel.ParallelUnavailable as exc:
                self.parallel_note = "built serially: %s" % exc
        if faces is None:
            faces = []
            for i, name in enumerate(self.face_names):
                if cancel is not None and cancel():
                    raise BuildCancelled("sizing field build cancelled at face %d of %d"
                                         % (i, total))
                faces.append(self._build_face_sizing(i))
                if progress is not None:
                    progress(i + 1, total, name)
        self.faces = faces
        self.build_time = time.perf_counter() - t0
        self.workers = n if self.parallel_note is None else 1
        return self

    def _build_edges(self, workers=1, cancel=None):
        """The shared EdgeMesh of the input faces and the boundary-layer
        edges' ids in it (the first step of build, the same in workers).
        With ``workers`` > 1 its per-edge jobs run in forked workers (the
        same values: the workers are copies of this process)."""
        from .cad.edges import EdgeMesh
        layer_alpha = {}
        for _, edge, spec in self.layers:
            layer_alpha[edge] = spec.first_size
        self.edge_mesh = EdgeMesh(self.input_faces, self.global_size, min_size=self.min_size,
                                  max_spanning_angle=self.max_spanning_angle,
                                  layer_edges=layer_alpha or None, proximity=self.proximity,
                                  mapper=_edge_mapper(workers, cancel) if workers > 1 else None)
        layer_ids = {}
        for _, edge, spec in self.layers:
            layer_ids[self.edge_mesh.edge_id(edge)] = spec
        self._layer_ids = layer_ids

    def _build_face_sizing(self, i, routes=(False, True)):
        """A new FaceSizing of input face i, built (errors recorded in it)."""
        from .cad.edges import face_boundary
        from .cad.face import FaceDomain, FaceDomainError
        fs = FaceSizing(self.face_names[i], self.input_faces[i])
        tf = time.perf_counter()
        self._build_one(fs, self._layer_ids, FaceDomain, FaceDomainError, face_boundary,
                        routes=routes)
        fs.build_time = time.perf_counter() - tf
        # the mesher's triangle estimate, here in the face's job rather than
        # serially before the mesh jobs (0.43 s of the bearing's 8.2 s); not
        # in build_time, which times the sizing function alone
        _mesher.store_estimate(fs, i)
        return fs

    def _build_parallel(self, n, executor, progress, cancel):
        from . import parallel
        total = len(self.input_faces)
        faces = [None] * total
        jobs = [(_build_job, i, None) for i in range(total)]
        done = 0
        for j, fs in parallel.run_jobs(self, jobs, n, executor=executor, cancel=cancel):
            faces[j] = fs.attach(self.input_faces[j])
            done += 1
            if progress is not None:
                progress(done, total, fs.name)
        return faces

    def rebuild_projected(self, i):
        """Rebuild face i through the fallback route only (loops projected
        from the 3D boundary); returns its new FaceSizing, replacing the old
        one (the mesher's second route when the triangulator refuses the
        face's pcurve loops)."""
        fs = self.projected_face_sizing(i)
        self.faces[i] = fs
        return fs

    def projected_face_sizing(self, i):
        """A new FaceSizing of face i through the fallback route only (see
        rebuild_projected), leaving ``faces`` unchanged."""
        fs = self._build_face_sizing(i, routes=(True,))
        if fs.ok:
            fs.warnings.insert(0, "loops rebuilt by projecting the 3D boundary onto the "
                                  "surface")
        return fs

    def _build_one(self, fs, layer_ids, FaceDomain, FaceDomainError, face_boundary,
                   routes=(False, True)):
        """Build one face; no per-face error escapes: it becomes ``fs.error``.

        Main route: loops from the face's pcurves.  When that fails on any
        error, the fallback route rebuilds the domain from the 3D boundary
        (every pcurve replaced by a projection of its 3D curve onto the
        surface, ``FaceDomain(project=True)``) and builds again."""
        face, name = fs.face, fs.name
        try:
            area = float(face.Area)
            scale = float(face.BoundBox.DiagonalLength)
        except Exception as exc:
            fs.error = "face %s: unreadable (%s)" % (name, exc)
            return
        if not area > ZERO_AREA * scale * scale:
            fs.error = "face %s: zero-area face (area %.3g), nothing to mesh" % (name, area)
            try:  # a broken face also has no area: name its loops' problem
                FaceDomain(face, name)
            except Exception as exc:
                fs.error = "face %s: %s (zero-area face)" % (name, _reason(exc))
            return
        first = None
        for project in routes:
            fs.domain = fs.boundary = fs.background = None
            fs.layer_report = fs.curvature_report = None
            budget = Budget(self.face_budget, "face %s" % name)
            try:
                fs.domain = FaceDomain(face, name, project=project)
                fs.boundary = face_boundary(fs.domain, self.edge_mesh)
                # the boundary nodes sit at other parameters than the loop
                # samples: the bounds must cover them too
                fs.domain.include(fs.boundary.uv)
                self._build_face(fs, layer_ids, budget)
            except BuildCancelled:
                raise
            except Exception as exc:
                if first is None:
                    first = _reason(exc)
                    if isinstance(exc, FaceBudgetExceeded):
                        break
                    continue
                fs.error = "face %s: %s (fallback through the 3D boundary: %s)" % (
                    name, first, _reason(exc))
                fs.domain = fs.boundary = fs.background = None
                return
            fs.warnings = list(fs.domain.warnings)
            if project and first is not None:
                fs.warnings.insert(0, "main route failed (%s); loops rebuilt by projecting "
                                      "the 3D boundary onto the surface" % first)
            return
        fs.error = "face %s: %s" % (name, first)
        fs.domain = fs.boundary = fs.background = None

    _layer_ids = {}

    def _build_face(self, fs, layer_ids, budget=None):
        domain, boundary = fs.domain, fs.boundary
        if budget is not None and budget.deadline is not None:
            domain = _BudgetedSurface(domain, budget)
        bm = BackgroundMesh(domain.bounds, interpolation=self.interpolation,
                            scale=_world_scale(fs.domain, boundary.uv))
        # boundary sizes are the mean adjacent segment lengths (paper,
        # "Background Mesh"), kept within the user's [min_size, global_size]:
        # segments may run 5 % long, and a CAD model's tiny edges are no
        # reason to ask for elements below min_size across the face
        lo = self.min_size or 0.0
        sizes = np.clip(boundary.sizes, lo, self.global_size)
        # randomized spatial order: in loop order a long straight wall makes
        # every insertion's cavity span the whole wall (quadratic time)
        for k in spatial_order(boundary.uv).tolist():
            bm.add_vertex(boundary.uv[k, 0], boundary.uv[k, 1], sizes[k], source="boundary")
        loops = [lp.uv for lp in boundary.loops]
        layer_edges = []
        for k, lp in enumerate(boundary.loops):
            for eid, spec in layer_ids.items():
                segs = np.nonzero((lp.edge_ids == eid) & ~lp.pole)[0]
                if len(segs):
                    layer_edges.append(LayerEdge(loop=k, segments=tuple(segs), layer=spec))
        if layer_edges:
            fs.layer_report = add_boundary_layers(
                bm, domain, loops, layer_edges, d_global=self.global_size,
                epsilon=self.epsilon, inside=domain.inside)
        if self.max_spanning_angle is not None:
            min_size = self.min_size if self.min_size is not None else self.global_size / 1000.0
            fs.curvature_report = add_curvature_vertices(
                bm, domain, self.max_spanning_angle, inside=domain.inside,
                min_size=min_size, grid=self.quadtree_grid, epsilon=self.epsilon,
                floor=_pole_floor(boundary, domain), grading=_face_grading(self.edge_mesh),
                max_size=self.global_size)
        fs.background = bm

    # ------------------------------------------------------------ results
    def face(self, i):
        """The :class:`FaceSizing` of the i-th input face."""
        if not self.faces:
            raise SizingError("call build() first")
        return self.faces[i]

    def __len__(self):
        return len(self.input_faces)

    def __iter__(self):
        return iter(self.faces)

    @property
    def failed(self):
        """[(face name, reason)] of the faces that were skipped."""
        return [(fs.name, fs.error) for fs in self.faces if not fs.ok]

    def failures_message(self):
        """The skipped faces as one line, ``"name: reason; ..."`` (the name
        not repeated when the reason already gives it); "" when none.  The
        one wording of the command line's and the mesher's errors."""
        return "; ".join(why if name in why else "%s: %s" % (name, why)
                         for name, why in self.failed)

    @property
    def warnings(self):
        """[(face name, message)]: repairs made on faces that were built
        (gaps closed within tolerance, pcurves projected, fallback route)."""
        return [(fs.name, w) for fs in self.faces for w in fs.warnings]

    def summary(self):
        """A dict of counts and timings, for reports."""
        ok = [fs for fs in self.faces if fs.ok]
        sources = {}
        for fs in ok:
            for s in fs.sources[4:]:
                sources[s] = sources.get(s, 0) + 1
        return {
            "faces": len(self.faces), "faces_ok": len(ok),
            "failed": self.failed,
            "warnings": self.warnings,
            "healed": self.heal_report,
            "background_vertices": int(sum(len(fs.background) for fs in ok)),
            "sources": sources,
            "edge_nodes": int(len(self.edge_mesh.nodes)) if self.edge_mesh is not None else 0,
            "build_time_s": self.build_time,
        }


#: The world-scaled plane's factors differ by at most this ratio.
MAX_SCALE_RATIO = 1e4


def _world_scale(domain, uv):
    """(su, sv): the median world length per uv unit along u and along v
    (sqrt E, sqrt G) at the boundary nodes ``uv`` where it is not zero (a
    pole's nodes), their ratio at most MAX_SCALE_RATIO; None (uv itself)
    where the face has no metric or it vanishes."""
    if getattr(domain, "metric", None) is None or not len(uv):
        return None
    m = np.asarray(domain.metric(np.asarray(uv, dtype=float)), dtype=float)
    out = []
    for col in (m[:, 0], m[:, 2]):
        w = np.sqrt(col[np.isfinite(col) & (col > 0.0)])
        if not len(w):
            return None
        out.append(float(np.median(w)))
    su, sv = out      # medians of positive finite values
    if su > MAX_SCALE_RATIO * sv:
        su = MAX_SCALE_RATIO * sv
    elif sv > MAX_SCALE_RATIO * su:
        sv = MAX_SCALE_RATIO * su
    return su, sv


def _build_job(field, i, _arg):
    """Worker job (sizingwb.parallel): face i's FaceSizing, built."""
    return field._build_face_sizing(i)


def mesh(field, progress=None, cancel=None, mesher="sizingwb", volume=False, order=1,
         **options):
    """Mesh a :class:`SizingField` (built on demand); returns a MeshResult.

    ``mesher="sizingwb"``: our triangulator (:func:`sizingwb.mesher.mesh`);
    ``"gmsh"``: the gmsh module sized by the field
    (:func:`sizingwb.gmsh.mesh_gmsh`; ``volume=True`` adds ``tetrahedra``,
    ``order`` 1 or 2).  ``workers=`` and ``executor=`` run the faces in
    parallel (see :func:`sizingwb.mesher.mesh`; with Gmsh only the field
    build).
    """
    if mesher == "gmsh":
        from .gmsh import mesh_gmsh
        workers = options.pop("workers", None)
        executor = options.pop("executor", None)
        if not field.faces:
            field.build(workers=workers, executor=executor)
        return mesh_gmsh(field, volume=volume, order=order, **options)
    if mesher not in ("sizingwb", "ours"):
        raise ValueError("mesher must be 'sizingwb' or 'gmsh', got %r" % (mesher,))
    if volume or order != 1:
        raise ValueError("volume and order 2 need mesher='gmsh'")
    return _mesher.mesh(field, progress=progress, cancel=cancel, **options)
