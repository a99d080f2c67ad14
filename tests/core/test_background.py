"""Background mesh: corner sizes, the epsilon test, bounds and bad input."""

import math

import numpy as np
import pytest

from sizingwb.core.background import BackgroundMesh


def ring_mesh(method="natural"):
    bm = BackgroundMesh((0.0, 10.0, 0.0, 4.0), interpolation=method)
    for k in range(40):
        t = 2 * math.pi * k / 40
        bm.add_vertex(5 + math.cos(t), 2 + math.sin(t), 0.1)
    for u in np.linspace(0, 10, 11):
        bm.add_vertex(u, 0.0, 1.0)
        bm.add_vertex(u, 4.0, 1.0)
    return bm


def test_corner_sizes_are_nearest_vertex_sizes():
    bm = BackgroundMesh((0.0, 1.0, 0.0, 1.0))
    bm.add_vertex(0.2, 0.2, 0.5)
    bm.add_vertex(0.9, 0.9, 2.0)
    bm.add_vertex(0.8, 0.1, 1.0)
    pts, sizes, src = bm.points, bm.sizes, bm.sources
    assert list(src[:4]) == ["corner"] * 4
    real = pts[4:]
    for k in range(4):
        nearest = np.argmin(np.linalg.norm(real - pts[k], axis=1))
        assert sizes[k] == sizes[4 + nearest]


def test_corners_never_dominate_the_interior():
    bm = ring_mesh()
    rng = np.random.default_rng(0)
    uv = rng.random((5000, 2)) * [10, 4]
    d = bm.sizes_at(uv)
    real = bm.sizes[4:]
    assert d.min() >= real.min() - 1e-12
    assert d.max() <= real.max() + 1e-12


@pytest.mark.parametrize("method", ["natural", "linear"])
def test_scalar_and_batched_sizes_agree(method):
    bm = ring_mesh(method)
    uv = np.random.default_rng(1).random((500, 2)) * [10, 4]
    batch = bm.sizes_at(uv)
    scalar = np.array([bm.size_at(u, v) for u, v in uv])
    np.testing.assert_allclose(batch, scalar, rtol=1e-12)
    other = "linear" if method == "natural" else "natural"
    assert not np.allclose(bm.sizes_at(uv, method=other), batch)


def test_sizes_at_vertices_are_exact():
    bm = ring_mesh()
    pts, sizes = bm.points[4:], bm.sizes[4:]
    np.testing.assert_allclose(bm.sizes_at(pts), sizes, rtol=1e-13)
    np.testing.assert_allclose(bm.sizes_at(pts, method="linear"), sizes, rtol=1e-13)


def test_would_change_is_the_epsilon_test():
    """The paper: inserted only if the interpolated size differs "by more
    than a predefined percentage, epsilon, from the new element size d_i",
    i.e. |d_interp - d_i| > epsilon * d_i.  The cases below sit between
    that rule and |d_interp - d_i| > epsilon * d_interp, so they tell the
    two apart."""
    bm = ring_mesh()
    u, v = 5.0, 3.5
    d = bm.size_at(u, v)
    # 5.2 % of the new size but only 4.94 % of the interpolated one
    assert bm.would_change(u, v, d / 1.052, epsilon=0.05)
    # 5.05 % of the interpolated size but only 4.81 % of the new one
    assert not bm.would_change(u, v, d * 1.0505, epsilon=0.05)
    assert not bm.would_change(u, v, d * 1.04, epsilon=0.05)
    assert bm.would_change(u, v, d * 0.8, epsilon=0.05)
    n = len(bm)
    assert not bm.insert_if_changes(u, v, d * 1.0505, epsilon=0.05, source="test")
    assert len(bm) == n
    assert bm.insert_if_changes(u, v, d / 1.052, epsilon=0.05, source="test")
    assert len(bm) == n + 1
    assert bm.size_at(u, v) == pytest.approx(d / 1.052)
    assert bm.sources[-1] == "test"


def test_insert_if_changes_is_false_when_nothing_changes():
    """A proposal on an existing vertex that asks for a larger size passes
    the epsilon test but changes nothing (the smaller size is kept)."""
    bm = ring_mesh()
    u, v = 5.0, 1.0                       # a ring vertex, size 0.1
    before = bm.sizes.copy()
    assert bm.would_change(u, v, 0.5, epsilon=0.05)
    assert not bm.insert_if_changes(u, v, 0.5, epsilon=0.05, source="test")
    np.testing.assert_array_equal(bm.sizes, before)
    assert bm.insert_if_changes(u, v, 0.05, epsilon=0.05, source="test")
    assert bm.size_at(u, v) == 0.05


def test_corner_sizes_follow_a_duplicate_insertion():
    """The invariant "a corner's size is its nearest vertex's" holds after a
    second vertex on an existing one lowers its size (the issue's case: the
    corners stayed at 2.0 and size_at(0, 0) was 1.53)."""
    bm = BackgroundMesh((0.0, 1.0, 0.0, 1.0))
    bm.add_vertex(0.5, 0.5, 2.0)
    bm.add_vertex(0.5, 0.5, 0.5)
    np.testing.assert_array_equal(bm.sizes, [0.5] * 5)
    assert bm.size_at(0.0, 0.0) == pytest.approx(0.5)
    bm.insert_if_changes(0.5, 0.5, 0.25, epsilon=0.05)
    np.testing.assert_array_equal(bm.sizes, [0.25] * 5)
    # with more vertices: each corner keeps its own nearest vertex's size
    bm.add_vertex(0.1, 0.1, 1.0)
    bm.add_vertex(0.1, 0.1, 0.75)
    pts, sizes = bm.points, bm.sizes
    for k in range(4):
        nearest = np.argmin(np.linalg.norm(pts[4:] - pts[k], axis=1))
        assert sizes[k] == sizes[4 + nearest]
    assert sizes[0] == 0.75 and sizes[2] == 0.25


def test_insert_with_reused_cavity_equals_plain_insertion():
    rng = np.random.default_rng(2)
    a, b = ring_mesh(), ring_mesh()
    for u, v in rng.random((60, 2)) * [10, 4]:
        size = 0.05 + rng.random()
        inserted = a.insert_if_changes(u, v, size, epsilon=0.0, source="x")
        assert inserted
        b.add_vertex(u, v, size, source="x")
    uv = rng.random((300, 2)) * [10, 4]
    np.testing.assert_allclose(a.sizes_at(uv), b.sizes_at(uv), rtol=1e-12)
    ta = {tuple(sorted(t)) for t in a.triangles.tolist()}
    tb = {tuple(sorted(t)) for t in b.triangles.tolist()}
    assert ta == tb


def test_duplicate_vertex_keeps_smaller_size():
    bm = BackgroundMesh((0, 1, 0, 1))
    i = bm.add_vertex(0.5, 0.5, 2.0)
    assert bm.add_vertex(0.5, 0.5, 1.0) == i
    assert bm.size_at(0.5, 0.5) == 1.0
    assert len(bm) == 1


def test_out_of_bounds_and_bad_input():
    bm = ring_mesh()
    with pytest.raises(ValueError, match="outside"):
        bm.size_at(10.5, 1.0)
    with pytest.raises(ValueError, match="outside"):
        bm.sizes_at(np.array([[1.0, 1.0], [1.0, -0.2]]))
    with pytest.raises(ValueError, match="outside"):
        bm.add_vertex(-1.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="not finite"):
        bm.size_at(float("nan"), 1.0)
    with pytest.raises(ValueError, match="NaN"):
        bm.sizes_at(np.array([[np.inf, 1.0]]))
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="positive"):
            bm.add_vertex(1.0, 1.0, bad)
    with pytest.raises(TypeError):
        bm.add_vertex(1.0, 1.0, "big")
    with pytest.raises(ValueError, match="interpolation"):
        bm.size_at(1.0, 1.0, method="cubic")
    with pytest.raises(ValueError, match="epsilon"):
        bm.would_change(1.0, 1.0, 1.0, epsilon=-0.1)
    with pytest.raises(ValueError, match="umax > umin"):
        BackgroundMesh((1.0, 0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="finite"):
        BackgroundMesh((0.0, np.nan, 0.0, 1.0))
    with pytest.raises(ValueError, match="no sizing vertex"):
        BackgroundMesh((0, 1, 0, 1)).size_at(0.5, 0.5)


def test_static_value_path_matches_batched_sizes():
    """Once the background mesh is static, size_at sums the Sibson areas
    straight into a value; it must equal the batched interpolation."""
    from sizingwb.core.interpolation import STATIC_AFTER
    bm = ring_mesh()
    rng = np.random.default_rng(3)
    for _ in range(STATIC_AFTER + 1):
        bm.size_at(5.0, 3.5)
    assert bm.triangulation._sibson_static[2] is not None
    uv = np.vstack([rng.random((2000, 2)) * [10, 4], bm.points[4:40],
                    0.5 * (bm.points[4:40] + bm.points[5:41])])
    scalar = np.array([bm.size_at(u, v) for u, v in uv])
    np.testing.assert_allclose(scalar, bm.sizes_at(uv), rtol=1e-11)


def _proposals(seed, m=600):
    """Proposals over ring_mesh's box: sizes from 0.05 to 1.2 with a few
    exact repeats of earlier points (merges) and points near the corners
    (corner nodes take new nearest sizes)."""
    rng = np.random.default_rng(seed)
    uv = np.column_stack([10 * rng.random(m), 4 * rng.random(m)])
    uv[:20] = [[0.01 * k, 0.01 * k] for k in range(20)]        # near corner 0
    uv[-30:] = uv[100:130]                                       # repeats
    size = ring_mesh().sizes_at(uv) * np.exp(0.08 * rng.standard_normal(m))
    size[::7] *= 0.4
    size[-30:] = 0.5 * size[100:130]
    rank = np.argsort(size, kind="stable")       # the curvature source's order
    return uv[rank], size[rank]


def ring_only():
    """The ring of ring_mesh alone: proposals near the box corners become
    the corner nodes' nearest vertices (their sizes change)."""
    bm = BackgroundMesh((0.0, 10.0, 0.0, 4.0))
    for k in range(40):
        t = 2 * math.pi * k / 40
        bm.add_vertex(5 + math.cos(t), 2 + math.sin(t), 0.1 + 0.02 * (k % 5))
    return bm


@pytest.mark.parametrize("make", [ring_mesh, ring_only])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_insert_many_if_changes_equals_one_at_a_time(seed, make):
    """The batched epsilon filter takes the same decisions as
    insert_if_changes point by point, in the same order, and leaves the
    same sizing function (values equal to rounding)."""
    uv, size = _proposals(seed)
    one, many = make(), make()
    ref = np.array([one.insert_if_changes(u, v, s, 0.05, "curvature")
                    for (u, v), s in zip(uv.tolist(), size.tolist())])
    mask = many.insert_many_if_changes(uv, size, 0.05, "curvature")
    assert 50 < ref.sum() < len(ref) - 50       # both outcomes are common
    np.testing.assert_array_equal(mask, ref)
    assert len(many) == len(one)
    np.testing.assert_array_equal(many.points, one.points)
    np.testing.assert_allclose(many.sizes, one.sizes, rtol=0, atol=0)
    q = np.random.default_rng(9).random((500, 2)) * [10, 4]
    np.testing.assert_allclose(many.sizes_at(q), one.sizes_at(q), rtol=1e-12)


def test_insert_many_if_changes_skips_the_exact_test_away_from_insertions(monkeypatch):
    """Only proposals near an insertion are judged again exactly: on a
    mesh where few proposals go in, most never reach the scalar test."""
    bm = ring_mesh()
    for u in np.linspace(0.5, 9.5, 19):          # a well-shaped mesh: local cavities
        for v in np.linspace(0.5, 3.5, 7):
            if math.hypot(u - 5, v - 2) > 1.3:
                bm.add_vertex(u, v, 1.0)
    rng = np.random.default_rng(4)
    uv = np.column_stack([10 * rng.random(400), 4 * rng.random(400)])
    before = bm.sizes_at(uv)
    size = before * (1.0 + 0.02 * rng.standard_normal(400))   # mostly within 5 %
    size[::50] *= 0.5                                          # a few go in
    calls = []
    real = bm._decide

    def counting(*a):
        calls.append(a)
        return real(*a)

    monkeypatch.setattr(bm, "_decide", counting)
    mask = bm.insert_many_if_changes(uv, size, 0.05, "curvature", current=before)
    assert mask.sum() >= 8
    assert len(calls) < 0.5 * len(uv)


def test_size_at_through_the_gradient_terms_equals_the_general_path():
    """Once the gradient terms exist (a face being meshed), size_at sums
    them: the same values as the general path to rounding, a site's own
    size at a site, and back to the general path after a change."""
    bm = ring_mesh()
    rng = np.random.default_rng(8)
    q = np.column_stack([10 * rng.random(300), 4 * rng.random(300)])
    ref = [bm.size_at(u, v) for u, v in q.tolist()]
    bm.size_and_gradient(3.3, 1.1)                  # builds the gradient terms
    assert bm._gradient is not None
    got = [bm.size_at(u, v) for u, v in q.tolist()]
    np.testing.assert_allclose(got, ref, rtol=1e-12)
    u, v = bm.points[10]
    assert bm.size_at(u, v) == bm.sizes[10]
    bm.add_vertex(2.0, 2.0, 0.01)                   # a change: terms dropped
    assert bm._gradient is None
    assert bm.size_at(2.0, 2.0) == 0.01


@pytest.mark.parametrize("make", [ring_mesh, ring_only])
def test_insert_many_if_changes_takes_one_source_per_point(make):
    """Per-point sources land on the vertices they proposed, as one at a
    time with each point's own source; a wrong count is refused."""
    uv, size = _proposals(0)
    names = np.where(np.arange(len(size)) % 3 == 0, "transition", "curvature").tolist()
    one, many = make(), make()
    for (u, v), s, src in zip(uv.tolist(), size.tolist(), names):
        one.insert_if_changes(u, v, s, 0.05, src)
    many.insert_many_if_changes(uv, size, 0.05, names)
    assert set(many.sources) >= {"transition", "curvature"}
    np.testing.assert_array_equal(many.sources, one.sources)
    with pytest.raises(ValueError):
        make().insert_many_if_changes(uv, size, 0.05, names[:-1])


@pytest.mark.parametrize("method", ["natural", "linear"])
def test_one_size_everywhere_is_answered_without_interpolating(monkeypatch, method):
    """Every interpolant here is a convex combination of vertex sizes, so a
    mesh whose vertices all carry one size has that size everywhere: the
    queries return it exactly, without the walks.  Any vertex of another
    size (a new one, or a duplicate that lowers one) ends the shortcut."""
    import sizingwb.core.background as Bmod
    rng = np.random.default_rng(4)
    bm = BackgroundMesh((0.0, 2.0, 0.0, 1.0), interpolation=method)
    for u, v in rng.random((40, 2)) * [2.0, 1.0]:
        bm.add_vertex(u, v, 0.3)
    q = rng.random((500, 2)) * [2.0, 1.0]
    calls = []
    real = Bmod.interpolate_batch
    monkeypatch.setattr(Bmod, "interpolate_batch",
                        lambda *a, **k: calls.append(1) or real(*a, **k))
    np.testing.assert_array_equal(bm.sizes_at(q), np.full(len(q), 0.3))
    assert all(bm.size_at(u, v) == 0.3 for u, v in q[:50].tolist())
    assert calls == []
    # a vertex of another size: interpolated again, and below 0.3 near it
    bm.add_vertex(1.0, 0.5, 0.1)
    got = bm.sizes_at(q)
    assert calls == [1]
    assert got.min() < 0.3 and got.max() <= 0.3 + 1e-12
    assert bm.size_at(1.0 + 1e-3, 0.5) < 0.2
    # a duplicate that lowers an existing vertex's size ends it too
    bm2 = BackgroundMesh((0.0, 1.0, 0.0, 1.0), interpolation=method)
    pts = rng.random((20, 2))
    for u, v in pts:
        bm2.add_vertex(u, v, 0.2)
    assert bm2.size_at(0.5, 0.5) == 0.2
    bm2.add_vertex(pts[3, 0], pts[3, 1], 0.05)
    assert bm2.size_at(*(pts[3] + 1e-4)) < 0.1


def test_few_proposals_are_judged_one_at_a_time(monkeypatch):
    """Below BATCH_MIN proposals the epsilon filter takes no batched query
    and tracks no insertion's circles (on small faces that cost more than
    the exact tests it saved): every proposal is judged exactly, in order,
    as insert_if_changes would; from BATCH_MIN on, the batch runs again."""
    import sizingwb.core.background as Bmod
    n = Bmod.BATCH_MIN
    assert n >= 16
    uv, size = _proposals(3)
    few_uv, few_size = uv[:n - 1], size[:n - 1]
    one, few = ring_mesh(), ring_mesh()
    ref = np.array([one.insert_if_changes(u, v, s, 0.05, "curvature")
                    for (u, v), s in zip(few_uv.tolist(), few_size.tolist())])
    batched, tracked = [], []
    real_sizes, real_disks = Bmod.BackgroundMesh.sizes_at, Bmod.BackgroundMesh._disks
    monkeypatch.setattr(Bmod.BackgroundMesh, "sizes_at",
                        lambda self, *a, **k: batched.append(1) or real_sizes(self, *a, **k))
    monkeypatch.setattr(Bmod.BackgroundMesh, "_disks",
                        lambda self, *a, **k: tracked.append(1) or real_disks(self, *a, **k))
    mask = few.insert_many_if_changes(few_uv, few_size, 0.05, "curvature")
    assert 0 < ref.sum() < len(ref)
    np.testing.assert_array_equal(mask, ref)
    np.testing.assert_array_equal(few.points, one.points)
    assert batched == [] and tracked == []
    ring_mesh().insert_many_if_changes(uv[:n], size[:n], 0.05, "curvature")
    assert batched == [1] and tracked



# ------------------------------------------------------------ the scaled plane
SCALE = (20.0, 0.5)


def _ring_sites():
    """ring_mesh's vertices as (u, v, size) rows, in its insertion order."""
    rows = []
    for k in range(40):
        t = 2 * math.pi * k / 40
        rows.append((5 + math.cos(t), 2 + math.sin(t), 0.1 + 0.02 * (k % 5)))
    for u in np.linspace(0, 10, 11):
        rows.append((u, 0.0, 1.0))
        rows.append((u, 4.0, 1.0))
    return rows


def _scaled_pair(method="natural"):
    """(scaled, oracle): the same vertices in a BackgroundMesh with
    scale=SCALE, and in a plain one whose uv are the scaled plane's."""
    su, sv = SCALE
    scaled = BackgroundMesh((0.0, 10.0, 0.0, 4.0), interpolation=method, scale=SCALE)
    plain = BackgroundMesh((0.0, 10.0 * su, 0.0, 4.0 * sv), interpolation=method)
    for u, v, h in _ring_sites():
        scaled.add_vertex(u, v, h)
        plain.add_vertex(u * su, v * sv, h)
    return scaled, plain


@pytest.mark.parametrize("method", ["natural", "linear"])
def test_a_scaled_plane_interpolates_as_a_plain_mesh_of_the_scaled_points(method):
    """scale=(su, sv): every answer, queried in uv, is the one a plain
    background mesh gives at (su u, sv v) for vertices placed there; the
    corners too.  uv in, uv out."""
    scaled, plain = _scaled_pair(method)
    su, sv = SCALE
    q = np.random.default_rng(3).random((400, 2)) * [10, 4]
    qs = q * SCALE
    np.testing.assert_array_equal(scaled.sizes_at(q), plain.sizes_at(qs))
    np.testing.assert_array_equal([scaled.size_at(u, v) for u, v in q.tolist()],
                                  [plain.size_at(u, v) for u, v in qs.tolist()])
    np.testing.assert_array_equal(scaled.sizes, plain.sizes)
    np.testing.assert_allclose(scaled.points, plain.points / SCALE, rtol=1e-15)
    assert scaled.scale == SCALE
    # not the plain uv mesh: the scale changes which vertices are neighbors
    uv_mesh = BackgroundMesh((0.0, 10.0, 0.0, 4.0), interpolation=method)
    for u, v, h in _ring_sites():
        uv_mesh.add_vertex(u, v, h)
    assert np.abs(uv_mesh.sizes_at(q) - scaled.sizes_at(q)).max() > 0.05
    # linear data in uv is linear in the scaled plane: reproduced exactly
    lin = BackgroundMesh((0.0, 10.0, 0.0, 4.0), interpolation=method, scale=SCALE)
    for u, v, _ in _ring_sites():
        lin.add_vertex(u, v, 1.0 + 0.3 * u + 0.7 * v)
    inner = q[(q[:, 0] > 0.5) & (q[:, 0] < 9.5) & (q[:, 1] > 0.5) & (q[:, 1] < 3.5)]
    np.testing.assert_allclose(lin.sizes_at(inner), 1.0 + 0.3 * inner[:, 0] + 0.7 * inner[:, 1],
                               rtol=1e-12)


def test_a_scaled_plane_decides_and_inserts_as_the_plain_mesh_does():
    """The epsilon filter, one at a time and batched, takes the plain
    mesh's decisions for the scaled proposals, and the gradient is the
    plain one times the scale (chain rule, per uv unit)."""
    su, sv = SCALE
    uv, size = _proposals(4)
    for batched in (False, True):
        scaled, plain = _scaled_pair()
        if batched:
            a = scaled.insert_many_if_changes(uv, size, 0.05, "curvature")
            b = plain.insert_many_if_changes(uv * SCALE, size, 0.05, "curvature")
        else:
            a = [scaled.insert_if_changes(u, v, s, 0.05, "curvature")
                 for (u, v), s in zip(uv.tolist(), size.tolist())]
            b = [plain.insert_if_changes(u * su, v * sv, s, 0.05, "curvature")
                 for (u, v), s in zip(uv.tolist(), size.tolist())]
        assert 20 < sum(a) < len(a) - 20
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(scaled.sizes, plain.sizes)
    q = np.random.default_rng(5).random((50, 2)) * [10, 4]
    for u, v in q.tolist():
        g, p = scaled.size_and_gradient(u, v), plain.size_and_gradient(u * su, v * sv)
        assert (g is None) == (p is None)
        if g is not None:
            np.testing.assert_allclose(g, (p[0], p[1] * su, p[2] * sv), rtol=1e-12)
    # and against a central difference in uv
    u, v, d = 3.3, 1.7, 1e-6
    h, hu, hv = scaled.size_and_gradient(u, v)
    fd_u = (scaled.size_at(u + d, v) - scaled.size_at(u - d, v)) / (2 * d)
    fd_v = (scaled.size_at(u, v + d) - scaled.size_at(u, v - d)) / (2 * d)
    np.testing.assert_allclose([hu, hv], [fd_u, fd_v], rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("bad", [(0.0, 1.0), (1.0, -2.0), (math.inf, 1.0), (math.nan, 1.0)])
def test_a_scale_must_be_two_positive_numbers(bad):
    with pytest.raises(ValueError, match="scale"):
        BackgroundMesh((0.0, 1.0, 0.0, 1.0), scale=bad)
    with pytest.raises(TypeError, match="scale"):
        BackgroundMesh((0.0, 1.0, 0.0, 1.0), scale=3.0)


def test_sizes_equal_to_round_off_make_a_uniform_function_without_a_walk():
    """Vertex sizes that differ by round-off only (a closed edge's segments)
    give that size everywhere, by value and by gradient (0, 0), without
    walking the strip-like mesh's cavities; a real difference (1e-9
    relative) still interpolates."""
    import sizingwb.core.interpolation as interp
    h = 0.1699
    rng = np.random.default_rng(3)
    bm = BackgroundMesh((0.0, 2 * math.pi, 0.0, math.pi))
    for v in np.linspace(0.05, math.pi - 0.05, 60):     # two seam columns
        for u in (0.0, 2 * math.pi):
            bm.add_vertex(u, v, h * (1.0 + 1e-15 * rng.standard_normal()))
    assert len(set(bm.sizes[4:].tolist())) > 1          # not bit-equal
    q = np.column_stack([2 * math.pi * rng.random(50), math.pi * rng.random(50)])
    calls = []
    orig = interp.SibsonGradient.__call__
    try:
        interp.SibsonGradient.__call__ = lambda self, x, y: calls.append(1) or orig(self, x, y)
        for u, v in q.tolist():
            s, du, dv = bm.size_and_gradient(u, v)
            assert s == pytest.approx(h, rel=1e-12) and du == 0.0 and dv == 0.0
        assert not calls
        np.testing.assert_allclose(bm.sizes_at(q), h, rtol=1e-12)
        bm.add_vertex(math.pi, 1.0, h * (1.0 + 1e-9))
        r = bm.size_and_gradient(1.0, 2.0)
        assert calls and r is not None
    finally:
        interp.SibsonGradient.__call__ = orig
