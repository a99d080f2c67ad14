"""Finite-element meshes from a :class:`~sizingwb.mesher.MeshResult`.

* :func:`to_femmesh` gives a FreeCAD ``Fem.FemMesh`` of 3-node (CalculiX
  ``S3``) or 6-node (``S6``) triangles, one element group per CAD face
  (``Face3``) and one node group per CAD edge (``Edge7``);
* :func:`write` writes ``.inp`` (CalculiX / Abaqus, with the groups as
  ``*ELSET`` / ``*NSET``), ``.unv``, ``.vtu``, ``.vtk``, ``.med`` through
  FreeCAD's own writers and Gmsh 4.1 ``.msh`` through meshio;
* :func:`quadratic_nodes` places the midside nodes of second-order
  elements on the CAD geometry, :func:`quadratic_report` measures the
  curved elements (scaled Jacobian).

Midside nodes (world coordinates): on a mesh edge that is a segment of a
CAD edge, the point of the edge curve nearest the chord's midpoint (Newton
on the curve parameter from the parametric midpoint; the arc midpoint on
a circle); on any other edge, the point of the face's surface nearest the
chord's midpoint, by Gauss-Newton steps in the face's uv from the uv
midpoint (the uv midpoint alone drifts along the surface where the
parametrisation is not uniform).  Every mesh edge gets one midside node,
shared by its two triangles and, on a CAD edge, by the faces on both sides.

Node order of a 6-node element: the corners n1, n2, n3 (outward
orientation of the surface mesh), then n12, n23, n31 (FreeCAD's, Gmsh's
and CalculiX's order; CalculiX does not reject a wrong one, it gives wrong
stresses).  Node ids are 1-based: mesh node i is id i + 1, midside node k
is id N + k + 1.  Element ids are 1..m in the order of
``result.triangles``.
"""

import os
import sys

import numpy as np

from .core import quadratic as _quad
from .core.surface_step import gauss_newton_step

__all__ = ["FemUnavailable", "to_femmesh", "tetra_femmesh", "write", "quadratic_nodes", "quadratic_report",
           "element_nodes", "sub_names", "fem_module_path", "part_link_name", "FEM_TYPES",
           "MSH_TYPE", "edge_node_groups", "write_msh", "import_fem", "QuadraticNodes"]

#: Output types FreeCAD's FemMesh writes (``.inp`` with groups).
FEM_TYPES = (".inp", ".unv", ".vtu", ".vtk", ".med")
#: Gmsh 4.1 through meshio.
MSH_TYPE = ".msh"


class FemUnavailable(ImportError):
    """FreeCAD's FEM module (or meshio, for .msh) is missing."""


def fem_module_path():
    """Put FreeCAD's ``Mod/Fem`` (and ``Ext``, for FEM's PySide imports) on
    ``sys.path``, which FreeCAD's GUI does at start-up but a plain Python or
    ``freecadcmd`` session importing FreeCAD as a module does not; FEM's
    Python packages (``ObjectsFem``, ``femtools``, ``feminout``) then
    import.  Returns the ``Mod/Fem`` folder."""
    import FreeCAD
    res = FreeCAD.getResourceDir()
    fem_dir = os.path.join(res, "Mod", "Fem")
    for p in (fem_dir, os.path.join(res, "Ext")):
        if os.path.isdir(p) and p not in sys.path:
            sys.path.append(p)
    return fem_dir


def part_link_name(version=None):
    """``"Shape"`` on FreeCAD 0.22 / 1.0 and later, ``"Part"`` before: the
    property of a FEM mesh object through which FEM finds its geometry
    (the names of FEM's own Gmsh mesh objects' links)."""
    if version is None:
        import FreeCAD
        version = FreeCAD.Version()
    try:
        major, minor = int(version[0]), int(version[1])
    except (ValueError, IndexError, TypeError):
        return "Shape"
    return "Shape" if (major, minor) >= (0, 22) else "Part"


def import_fem():
    """FreeCAD's ``Fem`` module; FemUnavailable with what to install."""
    try:
        fem_module_path()   # imports FreeCAD, which Fem needs loaded first
        import Fem
    except ImportError as exc:
        raise FemUnavailable(
            "FreeCAD's FEM module is not available (%s): install FreeCAD with its FEM "
            "workbench (Debian: apt-get install freecad)" % exc) from exc
    return Fem


# ------------------------------------------------------------------ midside nodes

class QuadraticNodes:
    """Midside nodes of a mesh: ``edges`` (k, 2) sorted node pairs (mesh
    node indices), ``points`` (k, 3) world midside nodes, ``on_cad_edge``
    (k,) bool, ``triangle_edges`` (m, 3) index into ``edges`` of the
    triangle edges n1-n2, n2-n3, n3-n1, ``cad_edge`` (k,) id of the
    :class:`~sizingwb.cad.edges.EdgeMesh` edge a midside node lies on
    (-1 inside a face)."""

    def __init__(self, edges, points, on_cad_edge, triangle_edges, cad_edge):
        self.edges = edges
        self.points = points
        self.on_cad_edge = on_cad_edge
        self.triangle_edges = triangle_edges
        self.cad_edge = cad_edge


def _edge_mesh_ids(result):
    """(N_edge_mesh,) mesh node index of every EdgeMesh node (-1 where no
    meshed face uses it): the mesher renumbers nodes after dropping unused
    ones, and a face's ``face_nodes`` start with its boundary nodes."""
    em = result.field.edge_mesh
    out = np.full(len(em.nodes), -1, dtype=np.int64)
    for fi, fs in enumerate(result.field.faces):
        nodes = result.face_nodes[fi]
        if not len(nodes) or fs.boundary is None:
            continue
        orig = np.asarray(fs.boundary.node_ids, dtype=np.int64)
        out[orig] = nodes[:len(orig)]
    return out


def _curve_midpoints(edge, ta, tb, target):
    """Points (k, 3) of ``edge``'s curve nearest ``target`` (k, 3), by
    Newton on the parameter from the midpoints of [ta, tb], kept inside."""
    try:
        kind = type(edge.Curve).__name__
    except Exception:
        kind = "?"
    out = np.empty((len(ta), 3))
    for j in range(len(ta)):
        a, b = float(ta[j]), float(tb[j])
        t = 0.5 * (a + b)
        lo, hi = min(a, b), max(a, b)
        if kind not in ("Line", "LineSegment"):
            m = target[j]
            for _ in range(4):
                p = edge.valueAt(t)
                d1 = edge.derivative1At(t)
                d2 = edge.derivative2At(t)
                r = (p.x - m[0], p.y - m[1], p.z - m[2])
                f = r[0] * d1.x + r[1] * d1.y + r[2] * d1.z
                fp = (d1.x * d1.x + d1.y * d1.y + d1.z * d1.z
                      + r[0] * d2.x + r[1] * d2.y + r[2] * d2.z)
                if not (fp > 0):
                    break
                step = f / fp
                t = min(hi, max(lo, t - step))
                if abs(step) <= 1e-12 * max(1.0, abs(hi - lo)):
                    break
        p = edge.valueAt(t)
        out[j] = (p.x, p.y, p.z)
    return out


def _surface_midpoints(domain, uv_mid, target, iterations=4):
    """Points (k, 3) of the face's surface nearest ``target`` (k, 3): damped
    Gauss-Newton steps in uv from ``uv_mid`` (k, 2), a step kept only where
    it brings the point closer and stays in the face's uv box, and the
    whole move only when it stays within half the chord of the surface
    point of ``uv_mid`` (a safeguard near poles)."""
    uv = np.array(uv_mid, dtype=float)
    p0, su, sv = (np.array(a, dtype=float) for a in domain.d1(uv))
    p = p0.copy()
    d = np.linalg.norm(target - p, axis=1)
    umin, umax, vmin, vmax = domain.bounds
    for _ in range(iterations):
        step = gauss_newton_step(su, sv, target - p)
        trial = uv + step
        inside = ((trial[:, 0] >= umin) & (trial[:, 0] <= umax)
                  & (trial[:, 1] >= vmin) & (trial[:, 1] <= vmax))
        trial[~inside] = uv[~inside]
        pt, sut, svt = (np.array(x, dtype=float) for x in domain.d1(trial))
        dt = np.linalg.norm(target - pt, axis=1)
        better = dt < d
        uv[better], p[better], su[better], sv[better] = (
            trial[better], pt[better], sut[better], svt[better])
        d[better] = dt[better]
    return p, p0


def quadratic_nodes(result):
    """The :class:`QuadraticNodes` of ``result`` (computed once, kept on
    the result).  See the module docstring for where the nodes go."""
    cached = getattr(result, "_quadratic_nodes", None)
    if cached is not None:
        return cached
    pts = np.asarray(result.points, dtype=float)
    tri = np.asarray(result.triangles, dtype=np.int64)
    n = len(pts)
    te = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1)   # (m, 3, 2)
    te_sorted = np.sort(te, axis=2)
    keys = te_sorted[..., 0] * n + te_sorted[..., 1]
    ukeys, inv = np.unique(keys.ravel(), return_inverse=True)
    inv = inv.reshape(-1, 3)
    edges = np.column_stack([ukeys // n, ukeys % n])
    mid = 0.5 * (pts[edges[:, 0]] + pts[edges[:, 1]])
    done = np.zeros(len(edges), dtype=bool)
    cad_edge = np.full(len(edges), -1, dtype=np.int64)

    # segments of CAD edges: on the edge curve
    em = result.field.edge_mesh
    ids = _edge_mesh_ids(result)
    for i, edge in enumerate(em.edges):
        if em.degenerated[i]:
            continue
        nid = ids[np.asarray(em.node_ids[i], dtype=np.int64)]
        t = np.asarray(em.params[i], dtype=float)
        a, b = nid[:-1], nid[1:]
        ok = (a >= 0) & (b >= 0) & (a != b)
        if not ok.any():
            continue
        a, b, ta, tb = a[ok], b[ok], t[:-1][ok], t[1:][ok]
        k = np.minimum(a, b) * n + np.maximum(a, b)
        pos = np.minimum(np.searchsorted(ukeys, k), len(ukeys) - 1)
        hit = (ukeys[pos] == k) & ~done[pos]
        if not hit.any():
            continue
        pos, ta, tb = pos[hit], ta[hit], tb[hit]
        mid[pos] = _curve_midpoints(edge, ta, tb, 0.5 * (pts[a[hit]] + pts[b[hit]]))
        done[pos] = True
        cad_edge[pos] = i
    on_cad = done.copy()

    # the other edges: on the surface of their face
    for fi, fs in enumerate(result.field.faces):
        sel = np.flatnonzero(result.face_ids == fi)
        if not len(sel):
            continue
        loc = result.stats["faces"][fi]["local_triangles"]
        uv = result.face_uv[fi]
        le = np.stack([loc[:, [0, 1]], loc[:, [1, 2]], loc[:, [2, 0]]], axis=1).reshape(-1, 2)
        pos = inv[sel].ravel()
        todo = ~done[pos]
        if not todo.any():
            continue
        pos, le = pos[todo], le[todo]
        pos, first = np.unique(pos, return_index=True)
        le = le[first]
        uv_mid = 0.5 * (uv[le[:, 0]] + uv[le[:, 1]])
        target = mid[pos]
        p, p0 = _surface_midpoints(fs.domain, uv_mid, target)
        chord = np.linalg.norm(pts[edges[pos, 0]] - pts[edges[pos, 1]], axis=1)
        far = np.linalg.norm(p - p0, axis=1) > 0.5 * chord
        p[far] = p0[far]
        mid[pos] = p
        done[pos] = True
    q = QuadraticNodes(edges, mid, on_cad, inv, cad_edge)
    result._quadratic_nodes = q
    return q


def element_nodes(result, order=2):
    """(points (N', 3), elements (m, 3 or 6)) as 0-based indices: order 1
    the mesh itself, order 2 with the midside nodes appended after the mesh
    nodes, elements n1, n2, n3, n12, n23, n31."""
    order = _order(order)
    pts = np.asarray(result.points, dtype=float)
    tri = np.asarray(result.triangles, dtype=np.int64)
    if order == 1:
        return pts, tri
    q = quadratic_nodes(result)
    return np.vstack([pts, q.points]), np.column_stack([tri, len(pts) + q.triangle_edges])


def _order(order):
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError("order must be 1 (3-node triangles) or 2 (6-node triangles), got %r"
                         % (order,))
    return int(order)


def quadratic_report(result):
    """Quality of the 6-node elements (a dict): ``scaled_jacobian``
    (min, mean, the number of elements at or below 0, i.e. inverted, and
    below 0.5, and the 10 worst element ids, 1-based) and how far the
    midside nodes moved off the chord midpoints (world length, max and
    mean over the mesh edges, relative to the edge length)."""
    q = quadratic_nodes(result)
    pts, el = element_nodes(result, 2)
    sj = _quad.scaled_jacobian(pts[el])
    good = np.isfinite(sj)
    chord = np.linalg.norm(pts[q.edges[:, 0]] - pts[q.edges[:, 1]], axis=1)
    off = np.linalg.norm(q.points - 0.5 * (pts[q.edges[:, 0]] + pts[q.edges[:, 1]]), axis=1)
    rel = off / np.where(chord > 0, chord, 1.0)
    worst = np.argsort(np.where(good, sj, np.inf))[:10]
    return {
        "order": 2,
        "n_midside_nodes": int(len(q.points)),
        "scaled_jacobian": {
            "min": float(sj[good].min()) if good.any() else float("nan"),
            "mean": float(sj[good].mean()) if good.any() else float("nan"),
            "n_inverted": int(np.sum(sj[good] <= 0.0)),
            "n_below_0.5": int(np.sum(sj[good] < 0.5)),
            "worst_elements": [int(k) + 1 for k in worst if good[k]],
        },
        "midside_offset": {"max": float(rel.max()) if len(rel) else 0.0,
                           "mean": float(rel.mean()) if len(rel) else 0.0},
    }


# ------------------------------------------------------------------ names

def sub_names(result, shape=None):
    """(face names per field face, edge names per EdgeMesh edge id): the
    ``FaceN`` / ``EdgeN`` names the shape gives them.

    With ``shape`` (the part the field's faces come from) the names are
    the indices in ``shape.Faces`` / ``shape.Edges`` (found by identity;
    None for a sub-shape not in it).  Without it, face names come from the
    field (its ``"Box.Face3"`` style prefix dropped when every face is of
    one object); edges are numbered as FreeCAD numbers the edges of a shape
    made of exactly those faces (the order of first appearance along the
    faces), which is the part's own numbering when the field holds all of
    its faces in order."""
    field = result.field
    em = field.edge_mesh
    if shape is not None:
        faces = _index_names(field.input_faces, shape.Faces, "Face")
        edges = _index_names(em.edges, shape.Edges, "Edge")
        return faces, edges
    names = list(field.face_names)
    prefixes = {nm.rsplit(".", 1)[0] if "." in nm else "" for nm in names}
    if len(prefixes) == 1:
        names = [nm.rsplit(".", 1)[-1] for nm in names]
    names = [nm.replace("#", "_") for nm in names]
    order = {}
    for f in field.input_faces:
        for e in f.Edges:
            try:
                k = em.edge_id(e)
            except ValueError:
                continue
            if k not in order:
                order[k] = len(order) + 1
    edges = ["Edge%d" % order[k] if k in order else None for k in range(len(em.edges))]
    return names, edges


def _index_names(items, reference, kind):
    by_hash = {}
    for k, s in enumerate(reference):
        by_hash.setdefault(s.hashCode(), []).append(k)
    out = []
    for it in items:
        name = None
        for k in by_hash.get(it.hashCode(), ()):
            if reference[k].isSame(it):
                name = "%s%d" % (kind, k + 1)
                break
        out.append(name)
    return out


def edge_node_groups(result, order=2, shape=None):
    """{edge name: sorted 0-based node indices} of the nodes on each CAD
    edge (the midside nodes of its segments included for order 2)."""
    order = _order(order)
    em = result.field.edge_mesh
    ids = _edge_mesh_ids(result)
    _, edge_names = sub_names(result, shape)
    groups = {}
    q = quadratic_nodes(result) if order == 2 else None
    n = len(result.points)
    for i in range(len(em.edges)):
        name = edge_names[i]
        if name is None or em.degenerated[i]:
            continue
        nid = ids[np.asarray(em.node_ids[i], dtype=np.int64)]
        nid = nid[nid >= 0]
        if not len(nid):
            continue
        parts = [nid]
        if q is not None:
            parts.append(n + np.flatnonzero(q.cad_edge == i))
        groups[name] = np.unique(np.concatenate(parts))
    return groups


# ------------------------------------------------------------------ FemMesh

def to_femmesh(result, order=2, shape=None, groups=True):
    """A ``Fem.FemMesh`` of ``result``: 3-node (order 1) or 6-node (order 2)
    triangles, world coordinates, node ids 1-based (see the module
    docstring).  With ``groups``: an element group per CAD face (``Face3``)
    and a node group per CAD edge (``Edge7``), named after ``shape`` when
    given (see :func:`sub_names`).  Raises FemUnavailable without FEM."""
    order = _order(order)
    Fem = import_fem()
    pts, el = element_nodes(result, order)
    fm = Fem.FemMesh()
    for k, (x, y, z) in enumerate(pts.tolist()):
        fm.addNode(x, y, z, k + 1)
    for k, row in enumerate((el + 1).tolist()):
        fm.addFace(row, k + 1)
    if groups:
        face_names, _ = sub_names(result, shape)
        fids = np.asarray(result.face_ids)
        for fi, name in enumerate(face_names):
            sel = np.flatnonzero(fids == fi)
            if name is None or not len(sel):
                continue
            g = fm.addGroup(name, "Face")
            fm.addGroupElements(g, (sel + 1).tolist())
        for name, nodes in sorted(edge_node_groups(result, order, shape).items(),
                                  key=lambda kv: int(kv[0][4:])):
            g = fm.addGroup(name, "Node")
            fm.addGroupElements(g, (nodes + 1).tolist())
    return fm


def write(result, path, order=2, shape=None, final_name=None):
    """Write ``result`` as a finite-element mesh by ``path``'s extension:
    ``.inp`` (CalculiX S3 / S6, an ``*ELSET`` per face and an ``*NSET`` per
    edge), ``.unv``, ``.vtu``, ``.vtk``, ``.med`` through FreeCAD's FemMesh,
    ``.msh`` (Gmsh 4.1, a physical group per face) through meshio.
    ``final_name``: the file name ``path`` will be renamed to (a MED file
    names its mesh after the file it is written as, and FreeCAD reads back
    only the mesh named after the file it reads).  Returns ``path``."""
    ext = os.path.splitext(path)[1].lower()
    solid = _has_tetrahedra(result)
    if ext == MSH_TYPE:
        return (write_msh_tetra if solid else write_msh)(result, path, order, shape)
    if ext not in FEM_TYPES:
        raise ValueError("unsupported finite-element format %r (use %s)"
                         % (ext, ", ".join(FEM_TYPES + (MSH_TYPE,))))
    # a volume result (mesh(..., volume=True), volume_from_surface): its
    # tet4 / tet10 elements (the order it was meshed with), not the shells
    fm = tetra_femmesh(result) if solid else to_femmesh(result, order, shape, groups=True)
    if ext == ".inp":
        # FemMesh.write leaves the groups out; writeABAQUS(..., 1, True)
        # writes the highest-dimension elements with the groups
        fm.writeABAQUS(path, 1, True)
    elif ext == ".med" and final_name and final_name != os.path.basename(path):
        import shutil
        import tempfile
        folder = tempfile.mkdtemp(prefix="sizingwb_med_")
        try:
            fm.write(os.path.join(folder, final_name))
            shutil.move(os.path.join(folder, final_name), path)
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    else:
        fm.write(path)
    if not os.path.isfile(path):
        raise OSError("FreeCAD wrote no %s" % path)
    return path


def _has_tetrahedra(result):
    tets = getattr(result, "tetrahedra", None)
    return tets is not None and len(tets) > 0


def write_msh_tetra(result, path, order=None, shape=None):
    """Gmsh 4.1 ASCII ``.msh`` of a volume result through meshio: a
    ``triangle`` block and physical group per CAD face (the boundary, 3-node)
    and one ``tetra`` / ``tetra10`` block, physical group ``Solid`` (dimension
    3).  ``order`` is the result's own (tet4 or tet10)."""
    try:
        import meshio
    except ImportError as exc:
        raise FemUnavailable("writing .msh needs meshio (Debian: apt-get install "
                             "python3-meshio; pip install meshio)") from exc
    face_names, _ = sub_names(result, shape)
    fids = np.asarray(result.face_ids)
    tri = np.asarray(result.triangles, dtype=np.int64)
    tets = np.asarray(result.tetrahedra, dtype=np.int64)
    cells, phys, field_data = [], [], {}
    for fi, name in enumerate(face_names):
        sel = np.flatnonzero(fids == fi)
        if not len(sel):
            continue
        cells.append(("triangle", tri[sel]))
        phys.append(np.full(len(sel), fi + 1, dtype=np.int32))
        field_data[name or "Face_%d" % (fi + 1)] = np.array([fi + 1, 2])
    vtag = len(face_names) + 1
    if tets.shape[1] == 10:
        # meshio's tetra10 is VTK's (midside 01 12 20 03 13 23); Gmsh's
        # (ours) ends with 32, 31
        cells.append(("tetra10", tets[:, [0, 1, 2, 3, 4, 5, 6, 7, 9, 8]]))
    else:
        cells.append(("tetra", tets))
    phys.append(np.full(len(tets), vtag, dtype=np.int32))
    field_data["Solid"] = np.array([vtag, 3])
    # node entities: on a face (2, face tag), else in the solid (3, vtag)
    dim_tags = np.tile([3, vtag], (len(result.points), 1))
    for fi, nodes in enumerate(result.face_nodes):
        if len(nodes):
            dim_tags[np.asarray(nodes, dtype=np.int64)] = (2, fi + 1)
    mesh = meshio.Mesh(np.asarray(result.points, dtype=float), cells,
                       point_data={"gmsh:dim_tags": dim_tags},
                       cell_data={"gmsh:physical": phys, "gmsh:geometrical": phys},
                       field_data=field_data)
    meshio.write(path, mesh, file_format="gmsh", binary=False)
    return path


def write_msh(result, path, order=2, shape=None):
    """Gmsh 4.1 ASCII ``.msh`` through meshio: ``triangle`` or
    ``triangle6`` cells, one block and one physical group
    (``gmsh:physical``, named by ``field_data``) per CAD face."""
    try:
        import meshio
    except ImportError as exc:
        raise FemUnavailable("writing .msh needs meshio (Debian: apt-get install "
                             "python3-meshio; pip install meshio)") from exc
    order = _order(order)
    pts, el = element_nodes(result, order)
    face_names, _ = sub_names(result, shape)
    fids = np.asarray(result.face_ids)
    cells, phys, geom, field_data = [], [], [], {}
    kind = "triangle" if order == 1 else "triangle6"
    for fi, name in enumerate(face_names):
        sel = np.flatnonzero(fids == fi)
        if not len(sel):
            continue
        tag = fi + 1
        cells.append((kind, el[sel]))
        phys.append(np.full(len(sel), tag, dtype=np.int32))
        geom.append(np.full(len(sel), tag, dtype=np.int32))
        field_data[name or "Face_%d" % tag] = np.array([tag, 2])
    mesh = meshio.Mesh(pts, cells,
                       point_data={"gmsh:dim_tags": _dim_tags(result, order)},
                       cell_data={"gmsh:physical": phys, "gmsh:geometrical": geom},
                       field_data=field_data)
    # meshio picks the writer by extension only when ".msh" is the suffix
    meshio.write(path, mesh, file_format="gmsh", binary=False)
    return path


def _dim_tags(result, order):
    """(N', 2) Gmsh entity (dimension, tag) of every node: a CAD vertex
    (0, vertex id + 1), on a CAD edge (1, EdgeMesh edge id + 1), else on
    a face (2, field face index + 1)."""
    em = result.field.edge_mesh
    ids = _edge_mesh_ids(result)
    n = len(result.points)
    q = quadratic_nodes(result) if order == 2 else None
    out = np.zeros((n + (len(q.points) if q is not None else 0), 2), dtype=np.int64)
    out[:, 0] = -1
    for fi, nodes in enumerate(result.face_nodes):
        if len(nodes):
            out[nodes] = (2, fi + 1)
    for i in range(len(em.edges)):
        nid = ids[np.asarray(em.node_ids[i], dtype=np.int64)[1:-1]]
        nid = nid[nid >= 0]
        out[nid] = (1, i + 1)
    n_vertices = len(em.vertex_sizes)
    vid = ids[:n_vertices]
    live = vid >= 0
    out[vid[live], 0] = 0
    out[vid[live], 1] = np.flatnonzero(live) + 1
    if q is not None:
        on = q.cad_edge >= 0
        out[n + np.flatnonzero(on), 0] = 1
        out[n + np.flatnonzero(on), 1] = q.cad_edge[on] + 1
        # an interior midside node lies on the face of a triangle using it
        first = np.full(len(q.points), -1, dtype=np.int64)
        first[q.triangle_edges.ravel()[::-1]] = np.repeat(
            np.asarray(result.face_ids), 3)[::-1]
        out[n + np.flatnonzero(~on), 0] = 2
        out[n + np.flatnonzero(~on), 1] = first[~on] + 1
    return out


# ---------------------------------------------------------------- tetrahedra
#: Gmsh tet10 -> FreeCAD (SMDS) tet10: SMDS wants the corners of the first
#: face facing away from the fourth corner, then the midside nodes of edges
#: 12, 23, 31, 14, 24, 34 (checked against Fem.read of Gmsh's UNV).  Gmsh's
#: corners a b c d become a c b d; their edges ac, cb, ba, ad, cd, bd are
#: Gmsh's nodes 6, 5, 4, 7, 8, 9.
_TET10_TO_SMDS = [0, 2, 1, 3, 6, 5, 4, 7, 8, 9]
_TET4_TO_SMDS = [0, 2, 1, 3]


def tetra_femmesh(result):
    """A ``Fem.FemMesh`` of ``result.tetrahedra`` (tet4 or tet10 by its
    width; node ids = point index + 1, element ids from 1), for CalculiX
    solid analyses.  Only the volumes are added."""
    Fem = import_fem()
    tets = getattr(result, "tetrahedra", None)
    if tets is None or not len(tets):
        raise ValueError("the mesh result has no tetrahedra (mesh with volume=True)")
    tets = np.asarray(tets, dtype=np.int64)
    perm = _TET10_TO_SMDS if tets.shape[1] == 10 else _TET4_TO_SMDS
    used = np.unique(tets)
    fm = Fem.FemMesh()
    pts = result.points
    for i in used.tolist():
        x, y, z = pts[i]
        fm.addNode(float(x), float(y), float(z), i + 1)
    for k, t in enumerate((tets[:, perm] + 1).tolist()):
        fm.addVolume(t, k + 1)
    return fm
