"""Curvature sizing vertices (paper eq. 8-9, quadtree) on analytic surfaces.

The oracle is the surface's true smallest radius of curvature, known in
closed form for each test surface, and eq. 8: d = 2 r sin(phi / 2), the
maximum size, of which the sizing function targets a fraction set by the
principal curvature ratio (TARGET_FRACTION on spheres, CYLINDER_FRACTION
on cylinders).
"""

import math

import numpy as np
import pytest

from sizingwb.core.background import BackgroundMesh
from sizingwb.core.sources import (Surface, add_curvature_vertices, plan_curvature,
                                   radius_from_normals, spanning_angle_size)
from sizingwb.core.sources.curvature import (CYLINDER_FRACTION, TARGET_FRACTION,
                                             anisotropic_fraction, curvature_ratio,
                                             curvature_target, grid_shape)

import sources_surfaces as ss


def background_with_boundary(bounds, size, n=12):
    """Boundary vertices on the uv rectangle, all with the (large) ``size``."""
    u0, u1, v0, v1 = bounds
    loop, _ = ss.rectangle_loop(u0, u1, v0, v1, n, n)
    bg = BackgroundMesh(bounds)
    for u, v in loop:
        bg.add_vertex(u, v, size)
    return bg


def interior_probes(bounds, margin=0.25, n=3000, seed=3):
    u0, u1, v0, v1 = bounds
    rng = np.random.default_rng(seed)
    du, dv = margin * (u1 - u0), margin * (v1 - v0)
    return np.column_stack([rng.uniform(u0 + du, u1 - du, n), rng.uniform(v0 + dv, v1 - dv, n)])


def _torus_ratio(big_r, r):
    """|k2| / |k1| on the torus (R, r) at tube angle v (closed form): the
    tube's 1 / r and the parallel's cos v / (R + r cos v) (Meusnier)."""
    def ratio(uv):
        v = uv[:, 1]
        a, b = np.full(len(v), 1.0 / r), np.abs(np.cos(v) / (big_r + r * np.cos(v)))
        return np.minimum(a, b) / np.maximum(a, b)
    return ratio


@pytest.mark.parametrize("name, surface, bounds, phi, radius, ratio", [
    ("sphere r=2", ss.sphere(2.0), (0.0, 2.5, -1.0, 1.0), 10.0, 2.0, lambda uv: 1.0),
    ("cylinder r=1.5", ss.cylinder(1.5), (0.0, 3.0, 0.0, 4.0), 10.0, 1.5, lambda uv: 0.0),
    # torus R=3, r=1: the tube radius is the smaller principal radius everywhere
    ("torus 3,1", ss.torus(3.0, 1.0), (0.0, 2.0, 0.0, 2 * math.pi), 15.0, 1.0,
     _torus_ratio(3.0, 1.0)),
    ("torus 3,1 inner half", ss.torus(3.0, 1.0), (0.0, 2.0, 0.5 * math.pi, 1.5 * math.pi),
     20.0, 1.0, _torus_ratio(3.0, 1.0)),
])
def test_size_follows_the_spanning_angle(name, surface, bounds, phi, radius, ratio):
    """Interior sizes = anisotropic_fraction(|k2| / |k1|) x d_phi (eq. 8),
    both from closed forms: TARGET_FRACTION on the sphere, CYLINDER_FRACTION
    on the cylinder, between on the torus."""
    d_phi = 2.0 * radius * math.sin(math.radians(phi) / 2.0)
    assert curvature_target(radius, phi) == pytest.approx(TARGET_FRACTION * d_phi)
    assert curvature_target(radius, phi, 0.0) == pytest.approx(CYLINDER_FRACTION * d_phi)
    bg = background_with_boundary(bounds, 4.0 * d_phi)
    rep = add_curvature_vertices(bg, surface, phi)
    q = interior_probes(bounds)
    frac = TARGET_FRACTION + (CYLINDER_FRACTION - TARGET_FRACTION) * (1.0 - np.asarray(
        ratio(q), dtype=float))
    target = frac * d_phi
    s = bg.sizes_at(q)
    rel = s / target - 1.0
    print("%s: %s; target %.4f..%.4f, error %.2e..%.2e" % (
        name, rep.summary(), np.min(target), np.max(target), rel.min(), rel.max()))
    assert np.all(np.abs(rel) <= 0.03)
    assert rep.inserted > 0
    assert np.all(bg.sizes[bg.sources == "curvature"] <= 4.0 * d_phi)


def test_leaf_ratio_is_the_principal_curvature_ratio():
    """The quadtree's discrete shape operator gives |k2| / |k1| = 1 on a
    sphere, 0 on a cylinder and the closed form on a torus."""
    for surface, bounds, want in (
            (ss.sphere(2.0), (0.0, 2.5, -1.0, 1.0), lambda uv: np.ones(len(uv))),
            (ss.cylinder(1.5), (0.0, 3.0, 0.0, 4.0), lambda uv: np.zeros(len(uv))),
            (ss.torus(3.0, 1.0), (0.0, 2.0, 0.0, 2 * math.pi), _torus_ratio(3.0, 1.0))):
        p = plan_curvature(surface, bounds, 15.0)
        assert np.abs(p.ratio - want(p.centroid)).max() <= 0.03


def test_fraction_rule():
    assert anisotropic_fraction(1.0) == pytest.approx(TARGET_FRACTION)
    assert anisotropic_fraction(0.0) == pytest.approx(CYLINDER_FRACTION)
    assert anisotropic_fraction(np.nan) == pytest.approx(TARGET_FRACTION)
    assert TARGET_FRACTION < anisotropic_fraction(0.5) < CYLINDER_FRACTION
    assert curvature_ratio(-2.0, 1.0) == pytest.approx(0.5)
    assert curvature_ratio(0.0, 0.0) == 1.0


def test_fat_torus_inner_equator_uses_the_parallel_radius():
    """R = 1.6, r = 1: at the inner equator the circle around the axis
    (radius R - r = 0.6) is tighter than the tube.  The smallest principal
    radius there is |R + r cos v| / |cos v| (Meusnier), varying with v."""
    big_r, r, phi = 1.6, 1.0, 15.0
    bounds = (0.0, 1.5, math.pi - 0.6, math.pi + 0.6)
    bg = background_with_boundary(bounds, 1.0)
    add_curvature_vertices(bg, ss.torus(big_r, r), phi)
    q = interior_probes(bounds, margin=0.25)
    v = q[:, 1]
    rho = np.minimum(r, np.abs(big_r + r * np.cos(v)) / np.abs(np.cos(v)))
    target = curvature_target(rho, phi, _torus_ratio(big_r, r)(q))
    rel = bg.sizes_at(q) / target - 1.0
    print("fat torus: error %.3f..%.3f" % (rel.min(), rel.max()))
    # leaves take the tighter of their corner rows, so sizes err small
    assert rel.max() <= 0.03 and rel.min() >= -0.08


@pytest.mark.parametrize("surface", [ss.plane(), ss.plane(3.0, 0.5)])
def test_plane_gets_no_curvature_vertices(surface):
    bounds = (0.0, 2.0, 0.0, 3.0)
    bg = background_with_boundary(bounds, 0.3)
    before = len(bg)
    rep = add_curvature_vertices(bg, surface, 10.0)
    assert rep.inserted == 0 and len(bg) == before
    assert not np.any(bg.sources == "curvature")
    assert np.all(np.isinf(rep.plan.d_phi))
    assert rep.plan.depth.max() == 0     # nothing split
    assert np.all(np.isfinite(rep.size[rep.plan.inside]))


@pytest.mark.parametrize("phi", [0.0, 180.0, -5.0, 200.0, math.nan, math.inf])
def test_phi_outside_0_180_raises(phi):
    bg = background_with_boundary((0, 1, 0, 1), 0.3)
    with pytest.raises(ValueError):
        add_curvature_vertices(bg, ss.sphere(1.0), phi)
    with pytest.raises(ValueError):
        spanning_angle_size(1.0, phi)


def test_bad_arguments_raise():
    bg = BackgroundMesh((0, 1, 0, 1))
    with pytest.raises(ValueError):      # no boundary vertices yet
        add_curvature_vertices(bg, ss.sphere(1.0), 10.0)
    with pytest.raises(TypeError):
        plan_curvature(ss.sphere(1.0), (0, 1, 0, 1), "ten")
    with pytest.raises(TypeError):
        plan_curvature(object(), (0, 1, 0, 1), 10.0)
    with pytest.raises(ValueError):
        plan_curvature(ss.sphere(1.0), (0, 1, 0, 1), 10.0, min_size=-1.0)
    with pytest.raises(ValueError):
        plan_curvature(ss.sphere(1.0), (0, 1, 0, 1), 10.0, grid=(11, 3))
    with pytest.raises(ValueError):
        plan_curvature(ss.sphere(1.0), (1, 0, 0, 1), 10.0)


def test_eq9_is_exact_on_a_circle():
    """Points on a circle of radius rho, angle t apart: chord 2 rho sin(t/2),
    normals t apart; eq. 9 gives rho back, eq. 8 the chord for phi = t."""
    rho = 1.7
    t = np.radians([1.0, 10.0, 45.0, 90.0, 170.0])
    r = radius_from_normals(2 * rho * np.sin(t / 2), np.cos(t))
    assert np.allclose(r, rho)
    assert np.isinf(radius_from_normals(1.0, 1.0))
    assert spanning_angle_size(rho, 30.0) == pytest.approx(2 * rho * math.sin(math.radians(15)))


def test_split_rule_and_batched_normals():
    calls = []
    sph = ss.sphere(1.0)

    def normal(uv):
        calls.append(len(uv))
        return sph.normal(uv)
    surface = Surface(sph.xyz, normal, sph.metric)
    phi = 8.0
    plan = plan_curvature(surface, (0.0, 2.0, -1.0, 1.0), phi, max_depth=5)
    # one batched normal evaluation per quadtree level
    assert len(calls) == plan.normal_calls == plan.depth.max() + 1
    # every leaf spans at most phi, since none hit the depth limit
    assert plan.depth.max() < 5
    assert np.all(plan.angle <= math.radians(phi) + 1e-12)
    assert plan.depth.max() >= 1    # the root cells spanned more than phi


def test_min_size_and_max_depth_limit_the_quadtree():
    bounds = (0.0, 2.0, -1.0, 1.0)
    deep = plan_curvature(ss.sphere(1.0), bounds, 2.0, max_depth=3)
    assert deep.depth.max() == 3
    assert np.any(deep.angle > math.radians(2.0))     # stopped by the depth limit
    min_size = 0.1
    sph = ss.sphere(1.0)
    limited = plan_curvature(sph, bounds, 2.0, max_depth=6, min_size=min_size)
    assert limited.depth.max() < 6
    assert np.any(limited.angle > math.radians(2.0))  # stopped by min_size
    # a cell is split only when its longest side is >= 2 min_size, so every
    # child's longest side (a chord, at least half its parent's) >= min_size
    nu, nv = limited.grid
    half = 0.5 * np.column_stack([2.0 / (nu - 1), 2.0 / (nv - 1)]) / 2.0 ** limited.depth[:, None]
    c = limited.centroid
    corners = [c + half * sgn for sgn in ([-1, -1], [1, -1], [1, 1], [-1, 1])]
    p = [sph.xyz(k) for k in corners]
    side = np.max([np.linalg.norm(p[i] - p[(i + 1) % 4], axis=1) for i in range(4)], axis=0)
    assert np.all(side[limited.depth >= 1] >= min_size * (1 - 1e-9))
    assert len(limited.depth) < len(plan_curvature(sph, bounds, 2.0, max_depth=6).depth)


def test_grid_follows_the_world_aspect():
    # cylinder r = 2, u range 1 (world 2), v range 10: 1:5
    assert grid_shape(ss.cylinder(2.0), (0.0, 1.0, 0.0, 10.0)) == (2, 10)
    assert grid_shape(ss.cylinder(2.0), (0.0, 5.0, 0.0, 10.0)) == (10, 10)
    # stretched plane: u range 1 at scale 3 vs v range 1 at scale 1
    n, m = grid_shape(ss.plane(3.0, 1.0), (0.0, 1.0, 0.0, 1.0))
    assert (n, m) == (10, 3)


def test_inside_mask_trims_the_candidates():
    bounds = (0.0, 2.0, -1.0, 1.0)
    bg = background_with_boundary(bounds, 1.0)

    def inside(uv):
        return np.hypot(uv[:, 0] - 1.0, uv[:, 1]) < 0.6
    rep = add_curvature_vertices(bg, ss.sphere(1.0), 10.0, inside=inside)
    pts = bg.points[bg.sources == "curvature"]
    assert len(pts) > 0 and np.all(inside(pts))
    assert rep.proposed == int(rep.plan.inside.sum()) < len(rep.plan.inside)


def test_candidate_size_is_min_of_d_phi_and_the_size_before():
    """A boundary smaller than the curvature target: every candidate keeps
    the size from before, nothing larger than TARGET_FRACTION * d_phi or
    than the size before is proposed, and the epsilon filter (not a skip:
    every leaf is tried) inserts nothing, since the proposals restate the
    current sizing function."""
    bounds = (0.0, 2.5, -1.0, 1.0)
    d_phi = 2.0 * 2.0 * math.sin(math.radians(5.0))
    small = 0.5 * TARGET_FRACTION * d_phi
    bg = background_with_boundary(bounds, small)
    rep = add_curvature_vertices(bg, ss.sphere(2.0), 10.0)
    ok = rep.plan.inside
    assert ok.sum() > 20
    assert np.allclose(rep.plan.d_phi[ok], d_phi, rtol=0.02)
    assert np.all(rep.size[ok] <= TARGET_FRACTION * rep.plan.d_phi[ok] * (1 + 1e-12))
    assert np.allclose(rep.size[ok], small, rtol=1e-12)
    assert rep.inserted == 0
    np.testing.assert_allclose(bg.sizes_at(interior_probes(bounds)), small, rtol=1e-12)


def _figure9(epsilon):
    from sizingwb.core.sources.examples import figure9_background
    return figure9_background(phi_deg=15.0, max_depth=4, epsilon=epsilon,
                              return_report=True)


def _replay(bg, rep, epsilon):
    """The paper's filter, replayed independently of add_curvature_vertices:
    from the background mesh before curvature, every leaf inside proposes
    its reported size, in increasing size, and goes in when would_change
    says so (plain add_vertex, no reused cavity).  Returns the mask of
    inserted leaves and the replayed mesh."""
    ref = BackgroundMesh(bg.bounds)
    keep = bg.sources[4:] != "curvature"
    for (u, v), s in zip(bg.points[4:][keep], bg.sizes[4:][keep]):
        ref.add_vertex(u, v, s)
    ids = np.nonzero(rep.plan.inside & np.isfinite(rep.size))[0]
    ids = ids[np.argsort(rep.size[ids], kind="stable")]
    mask = np.zeros(len(rep.plan.centroid), dtype=bool)
    for i in ids:
        u, v = rep.plan.centroid[i]
        if ref.would_change(u, v, rep.size[i], epsilon):
            ref.add_vertex(u, v, rep.size[i], source="curvature")
            mask[i] = True
    return mask, ref


@pytest.mark.parametrize("epsilon", [0.05, 0.0])
def test_every_leaf_is_judged_by_the_epsilon_filter(epsilon):
    """Paper: every quadtree leaf proposes min(d_phi, d_before) at its
    centroid and goes in when it changes the local size by more than
    epsilon, also the leaves where curvature does not bind (their proposal
    is d_before: they put back the size a smaller neighbor spread over
    them).  Figure 9 bump, phi = 15 degrees, max depth 4: 206 of 582 leaves
    do not bind."""
    bg, rep = _figure9(epsilon)
    p = rep.plan
    before = BackgroundMesh(bg.bounds)
    keep = bg.sources[4:] != "curvature"
    for (u, v), s in zip(bg.points[4:][keep], bg.sizes[4:][keep]):
        before.add_vertex(u, v, s)
    d_before = before.sizes_at(p.centroid)
    free = p.inside & (TARGET_FRACTION * p.d_phi >= d_before)
    assert free.sum() > 100
    np.testing.assert_allclose(rep.size[free], d_before[free], rtol=1e-12)
    # some leaves that do not bind went in (restoring d_before)
    assert (rep.inserted_mask & free).sum() > 0
    mask, ref = _replay(bg, rep, epsilon)
    np.testing.assert_array_equal(rep.inserted_mask, mask)
    q = np.random.default_rng(5).random((2000, 2))
    np.testing.assert_allclose(bg.sizes_at(q), ref.sizes_at(q), rtol=1e-9)
    # the flat part keeps its size: at nearly every free leaf the final
    # sizing function is within epsilon (+ 2 %) of d_before (with the free
    # leaves skipped, 73 of the 206 were more than 5 % off)
    off = np.abs(bg.sizes_at(p.centroid[free]) / d_before[free] - 1.0) > epsilon + 0.02
    assert off.sum() <= 0.02 * free.sum(), off.sum()


def test_epsilon_zero_inserts_more_and_follows_the_proposals_closer():
    """epsilon = 0 inserts every proposal that changes the size at all;
    0.05 (the paper's) inserts fewer, and where it refused, the sizing
    function is within 5 % of the proposal at the time it was judged."""
    bg0, rep0 = _figure9(0.0)
    bg5, rep5 = _figure9(0.05)
    assert rep5.inserted < 0.8 * rep0.inserted
    assert len(bg5) < len(bg0)
    # both honor the curvature target where it binds (within epsilon + a
    # margin for later, larger neighbors), the finer filter more closely
    p = rep0.plan
    bind = p.inside & (rep0.size < TARGET_FRACTION * p.d_phi * (1 + 1e-12)) \
        & np.isfinite(rep0.size)
    e0 = np.abs(bg0.sizes_at(p.centroid[bind]) / rep0.size[bind] - 1.0)
    e5 = np.abs(bg5.sizes_at(p.centroid[bind]) / rep5.size[bind] - 1.0)
    assert np.median(e0) < np.median(e5)
    assert np.median(e5) <= 0.05


def test_no_size_below_min_size_at_a_cone_apex():
    """Near a cone's apex the curvature radius goes to 0 and so would
    d_phi: every proposal is held at min_size, and the sizing function
    (a convex combination of vertex sizes) stays >= min_size and > 0."""
    bounds = (0.0, 2 * math.pi, 1e-6, 1.0)
    bg = background_with_boundary(bounds, 0.2)
    min_size = 0.01
    rep = add_curvature_vertices(bg, ss.cone(0.5), 20.0, min_size=min_size)
    ok = np.isfinite(rep.size)
    assert ok.sum() > 0 and rep.inserted > 0
    # the spanning angle alone asks for less than min_size near the apex
    assert np.nanmin(TARGET_FRACTION * rep.plan.d_phi[rep.plan.inside]) < min_size
    assert rep.size[ok].min() >= min_size
    h = bg.sizes_at(interior_probes(bounds, margin=0.0))
    assert np.all(h >= min_size * (1 - 1e-9)), h.min()


def _strip_with_a_fine_side(bounds, fine, coarse):
    """Boundary of the uv rectangle: the bottom side (v = v0) every ``fine``
    with size ``fine``, the other sides every ``coarse`` with ``coarse``."""
    u0, u1, v0, v1 = bounds
    bg = BackgroundMesh(bounds)
    for u in np.arange(u0, u1 + 1e-9, fine):
        bg.add_vertex(u, v0, fine)
    for v in np.arange(v0 + coarse, v1 + 1e-9, coarse):
        bg.add_vertex(u0, v, coarse)
        bg.add_vertex(u1, v, coarse)
    for u in np.arange(u0 + coarse, u1 - 1e-9, coarse):
        bg.add_vertex(u, v1, coarse)
    return bg


def _graded_strip(grading):
    bounds = (0.0, 40.0, 0.0, 20.0)
    bg = _strip_with_a_fine_side(bounds, 0.2, 2.0)
    add_curvature_vertices(bg, ss.plane(), 20.0, grading=grading, max_size=2.0)
    rng = np.random.default_rng(1)
    far = np.column_stack([rng.uniform(4, 36, 400), rng.uniform(12, 18, 400)])
    near = np.column_stack([rng.uniform(4, 36, 400), rng.uniform(0.5, 5, 400)])
    return bg.sizes_at(far), bg.sizes_at(near), near


def test_grading_bounds_how_far_a_small_boundary_size_spreads():
    """A 40 x 20 plane whose bottom side is sized 0.2 and the rest 2: with
    grading g the interior takes back the size 2 where the cone 0.2 + lip y
    (lip = 2 (g - 1) / (g + 1), the edges' rule) reaches it, and near the
    fine side stays close to that cone; the paper's rule (grading None)
    lets the small size spread over the whole face."""
    g = 1.25
    lip = 2.0 * (g - 1.0) / (g + 1.0)
    s_far, s_near, near = _graded_strip(g)
    print("far min %.3f max %.3f; near over the cone max %.3f" % (
        s_far.min(), s_far.max(), (s_near / (0.2 + lip * near[:, 1])).max()))
    assert s_far.min() >= 0.9 * 2.0 and s_far.max() <= 2.0 * 1.01
    # the leaves sit at their cells' centroids (2.2 apart here): between
    # them and the fine row the interpolation runs up to ~20 % over the cone
    assert np.all(s_near <= 1.25 * (0.2 + lip * near[:, 1]))
    s_far, _, _ = _graded_strip(None)
    print("no grading: far min %.3f median %.3f" % (s_far.min(), np.median(s_far)))
    assert s_far.min() < 0.9 * 2.0


def test_graded_size_is_the_cone_over_the_sizing_vertices():
    from sizingwb.core.sources.curvature import graded_size
    bg = BackgroundMesh((0.0, 10.0, 0.0, 10.0))
    bg.add_vertex(2.0, 3.0, 0.5)
    bg.add_vertex(8.0, 8.0, 1.0)
    q = np.array([[2.0, 3.0], [5.0, 7.0], [8.0, 8.0], [9.5, 0.5]])
    want = np.minimum(0.5 + 0.3 * np.hypot(q[:, 0] - 2.0, q[:, 1] - 3.0),
                      1.0 + 0.3 * np.hypot(q[:, 0] - 8.0, q[:, 1] - 8.0))
    np.testing.assert_allclose(graded_size(bg, ss.plane(), q, 0.3), want, rtol=1e-12)
    np.testing.assert_allclose(graded_size(bg, ss.plane(), q, 0.3, cap=0.9),
                               np.minimum(want, 0.9), rtol=1e-12)


def test_few_leaves_take_scalar_sizes_before(monkeypatch):
    """With fewer than BATCH_MIN leaves inside the face, the sizes before
    come from scalar queries (no batched query at all), and the same
    leaves go in as on the batched route, with the same sizes to rounding."""
    import sizingwb.core.background as Bmod
    bounds = (0.0, 1.2, -0.6, 0.6)
    d_phi = 2.0 * 2.0 * math.sin(math.radians(10.0) / 2.0)

    def build():
        bg = background_with_boundary(bounds, 4.0 * d_phi, n=6)
        return bg, add_curvature_vertices(bg, ss.sphere(2.0), 10.0, max_depth=2, grid=(2, 2))

    calls = []
    real = Bmod.BackgroundMesh.sizes_at
    monkeypatch.setattr(Bmod.BackgroundMesh, "sizes_at",
                        lambda self, *a, **k: calls.append(len(a[0])) or real(self, *a, **k))
    bg, rep = build()
    assert 0 < rep.proposed < Bmod.BATCH_MIN and rep.inserted > 0
    assert calls == []
    monkeypatch.setattr(Bmod, "BATCH_MIN", 1)
    bg2, rep2 = build()
    assert calls and calls[0] == rep2.proposed
    np.testing.assert_array_equal(rep.inserted_mask, rep2.inserted_mask)
    np.testing.assert_array_equal(bg.points, bg2.points)
    np.testing.assert_allclose(bg.sizes[4:], bg2.sizes[4:], rtol=1e-12)
