"""The macro API's sizing fields on real Part faces (issue 3 acceptance).

Independent references: the true radius of curvature of analytic surfaces
(equation 8 with r known from the construction), world distances measured on
the faces, and the field's own documented bounds.
"""

import math
import os
import time

import numpy as np
import pytest

Part = pytest.importorskip("Part")
import FreeCAD  # noqa: E402

import sizingwb  # noqa: E402
from sizingwb.cad import shapes  # noqa: E402
from sizingwb.core.sources.curvature import CYLINDER_FRACTION, TARGET_FRACTION  # noqa: E402

V = FreeCAD.Vector


def d_phi(r, phi):
    """Target size where curvature binds on a sphere: TARGET_FRACTION x eq. 8
    (the smallest of the anisotropic fractions)."""
    return TARGET_FRACTION * 2.0 * r * math.sin(math.radians(phi) / 2.0)


def interior_sizes(fs, n, far, rng, with_uv=False):
    """Sizes at uv points whose world distance to every boundary node > far
    (and those points' uv when ``with_uv``)."""
    uv = fs.domain.sample_interior(n, rng)
    xyz = fs.domain.xyz(uv)
    b = fs.boundary.xyz
    dist = np.min(np.linalg.norm(xyz[:, None, :] - b[None, :, :], axis=2), axis=1)
    keep = dist > far
    if with_uv:
        return fs.sizes_at(uv[keep]), keep.sum(), uv[keep]
    return fs.sizes_at(uv[keep]), keep.sum()


def occ_fraction(surface, uv):
    """The target fraction of d_phi at uv from OCC's principal curvatures
    (an oracle independent of the quadtree's estimate): TARGET_FRACTION
    + (CYLINDER_FRACTION - TARGET_FRACTION) (1 - |k2| / |k1|)."""
    out = np.empty(len(uv))
    for i, (u, v) in enumerate(uv):
        a, b = abs(surface.curvature(u, v, "Max")), abs(surface.curvature(u, v, "Min"))
        ratio = min(a, b) / max(a, b) if max(a, b) > 0 else 1.0
        out[i] = TARGET_FRACTION + (CYLINDER_FRACTION - TARGET_FRACTION) * (1.0 - ratio)
    return out


@pytest.mark.parametrize("name, shape, radius, phi", [
    ("sphere", lambda: Part.makeSphere(10), 10.0, 15.0),
    ("cylinder", lambda: Part.makeCylinder(3, 30), 3.0, 15.0),
    ("torus", lambda: Part.makeTorus(6, 2), 2.0, 15.0),    # larger curvature: tube
    ("torus30", lambda: Part.makeTorus(6, 2), 2.0, 30.0),
])
def test_curved_faces_follow_spanning_angle(name, shape, radius, phi):
    field = sizingwb.SizingField(shape(), global_size=5.0, max_spanning_angle=phi).build()
    eq8 = 2.0 * radius * math.sin(math.radians(phi) / 2.0)
    rng = np.random.default_rng(1)
    checked = 0
    for fs in field:
        if type(fs.face.Surface).__name__ == "Plane":
            continue
        d, n, uv = interior_sizes(fs, 2000, far=2 * d_phi(radius, phi), rng=rng, with_uv=True)
        assert n > 100
        want = occ_fraction(fs.face.Surface, uv) * eq8
        err = np.abs(d / want - 1.0)
        print("%s: %d probes, max rel err %.4f, size / want %.4f..%.4f" % (
            name, n, err.max(), (d / want).min(), (d / want).max()))
        # where the target varies (the torus: 0.8 to 0.85 d_phi with
        # |k2| / |k1|) the epsilon filter (0.05) keeps a smaller size that
        # spread from a neighbor leaf when the leaf's own is within epsilon
        # of it: sizes err small by up to epsilon, never large
        ratio = d / want
        assert ratio.max() < 1.03 and ratio.min() > 1.0 - field.epsilon - 0.01
        checked += 1
    assert checked >= 1


def test_plane_gets_no_curvature_vertices():
    field = sizingwb.SizingField(shapes.plate_with_holes(), global_size=2.0,
                                 max_spanning_angle=10).build()
    for fs in field:
        if type(fs.face.Surface).__name__ == "Plane":
            assert "curvature" not in set(fs.sources)
            assert fs.curvature_report is not None


def test_sources_recorded_and_sizes_between_bounds():
    # the bump of the BSpline patch is more curved than its boundary, so
    # curvature vertices are needed inside; the fillets of the box are not
    # (their edges already carry d_phi)
    field = sizingwb.SizingField([shapes.bspline_patch()] + shapes.filleted_box().Faces,
                                 global_size=2.0, max_spanning_angle=10).build()
    rng = np.random.default_rng(2)
    kinds = set()
    for fs in field:
        kinds |= set(fs.sources)
        assert len(fs.sources) == len(fs.background_points) == len(fs.background_sizes)
        assert fs.background_triangles.max() < len(fs.background_points)
        uv = fs.domain.sample_interior(300, rng)
        d = fs.sizes_at(uv)
        scalar = np.array([fs.size_at(u, v) for u, v in uv[:20]])
        np.testing.assert_allclose(scalar, d[:20], rtol=1e-12)
        assert np.all(d <= 2.0 * (1 + 1e-9)) and np.all(d > 0)
    assert {"corner", "boundary", "curvature"} <= kinds


def test_linear_interpolation_on_request():
    shape = Part.makeCylinder(3, 30)
    nat = sizingwb.SizingField(shape, global_size=5.0, max_spanning_angle=15).build()
    lin = sizingwb.SizingField(shape, global_size=5.0, max_spanning_angle=15,
                               interpolation="linear").build()
    fs_n, fs_l = nat.face(0), lin.face(0)
    uv = fs_n.domain.sample_interior(500, np.random.default_rng(3))
    dn, dl = fs_n.sizes_at(uv), fs_l.sizes_at(uv)
    # same sizing vertices, different interpolant
    np.testing.assert_allclose(np.sort(fs_n.background_sizes), np.sort(fs_l.background_sizes),
                               rtol=0.2)
    assert not np.allclose(dn, dl)
    # linear is eq. 1 on the background triangles: an independent
    # barycentric evaluation (brute force over every triangle) agrees with
    # the linear field and with linear on request from the natural field
    for fs, got in ((fs_l, dl), (fs_n, fs_n.sizes_at(uv, method="linear"))):
        want = barycentric_oracle(fs.background_points, fs.background_triangles,
                                  fs.background_sizes, uv)
        np.testing.assert_allclose(got, want, rtol=1e-9)
    assert not np.allclose(dn, barycentric_oracle(fs_n.background_points,
                                                  fs_n.background_triangles,
                                                  fs_n.background_sizes, uv),
                           rtol=1e-7, atol=0.0)


def barycentric_oracle(points, triangles, values, uv):
    """Linear interpolation of ``values`` at the vertices: for each uv point
    the triangle whose barycentric coordinates are all >= 0 (brute force)."""
    p = points[triangles]                               # (m, 3, 2)
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    out = np.empty(len(uv))
    for k, (x, y) in enumerate(uv):
        l1 = ((b[:, 0] - x) * (c[:, 1] - y) - (c[:, 0] - x) * (b[:, 1] - y)) / det
        l2 = ((c[:, 0] - x) * (a[:, 1] - y) - (a[:, 0] - x) * (c[:, 1] - y)) / det
        l3 = 1.0 - l1 - l2
        lam = np.column_stack([l1, l2, l3])
        t = int(np.argmax(lam.min(axis=1)))             # the containing triangle
        assert lam[t].min() >= -1e-9
        out[k] = lam[t] @ values[triangles[t]]
    return out


def plate_with_layer(width=40.0, height=20.0):
    face = Part.makePlane(width, height)
    bottom = [e for e in face.Edges
              if abs(e.Vertexes[0].Point.y) < 1e-9 and abs(e.Vertexes[1].Point.y) < 1e-9][0]
    return face, bottom


def test_boundary_layer_on_a_part_face():
    face, bottom = plate_with_layer()
    alpha, gsize = 0.05, 2.0
    field = sizingwb.SizingField(face, global_size=gsize)
    spec = field.add_boundary_layer([bottom], first_size=alpha, layers=5, growth=1.3)
    field.build()
    fs = field.face(0)
    a, beta, chi = spec.resolve(gsize)
    assert beta == pytest.approx(5 * alpha)
    assert {"layer", "transition"} <= set(fs.sources)
    # sizes along a line normal to the layer edge, well inside the plate
    xs = np.linspace(10.0, 30.0, 9)
    for x in xs:
        def size_at_world(y):
            u, v = fs.face.Surface.parameter(V(x, y, 0))
            return fs.size_at(u, v)
        assert size_at_world(0.5 * beta) < 1.6 * alpha
        assert size_at_world(beta + chi + 1.0) > 0.8 * gsize
        ys = np.linspace(0.0, beta + chi, 30)
        prof = np.array([size_at_world(y) for y in ys])
        assert np.all(np.diff(prof) > -0.05 * prof[1:])   # grows away from the wall
    report = fs.layer_report
    print(report.summary())
    assert report.inserted < report.proposed


@pytest.fixture(scope="module")
def models(shared_models_dir):
    out = {}
    for name in sorted(os.listdir(shared_models_dir)):
        if name.lower().endswith((".stp", ".step")):
            out[name] = Part.read(os.path.join(shared_models_dir, name))
    if not out:
        pytest.skip("no STEP model in %s" % shared_models_dir)
    return out


def test_real_models_build_and_sizes_stay_in_bounds(models):
    rng = np.random.default_rng(4)
    for name, shape in models.items():
        diag = shape.BoundBox.DiagonalLength
        gsize, min_size = diag / 30.0, diag / 3000.0
        t0 = time.perf_counter()
        field = sizingwb.SizingField(shape, global_size=gsize, min_size=min_size,
                                     max_spanning_angle=20).build()
        dt = time.perf_counter() - t0
        summary = field.summary()
        print("%s: %d faces, %.2f s, %d background vertices, failed %s"
              % (name, summary["faces"], dt, summary["background_vertices"], field.failed))
        assert summary["faces_ok"] == summary["faces"] == len(shape.Faces)
        for fs in field:
            uv = fs.domain.sample_interior(1000, rng)
            d = fs.sizes_at(uv)
            assert np.all(np.isfinite(d))
            assert d.min() >= min_size * (1 - 1e-9) and d.max() <= gsize * (1 + 1e-9), fs.name


# ---------------------------------------------------------------- bad input
def test_bad_selections_and_parameters():
    box = Part.makeBox(10, 10, 10)
    with pytest.raises(ValueError, match="empty"):
        sizingwb.SizingField([], global_size=1.0)
    with pytest.raises(TypeError, match="not a face"):
        sizingwb.SizingField(box.Edges[0], global_size=1.0)
    with pytest.raises(TypeError):
        sizingwb.SizingField(box.Vertexes[0], global_size=1.0)
    with pytest.raises(ValueError, match="max_spanning_angle"):
        sizingwb.SizingField(box, global_size=1.0, max_spanning_angle=0)
    with pytest.raises(ValueError, match="max_spanning_angle"):
        sizingwb.SizingField(box, global_size=1.0, max_spanning_angle=180)
    with pytest.raises(ValueError, match="global_size"):
        sizingwb.SizingField(box, global_size=-1.0)
    with pytest.raises(ValueError, match="min_size"):
        sizingwb.SizingField(box, global_size=1.0, min_size=2.0)
    with pytest.raises(ValueError, match="epsilon"):
        sizingwb.SizingField(box, global_size=1.0, epsilon=1.5)
    with pytest.raises(ValueError, match="interpolation"):
        sizingwb.SizingField(box, global_size=1.0, interpolation="cubic")
    # the quadtree grid is checked at construction, by the curvature
    # quadtree's own rule (not first in build())
    for bad in ((1, 5), (5, 1), (11, 3), (0, 0), (2.5, 3)):
        with pytest.raises(ValueError, match="2 <= N, M <= 10"):
            sizingwb.SizingField(box, global_size=1.0, quadtree_grid=bad)
    with pytest.raises(TypeError, match="quadtree_grid"):
        sizingwb.SizingField(box, global_size=1.0, quadtree_grid="ab")
    ok = sizingwb.SizingField(box.Faces[0], global_size=3.0, max_spanning_angle=20,
                              quadtree_grid=(2, 10))
    assert ok.quadtree_grid == (2, 10)
    ok.build()
    assert ok.face(0).curvature_report.plan.grid == (2, 10)
    field = sizingwb.SizingField(box.Faces[0], global_size=1.0)
    other = [e for e in box.Edges if not any(e.isSame(f) for f in box.Faces[0].Edges)][0]
    with pytest.raises(ValueError, match="not on the selected faces"):
        field.add_boundary_layer([other], first_size=0.1, layers=3, growth=1.5)
    for bad in (0.0, -0.1):
        with pytest.raises(ValueError, match="first_size"):
            field.add_boundary_layer([box.Faces[0].Edges[0]], first_size=bad, layers=3, growth=1.5)
    for bad in (1.0, 0.5):
        with pytest.raises(ValueError, match="growth"):
            field.add_boundary_layer([box.Faces[0].Edges[0]], first_size=0.1, layers=3, growth=bad)
    with pytest.raises(ValueError):
        field.face(0)   # not built yet


def test_selection_pairs_from_a_document():
    doc = FreeCAD.newDocument("sizing_pairs")
    try:
        obj = doc.addObject("Part::Box", "Box")
        doc.recompute()
        field = sizingwb.SizingField([(obj, "Face1"), (obj, "Face3")], global_size=2.0)
        field.add_boundary_layer([(obj, "Edge1")], first_size=0.2, thickness=0.6, transition=2.0)
        field.build()
        assert [fs.name for fs in field] == ["Box.Face1", "Box.Face3"]
        with pytest.raises(ValueError):
            sizingwb.SizingField([(obj, "Face99")], global_size=2.0)
    finally:
        FreeCAD.closeDocument(doc.Name)


def test_broken_face_is_reported_by_name_and_skipped(monkeypatch):
    """A face whose loops cannot be built is skipped with its name, and the
    other faces still get their sizing functions."""
    box = Part.makeBox(10, 10, 10)
    broken = Part.Face(Part.Plane(V(0, 0, 50), V(0, 0, 1)),
                       Part.Wire(Part.makeCircle(3, V(0, 0, 0), V(1, 0, 0))))
    try:
        field = sizingwb.SizingField([box.Faces[0], broken], global_size=2.0).build()
    except Exception as exc:   # OCC refused to build it at all: use a missing pcurve
        pytest.skip("OCC would not make the broken face: %s" % exc)
    names = [n for n, _ in field.failed]
    if not names:
        pytest.skip("OCC repaired the off-surface wire; no broken face to test")
    assert names == [field.face(1).name] == ["Face#2"]
    assert field.face(0).ok and not field.face(1).ok
    with pytest.raises(ValueError, match=field.face(1).name):
        field.face(1).size_at(0.0, 0.0)


def test_queries_on_boundary_lines_after_the_static_cache_kicks_in():
    """Reproduction from the triangulator benchmark: once the background mesh
    is static, a query on the straight top boundary of a cylinder face (on an
    edge whose far triangle has a huge circumcircle) must not divide by zero."""
    from sizingwb.core.interpolation import STATIC_AFTER
    fs = sizingwb.SizingField(Part.makeCylinder(10, 60).Faces[0], global_size=2,
                              max_spanning_angle=5).build().face(0)
    for _ in range(STATIC_AFTER + 44):
        fs.size_at(1.0, 30.0)
    d = fs.size_at(3.1415926535897944, 60.0)
    ref = fs.sizes_at(np.array([[3.1415926535897944, 60.0]]))[0]
    assert d == pytest.approx(ref, rel=1e-12)


@pytest.mark.parametrize("min_size", [None, 0.1])
def test_cone_apex_asks_for_no_size_below_its_pole(min_size):
    """At a cone's apex the curvature radius vanishes: eq. 8 alone would ask
    for sizes down to round-off (and the interpolated size came out
    negative). Every background size stays >= min_size when given, and
    none near the apex is below the pole nodes' own size."""
    field = sizingwb.SizingField(shapes.cone(), global_size=1.0, min_size=min_size,
                                 max_spanning_angle=20).build()
    fs = field.face(0)
    assert fs.ok and fs.curvature_report.inserted > 0
    sizes = fs.background.sizes[4:]
    assert np.all(sizes > 0)
    if min_size is not None:
        assert sizes.min() >= min_size * (1 - 1e-12)
    pole = [lp for lp in fs.boundary.loops if lp.pole.any()]
    assert pole, "the cone's apex should be a pole"
    h_pole = min(lp.sizes[lp.pole].min() for lp in pole)
    assert sizes.min() >= h_pole * (1 - 1e-9), (sizes.min(), h_pole)


def test_natural_neighbors_are_near_in_world_on_a_cylinder():
    """A cylinder's u is an angle and its v a length: the background mesh
    lives in the plane (r u, v) (its ``scale``, sqrt E and sqrt G), so a
    small feature's sizes reach as far around the cylinder as along its
    axis.  A 2 mm notch in an r = 20 cylinder: sizes 3 and 6 mm away
    around it and along it agree within 15 % (in uv itself the sizes
    around stay near the notch's 2 mm: 2.2 against 3.6 and 4.9).  The
    field is the one of a plain background mesh built in that plane from
    the same vertices (an oracle outside the scaled class)."""
    from sizingwb.core.background import BackgroundMesh
    shape = Part.makeCylinder(20, 20).cut(Part.makeBox(2, 2, 2, V(-1, 19, 9)))
    field = sizingwb.SizingField(shape, global_size=5.0).build()
    fs = next(f for f in field if type(f.face.Surface).__name__ == "Cylinder")
    su, sv = fs.background.scale
    assert su == pytest.approx(20.0, rel=1e-9) and sv == pytest.approx(1.0, rel=1e-9)
    assert fs.background_sizes[4:].min() == pytest.approx(2.0, rel=0.05)
    for d in (3.0, 6.0):
        around = fs.size_at(math.pi / 2 + d / 20.0, 10.0)
        along = fs.size_at(math.pi / 2, 10.0 + d)
        assert 0.85 < around / along < 1.18, (d, around, along)
    umin, umax, vmin, vmax = fs.background.bounds
    plain = BackgroundMesh((umin * su, umax * su, vmin * sv, vmax * sv))
    for (u, v), h in zip(fs.background_points[4:].tolist(), fs.background_sizes[4:].tolist()):
        plain.add_vertex(u * su, v * sv, h)
    uv = fs.domain.sample_interior(500, np.random.default_rng(4))
    np.testing.assert_allclose(fs.sizes_at(uv), plain.sizes_at(uv * [su, sv]), rtol=1e-9)
    # a plane's uv is already world
    plate = sizingwb.SizingField(Part.makeBox(10, 4, 1), global_size=1.0).build()
    for f in plate:
        np.testing.assert_allclose(f.background.scale, (1.0, 1.0), rtol=1e-9)


def test_the_world_scale_skips_poles_and_bounds_its_ratio():
    """``api._world_scale``: the medians of sqrt E and sqrt G over the
    boundary nodes where they are not zero (a pole's nodes), their ratio
    capped at MAX_SCALE_RATIO, and None (uv itself) without a metric or
    where it vanishes everywhere."""
    from sizingwb import api

    class Fake:
        def __init__(self, rows):
            self.rows = np.asarray(rows, dtype=float)

        def metric(self, uv):
            return self.rows[:len(uv)]

    uv = np.zeros((5, 2))
    pole = Fake([[0, 0, 4], [0, 0, 4], [0, 0, 4], [9, 0, 4], [25, 0, 4]])
    assert api._world_scale(pole, uv) == pytest.approx((4.0, 2.0))
    steep = Fake([[1e-12, 0, 1]] * 5)
    su, sv = api._world_scale(steep, uv)
    assert sv / su == pytest.approx(api.MAX_SCALE_RATIO)
    assert api._world_scale(Fake([[0, 0, 1]] * 5), uv) is None
    assert api._world_scale(Fake([[1, 0, 1]] * 5), uv[:0]) is None

    class NoMetric:
        metric = None
    assert api._world_scale(NoMetric(), uv) is None
