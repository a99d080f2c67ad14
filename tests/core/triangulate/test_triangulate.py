"""Validity, quality and termination of the frontal-Delaunay triangulator.

Quality is measured on world triangles (analytic xyz maps inside the tests),
validity with independent uv computations (shoelace areas, edge counts,
Euler characteristic of the uv disc and of the closed surfaces after gluing
the seams in world space).
"""

import dataclasses
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import cases  # noqa: E402

from sizingwb.core import quality as Q  # noqa: E402
from sizingwb.core.triangulate import (  # noqa: E402
    BoundaryRecoveryError, Domain, triangulate)


# ------------------------------------------------------------------ helpers
def uv_areas(uv, tri):
    a, b, c = uv[tri[:, 0]], uv[tri[:, 1]], uv[tri[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) -
                  (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def shoelace(loop):
    x, y = loop[:, 0], loop[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def assert_valid(res, loops):
    """No inverted/overlapping triangle, boundary kept, edges used right."""
    uv, tri = res.uv, res.triangles
    nodes = np.concatenate(loops)
    nb = len(nodes)
    assert res.n_boundary == nb
    assert np.array_equal(uv[:nb], nodes), "boundary nodes changed"
    assert tri.min() >= 0 and tri.max() < len(uv)
    assert np.all(np.isin(np.arange(len(uv)), tri)), "unused vertex"
    ar = uv_areas(uv, tri)
    assert ar.min() > 0.0, f"inverted/degenerate uv triangle: {ar.min()}"
    polygon_area = sum(shoelace(lp) for lp in loops)
    assert ar.sum() == pytest.approx(polygon_area, rel=1e-9, abs=1e-12)
    # boundary segments exactly once, all other edges exactly twice
    seg = []
    off = 0
    for lp in loops:
        k = len(lp)
        seg += [tuple(sorted((off + j, off + (j + 1) % k))) for j in range(k)]
        off += k
    edges, counts = Q.edge_use_counts(tri)
    use = {tuple(e): c for e, c in zip(edges.tolist(), counts.tolist())}
    for s in seg:
        assert use.get(s) == 1, f"boundary segment {s} used {use.get(s)} times"
    segset = set(seg)
    assert all(c == 2 for e, c in use.items() if e not in segset)
    assert Q.is_consistently_oriented(tri)
    # a disc with h holes has Euler characteristic 1 - h
    assert Q.euler_characteristic(tri, len(uv)) == 1 - (len(loops) - 1)


def world_quality(surface, domain, res, exclude=None):
    xyz = surface.xyz(res.uv)
    target = lambda mid: np.array([domain.size(float(u), float(v)) for u, v in mid])
    return Q.report(xyz, res.triangles, target=target, uv=res.uv, exclude=exclude)


def pole_triangles(domain, tri, n):
    polev = np.zeros(n, dtype=bool)
    off = 0
    for lp, m in zip(domain.loops, domain.pole_segments):
        k = len(lp)
        for j in np.nonzero(m)[0]:
            polev[off + j] = polev[off + (j + 1) % k] = True
        off += k
    return polev[tri].sum(axis=1) >= 2


def glue(xyz, tri, tol):
    """Merge world-coincident vertices (seams, poles); returns the triangles
    with degenerate ones (repeated vertex) removed, and the vertex count."""
    key = np.round(xyz / tol).astype(np.int64)
    _, inv = np.unique(key, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    t = inv[tri]
    ok = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    return t[ok], int(inv.max()) + 1, ok


def assert_targets(rep, name):
    msg = (f"{name}: min angle >= 20 on {rep['frac_min_angle_ok']:.4f}, mean "
           f"gamma {rep['gamma']['mean']:.3f}, size ok {rep['frac_size_ok']:.3f}, "
           f"worst min angle {rep['min_angle']['min']:.1f} deg at "
           f"{rep['min_angle']['worst'][:3]}")
    print(msg)
    assert rep["frac_min_angle_ok"] >= 0.995, msg
    assert rep["gamma"]["mean"] >= 0.90, msg
    assert rep["frac_size_ok"] >= 0.90, msg


# ------------------------------------------------------------ analytic cases
def test_plate_with_holes():
    s, d, _ = cases.plate_with_holes()
    res = triangulate(d)
    assert_valid(res, d.loops)
    assert_targets(world_quality(s, d, res), "plate")


def test_cylinder_closes_across_seam():
    s, d, _ = cases.cylinder_domain()
    res = triangulate(d)
    assert_valid(res, d.loops)
    assert_targets(world_quality(s, d, res), "cylinder")
    t, nv, _ = glue(s.xyz(res.uv), res.triangles, 1e-9)
    assert len(t) == len(res.triangles)
    # glued along the seam: an annulus (two boundary circles), chi = 0
    assert Q.euler_characteristic(t, nv) == 0
    edges, counts = Q.edge_use_counts(t)
    assert np.all(counts <= 2) and Q.is_consistently_oriented(t)


def gamma_by_angles(x, tri):
    """Radius ratio 2 r / R of world triangles from their angles,
    8 sin(A/2) sin(B/2) sin(C/2) (independent of ``quality``)."""
    p = x[tri]
    g = np.ones(len(tri))
    for i in range(3):
        e1 = p[:, (i + 1) % 3] - p[:, i]
        e2 = p[:, (i + 2) % 3] - p[:, i]
        c = np.einsum("ij,ij->i", e1, e2) / (np.linalg.norm(e1, axis=1) *
                                              np.linalg.norm(e2, axis=1))
        g *= 2.0 * np.sin(0.5 * np.arccos(np.clip(c, -1.0, 1.0)))
    return g


@pytest.mark.parametrize("seam_first", [True, False])
def test_lattice_grows_from_the_seam(seam_first):
    """A cylinder whose circumference holds exactly 96 lattice columns
    (2 pi r = 96 * sqrt(3)/2 * h) and whose seam holds 20 segments of h:
    grown from the seam, the equilateral lattice meets itself across the
    seam without a defect, so every triangle more than 2.5 h from the two
    circles is nearly equilateral (gamma > 0.99); the defects lie along the
    circles. Grown from the circles as well (seam_first=False), the rows
    meet the seam's nodes out of step and the seam band has defects."""
    h = 0.15
    r = 96 * math.sqrt(3.0) / 2.0 * h / (2.0 * math.pi)
    s, d, _ = cases.cylinder_domain(r=r, height=3.0, h=lambda u, v: h)
    res = triangulate(d, seam_first=seam_first)  # forced: this seam is short
    assert_valid(res, d.loops)
    g = gamma_by_angles(s.xyz(res.uv), res.triangles)
    c = res.uv[res.triangles].mean(axis=1)
    away = np.minimum(c[:, 1], 3.0 - c[:, 1]) > 2.5 * h
    seam_band = away & (r * np.minimum(c[:, 0], 2 * np.pi - c[:, 0]) < 3 * h)
    assert seam_band.sum() > 100
    if seam_first:
        assert g[away].min() > 0.99, (np.sum(g[away] <= 0.99), g[away].min())
    else:
        assert g[seam_band].min() < 0.99


def test_seam_first_is_chosen_where_it_pays():
    """seam_first="auto" (the default) on two cylinders of the same
    circumference: on the short one (seam 3, circles 2 x 12.5) the lattice
    grown from the circles is better, on the tall one (seam 12) the one grown
    from the seam; auto must come within 0.0005 of the better of the two
    forced orders in mean gamma on both."""
    h = 0.15
    r = 96 * math.sqrt(3.0) / 2.0 * h / (2.0 * math.pi)
    for height in (3.0, 12.0):
        s, d, _ = cases.cylinder_domain(r=r, height=height, h=lambda u, v: h)
        mean = {}
        for mode in (True, False, "auto"):
            res = triangulate(d, seam_first=mode)
            mean[mode] = gamma_by_angles(s.xyz(res.uv), res.triangles).mean()
        print("height %g: mean gamma %s" % (height, mean))
        assert mean["auto"] >= max(mean[True], mean[False]) - 5e-4, (height, mean)
        assert abs(mean[True] - mean[False]) > 1e-3, "both orders alike: no choice tested"


def test_torus_is_closed_after_gluing():
    s, d, _ = cases.torus_domain()
    res = triangulate(d)
    assert_valid(res, d.loops)
    assert_targets(world_quality(s, d, res), "torus")
    t, nv, _ = glue(s.xyz(res.uv), res.triangles, 1e-9)
    assert Q.is_watertight(t) and Q.is_consistently_oriented(t)
    assert Q.euler_characteristic(t, nv) == 0


def test_sphere_with_poles():
    s, d, _ = cases.sphere_domain()
    res = triangulate(d)
    assert_valid(res, d.loops)
    xyz = s.xyz(res.uv)
    pole = pole_triangles(d, res.triangles, len(res.uv))
    # exactly one zero-area world triangle per pole segment, no more
    n_pole_segments = int(sum(m.sum() for m in d.pole_segments))
    assert pole.sum() == n_pole_segments
    world_area = 0.5 * np.linalg.norm(np.cross(
        xyz[res.triangles[:, 1]] - xyz[res.triangles[:, 0]],
        xyz[res.triangles[:, 2]] - xyz[res.triangles[:, 0]]), axis=1)
    assert np.sum(world_area < 1e-12) == n_pole_segments
    assert_targets(world_quality(s, d, res, exclude=pole), "sphere")
    t, nv, ok = glue(xyz, res.triangles, 1e-9)
    assert len(t) == len(res.triangles) - n_pole_segments
    assert Q.is_watertight(t) and Q.is_consistently_oriented(t)
    assert Q.euler_characteristic(t, nv) == 2
    # the closed world mesh encloses nearly the ball's volume
    p = xyz[res.triangles[ok]]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0
    assert vol == pytest.approx(4.0 / 3.0 * math.pi, rel=0.02)


def test_warped_metric():
    s, d, _ = cases.warped_domain()
    res = triangulate(d)
    assert_valid(res, d.loops)
    rep = world_quality(s, d, res)
    assert_targets(rep, "warped")


def test_uniform_size_on_an_unevenly_parametrised_plane_gives_one_lattice():
    """A uniform size on a flat face: away from the boundary the elements
    are (nearly) equilateral in world everywhere, not a patchwork of
    lattices out of step (which placement in the edge's metric alone leaves
    where the metric varies)."""
    s, d, _ = cases.uneven_plane_domain(h=0.04)
    res = triangulate(d, optimise=False)
    assert_valid(res, d.loops)
    xyz = s.xyz(res.uv)
    g = Q.radius_ratio(xyz, res.triangles)
    c = res.uv[res.triangles].mean(axis=1)
    inner = (c.min(axis=1) > 0.15) & (c.max(axis=1) < 0.85)
    assert inner.sum() > 1000
    good = float(np.mean(g[inner] > 0.99))
    print(f"uneven plane: {good:.3f} of the interior elements with gamma > 0.99")
    assert good >= 0.98
    # the same with the optimiser and without the world correction
    res = triangulate(d)
    assert_valid(res, d.loops)
    assert_targets(world_quality(s, d, res), "uneven plane")
    old = triangulate(d, world_apex=False, optimise=False)
    g0 = Q.radius_ratio(s.xyz(old.uv), old.triangles)
    c0 = old.uv[old.triangles].mean(axis=1)
    inner0 = (c0.min(axis=1) > 0.15) & (c0.max(axis=1) < 0.85)
    assert float(np.mean(g0[inner0] > 0.99)) < good


def edge_ratios(surface, domain, res):
    """World length / size at the uv midpoint, per unique edge."""
    xyz = surface.xyz(res.uv)
    e = Q.unique_edges(res.triangles)
    mid = 0.5 * (res.uv[e[:, 0]] + res.uv[e[:, 1]])
    target = np.array([domain.size(float(u), float(v)) for u, v in mid])
    return np.linalg.norm(xyz[e[:, 0]] - xyz[e[:, 1]], axis=1) / target


@pytest.mark.parametrize("name", ["plate_with_holes", "warped_domain"])
def test_optimiser_keeps_edges_in_the_size_band(name):
    """Swaps and smoothing improve shape without pushing edges out of
    [0.7, 1.4] x the size: no more short edges than the front left, and
    fewer long ones."""
    s, d = getattr(cases, name)()[:2]
    raw = edge_ratios(s, d, triangulate(d, optimise=False))
    res = triangulate(d)
    assert_valid(res, d.loops)
    opt = edge_ratios(s, d, res)
    print(f"{name}: short {np.sum(raw < 0.7)} -> {np.sum(opt < 0.7)}, "
          f"long {np.sum(raw > 1.4)} -> {np.sum(opt > 1.4)}")
    assert np.sum(opt < 0.7) <= np.sum(raw < 0.7)
    assert np.sum(opt > 1.4) <= np.sum(raw > 1.4)


@pytest.mark.parametrize("h", [0.07, 0.05])
def test_no_long_edges_on_a_square(h):
    """Uniform size on a square: no edge longer than 1.4 x the size, in
    particular none across a corner (an element spanning two corner
    segments has a sqrt(2) x longer third edge: it is split)."""
    s = cases.plane()
    size = lambda u, v: h
    outer = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], size, s.xyz)
    d = Domain([outer], size, xyz=s.xyz)
    res = triangulate(d)
    assert_valid(res, d.loops)
    r = edge_ratios(s, d, res)
    print(f"square h={h}: edge/size in [{r.min():.3f}, {r.max():.3f}], "
          f"{res.stats['splits']} splits")
    assert r.max() <= 1.4 and r.min() >= 0.7
    assert_targets(world_quality(s, d, res), f"square h={h}")


def test_metric_matters_on_the_cylinder():
    """Oracle for the metric: meshing the same cylinder with the identity
    metric (wrong) gives world triangles stretched by r = 2."""
    s, d, _ = cases.cylinder_domain()
    wrong = Domain(d.loops, d.size, metric=None)
    res = triangulate(wrong, optimise=False)
    rep = world_quality(s, d, res)
    assert rep["gamma"]["mean"] < 0.8


def test_strongly_graded_boundary_layer():
    """h = alpha + v doubles per element: the first row sits at alpha and
    every row above follows the growing target (it is not a copy of the
    finer row below)."""
    alpha = 0.001
    s, d, _, h = cases.graded_domain(alpha=alpha, hmax=200 * alpha)
    res = triangulate(d)
    assert_valid(res, d.loops)
    uv, tri = res.uv, res.triangles
    e = Q.unique_edges(tri)
    mid = 0.5 * (uv[e[:, 0]] + uv[e[:, 1]])
    length = np.linalg.norm(uv[e[:, 0]] - uv[e[:, 1]], axis=1)
    ratio = length / np.array([h(a, b) for a, b in mid.tolist()])
    wall = mid[:, 1] < 0.5 * alpha
    assert wall.sum() > 500
    med = float(np.median(length[wall]))
    print(f"graded: median edge on the fine boundary {med / alpha:.3f} alpha")
    assert abs(med / alpha - 1.0) <= 0.25
    near = mid[:, 1] < 4 * alpha
    med = float(np.median(ratio[near]))
    print(f"graded: median length/target below 4 alpha {med:.3f}")
    assert abs(med - 1.0) <= 0.25
    conform = float(np.mean((ratio >= 0.7) & (ratio <= 1.4)))
    print(f"graded: {conform:.3f} of edges within [0.7, 1.4] of the target")
    assert conform >= 0.9
    # and the coarse side is reached: sizes grow to the large size
    far = mid[:, 1] > 0.6
    assert np.median(length[far]) > 0.5 * 200 * alpha


def test_graded_boundary_layer_has_no_angle_under_20():
    """Size alpha + v (growth 2 per element) from 0.001 to 0.2: every
    element keeps its smallest angle at 20 degrees or more, also where a row
    meets one twice as fine (the optimiser's pattern search on the worst
    elements lifts what ideal-point smoothing cannot)."""
    s, d, _, _ = cases.graded_domain(alpha=0.001, hmax=0.2)
    res = triangulate(d)
    assert_valid(res, d.loops)
    rep = Q.report(s.xyz(res.uv), res.triangles)
    print(f"graded: min angle {rep['min_angle']['min']:.2f} deg, "
          f"{res.stats['worst_moves']} worst-element moves")
    assert rep["min_angle"]["min"] >= 20.0


# ------------------------------------------- narrow small-size regions (issue 11)
COARSE, SMALL = 0.2, 0.02


def step_disk_domain(centre, diameter, sites):
    """Unit square, size SMALL inside a disk, COARSE outside (a step: no
    trace of the disk outside it); ``sites``: the disk's centre is given as
    a sizing vertex, as a background mesh gives its vertices."""
    cu, cv = centre
    r = 0.5 * diameter
    size = lambda u, v: SMALL if math.hypot(u - cu, v - cv) < r else COARSE
    sq = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], lambda u, v: COARSE,
                            cases.plane().xyz)
    return Domain([sq], size, size_sites=np.array([[cu, cv, SMALL]]) if sites else None)


def longest_edge_at(res, p):
    """Longest uv edge of a triangle whose closure contains the point p."""
    uv, tri = res.uv, res.triangles
    a, b, c = (uv[tri[:, k]] for k in range(3))

    def side(o, x):
        return (x[:, 0] - o[:, 0]) * (p[1] - o[:, 1]) - (x[:, 1] - o[:, 1]) * (p[0] - o[:, 0])
    k = np.nonzero((side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0))[0][0]
    q = uv[tri[k]]
    return max(np.linalg.norm(q[i] - q[(i + 1) % 3]) for i in range(3))


def resolved(diameter, sites, n=12, seed=11, **options):
    """How many of n disks (random centres) end with the triangle at the
    disk's centre no longer than 2 SMALL (a missed disk: about 10 SMALL)."""
    centres = np.random.default_rng(seed).uniform(0.2, 0.8, (n, 2))
    ok = 0
    for c in centres:
        res = triangulate(step_disk_domain(c, diameter * COARSE, sites), **options)
        assert_valid(res, [res.uv[:res.n_boundary]])
        ok += longest_edge_at(res, c) <= 2.0 * SMALL
    return ok


def test_sizing_vertices_the_queries_follow_change_nothing():
    """Sizing vertices whose size the sampled queries already see within a
    factor 2 (a natural-neighbor field near its vertices) leave the mesh
    exactly as without them; sizing vertices asking for a quarter of it
    refine the mesh around them."""
    h = 0.05
    sq = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], lambda u, v: h,
                            cases.plane().xyz)
    pts = np.random.default_rng(2).uniform(0.1, 0.9, (40, 2))

    def run(factor):
        sites = None if factor is None else np.column_stack([pts, np.full(40, factor * h)])
        return triangulate(Domain([sq], lambda u, v: h, size_sites=sites))

    plain = run(None)
    near = run(0.6)
    np.testing.assert_array_equal(near.uv, plain.uv)
    np.testing.assert_array_equal(near.triangles, plain.triangles)
    far = run(0.25)
    assert len(far.triangles) > 1.5 * len(plain.triangles)
    assert_valid(far, [sq])


# ------------------------------------- the paper's measures for small sizes
# ("Additional Measures": fronts sorted by size in bins, smallest first;
# sizes asked at the vertices and the centroid of the proposed element).
# Each test below fails when its measure alone is taken out of the front
# (issue 11 lists the mutations tried).

def plane_report(res, size):
    xyz = cases.plane().xyz(res.uv)
    target = lambda mid: np.array([size(float(u), float(v)) for u, v in mid])
    return Q.report(xyz, res.triangles, target=target, uv=res.uv)


def test_centroid_query_finds_a_small_disk_between_the_sampled_points():
    """A step sizing function (SMALL in a disk of 0.8 x the coarse size,
    COARSE outside) has no trace outside the disk: the vertices of a
    coarse element miss it, its centroid does not.  All 30 disks are
    resolved (without the centroid query at acceptance 13, without it in
    the new element's size 22)."""
    assert resolved(0.8, sites=False, n=30) == 30


def test_new_point_query_sizes_the_elements_around_an_interior_point_source():
    """A small size around an interior point, far from the coarse boundary:
    the front's new points, asked for their size, find it and the elements
    follow the sizing function (edges within [0.7, 1.4] x target: 98.6 %;
    without the new-point query 96.5 %)."""
    c = (0.43, 0.57)

    def spot(u, v):
        return min(0.2, 0.01 + 0.5 * math.hypot(u - c[0], v - c[1]))

    sq = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], lambda u, v: 0.2,
                            cases.plane().xyz)
    d = Domain([sq], spot)
    res = triangulate(d)
    assert_valid(res, [sq])
    uv, tri = res.uv, res.triangles
    e = Q.unique_edges(tri)
    mid = 0.5 * (uv[e[:, 0]] + uv[e[:, 1]])
    length = np.linalg.norm(uv[e[:, 0]] - uv[e[:, 1]], axis=1)
    r = np.hypot(mid[:, 0] - c[0], mid[:, 1] - c[1])
    near = r < 0.02
    assert near.sum() >= 6
    assert np.median(length[near]) < 0.025
    rep = plane_report(res, spot)
    assert_targets(rep, "point source")
    assert rep["frac_size_ok"] >= 0.975, rep["frac_size_ok"]


def test_vertex_sizes_grade_the_elements_away_from_a_fine_hole():
    """A fine hole (size 0.005) in a coarse square (0.2), the size growing
    linearly away from the hole: the new element's size blends the front
    edge's end sizes with the sizes ahead, so elements grow smoothly and
    stay well shaped (mean gamma 0.952; sized by the points ahead alone,
    0.938)."""
    def size(u, v):
        return min(0.2, 0.005 + 0.3 * max(0.0, math.hypot(u - 0.5, v - 0.5) - 0.05))

    pl = cases.plane()
    outer = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], size, pl.xyz)
    hole = cases.circle_loop(0.5, 0.5, 0.05, size, clockwise=True)
    res = triangulate(Domain([outer, hole], size))
    assert_valid(res, [outer, hole])
    rep = plane_report(res, size)
    assert rep["frac_min_angle_ok"] >= 0.995
    assert rep["frac_size_ok"] >= 0.98, rep["frac_size_ok"]
    assert rep["gamma"]["mean"] >= 0.945, rep["gamma"]["mean"]


def test_fronts_in_size_bins_smallest_first():
    """A finely divided boundary (0.004) around a coarse interior (0.3):
    with the fronts in size bins, smallest first, the fine boundary's rows
    are all made before any coarse front moves, and the size grades out
    (every angle >= 20 degrees, mean gamma 0.78).  In one bin, ordered by
    ratio alone, the coarse fronts run first and leave slivers against the
    fine rows (77 % of the triangles >= 20 degrees, gamma 0.63)."""
    pl = cases.plane().xyz
    loop = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], lambda u, v: 0.004, pl)
    res = triangulate(Domain([loop], lambda u, v: 0.3))
    assert_valid(res, [loop])
    mn, _ = Q.min_max_angles(res.uv, res.triangles)
    gamma = Q.radius_ratio(cases.plane().xyz(res.uv), res.triangles)
    assert np.mean(mn >= 20.0) >= 0.99, np.mean(mn >= 20.0)
    assert gamma.mean() >= 0.75, gamma.mean()


@pytest.mark.parametrize("diameter", [0.5, 0.25])
@pytest.mark.parametrize("stage", ["all", "front", "final pass"])
def test_a_sizing_vertex_inside_a_triangle_is_never_missed(diameter, stage):
    """A small-size disk narrower than the surrounding elements (diameter
    0.5 and 0.25 of the coarse size, bench/narrow_size.py measures 30
    centres): the sampled queries (edge ends, new point, centroid) miss it
    more often than not, but a sizing vertex at its centre is tested before
    any triangle containing it is accepted, so every disk is resolved.
    Each stage does it alone: the front (no optimiser, no final pass) and
    the final pass (a front that accepts triangles 50x too large)."""
    options = {"all": {}, "front": {"optimise": False, "final_limit": None},
               "final pass": {"limit": 50.0}}[stage]
    assert resolved(diameter, sites=True, **options) == 12
    # the sampled queries alone (no sizing vertex) miss most of the 0.25 disks
    if diameter == 0.25 and stage == "all":
        assert resolved(diameter, sites=False) <= 3


# ----------------------------------------------------------------- nasty input
SQ = np.array([(0, 0), (1, 0), (1, 1), (0, 1)], float)


@pytest.mark.parametrize("name", ["coarse_boundary", "fine_boundary", "sliver_rect",
                                  "sliver_triangle", "hole_near_outer",
                                  "concave_comb"])
def test_nasty_inputs_terminate_valid(name):
    pl = cases.plane().xyz
    if name == "coarse_boundary":
        loops, size = [SQ], (lambda u, v: 0.02)
    elif name == "fine_boundary":
        loops = [cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)],
                                    lambda u, v: 0.004, pl)]
        size = lambda u, v: 0.3
    elif name == "sliver_rect":
        loops = [cases.polygon_loop([(0, 0), (1, 0), (1, 0.01), (0, 0.01)],
                                    lambda u, v: 0.05, pl)]
        size = lambda u, v: 0.05
    elif name == "sliver_triangle":
        loops, size = [np.array([(0, 0), (1, 0), (1, 0.002)])], (lambda u, v: 0.01)
    elif name == "hole_near_outer":
        outer = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)],
                                   lambda u, v: 0.05, pl)
        hole = cases.circle_loop(0.5, 0.2 + 1e-4, 0.2, lambda u, v: 0.05,
                                 clockwise=True)
        loops, size = [outer, hole], (lambda u, v: 0.05)
    else:
        # comb: many thin teeth, coarse interior size
        pts = [(0.0, 0.0), (1.0, 0.0)]
        x = 1.0
        for i in range(10):
            pts += [(x, 1.0), (x - 0.05, 1.0), (x - 0.05, 0.1), (x - 0.1, 0.1)]
            x -= 0.1
        loops, size = [np.array(pts)], (lambda u, v: 0.07)
    d = Domain(loops, size)
    res = triangulate(d)
    assert_valid(res, d.loops)
    if name == "coarse_boundary":
        # the interior is refined even though the boundary is not
        assert len(res.triangles) > 1000
    if name == "fine_boundary":
        # graded from the boundary: the interior is not a fan of slivers
        mn, _ = Q.min_max_angles(res.uv, res.triangles)
        assert np.mean(mn >= 20.0) > 0.9


def test_max_points_caps_the_work():
    res = triangulate(Domain([SQ], lambda u, v: 0.01), max_points=50)
    assert_valid(res, [SQ])
    assert res.stats["inserted"] <= 50


# ------------------------------------------------------------------ bad input
def test_bad_input_raises():
    size = lambda u, v: 0.1
    with pytest.raises(ValueError):
        triangulate(Domain([SQ[::-1]], size))           # outer clockwise
    hole = np.array([(0.2, 0.2), (0.4, 0.2), (0.4, 0.4), (0.2, 0.4)])
    with pytest.raises(ValueError):
        triangulate(Domain([SQ, hole], size))           # hole counter-clockwise
    with pytest.raises(ValueError):
        triangulate(Domain([np.array([(0, 0), (1, 0), (1, 0), (0, 1)], float)], size))
    with pytest.raises(TypeError):
        triangulate(Domain([SQ], 0.1))
    with pytest.raises(ValueError):
        triangulate(Domain([SQ], lambda u, v: 0.0))
    with pytest.raises(ValueError):
        triangulate(Domain([SQ], lambda u, v: float("nan")))
    with pytest.raises(ValueError):
        triangulate(Domain([np.zeros((2, 2))], size))
    with pytest.raises(ValueError):
        triangulate(Domain([SQ], size, pole_segments=[[True]]))
    with pytest.raises(ValueError, match="seam_segments"):
        triangulate(Domain([SQ], size, seam_segments=[[True, False]]))
    with pytest.raises(ValueError, match="seam_first"):
        triangulate(Domain([SQ], size), seam_first="yes")
    with pytest.raises(TypeError):
        triangulate("not a domain")


def test_crossing_loops_raise():
    size = lambda u, v: 0.2
    # hole sticking out through the outer loop
    hole = np.array([(0.5, 0.5), (0.5, 1.5), (0.7, 1.5), (0.7, 0.5)])
    with pytest.raises(BoundaryRecoveryError):
        triangulate(Domain([SQ, hole], size))
    # a hole node lying exactly on an outer segment
    hole = np.array([(0.5, 0.0), (0.4, 0.3), (0.6, 0.3)])
    with pytest.raises(ValueError):
        triangulate(Domain([SQ, hole], size))


def test_collinear_boundary_nodes_on_grid_lines():
    """Square hole aligned with the outer square and nodes on one grid:
    many exactly collinear and cocircular nodes (exact predicates)."""
    g = np.linspace(0, 1, 11)
    outer = np.concatenate([np.column_stack([g[:-1], 0 * g[:-1]]),
                            np.column_stack([0 * g[:-1] + 1, g[:-1]]),
                            np.column_stack([g[:0:-1], 0 * g[:-1] + 1]),
                            np.column_stack([0 * g[:-1], g[:0:-1]])])
    hole = np.array([(0.3, 0.3), (0.3, 0.7), (0.7, 0.7), (0.7, 0.3)])
    d = Domain([outer, hole], lambda u, v: 0.1)
    res = triangulate(d)
    assert_valid(res, d.loops)


def _world_circumradius_ratio(xyz, tri, h):
    """sqrt(3) R / h per world triangle (1 for the equilateral of size h)."""
    p = xyz[tri]
    a = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    b = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    c = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return math.sqrt(3.0) * a * b * c / (4.0 * area) / h


def test_final_pass_bounds_circumradii_on_the_sphere():
    """After the front and the smoothing, no world triangle is left with a
    circumradius above final_limit times the target's equilateral (poles
    included, where uv circumcenters mean nothing); without the pass the
    frontal closure and the smoothing can leave larger ones."""
    gained = False
    for h in (0.12, 0.2, 0.3):
        s, d, _ = cases.sphere_domain(h=lambda u, v: h)
        ratio = {}
        for final in (1.3, None):
            res = triangulate(d, final_limit=final)
            assert_valid(res, d.loops)
            pole = pole_triangles(d, res.triangles, len(res.uv))
            ratio[final] = _world_circumradius_ratio(s.xyz(res.uv), res.triangles[~pole], h)
        print("sphere h=%g: max circumradius ratio %.3f with the final pass, %.3f without"
              % (h, ratio[1.3].max(), ratio[None].max()))
        assert ratio[1.3].max() <= 1.3 * 1.02
        gained |= ratio[None].max() > 1.3 * 1.02
    assert gained, "no case needed the pass: the test no longer shows what it checks"


def test_metric_grid_reads_the_tensor_grid_callable_when_given():
    # a surface that evaluates grid lines at once passes grid=; the samples
    # must come from it (in numpy.meshgrid(us, vs) order), not from metric.
    # Oracle: a bilinear form, reproduced exactly by the bilinear read.
    from sizingwb.core.triangulate.metricfield import MetricGrid

    def form(u, v):
        return np.column_stack([1.0 + u, 0.1 * u * v, 2.0 + v])

    def grid(us, vs):
        uu, vv = np.meshgrid(us, vs)
        return form(uu.ravel(), vv.ravel())

    def wrong(uv):
        return np.tile([5.0, 0.0, 5.0], (len(uv), 1))

    mg = MetricGrid(wrong, (0.0, 2.0, 0.0, 1.0), n=9, grid=grid)
    rng = np.random.default_rng(4)
    uv = rng.uniform([0, 0], [2, 1], (50, 2))
    got = np.array([mg.at(u, v) for u, v in uv])
    # bilinear E and G are exact; F = 0.1 u v is bilinear too
    assert np.allclose(got, form(uv[:, 0], uv[:, 1]), atol=1e-12)
    with pytest.raises(ValueError):
        MetricGrid(wrong, (0.0, 2.0, 0.0, 1.0), n=9, grid=lambda us, vs: np.ones((3, 3)))


def test_the_optimiser_asks_normal_at_for_single_points():
    """With a scalar ``normal_at`` beside the batched ``normal``, the
    optimiser's single trial positions go to the scalar one and the batch
    is never called with one row; with the same values the mesh is the
    same as with ``normal`` alone (which then gets those single rows)."""
    s, d, _ = cases.sphere_domain()
    rows, at = [], []

    def normal(uv):        # the unit sphere: the outward normal is the point
        rows.append(len(uv))
        return s.xyz(np.asarray(uv, dtype=float))

    def normal_at(u, v):
        at.append((u, v))
        return tuple(s.xyz(np.array([[u, v]], dtype=float))[0])

    plain = triangulate(dataclasses.replace(d, normal=normal))
    assert 1 in rows and not at
    rows.clear()
    fast = triangulate(dataclasses.replace(d, normal=normal, normal_at=normal_at))
    assert at and 1 not in rows
    np.testing.assert_array_equal(fast.uv, plain.uv)
    np.testing.assert_array_equal(fast.triangles, plain.triangles)


def _record_site_walks(monkeypatch):
    """Record the point locations of the final pass's check of the sizing
    vertices: a list with one list per run of the check, of ((x, y), what
    TriMesh.locate returned)."""
    from sizingwb.core.triangulate import frontal, kernel
    runs = []
    inside_check = [False]
    real_locate = kernel.TriMesh.locate
    real_check = frontal.FrontalMesher._refine_sites

    def locate(self, x, y, *a, **k):
        r = real_locate(self, x, y, *a, **k)
        if inside_check[0]:
            runs[-1].append(((x, y), r))
        return r

    def check(self, *a, **k):
        inside_check[0] = True
        runs.append([])
        try:
            return real_check(self, *a, **k)
        finally:
            inside_check[0] = False

    monkeypatch.setattr(kernel.TriMesh, "locate", locate)
    monkeypatch.setattr(frontal.FrontalMesher, "_refine_sites", check)
    return runs


def test_the_final_pass_walks_to_no_sizing_vertex_on_the_boundary(monkeypatch):
    """The final pass's check of the sizing vertices skips those at
    boundary nodes (never strictly inside a triangle): on a plate with two
    holes whose sizing vertices are every loop node plus an interior grid,
    no walk of that check targets a loop node, it still walks to every
    interior vertex, and the mesh is the one the check gives with no
    vertex skipped (the skip changes no decision)."""
    from sizingwb.core.triangulate import frontal
    _, d, _ = cases.plate_with_holes()
    nodes = np.concatenate(d.loops)
    inner = np.array([(u, v) for u in (0.15, 0.95, 1.05, 1.85) for v in (0.15, 0.5, 0.85)])
    uv = np.vstack([nodes, inner])
    sites = np.column_stack([uv, [d.size(u, v) for u, v in uv]])
    d = dataclasses.replace(d, size_sites=sites)
    loop_nodes = {(float(u), float(v)) for u, v in nodes}
    runs = _record_site_walks(monkeypatch)
    res = triangulate(d, limit=50.0)
    assert_valid(res, d.loops)
    walked = {p for run in runs for p, _ in run}
    assert walked and not loop_nodes & walked
    assert {(float(u), float(v)) for u, v in inner} <= walked
    monkeypatch.setattr(frontal.FrontalMesher, "_boundary_uv", lambda self: set())
    runs.clear()
    plain = triangulate(d, limit=50.0)
    assert loop_nodes & {p for run in runs for p, _ in run}
    np.testing.assert_array_equal(plain.uv, res.uv)
    np.testing.assert_array_equal(plain.triangles, res.triangles)


def test_the_final_pass_walks_once_to_each_sizing_vertex_across_holes(monkeypatch):
    """The final pass's check of the sizing vertices walks once to each
    vertex off the boundary, also when the way from the last one crosses a
    hole (the walk crosses constrained edges; it used to stop there and
    restart from random triangles), and every walk ends in a triangle that
    holds its vertex."""
    _, d, _ = cases.plate_with_holes()
    inner = np.array([(u, v) for u in (0.15, 0.95, 1.05, 1.85) for v in (0.15, 0.5, 0.85)])
    sites = np.column_stack([inner, [d.size(u, v) for u, v in inner]])
    d = dataclasses.replace(d, size_sites=sites)
    walks = _record_site_walks(monkeypatch)
    res = triangulate(d, limit=50.0)
    assert_valid(res, d.loops)
    want = sorted((float(u), float(v)) for u, v in inner)
    assert walks
    for one in walks:               # each run of the check
        assert sorted(p for p, _ in one) == want
        assert all(code >= 0 for _, (_, code) in one)


def _interior_edges(res):
    """(k, 2) vertex pairs of the edges that are not boundary segments (the
    boundary nodes come first, in loop order, so a segment joins two of
    them; any other edge between two boundary nodes is a chord, kept)."""
    t = res.triangles
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    e, count = np.unique(e, axis=0, return_counts=True)
    return e[count == 2]


def _cylinder_normal(uv):
    """The exact unit normal of cases.cylinder (any radius): (cos u, sin u, 0)."""
    uv = np.asarray(uv, dtype=float)
    return np.column_stack([np.cos(uv[:, 0]), np.sin(uv[:, 0]), 0 * uv[:, 0]])


def _cylinder_at(fraction, phi, r=2.0):
    """(surface, domain, h): cases.cylinder_domain of radius r, 4 high, at
    the uniform size h = fraction x d_phi (eq. 8), with its exact normals."""
    h = fraction * 2 * r * math.sin(math.radians(phi) / 2)
    s, d, _ = cases.cylinder_domain(r=r, height=4.0, h=lambda u, v: h)
    return s, dataclasses.replace(d, normal=_cylinder_normal), h


@pytest.mark.parametrize("phi", [20.0, 15.0, 30.0])
def test_the_final_pass_splits_edges_that_span_more_than_phi(phi):
    """With ``max_spanning_angle`` phi, no interior edge longer than its
    target size spans more than phi (the angle between the exact normals
    of a cylinder at its ends, (cos u, sin u, 0), computed here), at a
    size below d_phi (eq. 8) where the triangulator's edge spread still
    leaves some edges above phi without the check."""
    s, d, h = _cylinder_at(0.9, phi)
    spans, lengths, counts = {}, {}, {}
    for on in (True, False):
        dom = dataclasses.replace(d, max_spanning_angle=phi if on else None)
        res = triangulate(dom)
        assert_valid(res, dom.loops)
        e = _interior_edges(res)
        n = _cylinder_normal(res.uv)
        spans[on] = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[e[:, 0]], n[e[:, 1]]),
                                                 -1.0, 1.0)))
        xyz = s.xyz(res.uv)
        lengths[on] = np.linalg.norm(xyz[e[:, 0]] - xyz[e[:, 1]], axis=1)
        counts[on] = len(res.triangles)
        if on:
            assert res.stats.get("spanning_splits", 0) > 0
    bad = (spans[True] > phi) & (lengths[True] > h)
    print("phi %g h %g: %d triangles (%d without), %d of %d edges above phi (%d without),"
          " max %.2f deg (%.2f without)" % (
              phi, h, counts[True], counts[False], np.sum(spans[True] > phi), len(spans[True]),
              np.sum(spans[False] > phi), spans[True].max(), spans[False].max()))
    assert not bad.any(), np.c_[spans[True][bad], lengths[True][bad]]
    assert np.sum((spans[False] > phi) & (lengths[False] > h)) > 0, \
        "no edge above phi without the check: the case shows nothing"
    assert counts[True] <= 1.1 * counts[False]


def test_max_spanning_angle_and_min_size_are_checked():
    for bad in (0.0, 180.0, -5.0, float("nan")):
        s, d, _ = cases.cylinder_domain()
        d.max_spanning_angle = bad
        with pytest.raises(ValueError, match="max_spanning_angle"):
            d.check()
    s, d, _ = cases.cylinder_domain()
    d.max_spanning_angle = "wide"
    with pytest.raises(TypeError, match="max_spanning_angle"):
        d.check()
    s, d, _ = cases.cylinder_domain()
    d.max_spanning_angle = 20
    d.check()
    assert d.max_spanning_angle == 20.0
    for bad, err in ((-1.0, ValueError), (float("inf"), ValueError), ("small", TypeError)):
        s, d, _ = cases.cylinder_domain()
        d.min_size = bad
        with pytest.raises(err, match="min_size"):
            d.check()


def test_the_spanning_check_leaves_edges_whose_size_asks_for_more_than_d_phi():
    """Where the sizing function asks for 2.5 d_phi (eq. 8; a min_size or a
    size set on purpose above the curvature's), the check splits nothing:
    the mesh is the one without it, although most edges span more than
    phi (normals of the cylinder computed here)."""
    phi = 20.0
    s, d, h = _cylinder_at(2.5, phi)
    on = triangulate(dataclasses.replace(d, max_spanning_angle=phi))
    off = triangulate(d)
    e = _interior_edges(off)
    n = _cylinder_normal(off.uv)
    span = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[e[:, 0]], n[e[:, 1]]), -1, 1)))
    assert np.mean(span > phi) > 0.5
    assert on.stats.get("spanning_splits", 0) == 0
    assert np.array_equal(on.triangles, off.triangles) and np.array_equal(on.uv, off.uv)


def test_the_spanning_check_splits_no_edge_shorter_than_twice_min_size():
    """The sizing function's floor (``min_size``) wins over phi: at 0.9
    d_phi, where the check splits edges without a floor (the test above),
    a floor just over half the longest interior edge (so no edge is twice
    it) leaves the mesh as it is without the check."""
    phi = 20.0
    s, d, h = _cylinder_at(0.9, phi)
    off = triangulate(d)
    e = _interior_edges(off)
    xyz = s.xyz(off.uv)
    ln = np.linalg.norm(xyz[e[:, 0]] - xyz[e[:, 1]], axis=1)
    free = triangulate(dataclasses.replace(d, max_spanning_angle=phi))
    assert free.stats.get("spanning_splits", 0) > 0
    high = triangulate(dataclasses.replace(d, max_spanning_angle=phi, min_size=0.51 * ln.max()))
    assert high.stats.get("spanning_splits", 0) == 0
    assert np.array_equal(high.triangles, off.triangles) and np.array_equal(high.uv, off.uv)
