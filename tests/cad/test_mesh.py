"""Whole-shape meshing (issue 4 acceptance): validity, watertightness, quality,
size conformance, boundary layers, curvature, round trips.

Independent references: the BRep's own Euler characteristic (V - E + F minus
inner loops, degenerated edges left out), FreeCAD's Mesh module for solidity
and STL reading, exact surface radii for the chordal bound.
"""

import math
import os

import numpy as np
import pytest

Part = pytest.importorskip("Part")
import FreeCAD  # noqa: E402
import Mesh  # noqa: E402

import sizingwb  # noqa: E402
from sizingwb.cad import shapes  # noqa: E402
from sizingwb.core import quality as q  # noqa: E402

MIN_ANGLE_OK = 0.995
MEAN_GAMMA = 0.90
SIZE_OK = 0.90


def brep_euler(shape):
    """V - E + F of the BRep surface, inner loops subtracted, poles collapsed."""
    v = len(shape.Vertexes)
    e = sum(1 for ed in shape.Edges if not ed.Degenerated)
    f = len(shape.Faces)
    holes = sum(len(face.Wires) - 1 for face in shape.Faces)
    return v - e + f - holes


def check_faces_valid(result):
    """Per face: triangles positive in uv, boundary nodes kept exactly."""
    for fi, fs in enumerate(result.field.faces):
        if not fs.ok:
            continue
        loc = result.stats["faces"][fi]["local_triangles"]
        uv = result.face_uv[fi]
        p = uv[loc]
        area = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
        if fs.domain.reversed:
            area = -area
        assert (area > 0).all(), "%s: %d inverted triangles in uv" % (fs.name, (area <= 0).sum())
        nb = len(fs.boundary.uv)
        assert np.array_equal(uv[:nb], fs.boundary.uv), fs.name
        assert np.array_equal(result.face_nodes[fi][:nb], fs.boundary.node_ids), fs.name
        # the face's triangles cover its uv domain exactly (no overlap, no gap)
        loops_area = sum(abs(0.5 * np.sum(lp.uv[:, 0] * np.roll(lp.uv[:, 1], -1)
                                          - np.roll(lp.uv[:, 0], -1) * lp.uv[:, 1]))
                         * (1 if lp.outer else -1) for lp in fs.boundary.loops)
        covered = 0.5 * np.abs(area).sum()
        if any(lp.pole.any() for lp in fs.boundary.loops):
            # the zero-area triangles on collapsed poles are dropped
            assert 0.8 * loops_area < covered < loops_area, fs.name
        else:
            assert covered == pytest.approx(loops_area, rel=1e-9), fs.name
    # boundary nodes keep their world position (the shared EdgeMesh nodes)
    em = result.field.edge_mesh
    for fi, fs in enumerate(result.field.faces):
        if fs.ok:
            nodes = result.face_nodes[fi][:len(fs.boundary.uv)]
            np.testing.assert_allclose(result.points[nodes], fs.boundary.xyz, atol=1e-12)
    assert len(em.nodes) == len(np.unique(np.concatenate(
        [result.face_nodes[fi][:len(fs.boundary.uv)]
         for fi, fs in enumerate(result.field.faces) if fs.ok])))
    # every node's uv on its face maps to its world point (boundary nodes
    # lie on the 3D edge, which may be off the pcurve by the edge's
    # tolerance); each face's triangles use only that face's nodes
    scale = float(np.ptp(result.points, axis=0).max())
    model_tol = max([e.Tolerance for f in result.field.input_faces for e in f.Edges]
                    + [v.Tolerance for f in result.field.input_faces for v in f.Vertexes] + [0.0])
    for fi, fs in enumerate(result.field.faces):
        if not fs.ok:
            continue
        # the model's own tolerance: a sloppy export (trj7, valid, largest
        # tolerance 0.0098) has a boundary node 0.006 off one face whose own
        # edges declare 5e-4
        tol = model_tol
        np.testing.assert_allclose(fs.domain.xyz(result.face_uv[fi]),
                                   result.points[result.face_nodes[fi]],
                                   atol=max(1e-6 * scale, 10 * tol))
        used = np.unique(result.triangles[result.face_ids == fi])
        assert np.isin(used, result.face_nodes[fi]).all(), fs.name


def check_quality(result, name):
    rep = result.quality()
    print("%s: %d triangles, min angle %.2f (%.3f %% >= 20), mean gamma %.3f, "
          "size ok %.1f %%, worst triangles %s"
          % (name, rep["n_triangles"], rep["min_angle"]["min"], 100 * rep["frac_min_angle_ok"],
             rep["gamma"]["mean"], 100 * rep["frac_size_ok"], rep["min_angle"]["worst"][:3]))
    assert rep["frac_min_angle_ok"] >= MIN_ANGLE_OK, name
    assert rep["gamma"]["mean"] >= MEAN_GAMMA, name
    assert rep["frac_size_ok"] >= SIZE_OK, name
    return rep


def check_closed(result, shape, name):
    tri = result.triangles
    assert q.is_watertight(tri), name
    assert q.is_consistently_oriented(tri), name
    assert q.euler_characteristic(tri) == brep_euler(shape), name
    # outward: the signed volume is positive and equals the solid's
    p = result.points[tri]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
    assert vol == pytest.approx(shape.Volume, rel=0.02), name
    m = result.to_mesh()
    assert (m.CountPoints, m.CountFacets) == (len(result.points), len(tri)), name
    assert m.isSolid(), name


ANALYTIC = {
    "plate_with_holes": lambda: shapes.plate_with_holes(),
    "cylinder": lambda: Part.makeCylinder(3, 10),
    "sphere": lambda: Part.makeSphere(5),
    "torus": lambda: Part.makeTorus(6, 2),
    "filleted_box": lambda: shapes.filleted_box(),
    "cone": lambda: shapes.cone(),  # an apex pole: curvature radius 0 there
}


@pytest.mark.parametrize("name", sorted(ANALYTIC))
def test_analytic_solids(name):
    shape = ANALYTIC[name]()
    field = sizingwb.SizingField(shape, global_size=1.0, max_spanning_angle=20).build()
    result = sizingwb.mesh(field)
    check_faces_valid(result)
    check_quality(result, name)
    check_closed(result, shape, name)


def test_bspline_patch_open_face():
    face = shapes.bspline_patch()
    field = sizingwb.SizingField(face, global_size=0.8, max_spanning_angle=15).build()
    result = sizingwb.mesh(field)
    check_faces_valid(result)
    check_quality(result, "bspline_patch")
    _, counts = q.edge_use_counts(result.triangles)
    assert set(np.unique(counts)) <= {1, 2}
    # the open boundary is exactly the face's boundary loop
    assert (counts == 1).sum() == len(field.face(0).boundary.uv)


def ruled_bspline():
    """A curved ruled BSpline face (degrees 1 x 3, unevenly parametrised,
    nearly developable: |K| < 0.01 against curvatures up to 0.3)."""
    from FreeCAD import Vector as V
    a = [V(0, 0, 0), V(0.5, 2, 1.5), V(0, 5, 2.5), V(-0.5, 7, 1.0), V(0, 9, 0)]
    b = [V(3, 0, 0.5), V(3.5, 1.5, 2.5), V(3, 4, 3.5), V(2.5, 7.5, 1.5), V(3, 9, 0.2)]
    s = Part.BSplineSurface()
    s.buildFromPolesMultsKnots([a, b], [2, 2], [4, 1, 4], [0, 1], [0, 0.4, 1],
                               False, False, 1, 3)
    return s.toShape()


def test_curved_bspline_interior_is_one_lattice():
    """Uniform size on a nearly developable curved BSpline: away from the
    boundary the triangles are (nearly) equilateral in world, one lattice,
    not patches out of step where the fronts met (front points are placed
    in world, not only in the edge's metric)."""
    face = ruled_bspline()
    field = sizingwb.SizingField(face, global_size=face.BoundBox.DiagonalLength / 60,
                                 max_spanning_angle=10).build()
    result = sizingwb.mesh(field)
    check_faces_valid(result)
    check_quality(result, "ruled_bspline")
    gamma = q.radius_ratio(result.points, result.triangles)
    uv = result.face_uv[0][result.stats["faces"][0]["local_triangles"]].mean(axis=1)
    u0, u1, v0, v1 = field.face(0).domain.bounds
    su, sv = (uv[:, 0] - u0) / (u1 - u0), (uv[:, 1] - v0) / (v1 - v0)
    inner = (np.minimum(su, sv) > 0.15) & (np.maximum(su, sv) < 0.85)
    assert inner.sum() > 500
    good = float(np.mean(gamma[inner] > 0.99))
    print("ruled BSpline: %.3f of %d interior triangles with gamma > 0.99"
          % (good, inner.sum()))
    assert good >= 0.95


#: STEP models of ../shared/models whose solids fail the quality bars, with
#: the reason (strict xfail: passing makes the test fail).  The M6 screw's
#: thread strip (2.4 % of triangles below 20 degrees) passes since the
#: proximity sizes; bug24595's bad triangles are not on narrow faces.
SOLID_KNOWN = {
    "bug24595_281390.stp": "0.69 % of triangles with an angle below 20 degrees at "
                           "h = diag/25 (bar 0.5 %): on its large cylinder and its "
                           "BSpline faces, not narrow strips; proximity does not change it",
}
SOLID_MODELS = ["M6-1x12-countersunk-screw.step", "as1-oc-214.stp", "bug24283_spheres.stp",
                "bug24595_281390.stp", "face_recognition_sample_part.stp"]


@pytest.mark.parametrize("model", [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=SOLID_KNOWN[m]))
    if m in SOLID_KNOWN else m for m in SOLID_MODELS])
def test_every_solid_of_the_shared_models(shared_models_dir, model):
    """Each solid of the STEP models with solids (the piattello's 313 faces
    are meshed by test_real_models.py): valid
    faces, the quality bars, closed."""
    path = os.path.join(shared_models_dir, model)
    if not os.path.exists(path):
        pytest.skip("%s is not in %s" % (model, shared_models_dir))
    shape = Part.read(path)
    assert shape.Solids, model
    for k, solid in enumerate(shape.Solids):
        name = "%s#%d" % (model, k)
        diag = solid.BoundBox.DiagonalLength
        field = sizingwb.SizingField(solid, global_size=diag / 25, max_spanning_angle=20).build()
        assert not field.failed, (name, field.failed)
        result = sizingwb.mesh(field)
        check_faces_valid(result)
        check_quality(result, name)
        check_closed(result, solid, name)


def test_the_solid_list_covers_the_shared_step_models(shared_models_dir):
    """Every STEP model with solids is in SOLID_MODELS (but the 313-face
    piattello, too slow here), so a new model is not silently left out."""
    with_solids = sorted(n for n in os.listdir(shared_models_dir)
                         if n.lower().endswith((".stp", ".step"))
                         and Part.read(os.path.join(shared_models_dir, n)).Solids)
    assert sorted(SOLID_MODELS + ["bug27453_165-174_piattello.stp"]) == with_solids


#: Shells of models without solids that miss a quality bar, with the reason.
SHELL_KNOWN = {
    "trj7_k1-al-214.stp#2": "mean gamma 0.864 at h = diag/25 (bar 0.90; 328 triangles "
                            "on a sloppy export's small shell, issue 10 open)",
}


def test_every_open_shell_of_the_shared_models(shared_models_dir):
    """Models without solids (splinecage.stp: open BSpline shells) are
    meshed as surfaces: valid per face, the issue's quality bars, every
    edge used once (the shell's border) or twice, consistently oriented."""
    shells = []
    for name in sorted(os.listdir(shared_models_dir)):
        if name.lower().endswith((".stp", ".step")):
            shape = Part.read(os.path.join(shared_models_dir, name))
            if not shape.Solids:
                shells += [("%s#%d" % (name, k), sh) for k, sh in enumerate(shape.Shells)]
    if not shells:
        pytest.skip("no model without solids in %s" % shared_models_dir)
    below_bars = {}
    for name, shell in shells:
        field = sizingwb.SizingField(shell, global_size=shell.BoundBox.DiagonalLength / 25,
                                     max_spanning_angle=20).build()
        assert not field.failed, (name, field.failed)
        result = sizingwb.mesh(field)
        check_faces_valid(result)
        try:
            check_quality(result, name)
        except AssertionError as exc:
            below_bars[name] = str(exc)
        _, counts = q.edge_use_counts(result.triangles)
        assert set(np.unique(counts)) <= {1, 2}, name
        assert q.is_consistently_oriented(result.triangles), name
    # exactly the known shells miss a quality bar (one that passes again
    # must leave SHELL_KNOWN)
    assert sorted(below_bars) == sorted(SHELL_KNOWN), below_bars


def test_narrow_curved_band_stays_on_its_surface(height=0.125):
    """A cylinder band (radius 3) far narrower than the size (1.58, chords
    of a 30 degree spanning angle sag by 0.1, nearly the band's height), as
    the M6 screw's thread crest: every triangle's world normal stays within
    45 degrees of the cylinder's radial direction at its centroid (oracle:
    the analytic normal).  The optimiser's world shape measure alone swapped
    to diagonals reaching across the bore (87 degrees off, folds; Gmsh then
    refused the screw's surface as self-intersecting)."""
    face = Part.makeCylinder(3.0, height).Faces[0]
    res = sizingwb.mesh(sizingwb.SizingField(face, global_size=1.58,
                                             max_spanning_angle=30))
    p = res.points[res.triangles]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    c = p.mean(axis=1)
    radial = np.column_stack([c[:, :2], np.zeros(len(c))])
    radial /= np.linalg.norm(radial, axis=1)[:, None]
    cos = np.abs(np.einsum("ij,ij->i", n, radial))
    print("band %.3f: %d triangles, worst normal %.1f deg off the surface"
          % (height, len(res.triangles), math.degrees(math.acos(min(1.0, cos.min())))))
    assert cos.min() > math.cos(math.radians(45))


def test_narrow_faces_get_no_sliver_triangles():
    """A plate 0.4 thick at size 5 (its side faces 12 times narrower than
    the size, like CrankArm's chamfer rings): no angle below 20 degrees
    anywhere (oracle: the angles recomputed here from the world points).
    Without proximity sizes the side faces get right triangles of
    atan(0.4 / 5) = 4.6 degrees."""
    plate = Part.makeBox(60, 30, 0.4)
    res = sizingwb.mesh(sizingwb.SizingField(plate, global_size=5.0).build())
    p = res.points[res.triangles]
    worst = 180.0
    for k in range(3):
        a, b = p[:, (k + 1) % 3] - p[:, k], p[:, (k + 2) % 3] - p[:, k]
        cos = np.einsum("ij,ij->i", a, b) / np.linalg.norm(a, axis=1) / np.linalg.norm(b, axis=1)
        worst = min(worst, float(np.degrees(np.arccos(np.clip(cos, -1, 1))).min()))
    print("plate 0.4 thick: %d triangles, smallest angle %.1f" % (len(p), worst))
    assert q.is_watertight(res.triangles)
    assert worst > 20.0


def test_a_sliver_slit_below_min_size_still_meshes():
    """A plate with a curved slit 0.001 wide (two concentric arcs, radius
    3.75, one of them split at 60 degrees so the two sides get different
    nodes), size 3, min size 0.1, as piattello's Face13: the proximity rule
    leaves the sliver alone, but the arcs' chords must not sag across the
    gap, or they cross in uv and no triangulation exists (the face was
    skipped on every route).  Checked: meshed, every chord of the slit's
    arcs sags less than the gap (oracle: r (1 - cos(theta / 2)) of the
    node angles)."""
    V = FreeCAD.Vector
    r, w = 3.75, 0.001
    arcs = [Part.makeCircle(r, V(), V(0, 0, 1), 0, 180),
            Part.makeCircle(r + w, V(), V(0, 0, 1), 0, 60),
            Part.makeCircle(r + w, V(), V(0, 0, 1), 60, 180)]
    slit = Part.Wire(Part.__sortEdges__(arcs + [Part.makeLine(V(r, 0, 0), V(r + w, 0, 0)),
                                                Part.makeLine(V(-r, 0, 0), V(-r - w, 0, 0))]))
    outer = Part.makePolygon([V(-8, -8, 0), V(8, -8, 0), V(8, 8, 0), V(-8, 8, 0), V(-8, -8, 0)])
    face = Part.Face([outer, slit])
    field = sizingwb.SizingField(face, global_size=3.0, min_size=0.1).build()
    res = sizingwb.mesh(field)
    assert field.failed == [] and res.stats["skipped"] == []
    em = field.edge_mesh
    circles = [e for e in face.Edges if type(e.Curve).__name__ == "Circle"]
    assert len(circles) == 3
    for arc in circles:
        p = em.points[em.edge_id(arc)]
        theta = np.diff(np.unwrap(np.arctan2(p[:, 1], p[:, 0])))
        sag = arc.Curve.Radius * (1 - np.cos(np.abs(theta) / 2))
        assert sag.max() < w, (arc.Curve.Radius, sag.max())


def test_roundtrip_to_freecad_mesh_and_stl(tmp_path):
    shape = shapes.filleted_box()
    result = sizingwb.mesh(sizingwb.SizingField(shape, global_size=1.5, max_spanning_angle=25))
    m = result.to_mesh()
    assert m.CountFacets == len(result.triangles)
    assert m.CountPoints == len(result.points)
    assert m.isSolid()
    assert m.Volume == pytest.approx(shape.Volume, rel=0.02)
    for ext in ("stl", "obj", "ply"):
        path = str(tmp_path / ("box." + ext))
        result.write(path)
        back = Mesh.Mesh(path)
        assert back.CountFacets == len(result.triangles), ext
        assert back.Volume == pytest.approx(m.Volume, rel=1e-5), ext
    with pytest.raises(ValueError, match="unsupported"):
        result.write(str(tmp_path / "box.vtk"))


def test_boundary_layer_on_the_paper_1_200_model():
    from sizingwb.figures import FIG5_GLOBAL, FIG5_RATIO, figure5_model
    face, layer_edges = figure5_model()
    alpha = FIG5_GLOBAL / FIG5_RATIO
    field = sizingwb.SizingField(face, global_size=FIG5_GLOBAL)
    spec = field.add_boundary_layer(layer_edges, first_size=alpha, layers=5, growth=2.0)
    result = sizingwb.mesh(field.build())
    _, beta, _ = spec.resolve(FIG5_GLOBAL)
    check_faces_valid(result)
    rep = result.quality()
    assert rep["frac_min_angle_ok"] >= MIN_ANGLE_OK
    assert rep["gamma"]["mean"] >= MEAN_GAMMA, rep["gamma"]
    assert rep["frac_size_ok"] >= SIZE_OK, rep["frac_size_ok"]
    # no sliver where the layer's rows meet coarser ones
    assert rep["min_angle"]["min"] >= 20.0, rep["min_angle"]
    # edges whose midpoint lies within beta of a layer edge (world distance)
    e = q.unique_edges(result.triangles)
    mid = 0.5 * (result.points[e[:, 0]] + result.points[e[:, 1]])
    samples = np.vstack([np.array([tuple(p) for p in edge.discretize(Distance=alpha / 4)])
                         for edge in layer_edges])
    near = np.zeros(len(mid), dtype=bool)
    for k in range(0, len(mid), 4096):
        d = np.min(np.linalg.norm(mid[k:k + 4096, None, :] - samples[None, :, :], axis=2), axis=1)
        near[k:k + 4096] = d < beta
    lengths = np.linalg.norm(result.points[e[:, 0]] - result.points[e[:, 1]], axis=1)
    med = float(np.median(lengths[near]))
    print("1:200 model: %d triangles, %d edges within beta, median %.5f vs alpha %.5f"
          % (len(result.triangles), near.sum(), med, alpha))
    assert abs(med / alpha - 1.0) <= 0.25


def _rotated_loops(fs, k):
    """A copy of FaceSizing ``fs`` whose boundary loops start k nodes later
    (the same nodes and segments; the triangulator's vertex order changes)."""
    import copy
    import types
    out = copy.copy(fs)
    out.boundary = types.SimpleNamespace(loops=[types.SimpleNamespace(
        uv=np.roll(lp.uv, -k, axis=0), pole=np.roll(lp.pole, -k), seam=np.roll(lp.seam, -k))
        for lp in fs.boundary.loops])
    return out


def test_a_sphere_meshes_without_flipped_triangles_on_the_main_route():
    """Next to a pole the optimiser's edge swaps judged triangles in uv and
    by their world shape: a triangle at a pole node could turn its normal
    into the solid while both looked fine, and the mesher then ran its
    fallback routes (three triangulations of the face instead of one).  At
    the settings of the shared two-sphere model, started from every third
    node of its loop (15 of the 58 starts left one such triangle), the main
    route has none: the world normals are checked here against the
    surface's."""
    from sizingwb import mesher
    h = 0.13369787868978375  # bug24283_spheres.stp at h = diagonal / 40
    shape = Part.makeSphere(1.0, FreeCAD.Vector(0, 0, 0), FreeCAD.Vector(0, 0, -1))
    field = sizingwb.SizingField(shape, global_size=h, min_size=h / 100,
                                 max_spanning_angle=20).build(workers=1)
    fs = field.faces[0]
    n = len(fs.boundary.loops[0].uv)
    flipped = {}
    for k in range(0, n, 3):
        rot = _rotated_loops(fs, k)
        res = mesher._mesh_face(rot, **mesher.MESH_OPTIONS)
        tri = res.triangles
        p = fs.domain.xyz(res.uv)[tri]
        normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        centroid = p.mean(axis=1)  # the sphere's centre is the origin
        sides = np.sort(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2), axis=1)
        pole = sides[:, 0] < 1e-9  # the pole segments' own (zero-area) triangles
        bad = int(np.count_nonzero((np.einsum("ij,ij->i", normal, centroid) <= 0) & ~pole))
        assert bad == mesher._flipped(rot, res), k
        if bad:
            flipped[k] = bad
    assert not flipped, "loop start -> flipped triangles: %s" % flipped


def test_the_shared_spheres_mesh_on_the_main_route(shared_models_dir):
    """The two spheres of bug24283_spheres.stp at the bench settings: no
    face needs a fallback route of the mesher."""
    from sizingwb import cli
    path = os.path.join(shared_models_dir, "bug24283_spheres.stp")
    if not os.path.exists(path):
        pytest.skip("bug24283_spheres.stp is not in %s" % shared_models_dir)
    shape = cli.load_shape(path)
    h = shape.BoundBox.DiagonalLength / 40
    field = sizingwb.SizingField(shape, global_size=h, min_size=h / 100,
                                 max_spanning_angle=20).build(workers=1)
    res = sizingwb.mesh(field, workers=1)
    assert len(res.stats["faces"]) == 2
    assert res.stats["fallbacks"] == []
    check_faces_valid(res)


@pytest.mark.parametrize("r, phi", [(10.0, 15.0), (10.0, 30.0), (10.0, 10.0), (3.0, 15.0)])
def test_sphere_chordal_deviation_under_spanning_angle_bound(r, phi):
    shape = Part.makeSphere(r)
    result = sizingwb.mesh(sizingwb.SizingField(shape, global_size=100.0,
                                                max_spanning_angle=phi))
    p = result.points[result.triangles]
    centroid = p.mean(axis=1)
    deviation = r - np.linalg.norm(centroid, axis=1)      # exact sphere, centre 0
    bound = r * (1 - math.cos(math.radians(phi) / 2)) * 1.5
    print("sphere phi=%g: max chordal deviation %.4f, bound %.4f" % (phi, deviation.max(), bound))
    assert deviation.max() < bound
    rep = result.quality()
    assert rep["chordal"]["max"] == pytest.approx(deviation.max(), rel=1e-3)


def _realized_spanning_angles(points, triangles, normal):
    """(m,) degrees: per triangle the largest angle between the exact surface
    normals ``normal(points) -> (n, 3)`` at two of its nodes (the quantity
    eqs. 8-9 bound by phi)."""
    n = normal(points)
    n = n / np.linalg.norm(n, axis=1)[:, None]
    t = n[triangles]
    worst = np.zeros(len(triangles))
    for a, b in ((0, 1), (1, 2), (2, 0)):
        c = np.clip(np.einsum("ij,ij->i", t[:, a], t[:, b]), -1.0, 1.0)
        worst = np.maximum(worst, np.degrees(np.arccos(c)))
    return worst


def _torus_normal(big_r):
    def normal(p):
        xy = p[:, :2] / np.linalg.norm(p[:, :2], axis=1)[:, None]
        return p - big_r * np.column_stack([xy, np.zeros(len(p))])
    return normal


@pytest.mark.parametrize("name, shape, normal, p99_max, p50_min", [
    # |k2| / |k1| from 0 to 0.43: the anisotropic fraction (0.8 to 0.85 of
    # d_phi) lifts the median above 0.75 phi (0.746 at 0.8 everywhere)
    ("torus", lambda: Part.makeTorus(10.0, 3.0), _torus_normal(10.0), 1.0, 0.75),
    # umbilic: every edge spans |S t| L = L / r, so the triangulator's longest
    # edges (1.33 x the size at p99) show: 0.8 d_phi alone left p99 at
    # 1.09 phi; the final pass splits the interior edges above phi
    ("sphere", lambda: Part.makeSphere(10.0), lambda p: p, 1.0, 0.8),
])
def test_realized_spanning_angle(name, shape, normal, p99_max, p50_min):
    """Realized spanning angle per triangle against phi, from the exact
    normals (independent of the sizing's own curvature estimate)."""
    phi = 20.0
    result = sizingwb.mesh(sizingwb.SizingField(shape(), global_size=10.0, min_size=0.1,
                                                max_spanning_angle=phi))
    ang = _realized_spanning_angles(result.points, result.triangles, normal)
    p50, p99 = np.percentile(ang, [50, 99])
    print("%s: %d triangles, spanning angle p50 %.2f p99 %.2f max %.2f (phi %g)"
          % (name, len(ang), p50, p99, ang.max(), phi))
    assert p99 <= p99_max * phi
    assert p50 >= p50_min * phi


def test_absurd_size_is_refused_with_the_count():
    """A size absurd for the part is refused before any work, with the
    triangle count it would give (the box's 60 000 mm2 over the equilateral
    triangle of that size, computed here), and leaves the field unbuilt."""
    import re
    shape = Part.makeBox(100, 100, 100)
    for h in (1e-9, 1e-3, 0.01):
        field = sizingwb.SizingField(shape, global_size=h)
        with pytest.raises(ValueError, match=r"at least [0-9.e+]+ triangles") as err:
            field.build()
        count = float(re.search(r"at least ([0-9.e+]+) triangles", str(err.value)).group(1))
        expected = 6 * 100 * 100 / (math.sqrt(3) / 4 * h * h)
        assert 0.5 * expected < count < 2 * expected, (h, count, expected)
        assert field.faces == [] and field.edge_mesh is None
    # after the build, the estimate from the sizing function itself
    field = sizingwb.SizingField(shape, global_size=5.0).build()
    with pytest.raises(ValueError, match=r"about [0-9.e+]+ triangles"):
        sizingwb.mesh(field, max_triangles=1000)


def test_a_field_of_broken_faces_is_refused_by_name():
    broken = Part.Face(Part.Plane(FreeCAD.Vector(0, 0, 50), FreeCAD.Vector(0, 0, 1)),
                       Part.Wire(Part.makeCircle(3, FreeCAD.Vector(0, 0, 0),
                                                 FreeCAD.Vector(1, 0, 0))))
    field = sizingwb.SizingField(broken, global_size=1.0).build()
    assert [name for name, _ in field.failed] == ["Face"]
    # the face named once (SizingField.failures_message), with the reason
    with pytest.raises(ValueError, match="^no face can be meshed: face Face: .*loop"):
        sizingwb.mesh(field)


def test_progress_and_cancel():
    from sizingwb.api import BuildCancelled
    shape = Part.makeBox(5, 5, 5)
    seen = []
    field = sizingwb.SizingField(shape, global_size=1.0)
    field.build(progress=lambda i, n, name: seen.append((i, n)))
    assert seen == [(i, 6) for i in range(1, 7)]
    calls = []
    with pytest.raises(BuildCancelled):
        sizingwb.mesh(field, cancel=lambda: len(calls) > 2 or calls.append(1))
    with pytest.raises(BuildCancelled):
        sizingwb.SizingField(shape, global_size=1.0).build(cancel=lambda: True)


def _plate_field():
    from FreeCAD import Vector as V
    face = Part.makePlane(40.0, 20.0).cut(
        Part.Face(Part.Wire(Part.makeCircle(4.0, V(14.0, 10.0, 0.0))))).Faces[0]
    hole = [e for e in face.Edges if type(e.Curve).__name__ == "Circle"]
    field = sizingwb.SizingField(face, global_size=1.0)
    field.add_boundary_layer(hole, first_size=0.25, thickness=0.25, transition=8.0)
    return field.build()


def test_size_cache_option_reaches_mesh_and_off_is_exact(monkeypatch):
    """sizingwb.mesh answers interior size queries from the size cache by
    default (few exact queries, conformance kept against the exact sizing
    function); size_cache=False is bit-identical to a mesher that never
    offers the gradient, i.e. to exact queries throughout."""
    from sizingwb import mesher
    from sizingwb.core.background import BackgroundMesh

    counts = {"size_at": 0, "grad": 0}
    size_at, grad = BackgroundMesh.size_at, BackgroundMesh.size_and_gradient

    def counting_size_at(self, u, v, method=None):
        counts["size_at"] += 1
        return size_at(self, u, v, method)

    def counting_grad(self, u, v):
        counts["grad"] += 1
        return grad(self, u, v)

    monkeypatch.setattr(BackgroundMesh, "size_at", counting_size_at)
    monkeypatch.setattr(BackgroundMesh, "size_and_gradient", counting_grad)
    cached = sizingwb.mesh(_plate_field())
    n_cached = dict(counts)
    counts.update(size_at=0, grad=0)
    exact = sizingwb.mesh(_plate_field(), size_cache=False)
    n_exact = dict(counts)
    assert n_exact["grad"] == 0 and n_cached["grad"] > 0
    assert n_cached["size_at"] + n_cached["grad"] < 0.3 * n_exact["size_at"]
    f_cached = cached.quality()["frac_size_ok"]
    f_exact = exact.quality()["frac_size_ok"]
    assert f_cached >= f_exact - 0.002, (f_cached, f_exact)

    real_domain = mesher.Domain

    def no_gradient(*args, size_grad=None, size_sites=None, **kw):
        return real_domain(*args, **kw)

    monkeypatch.setattr(mesher, "Domain", no_gradient)
    plain = sizingwb.mesh(_plate_field())
    np.testing.assert_array_equal(plain.points, exact.points)
    np.testing.assert_array_equal(plain.triangles, exact.triangles)


def test_bundled_sample_has_the_mix_and_meets_the_bars():
    """The sample the CLI meshes by default has planes, the four fillets
    (cylinders of radius 6), the hole (radius 8) and a BSpline face, and
    its mesh meets the issue's bars."""
    from sizingwb.cad.sample import sample_part
    shape = sample_part()
    kinds = [type(f.Surface).__name__ for f in shape.Faces]
    radii = sorted(round(f.Surface.Radius, 6) for f, k in zip(shape.Faces, kinds)
                   if k == "Cylinder")
    assert "Plane" in kinds and "BSplineSurface" in kinds, kinds
    assert radii == [6.0] * 4 + [8.0], radii
    field = sizingwb.SizingField(shape, global_size=3.0, max_spanning_angle=15).build()
    assert not field.failed
    result = sizingwb.mesh(field)
    check_faces_valid(result)
    check_quality(result, "sample part")
    check_closed(result, shape, "sample part")


def test_triangle_estimate():
    """estimate_triangles integrates 1 / (equilateral area of d) over the
    faces with the background mesh's linear interpolant: on a box at one
    size it is the area over the equilateral triangle's (exact oracle); on
    a graded field (curvature sizes on the sample part) it is within 5 % of
    the same integral of the natural-neighbor sizing function."""
    from sizingwb import mesher
    from sizingwb.cad.sample import sample_part
    box = Part.makeBox(40, 30, 20)
    field = sizingwb.SizingField(box, global_size=2.0).build(workers=1)
    exact = box.Area / (math.sqrt(3.0) / 4.0 * 4.0)
    assert mesher.estimate_triangles(field) == pytest.approx(exact, rel=1e-6)
    field = sizingwb.SizingField(sample_part(), global_size=5.0,
                                 max_spanning_angle=20.0).build(workers=1)
    rng = np.random.default_rng(0)
    natural = 0.0
    for fs in field.faces:
        d = fs.sizes_at(fs.domain.sample_interior(400, rng))
        natural += fs.face.Area * float(np.mean(1.0 / (math.sqrt(3.0) / 4.0 * d * d)))
    est, per = mesher.estimate_triangles(field, per_face=True)
    assert est == pytest.approx(natural, rel=0.05)
    assert est == pytest.approx(sum(n for _, n in per))
    assert [name for name, _ in per] == [fs.name for fs in field.faces]



def test_the_build_keeps_each_face_estimate_for_the_mesher(monkeypatch):
    """The field build computes each face's triangle estimate in that
    face's job: the kept counts are what face_estimate gives afresh (its
    own oracle: the same per-face sample), the same for 1 and 2 workers;
    mesh() then samples no face in this process; a face whose background
    mesh changed after the build is estimated again."""
    from sizingwb import mesher
    from sizingwb.cad.sample import sample_part
    shape = sample_part()
    kept = {}
    for workers in (1, 2):
        field = sizingwb.SizingField(shape, global_size=5.0,
                                     max_spanning_angle=20.0).build(workers=workers)
        kept[workers] = [mesher.stored_estimate(fs, fi) for fi, fs in enumerate(field.faces)]
        assert all(n is not None and n > 0 for n in kept[workers]), kept[workers]
    assert kept[1] == kept[2]
    fresh = [mesher.face_estimate(fs, fi) for fi, fs in enumerate(field.faces)]
    assert kept[2] == pytest.approx(fresh, rel=1e-12)

    calls = []
    real = mesher.face_estimate
    monkeypatch.setattr(mesher, "face_estimate",
                        lambda *a, **k: calls.append(a[1]) or real(*a, **k))
    result = sizingwb.mesh(field, workers=1)
    assert calls == [] and len(result.triangles)
    fs = field.faces[0]
    u0, u1, v0, v1 = fs.background.bounds
    fs.background.add_vertex(0.5 * (u0 + u1), 0.5 * (v0 + v1), 0.01, source="test")
    assert mesher.stored_estimate(fs, 0) is None
    est = mesher._face_estimates(field)
    assert calls == [0]
    assert est[0] == pytest.approx(real(fs, 0), rel=1e-12)


def test_the_optimiser_takes_single_normals_from_the_scalar_path(monkeypatch):
    """The mesher gives the triangulator a scalar normal_at beside the
    batched normal: both give the same unit normal along Su x Sv (to
    1e-12) on every face of the sample part, reversed faces included, at
    interior points and in the bounds' margin past the surface's range;
    and the optimiser's trial positions never call the batched normal
    with a single row (numpy's per-call overhead made that a third of
    CrankArm's optimisation time)."""
    from sizingwb import mesher
    from sizingwb.cad.sample import sample_part
    field = sizingwb.SizingField(sample_part(), global_size=3.0,
                                 max_spanning_angle=15).build(workers=1)
    assert any(fs.domain.reversed for fs in field.faces)
    assert any(not fs.domain.reversed for fs in field.faces)
    real = mesher.Domain
    domains, rows = [], []

    def capture(*args, **kw):
        batch = kw["normal"]

        def counted(uv):
            rows.append(len(uv))
            return batch(uv)
        kw["normal"] = counted
        d = real(*args, **kw)
        domains.append((d, batch))
        return d

    monkeypatch.setattr(mesher, "Domain", capture)
    rng = np.random.default_rng(3)
    for fs in field.faces:
        mesher._mesh_face(fs, **mesher.MESH_OPTIONS)
        d, batch = domains[-1]
        u0, u1, v0, v1 = fs.domain.bounds
        uv = np.vstack([fs.domain.sample_interior(40, rng),
                        [[u0, v0], [u1, v1], [u0, v1], [u1, v0]]])
        want = batch(uv)
        got = np.array([d.normal_at(u, v) for u, v in uv])
        np.testing.assert_allclose(got, want, atol=1e-12, err_msg=fs.name)
    assert rows and 1 not in rows, sorted(set(rows))

# max_exact: the cone's bug sent 80 %; with the graded spread's per-vertex
# sources (and the front reusing sizes, fewer queries) the cone sent 33 %
# and CrankArm 81 % (many sizing vertices inside leaves: exact there); since
# leaves long in uv across a side short in world are split, 40 % and 82 %;
# with the background meshes in the world-scaled plane (one scale a face:
# a cone's radius varies along it) 47 % and 79 %; counting the faces that
# build a cache only (small faces mesh without one) 45 % and 65 %
@pytest.mark.parametrize("model, max_exact", [("OCC8842_cone_CATIA.igs", 0.45),
                                              ("CrankArm.brep", 0.9)])
def test_size_cache_on_shared_models(shared_models_dir, monkeypatch, model, max_exact):
    """The triangulator's size cache while every face of a shared model is
    meshed (bench settings): at most 0.1 % of the answers it gives from a
    leaf are off the exact sizing function by more than its tolerance, and
    none by more than 3 x (CrankArm's had errors up to 10 %, 307 answers
    above the tolerance, when sites a side away went unchecked inside the
    leaves; with the proximity sizes' steeper fields, 8 of 24 955 answers
    are above it, the worst at 2.6 x),
    and it sends at most ``max_exact`` of the queries, counting its own
    corner and centre evaluations, to the exact function (the cone's
    surfaces of revolution sent 80 % when every site within half a side
    had to fit a corner's Taylor model).  Each cache measures what is near
    a site in the plane of its face's background mesh (``site_scale`` is
    the background mesh's ``scale``)."""
    from sizingwb import cli, mesher
    import sizingwb.core.triangulate as tri
    from sizingwb.core.triangulate.sizecache import SizeCache
    path = os.path.join(shared_models_dir, model)
    if not os.path.exists(path):
        pytest.skip("%s is not in %s" % (model, shared_models_dir))
    answers, caches, scales, meshing = [], [], [], [None]

    class Recording(SizeCache):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            caches.append(self)
            scales.append((self._ss, meshing[0].background.scale))

        def __call__(self, u, v):
            before = self.n_fallback
            h = super().__call__(u, v)
            if self.n_fallback == before:
                answers.append((self, u, v, h))
            return h

    monkeypatch.setattr(tri, "SizeCache", Recording)
    shape = cli.load_shape(path)
    h = shape.BoundBox.DiagonalLength / 40
    field = sizingwb.SizingField(shape, global_size=h, min_size=h / 100,
                                 max_spanning_angle=20).build(workers=1)
    queries = 0
    for fs in field.faces:
        meshing[0] = fs
        before = len(caches)
        res = mesher._mesh_face(fs, **mesher.MESH_OPTIONS)
        if len(caches) > before:    # faces without a cache (small ones) do not count
            queries += res.stats["size_calls"]
    assert caches and answers
    assert all(got == want for got, want in scales), scales
    assert any(abs(math.log(su / sv)) > 1.0 for (su, sv), _ in scales)
    err = np.array([abs(math.log(hc / c.size(u, v))) for c, u, v, hc in answers])
    tol = math.log1p(caches[0].tol)
    exact = sum(c.n_grad + c.n_fallback + getattr(c, "n_center", 0) for c in caches)
    print("%s: %d queries, %d exact evaluations, cached error max %.3g, p99 %.3g"
          % (model, queries, exact, err.max(), np.percentile(err, 99)))
    assert err.max() <= 3.0 * tol
    assert np.count_nonzero(err > tol) <= 1e-3 * len(err)
    assert exact <= max_exact * queries


def _cone_target(h, min_size, phi, radius=3.0, height=5.0):
    """Target size (world) at points of makeCone(radius, 0, height) from
    its exact principal radius rho / cos(alpha) (rho the distance to the
    axis, alpha the half angle): CYLINDER_FRACTION x d_phi (eq. 8; a cone
    bends in one direction), within [min_size, h]."""
    from sizingwb.core.sources.curvature import CYLINDER_FRACTION
    cos_a = height / math.hypot(radius, height)
    s2 = 2.0 * math.sin(math.radians(phi) / 2.0)

    def target(p):
        rho = np.hypot(p[:, 0], p[:, 1])
        return np.clip(CYLINDER_FRACTION * s2 * rho / cos_a, min_size, h)
    return target


def _cylinder_target(h, phi, radius=3.0):
    from sizingwb.core.sources.curvature import CYLINDER_FRACTION
    d = CYLINDER_FRACTION * 2.0 * radius * math.sin(math.radians(phi) / 2.0)
    return lambda p: np.full(len(p), min(h, d))


@pytest.mark.parametrize("name, face, h, target, band", [
    ("plate", lambda: Part.makePlane(20.0, 10.0), 1.0, lambda p: np.full(len(p), 1.0),
     (0.9, 1.1)),
    ("cylinder", lambda: Part.makeCylinder(3.0, 10.0).Faces[0], 10.0,
     _cylinder_target(10.0, 20.0), (0.9, 1.1)),
    # the quadtree leaf takes the smallest radius over its cell, on a cone
    # the apex side's: realized edges run about 0.8 of the exact target
    ("cone", lambda: Part.makeCone(3.0, 0.0, 5.0).Faces[0], 10.0,
     _cone_target(10.0, 0.05, 20.0), (0.7, 1.1)),
])
def test_realized_edge_length_follows_the_target(name, face, h, target, band):
    """Mean world edge length over the exact target at its midpoint (an
    independent oracle: the analytic curvature of the surface), within a
    band: neither over-refined (a cone's generatrix once took the apex's
    size along its whole length: 0.38) nor too coarse."""
    res = sizingwb.mesh(sizingwb.SizingField(face(), global_size=h, min_size=0.05,
                                             max_spanning_angle=20.0))
    t = res.triangles
    e = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1),
                  axis=0)
    a, b = res.points[e[:, 0]], res.points[e[:, 1]]
    ratio = np.linalg.norm(a - b, axis=1) / target(0.5 * (a + b))
    print("%s: %d triangles, edge / target mean %.3f median %.3f"
          % (name, len(t), ratio.mean(), np.median(ratio)))
    assert band[0] <= ratio.mean() <= band[1]


def test_faces_estimated_below_cache_min_triangles_mesh_with_exact_sizes(monkeypatch):
    """A face whose kept estimate is below CACHE_MIN_TRIANGLES meshes
    without the size cache (no SizeCache is made for it), a larger one with
    it, and ``size_cache=`` given by the caller wins either way."""
    from sizingwb import mesher
    import sizingwb.core.triangulate as tri
    made = []
    real = tri.SizeCache

    class Counting(real):
        def __init__(self, *a, **k):
            made.append(1)
            super().__init__(*a, **k)

    monkeypatch.setattr(tri, "SizeCache", Counting)
    box = Part.makeBox(10, 10, 10)
    for size, small in ((4.0, True), (0.5, False)):
        field = sizingwb.SizingField(box, global_size=size).build(workers=1)
        for fi, fs in enumerate(field.faces):
            est = mesher.stored_estimate(fs, fi)
            assert est is not None and (est < mesher.CACHE_MIN_TRIANGLES) == small
            del made[:]
            mesher._mesh_face(fs, **mesher.MESH_OPTIONS)
            assert len(made) == (0 if small else 1), (size, fs.name, est)
            del made[:]
            mesher._mesh_face(fs, size_cache=small, **mesher.MESH_OPTIONS)
            assert len(made) == (1 if small else 0)
