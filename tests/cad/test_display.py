"""Display triangulations of CAD faces (sizingwb.cad.display), headless.

Every node must map back to its world point through the face's surface, the
triangles must cover the trimmed face (area), face outward, never span a
period in uv, and honour the refinement targets.  Plus a timing print for the
shared as1-oc-214 model (display meshes and one batched sizing query per
face), asserting nothing about time.
"""


import numpy as np
import pytest

from sizingwb.cad.display import (display_mesh, display_mesh_shape, triangle_areas,
                                  triangle_normals)
from sizingwb.cad.face import FaceDomain


def _edges(tri):
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0)


def _check(face, mesh, dom, area_tol=0.02):
    xyz, uv, tri = mesh
    assert len(tri) > 0 and tri.min() >= 0 and tri.max() < len(xyz)
    # nodes map back through the surface (OCC's own evaluation, not FaceDomain's)
    k = np.linspace(0, len(uv) - 1, min(len(uv), 200)).astype(int)
    occ = np.array([tuple(face.valueAt(float(u), float(v))) for u, v in uv[k]])
    assert np.abs(occ - xyz[k]).max() < 1e-6 * dom.scale
    # uv inside the face's bounds
    u0, u1, v0, v1 = dom.bounds
    eps = 1e-9 * max(u1 - u0, v1 - v0)
    assert uv[:, 0].min() >= u0 - eps and uv[:, 0].max() <= u1 + eps
    assert uv[:, 1].min() >= v0 - eps and uv[:, 1].max() <= v1 + eps
    # no triangle wraps around a seam (OCC may fan half a period at a pole)
    for ax, per in enumerate(dom.periods):
        if per:
            span = np.ptp(uv[tri][:, :, ax], axis=1)
            assert span.max() < 0.5 * per  # a seam wrap-around would span ~ per
    # the triangles cover the face
    area = triangle_areas(xyz, tri).sum()
    assert abs(area - face.Area) < area_tol * face.Area, (area, face.Area)
    # outward: triangle normals agree with the face's normal at the centroids
    n = triangle_normals(xyz, tri)
    big = np.linalg.norm(n, axis=1) > 1e-9 * dom.scale ** 2
    cen = uv[tri].mean(axis=1)[big]
    ref = np.array([tuple(face.normalAt(float(u), float(v))) for u, v in cen[::7]])
    dots = np.einsum("ij,ij->i", n[big][::7], ref)
    assert np.all(dots > 0)
    # the mesh's own normals are the outward unit normals at the nodes
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0)


@pytest.mark.parametrize("name", ["plate", "cylinder", "sphere", "cone", "torus",
                                  "cylinder_placed", "sphere_mirrored", "torus_mirrored"])
def test_display_mesh_of_sample_faces(sample_shapes, name):
    shape = sample_shapes[name]
    for face in shape.Faces:
        dom = FaceDomain(face)
        mesh = display_mesh(face, domain=dom, max_edge=dom.scale / 15)
        _check(face, mesh, dom)


@pytest.mark.parametrize("model", ["splinecage.stp", "face_recognition_sample_part.stp"])
def test_display_mesh_of_shared_model_faces(shared_models_dir, fc, model):
    """Real STEP faces (BSplines, trimmed planes and cylinders)."""
    path = shared_models_dir / model
    if not path.exists():
        pytest.skip("%s is absent" % path)
    FreeCAD, Part = fc
    shape = Part.read(str(path))
    for face in shape.Faces:
        dom = FaceDomain(face)
        mesh = display_mesh(face, domain=dom, max_edge=dom.scale / 10)
        _check(face, mesh, dom)


def test_plate_with_holes_keeps_the_holes(sample_shapes):
    """The top face of the plate: no display node falls inside a hole."""
    shape = sample_shapes["plate"]
    top = max(shape.Faces, key=lambda f: f.CenterOfMass.z if abs(f.normalAt(0, 0).z) > 0.9
              else -1e9)
    mesh = display_mesh(top, max_edge=0.5)
    xyz = mesh.xyz
    for x, y, r in ((5.0, 5.0, 1.5), (14.0, 5.0, 2.0)):
        d = np.hypot(xyz[:, 0] - x, xyz[:, 1] - y)
        assert d.min() > r - 1e-3 * r
        # ... and triangle centroids stay out of it (the area check alone
        # could not see a hole filled by one layer of thin triangles)
        c = xyz[mesh.triangles].mean(axis=1)
        assert np.hypot(c[:, 0] - x, c[:, 1] - y).min() > 0.9 * r


def test_refinement_honours_max_edge_and_size_fn(sample_shapes):
    face = sample_shapes["cylinder"].Faces[0]
    dom = FaceDomain(face)
    coarse = display_mesh(face, domain=dom, max_triangles=10 ** 6)
    fine = display_mesh(face, domain=dom, max_edge=0.4, max_triangles=10 ** 6)
    for m, limit in ((fine, 0.4),):
        e = _edges(m.triangles)
        lengths = np.linalg.norm(m.xyz[e[:, 0]] - m.xyz[e[:, 1]], axis=1)
        assert lengths.max() <= limit * (1 + 1e-9)
    assert len(fine.triangles) > len(coarse.triangles)

    # size_fn: small sizes near z = 0 refine there; values are size_fn at the nodes
    def size_fn(uv):
        z = dom.xyz(uv)[:, 2]
        return 0.05 + 0.2 * z

    m = display_mesh(face, domain=dom, size_fn=size_fn, size_ratio=2.0, min_edge=1e-3,
                     max_triangles=10 ** 6)
    assert np.allclose(m.values, size_fn(m.uv))
    e = _edges(m.triangles)
    lengths = np.linalg.norm(m.xyz[e[:, 0]] - m.xyz[e[:, 1]], axis=1)
    target = 2.0 * np.minimum(m.values[e[:, 0]], m.values[e[:, 1]])
    assert np.all(lengths <= target * (1 + 1e-9))
    low = m.xyz[:, 2] < 1.0
    assert low.mean() > 0.3                         # 1/5 of the height holds many nodes
    _check(face, m, dom)


def test_budget_is_respected(sample_shapes):
    face = sample_shapes["sphere"].Faces[0]
    m = display_mesh(face, max_edge=1e-3, max_triangles=3000)
    base = display_mesh(face, max_triangles=1)
    assert len(m.triangles) <= max(3000, len(base.triangles)) + 4


def test_bad_input(sample_shapes):
    with pytest.raises(TypeError):
        display_mesh(sample_shapes["box"])          # a solid, not a face
    with pytest.raises(TypeError):
        display_mesh(sample_shapes["box"].Edges[0])
    face = sample_shapes["box"].Faces[0]
    with pytest.raises(ValueError):
        display_mesh(face, deflection=-1.0)
    with pytest.raises(ValueError):
        display_mesh(face, max_edge=0.0)
    with pytest.raises(TypeError):
        display_mesh(face, size_fn=3.0)
    with pytest.raises(ValueError):
        display_mesh(face, max_triangles=0)


def test_display_mesh_shape(sample_shapes):
    shape = sample_shapes["filleted_box"]
    meshes = display_mesh_shape(shape)
    assert len(meshes) == len(shape.Faces)
    total = sum(m.area() for m in meshes)
    assert abs(total - shape.Area) < 0.01 * shape.Area


def test_every_display_node_of_as1_gets_a_size(shared_models_dir, fc):
    """Display meshes of as1-oc-214 (160 faces) from the real macro API: every
    face gets one, and one batched sizes_at per face gives a finite positive
    size within the field's bounds at every display node (the timing of
    this: bench/display_overlay.py)."""
    path = shared_models_dir / "as1-oc-214.stp"
    if not path.exists():
        pytest.skip("%s is absent" % path)
    FreeCAD, Part = fc
    import sizingwb
    shape = Part.read(str(path))
    diag = shape.BoundBox.DiagonalLength
    field = sizingwb.SizingField(shape, global_size=8.0).build()
    assert field.failed == [] and len(field.faces) == len(shape.Faces)
    for fs in field:
        m = display_mesh(fs.face, 1e-3 * diag, domain=fs.domain, max_edge=diag / 40,
                         max_triangles=4000)
        assert len(m.triangles) > 0, fs.name
        s = fs.sizes_at(m.uv)
        assert np.all(np.isfinite(s)) and np.all(s > 0), fs.name
        lo, hi = fs.background_sizes[4:].min(), fs.background_sizes[4:].max()
        assert np.all((s >= lo * (1 - 1e-9)) & (s <= hi * (1 + 1e-9))), fs.name
