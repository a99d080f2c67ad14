"""The triangulator's vectorized and inlined paths against the scalar rules
they replace (issue 14: a faster kernel).

Each fast path must give the same answers as the plain per-element rule,
written out again here as the oracle, on random meshes with random metrics,
sizes and shape measures (including inverted and degenerate triangles).
"""

import math
import random

import numpy as np
import pytest

from sizingwb.core.triangulate import optimize as O
from sizingwb.core.triangulate.frontal import DONE, OUTSIDE, WAIT, _Sites, _plain_front_edge
from sizingwb.core.triangulate.kernel import TriMesh

_NEXT = (1, 2, 0)
_PREV = (2, 0, 1)


def random_mesh(seed, n=120, metric=True):
    """A CDT of random points in the unit square (box corners included),
    random per-vertex metrics; every triangle "inside" except a few."""
    rng = random.Random(seed)
    nodes = []
    for _ in range(n):
        e, g = rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.0)
        f = rng.uniform(-0.4, 0.4) if metric else 0.0
        nodes.append((rng.random(), rng.random(), e, f, g))
    m = TriMesh()
    m.build_cdt(nodes, [])
    inside = [1 if rng.random() > 0.1 else 0 for _ in range(m.ntri)]
    return m, inside, rng


def optimizer(seed, world=False, sizes=True, metric=True):
    m, inside, rng = random_mesh(seed, metric=metric)
    opt = O.Optimizer(m, inside, 10, grid=None, sizes=None)
    if sizes:
        opt.H = [rng.uniform(0.05, 0.2) for _ in range(len(m.U))]
    if world:
        # a bumpy graph surface; a few points collapse onto one another so
        # that some world triangles are degenerate
        opt.X = list(m.U)
        opt.Y = list(m.V)
        opt.Z = [0.3 * math.sin(5 * u) * math.cos(3 * v) for u, v in zip(m.U, m.V)]
        for k in range(0, len(m.U), 17):
            opt.X[k], opt.Y[k], opt.Z[k] = opt.X[0], opt.Y[0], opt.Z[0]
        # its unit normals along Su x Sv, tilted at random so that some
        # world triangles face against them (an orientation verdict)
        opt.NX, opt.NY, opt.NZ = [], [], []
        for u, v in zip(m.U, m.V):
            fu = 1.5 * math.cos(5 * u) * math.cos(3 * v) + rng.uniform(-3, 3)
            fv = -0.9 * math.sin(5 * u) * math.sin(3 * v) + rng.uniform(-3, 3)
            ln = math.sqrt(fu * fu + fv * fv + 1.0)
            opt.NX.append(-fu / ln)
            opt.NY.append(-fv / ln)
            opt.NZ.append(1.0 / ln)
    return opt, rng


# ------------------------------------------------------------ shape measures
@pytest.mark.parametrize("world", [False, True])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_q_all_is_q3_of_every_triangle(seed, world):
    opt, _ = optimizer(seed, world=world)
    m = opt.m
    # flip the orientation of a few triangles: q3 says -1 for them
    T = m.T
    for t in range(0, m.ntri, 7):
        T[3 * t + 1], T[3 * t + 2] = T[3 * t + 2], T[3 * t + 1]
    want = [opt.q3(T[3 * t], T[3 * t + 1], T[3 * t + 2]) for t in range(m.ntri)]
    got = opt.q_all().tolist()
    assert got == want  # the same floats, not just close
    assert min(want) == -1.0


def _polar_cap_optimizer(normal=True):
    """An Optimizer on three vertices near the pole (v = 1) of the polar
    map S(u, v) = ((1 - v) cos u, (1 - v) sin u, 0), whose Su x Sv is +z:
    fuzz seed 426's sphere triangle (u 5.28, 4.81, 6.28 at 0.0175, 0.026,
    0.001 from the pole), counter-clockwise in uv, clockwise in world."""
    def xyz(uv):
        uv = np.asarray(uv, dtype=float)
        r = 1.0 - uv[:, 1]
        return np.column_stack([r * np.cos(uv[:, 0]), r * np.sin(uv[:, 0]), 0.0 * r])

    def up(uv):
        return np.tile([0.0, 0.0, 1.0], (len(uv), 1))

    pts = [(5.28, 1 - 0.0175), (4.81, 1 - 0.026), (6.28, 1 - 0.001),
           (4.0, 0.9), (4.4, 0.9), (4.2, 0.95)]
    m = TriMesh()
    m.build_cdt([(u, v, 1.0, 0.0, 1.0) for u, v in pts], [])
    opt = O.Optimizer(m, [1] * m.ntri, 0, grid=None, xyz=xyz,
                      normal=up if normal else None)
    ids = {(round(u, 4), round(v, 4)): k for k, (u, v) in enumerate(zip(m.U, m.V))}
    return opt, [ids[(round(u, 4), round(v, 4))] for u, v in pts], xyz


def test_a_triangle_inverted_in_world_is_invalid_with_the_normals():
    opt, (a, b, c, d, e, f), xyz = _polar_cap_optimizer()
    m = opt.m
    uv = np.array([[m.U[k], m.V[k]] for k in (a, b, c)])
    # oracle: counter-clockwise in uv, its world normal along -z
    d1, d2 = uv[1] - uv[0], uv[2] - uv[0]
    assert d1[0] * d2[1] - d1[1] * d2[0] > 0
    p = xyz(uv)
    assert np.cross(p[1] - p[0], p[2] - p[0])[2] < 0
    assert opt.q3(a, b, c) == -1.0
    assert opt.q3(d, e, f) > 0.0  # a triangle that faces +z in world keeps its shape
    # without the normals only the uv orientation and the world shape count
    plain, _, _ = _polar_cap_optimizer(normal=False)
    assert plain.q3(a, b, c) > 0.0



def test_a_scalar_normal_that_is_not_finite_gives_no_verdict():
    """normal_at's components that are not finite become 0, as the batched
    normals' rows do (no orientation verdict from that vertex)."""
    opt, _, xyz = _polar_cap_optimizer()
    assert opt._normal_one(4.0, 0.9) == (0.0, 0.0, 1.0)
    m = opt.m
    nan = O.Optimizer(m, [1] * m.ntri, 0, grid=None, xyz=xyz,
                      normal=lambda uv: np.tile([0.0, 0.0, 1.0], (len(uv), 1)),
                      normal_at=lambda u, v: (math.nan, 0.5, math.inf))
    assert nan._normal_one(4.0, 0.9) == (0.0, 0.5, 0.0)

def test_qcache_marks_outside_triangles():
    opt, _ = optimizer(4, world=True)
    opt._qcache()
    for t, flag in enumerate(opt.inside):
        assert opt.Q[t] == (opt.qt(t) if flag else 2.0)


# ------------------------------------------------------------ rings
def rings_by_scan(opt):
    m = opt.m
    out = {}
    for t in range(m.ntri):
        if not opt.inside[t]:
            continue
        for v in m.T[3 * t:3 * t + 3]:
            if v >= opt.fixed:
                out.setdefault(v, []).append(t)
    return out


def test_rings_are_the_interior_triangles_around_each_free_vertex():
    opt, _ = optimizer(5)
    want = rings_by_scan(opt)
    rings = opt._rings()
    for v in range(len(opt.m.U) + 3):
        assert (v in rings) == (v in want)
        assert rings.get(v) == want.get(v)
        if v in want:
            assert rings[v] == want[v]
        else:
            with pytest.raises(KeyError):
                rings[v]


def test_neighbors_are_the_ring_vertices():
    opt, rng = optimizer(6)
    want_rings = rings_by_scan(opt)
    verts = rng.sample(range(len(opt.m.U)), 25)
    want = set()
    for v in verts:
        for t in want_rings.get(v, ()):
            want.update(opt.m.T[3 * t:3 * t + 3])
    assert opt._neighbors(verts) == want
    assert opt._neighbors([]) == set()


# ------------------------------------------------------------ smoothing
def ideal_moves_scalar(opt, relax, good, active):
    """The per-vertex loop smooth_pass ran before it was vectorized."""
    m = opt.m
    T, U, V, ME, MF, MG = m.T, m.U, m.V, m.ME, m.MF, m.MG
    rings = rings_by_scan(opt)
    half_s3 = 0.5 * math.sqrt(3.0)
    still = O.STILL * O.STILL
    todo = sorted(rings.items()) if active is None else \
        [(v, rings[v]) for v in sorted(active) if v in rings]
    cand = {}
    for v, tris in todo:
        if min([opt.Q[t] for t in tris]) >= good:
            continue
        e, f, g = ME[v], MF[v], MG[v]
        det = e * g - f * f
        if det <= 0.0:
            continue
        su = sv = 0.0
        n = 0
        for t in tris:
            k = 3 * t
            i = 0 if T[k] == v else (1 if T[k + 1] == v else 2)
            b, c = T[k + _NEXT[i]], T[k + _PREV[i]]
            eu, ev = U[c] - U[b], V[c] - V[b]
            al = e * eu + f * ev
            be = f * eu + g * ev
            if eu * al + ev * be <= 0.0:
                continue
            s = half_s3 / math.sqrt(det)
            su += U[b] + 0.5 * eu - be * s
            sv += V[b] + 0.5 * ev + al * s
            n += 1
        if n:
            du = relax * (su / n - U[v])
            dv = relax * (sv / n - V[v])
            if opt.H is not None and (e * du * du + 2.0 * f * du * dv + g * dv * dv
                                      < still * opt.H[v] * opt.H[v]):
                continue
            cand[v] = (U[v] + du, V[v] + dv)
    return cand


@pytest.mark.parametrize("sizes", [False, True])
@pytest.mark.parametrize("seed", [7, 8])
def test_ideal_moves_match_the_scalar_loop(seed, sizes):
    opt, rng = optimizer(seed, sizes=sizes)
    m = opt.m
    # a few vertices sit exactly at their ideal point's neighborhood or have
    # a degenerate metric; the shape measures are random
    for v in range(opt.fixed, len(m.U), 9):
        m.ME[v], m.MF[v], m.MG[v] = 1.0, 1.0, 1.0  # det = 0: no move
    opt.Q = [rng.uniform(0.5, 1.0) for _ in range(m.ntri)]
    for relax, good, active in ((1.0, 0.995, None), (0.5, 0.8, None),
                                (1.0, 0.995, set(rng.sample(range(len(m.U)), 40)))):
        want = ideal_moves_scalar(opt, relax, good, active)
        got = opt.ideal_moves(relax, good, active)
        assert list(got) == list(want)  # same vertices, same (ascending) order
        assert got == want  # the same floats
    assert want  # the test moves something
    assert opt.ideal_moves(active=set()) == {}


# ------------------------------------------------------------ edge splits
def split_candidates_scalar(opt):
    m = opt.m
    T, N, C, H = m.T, m.N, m.C, opt.H
    cand = []
    for t in range(m.ntri):
        if not opt.inside[t]:
            continue
        k = 3 * t
        for i in range(3):
            u = N[k + i]
            if u < t or C[k + i] or not opt.inside[u]:
                continue
            a, b = T[k + _NEXT[i]], T[k + _PREV[i]]
            ha, hb = H[a], H[b]
            if ha > O.SIZE_STEP * hb or hb > O.SIZE_STEP * ha:
                continue
            if opt._length(a, b) > 0.95 * O.SIZE_SPLIT * 0.5 * (ha + hb):
                cand.append((t, a, b))
    return cand


@pytest.mark.parametrize("world", [False, True])
def test_split_candidates_match_the_scalar_scan(world):
    opt, rng = optimizer(9, world=world)
    m = opt.m
    # constrain a few edges (both sides), they are never candidates
    for t in range(0, m.ntri, 5):
        u = m.N[3 * t]
        if u >= 0:
            m.C[3 * t] = True
            m.C[3 * u + m.N[3 * u:3 * u + 3].index(t)] = True
    # sizes near the edge lengths, so that both answers occur
    opt.H = [rng.uniform(0.03, 0.12) for _ in range(len(m.U))]
    want = split_candidates_scalar(opt)
    assert want and len(want) < sum(opt.inside) * 3 // 2
    assert opt._split_candidates() == want


# ------------------------------------------------------------ sizing vertices
def smallest_by_scan(sites, tri, below):
    (ax, ay), (bx, by), (cx, cy) = tri
    best, which = math.inf, -1
    for k, (x, y, h) in enumerate(sites):
        if not h < below or h >= best:
            continue
        if ((bx - ax) * (y - ay) - (by - ay) * (x - ax) > 0.0
                and (cx - bx) * (y - by) - (cy - by) * (x - bx) > 0.0
                and (ax - cx) * (y - cy) - (ay - cy) * (x - cx) > 0.0):
            best, which = h, k
    return best, which


def test_smallest_site_inside_matches_a_scan_with_and_without_a_bound():
    rng = np.random.default_rng(3)
    pts = rng.random((400, 2))
    # sizes with ties, so the first smallest must be the one returned
    sites = np.column_stack([pts, rng.integers(1, 40, 400) / 100.0])
    S = _Sites(sites)
    lst = [tuple(s) for s in sites.tolist()]
    hits = 0
    for _ in range(400):
        c = rng.random(2)
        tri = [tuple(c + rng.normal(0.0, 0.15, 2)) for _ in range(3)]
        (ax, ay), (bx, by), (cx, cy) = tri
        if (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) < 0:
            tri[1], tri[2] = tri[2], tri[1]
        flat = [x for p in tri for x in p]
        for below in (math.inf, 0.05, 0.2, float(rng.uniform(0.0, 0.4))):
            want = smallest_by_scan(lst, tri, below)
            h, j = S.smallest_inside(*flat, below=below)
            assert h == want[0]
            if j >= 0:
                # ties: any site of that size inside the triangle
                assert lst[j][2] == h and smallest_by_scan([lst[j]], tri, math.inf)[1] == 0
            else:
                assert want[1] < 0
            hits += want[1] >= 0
    assert hits > 100


# ------------------------------------------------------------ front edges
def test_plain_front_edge_is_front_edge_without_lineage():
    rng = random.Random(5)
    for _ in range(2000):
        C = [rng.random() < 0.15 for _ in range(3)]
        N = [rng.choice([-1, 0, 1, 2]) for _ in range(3)]
        ST = [rng.choice([WAIT, DONE, OUTSIDE]) for _ in range(3)]
        want = -1
        for i in range(3):  # the rule of FrontalMesher._front_edge, L = None
            if C[i]:
                want = i
                break
            if want < 0 and N[i] >= 0 and ST[N[i]] == DONE:
                want = i
        assert _plain_front_edge(C, N, ST, 0) == want


# ------------------------------------------------------------ point location
def test_locate_with_a_state_wall_walks_like_a_blocked_view():
    m, inside, rng = random_mesh(10, n=200)
    state = [OUTSIDE if rng.random() < 0.2 else WAIT for _ in range(m.ntri)]
    blocked = [s == OUTSIDE for s in state]
    for _ in range(300):
        x, y = rng.uniform(-0.1, 1.1), rng.uniform(-0.1, 1.1)
        t0 = rng.randrange(m.ntri)
        m.rng.seed(99)
        want = m.locate(x, y, t0, blocked=blocked)
        m.rng.seed(99)
        got = m.locate(x, y, t0, state=state, wall=OUTSIDE)
        assert got == want
        t, code = got
        if code >= 0 and t != t0:
            assert state[t] != OUTSIDE
            k = 3 * t
            a, b, c = m.T[k:k + 3]
            # (x, y) lies in the closure of t
            for p, q in ((a, b), (b, c), (c, a)):
                o = ((m.U[q] - m.U[p]) * (y - m.V[p]) - (m.V[q] - m.V[p]) * (x - m.U[p]))
                assert o >= -1e-12


# ------------------------------------------------------------ size reuse
def test_the_new_elements_centroid_size_is_reused_not_guessed(monkeypatch):
    """The front's new element takes the size _advance asked at its
    centroid instead of asking again: the same mesh as with every
    centroid asked (the oracle), with fewer size queries."""
    import sys
    import os
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import cases
    from sizingwb.core.triangulate import frontal, triangulate

    def run():
        # graded sizes (no size cache: every query reaches the function)
        domain = cases.plate_with_holes(h=lambda u, v: 0.03 + 0.05 * u * v)[1]
        return triangulate(domain, size_cache=False)

    fast = run()
    classify = frontal.FrontalMesher.classify
    monkeypatch.setattr(frontal.FrontalMesher, "classify",
                        lambda self, t, centroid=None: classify(self, t))
    slow = run()
    assert np.array_equal(fast.triangles, slow.triangles)
    assert np.array_equal(fast.uv, slow.uv)
    assert fast.stats["size_calls"] < 0.9 * slow.stats["size_calls"]


def test_classify_takes_the_given_centroid_size_only_for_its_triangle():
    from sizingwb.core.triangulate.frontal import FrontalMesher
    m, inside, rng = random_mesh(12, n=60, metric=False)
    calls = []

    def size(u, v):
        calls.append((u, v))
        return 10.0  # huge: without a small centroid size all are done

    H = [0.2] * len(m.U)
    fm = FrontalMesher(m, [1] * m.ntri, size, grid=None, H=H)
    checked = 0
    for t in range(m.ntri):
        a, b, c = m.T[3 * t:3 * t + 3]
        ratio, h = fm._ratio(t)
        if not ratio < fm.limit:
            continue
        checked += 1
        other = (a, b, next(w for w in range(len(m.U)) if w not in (a, b, c)))
        del calls[:]
        assert fm.classify(t, (other, 1e-3)) == DONE  # not its triangle: asked
        assert len(calls) == 1
        del calls[:]
        got = fm.classify(t, ((c, a, b), 1e-3))  # its triangle, any order
        assert calls == []
        h2 = 6.0 / (1.0 / H[a] + 1.0 / H[b] + 1.0 / H[c] + 3.0 / 1e-3)
        assert got == pytest.approx((ratio * h / h2, h2), rel=1e-12)
    assert checked > 20


def test_locate_across_constrained_edges_walks_as_without_them():
    """``constrained=False``: the walk crosses constrained edges, so it
    takes the steps of the same walk on the mesh without constraints and
    ends in the triangle holding the point; with them, many walks stop at
    a wall (-1)."""
    m, inside, rng = random_mesh(11, n=200)
    walls = [rng.random() < 0.25 for _ in range(len(m.C))]
    stopped = 0
    for _ in range(300):
        x, y = rng.uniform(0.01, 0.99), rng.uniform(0.01, 0.99)
        t0 = rng.randrange(m.ntri)
        m.C[:] = walls
        m.rng.seed(5)
        stopped += m.locate(x, y, t0)[1] < 0
        m.rng.seed(5)
        got = m.locate(x, y, t0, constrained=False)
        m.C[:] = [False] * len(walls)
        m.rng.seed(5)
        assert got == m.locate(x, y, t0)
        t, code = got
        assert code >= 0
        k = 3 * t
        a, b, c = m.T[k:k + 3]
        for p, q in ((a, b), (b, c), (c, a)):
            o = ((m.U[q] - m.U[p]) * (y - m.V[p]) - (m.V[q] - m.V[p]) * (x - m.U[p]))
            assert o >= -1e-12
    assert stopped > 50
