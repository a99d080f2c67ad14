"""Natural-neighbor (Sibson) and linear interpolation against independent oracles.

The Sibson oracle builds explicit Voronoi polygons by half-plane clipping,
before and after inserting the query, and takes the area differences
(equation 4): a completely different computation from the circumcenter
signed areas the implementation uses.
"""

import numpy as np
import pytest

from sizingwb.core.delaunay import Delaunay
from sizingwb.core.interpolation import (LinearInterpolator,
                                         NaturalNeighborInterpolator,
                                         sibson_weights_batch)


# ---------------------------------------------------------------- oracles
def _clip(poly, a, b, c):
    """Keep the part of a convex polygon with a*x + b*y <= c."""
    out = []
    for k in range(len(poly)):
        p, q = poly[k], poly[(k + 1) % len(poly)]
        fp = a * p[0] + b * p[1] - c
        fq = a * q[0] + b * q[1] - c
        if fp <= 0:
            out.append(p)
        if (fp < 0 < fq) or (fq < 0 < fp):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def _area(poly):
    if len(poly) < 3:
        return 0.0
    p = np.asarray(poly)
    return 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))


def voronoi_area(sites, i, box):
    poly = [(box[0], box[2]), (box[1], box[2]), (box[1], box[3]), (box[0], box[3])]
    pi = sites[i]
    for j, pj in enumerate(sites):
        if j != i:
            poly = _clip(poly, 2 * (pj[0] - pi[0]), 2 * (pj[1] - pi[1]), pj @ pj - pi @ pi)
            if not poly:
                break
    return _area(poly)


def sibson_oracle(sites, q, box=(-2.0, 3.0, -2.0, 3.0)):
    before = np.array([voronoi_area(sites, i, box) for i in range(len(sites))])
    with_q = np.vstack([sites, q])
    after = np.array([voronoi_area(with_q, i, box) for i in range(len(sites))])
    stolen = before - after
    return stolen / stolen.sum()


def inside_hull(tri, q):
    hp = tri.points[tri.hull()]
    e = np.roll(hp, -1, axis=0) - hp
    r = q[:, None, :] - hp[None, :, :]
    cross = e[None, :, 0] * r[..., 1] - e[None, :, 1] * r[..., 0]
    return (cross > 1e-12).all(axis=1)


def dense_weights(interp, u, v, n):
    ids, w = interp.weights(u, v)
    full = np.zeros(n)
    np.add.at(full, ids, w)
    return full


# ---------------------------------------------------------------- Sibson
@pytest.fixture(scope="module")
def random_sites():
    rng = np.random.default_rng(11)
    return rng.random((40, 2))


def test_sibson_weights_match_voronoi_clipping_oracle(random_sites):
    rng = np.random.default_rng(12)
    nn = NaturalNeighborInterpolator(random_sites, np.zeros(len(random_sites)))
    queries = 0.25 + 0.5 * rng.random((25, 2))
    qidx, vidx, wb = sibson_weights_batch(nn.tri, queries)
    for k, q in enumerate(queries):
        want = sibson_oracle(random_sites, q)
        got = dense_weights(nn, q[0], q[1], len(random_sites))
        batch = np.zeros(len(random_sites))
        np.add.at(batch, vidx[qidx == k], wb[qidx == k])
        np.testing.assert_allclose(got, want, atol=1e-9)
        np.testing.assert_allclose(batch, want, atol=1e-9)


def test_weights_nonnegative_and_sum_to_one(random_sites):
    rng = np.random.default_rng(13)
    nn = NaturalNeighborInterpolator(random_sites, np.zeros(len(random_sites)))
    q = rng.random((400, 2))
    q = q[inside_hull(nn.tri, q)]
    for u, v in q:
        ids, w = nn.weights(u, v)
        assert (w >= 0).all()
        assert abs(w.sum() - 1.0) < 1e-12
    qidx, vidx, w = sibson_weights_batch(nn.tri, q)
    assert (w >= 0).all()
    np.testing.assert_allclose(np.bincount(qidx, weights=w), 1.0, atol=1e-12)


@pytest.mark.parametrize("kind", ["random", "grid", "circle"])
def test_linear_functions_reproduced(kind):
    rng = np.random.default_rng(14)
    if kind == "random":
        pts = rng.random((500, 2))
    elif kind == "grid":
        pts = np.array([(i, j) for i in range(15) for j in range(15)], float) / 14
    else:
        th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
        pts = np.vstack([0.5 + 0.5 * np.c_[np.cos(th), np.sin(th)], [[0.5, 0.5]]])
    f = lambda p: 3.0 * p[:, 0] - 2.0 * p[:, 1] + 0.7  # noqa: E731
    nn = NaturalNeighborInterpolator(pts, f(pts))
    q = rng.random((3000, 2))
    q = q[inside_hull(nn.tri, q)]
    # include queries exactly on grid lines and at cell centers
    half = len(pts) // 2
    q = np.vstack([q, 0.5 * (pts[:half] + pts[half:2 * half])])
    q = q[inside_hull(nn.tri, q)]
    np.testing.assert_allclose(nn(q), f(q), atol=1e-10)
    scalar = np.array([nn.value(u, v) for u, v in q[:300]])
    np.testing.assert_allclose(scalar, f(q[:300]), atol=1e-10)


def test_values_equal_data_at_sites(random_sites):
    vals = np.sin(7 * random_sites[:, 0]) + random_sites[:, 1] ** 2
    nn = NaturalNeighborInterpolator(random_sites, vals)
    np.testing.assert_allclose(nn(random_sites), vals, atol=1e-14)
    for (u, v), f in zip(random_sites, vals):
        assert nn.value(u, v) == pytest.approx(f, abs=1e-14)


def test_continuous_across_edges_and_circumcircles(random_sites):
    vals = np.cos(5 * random_sites[:, 0]) * random_sites[:, 1]
    nn = NaturalNeighborInterpolator(random_sites, vals)
    li = LinearInterpolator(random_sites, vals, triangulation=nn.tri)
    pts = random_sites
    probes, directions = [], []
    rng = np.random.default_rng(15)
    for a, b, c in nn.tri.triangles[:40]:
        m = 0.5 * (pts[a] + pts[b])          # on a triangle edge
        e = pts[b] - pts[a]
        probes.append(m)
        directions.append(np.array([-e[1], e[0]]) / np.linalg.norm(e))
        # on the circumcircle, between the triangle's vertices
        ax, ay = pts[a]
        bx, by = pts[b] - pts[a]
        cx, cy = pts[c] - pts[a]
        d = 2 * (bx * cy - by * cx)
        o = pts[a] + np.array([cy * (bx * bx + by * by) - by * (cx * cx + cy * cy),
                               bx * (cx * cx + cy * cy) - cx * (bx * bx + by * by)]) / d
        r = np.linalg.norm(pts[a] - o)
        ang = rng.random() * 2 * np.pi
        p = o + r * np.array([np.cos(ang), np.sin(ang)])
        probes.append(p)
        directions.append((p - o) / r)
    probes = np.array(probes)
    directions = np.array(directions)
    keep = inside_hull(nn.tri, probes + 1e-3 * directions) & inside_hull(nn.tri, probes - 1e-3 * directions)
    probes, directions = probes[keep], directions[keep]
    jumps = []
    for h in (1e-4, 1e-6, 1e-8):
        up = nn(probes + h * directions)
        down = nn(probes - h * directions)
        jumps.append(np.abs(up - down).max())
    # a continuous interpolant: the jump shrinks in proportion to the step
    assert jumps[1] < 2e-2 * jumps[0] + 1e-13
    assert jumps[2] < 2e-2 * jumps[1] + 1e-13
    # the linear interpolant is continuous too (only its gradient jumps)
    lj = [np.abs(li(probes + h * directions) - li(probes - h * directions)).max()
          for h in (1e-6, 1e-8)]
    assert lj[1] < 2e-2 * lj[0] + 1e-13


def test_nan_outside_hull_and_hull_edges_linear():
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.4, 0.6]], float)
    vals = np.array([1.0, 2.0, 3.0, 4.0, 0.0])
    for cls in (NaturalNeighborInterpolator, LinearInterpolator):
        it = cls(pts, vals)
        out = it(np.array([[1.5, 0.5], [-0.1, 0.2], [0.5, 0.0], [0.0, 0.25]]))
        assert np.isnan(out[:2]).all()
        assert np.isnan(it.value(2.0, 2.0))
        # on the hull boundary: linear along the hull edge
        assert out[2] == pytest.approx(1.5)
        assert out[3] == pytest.approx(1.75)
        ids, w = it.weights(5.0, 5.0)
        assert len(ids) == 0 and len(w) == 0


def test_batched_and_scalar_paths_agree():
    rng = np.random.default_rng(16)
    pts = rng.random((300, 2))
    vals = rng.random(300)
    nn = NaturalNeighborInterpolator(pts, vals)
    q = rng.random((500, 2)) * 0.8 + 0.1
    q = q[inside_hull(nn.tri, q)]
    batch = nn(q)
    scalar = np.array([nn.value(u, v) for u, v in q])
    np.testing.assert_allclose(batch, scalar, atol=1e-12)


# ---------------------------------------------------------------- linear
def test_linear_is_exact_barycentric_in_containing_triangle():
    rng = np.random.default_rng(17)
    pts = rng.random((60, 2))
    vals = rng.random(60)
    li = LinearInterpolator(pts, vals)
    tris = li.tri.triangles
    q = rng.random((300, 2))
    q = q[inside_hull(li.tri, q)]
    got = li(q)
    for k, p in enumerate(q):
        # oracle: brute-force containing triangle, weights by linear solve
        for t in tris:
            A = np.vstack([pts[t].T, np.ones(3)])
            w = np.linalg.solve(A, np.array([p[0], p[1], 1.0]))
            if (w >= -1e-12).all():
                assert got[k] == pytest.approx(w @ vals[t], abs=1e-12)
                ids, ws = li.weights(*p)
                assert sorted(ids) == sorted(t)
                assert ws.sum() == pytest.approx(1.0, abs=1e-14)
                break
        else:
            pytest.fail("no containing triangle found for %r" % (p,))


def test_linear_agrees_with_sibson_on_a_single_triangle_edge():
    # on an edge of the hull both reduce to 1D linear interpolation
    pts = np.array([[0, 0], [1, 0], [0.3, 1]], float)
    vals = np.array([0.0, 1.0, 5.0])
    nn = NaturalNeighborInterpolator(pts, vals)
    li = LinearInterpolator(pts, vals, triangulation=nn.tri)
    q = np.c_[np.linspace(0, 1, 11), np.zeros(11)]
    np.testing.assert_allclose(nn(q), q[:, 0], atol=1e-14)
    np.testing.assert_allclose(li(q), q[:, 0], atol=1e-14)


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("cls", [NaturalNeighborInterpolator, LinearInterpolator])
def test_bad_input(cls):
    pts = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], float)
    with pytest.raises(ValueError, match="shape"):
        cls(pts, np.ones(3))
    with pytest.raises(ValueError, match="NaN"):
        cls(pts, np.array([1, np.nan, 1, 1]))
    with pytest.raises(ValueError, match="NaN"):
        cls(np.array([[0, 0], [1, np.inf], [0, 1]]), np.ones(3))
    with pytest.raises(ValueError, match="at least 3"):
        cls(pts[:2], np.ones(2))
    with pytest.raises(ValueError, match="collinear"):
        cls(np.c_[np.arange(5.0), np.arange(5.0)], np.ones(5))
    it = cls(pts, np.ones(4))
    with pytest.raises(ValueError, match="NaN"):
        it(np.array([[0.5, np.nan]]))
    with pytest.raises(ValueError, match="shape"):
        it(np.ones((3, 3)))
    with pytest.raises(TypeError):
        cls(pts, np.ones(4), triangulation="no")


def test_shared_triangulation_is_reused():
    pts = np.random.default_rng(18).random((50, 2))
    tri = Delaunay(pts)
    a = NaturalNeighborInterpolator(pts, pts[:, 0], triangulation=tri)
    b = LinearInterpolator(pts, pts[:, 0], triangulation=tri)
    assert a.tri is b.tri is tri


def test_static_cache_path_matches_oracle_and_uncached(random_sites):
    """Once a triangulation stops changing, per-triangle terms are cached
    and values are summed straight from them; that path must agree with the
    Voronoi oracle and with the uncached paths."""
    from sizingwb.core import interpolation as I
    vals = np.sin(5 * random_sites[:, 0]) + random_sites[:, 1]
    nn = NaturalNeighborInterpolator(random_sites, vals)
    cache = I._StaticSibson(nn.tri)
    rng = np.random.default_rng(19)
    for q in 0.25 + 0.5 * rng.random((15, 2)):
        got = cache.value(q[0], q[1], nn.tri.locate(*q), vals.tolist())
        assert got == pytest.approx(sibson_oracle(random_sites, q) @ vals, abs=1e-9)
    # the interpolator switches to the cache after STATIC_AFTER queries
    q = 0.2 + 0.6 * rng.random((I.STATIC_AFTER + 200, 2))
    got = np.array([nn.value(u, v) for u, v in q])
    assert nn.tri._sibson_static[2] is not None
    np.testing.assert_allclose(got, nn(q), atol=1e-12)
    for (u, v), g in zip(q[-20:], got[-20:]):
        ids, w = nn.weights(u, v)          # weights always take the exact path
        assert g == pytest.approx(np.dot(w, vals[ids]), abs=1e-12)


def test_static_cache_on_grid_lines_and_edges():
    """Queries exactly on background edges (grid lines, where the float
    circle test may drop the triangle across the edge) stay exact."""
    from sizingwb.core import interpolation as I
    g = np.array([(i, j) for i in range(12) for j in range(12)], float)
    vals = 2.0 * g[:, 0] - g[:, 1] + 3.0
    nn = NaturalNeighborInterpolator(g, vals)
    for _ in range(I.STATIC_AFTER + 1):
        nn.value(5.5, 5.5)
    assert nn.tri._sibson_static[2] is not None      # the cache is in use
    q = np.vstack([np.c_[np.linspace(0.5, 10.5, 41), np.full(41, 3.0)],
                   np.c_[np.full(41, 7.0), np.linspace(0.5, 10.5, 41)],
                   np.c_[np.linspace(1, 10, 37), np.linspace(1, 10, 37)]])
    for u, v in q:
        assert nn.value(u, v) == pytest.approx(2 * u - v + 3.0, abs=1e-10)
        ids, w = nn.weights(u, v)
        assert abs(w.sum() - 1.0) < 1e-12 and (w >= 0).all()


# ---------------------------------------------------------------- gradient
def test_sibson_gradient_values_match_value_path_and_finite_differences(random_sites):
    """SibsonGradient gives the same value as the static value path and an
    exact gradient: central differences agree to their own truncation."""
    from sizingwb.core import interpolation as I
    vals = np.sin(5 * random_sites[:, 0]) + random_sites[:, 1] ** 2 + 2.0
    nn = NaturalNeighborInterpolator(random_sites, vals)
    grad = I.SibsonGradient(nn.tri, vals)
    cache = I._StaticSibson(nn.tri)
    vl = vals.tolist()
    rng = np.random.default_rng(21)
    eps = 1e-6
    checked = 0
    for u, v in 0.25 + 0.5 * rng.random((200, 2)):
        f, fu, fv = grad(u, v)
        assert f == pytest.approx(cache.value(u, v, nn.tri.locate(u, v), vl), rel=1e-12)
        du = (cache.value(u + eps, v, nn.tri.locate(u + eps, v), vl)
              - cache.value(u - eps, v, nn.tri.locate(u - eps, v), vl)) / (2 * eps)
        dv = (cache.value(u, v + eps, nn.tri.locate(u, v + eps), vl)
              - cache.value(u, v - eps, nn.tri.locate(u, v - eps), vl)) / (2 * eps)
        scale = 1.0 + np.hypot(fu, fv)
        assert abs(fu - du) < 1e-5 * scale and abs(fv - dv) < 1e-5 * scale
        checked += 1
    assert checked == 200


def test_sibson_gradient_reproduces_linear_functions_and_refuses_sites(random_sites):
    """Sibson's interpolant reproduces linear data, so its gradient is the
    data's slope everywhere in the hull; at a site there is no gradient."""
    from sizingwb.core import interpolation as I
    vals = 3.0 - 2.0 * random_sites[:, 0] + 0.5 * random_sites[:, 1]
    nn = NaturalNeighborInterpolator(random_sites, vals)
    grad = I.SibsonGradient(nn.tri, vals)
    q = 0.2 + 0.6 * np.random.default_rng(22).random((100, 2))
    q = q[np.isfinite(nn(q))]            # inside the convex hull
    assert len(q) > 90
    for u, v in q:
        f, fu, fv = grad(u, v)
        assert f == pytest.approx(3.0 - 2.0 * u + 0.5 * v, abs=1e-12)
        assert fu == pytest.approx(-2.0, abs=1e-9) and fv == pytest.approx(0.5, abs=1e-9)
    assert grad(*random_sites[7]) is None
    assert grad(-5.0, -5.0) is None      # outside the convex hull


def test_locate_batch_finds_the_containing_triangle_on_a_rim_mesh():
    """Batched walks start from the triangle grid: on a mesh of rim
    vertices only (long triangles across the box, the background mesh of a
    face before curvature vertices) every query ends in a finite triangle
    whose closure holds it (exact orientation), also queries on edges and
    on the rim's lattice lines."""
    from sizingwb.core.interpolation import locate_batch
    from sizingwb.core.predicates import orient2d_exact
    t = np.linspace(0.0, 1.0, 41)
    rim = np.concatenate([np.column_stack([t, 0 * t]), np.column_stack([t, 0 * t + 0.25]),
                          np.column_stack([0 * t[1:-1], 0.25 * t[1:-1]]),
                          np.column_stack([0 * t[1:-1] + 1.0, 0.25 * t[1:-1]])])
    tri = Delaunay(rim)
    rng = np.random.default_rng(3)
    q = np.column_stack([rng.random(3000), 0.25 * rng.random(3000)])
    q[:200, 0] = t[rng.integers(0, 41, 200)]            # on the rim's lattice lines
    a = tri.arrays()
    mid = a["tv"][a["live"] & ~a["ghost"]]
    q[200:200 + len(mid)] = 0.5 * (rim[mid[:, 0]] + rim[mid[:, 1]])  # edge midpoints
    found = locate_batch(tri, q)
    x, y = a["x"], a["y"]
    assert not a["ghost"][found].any()
    for (px, py), tt in zip(q.tolist(), found.tolist()):
        v = a["tv"][tt]
        for i in range(3):
            p0, p1 = v[(i + 1) % 3], v[(i + 2) % 3]
            assert orient2d_exact(x[p0], y[p0], x[p1], y[p1], px, py) >= 0


@pytest.mark.parametrize("method", ["natural", "linear"])
def test_interpolate_batch_answers_queries_at_vertices_with_their_values(monkeypatch, method):
    """A query exactly at a vertex gets that vertex's value bit for bit,
    without going through the weights (the batched walk to a face's
    boundary nodes, all of them sites, was the cost); the other queries get
    what the weights give, unchanged."""
    from sizingwb.core import interpolation as I
    rng = np.random.default_rng(21)
    pts = rng.random((60, 2)) * [4.0, 1.0]
    tri = Delaunay(pts)
    values = 0.5 + rng.random(tri.n_vertices)
    inner = rng.random((40, 2)) * [3.8, 0.9] + [0.1, 0.05]
    q = np.vstack([pts[:25], inner, pts[30:45]])
    site = np.r_[np.arange(25), np.arange(30, 45)]
    qsite = np.r_[np.arange(25), np.arange(65, 80)]
    weights = I.barycentric_weights_batch if method == "linear" else I.sibson_weights_batch
    name = weights.__name__
    seen = []

    def recording(t, uv, *a, **k):
        seen.append(len(uv))
        return weights(t, uv, *a, **k)

    monkeypatch.setattr(I, name, recording)
    got = I.interpolate_batch(tri, q, values, method=method)
    assert seen == [len(inner)]
    np.testing.assert_array_equal(got[qsite], values[site])
    monkeypatch.setattr(I, name, weights)
    alone = I.interpolate_batch(tri, inner, values, method=method)
    np.testing.assert_array_equal(got[25:65], alone)
    qidx, vidx, w = weights(tri, inner)
    ref = np.bincount(qidx, weights=w * values[vidx], minlength=len(inner))
    hull = np.bincount(qidx, minlength=len(inner)) > 0
    assert hull.sum() >= 30
    np.testing.assert_allclose(alone[hull], ref[hull], rtol=1e-12)
    assert np.isnan(alone[~hull]).all()


@pytest.mark.parametrize("aggregate", [False, True])
def test_batched_stragglers_finish_one_at_a_time_with_the_same_answers(monkeypatch, aggregate):
    """The last few walks and cavity growths of a batch run one at a time in
    Python (a numpy round costs the same for one query as for thousands);
    they take the batch's steps in the batch's order, so the weights are
    the lock-step batch's to the bit.  A rim mesh (long triangles across a
    1:20 box, the background mesh of a face before curvature vertices)
    gives long walks and long cavities; the tails must have run."""
    from sizingwb.core import interpolation as I
    t = np.linspace(0.0, 1.0, 81)
    rim = np.concatenate([np.column_stack([t, 0 * t]), np.column_stack([t, 0 * t + 0.05]),
                          np.column_stack([0 * t[1:-1], 0.05 * t[1:-1]]),
                          np.column_stack([0 * t[1:-1] + 1.0, 0.05 * t[1:-1]])])
    rng = np.random.default_rng(5)
    rim[:, 1] += 1e-4 * rng.random(len(rim))          # break the cocircular rows
    tri = Delaunay(rim)
    q = np.column_stack([rng.random(900), 0.0005 + 0.049 * rng.random(900)])
    q[:40, 0] = t[rng.integers(1, 80, 40)]             # on the rim's lattice lines
    calls = {"walk": 0, "grow": 0}
    walk, grow = I._walk_tail, I._grow_tail

    def counted(name, f):
        def g(*a, **k):
            calls[name] += 1
            return f(*a, **k)
        return g

    monkeypatch.setattr(I, "_walk_tail", counted("walk", walk))
    monkeypatch.setattr(I, "_grow_tail", counted("grow", grow))
    got = I.sibson_weights_batch(tri, q, aggregate=aggregate)
    fast = I.interpolate_batch(tri, q, np.random.default_rng(6).random(len(rim)))
    loc = I.locate_batch(tri, q)
    assert calls["walk"] >= 1 and calls["grow"] >= 1
    monkeypatch.setattr(I, "LOCATE_TAIL", 0)
    monkeypatch.setattr(I, "GROW_TAIL", 0)
    ref = I.sibson_weights_batch(tri, q, aggregate=aggregate)
    np.testing.assert_array_equal(I.locate_batch(tri, q), loc)
    # unaggregated entries come grouped otherwise, but each query's in the
    # same order (what its sums see)
    og, orf = np.argsort(got[0], kind="stable"), np.argsort(ref[0], kind="stable")
    for g, r in zip(got, ref):
        np.testing.assert_array_equal(g[og], r[orf])
    vals = np.random.default_rng(6).random(len(rim))
    np.testing.assert_array_equal(fast, I.interpolate_batch(tri, q, vals))
    np.testing.assert_allclose(fast, np.bincount(ref[0], weights=ref[2] * vals[ref[1]],
                                             minlength=len(q)), rtol=1e-14)
    # and they are Sibson weights: they sum to 1 and give linear data back
    qidx, vidx, w = got
    np.testing.assert_allclose(np.bincount(qidx, weights=w, minlength=len(q)), 1.0, rtol=1e-12)
    values = rim[:, 0] * 2.0 - rim[:, 1]
    vals = np.bincount(qidx, weights=w * values[vidx], minlength=len(q))
    np.testing.assert_allclose(vals, q[:, 0] * 2.0 - q[:, 1], rtol=0, atol=1e-12)
