"""EdgeMesh and face_boundary: shared nodes, sizing rules, boundary sizes.

Oracles: geometry recomputed in the test (chord lengths, angles at circle
centers), OCC evaluation through each face (xyz of the boundary uv)."""

import math
from collections import defaultdict

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD", reason="FreeCAD is not importable")
Part = pytest.importorskip("Part", reason="FreeCAD's Part module is not importable")

from sizingwb.cad.edges import EPS_LENGTH, UV_CHORD_DEVIATION, EdgeMesh, face_boundary  # noqa: E402
from sizingwb.cad.face import FaceDomain  # noqa: E402
from sizingwb.core.sources.curvature import CYLINDER_FRACTION  # noqa: E402
from sizingwb.core.sources.proximity import PROXIMITY_FACTOR  # noqa: E402


def boundaries(shape, em):
    out = []
    for i, f in enumerate(shape.Faces):
        d = FaceDomain(f, "Face%d" % (i + 1))
        out.append((d, face_boundary(d, em)))
    return out


def segments(points):
    return np.linalg.norm(np.diff(points, axis=0), axis=1)


def per_face_edge_nodes(fb):
    """{edge id: [xyz sequence]} as seen through one face's loops, where the
    xyz are evaluated through the face's own surface at the node uv."""
    d = fb.domain
    seqs = defaultdict(list)
    for lp in fb.loops:
        xyz = d.xyz(lp.uv)
        k = len(lp.uv)
        runs = []
        for i in range(k):
            e = int(lp.edge_ids[i])
            if runs and runs[-1][0] == e and runs[-1][2] == i:
                runs[-1][2] = i + 1
            else:
                runs.append([e, i, i + 1])
        for e, a, b in runs:
            idx = [j % k for j in range(a, b + 1)]
            seqs[e].append((xyz[idx], lp.xyz[idx], lp.node_ids[idx]))
    return seqs


@pytest.mark.parametrize("name", ["box", "filleted_box", "plate", "cylinder", "sphere",
                                  "torus", "cone", "sphere_mirrored"])
def test_shared_edges_have_identical_nodes_on_both_faces(sample_shapes, name):
    shape = sample_shapes[name]
    em = EdgeMesh(shape, 1.3, max_spanning_angle=25)
    diag = shape.BoundBox.DiagonalLength
    seen = defaultdict(list)
    for d, fb in boundaries(shape, em):
        for e, runs in per_face_edge_nodes(fb).items():
            for through_face, stored, ids in runs:
                # Every boundary node maps back through this face's xyz(u, v).
                assert np.abs(through_face - stored).max() <= 1e-7 * diag
                seen[e].append((through_face, stored, ids))
    for e, runs in seen.items():
        if em.degenerated[e]:
            continue
        assert len(runs) == 2, "edge %d seen %d times in a closed solid" % (e, len(runs))
        (fa, sa, ia), (fb_, sb, ib) = runs
        if not np.array_equal(ia, ib):
            fb_, sb, ib = fb_[::-1], sb[::-1], ib[::-1]
        assert np.array_equal(ia, ib)
        assert np.abs(sa - sb).max() == 0.0  # the node list belongs to the edge
        own = em.points[e] if np.array_equal(ia, em.node_ids[e]) else em.points[e][::-1]
        assert np.array_equal(sa, own)


def test_nodes_through_each_face_agree_within_1e12(sample_shapes):
    # On exact analytic solids both faces reproduce the shared world nodes
    # through their own pcurves and surfaces.
    for name in ("box", "filleted_box"):
        shape = sample_shapes[name]
        em = EdgeMesh(shape, 0.9)
        seen = defaultdict(list)
        for d, fb in boundaries(shape, em):
            for e, runs in per_face_edge_nodes(fb).items():
                for through_face, stored, ids in runs:
                    seen[e].append((through_face, ids))
        for e, runs in seen.items():
            if em.degenerated[e]:
                continue
            (pa, ia), (pb, ib) = runs
            if not np.array_equal(ia, ib):
                pb, ib = pb[::-1], ib[::-1]
            assert np.array_equal(ia, ib)
            assert np.abs(pa - pb).max() <= 1e-12 * shape.BoundBox.DiagonalLength, (name, e)


def test_vertex_nodes_are_shared_and_ids_consistent(sample_shapes):
    shape = sample_shapes["filleted_box"]
    em = EdgeMesh(shape, 1.0)
    for i in range(len(em.edges)):
        assert np.array_equal(em.nodes[em.node_ids[i]], em.points[i])
        assert np.all(np.diff(em.params[i]) > 0)
    # Each vertex of the solid is exactly one node id, at the vertex point.
    for v in shape.Vertexes:
        ends = [em.node_ids[i][j] for i in range(len(em.edges)) for j in (0, -1)
                if np.linalg.norm(em.points[i][j] - np.array(tuple(v.Point))) < 1e-9]
        assert len(set(ends)) == 1
    # Interior nodes are unique to their edge.
    inner = np.concatenate([ids[1:-1] for ids in em.node_ids])
    assert len(inner) == len(set(inner.tolist()))


def test_global_size_bounds_segments_on_straight_edges(sample_shapes):
    shape = sample_shapes["box"]
    h = 1.3
    em = EdgeMesh(shape, h)
    for i, e in enumerate(em.edges):
        seg = segments(em.points[i])
        assert seg.max() <= h * (1 + EPS_LENGTH)
        assert len(seg) == math.ceil(e.Length / h - 1e-6)
        assert np.allclose(seg, seg.mean(), rtol=1e-9)  # uniform size: equal spacing


def test_spanning_angle_on_circles(sample_shapes):
    shape = sample_shapes["cylinder"]
    phi = 12.0
    em = EdgeMesh(shape, 100.0, max_spanning_angle=phi)
    circles = 0
    for i, e in enumerate(em.edges):
        if type(e.Curve).__name__ != "Circle":
            continue
        circles += 1
        c = np.array(tuple(e.Curve.Center))
        r = em.points[i] - c
        r /= np.linalg.norm(r, axis=1)[:, None]
        ang = np.degrees(np.arccos(np.clip((r[:-1] * r[1:]).sum(1), -1, 1)))
        # the target chord is CYLINDER_FRACTION x d_phi, d_phi = 2 r sin(phi/2)
        # (eq. 8) being the chord of a phi arc, i.e. the maximum: both the
        # circle and the cylinder's k1 direction bend along the edge only
        want = 2 * math.degrees(math.asin(CYLINDER_FRACTION * math.sin(math.radians(phi) / 2)))
        # chord angle grows with chord length: (1 + EPS_LENGTH) bounds it
        assert ang.max() <= want * (1 + EPS_LENGTH) * (1 + 1e-6)
        assert ang.min() >= 0.8 * want  # not needlessly fine either
        assert ang.max() < phi
        assert segments(em.points[i]).max() <= 2 * e.Curve.Radius * math.sin(math.radians(phi) / 2)
    assert circles == 2


def test_proximity_caps_the_edges_of_narrow_faces():
    """A 60 x 30 x 0.5 plate at size 5: its side faces are 0.5 wide, so
    their long edges get segments of at most PROXIMITY_FACTOR x 0.5 (facing
    nodes then make right triangles of atan(1 / 2.5) = 21.8 degrees); the
    same plate 10 thick keeps segments of 5, and a sliver 0.001 thick (its
    proximity size below min_size) is left alone."""
    for thick, want in ((0.5, PROXIMITY_FACTOR * 0.5), (10.0, 5.0), (0.001, 5.0)):
        em = EdgeMesh(Part.makeBox(60, 30, thick), 5.0, min_size=0.05)
        for i, e in enumerate(em.edges):
            if e.Length < 20:
                continue
            seg = segments(em.points[i])
            assert seg.max() <= want * (1 + EPS_LENGTH), (thick, e.Length, seg.max())
            assert seg.max() >= 0.8 * want, (thick, e.Length, seg.max())


def test_min_size_limits_curvature_refinement(sample_shapes):
    shape = sample_shapes["cylinder"]
    em = EdgeMesh(shape, 100.0, max_spanning_angle=2.0, min_size=0.5)
    for i, e in enumerate(em.edges):
        seg = segments(em.points[i])
        assert np.all(em.sizes[i] >= 0.5 - 1e-12)
        assert seg.min() >= 0.5 * (1 - 1.0 / len(seg)) - 1e-9


def test_boundary_layer_edge_and_grading(sample_shapes):
    shape = sample_shapes["box"]  # 10 x 7 x 5
    g = 1.25
    layer = shape.Edges[0]
    alpha = 0.05
    em = EdgeMesh(shape, 2.0, layer_edges={layer: alpha}, growth_ratio=g)
    k = em.edge_id(layer)
    seg = segments(em.points[k])
    assert seg.max() <= alpha * (1 + EPS_LENGTH) and seg.min() >= alpha * 0.99
    graded = 0
    for i in range(len(em.edges)):
        s = segments(em.points[i])
        ratio = np.maximum(s[1:] / s[:-1], s[:-1] / s[1:])
        assert ratio.max() <= g * (1 + EPS_LENGTH), i
        if i != k and s.min() < 0.5:
            graded += 1
    assert graded == 4  # the four edges meeting the layer edge's two vertices
    # Across vertices: the first segment of a neighbor edge is close to alpha.
    ends = set(em.node_ids[k][[0, -1]].tolist())
    for i in range(len(em.edges)):
        if i == k:
            continue
        s = segments(em.points[i])
        for j, sj in ((0, s[0]), (-1, s[-1])):
            if em.node_ids[i][j] in ends:
                assert sj <= alpha * g * 1.1


def test_layer_edges_by_name_and_id(sample_shapes):
    shape = sample_shapes["box"]
    a = EdgeMesh(shape, 2.0, layer_edges={"Edge3": 0.2})
    b = EdgeMesh(shape, 2.0, layer_edges={a.edge_id(shape.Edges[2]): 0.2})
    k = a.edge_id(shape.Edges[2])
    assert np.array_equal(a.points[k], b.points[k])
    assert segments(a.points[k]).max() <= 0.2 * (1 + EPS_LENGTH)


def test_boundary_sizes_are_mean_adjacent_segment_lengths(sample_shapes):
    for name in ("plate", "sphere", "cone"):
        shape = sample_shapes[name]
        em = EdgeMesh(shape, 0.8, max_spanning_angle=30)
        for d, fb in boundaries(shape, em):
            for lp in fb.loops:
                seg = np.linalg.norm(np.roll(lp.xyz, -1, axis=0) - lp.xyz, axis=1)
                prev = np.roll(seg, 1)
                plain = ~lp.pole & ~np.roll(lp.pole, 1)
                assert np.allclose(lp.sizes[plain], 0.5 * (seg + prev)[plain], rtol=1e-12)
                assert np.all(lp.sizes > 0)
            assert fb.uv.shape[0] == fb.sizes.shape[0] == fb.xyz.shape[0]


def test_sphere_boundary_poles(sample_shapes):
    shape = sample_shapes["sphere"]
    em = EdgeMesh(shape, 0.7)
    d = FaceDomain(shape.Faces[0])
    fb = face_boundary(d, em)
    lp = fb.loops[0]
    assert lp.pole.sum() >= 8  # both poles subdivided in uv
    for flag, a, b, ia, ib in zip(lp.pole, lp.xyz, np.roll(lp.xyz, -1, 0),
                                  lp.node_ids, np.roll(lp.node_ids, -1)):
        if flag:
            assert np.array_equal(a, b) and ia == ib
    # The loop stays counter-clockwise and the poles have distinct uv nodes.
    x, y = lp.uv[:, 0], lp.uv[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0
    assert len(np.unique(np.round(lp.uv, 12), axis=0)) == len(lp.uv)


def test_every_loop_has_at_least_three_nodes(fc):
    # A disk bounded by two half circles, with a size larger than the disk.
    c1 = Part.Edge(Part.ArcOfCircle(Part.Circle(FreeCAD.Vector(), FreeCAD.Vector(0, 0, 1), 1.0),
                                    0.0, math.pi))
    c2 = Part.Edge(Part.ArcOfCircle(Part.Circle(FreeCAD.Vector(), FreeCAD.Vector(0, 0, 1), 1.0),
                                    math.pi, 2 * math.pi))
    face = Part.Face(Part.Wire([c1, c2]))
    em = EdgeMesh(face, 50.0)
    fb = face_boundary(FaceDomain(face), em)
    assert len(fb.loops[0].uv) >= 3


def test_face_list_input_shares_nodes(sample_shapes):
    box = sample_shapes["box"]
    a, b = box.Faces[0], box.Faces[2]
    common = [e for e in a.Edges if any(e.isSame(x) for x in b.Edges)]
    assert len(common) == 1
    em = EdgeMesh([a, b], 1.1)
    assert len(em.edges) == 7
    k = em.edge_id(common[0])
    fa = face_boundary(FaceDomain(a), em)
    fb = face_boundary(FaceDomain(b), em)
    def ids(fbnd):  # both end nodes of every segment on edge k
        return set(np.concatenate([np.r_[lp.node_ids[lp.edge_ids == k],
                                         np.roll(lp.node_ids, -1)[lp.edge_ids == k]]
                                   for lp in fbnd.loops]).tolist())
    ids_a, ids_b = ids(fa), ids(fb)
    assert ids_a == ids_b == set(em.node_ids[k].tolist())


def test_bad_arguments(sample_shapes):
    box = sample_shapes["box"]
    with pytest.raises(ValueError):
        EdgeMesh(box, 0.0)
    with pytest.raises(ValueError):
        EdgeMesh(box, -1.0)
    with pytest.raises(TypeError):
        EdgeMesh(box, "big")
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, min_size=2.0)
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, max_spanning_angle=0)
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, max_spanning_angle=200)
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, growth_ratio=1.0)
    with pytest.raises(ValueError):
        EdgeMesh([], 1.0)
    with pytest.raises(TypeError):
        EdgeMesh(box.Edges[0], 1.0)
    with pytest.raises(TypeError):
        EdgeMesh("Face1", 1.0)
    other = Part.makeBox(1, 1, 1, FreeCAD.Vector(50, 0, 0)).Edges[0]
    with pytest.raises(ValueError, match="not on the given faces"):
        EdgeMesh(box, 1.0, layer_edges={other: 0.1})
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, layer_edges={box.Edges[0]: 0.0})
    with pytest.raises(ValueError):
        EdgeMesh(box, 1.0, layer_edges={"Edge99": 0.1})
    em = EdgeMesh(box.Faces[0], 1.0)
    foreign = [e for e in box.Edges if not any(e.isSame(x) for x in box.Faces[0].Edges)]
    with pytest.raises(ValueError, match="not on the given faces"):
        em.edge_id(foreign[0])
    # A face from another box: its edges are not in this mesh.
    with pytest.raises(ValueError):
        face_boundary(FaceDomain(Part.makeBox(2, 2, 2).Faces[0]), em)


@pytest.mark.parametrize("name", ["cone", "cone_mirrored"])
def test_cone_generatrix_sized_by_the_local_radius_not_the_apex(sample_shapes, name):
    """The seam line of a cone runs from the apex (curvature undefined: OCC
    raises there) to the base.  Its node spacing must follow the surface's
    principal radius along it, rho / cos(alpha) at distance rho from the
    axis, and not take the apex's size over the whole line."""
    shape = sample_shapes[name]  # makeCone(3, 0, 5): base radius 3, height 5
    phi = 20.0
    em = EdgeMesh(shape, 5.0, min_size=0.01, max_spanning_angle=phi)
    cos_a = 5.0 / math.hypot(3.0, 5.0)
    apex = np.array(tuple(shape.Vertexes[0].Point)) if shape.Vertexes[0].Point.z > 2.5 \
        else np.array(tuple(shape.Vertexes[1].Point))
    seams = 0
    for i, e in enumerate(em.edges):
        if type(e.Curve).__name__ not in ("Line", "LineSegment"):
            continue
        seams += 1
        p = em.points[i]
        if np.linalg.norm(p[0] - apex) > np.linalg.norm(p[-1] - apex):
            p = p[::-1]  # apex first
        seg = segments(p)
        r_base = 3.0 / cos_a
        target = CYLINDER_FRACTION * 2 * r_base * math.sin(math.radians(phi) / 2)
        assert target * 0.7 <= seg[-1] <= target * (1 + EPS_LENGTH) * 1.01
        assert seg[0] < 0.25 * seg[-1]
    assert seams == 1



def test_uv_chords_follow_their_edge_near_a_pole(seam_pole_shapes):
    # fuzz seed 426: a sphere-cone boundary crosses the sphere's seam 0.0011
    # from its pole.  The face is meshed between the straight uv chords of
    # its boundary nodes, so the surface point at each chord's midpoint must
    # lie near the edge (oracle: OCC's distance to the 3D edge), within
    # UV_CHORD_DEVIATION of the segment's length.  Sized for the curve alone
    # one segment ran from u = 3.6 to u = 2 pi, its chord's midpoint 0.20
    # off a segment of 0.41 on the far side of the pole, and every
    # triangulation of that uv loop had triangles inverted in world.
    shape = seam_pole_shapes["sphere_cone"]
    h = shape.BoundBox.DiagonalLength / 10
    em = EdgeMesh(shape, h, min_size=h / 100, max_spanning_angle=30)
    checked = 0
    for d, b in boundaries(shape, em):
        if d.evaluator_kind != "sphere":
            continue
        for lp in b.loops:
            uv, xyz = lp.uv, lp.xyz
            nxt = np.roll(np.arange(len(uv)), -1)
            mid = d.xyz(0.5 * (uv + uv[nxt]))
            for i in np.nonzero(~lp.pole)[0]:
                edge = em.edges[lp.edge_ids[i]]
                off = Part.Vertex(FreeCAD.Vector(*mid[i])).distToShape(edge)[0]
                length = float(np.linalg.norm(xyz[nxt[i]] - xyz[i]))
                assert off <= UV_CHORD_DEVIATION * length, (i, uv[i], uv[nxt[i]], off, length)
                checked += 1
    assert checked > 20


def test_spikes_are_cut_only_at_nodes_a_tangent_merge_shared():
    # a loop 0-1-2-1-3 on a square: node 2 is the tip of a back-and-forth
    # spike.  It is cut when EdgeMesh merged it (a zero-width sliver), and
    # kept otherwise: an unrelated loop may legitimately go out and back.
    from sizingwb.cad.edges import _drop_spikes
    d = FaceDomain(Part.makePlane(10, 10).Faces[0], "plane")
    uv = np.array([[0, 0], [5, 0], [5, 3], [5, 0], [10, 0], [10, 10], [0, 10]], float)
    nid = np.array([0, 1, 2, 1, 3, 4, 5])

    def arrays():
        n = len(nid)
        return [uv.copy(), np.column_stack([uv, np.zeros(n)]), nid.copy(), np.arange(n),
                np.zeros(n, bool), np.zeros(n, bool)]

    kept = _drop_spikes(arrays(), d, 1e-6, tips=set())
    assert list(kept[2]) == list(nid)
    cut = _drop_spikes(arrays(), d, 1e-6, tips={2})
    assert list(cut[2]) == [0, 1, 3, 4, 5]
    # the base node keeps the attributes of the segment leaving the spike
    assert cut[3][1] == 3
