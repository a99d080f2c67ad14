"""MeshResult.to_femmesh: S3/S6 FEM meshes with midside nodes on the CAD
geometry, face and edge groups, the quadratic quality report.

Oracles: OCC's own distance (``distToShape``) from every midside node to its
face or edge, FEM's own geometric node lookup (``FemMesh.getNodesByEdge``)
for the edge groups, counts from the triangle list.
"""

import numpy as np
import pytest

import sizingwb
from sizingwb import fem


@pytest.fixture(scope="module")
def cylinder_box(fc):
    """A cylinder fused to a box (planes, a cylinder, circles, lines) meshed
    coarsely, so that chords and arcs differ visibly."""
    FreeCAD, Part = fc
    shape = Part.makeCylinder(10, 20).fuse(Part.makeBox(30, 30, 5)).removeSplitter()
    field = sizingwb.SizingField(shape, global_size=6.0)
    return shape, sizingwb.mesh(field)


def _dist(Part, shape, p):
    return shape.distToShape(Part.Vertex(*p))[0]


def test_order1_is_the_mesh_itself(cylinder_box):
    shape, res = cylinder_box
    fm = res.to_femmesh(order=1)
    assert fm.NodeCount == len(res.points)
    assert fm.FaceCount == fm.TriangleCount == len(res.triangles)
    assert fm.getElementNodes(1) == tuple(int(k) + 1 for k in res.triangles[0])
    p = fm.getNodeById(int(res.triangles[0][1]) + 1)
    assert np.allclose(tuple(p), res.points[res.triangles[0][1]])


def test_order2_midside_nodes_lie_on_the_cad_geometry(fc, cylinder_box):
    FreeCAD, Part = fc
    shape, res = cylinder_box
    q = fem.quadratic_nodes(res)
    n_edges = len({tuple(sorted(e)) for t in res.triangles.tolist()
                   for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))})
    assert len(q.points) == n_edges
    fm = res.to_femmesh(order=2)
    assert fm.NodeCount == len(res.points) + n_edges
    assert fm.FaceCount == len(res.triangles)
    rng = np.random.default_rng(0)
    faces = res.field.input_faces
    # interior midside nodes: on the surface of their triangle's face
    tri_face = np.asarray(res.face_ids)
    inner = np.flatnonzero(~q.on_cad_edge)
    owner = {}
    for t, row in enumerate(q.triangle_edges):
        for k in row:
            owner.setdefault(int(k), tri_face[t])
    worst = 0.0
    for k in rng.choice(inner, size=min(150, len(inner)), replace=False):
        worst = max(worst, _dist(Part, faces[owner[int(k)]], q.points[k]))
    assert worst < 1e-7
    # on CAD edges: on the edge curve, and on curved edges off the chord
    on = np.flatnonzero(q.on_cad_edge)
    off_chord = 0.0
    for k in on:
        e = res.field.edge_mesh.edges[q.cad_edge[k]]
        assert _dist(Part, e, q.points[k]) < 1e-7
        a, b = res.points[q.edges[k]]
        off_chord = max(off_chord, np.linalg.norm(q.points[k] - 0.5 * (a + b)))
        if type(e.Curve).__name__ == "Circle":
            # the arc's midpoint: as far from both ends
            assert abs(np.linalg.norm(q.points[k] - a) - np.linalg.norm(q.points[k] - b)) < 1e-9
    assert off_chord > 0.05   # the coarse circles bow away from their chords


def test_order2_node_order_and_sharing(cylinder_box):
    shape, res = cylinder_box
    fm = res.to_femmesh(order=2)
    pts, el = fem.element_nodes(res, 2)
    # FreeCAD's element k: corners (outward), then n12, n23, n31
    for k in (1, len(el) // 2, len(el)):
        nodes = fm.getElementNodes(k)
        assert len(nodes) == 6
        c = [np.array(tuple(fm.getNodeById(i))) for i in nodes]
        for m, (a, b) in zip(c[3:], ((0, 1), (1, 2), (2, 0))):
            chord = np.linalg.norm(c[a] - c[b])
            assert np.linalg.norm(m - 0.5 * (c[a] + c[b])) < 0.3 * chord
            assert min(np.linalg.norm(m - c[a]), np.linalg.norm(m - c[b])) > 0.3 * chord
    # closed solid: every midside node belongs to exactly two elements,
    # also those on the edges between faces
    counts = np.bincount(el[:, 3:].ravel() - len(res.points))
    assert counts.min() == counts.max() == 2


def test_groups_name_faces_and_edges_as_the_shape_does(fc, cylinder_box):
    FreeCAD, Part = fc
    shape, res = cylinder_box
    fm = res.to_femmesh(order=2, shape=shape)
    names = {fm.getGroupName(g): g for g in fm.Groups}
    assert {"Face%d" % (i + 1) for i in range(len(shape.Faces))} <= set(names)
    assert {"Edge%d" % (i + 1) for i in range(len(shape.Edges))} <= set(names)
    total = 0
    for i in range(len(shape.Faces)):
        g = names["Face%d" % (i + 1)]
        assert fm.getGroupElementType(g) == "Face"
        els = fm.getGroupElements(g)
        total += len(els)
        # the elements' centroids lie near that face
        c = np.mean([tuple(fm.getNodeById(n)) for n in fm.getElementNodes(els[0])[:3]], axis=0)
        assert shape.Faces[i].distToShape(Part.Vertex(*c))[0] < 0.5
    assert total == len(res.triangles)
    for i, edge in enumerate(shape.Edges):
        g = names["Edge%d" % (i + 1)]
        assert fm.getGroupElementType(g) == "Node"
        group = set(fm.getGroupElements(g))
        # FEM's own lookup of the nodes on that edge (geometric)
        assert group == set(fm.getNodesByEdge(edge)), "Edge%d" % (i + 1)


def test_names_without_a_shape_follow_the_shape_numbering(cylinder_box):
    shape, res = cylinder_box
    faces, edges = fem.sub_names(res)
    faces_s, edges_s = fem.sub_names(res, shape)
    assert faces == faces_s and edges == edges_s


def test_quality_order2_reports_the_scaled_jacobian(cylinder_box):
    from sizingwb.core.quadratic import scaled_jacobian
    shape, res = cylinder_box
    rep = res.quality(order=2)
    pts, el = fem.element_nodes(res, 2)
    sj = scaled_jacobian(pts[el])
    assert rep["scaled_jacobian"]["min"] == pytest.approx(sj.min())
    assert 0 < rep["scaled_jacobian"]["min"] <= 1
    assert rep["scaled_jacobian"]["n_inverted"] == 0
    assert "scaled_jacobian" not in res.quality()
    with pytest.raises(ValueError, match="order"):
        res.to_femmesh(order=3)


def test_bad_midside_node_is_flagged_inverted(cylinder_box):
    shape, res = cylinder_box
    q = fem.quadratic_nodes(res)
    saved = q.points.copy()
    try:
        # push one midside node across its element: the report must see it
        t = 0
        k = q.triangle_edges[t, 0]
        a, b, c = res.points[res.triangles[t]]
        q.points[k] = c + 1.5 * (c - 0.5 * (a + b))
        rep = fem.quadratic_report(res)
        assert rep["scaled_jacobian"]["n_inverted"] >= 1
        assert rep["scaled_jacobian"]["min"] <= 0
    finally:
        q.points[:] = saved


def test_midside_nodes_honor_nonuniform_parametrisation(fc):
    """On a BSpline surface with a strongly non-uniform parametrisation the
    uv midpoint's image is off the world midpoint; the midside node must be
    on the surface and close to the chord's midpoint."""
    FreeCAD, Part = fc
    bs = Part.BSplineSurface()
    # control points bunched towards u = 0
    pts = [[FreeCAD.Vector(20 * (i / 3.0) ** 3, 10 * j / 3.0, 2 * np.sin(i + j))
            for j in range(4)] for i in range(4)]
    bs.buildFromPolesMultsKnots(pts, [4, 4], [4, 4], [0, 1], [0, 1], False, False, 3, 3)
    face = bs.toShape()
    res = sizingwb.mesh(sizingwb.SizingField(face, global_size=3.0))
    q = fem.quadratic_nodes(res)
    inner = np.flatnonzero(~q.on_cad_edge)
    a, b = res.points[q.edges[inner, 0]], res.points[q.edges[inner, 1]]

    def asymmetry(m, a, b):
        """| |m - a| - |m - b| | / |a - b|: 0 for a node halfway along."""
        return (np.abs(np.linalg.norm(m - a, axis=1) - np.linalg.norm(m - b, axis=1))
                / np.linalg.norm(a - b, axis=1))

    ours = asymmetry(q.points[inner], a, b)
    # the plain uv midpoint, for comparison
    loc = res.stats["faces"][0]["local_triangles"]
    uv = res.face_uv[0]
    dom = res.field.faces[0].domain
    le = np.concatenate([loc[:, [0, 1]], loc[:, [1, 2]], loc[:, [2, 0]]])
    ga = res.points[res.face_nodes[0][le[:, 0]]]
    gb = res.points[res.face_nodes[0][le[:, 1]]]
    plain = asymmetry(dom.xyz(0.5 * (uv[le[:, 0]] + uv[le[:, 1]])), ga, gb)
    assert plain.max() > 0.05          # the parametrisation is far from uniform
    assert ours.max() < 0.1 * plain.max()
    for k in inner[:: max(1, len(inner) // 60)]:
        assert face.distToShape(Part.Vertex(*q.points[k]))[0] < 1e-6


@pytest.mark.parametrize("name", ["sphere", "cone", "torus", "filleted_box", "plate",
                                  "cylinder_placed"])
def test_poles_seams_and_placements(fc, sample_shapes, name):
    """Spheres and cones (poles), tori (two seams), fillets, holes and a
    placed cylinder: every midside node on the shape, shared by exactly two
    elements of the closed mesh, no element inverted."""
    FreeCAD, Part = fc
    shape = sample_shapes[name]
    res = sizingwb.mesh(sizingwb.SizingField(shape, global_size=shape.BoundBox.DiagonalLength
                                             / 15))
    q = fem.quadratic_nodes(res)
    step = max(1, len(q.points) // 200)
    assert max(shape.distToShape(Part.Vertex(*p))[0] for p in q.points[::step]) < 1e-7
    _, el = fem.element_nodes(res, 2)
    counts = np.bincount(el[:, 3:].ravel() - len(res.points))
    assert counts.min() == counts.max() == 2
    rep = fem.quadratic_report(res)
    assert rep["scaled_jacobian"]["n_inverted"] == 0 and rep["scaled_jacobian"]["min"] > 0.2
