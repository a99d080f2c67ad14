"""The size cache against the exact natural-neighbor sizing function.

Background meshes like the benchmark's: boundary sites only (long, skinny
background triangles), a steep 1:200 boundary layer, and a smooth
curvature-like field on a cylinder-like metric.  Every property is checked
against exact ``BackgroundMesh`` queries.
"""

import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))
import cases  # noqa: E402

from sizingwb.core import quality as Q  # noqa: E402
from sizingwb.core.background import BackgroundMesh  # noqa: E402
from sizingwb.core.sources import examples  # noqa: E402
from sizingwb.core.sources._geometry import Surface, insert_boundary_vertices  # noqa: E402
from sizingwb.core.sources.curvature import add_curvature_vertices  # noqa: E402
from sizingwb.core.triangulate.metricfield import MetricGrid  # noqa: E402
from sizingwb.core.triangulate import Domain, triangulate  # noqa: E402
from sizingwb.core.triangulate.sizecache import (  # noqa: E402
    DEFAULT_TOL, OutsideRaster, SizeCache)


# ------------------------------------------------------------ background meshes
def _ring(bm, cx, cy, r, h, source="boundary"):
    n = max(8, int(round(2 * math.pi * r / h)))
    pts = []
    for k in range(n):
        a = 2 * math.pi * k / n
        pts.append((cx + r * math.cos(a), cy + r * math.sin(a)))
        bm.add_vertex(pts[-1][0], pts[-1][1], h, source)
    return np.array(pts)


def _rect_boundary(bm, w, ht, h_of):
    """Sites along the rectangle [0, w] x [0, ht], spaced by h_of(u, v)."""
    pts = []
    for (a, b) in (((0, 0), (w, 0)), ((w, 0), (w, ht)), ((w, ht), (0, ht)), ((0, ht), (0, 0))):
        t = 0.0
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        while t < length - 1e-12:
            u = a[0] + (b[0] - a[0]) * t / length
            v = a[1] + (b[1] - a[1]) * t / length
            h = h_of(u, v)
            pts.append((u, v))
            bm.add_vertex(u, v, h)
            t += h
    return np.array(pts)


def plate_background(w=100.0, ht=50.0, hole=(30.0, 25.0, 10.0), h=1.0, hh=0.25):
    """The benchmark plate's kind of field: sites on the outer boundary (h)
    and on a hole (hh), a ring of transition sites, nothing else inside."""
    bm = BackgroundMesh((0.0, w, 0.0, ht))
    outer = _rect_boundary(bm, w, ht, lambda u, v: h)
    cx, cy, r = hole
    inner = _ring(bm, cx, cy, r, hh)
    for k in range(9):
        a = 2 * math.pi * (k + 0.3) / 9
        rr = 1.8 * r
        u, v = cx + rr * math.cos(a), cy + rr * math.sin(a)
        if 0 < u < w and 0 < v < ht:
            bm.add_vertex(u, v, hh + (h - hh) * 0.4, "transition")
    return bm, outer, inner[::-1]


def layer_background(w=8.0, ht=4.0, d=1.0, alpha=None):
    """A 1:200 boundary layer laid out by hand: first size d/200 on the
    bottom edge, doubling each layer (5 layers), d on the other edges."""
    alpha = d / 200.0 if alpha is None else alpha
    bm = BackgroundMesh((0.0, w, 0.0, ht))
    y, s = 0.0, alpha
    for k in range(6):
        n = int(round(w / (4 * s))) if k else int(round(w / s))
        for i in range(n + 1):
            bm.add_vertex(w * i / n, y, s, "layer")
        y += s
        s *= 2.0
    for v in np.arange(y, ht, d):
        bm.add_vertex(0.0, v, min(d, v + alpha))
        bm.add_vertex(w, v, min(d, v + alpha))
    for u in np.linspace(0, w, int(w / d) + 1):
        bm.add_vertex(u, ht, d)
    return bm


def figure5_layer_background():
    """The paper's Figure 5 model (1:200 layers on a wall and around a
    hole, built by the boundary-layer source), at a third of its size."""
    return examples.figure5_background(width=4.0, height=2.0, gap=0.3)


def figure9_curvature_background():
    """The paper's Figure 9 bump (curvature sizing, non-uniform
    parametrisation) with its metric."""
    surface = examples.paper_figure9_surface()
    bg = examples.figure9_background()
    return bg, MetricGrid(surface.metric, bg.bounds).at


def torus_curvature_background(big_r=3.0, r=1.0, phi=15.0, n=32, scale=None):
    """Curvature sizing on a torus: uv = angles, so the parametrisation is
    anisotropic (E = (R + r cos v)^2 from 4 to 16, G = 1) and the size
    follows the curvature around the tube."""
    def parts(uv):
        uv = np.asarray(uv, dtype=float)
        u, v = uv[:, 0], uv[:, 1]
        w = big_r + r * np.cos(v)
        p = np.column_stack([w * np.cos(u), w * np.sin(u), r * np.sin(v)])
        a = np.column_stack([-w * np.sin(u), w * np.cos(u), 0 * u])
        b = np.column_stack([-r * np.sin(v) * np.cos(u), -r * np.sin(v) * np.sin(u),
                             r * np.cos(v)])
        return p, a, b

    def normal(uv):
        _, a, b = parts(uv)
        nn = np.cross(a, b)
        return nn / np.linalg.norm(nn, axis=1)[:, None]

    def metric(uv):
        _, a, b = parts(uv)
        return np.column_stack([(a * a).sum(1), (a * b).sum(1), (b * b).sum(1)])

    surface = Surface(lambda uv: parts(uv)[0], normal, metric)
    t = np.linspace(0, 2 * np.pi, n + 1)[:-1]
    full = 2 * np.pi
    loop = np.concatenate([np.column_stack([t, 0 * t]), np.column_stack([full + 0 * t, t]),
                           np.column_stack([full - t, full + 0 * t]),
                           np.column_stack([0 * t, full - t])])
    bg = BackgroundMesh((0.0, full, 0.0, full), scale=scale)
    insert_boundary_vertices(bg, surface, [loop])
    add_curvature_vertices(bg, surface, phi)
    return bg, MetricGrid(metric, bg.bounds).at


def make_cache(bm, metric=None, **kw):
    sites = np.column_stack([bm.points[4:], bm.sizes[4:]])
    return SizeCache(bm.size_at, bm.size_and_gradient, bm.bounds, metric=metric,
                     sites=sites, site_scale=bm.scale, **kw)


def _random_inside(bm, n, seed):
    umin, umax, vmin, vmax = bm.bounds
    rng = np.random.default_rng(seed)
    return np.column_stack([umin + (umax - umin) * rng.random(n),
                            vmin + (vmax - vmin) * rng.random(n)])


# ------------------------------------------------------------ accuracy
@pytest.mark.parametrize("name", ["plate", "layer", "figure5", "figure9", "torus",
                                  "torus_scaled"])
def test_cached_sizes_stay_within_the_tolerance(name):
    """At random uv points (in random order: the cache gets no help from
    coherence) the cached size is within DEFAULT_TOL of the exact one, on a
    skinny boundary-only field, two steep 1:200 layers (one by hand, one by
    the boundary-layer source) and two curvature fields (the source's),
    one of them on an anisotropic parametrisation, also with its background
    mesh in the plane scaled by the torus' radii (``scale``)."""
    metric = None
    if name == "plate":
        bm = plate_background()[0]
    elif name == "layer":
        bm = layer_background()
    elif name == "figure5":
        bm = figure5_layer_background()
    elif name == "figure9":
        bm, metric = figure9_curvature_background()
    elif name == "torus":
        bm, metric = torus_curvature_background()
    else:
        bm, metric = torus_curvature_background(scale=(3.0, 1.0))
    cache = make_cache(bm, metric)
    uv = _random_inside(bm, 1500 if name == "figure5" else 4000, seed=5)
    got = np.array([cache(u, v) for u, v in uv])
    exact = bm.sizes_at(uv)
    err = np.abs(got / exact - 1.0)
    st = cache.stats()
    print(f"{name}: {len(bm)} sites, max rel err {err.max():.2e} (tol {DEFAULT_TOL}), {st}")
    assert err.max() <= DEFAULT_TOL
    assert st["cache_leaves"] > 0
    if name == "plate":     # smooth away from the hole: mostly interpolated
        assert st["cache_fallback"] < 0.05 * len(uv)


def test_a_tiny_sizing_vertex_is_not_smoothed_away():
    """Size 0.01 at one site in the middle of a 20 x 20 region of size 1:
    the cache reproduces 0.01 there and follows the exact cone around it,
    with leaves around the site at its own scale, yet far fewer exact
    evaluations than refining the region at that scale."""
    bm = BackgroundMesh((0.0, 20.0, 0.0, 20.0))
    _rect_boundary(bm, 20.0, 20.0, lambda u, v: 1.0)
    s = (9.3, 10.7)
    bm.add_vertex(s[0], s[1], 0.01, "point")
    cache = make_cache(bm)
    # a coarse coherent sweep of the whole region first: the site must be
    # found by the cache itself, not by queries aimed at it
    for v in np.arange(0.05, 20.0, 0.5):
        for u in np.arange(0.05, 20.0, 0.5):
            cache(u, v)
    assert cache(*s) == pytest.approx(0.01, rel=DEFAULT_TOL)
    rng = np.random.default_rng(7)
    for r in (1e-4, 1e-3, 0.01, 0.05, 0.2, 1.0):
        for a in rng.random(8) * 2 * math.pi:
            u, v = s[0] + r * math.cos(a), s[1] + r * math.sin(a)
            assert cache(u, v) == pytest.approx(bm.size_at(u, v), rel=DEFAULT_TOL)
    # leaves holding the site are small relative to its size; others are not
    leaves = [d for k, d in zip(cache._kind, cache._child) if k == 2]
    with_site = [d for d in leaves if d[0] <= s[0] <= d[1] and d[2] <= s[1] <= d[3]]
    assert all(d[1] - d[0] <= 2 * 0.01 + 1e-12 for d in with_site)
    print(cache.stats())
    assert cache.stats()["cache_exact_grad"] < 5000    # (20 / 0.02)^2 = 1e6 cells


# ------------------------------------------------------------ laziness, exactness
def test_the_cache_is_lazy_for_a_coherent_query_stream():
    """A front-like stream (rows of points a fraction of the size apart)
    needs exact evaluations for a small fraction of its queries, and
    nothing is evaluated far from where the queries went."""
    bm = plate_background()[0]
    calls = []

    def grad(u, v):
        calls.append((u, v))
        return bm.size_and_gradient(u, v)

    sites = np.column_stack([bm.points[4:], bm.sizes[4:]])
    cache = SizeCache(bm.size_at, grad, bm.bounds, sites=sites)
    n = 0
    for v in np.arange(0.1, 20.0, 0.3):            # lower half of the plate only
        for u in np.arange(0.1, 100.0, 0.3):
            cache(u, v + 0.05 * math.sin(u))
            n += 1
    st = cache.stats()
    evaluations = st["cache_exact_grad"] + st["cache_fallback"]
    print(f"{n} queries, {evaluations} exact evaluations, {st}")
    assert evaluations < 0.1 * n
    assert len(calls) == st["cache_exact_grad"]
    # lattice corners reach at most one root cell (8 x the size) above the rows
    assert max(v for _, v in calls) <= 20.0 + 8.0 + 1e-9


def test_exact_fallback_and_outside_queries_return_the_exact_function():
    """Where the cache answers exactly it returns size(u, v) itself,
    bit for bit (outside its box, and in EXACT nodes of a steep layer)."""
    bm = layer_background()
    cache = make_cache(bm)
    seen = 0
    for u, v in _random_inside(bm, 3000, seed=9) * [1.0, 0.02]:   # inside the layer
        before = cache.n_fallback
        h = cache(u, v)
        if cache.n_fallback > before:
            assert h == bm.size_at(u, v)
            seen += 1
    assert seen > 100
    small = SizeCache(bm.size_at, bm.size_and_gradient, (1.0, 2.0, 1.0, 2.0))
    assert small(3.0, 1.5) == bm.size_at(3.0, 1.5)


@pytest.mark.parametrize("max_cells", [1024, 128, 16])
def test_outside_raster_classifies_the_domain_and_keeps_its_boundary_inside(max_cells):
    """Even-odd over the outer loop and a hole: outside is the hole and
    beyond the box, never a point on a loop (on a vertical, a horizontal
    or a slanted segment), exact a cell or less from the boundary too,
    whatever the grid's resolution (it decides speed, never the answer)."""
    outer = np.array([(0.0, 0.0), (40.0, 0.0), (40.0, 20.0), (0.0, 20.0)])
    a = np.linspace(0.0, -2 * np.pi, 161)[:-1]
    hole = np.column_stack([14.0 + 4.0 * np.cos(a), 10.0 + 4.0 * np.sin(a)])
    raster = OutsideRaster([outer, hole], (0.0, 40.0, 0.0, 20.0), max_cells=max_cells)
    assert max(raster.nu, raster.nv) <= max_cells
    rng = np.random.default_rng(4)
    p = rng.random((5000, 2)) * [40.0, 20.0]
    r = np.hypot(p[:, 0] - 14.0, p[:, 1] - 10.0)
    clear = np.abs(r - 4.0) > 0.01            # the polygon is within 0.002 of the circle
    got = np.array([raster(u, v) for u, v in p])
    np.testing.assert_array_equal(got[clear], (r < 4.0)[clear])
    for q in list(outer) + list(hole) + [(7.0, 0.0), (7.0, 20.0), (0.0, 3.0), (40.0, 3.0),
                                         0.5 * (hole[0] + hole[1])]:
        assert not raster(*q), q
    assert raster(14.0, 10.0) and raster(-1.0, 5.0)
    assert raster(14.0 + 3.99, 10.0) and not raster(14.0 + 4.01, 10.0)



@pytest.mark.parametrize("max_cells", [128, 16])
def test_outside_raster_cell_states_agree_with_the_circle(max_cells):
    """cell_states: a cell marked wholly inside (0) or outside (1) holds no
    point on the other side of the hole's circle or the box (independent
    oracle: the distance to the circle's centre), and the undecided cells
    (2) cover the circle: every point within 0.01 of it lies in one."""
    outer = np.array([(0.0, 0.0), (40.0, 0.0), (40.0, 20.0), (0.0, 20.0)])
    a = np.linspace(0.0, -2 * np.pi, 161)[:-1]
    hole = np.column_stack([14.0 + 4.0 * np.cos(a), 10.0 + 4.0 * np.sin(a)])
    raster = OutsideRaster([outer, hole], (0.0, 40.0, 0.0, 20.0), max_cells=max_cells)
    states = raster.cell_states()
    assert states.shape == (raster.nv, raster.nu)
    # at 16 cells every cell the hole reaches is a band cell
    assert set(np.unique(states).tolist()) == ({0, 1, 2} if max_cells == 128 else {0, 2})
    rng = np.random.default_rng(6)
    p = rng.random((20000, 2)) * [40.0, 20.0]
    i = np.minimum((p[:, 0] / 40.0 * raster.nu).astype(int), raster.nu - 1)
    j = np.minimum((p[:, 1] / 20.0 * raster.nv).astype(int), raster.nv - 1)
    st = states[j, i]
    r = np.hypot(p[:, 0] - 14.0, p[:, 1] - 10.0)
    assert np.all(r[st == 0] > 4.0) and np.all(r[st == 1] < 4.0)
    assert np.all(st[np.abs(r - 4.0) < 0.01] == 2)

def test_no_exact_evaluation_outside_the_domain():
    """With the domain's outside test, the cache never evaluates a corner
    inside the hole (where a background mesh has no sites, so cavities are
    at their largest) and still matches the exact function inside."""
    bm, outer, inner = plate_background()
    where = []

    def grad(u, v):
        where.append((u, v))
        return bm.size_and_gradient(u, v)

    sites = np.column_stack([bm.points[4:], bm.sizes[4:]])
    cache = SizeCache(bm.size_at, grad, bm.bounds, sites=sites,
                      outside=OutsideRaster([outer, inner], bm.bounds))
    uv = _random_inside(bm, 4000, seed=8)
    keep = np.hypot(uv[:, 0] - 30.0, uv[:, 1] - 25.0) > 10.0
    uv = uv[keep]
    got = np.array([cache(u, v) for u, v in uv])
    assert np.abs(got / bm.sizes_at(uv) - 1.0).max() <= DEFAULT_TOL
    w = np.array(where)
    assert np.hypot(w[:, 0] - 30.0, w[:, 1] - 25.0).min() >= 10.0 - 0.05   # polygon vs circle


# ------------------------------------------------------------ triangulator level
def _fresh_plate(with_gradient):
    """A 40 x 20 plate with a hole: a fresh background mesh (exact queries
    depend on its history: walk start, static-cache switch) and a Domain
    whose size functions count their calls in ``calls``."""
    bm, outer, inner = plate_background(w=40.0, ht=20.0, hole=(14.0, 10.0, 4.0))
    umin, umax, vmin, vmax = bm.bounds
    calls = {"n": 0}

    def size(u, v):
        calls["n"] += 1
        return bm.size_at(min(max(u, umin), umax), min(max(v, vmin), vmax))

    def size_grad(u, v):
        calls["n"] += 1
        return bm.size_and_gradient(min(max(u, umin), umax), min(max(v, vmin), vmax))

    extra = {}
    if with_gradient:
        extra = dict(size_grad=size_grad,
                     size_sites=np.column_stack([bm.points[4:], bm.sizes[4:]]))
    d = Domain([outer, inner], size=size, sizes=lambda uv: bm.sizes_at(bm.clamp(uv)),
               **extra)
    return bm, d, calls


def _conformance(bm, res):
    e = Q.unique_edges(res.triangles)
    a, b = res.uv[e[:, 0]], res.uv[e[:, 1]]
    length = np.linalg.norm(a - b, axis=1)
    ratio = length / bm.sizes_at(bm.clamp(0.5 * (a + b)))
    return float(np.mean((ratio >= 0.7) & (ratio <= 1.4)))


def test_triangulator_conformance_with_the_cache_on_a_plate():
    """Meshing a small plate with a hole through the cache: conformance
    measured with the EXACT sizing function is at least what exact queries
    give (up to the chaotic spread of a frontal mesher, 0.002), with a
    fraction of the exact evaluations; size_cache=False is bit-identical
    to a domain that offers no gradient."""
    bm_x, plain, calls_x = _fresh_plate(with_gradient=False)
    res_exact = triangulate(plain)
    bm_c, cached, calls_c = _fresh_plate(with_gradient=True)
    res_cached = triangulate(cached)
    f_exact, f_cached = _conformance(bm_x, res_exact), _conformance(bm_c, res_cached)
    print(f"exact: {calls_x['n']} queries, conformance {f_exact:.4f}; cached: "
          f"{calls_c['n']} exact evaluations, {f_cached:.4f}; {res_cached.stats}")
    assert f_cached >= f_exact - 0.002
    assert calls_c["n"] < 0.3 * calls_x["n"]
    assert res_cached.stats["cache_leaves"] > 0

    _, off, _ = _fresh_plate(with_gradient=True)
    res_off = triangulate(off, size_cache=False)
    assert "cache_leaves" not in res_off.stats
    np.testing.assert_array_equal(res_off.uv, res_exact.uv)
    np.testing.assert_array_equal(res_off.triangles, res_exact.triangles)


def test_domain_checks_the_cache_inputs():
    sq = cases.polygon_loop([(0, 0), (1, 0), (1, 1), (0, 1)], lambda u, v: 0.2,
                            cases.plane().xyz)
    with pytest.raises(TypeError):
        Domain([sq], lambda u, v: 0.2, size_grad=3).check()
    with pytest.raises(ValueError):
        Domain([sq], lambda u, v: 0.2, size_sites=np.zeros((3, 2))).check()
    with pytest.raises(ValueError):
        SizeCache(lambda u, v: 1.0, None, (0, 1, 0, 1), tol=0.0)


def test_sites_are_near_a_node_in_the_plane_of_the_site_scale():
    """What is near a node is measured where the natural neighbors live:
    with site_scale (1, 10) the unit uv box is 1 x 10 there, so sites up
    to NEAR x 10 away in that plane are near: 5 uv units along u, 0.5
    along v."""
    from sizingwb.core.triangulate import sizecache as S
    sites = [(5.9, 0.5, 1.0), (6.2, 0.5, 1.0), (0.5, 1.45, 1.0), (0.5, 1.6, 1.0)]
    bounds = (-10.0, 10.0, -10.0, 10.0)
    flat = SizeCache(lambda u, v: 1.0, lambda u, v: (1.0, 0.0, 0.0), bounds)
    scaled = SizeCache(lambda u, v: 1.0, lambda u, v: (1.0, 0.0, 0.0), bounds,
                       site_scale=(1.0, 10.0))
    assert S.NEAR == 0.5
    assert scaled._near(sites, 0.0, 0.0, 1.0, 1.0) == [sites[0], sites[2]]
    # in uv itself: 0.5 either way
    assert flat._near(sites, 0.0, 0.0, 1.0, 1.0) == [sites[2]]
    with pytest.raises(ValueError, match="site_scale"):
        SizeCache(lambda u, v: 1.0, None, bounds, site_scale=(0.0, 1.0))


def test_a_node_is_long_or_not_in_the_plane_of_the_site_scale():
    """A would-be leaf long in uv across a side short in world is split
    until its sides are within STRETCHED of each other in the plane where
    the natural neighbors live: with uv itself a 16 x 1 box splits; in the
    plane of site_scale (1, 16) it is square and stays one leaf."""
    from sizingwb.core.triangulate import sizecache as S
    bounds = (0.0, 16.0, 0.0, 1.0)
    metric = lambda u, v: (1.0, 0.0, 400.0)       # world sides 16 and 20   # noqa: E731

    def cache(scale):
        c = SizeCache(lambda u, v: 4.0, lambda u, v: (4.0, 0.0, 0.0), bounds,
                      metric=metric, hmax=4.0, hmin=4.0, site_scale=scale)
        assert c(8.0, 0.5) == pytest.approx(4.0)
        return c

    assert (cache(None).nbu, cache(None).nbv) == (1, 1)
    assert cache(None)._kind[0] == S.SPLIT
    square = cache((1.0, 16.0))
    assert square._kind[0] == S.LEAF and square.n_leaves == 1
