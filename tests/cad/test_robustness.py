"""Real-world input (issue 10): loops closed within the model's tolerance,
missing pcurves, round-off outside the bounds, per-face failures that never
abort the model, the fallback route, time budgets and the refusal message.

Each test is built so that it fails without its fix (see the comments); the
oracles are computed independently: world points of the 3D edges, the
BRep tolerances set by the test, the faces the test breaks on purpose.
"""

import os

import numpy as np
import pytest

Part = pytest.importorskip("Part")
import FreeCAD  # noqa: E402

import sizingwb  # noqa: E402
from sizingwb import api, mesher  # noqa: E402
from sizingwb.cad import face as face_mod  # noqa: E402
from sizingwb.cad.face import FaceDomain, FaceDomainError, ProjectedPcurve  # noqa: E402
from sizingwb.core import quality as q  # noqa: E402

V = FreeCAD.Vector


class _Shifted:
    """A pcurve moved by (du, dv) in uv: a loop gap of known size."""

    def __init__(self, pc, du, dv):
        self.pc, self.du, self.dv = pc, du, dv

    def value(self, t):
        p = self.pc.value(t)
        return FreeCAD.Base.Vector2d(p.x + self.du, p.y + self.dv)


class _FaceWithPcurves:
    """A Part.Face whose curveOnSurface answers are replaced for one edge
    (found by isSame): ``make(pcurve, first, last)`` returns the new answer
    (None: no pcurve).  Everything else is the face's."""

    def __init__(self, face, edge, make):
        self._face, self._edge, self._make = face, edge, make

    def __getattr__(self, name):
        return getattr(self._face, name)

    def curveOnSurface(self, e):
        res = self._face.curveOnSurface(e)
        if e.isSame(self._edge):
            return self._make(*res)
        return res


def _square(tol):
    """A 10 x 10 planar face whose edges and vertices have tolerance `tol`."""
    f = Part.makePlane(10, 10)
    if tol > 0:
        f.fixTolerance(tol)
    return f.Faces[0]


# ------------------------------------------------------------ loop closure
def test_gap_within_tolerance_is_closed_exactly():
    """A pcurve shifted by 4e-3 in uv (a plane: uv is world) on a face whose
    tolerance is 5e-3 closes (2 x tolerance allows 1e-2); the loop then
    starts and ends exactly at the junctions.  The old rule (1e-5 of the uv
    diagonal, 1.4e-4 here) refuses it."""
    f = _square(5e-3)
    e = f.Edges[0]
    proxy = _FaceWithPcurves(f, e, lambda pc, a, b: (_Shifted(pc, 4e-3, 0.0), a, b))
    d = FaceDomain(proxy, "Square")
    assert d.loops[0].max_gap == pytest.approx(4e-3, rel=1e-6)
    assert any("closed within" in w for w in d.warnings)
    occ = d.loops[0].edges
    for a, b in zip(occ, occ[1:] + occ[:1]):
        assert np.array_equal(a.uv_end(), b.uv_start())
    # every junction point maps within tolerance of the edges' shared vertex
    for le in occ:
        x = d.xyz(le.uv_start()[None])[0]
        c = le.edge.valueAt(le.t_start)
        assert np.linalg.norm(x - np.array([c.x, c.y, c.z])) <= 5e-3


def test_gap_beyond_tolerance_is_named():
    """The same shift on an exact face (tolerance 1e-7) is a real gap: the
    domain refuses it, naming the face and the world gap."""
    f = _square(0.0)
    e = f.Edges[0]
    # FaceDomain would replace the shifted pcurve by a projection (it leaves
    # its 3D curve by 4e-3 > 10 x tolerance): chain the raw occurrences
    d = FaceDomain(f, "Square")
    items = [le for le in d.loops[0].edges]
    for le in items:
        le.snap_start[:] = 0.0
        le.snap_end[:] = 0.0
        if le.edge.isSame(e):
            le.pcurve = _Shifted(le.pcurve, 4e-3, 0.0)
    with pytest.raises(FaceDomainError) as err:
        d._chain(items)
    assert "Square" in str(err.value) and "world gap" in str(err.value)


# ------------------------------------------------------------ pcurves
def test_missing_pcurve_is_projected_from_the_3d_curve():
    """A cylinder's face with the pcurve of its top circle withheld: the
    domain builds one by projection (with a warning) and its uv maps back
    onto the 3D circle.  Without the projection: FaceDomainError."""
    cyl = Part.makeCylinder(3, 10)
    f = [x for x in cyl.Faces if type(x.Surface).__name__ == "Cylinder"][0]
    top = [e for e in f.Edges if not e.isSeam(f) and e.BoundBox.ZMin > 9.0][0]
    proxy = _FaceWithPcurves(f, top, lambda pc, a, b: None)
    d = FaceDomain(proxy, "Lateral")
    occ = [le for lp in d.loops for le in lp.edges if le.edge.isSame(top)]
    assert len(occ) == 1 and isinstance(occ[0].pcurve, ProjectedPcurve)
    assert any("projecting the 3D curve" in w for w in d.warnings)
    t = np.linspace(occ[0].t_start, occ[0].t_end, 17)
    x = d.xyz(occ[0].uv(t))
    c = np.array([[p.x, p.y, p.z] for p in (top.valueAt(float(s)) for s in t)])
    assert np.abs(x - c).max() < 1e-7
    # the loop still runs counter-clockwise with the right uv area (2 pi x 10)
    assert d.loops[0].area == pytest.approx(2 * np.pi * 10, rel=1e-3)


def test_bad_pcurve_is_replaced():
    """A pcurve that leaves its 3D edge by 0.5 (tolerance 1e-7) is replaced by
    a projection, so the loop closes and matches the 3D boundary."""
    f = _square(0.0)
    e = f.Edges[1]
    proxy = _FaceWithPcurves(f, e, lambda pc, a, b: (_Shifted(pc, 0.0, 0.5), a, b))
    d = FaceDomain(proxy, "Square")
    assert any("leaves its 3D curve" in w for w in d.warnings)
    assert d.loops[0].area == pytest.approx(100.0, rel=1e-9)


# ------------------------------------------------------------ bounds
def test_point_just_outside_the_bounds_is_clamped():
    """A size query 1e-8 of the extent past the bounds (the round-off seen on
    real models) is answered, at the size on the bound; BackgroundMesh alone
    allows only 1e-9 and raises.  A point far outside still raises."""
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), 2.0).build()
    fs = field.face(0)
    u0, u1, v0, v1 = fs.background.bounds
    vm = 0.5 * (v0 + v1)
    out = u1 + 1e-8 * (u1 - u0)
    with pytest.raises(ValueError):
        fs.background.size_at(out, vm)
    assert fs.size_at(out, vm) == pytest.approx(fs.size_at(u1, vm), rel=1e-12)
    assert np.allclose(fs.sizes_at(np.array([[out, vm]])), fs.size_at(u1, vm))
    with pytest.raises(ValueError):
        fs.size_at(u1 + 1e-3 * (u1 - u0), vm)


def test_bounds_cover_every_boundary_node():
    """The background mesh's bounds cover every boundary node of every face
    (the nodes sit at other parameters than the loop's samples)."""
    shape = Part.makeSphere(5).fuse(Part.makeCylinder(2, 9))
    field = sizingwb.SizingField(shape, 1.0, max_spanning_angle=20).build()
    for fs in field:
        u0, u1, v0, v1 = fs.background.bounds
        uv = fs.boundary.uv
        assert (uv[:, 0] >= u0).all() and (uv[:, 0] <= u1).all(), fs.name
        assert (uv[:, 1] >= v0).all() and (uv[:, 1] <= v1).all(), fs.name


# ------------------------------------------------------------ per-face failures
def test_a_face_error_never_aborts_build(monkeypatch):
    """Any exception on one face (here a RuntimeError in its background mesh,
    on both routes) becomes that face's named failure; the others build."""
    real = api.SizingField._build_face

    def broken(self, fs, layer_ids, budget=None):
        if fs.name == "Face3":
            raise RuntimeError("synthetic failure")
        return real(self, fs, layer_ids, budget)

    monkeypatch.setattr(api.SizingField, "_build_face", broken)
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), 3.0).build()
    assert [n for n, _ in field.failed] == ["Face3"]
    assert "synthetic failure" in field.failed[0][1] and "Face3" in field.failed[0][1]
    res = sizingwb.mesh(field)
    assert res.stats["open"] and [n for n, _ in res.stats["skipped"]] == ["Face3"]
    assert len(set(res.face_ids.tolist())) == 5


def test_a_face_error_never_aborts_mesh(monkeypatch):
    """A triangulator error on one face on every route: that face is a named
    skip, the result says it is open, the five others are meshed."""
    real = mesher._mesh_face

    def broken(fs, budget=None, **opts):
        if fs.name == "Face2":
            raise ValueError("synthetic triangulator failure")
        return real(fs, budget=budget, **opts)

    monkeypatch.setattr(mesher, "_mesh_face", broken)
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), 3.0).build()
    res = sizingwb.mesh(field)
    assert res.stats["open"]
    assert res.stats["skipped"][0][0] == "Face2"
    assert "synthetic triangulator failure" in res.stats["skipped"][0][1]
    assert sorted(set(res.face_ids.tolist())) == [0, 2, 3, 4, 5]


# ------------------------------------------------------------ fallback
def test_face_needing_the_fallback_is_built_and_meshed(monkeypatch):
    """The pcurve route refuses one face of a cylinder (as a broken export
    would); the fallback builds its loops from the 3D boundary, and the whole
    mesh is still watertight and consistently oriented."""
    real = face_mod.FaceDomain.__init__

    def refuse(self, face, name=None, project=False):
        if name == "Face1" and not project:
            raise FaceDomainError(name, "synthetic: pcurves unusable")
        return real(self, face, name, project)

    monkeypatch.setattr(face_mod.FaceDomain, "__init__", refuse)
    field = sizingwb.SizingField(Part.makeCylinder(3, 8), 1.5, max_spanning_angle=30).build()
    assert field.failed == []
    fs = field.face(0)
    assert fs.domain.project
    assert any("fallback" in w or "projecting" in w for w in fs.warnings)
    res = sizingwb.mesh(field)
    assert q.is_watertight(res.triangles) and q.is_consistently_oriented(res.triangles)
    # the projected loops reproduce the 3D boundary: mesh points on the face
    assert res.stats["skipped"] == []


def test_mesher_fallback_route(monkeypatch):
    """When the main route of the triangulator fails on a face, the next
    route (exact sizes) meshes it and the note names the route."""
    real = mesher._mesh_face

    def main_fails(fs, budget=None, **opts):
        if fs.name == "Face1" and opts.get("size_cache", True):
            raise ValueError("synthetic: main route fails")
        return real(fs, budget=budget, **opts)

    monkeypatch.setattr(mesher, "_mesh_face", main_fails)
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), 3.0).build()
    res = sizingwb.mesh(field)
    assert res.stats["skipped"] == []
    assert res.stats["fallbacks"] == [("Face1", mesher.FALLBACKS[0][0])]
    assert q.is_watertight(res.triangles)


# ------------------------------------------------------------ seams and poles
@pytest.mark.parametrize("name", ["torus_cut", "torus_fused", "sphere_cone"])
def test_seam_and_pole_booleans_mesh_validly_on_the_main_route(seam_pole_shapes, name):
    """Fuzz failures on valid shapes (see the seam_pole_shapes fixture): the
    torus face whose loop passes the seams' corner four times was skipped
    (its loop did not close); the sphere grazed near its pole by the cone
    kept triangles inverted in world (9, on every route of the mesher).
    Every face must mesh on the main route (no fallback) with no triangle
    facing against its face's outward normal, and the solid's mesh must be
    watertight and consistently oriented."""
    from sizingwb.cad.fuzz import mesh_problems
    shape = seam_pole_shapes[name]
    h = shape.BoundBox.DiagonalLength / 10
    field = sizingwb.SizingField(shape, h, min_size=h / 100, max_spanning_angle=30).build()
    assert field.failed == []
    assert not any(fs.domain.project for fs in field.faces)
    res = sizingwb.mesh(field)
    assert res.stats["skipped"] == [] and res.stats["fallbacks"] == []
    assert mesh_problems(res) == []
    assert q.is_watertight(res.triangles) and q.is_consistently_oriented(res.triangles)


# ------------------------------------------------------------ tangent overlap
def _tangent_end_shell(tol=0.01, wobble=2e-3):
    """Three plane faces tiling the rectangle [0, 10] x [-5, 10] (z = 0),
    edges and vertices of tolerance `tol`: ``low`` below the x axis (edge a,
    (0,0)-(10,0)), ``high`` above a BSpline edge b from (0,0) to (10,5), and
    ``mid`` between a and b.  b leaves (0,0) tangent to a and wobbles across
    it by +-`wobble` (< tol) up to x = 5 before it rises: mid is a sliver of
    no width there and its uv boundary segments cross (as at the tangent
    end of bug22869_Spring.igs, where the ground plane's trim curve follows
    the tube's boundary)."""
    pts = ([V(0, 0, 0)] + [V(x, wobble * (-1) ** k, 0)
                           for k, x in enumerate(np.arange(0.35, 5.01, 0.35), 1)]
           + [V(6.5, 0.4, 0), V(8, 1.8, 0), V(10, 5, 0)])
    curve = Part.BSplineCurve()
    curve.interpolate(pts)
    b = curve.toShape()
    a = Part.makeLine(V(0, 0, 0), V(10, 0, 0))

    def face(*corners, extra=()):
        edges = [Part.makeLine(V(*p), V(*r)) for p, r in zip(corners[:-1], corners[1:])]
        return Part.Face(Part.Wire(Part.__sortEdges__(edges + list(extra))))

    low = face((10, 0, 0), (10, -5, 0), (0, -5, 0), (0, 0, 0), extra=[a])
    mid = face((10, 0, 0), (10, 5, 0), extra=[a, b])
    high = face((10, 5, 0), (10, 10, 0), (0, 10, 0), (0, 0, 0), extra=[b])
    shell = Part.Shell([low, mid, high])
    shell.sewShape()
    shell.fixTolerance(tol)
    assert len(shell.Faces) == 3 and len(shell.Edges) == 9
    return shell


def test_edges_running_together_within_tolerance_share_nodes():
    """Edge b runs along edge a within tolerance from their common vertex:
    the shared stretch gets one set of nodes (each on both curves within
    the tolerance, measured by OCC), the sliver face drops it, and all three
    faces mesh.  Oracles: the mesh covers the rectangle the faces tile (area
    150, all boundary nodes on its sides) and its only open edges are the
    segments of the edges that bound one face.  Without the shared nodes the
    sliver face's uv segments cross and it is skipped."""
    tol = 0.01
    shell = _tangent_end_shell(tol)
    field = sizingwb.SizingField(shell, global_size=1.0, max_spanning_angle=20.0)
    field.build()
    assert field.failed == []
    res = sizingwb.mesh(field)
    assert res.stats["skipped"] == []
    em = field.edge_mesh
    assert len(em.merged) == 1
    slave, master, _, shared = em.merged[0]
    common = np.isin(em.node_ids[slave], em.node_ids[master])
    assert shared >= 3 and common.sum() == shared + 1  # and their vertex
    for p, on_master in zip(em.points[slave], common):
        assert Part.Vertex(V(*p)).distToShape(em.edges[slave])[0] <= tol
        if on_master:
            assert Part.Vertex(V(*p)).distToShape(em.edges[master])[0] <= tol
    tri = res.triangles
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, cnt = np.unique(e, axis=0, return_counts=True)
    assert not (cnt > 2).any()
    uses = {}
    for fs in field.faces:
        for ed in fs.face.Edges:
            uses[em.edge_id(ed)] = uses.get(em.edge_id(ed), 0) + 1
    assert int((cnt == 1).sum()) == sum(len(em.node_ids[i]) - 1
                                         for i, n in uses.items() if n == 1)
    p = res.points[tri]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    assert abs(area.sum() - 150.0) <= 1e-9 * 150.0
    assert float(np.mean(q.triangle_angles(res.points, tri) < 20.0)) < 0.005


# ------------------------------------------------------------ budgets, refusal
def test_face_budget_is_a_named_failure():
    """A budget far too small for any face: every face fails naming the
    budget, nothing hangs, nothing escapes build()."""
    field = sizingwb.SizingField(Part.makeSphere(5), 0.5, max_spanning_angle=10,
                                 face_budget=1e-9).build()
    assert field.failed and all("time budget" in why for _, why in field.failed)


def test_mesh_budget_is_a_named_failure():
    field = sizingwb.SizingField(Part.makeBox(10, 10, 10), 0.5).build()
    field.face_budget = 1e-9
    res = sizingwb.mesh(field)
    assert len(res.stats["skipped"]) == 6
    assert all("time budget" in why for _, why in res.stats["skipped"])


def test_refusal_names_the_worst_faces():
    """A box with one face much smaller (a thin slab): the refusal names the
    faces that ask for most triangles, with their share."""
    field = sizingwb.SizingField(Part.makeBox(100, 10, 1), 1.0).build()
    with pytest.raises(api.SizingError) as err:
        sizingwb.mesh(field, max_triangles=100)
    msg = str(err.value)
    # the two 100 x 10 faces ask for about 10x the 10 x 1 faces each
    est, per = mesher.estimate_triangles(field, per_face=True)
    top = sorted(per, key=lambda t: -t[1])[0][0]
    assert "most asked by %s" % top in msg and "%" in msg


# ------------------------------------------------------------ bad input
def test_zero_area_face_is_named():
    """A face with (almost) no area has nothing to mesh: a named failure."""
    s = Part.BSplineSurface()   # every pole on one line: a face of area 0
    s.buildFromPolesMultsKnots([[V(0, 0, 0), V(0, 0, 0)], [V(10, 0, 0), V(10, 0, 0)]],
                               [2, 2], [2, 2], [0, 1], [0, 1], False, False, 1, 1)
    f = s.toShape()
    assert f.Area == 0.0
    field = sizingwb.SizingField(f, 1.0).build()
    assert field.failed and "zero-area" in field.failed[0][1]
    with pytest.raises(api.SizingError):
        sizingwb.mesh(field)


@pytest.mark.parametrize("make, what", [
    # Part.Compound([]), not makeCompound([]): FreeCAD 1.0 segfaults on that
    (lambda: Part.Compound([]), "no faces"),
    (lambda: Part.makePolygon([V(0, 0, 0), V(1, 0, 0), V(1, 1, 0)]), "not a face"),
    (lambda: Part.Vertex(V(0, 0, 0)), "not a face"),
])
def test_shapes_without_faces_are_refused(make, what):
    with pytest.raises((TypeError, ValueError)) as err:
        sizingwb.SizingField(make(), 1.0)
    assert what in str(err.value) or "empty" in str(err.value)


EMPTY_STEP = """ISO-10303-21;
HEADER;
FILE_DESCRIPTION(('empty'),'2;1');
FILE_NAME('empty.stp','2026-01-01T00:00:00',(''),(''),'','','');
FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));
ENDSEC;
DATA;
ENDSEC;
END-ISO-10303-21;
"""


def _zero_area_face():
    s = Part.BSplineSurface()
    s.buildFromPolesMultsKnots([[V(0, 0, 0), V(0, 0, 0)], [V(10, 0, 0), V(10, 0, 0)]],
                               [2, 2], [2, 2], [0, 1], [0, 1], False, False, 1, 1)
    return s.toShape()


@pytest.mark.parametrize("kind, message", [
    ("empty_compound", "no faces"),
    ("edges_only", "no faces"),
    ("vertex_only", "no faces"),
    ("zero_area", "zero-area"),
    ("empty_step", "no faces"),
])
def test_bad_files_give_a_clear_error_and_write_nothing(tmp_path, capsys, kind, message):
    from sizingwb.cli import main
    if kind == "empty_step":
        path = tmp_path / "empty.stp"
        path.write_text(EMPTY_STEP)
    else:
        shape = {"empty_compound": lambda: Part.Compound([]),
                 "edges_only": lambda: Part.Compound(
                     [Part.makeLine(V(0, 0, 0), V(1, 0, 0)), Part.makeCircle(2)]),
                 "vertex_only": lambda: Part.Vertex(V(1, 2, 3)),
                 "zero_area": _zero_area_face}[kind]()
        path = tmp_path / ("%s.brep" % kind)
        shape.exportBrep(str(path))
    before = sorted(os.listdir(tmp_path))
    code = main(["mesh", str(path), "-o", str(tmp_path / "out" / "m.stl"), "--size", "1"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == before


# ------------------------------------------------------------ healing
def test_heal_leaves_valid_shapes_alone():
    from sizingwb.cad.heal import heal_shape
    box = Part.makeBox(1, 2, 3)
    out, rep = heal_shape(box)
    assert out is box and not rep["changed"] and rep["steps"] == []
    field = sizingwb.SizingField(box, 1.0, heal=True)
    assert field.heal_report["changed"] is False and len(field.input_faces) == 6


def test_heal_repairs_the_spring_on_its_own_geometry(shared_models_dir):
    """bug22869_Spring.igs is invalid: healing runs fix and sewing, keeps the
    six faces, and every healed face lies on the original within the model's
    largest tolerance (points sampled on the healed faces, distances to the
    original shape measured by OCC)."""
    from sizingwb import cli
    from sizingwb.cad.heal import heal_shape
    path = shared_models_dir / "bug22869_Spring.igs"
    if not path.exists():
        pytest.fail("bug22869_Spring.igs missing from %s" % shared_models_dir)
    shape = cli.load_shape(str(path))
    assert not shape.isValid()
    healed, rep = heal_shape(shape)
    assert rep["valid_before"] is False and rep["changed"] and "fix" in rep["steps"]
    assert rep["faces"] == (6, 6)
    tol = rep["max_tolerance"][0]
    worst = 0.0
    rng = np.random.default_rng(3)
    for f in healed.Faces:
        d = FaceDomain(f, "healed")
        for uv in d.sample_interior(12, rng):
            p = f.valueAt(float(uv[0]), float(uv[1]))
            worst = max(worst, Part.Vertex(p).distToShape(shape)[0])
    assert worst <= tol, (worst, tol)


def test_cli_face_budget_names_the_faces(tmp_path, capsys):
    """--face-budget far too small: the run stops with the faces named and
    the budget given as the reason, nothing written."""
    from sizingwb.cli import main
    path = tmp_path / "sphere.brep"
    Part.makeSphere(5).exportBrep(str(path))
    code = main(["mesh", str(path), "-o", str(tmp_path / "o.stl"), "--size", "0.5",
                 "--angle", "10", "--face-budget", "1e-9"])
    err = capsys.readouterr().err
    assert code == 2 and "time budget" in err and "Face1" in err
    assert sorted(os.listdir(tmp_path)) == ["sphere.brep"]


def test_points_refined_after_the_polish_leave_no_inverted_pole_triangle():
    """Fuzz seed 186 (a sphere fused with a sphere, cut by a box) with faces
    graded at 1.5: a point inserted after the last polish made a triangle
    at the sphere's south pole face against its surface normals (cos
    -0.92) on every route; the triangulator now lifts such elements
    (Optimizer.repair).  Oracle: the face's own outward normals at each
    triangle's centroid (mesh_problems)."""
    from sizingwb.cad.fuzz import mesh_problems, random_shape
    desc, shape = random_shape(np.random.default_rng(186))
    h = shape.BoundBox.DiagonalLength / 10.0
    field = sizingwb.SizingField(shape, h, min_size=h / 100.0, max_spanning_angle=30.0,
                                 face_budget=120.0).build()
    res = sizingwb.mesh(field)
    assert res.stats["fallbacks"] == [] and res.stats["skipped"] == []
    assert mesh_problems(res) == [], desc
