"""The measuring code of bench/models.py and bench/spanning_angle.py
(bench/_meshcompare.py) against closed-form oracles: a flat mesh on a plane
face deviates by 0, a coarse polygonal cylinder by R (1 - cos(pi / n)), and
each of its triangles spans 360 / n degrees of normal turn."""

import importlib.util
import math
import os

import numpy as np
import pytest

import FreeCAD
import Part

_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "bench", "_meshcompare.py")


@pytest.fixture(scope="module")
def mc():
    spec = importlib.util.spec_from_file_location("_meshcompare", _PATH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _cylinder_mesh(radius, height, n):
    """Nodes on the cylinder's two rims (n each), quads split in two."""
    th = 2 * math.pi * np.arange(n) / n
    ring = np.column_stack([radius * np.cos(th), radius * np.sin(th)])
    pts = np.vstack([np.column_stack([ring, np.zeros(n)]),
                     np.column_stack([ring, np.full(n, height)])])
    tri = []
    for i in range(n):
        j = (i + 1) % n
        tri += [(i, j, n + i), (j, n + j, n + i)]
    return pts, np.array(tri)


def test_flat_mesh_on_plane_has_zero_deviation(mc):
    face = Part.makePlane(10, 6, FreeCAD.Vector(1, 2, 3))
    rng = np.random.default_rng(1)
    uv = np.vstack([[[0, 0], [10, 0], [10, 6], [0, 6]], rng.random((40, 2)) * [10, 6]])
    pts = np.column_stack([uv[:, 0] + 1, uv[:, 1] + 2, np.full(len(uv), 3.0)])
    from sizingwb.core.delaunay import Delaunay
    tri = np.asarray(Delaunay(uv).triangles)
    res = mc.chordal_deviation([face], pts, tri, np.zeros(len(tri), int), samples=None)
    assert res["n_triangles"] == len(tri) and res["n_points"] == 4 * len(tri)
    assert res["max"] < 1e-9
    # lifted off the plane by 0.25, every sample point is 0.25 away
    lifted = pts + [0, 0, 0.25]
    res = mc.chordal_deviation([face], lifted, tri, np.zeros(len(tri), int), samples=None)
    assert res["max"] == pytest.approx(0.25, abs=1e-9)
    assert res["mean"] == pytest.approx(0.25, abs=1e-9)


@pytest.mark.parametrize("n", [6, 8, 16])
def test_coarse_cylinder_deviation_is_the_sagitta(mc, n):
    radius, height = 2.0, 3.0
    face = Part.makeCylinder(radius, height).Faces[0]
    assert type(face.Surface).__name__ == "Cylinder"
    pts, tri = _cylinder_mesh(radius, height, n)
    res = mc.chordal_deviation([face], pts, tri, np.zeros(len(tri), int), samples=None)
    # the worst points are the rim chords' midpoints: R (1 - cos(pi / n));
    # a centroid (R/3 |2 + e^{i 2pi/n}| from the axis) is closer
    assert res["max"] == pytest.approx(radius * (1 - math.cos(math.pi / n)), rel=1e-9)
    cen = radius - radius / 3 * math.sqrt(5 + 4 * math.cos(2 * math.pi / n))
    assert res["max"] > cen > 0


def test_sampling_is_seeded_and_capped(mc):
    face = Part.makeCylinder(2.0, 3.0).Faces[0]
    pts, tri = _cylinder_mesh(2.0, 3.0, 32)
    a = mc.chordal_deviation([face], pts, tri, np.zeros(len(tri), int), samples=10, seed=3)
    b = mc.chordal_deviation([face], pts, tri, np.zeros(len(tri), int), samples=10, seed=3)
    assert a == b and a["n_triangles"] == 10


def test_unassigned_triangles_are_skipped(mc):
    face = Part.makeCylinder(2.0, 3.0).Faces[0]
    pts, tri = _cylinder_mesh(2.0, 3.0, 8)
    tf = np.zeros(len(tri), int)
    tf[::2] = -1
    res = mc.chordal_deviation([face], pts, tri, tf, samples=None)
    assert res["n_triangles"] == len(tri) // 2


@pytest.mark.parametrize("n", [6, 12])
def test_spanning_angle_of_cylinder_triangles(mc, n):
    face = Part.makeCylinder(2.0, 3.0).Faces[0]
    pts, tri = _cylinder_mesh(2.0, 3.0, n)
    ang = mc.spanning_angles([face], pts, tri, np.zeros(len(tri), int))
    # the normals at a triangle's nodes are radial, 360/n degrees apart at most
    assert np.allclose(ang, 360.0 / n, atol=1e-7)


def test_spanning_angle_on_sphere_poles_is_defined(mc):
    face = Part.makeSphere(1.0).Faces[0]
    # a triangle with a node at the north pole and two on the 80 degree circle
    z = math.cos(math.radians(10))
    r = math.sin(math.radians(10))
    pts = np.array([[0, 0, 1.0], [r, 0, z], [0, r, z]])
    ang = mc.spanning_angles([face], pts, np.array([[0, 1, 2]]), np.zeros(1, int))
    # pole to rim: 10 degrees; rim to rim: angle between (r,0,z) and (0,r,z)
    rim = math.degrees(math.acos(z * z))
    assert ang[0] == pytest.approx(max(10.0, rim), abs=1e-4)


def test_surfaces_match_their_own_faces(mc):
    shape = Part.makeBox(1, 2, 3).fuse(Part.makeCylinder(0.4, 5, FreeCAD.Vector(0.5, 1, 0)))
    faces = shape.Faces
    order = np.random.default_rng(0).permutation(len(faces))
    probes = []
    for j in order:
        f = faces[int(j)]
        # points on the face: its tessellation's largest triangles' centroids
        # put back onto the surface
        pts, tris = f.tessellate(0.05)
        pts = np.array([[p.x, p.y, p.z] for p in pts])
        cen = mc.surface_probes(pts, np.array(tris), np.zeros(len(tris)), [0])[0]
        on = [f.Surface.value(*f.Surface.parameter(FreeCAD.Vector(*c))) for c in cen]
        probes.append(np.array([[p.x, p.y, p.z] for p in on]))
    got = mc.match_surfaces(faces, probes)
    assert got.tolist() == order.tolist()
    # a surface far from every face matches none, one without probes neither
    far = mc.match_surfaces(faces, [probes[0] + 100.0, np.zeros((0, 3))])
    assert far.tolist() == [-1, -1]


def test_probes_are_centroids_of_the_largest_triangles(mc):
    pts = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [5, 5, 0], [5.1, 5, 0], [5, 5.1, 0.0]])
    tri = np.array([[0, 1, 2], [3, 4, 5]])
    got = mc.surface_probes(pts, tri, np.array([7, 7]), [7, 8], k=1)
    assert np.allclose(got[0], [[4 / 3, 4 / 3, 0]]) and got[1].shape == (0, 3)


def test_quality_of_an_equilateral_triangle(mc):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0.5, math.sqrt(3) / 2, 0]])
    q = mc.quality(pts, np.array([[0, 1, 2]]))
    assert q["min_angle"] == pytest.approx(60.0)
    assert q["pct_below_20"] == 0.0 and q["mean_gamma"] == pytest.approx(1.0)
    pts[2] = [0.5, 0.05, 0]
    q = mc.quality(pts, np.array([[0, 1, 2]]))
    assert q["pct_below_20"] == pytest.approx(100.0 * 2 / 3)
