"""The workbench's sizing field drives Gmsh (issue 13).

* :func:`write_background`: the field as a Gmsh background mesh, a list-based
  ``.pos`` view of scalar triangles ``ST(x1,y1,z1,x2,...){h1,h2,h3};`` on each
  face's display triangulation (world coordinates, sizes in world lengths),
  refined until Gmsh's linear interpolation of the view is within
  ``tol`` of the sizing function; the file ends with a newline (Gmsh loops
  forever on a ``.pos`` without one).
* :func:`mesh_gmsh`: surface (and tetrahedral) meshes from the gmsh Python
  module, sized by that view; returns the same
  :class:`~sizingwb.mesher.MeshResult` as our triangulator, with ``face_ids``
  and ``face_uv`` (each node's (u, v) on its face from Gmsh's parametrization,
  checked against the face and projected by OCC where it disagrees) and,
  with ``volume=True``, ``tetrahedra``.
* :func:`volume_from_surface`: tetrahedra bounded exactly by our own
  watertight surface mesh (Gmsh discrete entities; the surface is not
  remeshed).
* :func:`tetra_femmesh`: a tet4 / tet10 ``Fem.FemMesh`` of such a result.
* :func:`field_geo_lines`: the ``.geo`` lines that make a merged ``.pos`` the
  background field (used by :mod:`sizingwb.app.gmshmesh` on FEM's mesher).

The gmsh module is imported only inside the functions that need it
(:func:`import_gmsh` says how to install it).  Tetrahedra follow Gmsh's node
order: corners with positive volume ``(b - a) x (c - a) . (d - a) > 0``,
then the midside nodes of edges 01, 12, 20, 30, 32, 31.
"""

import os
import shutil
import tempfile
import time

import numpy as np

# the tet4 / tet10 FemMesh of a volume result lives in fem, below the mesher
# (MeshResult.to_femmesh hands volume results to it); re-exported here
from .fem import tetra_femmesh

__all__ = ["INSTALL_HINT", "import_gmsh", "write_background", "field_geo_lines",
           "mesh_gmsh", "volume_from_surface", "tetra_femmesh", "sample_view",
           "GmshMeshError", "result_from_femmesh"]

INSTALL_HINT = ("the gmsh Python module is not installed: install it with "
                "`apt-get install python3-gmsh` (Debian/Ubuntu) or `pip install gmsh`")

#: Default accuracy of the background view: Gmsh's linear interpolation of
#: the view stays within this fraction of the sizing function (refinement
#: aims at half of it on edge midpoints and centroids).
VIEW_TOL = 0.05


class GmshMeshError(RuntimeError):
    """Gmsh failed (its own message is included)."""


def import_gmsh():
    """The gmsh module, or ImportError with how to install it."""
    try:
        import gmsh
    except ImportError:
        raise ImportError(INSTALL_HINT) from None
    return gmsh


# ---------------------------------------------------------------- background
def _face_view(fs, tol, max_triangles):
    """(xyz (n, 3), triangles (m, 3), sizes (n,)) of one face's view: the
    display triangulation refined where linear interpolation of the sizes
    at its nodes misses the sizing function by more than tol / 2 at an edge
    midpoint or a centroid (uv midpoints, sizes in world lengths)."""
    from .cad.display import _edges, _split, display_mesh
    bm = fs.background

    def sizes(uv):
        return np.asarray(bm.sizes_at(bm.clamp(uv)), dtype=float)

    hmin = float(np.min(bm.sizes[4:])) if len(bm.sizes) > 4 else float(np.min(bm.sizes))
    dm = display_mesh(fs.face, domain=fs.domain, size_fn=sizes, size_ratio=8.0,
                      min_edge=0.05 * hmin, max_triangles=max_triangles)
    uv, xyz, tri, h = dm.uv, dm.xyz, dm.triangles, dm.values
    if not len(tri):
        return xyz, tri, h
    half = 0.5 * tol
    big = np.int64(1 << 21)              # node ids stay below 2**21 (budget)
    ok_edges = np.zeros(0, dtype=np.int64)     # keys of edges already accepted
    ok_tris = np.zeros(0, dtype=np.int64)
    for _ in range(60):
        edges, te = _edges(tri)
        ekey = edges[:, 0] * big + edges[:, 1]
        todo = ~np.isin(ekey, ok_edges)
        st = np.sort(tri, axis=1)
        tkey = (st[:, 0] * big + st[:, 1]) * big + st[:, 2]
        tnew = ~np.isin(tkey, ok_tris)
        mark = np.zeros(len(edges), dtype=bool)
        mid_uv = 0.5 * (uv[edges[todo, 0]] + uv[edges[todo, 1]])
        mid_h = np.full(len(edges), np.nan)
        mid_h[todo] = sizes(mid_uv)
        lin = 0.5 * (h[edges[todo, 0]] + h[edges[todo, 1]])
        mark[todo] = np.abs(lin - mid_h[todo]) > half * mid_h[todo]
        cen = sizes(uv[tri[tnew]].mean(axis=1))
        bad = np.zeros(len(tri), dtype=bool)
        bad[tnew] = np.abs(h[tri[tnew]].mean(axis=1) - cen) > half * cen
        length = np.linalg.norm(xyz[edges[:, 0]] - xyz[edges[:, 1]], axis=1)
        # a centroid off: split the triangle's longest side only (the field's
        # gradient is often one-sided, e.g. across a boundary layer)
        tb = te[bad]
        mark[tb[np.arange(len(tb)), np.argmax(length[tb], axis=1)]] = True
        # an edge is never split below 1/50 of the smallest size
        mark &= length > 0.02 * hmin
        ok_edges = np.union1d(ok_edges, ekey[todo & ~mark])
        ok_tris = np.union1d(ok_tris, tkey[tnew & ~bad])
        n_mark = int(mark.sum())
        if n_mark == 0 or len(tri) + 2 * n_mark > max_triangles:
            break
        mid = np.full(len(edges), -1, dtype=np.int64)
        mid[mark] = len(uv) + np.arange(n_mark)
        new_uv = 0.5 * (uv[edges[mark, 0]] + uv[edges[mark, 1]])
        new_h = mid_h[mark]
        need = np.isnan(new_h)
        if need.any():
            new_h[need] = sizes(new_uv[need])
        uv = np.vstack([uv, new_uv])
        xyz = np.vstack([xyz, fs.domain.xyz(new_uv)])
        h = np.concatenate([h, new_h])
        tri = _split(tri, te, xyz, mid)
    return xyz, tri, h


def write_background(field, path, tol=VIEW_TOL, max_triangles=400000):
    """Write the built ``field`` as a list-based Gmsh ``.pos`` view.

    One ``ST(...){h1,h2,h3};`` per triangle of each face's display
    triangulation (world coordinates; sizes are world lengths from the
    face's sizing function), refined so that linear interpolation of the
    view is within about ``tol`` of the sizing function.  Faces the field
    skipped are left out.  The file ends with a newline.  Returns a dict
    ``{"triangles": total, "faces": [per-face triangle counts]}``.
    """
    if not field.faces:
        field.build()
    counts = []
    fmt = "ST(" + ",".join(["%.10g"] * 9) + "){" + ",".join(["%.8g"] * 3) + "};"
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    tmp = path + ".part"
    with open(tmp, "w") as f:
        f.write('View "sizingwb sizing field" {\n')
        for fs in field.faces:
            if not fs.ok:
                counts.append(0)
                continue
            xyz, tri, h = _face_view(fs, tol, max_triangles)
            counts.append(int(len(tri)))
            if not len(tri):
                continue
            # one node per world point, and every world triangle once: near a
            # side of the uv rectangle that collapses to a point (the sample
            # part's BSpline Face12) the refinement puts many uv nodes on one
            # world point, and Gmsh's octree, given the same triangle twice,
            # subdivides without end (view.probe grew past 24 GB)
            xyz = np.array([[float("%.10g" % c) for c in row] for row in xyz])
            _, first, inv = np.unique(xyz, axis=0, return_index=True, return_inverse=True)
            inv = np.asarray(inv).ravel()
            tri = first[inv[tri]]
            tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2])
                      & (tri[:, 2] != tri[:, 0])]
            _, once = np.unique(np.sort(tri, axis=1), axis=0, return_index=True)
            tri = tri[np.sort(once)]
            # no sliver, judged on the coordinates as written (10 digits):
            # Gmsh's octree refuses zero-area triangles
            pt = xyz[tri]
            cr = np.linalg.norm(np.cross(pt[:, 1] - pt[:, 0], pt[:, 2] - pt[:, 0]), axis=1)
            ln = np.max(np.linalg.norm(pt - np.roll(pt, 1, axis=1), axis=2), axis=1)
            tri = tri[cr > 1e-6 * ln * ln]
            rows = np.hstack([xyz[tri].reshape(-1, 9), h[tri]])
            np.savetxt(f, rows, fmt=fmt)
            lo = np.minimum(lo, xyz.min(axis=0))
            hi = np.maximum(hi, xyz.max(axis=0))
        if np.all(hi >= lo):
            # Gmsh's octree of a view whose bounding box is flat (a planar
            # model) throws "Null bucket in octree" (an uncaught C++ string,
            # which aborts the process): two tiny triangles just outside
            # opposite corners of the box give it thickness
            m = 0.02 * max(float(np.linalg.norm(hi - lo)), 1e-9)
            for c, sgn in ((lo - m, 1.0), (hi + m, -1.0)):
                e = 0.1 * m * sgn
                tri3 = np.array([c, c + [e, 0, 0], c + [0, e, 0]])
                np.savetxt(f, np.concatenate([tri3.ravel(), [field.global_size] * 3])[None],
                           fmt=fmt)
        f.write("};\n")
    os.replace(tmp, path)
    return {"triangles": int(sum(counts)), "faces": counts}


def field_geo_lines(pos_path, dim, field_number=1, size_max=None):
    """``.geo`` lines that make the merged ``pos_path`` Gmsh's background
    field.  dim 2: sizes only from the field (no extension from the
    boundary, no point or curvature sizes).  dim 3: surfaces are meshed
    so first, then the sizes extend from the boundary into the volume.
    ``size_max``: Mesh.MeshSizeMax (at least the field's largest size, so
    it does not cut the field); MeshSizeMin is 0."""
    n = int(field_number)
    lines = ["// sizingwb: the workbench's sizing field as background mesh",
             'Merge "%s";' % pos_path,
             "Field[%d] = PostView;" % n,
             "Field[%d].ViewIndex = 0;" % n,
             "Background Field = %d;" % n,
             "Mesh.MeshSizeMin = 0;"]
    if size_max is not None:
        lines.append("Mesh.MeshSizeMax = %.10g;" % size_max)
    lines += ["Mesh.MeshSizeFromPoints = 0;",
              "Mesh.MeshSizeFromCurvature = 0;",
              "Mesh.MeshSizeExtendFromBoundary = 0;"]
    if int(dim) == 3:
        lines += ["Mesh 2;", "Mesh.MeshSizeExtendFromBoundary = 1;"]
    return lines


def _set_field_options(gmsh, field, dim_pass):
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.0)
    gmsh.option.setNumber("Mesh.MeshSizeMax", 1.001 * field.global_size)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1 if dim_pass == 3 else 0)


def sample_view(pos_path, xyz, tol=1e-3):
    """Values (m,) of the first view in ``pos_path`` probed by Gmsh at world
    points ``xyz`` (m, 3) (NaN where no element is found within ``tol``,
    world length), and Gmsh's log."""
    gmsh = import_gmsh()
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.logger.start()
        gmsh.merge(pos_path)
        tag = gmsh.view.getTags()[0]
        out = np.full(len(xyz), np.nan)
        errors = []
        for i, (x, y, z) in enumerate(np.asarray(xyz, dtype=float).tolist()):
            try:
                try:      # Gmsh >= 4.11: distanceMax, returns (values, distance)
                    val = gmsh.view.probe(tag, x, y, z, distanceMax=tol)
                except TypeError:       # Gmsh 4.8: tolerance, returns values
                    val = gmsh.view.probe(tag, x, y, z, tolerance=tol)
            except Exception as exc:    # no element there
                errors.append(str(exc))
                continue
            if isinstance(val, tuple):
                val = val[0]
            if len(val):
                out[i] = val[0]
        log = gmsh.logger.get() + errors
        gmsh.logger.stop()
    finally:
        gmsh.finalize()
    return out, log


# ---------------------------------------------------------------- gmsh module
def _shape_of(field, volume=False):
    """A compound of the field's faces (their shared edges stay shared);
    with ``volume``, of the solids they bound: faces grouped by shared edges,
    one solid per group (ValueError when a group bounds no solid)."""
    import Part
    faces = list(field.input_faces)
    if not volume:
        return Part.Compound(faces)
    parent = list(range(len(faces)))

    def find(a):
        while parent[a] != a:
            a = parent[a]
        return a
    owner = {}
    for i, f in enumerate(faces):
        for e in f.Edges:
            k = e.hashCode()
            if k in owner:
                parent[find(i)] = find(owner[k])
            else:
                owner[k] = i
    groups = {}
    for i in range(len(faces)):
        groups.setdefault(find(i), []).append(faces[i])
    solids = []
    for g in groups.values():
        try:
            solid = Part.Solid(Part.Shell(g))
            ok = solid.isValid() and abs(solid.Volume) > 0
        except Exception:
            ok = False
        if not ok:
            raise ValueError("volume=True needs the field's faces to bound closed solids "
                             "(%d faces starting with one of area %.4g bound none)"
                             % (len(g), g[0].Area))
        if solid.Volume < 0:
            solid.reverse()
        solids.append(solid)
    return Part.Compound(solids)


def _surface_to_face(gmsh, field):
    """{gmsh surface tag: index of the field's face} by centre of mass and area."""
    cm = np.array([tuple(f.CenterOfMass) for f in field.input_faces], dtype=float)
    area = np.array([f.Area for f in field.input_faces], dtype=float)
    scale = max(1e-12, float(np.sqrt(area.sum())))
    out = {}
    for _, tag in gmsh.model.getEntities(2):
        c = np.array(gmsh.model.occ.getCenterOfMass(2, tag))
        a = gmsh.model.occ.getMass(2, tag)
        d = np.linalg.norm(cm - c, axis=1) / scale + np.abs(area - a) / max(a, 1e-12)
        out[tag] = int(np.argmin(d))
    return out


def _unwrap(face, uv_tri):
    """Shift the corners of each triangle's uv (m, 3, 2) by whole periods to
    lie next to corner 0 (periodic surfaces)."""
    s = face.Surface
    for k, (periodic, period) in enumerate(((s.isUPeriodic, "UPeriod"),
                                             (s.isVPeriodic, "VPeriod"))):
        try:
            if not periodic():
                continue
            p = getattr(s, period)()
        except Exception:
            continue
        d = uv_tri[:, :, k] - uv_tri[:, :1, k]
        uv_tri[:, :, k] -= p * np.round(d / p)
    return uv_tri


def _face_uv(gmsh, tag, fs, xyz):
    """(u, v) of world points on the face: Gmsh's parametrization, checked
    against the face's own surface, OCC projection where they disagree."""
    uv = np.asarray(gmsh.model.getParametrization(2, tag, xyz.ravel().tolist()),
                    dtype=float).reshape(-1, 2)
    tol = 1e-6 * max(1.0, fs.domain.scale)
    bad = np.linalg.norm(fs.domain.xyz(uv) - xyz, axis=1) > tol
    if bad.any():
        from FreeCAD import Vector
        srf = fs.face.Surface
        uv[bad] = [srf.parameter(Vector(*p)) for p in xyz[bad].tolist()]
    return uv


def _gmsh_nodes(gmsh):
    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = np.asarray(tags, dtype=np.int64)
    pts = np.asarray(coords, dtype=float).reshape(-1, 3)
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags] = np.arange(len(tags))
    return pts, index


def _elements(gmsh, dim, tag, types):
    """Connectivity (k, n) of the elements of one entity, of the given types."""
    etypes, _, enodes = gmsh.model.mesh.getElements(dim, tag)
    out = []
    for et, nodes in zip(etypes, enodes):
        if int(et) not in types:
            raise GmshMeshError("Gmsh produced elements of type %d on entity (%d, %d)"
                                % (et, dim, tag))
        out.append(np.asarray(nodes, dtype=np.int64).reshape(-1, types[int(et)]))
    return out


def _collect(gmsh, field, face_of, order, volume, t0):
    """Build the MeshResult from the current Gmsh mesh."""
    from .mesher import MeshResult
    pts, index = _gmsh_nodes(gmsh)
    tri_types = {2: 3, 9: 6}
    tris, tri6s, fids = [], [], []
    n_faces = len(field.faces)
    face_nodes = [np.zeros(0, dtype=np.int64) for _ in range(n_faces)]
    face_uv = [np.zeros((0, 2)) for _ in range(n_faces)]
    per_face = [{"name": fs.name, "local_triangles": np.zeros((0, 3), dtype=np.int64),
                 "triangles": 0} for fs in field.faces]
    by_face = {}
    for _, tag in gmsh.model.getEntities(2):
        for conn in _elements(gmsh, 2, tag, tri_types):
            by_face.setdefault(face_of[tag], []).append((tag, index[conn]))
    for fi in sorted(by_face):
        fs = field.faces[fi]
        parts = by_face[fi]
        tag = parts[0][0]
        conn = np.vstack([c if c.shape[1] == 6 else np.hstack(
            [c, np.full((len(c), 3), -1, dtype=np.int64)]) for _, c in parts])
        glob = conn[:, :3]
        uvt = None
        if fs.ok:
            uvt = _face_uv(gmsh, tag, fs, pts[glob.ravel()]).reshape(-1, 3, 2)
            uvt = _unwrap(fs.face, uvt)
            # Gmsh orients a surface by its parametrization: follow the
            # face's outward normal instead (by majority over the face)
            p = pts[glob]
            n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            dots = np.einsum("ij,ij->i", n, fs.domain.normal(uvt.mean(axis=1)))
            if np.sum(dots < 0) > np.sum(dots > 0):
                glob = glob[:, ::-1]
                conn = conn[:, [0, 2, 1, 5, 4, 3]]
                uvt = uvt[:, ::-1]
            # local nodes: one per (global node, uv) pair (seams give two)
            key = np.column_stack([glob.reshape(-1, 1).astype(float),
                                   np.round(uvt.reshape(-1, 2), 9)])
            ukey, first, inv = np.unique(key, axis=0, return_index=True,
                                         return_inverse=True)
            face_nodes[fi] = glob.ravel()[first]
            face_uv[fi] = uvt.reshape(-1, 2)[first]
            per_face[fi]["local_triangles"] = inv.ravel().reshape(-1, 3)
        per_face[fi]["triangles"] = int(len(glob))
        tris.append(glob)
        tri6s.append(conn)
        fids.append(np.full(len(glob), fi, dtype=np.int64))
    tri = np.vstack(tris) if tris else np.zeros((0, 3), dtype=np.int64)
    stats = {"faces": per_face, "skipped": [(fs.name, fs.error) for fs in field.faces
                                           if not fs.ok],
             "time_s": time.perf_counter() - t0, "mesher": "gmsh",
             "gmsh_version": gmsh.option.getString("General.Version")}
    res = MeshResult(field, pts, tri, np.concatenate(fids) if fids else np.zeros(0, int),
                     face_nodes, face_uv, stats)
    res.triangles6 = np.vstack(tri6s) if order == 2 and tri6s else None
    res.tetrahedra = None
    if volume:
        tets = []
        for _, tag in gmsh.model.getEntities(3):
            for conn in _elements(gmsh, 3, tag, {4: 4, 11: 10}):
                tets.append(index[conn])
        res.tetrahedra = np.vstack(tets) if tets else np.zeros((0, 4 if order == 1 else 10),
                                                                 dtype=np.int64)
    return res


def mesh_gmsh(field, volume=False, order=1, algorithm=6, algorithm3d=1,
              tol=VIEW_TOL, threads=1, workdir=None):
    """Mesh the built ``field``'s faces with the gmsh module, sized by the
    field as a background view (:func:`write_background`).

    ``volume``: also tetrahedra of the solid the faces bound (then
    ``result.tetrahedra`` (k, 4) or (k, 10), Gmsh's node order, indices
    into ``result.points``).  ``order`` 1 or 2 (order 2 also sets
    ``result.triangles6`` (m, 6): corners, then midside nodes 12, 23, 31;
    ``result.triangles`` stays the corner triangles).  ``algorithm``:
    Gmsh's Mesh.Algorithm (6 Frontal-Delaunay), ``algorithm3d``: 1 Delaunay.
    Raises :class:`GmshMeshError` with Gmsh's own message when it fails.
    """
    if order not in (1, 2):
        raise ValueError("order must be 1 or 2, got %r" % (order,))
    gmsh = import_gmsh()
    if not field.faces:
        field.build()
    shape = _shape_of(field, volume)
    t0 = time.perf_counter()
    tmp = workdir or tempfile.mkdtemp(prefix="sizingwb_gmsh_")
    try:
        brep = os.path.join(tmp, "shape.brep")
        pos = os.path.join(tmp, "field.pos")
        shape.exportBrep(brep)
        write_background(field, pos, tol=tol)
        gmsh.initialize(readConfigFiles=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.option.setNumber("General.NumThreads", int(threads))
            gmsh.logger.start()
            gmsh.model.add("sizingwb")
            gmsh.model.occ.importShapes(brep)
            gmsh.model.occ.synchronize()
            face_of = _surface_to_face(gmsh, field)
            gmsh.merge(pos)
            view = gmsh.view.getTags()[-1]
            fld = gmsh.model.mesh.field.add("PostView")
            gmsh.model.mesh.field.setNumber(fld, "ViewIndex",
                                            int(gmsh.view.getIndex(view)))
            gmsh.model.mesh.field.setAsBackgroundMesh(fld)
            gmsh.option.setNumber("Mesh.Algorithm", int(algorithm))
            gmsh.option.setNumber("Mesh.Algorithm3D", int(algorithm3d))
            _set_field_options(gmsh, field, 2)
            try:
                gmsh.model.mesh.generate(2)
                if volume:
                    _set_field_options(gmsh, field, 3)
                    gmsh.model.mesh.generate(3)
                if order == 2:
                    gmsh.model.mesh.setOrder(2)
            except Exception as exc:
                errs = [m for m in gmsh.logger.get() if "Error" in m]
                raise GmshMeshError("Gmsh failed: %s" % ("; ".join(errs[-5:]) or exc))
            res = _collect(gmsh, field, face_of, order, volume, t0)
            res.stats["gmsh_log"] = [m for m in gmsh.logger.get()
                                     if "Error" in m or "Warning" in m][-50:]
            gmsh.logger.stop()
        finally:
            gmsh.finalize()
    finally:
        if workdir is None:
            shutil.rmtree(tmp, ignore_errors=True)
    return res


# ---------------------------------------------------------------- our surface
def _shells(triangles):
    """Connected components of a triangle mesh through shared edges:
    list of triangle index arrays."""
    m = len(triangles)
    parent = np.arange(m)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i
    e = np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]],
                                triangles[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(m), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, owner = e[order], owner[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    for a, b in zip(owner[:-1][same].tolist(), owner[1:][same].tolist()):
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
    roots = np.array([find(i) for i in range(m)])
    return [np.flatnonzero(roots == r) for r in np.unique(roots)]


def _signed_volume(points, triangles):
    p = points[triangles]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def _crossings_note(result, limit=8):
    """'; our surface crosses itself: ...' naming the faces of the first
    crossing triangle pairs (our own check, :func:`quality.self_intersections`),
    or '' when it finds none (or cannot run)."""
    from .core import quality as q
    try:
        pairs = q.self_intersections(result.points, result.triangles)
    except Exception:
        return ""
    if not len(pairs):
        return ""
    names = [fs.name for fs in result.field.faces]
    fid = np.asarray(result.face_ids)
    seen = []
    for i, j in pairs.tolist():
        key = tuple(sorted((names[fid[i]], names[fid[j]])))
        if key not in seen:
            seen.append(key)
    text = ", ".join("%s with %s" % k if k[0] != k[1] else "%s with itself" % k[0]
                     for k in seen[:limit])
    return ("; our surface crosses itself (%d triangle pairs: %s%s)"
            % (len(pairs), text, ", ..." if len(seen) > limit else ""))


def volume_from_surface(result, order=1, algorithm3d=1, threads=1):
    """Tetrahedra of the solid(s) bounded by ``result``'s watertight,
    outward-oriented surface mesh, through Gmsh discrete surfaces: the
    surface is not remeshed, so the boundary of the tetrahedra is exactly
    ``result.triangles`` on ``result.points``.

    Each closed shell of positive enclosed volume bounds one volume; a shell
    of negative volume (a cavity, its normals point into it) is added to the
    smallest outer shell whose bounding box contains it.  Returns a new
    MeshResult sharing the field, with ``points`` = ``result.points``
    followed by Gmsh's interior nodes, the same triangles, face ids and uv,
    and ``tetrahedra`` (k, 4) (order 2: (k, 10), midside nodes appended to
    ``points``; the surface triangles then stay 3-node).
    """
    from .core import quality as q
    from .mesher import MeshResult
    if not q.is_watertight(result.triangles):
        raise ValueError("volume_from_surface needs a watertight surface mesh")
    gmsh = import_gmsh()
    pts, tri = np.asarray(result.points, dtype=float), np.asarray(result.triangles)
    shells = _shells(tri)
    vols = [_signed_volume(pts, tri[s]) for s in shells]
    outer = [i for i, v in enumerate(vols) if v > 0]
    if not outer:
        raise ValueError("the surface mesh encloses no positive volume "
                         "(triangles must face outward)")
    boxes = [(pts[tri[s]].reshape(-1, 3).min(axis=0), pts[tri[s]].reshape(-1, 3).max(axis=0))
             for s in shells]
    holes = {i: [] for i in outer}
    for j, v in enumerate(vols):
        if v > 0:
            continue
        lo, hi = boxes[j]
        hosts = [i for i in outer if np.all(boxes[i][0] <= lo) and np.all(boxes[i][1] >= hi)]
        if not hosts:
            raise ValueError("an inward-facing shell lies in no outer shell")
        holes[min(hosts, key=lambda i: vols[i])].append(j)
    t0 = time.perf_counter()
    n = len(pts)
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", int(threads))
        gmsh.option.setNumber("Mesh.Algorithm3D", int(algorithm3d))
        gmsh.logger.start()
        gmsh.model.add("sizingwb_volume")
        stag = {}
        for j, s in enumerate(shells):
            stag[j] = gmsh.model.addDiscreteEntity(2)
        # every node once, on the first surface that uses it
        owner = np.full(n, -1, dtype=np.int64)
        for j, s in enumerate(shells):
            nodes = np.unique(tri[s])
            nodes = nodes[owner[nodes] < 0]
            owner[nodes] = j
            gmsh.model.mesh.addNodes(2, stag[j], (nodes + 1).tolist(),
                                     pts[nodes].ravel().tolist())
            gmsh.model.mesh.addElementsByType(stag[j], 2, [], (tri[s] + 1).ravel().tolist())
        for i in outer:
            loops = [gmsh.model.geo.addSurfaceLoop([stag[k]]) for k in [i] + holes[i]]
            gmsh.model.geo.addVolume(loops)
        gmsh.model.geo.synchronize()
        try:
            gmsh.model.mesh.generate(3)
            if order == 2:
                gmsh.model.mesh.setOrder(2)
        except Exception as exc:
            errs = [m for m in gmsh.logger.get() if "Error" in m]
            raise GmshMeshError("Gmsh failed: %s%s" % ("; ".join(errs[-5:]) or exc,
                                                      _crossings_note(result)))
        tags, coords, _ = gmsh.model.mesh.getNodes()
        tags = np.asarray(tags, dtype=np.int64)
        coords = np.asarray(coords, dtype=float).reshape(-1, 3)
        new = tags > n
        extra_tags = tags[new]
        index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        index[np.arange(1, n + 1)] = np.arange(n)
        index[extra_tags] = n + np.arange(len(extra_tags))
        all_pts = np.vstack([pts, coords[new]])
        tets = []
        for _, vtag in gmsh.model.getEntities(3):
            for conn in _elements(gmsh, 3, vtag, {4: 4, 11: 10}):
                tets.append(index[conn])
        log = [m for m in gmsh.logger.get() if "Error" in m or "Warning" in m][-50:]
        gmsh.logger.stop()
    finally:
        gmsh.finalize()
    stats = dict(result.stats)
    stats.update(volume_time_s=time.perf_counter() - t0, volume_mesher="gmsh discrete",
                 gmsh_log=log)
    out = MeshResult(result.field, all_pts, tri, result.face_ids, result.face_nodes,
                     result.face_uv, stats)
    out.tetrahedra = np.vstack(tets) if tets else np.zeros((0, 4), dtype=np.int64)
    out.triangles6 = None
    return out


def result_from_femmesh(field, femmesh):
    """A MeshResult (corner triangles, face ids, uv by OCC projection) of the
    surface triangles of a FEM mesh of the field's shape, found face by face
    with ``FemMesh.getFacesByFace`` (e.g. FEM's Gmsh mesher's output), so
    that ``quality()`` and ``target_sizes()`` apply to it."""
    from FreeCAD import Vector
    from .mesher import MeshResult
    nodes_by_id = femmesh.Nodes          # a fresh dict on every access: read once
    node_ids = sorted(nodes_by_id.keys())
    index = {nid: i for i, nid in enumerate(node_ids)}
    pts = np.array([tuple(nodes_by_id[n]) for n in node_ids], dtype=float)
    tris, fids, face_nodes, face_uv, per_face = [], [], [], [], []
    for fi, fs in enumerate(field.faces):
        conn = np.array([[index[n] for n in femmesh.getElementNodes(e)[:3]]
                         for e in femmesh.getFacesByFace(fs.face)], dtype=np.int64)
        conn = conn.reshape(-1, 3)
        loc = np.zeros((0, 3), dtype=np.int64)
        nodes, uv = np.zeros(0, dtype=np.int64), np.zeros((0, 2))
        if len(conn) and fs.ok:
            srf = fs.face.Surface
            uvt = np.array([srf.parameter(Vector(*p)) for p in pts[conn.ravel()].tolist()],
                           dtype=float).reshape(-1, 3, 2)
            uvt = _unwrap(fs.face, uvt)
            p = pts[conn]
            n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
            dots = np.einsum("ij,ij->i", n, fs.domain.normal(uvt.mean(axis=1)))
            if np.sum(dots < 0) > np.sum(dots > 0):
                conn, uvt = conn[:, ::-1], uvt[:, ::-1]
            key = np.column_stack([conn.reshape(-1, 1).astype(float),
                                   np.round(uvt.reshape(-1, 2), 9)])
            _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
            nodes, uv, loc = conn.ravel()[first], uvt.reshape(-1, 2)[first], \
                inv.ravel().reshape(-1, 3)
        tris.append(conn)
        fids.append(np.full(len(conn), fi, dtype=np.int64))
        face_nodes.append(nodes)
        face_uv.append(uv)
        per_face.append({"name": fs.name, "triangles": int(len(conn)), "local_triangles": loc})
    tri = np.vstack(tris)
    stats = {"faces": per_face, "skipped": [], "time_s": 0.0, "mesher": "FEM gmsh"}
    return MeshResult(field, pts, tri, np.concatenate(fids), face_nodes, face_uv, stats)
