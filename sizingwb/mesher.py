"""Whole-shape surface meshing driven by a :class:`~sizingwb.api.SizingField`.

Each face is triangulated in its own (u, v) by the workbench's triangulator
(:mod:`sizingwb.core.triangulate`), measuring lengths with the face's metric
and asking the face's sizing function for target sizes.  The boundary nodes
are exactly the shared :class:`~sizingwb.cad.edges.EdgeMesh` nodes, with the
same global node ids on every face of an edge (and on both sides of a seam),
so the assembled mesh is conforming across faces without any merging by
distance.  Pole segments collapse to the pole's vertex, and the zero-area
triangles the triangulator puts on them are dropped.
"""

import math
import time

import numpy as np

from .core import quality as q
from .core.triangulate import Domain, triangulate
from .budget import Budget
from .errors import BuildCancelled, FaceBudgetExceeded, SizingError

__all__ = ["MeshResult", "mesh", "estimate_triangles", "MAX_TRIANGLES"]

#: Refuse to mesh when the sizing function asks for more triangles than this.
MAX_TRIANGLES = 5_000_000

_SQRT3_4 = math.sqrt(3.0) / 4.0


def estimate_triangles(field, samples=400, seed=0, per_face=False):
    """Expected triangle count: the integral of 1 / (equilateral area of d)
    over every face (world), sampled at ``samples`` uv points per face.  d is
    the linear interpolant of the background mesh's sizes: its integral is
    within a few percent of the natural-neighbor one's (2 % on the shared
    sample part, 3 % on CrankArm) at a third of the cost, and this is an
    estimate (for the refusal of absurd sizes, the choice of workers and
    their order), not a size.  With ``per_face=True`` returns (total,
    [(face name, count)]) too."""
    counts = _face_estimates(field, samples, seed)
    total = float(sum(counts.values()))
    if not per_face:
        return total
    return total, [(field.faces[fi].name, n) for fi, n in counts.items()]


def face_estimate(fs, fi, samples=400, seed=0):
    """Expected triangle count of one built face ``fs`` (input face index
    ``fi``; see estimate_triangles): ``samples`` uv points drawn from a
    generator of its own, seeded by (seed, fi), so the count does not
    depend on which faces were estimated before it, nor where (the build
    jobs compute it beside each face, :func:`stored_estimate`).  None for
    a face without a sizing function or without a sample."""
    if not fs.ok:
        return None
    rng = np.random.default_rng([seed, fi])
    try:
        uv = fs.domain.sample_interior(samples, rng)
    except ValueError:  # a sliver the rejection sampler cannot hit
        uv = fs.boundary.uv
    if not len(uv):
        return None
    d = fs.sizes_at(uv, method="linear")
    return fs.face.Area * float(np.mean(1.0 / (_SQRT3_4 * d * d)))


def _estimate_key(fs, fi):
    """What a stored estimate was computed from: the face index and the
    background mesh's state (vertex count, triangulation version)."""
    bm = fs.background
    return fi, len(bm), getattr(bm.triangulation, "_version", None)


def store_estimate(fs, fi):
    """Compute :func:`face_estimate` (default samples and seed) and keep it
    on ``fs`` with its key; called by the field build, in its job."""
    if fs.ok:
        fs.estimate = (_estimate_key(fs, fi), face_estimate(fs, fi))


def stored_estimate(fs, fi):
    """The estimate the build kept on ``fs``, or None when there is none or
    the face or its background mesh changed since."""
    kept = getattr(fs, "estimate", None)
    if kept is None or not fs.ok or kept[0] != _estimate_key(fs, fi):
        return None
    return kept[1]


def _face_estimates(field, samples=400, seed=0):
    """{face index: expected triangle count} over the built faces (see
    estimate_triangles), in face order; with the default samples and seed,
    the counts the build kept where they are still valid."""
    out = {}
    default = samples == 400 and seed == 0
    for fi, fs in enumerate(field.faces):
        if not fs.ok:
            continue
        n = stored_estimate(fs, fi) if default else None
        if n is None:
            n = face_estimate(fs, fi, samples, seed)
        if n is not None:
            out[fi] = n
    return out


def _worst_faces(faces, total, k=5):
    """'Face3 41 %, Face9 12 %, ...': the faces asking for most triangles."""
    worst = sorted(faces, key=lambda t: -t[1])[:k]
    return ", ".join("%s %.3g (%.0f %%)" % (n, c, 100.0 * c / max(total, 1e-300))
                     for n, c in worst)


class MeshResult:
    """A conforming triangle mesh of the field's faces (world coordinates).

    ``points`` (n, 3), ``triangles`` (m, 3) oriented along the faces'
    outward normals, ``face_ids`` (m,) index of the face in the field,
    ``face_nodes[i]`` / ``face_uv[i]``: the global node ids used by face i
    and their (u, v) on that face (a seam node has one uv per side, a pole
    node several), ``stats`` per-face counts and timings.
    """

    def __init__(self, field, points, triangles, face_ids, face_nodes, face_uv, stats):
        self.field = field
        self.points = points
        self.triangles = triangles
        self.face_ids = face_ids
        self.face_nodes = face_nodes
        self.face_uv = face_uv
        self.stats = stats

    def __repr__(self):
        return "<MeshResult %d nodes, %d triangles, %d faces>" % (
            len(self.points), len(self.triangles), len(self.face_nodes))

    # ------------------------------------------------------------ export
    def to_mesh(self):
        """A FreeCAD ``Mesh.Mesh`` with the same nodes (in order) and
        triangles.  Given by index, not as loose facets: FreeCAD merges loose
        facets' corners by coordinate, and on the M6 screw that split one
        node of a closed mesh in two (11 998 points for 11 997)."""
        import FreeCAD
        import Mesh
        pts = [FreeCAD.Vector(*map(float, p)) for p in self.points]
        return Mesh.Mesh((pts, [tuple(map(int, t)) for t in self.triangles]))

    def to_femmesh(self, order=2, shape=None):
        """A FreeCAD ``Fem.FemMesh`` of 3-node (order 1) or 6-node (order 2)
        triangles with midside nodes on the CAD geometry, a group per face
        and per edge: see :func:`sizingwb.fem.to_femmesh`.  A result with
        ``tetrahedra`` (``mesh(..., volume=True)``) gives its tet4 / tet10
        elements instead, of the order they were meshed with
        (:func:`sizingwb.fem.tetra_femmesh`)."""
        from . import fem
        if getattr(self, "tetrahedra", None) is not None:
            return fem.tetra_femmesh(self)
        return fem.to_femmesh(self, order=order, shape=shape)

    def write(self, path):
        """Write STL (binary), OBJ or PLY (ASCII) by the file's extension."""
        ext = path.rsplit(".", 1)[-1].lower()
        if ext == "stl":
            _write_stl(path, self.points, self.triangles)
        elif ext == "obj":
            _write_obj(path, self.points, self.triangles)
        elif ext == "ply":
            _write_ply(path, self.points, self.triangles)
        else:
            raise ValueError("unsupported mesh format %r (use .stl, .obj or .ply)" % ext)
        return path

    # ------------------------------------------------------------ quality
    def target_sizes(self, edges=None):
        """Target size (world) at the midpoint of each unique edge, from the
        sizing function of a face the edge lies on, at the midpoint of the
        edge's own uv on that face (so seam edges use their own side)."""
        e = q.unique_edges(self.triangles) if edges is None else edges
        n = len(self.points)
        key = e[:, 0] * n + e[:, 1]
        out = np.full(len(e), np.nan)
        for fi, uv in enumerate(self.face_uv):
            loc = self.stats["faces"][fi]["local_triangles"]
            if not len(loc):
                continue
            glob = self.triangles[self.face_ids == fi]
            le = np.concatenate([loc[:, [0, 1]], loc[:, [1, 2]], loc[:, [2, 0]]])
            ge = np.sort(np.concatenate([glob[:, [0, 1]], glob[:, [1, 2]], glob[:, [2, 0]]]),
                         axis=1)
            pos = np.minimum(np.searchsorted(key, ge[:, 0] * n + ge[:, 1]), len(key) - 1)
            todo = (key[pos] == ge[:, 0] * n + ge[:, 1]) & np.isnan(out[pos])
            if not todo.any():
                continue
            pos, le = pos[todo], le[todo]
            pos, first = np.unique(pos, return_index=True)
            mid = 0.5 * (uv[le[first, 0]] + uv[le[first, 1]])
            bm = self.field.faces[fi].background
            out[pos] = bm.sizes_at(bm.clamp(mid))
        return out

    def node_sizes(self):
        """Target size (world) of the sizing function at every node (n,),
        from the first face the node is on, at its uv there."""
        out = np.full(len(self.points), np.nan)
        for fi, (nodes, uv) in enumerate(zip(self.face_nodes, self.face_uv)):
            if not len(nodes):
                continue
            bm = self.field.faces[fi].background
            d = bm.sizes_at(bm.clamp(uv))
            unset = np.isnan(out[nodes])
            out[nodes[unset]] = d[unset]
        return out

    def quality(self, order=1):
        """Quality measures (a dict): angles, gamma = 2 r_in / R_circ, size
        conformance (3D edge length / target at the midpoint) and chordal
        deviation of triangle centroids from the surface, with histograms.
        ``order=2`` adds the 6-node elements' ``scaled_jacobian`` (see
        :func:`sizingwb.fem.quadratic_report`)."""
        chordal = np.empty(len(self.triangles))
        for fi, fs in enumerate(self.field.faces):
            sel = np.nonzero(self.face_ids == fi)[0]
            if not len(sel):
                continue
            loc = self.stats["faces"][fi]["local_triangles"]
            uv = self.face_uv[fi]
            cen = self.points[self.triangles[sel]].mean(axis=1)
            chordal[sel] = fs.domain.surface_distance(cen, uv[loc].mean(axis=1))
        rep = q.report(self.points, self.triangles, target=self.target_sizes(),
                       chordal=chordal)
        rep["n_nodes"] = int(len(self.points))
        rep["n_faces"] = int(len(self.face_nodes))
        rep["watertight"] = bool(q.is_watertight(self.triangles))
        rep["consistently_oriented"] = bool(q.is_consistently_oriented(self.triangles))
        rep["euler_characteristic"] = int(q.euler_characteristic(self.triangles))
        if order == 2:
            from . import fem
            rep.update(fem.quadratic_report(self))
        elif order != 1:
            raise ValueError("order must be 1 or 2, got %r" % (order,))
        return rep


#: Triangulator options of the mesher (see sizingwb.core.triangulate.triangulate).
#: A gradation cap of 3 instead of the triangulator's 2: on the paper's 1:200
#: boundary-layer model, 2 held transition edges at about 0.65 of their target
#: (84 % of edges in [0.7, 1.4]); 3 gives 91 % with every angle still >= 20.
MESH_OPTIONS = {"growth": 3.0}


def mesh(field, progress=None, cancel=None, max_triangles=MAX_TRIANGLES, workers=None,
         executor=None, **options):
    """Mesh every face of a built :class:`~sizingwb.api.SizingField`.

    ``progress(done, total, face_name)`` after each face; ``cancel()``
    returning True stops with :class:`~sizingwb.errors.BuildCancelled`.
    Refuses (``SizingError``, with the estimated count) a sizing function
    that would need more than ``max_triangles`` triangles.  ``options`` go
    to :func:`sizingwb.core.triangulate.triangulate`.  Faces the field
    skipped are reported in ``stats["skipped"]``.

    ``workers``: processes meshing faces at once (None: every core when
    the sizing function asks for at least
    :data:`sizingwb.parallel.AUTO_MIN_TRIANGLES` triangles; 1: serial, in
    this process); ``executor``: any ``concurrent.futures.Executor`` to run
    the face jobs on (a ``dask.distributed`` client's ``get_executor()``).
    The faces are assembled in their order, so the mesh does not depend on
    the number of workers.  ``stats["workers"]`` says how many ran.
    """
    from . import parallel
    if not field.faces:
        field.build(max_triangles=max_triangles, workers=workers, executor=executor)
    if all(not fs.ok for fs in field.faces):
        raise SizingError("no face can be meshed: %s" % field.failures_message())
    est_faces = _face_estimates(field)
    est = float(sum(est_faces.values()))
    if max_triangles is not None and est > max_triangles:
        worst = [(field.faces[fi].name, n) for fi, n in est_faces.items()]
        raise SizingError("the sizing function asks for about %.3g triangles (limit %d): "
                          "refusing; raise the sizes or max_triangles; most asked by %s"
                          % (est, max_triangles, _worst_faces(worst, est)))
    budget_s = getattr(field, "face_budget", None)
    opts = {**MESH_OPTIONS, **options}
    total = len(field.faces)
    t0 = time.perf_counter()
    todo = [fi for fi, fs in enumerate(field.faces) if fs.ok]
    n = parallel.resolve_workers(workers, len(todo), est >= parallel.AUTO_MIN_TRIANGLES,
                                 executor)
    outcomes = [None] * total
    note = None
    done = 0

    def report(fi):
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, field.faces[fi].name)

    for fi, fs in enumerate(field.faces):
        if not fs.ok:
            outcomes[fi] = {"error": fs.error, "built": False}
            report(fi)
    if n > 1:
        # a fork-started worker has the faces already; others get them
        fork = parallel.forks(executor)
        jobs = [(_mesh_job, fi, (None if fork else field.faces[fi], opts, budget_s))
                for fi in todo]
        try:
            costs = [est_faces.get(fi, 0.0) for fi in todo]
            for j, out in parallel.run_jobs(field, jobs, n, executor=executor,
                                            cancel=cancel, costs=costs):
                fi = todo[j]
                if out.get("fs") is not None:
                    out["fs"].attach(field.input_faces[fi])
                outcomes[fi] = out
                report(fi)
        except parallel.ParallelUnavailable as exc:
            note = "meshed serially: %s" % exc
            n = 1
    for fi in todo:
        if outcomes[fi] is not None:
            continue
        if cancel is not None and cancel():
            raise BuildCancelled("meshing cancelled at face %d of %d" % (fi, total))
        outcomes[fi] = _mesh_one(field, fi, field.faces[fi], opts, budget_s)
        report(fi)
    res = _assemble(field, outcomes, est)
    res.stats["time_s"] = time.perf_counter() - t0
    res.stats["workers"] = n
    if note is not None:
        res.stats["parallel_note"] = note
    return res


def _mesh_job(field, fi, arg):
    """Worker job (sizingwb.parallel): face fi meshed; ``arg`` is (the
    face's FaceSizing pickled without Part objects, or None when the worker
    was forked with the field built, mesher options, face budget)."""
    state, options, budget_s = arg
    if state is None:
        fs = field.faces[fi]
    else:
        fs = state.attach(field.input_faces[fi])
    return _mesh_one(field, fi, fs, options, budget_s)


def _mesh_one(field, fi, fs, options, budget_s):
    """Mesh face ``fi`` (its FaceSizing ``fs``): the main route, the
    mesher's fallbacks, then the field rebuilt through the 3D boundary.
    Never raises but BuildCancelled; returns a picklable outcome dict:
    ``uv`` (n, 2), ``triangles`` (m, 3) local, ``n_boundary``, ``xyz`` of
    the interior nodes (world), ``note`` (fallback used or None), ``fs``
    (the rebuilt FaceSizing when the last route was used, else None), or
    ``error`` (the face's reason, naming it); ``time_s`` in both."""
    t0 = time.perf_counter()
    try:
        try:
            res, note = _mesh_face_robust(fs, budget_s, options)
            alt = None
        except BuildCancelled:
            raise
        except Exception as exc:
            # last route: loops rebuilt from the 3D boundary (projected)
            first_exc = exc
            if fs.domain.project or not hasattr(field, "projected_face_sizing"):
                raise
            alt = field.projected_face_sizing(fi)
            if not alt.ok:
                raise first_exc
            try:
                res, note = _mesh_face_robust(alt, budget_s, options)
            except BuildCancelled:
                raise
            except Exception as exc2:
                raise ValueError("%s (fallback through the 3D boundary: %s)"
                                 % (_reason(first_exc), _reason(exc2)))
            note = "loops projected from the 3D boundary" + ("; " + note if note else "")
            fs = alt
    except BuildCancelled:
        raise
    except Exception as exc:
        return {"error": "face %s: %s" % (fs.name, _reason(exc)), "built": True,
                "time_s": time.perf_counter() - t0}
    nb = res.n_boundary
    return {"uv": res.uv, "triangles": res.triangles, "n_boundary": nb,
            "xyz": fs.domain.xyz(res.uv[nb:]), "note": note, "fs": alt,
            "time_s": time.perf_counter() - t0}


def _assemble(field, outcomes, est):
    """The MeshResult of per-face outcomes (see _mesh_one), in face order:
    edge nodes first, then each face's interior nodes."""
    em = field.edge_mesh
    points = [np.asarray(em.nodes, dtype=float)]
    next_id = len(em.nodes)
    tris, fids, face_nodes, face_uv, per_face, skipped = [], [], [], [], [], []
    for fi, out in enumerate(outcomes):
        if out.get("fs") is not None:
            field.faces[fi] = out["fs"]
        fs = field.faces[fi]
        if "error" in out:
            skipped.append((fs.name, out["error"]))
            face_nodes.append(np.zeros(0, dtype=np.int64))
            face_uv.append(np.zeros((0, 2)))
            entry = {"name": fs.name, "skipped": out["error"],
                     "local_triangles": np.zeros((0, 3), dtype=np.int64)}
            if out.get("built"):
                entry["time_s"] = out.get("time_s", 0.0)
            per_face.append(entry)
            continue
        nb, uv = out["n_boundary"], out["uv"]
        ids = np.concatenate([fs.boundary.node_ids,
                              np.arange(next_id, next_id + len(uv) - nb)])
        next_id += len(uv) - nb
        points.append(out["xyz"])
        local = out["triangles"]
        glob = ids[local]
        # pole segments collapse to one node: drop the zero-area triangles
        keep = ((glob[:, 0] != glob[:, 1]) & (glob[:, 1] != glob[:, 2])
                & (glob[:, 2] != glob[:, 0]))
        local, glob = local[keep], glob[keep]
        if fs.boundary.loops and any(lp.pole.any() for lp in fs.boundary.loops):
            keep = _unfolded(glob)
            local, glob = local[keep], glob[keep]
        if fs.domain.reversed:
            local, glob = local[:, ::-1], glob[:, ::-1]
        tris.append(glob)
        fids.append(np.full(len(glob), fi, dtype=np.int64))
        face_nodes.append(ids)
        face_uv.append(uv)
        per_face.append({"name": fs.name, "triangles": int(len(glob)),
                         "nodes": int(len(uv)), "time_s": out.get("time_s", 0.0),
                         "local_triangles": local})
        if out.get("note"):
            per_face[-1]["fallback"] = out["note"]
    pts = np.vstack(points)
    tri = np.vstack(tris) if tris else np.zeros((0, 3), dtype=np.int64)
    fid = np.concatenate(fids) if fids else np.zeros(0, dtype=np.int64)
    used = np.zeros(len(pts), dtype=bool)
    used[tri.ravel()] = True
    if not used.all():
        # edge nodes of edges no meshed face uses (e.g. of skipped faces)
        remap = np.cumsum(used) - 1
        pts = pts[used]
        tri = remap[tri]
        face_nodes = [remap[n] if len(n) else n for n in face_nodes]
    stats = {"faces": per_face, "skipped": skipped,
             "estimated_triangles": est, "open": bool(skipped),
             "fallbacks": [(p["name"], p["fallback"]) for p in per_face if "fallback" in p]}
    return MeshResult(field, pts, tri, fid, face_nodes, face_uv, stats)


def _unfolded(glob):
    """Mask that drops folds left by collapsing a pole.

    When one interior node is the apex of two pole segments that are not
    neighbors, the node between them ends up in two triangles over the same
    three world nodes with opposite orientation: a zero-volume fold.  Both
    go; the node they alone used is dropped later as unused.
    """
    key = np.sort(glob, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return counts[inv.ravel()] == 1


def _reason(exc):
    reason = getattr(exc, "reason", None)
    if reason:
        return str(reason)
    msg = str(exc) or type(exc).__name__
    if not isinstance(exc, ValueError):
        msg = "%s: %s" % (type(exc).__name__, msg)
    return msg


def _flipped(fs, res):
    """Number of the face's triangles that are zero-area or whose world
    normal opposes the surface normal at their centroid (in uv they are
    counter-clockwise, so they face along Su x Sv)."""
    tri = res.triangles
    if not len(tri):
        return 0
    uv = res.uv
    x = fs.domain.xyz(uv)
    p = x[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    c = uv[tri].mean(axis=1)
    ns = fs.domain.normal(c)
    if fs.domain.reversed:
        ns = -ns
    area = 0.5 * np.linalg.norm(n, axis=1)
    # pole triangles (two nodes at one world point) are dropped later
    xa = np.linalg.norm(p[:, 1] - p[:, 0], axis=1)
    xb = np.linalg.norm(p[:, 2] - p[:, 1], axis=1)
    xc = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    longest = np.maximum(np.maximum(xa, xb), xc)
    tiny = 1e-9 * max(fs.domain.scale, 1e-300)
    pole = np.minimum(np.minimum(xa, xb), xc) <= tiny
    bad = (~pole) & ((np.einsum("ij,ij->i", n, ns) <= 0) | (area <= 1e-12 * longest ** 2))
    return int(np.count_nonzero(bad))


#: The second routes of the mesher, tried in order on a face when the first
#: fails (an exception, or flipped / zero-area triangles): the exact sizing
#: function instead of the size cache, and fronts from every boundary at
#: once; then also without the world-position correction of front points.
FALLBACKS = (
    ("exact sizes, fronts from every boundary", {"size_cache": False, "seam_first": False}),
    ("exact sizes, no world-position correction",
     {"size_cache": False, "seam_first": False, "world_apex": False}),
)


def _mesh_face_robust(fs, budget_s, options):
    """(TriangulationResult, note) for one face: the main route, then the
    FALLBACKS; note names the fallback used (None for the main route).
    Raises the main route's error when every route fails; a route that has
    flipped or zero-area triangles counts as failed, but the best of them is
    kept when none is clean (with a note)."""
    routes = [(None, options)] + [(name, {**options, **alt}) for name, alt in FALLBACKS]
    first_exc, best = None, None
    for name, opts in routes:
        budget = Budget(budget_s, "meshing face %s" % fs.name)
        try:
            res = _mesh_face(fs, budget=budget, **opts)
        except BuildCancelled:
            raise
        except FaceBudgetExceeded:
            raise
        except Exception as exc:
            if first_exc is None:
                first_exc = exc
            continue
        bad = _flipped(fs, res)
        if bad == 0:
            return res, name
        if best is None or bad < best[0]:
            best = (bad, res, name)
    if best is not None:
        bad, res, name = best
        return res, "%s; %d flipped or zero-area triangle(s) left" % (name or "main route", bad)
    raise first_exc


#: A face whose kept triangle estimate is below this meshes with the exact
#: sizing function unless ``size_cache`` is given: on so few elements the
#: cache's corner evaluations cost more exact queries than they save.
CACHE_MIN_TRIANGLES = 150


def _small_face(fs):
    """Whether the estimate the build kept on ``fs`` (:func:`stored_estimate`,
    for the face index it was kept for) is below CACHE_MIN_TRIANGLES."""
    kept = getattr(fs, "estimate", None)
    n = stored_estimate(fs, kept[0][0]) if kept is not None else None
    return n is not None and n < CACHE_MIN_TRIANGLES


def _mesh_face(fs, budget=None, **options):
    """Triangulate one face in its uv with its metric and sizing function;
    ``budget`` (a :class:`sizingwb.budget.Budget`) is checked at each size query."""
    if "size_cache" not in options and _small_face(fs):
        options["size_cache"] = False
    bm = fs.background
    umin, umax, vmin, vmax = bm.bounds
    check = budget.check if budget is not None and budget.deadline is not None else None

    def size(u, v):
        # the triangulator may probe a hair outside the uv box (on a loop)
        if check is not None:
            check()
        u = umin if u < umin else (umax if u > umax else u)
        v = vmin if v < vmin else (vmax if v > vmax else v)
        return bm.size_at(u, v)

    def sizes(uv):
        if check is not None:
            check()
        return bm.sizes_at(bm.clamp(uv))

    def size_grad(u, v):
        if check is not None:
            check()
        u = umin if u < umin else (umax if u > umax else u)
        v = vmin if v < vmin else (vmax if v > vmax else v)
        return bm.size_and_gradient(u, v)

    # the size cache needs exact gradients: natural-neighbor fields only
    natural = bm.interpolation == "natural"
    # the sizing vertices (the four corner nodes lie outside the box)
    sites = np.column_stack([bm.points[4:], bm.sizes[4:]]) if natural else None

    loops = [lp.uv for lp in fs.boundary.loops]
    poles = [lp.pole for lp in fs.boundary.loops]
    seams = [lp.seam for lp in fs.boundary.loops]
    def normal(uv):
        # FaceDomain.normal is outward; the triangulator wants Su x Sv
        n = fs.domain.normal(uv)
        return -n if fs.domain.reversed else n

    def normal_at(u, v):
        n = fs.domain.normal_at(u, v)
        return (-n[0], -n[1], -n[2]) if fs.domain.reversed else n

    phi, floor = _spanning_angle(fs)
    domain = Domain(loops, size=size, metric=fs.domain.metric, sizes=sizes,
                    xyz=fs.domain.xyz, pole_segments=poles, seam_segments=seams,
                    size_grad=size_grad if natural else None,
                    size_sites=sites, size_scale=bm.scale,
                    d1=fs.domain.d1_at, normal=normal, normal_at=normal_at,
                    metric_grid=fs.domain.metric_grid,
                    max_spanning_angle=phi, min_size=floor)
    return triangulate(domain, **options)


def _spanning_angle(fs):
    """(phi degrees, min_size world) of the face's curvature sizing, or
    (None, None) without one."""
    report = getattr(fs, "curvature_report", None)
    if report is None:
        return None, None
    return report.plan.phi, report.plan.min_size


# ---------------------------------------------------------------- writers
def _normals(points, triangles):
    p = points[triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ln = np.linalg.norm(n, axis=1)
    ln[ln == 0] = 1.0
    return n / ln[:, None]


def _write_stl(path, points, triangles):
    n = len(triangles)
    rec = np.zeros(n, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    rec["n"] = _normals(points, triangles)
    rec["v"] = points[triangles]
    with open(path, "wb") as f:
        f.write(b"sizingwb binary STL".ljust(80, b" "))
        f.write(np.uint32(n).tobytes())
        f.write(rec.tobytes())


def _write_obj(path, points, triangles):
    with open(path, "w") as f:
        f.write("# sizingwb surface mesh\n")
        np.savetxt(f, points, fmt="v %.17g %.17g %.17g")
        np.savetxt(f, triangles + 1, fmt="f %d %d %d")


def _write_ply(path, points, triangles):
    with open(path, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\n" % len(points))
        f.write("property double x\nproperty double y\nproperty double z\n")
        f.write("element face %d\nproperty list uchar int vertex_indices\nend_header\n"
                % len(triangles))
        np.savetxt(f, points, fmt="%.17g %.17g %.17g")
        np.savetxt(f, np.column_stack([np.full(len(triangles), 3), triangles]), fmt="%d %d %d %d")
