"""Boundary-layer sizing vertices (paper eq. 6-7) on analytic surfaces.

Oracles are computed here independently: geometric sums for the parameter
conversion, 3D point-to-polyline distances and finely sampled arc lengths
for the placement, and the linear ramp alpha -> d_t for the size profile.
"""

import math

import numpy as np
import pytest

from sizingwb.core.background import BackgroundMesh
from sizingwb.core.sources import (BoundaryLayer, LayerEdge, add_boundary_layers,
                                   insert_boundary_vertices, plan_boundary_layers,
                                   plane_surface, transition_thickness)

import sources_surfaces as ss


def dist_to_polyline(p, poly):
    """Independent brute-force 3D distance from points p to a fine polyline."""
    out = np.empty(len(p))
    a, b = poly[:-1], poly[1:]
    ab = b - a
    for i, q in enumerate(p):
        t = np.clip(((q - a) * ab).sum(1) / (ab * ab).sum(1), 0, 1)
        out[i] = np.linalg.norm(a + t[:, None] * ab - q, axis=1).min()
    return out


# ---------------------------------------------------------------- parameters
def test_layers_and_growth_convert_to_beta_and_chi():
    alpha, d_t = 0.01, 1.28          # d_t = alpha * 2**7
    a, beta, chi = BoundaryLayer(alpha, layers=5, growth=2.0).resolve(d_t)
    assert a == alpha
    assert beta == pytest.approx(sum(alpha for _ in range(5)))
    # exact power: the transition holds the elements alpha, 2 alpha, ... 64 alpha
    assert chi == pytest.approx(sum(alpha * 2.0 ** k for k in range(7)), rel=1e-12)


@pytest.mark.parametrize("alpha, g, d_t", [(0.01, 1.3, 1.0), (0.2, 1.15, 3.7), (1e-3, 2.0, 0.2)])
def test_transition_brackets_the_element_sum(alpha, g, d_t):
    chi = transition_thickness(alpha, g, d_t)
    # march elements of growing size until reaching d_t
    sizes = []
    s = alpha
    while s < d_t:
        sizes.append(s)
        s *= g
    assert sum(sizes[:-1]) <= chi <= sum(sizes) + 1e-12
    # elements laid through the linear ramp grow by exactly g
    x, d = 0.0, alpha
    ratios = []
    while x + d < chi:
        x += d
        d_next = alpha + (d_t - alpha) * x / chi
        ratios.append(d_next / d)
        d = d_next
    assert np.allclose(ratios, g)


def test_no_transition_when_interior_is_not_larger():
    assert transition_thickness(0.5, 2.0, 0.3) == 0.0


@pytest.mark.parametrize("kw", [
    dict(first_size=0.0, layers=5, growth=2.0),
    dict(first_size=-1.0, layers=5, growth=2.0),
    dict(first_size=math.nan, layers=5, growth=2.0),
    dict(first_size=0.1, layers=5, growth=1.0),
    dict(first_size=0.1, layers=5, growth=0.8),
    dict(first_size=0.1, layers=0, growth=2.0),
    dict(first_size=0.1, layers=2.5, growth=2.0),
    dict(first_size=0.1, thickness=0.0, growth=2.0),
    dict(first_size=0.1, thickness=-0.1, transition=1.0),
    dict(first_size=0.1, thickness=0.5, transition=0.0),
    dict(first_size=0.1, thickness=0.5, layers=5, growth=2.0),
    dict(first_size=0.1, transition=1.0),
    dict(first_size=0.1, thickness=0.5, transition=1.0, growth=2.0),
    dict(first_size=0.1, thickness=0.5),
])
def test_bad_layer_parameters_raise(kw):
    with pytest.raises(ValueError):
        BoundaryLayer(**kw)


def test_bad_call_arguments_raise():
    loop, bottom = ss.rectangle_loop(0, 1, 0, 1, 10, 10)
    s = plane_surface()
    layer = BoundaryLayer(0.01, layers=3, growth=1.5)
    bg = BackgroundMesh((0, 1, 0, 1))
    with pytest.raises(ValueError):   # no boundary vertices yet
        add_boundary_layers(bg, s, [loop], [LayerEdge(0, bottom, layer)])
    insert_boundary_vertices(bg, s, [loop])
    with pytest.raises(ValueError):
        add_boundary_layers(bg, s, [loop], [LayerEdge(0, bottom, layer)], d_global=0.0)
    with pytest.raises(ValueError):
        add_boundary_layers(bg, s, [loop], [LayerEdge(3, bottom, layer)])
    with pytest.raises(ValueError):
        add_boundary_layers(bg, s, [loop], [LayerEdge(0, [999], layer)])
    with pytest.raises(ValueError):
        add_boundary_layers(bg, s, [loop], [LayerEdge(0, bottom, layer)], epsilon=1.5)
    with pytest.raises(ValueError):
        add_boundary_layers(bg, s, [loop[:2]], [LayerEdge(0, [0], layer)])
    with pytest.raises(TypeError):
        add_boundary_layers(bg, s, [loop], [(0, bottom, layer)])
    with pytest.raises(TypeError):
        LayerEdge(0, bottom, {"alpha": 0.1})
    with pytest.raises(ValueError):   # everything is a layer and no d_global
        plan_boundary_layers(s, [loop], [LayerEdge(0, None, layer)])


def test_default_d_t_is_the_mean_non_layer_interval():
    loop, bottom = ss.rectangle_loop(0, 3, 0, 1, 60, 4, 7)
    seg = np.linalg.norm(np.roll(loop, -1, axis=0) - loop, axis=1)
    expected = seg[len(bottom):].mean()
    plan = plan_boundary_layers(plane_surface(), [loop],
                                [LayerEdge(0, bottom, BoundaryLayer(0.05, layers=2, growth=1.5))])
    assert plan.d_t == pytest.approx(expected)


# ---------------------------------------------------------------- placement
def _left_edge_layer(n_side, n_other, box):
    """A CCW rectangle whose left side (u = u0, travelled downwards) is the
    layer edge; returns (loop, layer segment indices)."""
    u0, u1, v0, v1 = box
    loop, _ = ss.rectangle_loop(u0, u1, v0, v1, n_other, n_side)
    k = len(loop)
    return loop, np.arange(k - n_side, k)


@pytest.mark.parametrize("radius", [2.5, 0.7])
def test_cylinder_distances_are_world_lengths(radius):
    surf = ss.cylinder(radius)
    box = (0.0, 2.0, 0.0, 1.0)
    loop, segs = _left_edge_layer(40, 20, box)
    beta, chi = 0.1, 0.25
    layer = BoundaryLayer(0.02, thickness=beta, transition=chi)
    plan = plan_boundary_layers(surf, [loop], [LayerEdge(0, segs, layer)], d_global=0.3,
                                bounds=box, every_node=True)
    edge_xyz = surf.xyz(np.column_stack([np.zeros(200), np.linspace(0, 1, 200)]))
    pc = plan.layer
    inner = (pc.origin[:, 1] > 0.2) & (pc.origin[:, 1] < 0.8)   # away from the corners
    d = dist_to_polyline(surf.xyz(pc.uv[inner]), edge_xyz)
    assert np.allclose(d, beta, rtol=0.02)
    # the geodesic (unrolled) distance of P_t is exactly beta + chi
    pt = plan.transition
    inner = (pt.origin[:, 1] > 0.2) & (pt.origin[:, 1] < 0.8)
    assert np.allclose(radius * pt.uv[inner, 0], beta + chi, rtol=0.01)
    assert np.allclose(pt.uv[inner, 1], pt.origin[inner, 1], atol=1e-9)  # normal to the axis


def test_warped_surface_distances_and_normal_direction():
    surf = ss.warped()
    box = (0.0, 1.0, 0.0, 1.0)
    loop, bottom = ss.rectangle_loop(0, 1, 0, 1, 50, 20)
    # also a layer on the right side, where the parametrisation is sheared
    k = len(loop)
    right = np.arange(50, 70)
    beta, chi = 0.08, 0.3
    layer = BoundaryLayer(0.02, thickness=beta, transition=chi)
    plan = plan_boundary_layers(surf, [loop], [LayerEdge(0, bottom, layer),
                                               LayerEdge(0, right, layer)],
                                d_global=0.3, bounds=box, every_node=True)
    assert k == 140
    pc, pt = plan.layer, plan.transition
    for side, mask_c, mask_t, poly_uv in (
            ("bottom", (pc.origin[:, 1] == 0) & (pc.origin[:, 0] > 0.2) & (pc.origin[:, 0] < 0.8),
             (pt.origin[:, 1] == 0) & (pt.origin[:, 0] > 0.3) & (pt.origin[:, 0] < 0.7),
             np.column_stack([np.linspace(0, 1, 400), np.zeros(400)])),
            ("right", (pc.origin[:, 0] == 1) & (pc.origin[:, 1] > 0.2) & (pc.origin[:, 1] < 0.8),
             (pt.origin[:, 0] == 1) & (pt.origin[:, 1] > 0.3) & (pt.origin[:, 1] < 0.7),
             np.column_stack([np.ones(400), np.linspace(0, 1, 400)]))):
        assert mask_c.sum() >= 5 and mask_t.sum() >= 3, side
        edge_xyz = surf.xyz(poly_uv)
        d = dist_to_polyline(surf.xyz(pc.uv[mask_c]), edge_xyz)
        assert np.allclose(d, beta, rtol=0.02), side
        # arc length of the P_t ray from 2000 xyz chords, not from the metric
        t = np.linspace(0, 1, 2001)
        for o, q in zip(pt.origin[mask_t], pt.uv[mask_t]):
            path = surf.xyz(o + t[:, None] * (q - o))
            arc = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
            assert arc == pytest.approx(beta + chi, rel=0.005), side
        # the ray leaves the edge at a right angle in world
        o = pc.origin[mask_c]
        start = surf.xyz(o + 1e-5 * (pc.uv[mask_c] - o)) - surf.xyz(o)
        # the edge's world tangent at each origin (the edge is straight in uv)
        step = 1e-5 * (poly_uv[1] - poly_uv[0]) / np.linalg.norm(poly_uv[1] - poly_uv[0])
        tang_all = surf.xyz(o + step) - surf.xyz(o)
        cos = (start * tang_all).sum(1) / (np.linalg.norm(start, axis=1)
                                           * np.linalg.norm(tang_all, axis=1))
        assert np.abs(cos).max() < 1e-3, side


# ---------------------------------------------------------------- size profile
def _profile(surface, box, loop, segs, to_uv, alpha, d_g, xs_world, every_node=False):
    bg = BackgroundMesh(box)
    insert_boundary_vertices(bg, surface, [loop])
    rep = add_boundary_layers(bg, surface, [loop],
                              [LayerEdge(0, segs, BoundaryLayer(alpha, layers=5, growth=2.0))],
                              d_global=d_g, every_node=every_node)
    a, beta, chi = rep.plan.params[0]
    dist = np.linspace(0.0, 1.0, 121) * (beta + chi)
    X, D = np.meshgrid(xs_world, dist, indexing="ij")
    s = bg.sizes_at(to_uv(X.ravel(), D.ravel())).reshape(X.shape)
    ramp = np.where(dist <= beta, alpha, alpha + (d_g - alpha) * (dist - beta) / chi)
    return rep, s, dist, ramp, beta, chi


@pytest.mark.parametrize("case", ["plane", "cylinder"])
def test_size_profile_through_the_layer(case):
    """At world distance x from the layer edge, the size is alpha for
    x <= beta and follows the linear ramp to d_t by beta + chi.

    Tolerances: the layer edge is discretised at alpha; probes stay 2 d_t
    away from the non-layer walls (their size d_t is a different rule).
    Measured: exactly alpha up to 0.95 beta, 1.115 alpha at beta (between
    two P_c), ramp within -4.3 % / +5.3 %, d_t reached within 4.3 %.
    """
    alpha, d_g = 0.01, 0.5
    if case == "plane":
        surface = plane_surface()
        box = (0.0, 4.0, 0.0, 2.0)
        loop, segs = ss.rectangle_loop(0, 4, 0, 2, 400, 4, 8)

        def to_uv(x, d):
            return np.column_stack([x, d])
        xs = np.linspace(1.0, 3.0, 101)
    else:
        r = 2.0
        surface = ss.cylinder(r)
        box = (0.0, 1.0, 0.0, 4.0)     # world 2 x 4; layer on the left (axial) side
        loop, _ = ss.rectangle_loop(0, 1, 0, 4, 4, 400)
        segs = np.arange(len(loop) - 400, len(loop))

        def to_uv(x, d):
            return np.column_stack([d / r, x])
        xs = np.linspace(1.0, 3.0, 101)
    rep, s, dist, ramp, beta, chi = _profile(surface, box, loop, segs, to_uv, alpha, d_g, xs)
    layer = dist <= beta
    assert s[:, dist <= 0.9 * beta].max() <= 1.02 * alpha
    assert s[:, layer].min() >= 0.99 * alpha
    # right at beta, between two P_c, the transition leaks in a little
    assert s[:, layer].max() <= 1.2 * alpha
    grow = dist >= beta
    rel = s[:, grow] / ramp[grow] - 1.0
    assert rel.min() >= -0.10 and rel.max() <= 0.10
    assert np.all(np.abs(s[:, -1] / d_g - 1.0) <= 0.08)
    # non-decreasing along the normal (0.5 % slack for interpolation wiggles)
    assert np.all(s[:, 1:] >= s[:, :-1] * (1.0 - 0.005))
    print("%s: %s; layer max %.4f alpha, ramp error %.3f..%.3f"
          % (case, rep.summary(), s[:, layer].max() / alpha, rel.min(), rel.max()))


# ---------------------------------------------------------------- opposing layers
def _channel(width, alpha, n):
    """A 6 x width channel: bottom and top walls are layer edges."""
    loop, bottom = ss.rectangle_loop(0.0, 6.0, 0.0, width, n, 6, n)
    top = np.arange(n + 6, 2 * n + 6)
    return loop, bottom, top


def _subset(c, mask):
    return type(c)(uv=c.uv[mask], size=c.size[mask], distance=c.distance[mask],
                   origin=c.origin[mask], cut=c.cut[mask], order=c.order[mask])


@pytest.mark.parametrize("width_factor", [1.4, 0.6])
def test_narrow_channel_transition_keeps_clear_of_the_opposing_wall(width_factor):
    alpha, d_g = 0.01, 0.5
    layer = BoundaryLayer(alpha, layers=5, growth=2.0)
    _, beta, chi = layer.resolve(d_g)
    width = width_factor * (beta + chi)          # < 2 (beta + chi)
    loop, bottom, top = _channel(width, alpha, 600)
    plan = plan_boundary_layers(plane_surface(), [loop],
                                [LayerEdge(0, bottom, layer), LayerEdge(0, top, layer)],
                                d_global=d_g, bounds=(0, 6, 0, width))
    pt = plan.transition
    assert len(pt) > 0 and pt.cut.any()
    # the walls' own corner nodes send their rays along the bisector
    away = (pt.origin[:, 0] > 0.5) & (pt.origin[:, 0] < 5.5)
    assert away.sum() >= 0.6 * len(pt)
    pt = _subset(pt, away)
    from_bottom = pt.origin[:, 1] == 0.0
    own = np.where(from_bottom, pt.uv[:, 1], width - pt.uv[:, 1])
    other = width - own
    assert np.allclose(own, pt.distance, rtol=1e-6)
    # "P_t never within beta + chi of another boundary edge" (chi cut back)
    assert np.all(other >= pt.distance * (1 - 1e-6))
    assert np.all(own >= beta)
    # d_t re-interpolated linearly between d_c and d_t by the reduced chi
    expect = alpha + (d_g - alpha) * (pt.distance - beta) / chi
    assert np.allclose(pt.size, expect, rtol=1e-9)
    assert np.all(pt.size[pt.cut] < d_g)
    # layer vertices stay on their own side of the gap
    pc = plan.layer
    pc = _subset(pc, (pc.origin[:, 0] > 0.5) & (pc.origin[:, 0] < 5.5))
    own_c = np.where(pc.origin[:, 1] == 0.0, pc.uv[:, 1], width - pc.uv[:, 1])
    assert np.all(width - own_c >= own_c * (1 - 1e-6))


def test_fixed_radius_reading_keeps_the_full_distance():
    alpha, d_g = 0.01, 0.5
    layer = BoundaryLayer(alpha, layers=5, growth=2.0)
    _, beta, chi = layer.resolve(d_g)
    for factor in (1.8, 1.2):
        width = factor * (beta + chi)
        loop, bottom, top = _channel(width, alpha, 600)
        plan = plan_boundary_layers(plane_surface(), [loop],
                                    [LayerEdge(0, bottom, layer), LayerEdge(0, top, layer)],
                                    d_global=d_g, bounds=(0, 6, 0, width), fixed_radius=True)
        pt = plan.transition
        other = np.where(pt.origin[:, 1] == 0.0, width - pt.uv[:, 1], pt.uv[:, 1])
        assert np.all(other >= (beta + chi) * (1 - 1e-6))
        if width < 2 * beta + chi:
            # only the P_t at the short side walls' corners survive
            assert len(pt) <= 4 and plan.dropped_transition > 0
        else:
            assert len(pt) > 4


def test_convex_corners_do_not_cut_the_transition():
    """Walls meeting at right angles are not "opposing": in a box wide
    enough, no transition distance is cut."""
    alpha, d_g = 0.02, 0.5
    layer = BoundaryLayer(alpha, layers=3, growth=2.0)
    _, beta, chi = layer.resolve(d_g)
    loop, _ = ss.rectangle_loop(0, 4, 0, 3, 200, 150)
    plan = plan_boundary_layers(plane_surface(), [loop], [LayerEdge(0, None, layer)],
                                d_global=d_g, bounds=(0, 4, 0, 3))
    assert not plan.transition.cut.any() and plan.dropped_transition == 0
    assert np.allclose(plan.transition.distance, beta + chi)
    # the corner node's ray is the bisector: equal distance to both walls
    corner = np.all(plan.layer.origin == [0.0, 0.0], axis=1)
    assert corner.sum() == 1
    q = plan.layer.uv[corner][0]
    assert q[0] == pytest.approx(q[1]) and np.hypot(*q) == pytest.approx(beta)


def test_hole_layer_grows_outwards():
    """A clockwise hole: the face is outside the circle, so layer vertices
    sit at radius r + beta."""
    alpha = 0.01
    t = np.linspace(0, -2 * np.pi, 301)[:-1]
    hole = np.column_stack([2 + 0.5 * np.cos(t), 2 + 0.5 * np.sin(t)])
    outer, _ = ss.rectangle_loop(0, 4, 0, 4, 8, 8)
    layer = BoundaryLayer(alpha, layers=4, growth=1.5)
    plan = plan_boundary_layers(plane_surface(), [outer, hole], [LayerEdge(1, None, layer)],
                                d_global=0.5, bounds=(0, 4, 0, 4))
    surf = plane_surface()
    d = dist_to_polyline(surf.xyz(plan.layer.uv), surf.xyz(np.vstack([hole, hole[:1]])))
    assert np.allclose(d, 0.04, rtol=0.02)
    r = np.hypot(*(plan.layer.uv - 2).T)
    assert np.all(r > 0.5)      # outside the hole, in the face


# ---------------------------------------------------------------- epsilon filter
def test_epsilon_filter_inserts_fewer_with_the_same_sizes():
    alpha, d_g = 0.02, 0.5
    loop, bottom = ss.rectangle_loop(0, 4, 0, 2, 200, 4, 8)
    edges = [LayerEdge(0, bottom, BoundaryLayer(alpha, layers=4, growth=1.5))]
    s = plane_surface()
    meshes, reports = [], []
    for eps in (0.0, 0.05):
        bg = BackgroundMesh((0, 4, 0, 2))
        insert_boundary_vertices(bg, s, [loop])
        reports.append(add_boundary_layers(bg, s, [loop], edges, d_global=d_g,
                                           epsilon=eps, every_node=True))
        meshes.append(bg)
    all_, filt = reports
    assert all_.inserted == all_.proposed == filt.proposed
    assert filt.inserted < 0.5 * all_.inserted
    rng = np.random.default_rng(7)
    q = np.column_stack([rng.uniform(0.5, 3.5, 4000), rng.uniform(0.0, 1.2, 4000)])
    a, b = meshes[0].sizes_at(q), meshes[1].sizes_at(q)
    rel = np.abs(b / a - 1.0)
    # every rejected proposal was within epsilon where it stood; between
    # proposals the two fields may differ a little more (slack: 2 epsilon)
    assert np.quantile(rel, 0.95) <= 0.05
    assert rel.max() <= 0.10
    print("epsilon filter: all %d vertices, filtered %d (layer %d/%d, transition %d/%d); "
          "size difference 95%% %.4f, max %.4f"
          % (all_.inserted, filt.inserted, filt.inserted_layer, filt.proposed_layer,
             filt.inserted_transition, filt.proposed_transition,
             np.quantile(rel, 0.95), rel.max()))


def test_sources_are_recorded():
    alpha = 0.02
    loop, bottom = ss.rectangle_loop(0, 2, 0, 1, 100, 4, 4)
    bg = BackgroundMesh((0, 2, 0, 1))
    insert_boundary_vertices(bg, plane_surface(), [loop])
    rep = add_boundary_layers(bg, plane_surface(), [loop],
                              [LayerEdge(0, bottom, BoundaryLayer(alpha, layers=3, growth=2))],
                              d_global=0.5)
    src = list(bg.sources)
    assert src.count("layer") == rep.inserted_layer > 0
    assert src.count("transition") == rep.inserted_transition > 0
    assert rep.inserted_layer == int(rep.plan.layer.inserted.sum())
    sizes = bg.sizes[bg.sources == "layer"]
    assert np.allclose(sizes, alpha)
