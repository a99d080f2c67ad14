"""FaceDomain: loops, seams, poles, orientation and surface evaluation.

Oracles are OCC itself (face.valueAt / derivative1At / normalAt,
isPartOfDomain, face.Area, shape.isInside) and finite differences."""

import math

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD", reason="FreeCAD is not importable")
Part = pytest.importorskip("Part", reason="FreeCAD's Part module is not importable")

from sizingwb.cad.face import FaceDomain, FaceDomainError, signed_area  # noqa: E402


ANALYTIC = {"Plane": "plane", "Cylinder": "cylinder", "Cone": "cone",
            "Sphere": "sphere", "Toroid": "torus"}


def all_faces(sample_shapes, names=None):
    for name, shape in sample_shapes.items():
        if names is not None and name not in names:
            continue
        for i, f in enumerate(shape.Faces):
            yield "%s.Face%d" % (name, i + 1), shape, f


def occ_d1(face, uv):
    p, a, b = [], [], []
    for u, v in uv:
        p.append(tuple(face.valueAt(u, v)))
        da, db = face.derivative1At(u, v)
        a.append(tuple(da))
        b.append(tuple(db))
    return np.array(p), np.array(a), np.array(b)


def test_plate_loops_outer_ccw_holes_cw(sample_shapes):
    plate = sample_shapes["plate"]
    holes_seen = 0
    for i, f in enumerate(plate.Faces):
        d = FaceDomain(f, "plate.Face%d" % (i + 1))
        assert len(d.loops) == len(f.Wires)
        assert d.loops[0].outer and d.loops[0].area > 0
        for lp in d.loops[1:]:
            assert not lp.outer and lp.area < 0
            holes_seen += 1
        for lp in d.loops:
            assert lp.max_gap < 1e-9
    assert holes_seen == 4  # two holes on the top face, two on the bottom


def test_loops_close_in_uv_and_in_space(sample_shapes):
    for name, shape, f in all_faces(sample_shapes):
        d = FaceDomain(f, name)
        for lp in d.loops:
            les = lp.edges
            for a, b in zip(les, les[1:] + les[:1]):
                ua, ub = a.uv_end(), b.uv_start()
                assert np.hypot(*(ua - ub)) < 1e-9, name
                pa, pb = d.xyz(np.array([ua, ub]))
                assert np.linalg.norm(pa - pb) < 1e-9 * d.scale, name


def test_planar_loop_area_matches_face_area(sample_shapes):
    # Shoelace in uv times the constant sqrt(det M) of a plane = world area.
    for name, shape, f in all_faces(sample_shapes, ("plate", "box", "cylinder", "cone")):
        d = FaceDomain(f, name)
        if d.evaluator_kind != "plane":
            continue
        E, F, G = d.metric(d.loops[0].uv[:1])[0]
        area = sum(lp.area for lp in d.loops) * math.sqrt(E * G - F * F)
        assert area == pytest.approx(f.Area, rel=0.02), name


def test_metric_area_matches_face_area(sample_shapes):
    for name, shape, f in all_faces(sample_shapes):
        d = FaceDomain(f, name)
        assert d.metric_area() == pytest.approx(f.Area, rel=0.03), name


def test_cylinder_seam_has_two_pcurves(sample_shapes):
    f = sample_shapes["cylinder"].Faces[0]
    d = FaceDomain(f, "cylinder.Face1")
    seams = [le for le in d.loops[0].edges if le.seam]
    assert len(seams) == 2
    assert seams[0].edge.isSame(seams[1].edge)
    t = np.linspace(min(seams[0].t_start, seams[0].t_end),
                    max(seams[0].t_start, seams[0].t_end), 7)
    ua, ub = seams[0].uv(t), seams[1].uv(t)
    # Same edge, two sides of the domain: u differs by the period, same world points.
    assert np.allclose(np.abs(ua[:, 0] - ub[:, 0]), 2 * math.pi)
    assert np.allclose(d.xyz(ua), d.xyz(ub), atol=1e-12)
    # The two occurrences run in opposite directions.
    assert (seams[0].t_end - seams[0].t_start) * (seams[1].t_end - seams[1].t_start) < 0


def test_sphere_poles_and_seam(sample_shapes):
    f = sample_shapes["sphere"].Faces[0]
    d = FaceDomain(f, "sphere.Face1")
    lp = d.loops[0]
    assert lp.area > 0 and lp.area == pytest.approx(2 * math.pi * math.pi, rel=1e-9)
    assert sum(le.seam for le in lp.edges) == 2
    assert len(d.poles) == 2
    for le, point in d.poles:
        t = np.linspace(le.t_start, le.t_end, 9)
        uv = le.uv(t)
        assert np.ptp(uv[:, 0]) > 6.0  # a segment along u in uv ...
        assert np.ptp(uv[:, 1]) < 1e-12  # ... at fixed v
        assert np.allclose(d.xyz(uv), point, atol=1e-9)  # that is one world point
    assert lp.pole.sum() > 0
    assert all(lp.edges[k].degenerated for k in lp.segment_edge[lp.pole])


def test_cone_apex_is_a_pole(sample_shapes):
    d = FaceDomain(sample_shapes["cone"].Faces[0], "cone.Face1")
    assert len(d.poles) == 1
    le, point = d.poles[0]
    assert np.allclose(point, [0, 0, 5], atol=1e-9)
    assert np.allclose(d.xyz(le.uv(np.linspace(le.t_start, le.t_end, 5))), point, atol=1e-9)


def test_normals_point_out_of_solids(sample_shapes):
    rng = np.random.default_rng(1)
    for name, shape, f in all_faces(sample_shapes):
        d = FaceDomain(f, name)
        uv = d.sample_interior(5, rng)
        p, n = d.xyz(uv), d.normal(uv)
        eps = 1e-3 * min(d.scale, shape.BoundBox.DiagonalLength)
        for pi, ni in zip(p, n):
            out = FreeCAD.Vector(*(pi + eps * ni))
            inn = FreeCAD.Vector(*(pi - eps * ni))
            assert not shape.isInside(out, 1e-9, True), name
            assert shape.isInside(inn, 1e-9, True), name


def test_normal_matches_cross_product_and_occ(sample_shapes):
    rng = np.random.default_rng(2)
    for name, shape, f in all_faces(sample_shapes):
        d = FaceDomain(f, name)
        uv = d.sample_interior(6, rng)
        n = d.normal(uv)
        _, xu, xv = occ_d1(f, uv)
        c = np.cross(xu, xv)
        c /= np.linalg.norm(c, axis=1)[:, None]
        if f.Orientation == "Reversed":
            c = -c
        assert np.allclose(n, c, atol=1e-9), name
        ref = np.array([tuple(f.normalAt(u, v)) for u, v in uv])
        assert np.allclose(n, ref, atol=1e-9), name


def test_metric_matches_finite_differences(sample_shapes):
    from sizingwb.cad import shapes
    extra = {"patch": shapes.bspline_patch()}
    rng = np.random.default_rng(3)
    for name, shape, f in list(all_faces(sample_shapes)) + list(all_faces(extra)):
        d = FaceDomain(f, name)
        uv = d.sample_interior(5, rng)
        u0, u1, v0, v1 = d.bounds
        hu, hv = 1e-6 * (u1 - u0), 1e-6 * (v1 - v0)
        xu = (d.xyz(uv + [hu, 0]) - d.xyz(uv - [hu, 0])) / (2 * hu)
        xv = (d.xyz(uv + [0, hv]) - d.xyz(uv - [0, hv])) / (2 * hv)
        fd = np.column_stack([(xu * xu).sum(1), (xu * xv).sum(1), (xv * xv).sum(1)])
        m = d.metric(uv)
        scale = np.maximum(m[:, [0]], m[:, [2]])
        assert np.allclose(m / scale, fd / scale, atol=1e-5), name
        assert (m[:, 0] * m[:, 2] - m[:, 1] ** 2 > 0).all(), name


def test_analytic_closed_forms_agree_with_occ(sample_shapes):
    rng = np.random.default_rng(4)
    kinds = set()
    for name, shape, f in all_faces(sample_shapes):
        d = FaceDomain(f, name)
        expected = ANALYTIC.get(type(f.Surface).__name__)
        assert d.evaluator_kind == expected, name
        kinds.add(d.evaluator_kind)
        u0, u1, v0, v1 = f.ParameterRange
        uv = np.column_stack([u0 + (u1 - u0) * rng.random(20), v0 + (v1 - v0) * rng.random(20)])
        p, a, b = d.d1(uv)
        q, qa, qb = occ_d1(f, uv)
        assert np.allclose(p, q, atol=1e-10 * d.scale), name
        assert np.allclose(a, qa, atol=1e-10 * d.scale), name
        assert np.allclose(b, qb, atol=1e-10 * d.scale), name
    assert kinds == {"plane", "cylinder", "cone", "sphere", "torus"}


def test_scalar_versions_match_occ(sample_shapes):
    from sizingwb.cad import shapes
    extra = {"patch": shapes.bspline_patch()}
    rng = np.random.default_rng(8)
    for name, shape, f in list(all_faces(sample_shapes)) + list(all_faces(extra)):
        d = FaceDomain(f, name)
        for u, v in d.sample_interior(3, rng):
            p, a, b = d.d1_at(u, v)
            (q,), (qa,), (qb,) = occ_d1(f, [(u, v)])
            assert np.allclose(p, q, atol=1e-10 * d.scale), name
            assert np.allclose(a, qa, atol=1e-10 * d.scale) and np.allclose(b, qb, atol=1e-10 * d.scale), name
            assert np.allclose(d.xyz_at(u, v), q, atol=1e-10 * d.scale), name
            assert np.allclose(d.normal_at(u, v), tuple(f.normalAt(u, v)), atol=1e-9), name
            E, F, G = d.metric_at(u, v)
            assert np.allclose([E, F, G], [qa @ qa, qa @ qb, qb @ qb], rtol=1e-9, atol=1e-12), name


def _distance_to_loops(d, uv):
    a = np.vstack([lp.uv for lp in d.loops])
    b = np.vstack([np.roll(lp.uv, -1, axis=0) for lp in d.loops])
    ab = b - a
    t = np.clip(((uv[:, None, :] - a[None]) * ab[None]).sum(2) / np.maximum((ab * ab).sum(1), 1e-300),
                0, 1)
    proj = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(uv[:, None, :] - proj, axis=2).min(axis=1)


def test_inside_agrees_with_occ_is_part_of_domain(sample_shapes):
    rng = np.random.default_rng(5)
    for name, shape, f in all_faces(sample_shapes, ("plate", "cylinder", "sphere", "frustum",
                                                    "filleted_box")):
        d = FaceDomain(f, name)
        u0, u1, v0, v1 = d.bounds
        uv = np.column_stack([u0 + (u1 - u0) * rng.random(300), v0 + (v1 - v0) * rng.random(300)])
        far = _distance_to_loops(d, uv) > 0.01 * math.hypot(u1 - u0, v1 - v0)
        uv = uv[far]
        ref = np.array([f.isPartOfDomain(u, v) for u, v in uv])
        assert (d.inside(uv) == ref).all(), name
        assert ref.any(), name


def test_sample_interior(sample_shapes):
    d = FaceDomain(sample_shapes["plate"].Faces[4])
    a = d.sample_interior(200, np.random.default_rng(7))
    b = d.sample_interior(200, np.random.default_rng(7))
    assert a.shape == (200, 2) and np.array_equal(a, b)
    assert d.inside(a).all()
    assert all(d.face.isPartOfDomain(u, v) for u, v in a)



@pytest.mark.parametrize("route", ["box", "raster"])
def test_sample_interior_is_uniform_over_a_thin_frame(monkeypatch, route):
    """A planar square frame (outer half-width 10, inner 9.5: 9.75 % of its
    uv box) sampled with 4 000 points, through the box's rejection sampling
    alone and through the raster of cells not wholly outside (the route a
    low fill takes on faces with many segments): every point inside
    (FaceDomain.inside and OCC's isPartOfDomain, exact on straight edges)
    and uniform in area (independent oracle: the square of the Chebyshev
    radius max(|x|, |y|) is uniform between the half-widths squared, each
    quadrant holds a quarter), within 4 standard deviations."""
    outer = Part.makePlane(20, 20, FreeCAD.Vector(-10, -10, 0))
    face = outer.cut(Part.makePlane(19, 19, FreeCAD.Vector(-9.5, -9.5, 0))).Faces[0]
    d = FaceDomain(face)
    used = []
    real = FaceDomain._sampling_cells
    monkeypatch.setattr(FaceDomain, "_sampling_cells",
                        lambda self: used.append(1) or real(self))
    monkeypatch.setattr(FaceDomain, "RASTER_WORK", 0.0 if route == "raster" else math.inf)
    n = 4000
    uv = d.sample_interior(n, np.random.default_rng(5))
    assert bool(used) == (route == "raster")
    assert uv.shape == (n, 2) and d.inside(uv).all()
    assert all(face.isPartOfDomain(u, v) for u, v in uv[::10])
    p = np.array([tuple(face.Surface.value(u, v)) for u, v in uv])
    s2 = np.maximum(abs(p[:, 0]), abs(p[:, 1])) ** 2
    frac = (s2 - 9.5 ** 2) / (10.0 ** 2 - 9.5 ** 2)
    for f in (0.1, 0.25, 0.5, 0.75, 0.9):
        sigma = math.sqrt(f * (1 - f) / n)
        assert abs(np.mean(frac < f) - f) < 4 * sigma, (f, np.mean(frac < f))
    quad = (p[:, 0] > 0).astype(int) + 2 * (p[:, 1] > 0)
    for k in range(4):
        assert abs(np.mean(quad == k) - 0.25) < 4 * math.sqrt(0.25 * 0.75 / n)

def test_broken_face_raises_face_domain_error(fc):
    # A face on a cylinder made from a bare 3D circle has no pcurve.
    circle = Part.makeCircle(2, FreeCAD.Vector(0, 0, 1))
    bad = Part.Face(Part.Cylinder(), Part.Wire([circle]))
    with pytest.raises(FaceDomainError) as err:
        FaceDomain(bad, "Broken.Face1")
    assert err.value.face_name == "Broken.Face1"
    assert "Broken.Face1" in str(err.value)
    assert isinstance(err.value, ValueError)


def test_non_face_input_is_a_type_error(sample_shapes):
    with pytest.raises(TypeError):
        FaceDomain(sample_shapes["box"].Edges[0])
    with pytest.raises(TypeError):
        FaceDomain(sample_shapes["box"])
    with pytest.raises(TypeError):
        FaceDomain("Face1")


def test_bad_uv_shape_is_a_value_error(sample_shapes):
    d = FaceDomain(sample_shapes["box"].Faces[0])
    with pytest.raises(ValueError):
        d.xyz(np.zeros((3, 3)))


def test_signed_area_orientation():
    sq = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert signed_area(sq) == pytest.approx(1.0)
    assert signed_area(sq[::-1]) == pytest.approx(-1.0)


def test_bspline_closed_form_agrees_with_occ(fc):
    from sizingwb.cad import shapes
    rational = Part.makeCylinder(2, 5).toNurbs().Faces[0].Surface.copy()
    rational.setUNotPeriodic()  # weights 1, 0.5, ...: a rational, clamped NURBS
    faces = {"patch": shapes.bspline_patch(), "rational": rational.toShape()}
    rng = np.random.default_rng(9)
    for name, f in faces.items():
        d = FaceDomain(f, name)
        assert d.evaluator_kind == "bspline", name
        u0, u1, v0, v1 = f.ParameterRange
        uv = np.column_stack([u0 + (u1 - u0) * rng.random(50), v0 + (v1 - v0) * rng.random(50)])
        uv[:4] = [[u0, v0], [u1, v1], [u0, v1], [u1, v0]]  # the knot-vector ends
        p, a, b = d.d1(uv)
        q, qa, qb = occ_d1(f, uv)
        assert np.allclose(p, q, atol=1e-10 * d.scale), name
        assert np.allclose(a, qa, atol=1e-9 * d.scale), name
        assert np.allclose(b, qb, atol=1e-9 * d.scale), name


def test_d1_repeats_the_last_batch_without_evaluating_and_returns_copies(fc):
    """FaceDomain.d1 keeps its last call: the same uv again (the mesher
    asks for a batch's points, then for their normals) is answered without
    evaluating, with the same values as a fresh evaluation; the arrays
    handed out are the caller's to change; another batch (the same u with
    other v included) is evaluated, and agrees with OCC."""
    from sizingwb.cad import shapes
    f = shapes.bspline_patch()
    d = FaceDomain(f, "patch")
    u0, u1, v0, v1 = f.ParameterRange
    rng = np.random.default_rng(5)
    uv = np.column_stack([u0 + (u1 - u0) * rng.random(60), v0 + (v1 - v0) * rng.random(60)])
    calls = []
    real = d._ev.d1

    def counting(u, v):
        calls.append(len(u))
        return real(u, v)

    d._ev.d1 = counting
    first = d.d1(uv)
    for arr in first:
        arr[:] = 0.0                      # the caller's copy
    again = d.d1(uv.copy())
    assert calls == [60]
    fresh = FaceDomain(f, "patch").d1(uv)
    for x, y in zip(again, fresh):
        np.testing.assert_array_equal(x, y)
    n = d.normal(uv)                      # through d1, from the kept batch
    assert calls == [60]
    np.testing.assert_array_equal(n, FaceDomain(f, "patch").normal(uv))
    other = uv.copy()
    other[7, 1] = v0 + 0.5 * (v1 - v0)    # one v differs, every u the same
    p, a, b = d.d1(other)
    assert calls == [60, 60]
    q, qa, qb = occ_d1(f, other)
    assert np.allclose(p, q, atol=1e-10 * d.scale)
    assert np.allclose(b, qb, atol=1e-9 * d.scale)


def test_bspline_closed_form_at_high_degree_agrees_with_occ(fc):
    """Degree 6 x 5 with inner knots (common in IGES files): the basis
    recursion, one numpy row per step, against OCC's evaluation."""
    from sizingwb.cad import shapes
    s = shapes.bspline_patch().Surface.copy()
    s.increaseDegree(6, 5)
    s.insertUKnot(0.37 * sum(s.bounds()[:2]), 1, 1e-9)
    f = s.toShape()
    d = FaceDomain(f, "high")
    assert d.evaluator_kind == "bspline"
    ev = d._ev
    assert (ev.p, ev.q) == (6, 5)
    rng = np.random.default_rng(11)
    u0, u1, v0, v1 = f.ParameterRange
    uv = np.column_stack([u0 + (u1 - u0) * rng.random(60), v0 + (v1 - v0) * rng.random(60)])
    uv[:4] = [[u0, v0], [u1, v1], [u0, v1], [u1, v0]]
    p, a, b = ev.closed_form(uv[:, 0], uv[:, 1])
    q, qa, qb = occ_d1(f, uv)
    assert np.allclose(p, q, atol=1e-10 * d.scale)
    assert np.allclose(a, qa, atol=1e-9 * d.scale)
    assert np.allclose(b, qb, atol=1e-9 * d.scale)
    # a few points go through OCC itself, the same values
    p, a, b = d.d1(uv[:5])
    assert np.allclose(p, q[:5], atol=1e-10 * d.scale)
    assert np.allclose(a, qa[:5], atol=1e-9 * d.scale)


def test_metric_grid_is_the_metric_on_the_tensor_grid(sample_shapes):
    """metric_grid(us, vs) against metric() at the meshgrid points (itself
    checked against OCC above), on BSpline faces (their own tensor
    evaluation) and analytic ones (the generic route)."""
    from sizingwb.cad import shapes
    s = shapes.bspline_patch().Surface.copy()
    s.increaseDegree(6, 3)
    faces = [("patch", shapes.bspline_patch()), ("high", s.toShape())]
    faces += [(name, f) for name, _, f in all_faces(sample_shapes, ("cylinder", "sphere"))]
    for name, f in faces:
        d = FaceDomain(f, name)
        u0, u1, v0, v1 = d.bounds
        us, vs = np.linspace(u0, u1, 9), np.linspace(v0, v1, 7)
        uu, vv = np.meshgrid(us, vs)
        ref = d.metric(np.column_stack([uu.ravel(), vv.ravel()]))
        got = d.metric_grid(us, vs)
        assert got.shape == (63, 3), name
        assert np.allclose(got, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max()), name


def test_periodic_bspline_falls_back_to_occ(fc):
    f = Part.makeTorus(5, 1).toNurbs().Faces[0]
    d = FaceDomain(f)
    assert d.evaluator_kind == "occ"
    uv = d.sample_interior(5, np.random.default_rng(10))
    assert np.allclose(d.xyz(uv), occ_d1(f, uv)[0], atol=1e-10 * d.scale)


def test_surface_distance_on_a_sphere_from_poor_guesses():
    """Oracle: the distance of x to a sphere of radius r about 0 is
    | |x| - r |. Guesses are displaced uv points, some next to the poles,
    where uv is degenerate; the result never undercuts the true distance
    and the maximum is exact."""
    r = 4.0
    d = FaceDomain(Part.makeSphere(r).Faces[0])
    rng = np.random.default_rng(5)
    n = 400
    u = rng.uniform(0.0, 2 * math.pi, n)
    v = np.concatenate([rng.uniform(-1.4, 1.4, n - 40), rng.uniform(1.5, 1.5707, 40)])
    off = rng.uniform(-0.3, 0.3, n)
    xyz = d.xyz(np.column_stack([u, v])) * (1.0 + off[:, None] / r)
    guess = np.column_stack([u + rng.normal(0, 0.05, n), np.clip(v + rng.normal(0, 0.05, n),
                                                                 -math.pi / 2, math.pi / 2)])
    got = d.surface_distance(xyz, guess)
    want = np.abs(np.linalg.norm(xyz, axis=1) - r)
    assert np.all(got >= want - 1e-9)
    assert got.max() == pytest.approx(want.max(), abs=1e-7)
    assert np.median(np.abs(got - want)) < 1e-6


def test_surface_distance_matches_occ_projection_on_a_bspline():
    from FreeCAD import Vector
    from sizingwb.cad import shapes
    face = shapes.bspline_patch()
    d = FaceDomain(face)
    rng = np.random.default_rng(2)
    uv = d.sample_interior(200, rng)
    p, su, sv = d.d1(uv)
    nrm = np.cross(su, sv)
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    xyz = p + rng.uniform(-0.2, 0.2, (len(uv), 1)) * nrm
    got = d.surface_distance(xyz, uv + rng.normal(0, 0.01, uv.shape))
    s = face.Surface
    want = []
    for x in xyz.tolist():
        q = s.value(*s.parameter(Vector(*x)))
        want.append(math.dist(x, (q.x, q.y, q.z)))
    assert np.allclose(got, want, atol=1e-6)


@pytest.mark.parametrize("name", ["torus_cut", "torus_fused"])
def test_completed_occurrences_put_back_what_the_wire_explorer_drops(seam_pole_shapes, name):
    # OrderedEdges drops a seam occurrence at the seams' corner on both
    # FreeCAD 0.20 and 1.0; the completed listing has every edge of the
    # wire, each seam edge once per orientation, each with its own pcurve
    from sizingwb.cad.face import complete_occurrences
    shape = seam_pole_shapes[name]
    f = [f for f in shape.Faces if type(f.Surface).__name__ == "Toroid"][0]
    wire = f.OuterWire
    edges, reversals = complete_occurrences(f, wire, wire.OrderedEdges)
    got = edges + reversals
    for e in wire.Edges:
        uses = [o for o in got if o.isSame(e)]
        if e.isSeam(f):
            assert sorted(o.Orientation for o in uses) == ["Forward", "Reversed"]
            ends = []
            for o in uses:
                c, a, b = f.curveOnSurface(o)
                ends.append((c.value(a).x, c.value(a).y))
            # the two pcurves of a seam lie one period apart
            assert not np.allclose(ends[0], ends[1])
        else:
            assert len(uses) == 1
    # nothing is added to a listing that is already complete
    again, more = complete_occurrences(f, wire, got)
    assert len(again) == len(got) and more == []
    # an edge missing from the listing altogether comes back
    plain = [e for e in wire.OrderedEdges if not e.isSeam(f)]
    gone = plain[0]
    back, _ = complete_occurrences(f, wire, [e for e in wire.OrderedEdges if not e.isSame(gone)])
    assert len([o for o in back if o.isSame(gone)]) == 1


@pytest.mark.parametrize("name", ["torus_cut", "torus_fused", "fuzz340"])
def test_loops_close_from_the_wire_explorer_listing_alone(seam_pole_shapes, name, monkeypatch):
    # FreeCAD 1.0 has no complete listing to fall back on (SubShapes lists
    # each edge once), so FaceDomain must close a loop from the explorer's
    # (OrderedEdges), which drops occurrences on both versions: 3 of 12 on
    # the torus face of fuzz seed 340, whose boundary also runs along parts
    # of the seams used once.  Oracle: OCC's face area.
    from sizingwb.cad.fuzz import random_shape
    if name == "fuzz340":
        shape = random_shape(np.random.default_rng(340))[1]
    else:
        shape = seam_pole_shapes[name]
    monkeypatch.setattr(FaceDomain, "_listed_edges", staticmethod(lambda w: list(w.OrderedEdges)))
    tori = [f for f in shape.Faces if type(f.Surface).__name__ == "Toroid"]
    assert tori
    dropped = 0
    for i, f in enumerate(tori):
        dropped += sum(len(w.OrderedEdges) < len(w.Edges) + sum(e.isSeam(f) for e in w.Edges)
                       for w in f.Wires)
        d = FaceDomain(f, "%s.torus%d" % (name, i))
        assert d.metric_area() == pytest.approx(f.Area, rel=0.03)
    assert dropped  # the case this is about


@pytest.mark.parametrize("name", ["torus_cut", "torus_fused"])
def test_torus_loop_through_the_seams_corner_keeps_every_occurrence(seam_pole_shapes, name):
    # fuzz seeds 97, 318, ...: the outer loop passes the seams' corner vertex
    # four times (see the seam_pole_shapes fixture)
    shape = seam_pole_shapes[name]
    f = [f for f in shape.Faces if type(f.Surface).__name__ == "Toroid"][0]
    wire = f.OuterWire
    # every edge occurrence: each edge of the wire once, each seam edge
    # twice.  OCC's listings drop some: the wire explorer (OrderedEdges)
    # loses a seam occurrence at that corner on FreeCAD 0.20 and 1.0, and
    # FreeCAD 1.0's SubShapes lists each edge once.
    edges = list(wire.Edges)
    seam_edges = [e for e in edges if e.isSeam(f)]
    assert seam_edges and len(wire.OrderedEdges) < len(edges) + len(seam_edges)
    d = FaceDomain(f, "torus.Face1")
    lp = d.loops[0]
    assert len(lp.edges) == len(edges) + len(seam_edges)
    # each seam edge twice, one period apart, same world points
    seams = [le for le in lp.edges if le.seam]
    assert len(seams) == 2 * len({le.edge.hashCode() for le in seams})
    for le in seams:
        twin = [o for o in seams if o is not le and o.edge.isSame(le.edge)]
        assert len(twin) == 1
        t = np.linspace(le.t_start, le.t_end, 5)
        assert np.allclose(d.xyz(le.uv(t)), d.xyz(twin[0].uv(t)), atol=1e-9)
    # the loop closes exactly, and its area is the face's
    ends = np.array([le.uv_end() for le in lp.edges])
    starts = np.array([le.uv_start() for le in lp.edges])
    assert np.array_equal(ends, np.roll(starts, -1, axis=0))
    assert d.metric_area() == pytest.approx(f.Area, rel=0.03)


@pytest.mark.parametrize("reverse", [False, True])
def test_normals_past_a_sphere_pole_still_point_out(reverse):
    # FaceDomain.bounds carry a margin past the face's parameter range, so
    # the curvature quadtree evaluates normals past a sphere's poles, where
    # xu turns round and xu x xv points into the sphere (that made every
    # cell at a pole span ~180 degrees: 3 924 quadtree leaves per face of
    # bug24283_spheres.stp instead of 576).  Oracle: the outward radial
    # direction from the centre, and the face's shape classification.
    c = FreeCAD.Vector(1, 2, 3)
    sphere = Part.makeSphere(2.0, c)
    f = sphere.Faces[0]
    if reverse:
        f = f.reversed()
    d = FaceDomain(f, "sphere.Face1")
    u0, u1, v0, v1 = d.bounds
    assert v1 > math.pi / 2 and v0 < -math.pi / 2  # the margin this is about
    u = np.linspace(0.1, 6.0, 7)
    uv = np.vstack([np.column_stack([u, np.full(7, v1)]),
                    np.column_stack([u, np.full(7, v0)]),
                    np.column_stack([u, np.full(7, math.pi / 2 + 1e-4)])])
    n = d.normal(uv)
    sign = -1.0 if reverse else 1.0
    for (uu, vv), ni in zip(uv, n):
        # the point nearest (u, v) on the sphere is the pole itself
        pole = np.array([c.x, c.y, c.z + 2.0 * math.copysign(1.0, vv)])
        radial = (pole - np.array([c.x, c.y, c.z])) / 2.0
        assert float(np.dot(ni, radial)) * sign > 0.999
        assert float(np.dot(d.normal_at(uu, vv), radial)) * sign > 0.999
    # inside the range nothing changes: OCC's own normal
    inner = np.column_stack([u, np.linspace(-1.5, 1.5, 7)])
    ref = np.array([tuple(f.normalAt(a, b)) for a, b in inner])
    assert np.allclose(d.normal(inner), ref, atol=1e-9)


@pytest.mark.parametrize("kind", ["sphere", "cone"])
def test_curvature_quadtree_stops_at_phi_near_poles_and_apexes(kind):
    # eq. 9's quadtree splits a cell while its corner normals span more than
    # phi; on a sphere or a cone every cell of the uv grid spans at most the
    # angle its normals turn through, so no cell may reach the depth limit
    # (normals inverted past a sphere's pole or a cone's apex, within the
    # bounds' margin, made those rows split to it).
    from sizingwb.core.sources.curvature import plan_curvature
    f = (Part.makeSphere(5.0) if kind == "sphere" else Part.makeCone(5.0, 0.0, 5.0)).Faces[0]
    d = FaceDomain(f, kind)
    phi = 20.0
    plan = plan_curvature(d, d.bounds, phi, max_depth=6)
    assert plan.depth.max() < 6
    assert np.degrees(plan.angle).max() <= phi + 1e-9
    if kind == "sphere":
        # and the radii it measured are the sphere's
        finite = np.isfinite(plan.r_c) & (plan.r_c > 0)
        assert np.median(plan.r_c[finite]) == pytest.approx(5.0, rel=0.05)
