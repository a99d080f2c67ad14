#!/usr/bin/env python3
"""Benchmark: natural-neighbor and linear interpolation of the sizing function.

Measures, in one process and on the same random data, the query cost of
sizingwb's ``NaturalNeighborInterpolator`` (batched call and the scalar
``value`` path), its ``LinearInterpolator``, and the build rate of its
``Delaunay``, against three anchors used the way a Python user would:

* MetPy ``metpy.interpolate.natural_neighbor_to_points`` (Sibson, pure
  Python over scipy's triangulation);
* CGAL ``natural_neighbor_coordinates_2`` + ``linear_interpolation`` through
  the PyPI ``cgal`` SWIG bindings, one call per query;
* scipy ``LinearNDInterpolator`` and ``scipy.spatial.Delaunay`` (qhull).

Data: N sites uniform in the unit square (its four corners included, so the
convex hull is the whole square), values of a smooth positive function, and
M query points uniform in [0.05, 0.95]^2.  Every measurement is repeated in
interleaved rounds (so machine noise hits all methods alike); medians are
quoted.  The slow paths run on leading subsets of the same queries; counts
are capped so one sample stays within ``--budget`` seconds.

Run ``python3 bench/interpolation.py`` (``--quick`` for a smoke run).  The
anchors live only in ``bench/.venv`` (see ``bench/_venv.py``): the script
re-executes itself there.  Exit status: 0, or 3 when our values disagree with
an anchor (a correctness signal), or 1 with ``--strict`` when a target fails.
"""

import argparse
import gc
import json
import math
import os
import platform
import statistics
import sys
import time

# Every measured path is single-threaded; idle BLAS threads spinning after a
# linalg call (scipy's triangulation transform) would steal the second core
# and inflate CPU time, so BLAS gets one thread. Set before numpy is imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _venv  # noqa: E402

# Which clock ratios and targets use: process CPU time by default (robust
# on a shared machine; every measured path is single-threaded), or wall time.
CLOCK = {"cpu": True}

AGREE_TOL = 1e-9  # max |ours - anchor| accepted; values are O(1)
DEFAULT_MD = os.path.join(_venv.BENCH_DIR, "results", "interpolation.md")

# Targets of issue 2, evaluated at the largest N of the run.
TARGET_METPY_SPEEDUP = 30.0   # batched NN at least 30x faster than MetPy
TARGET_CGAL_RATIO = 1.0       # batched NN no slower per query than CGAL
TARGET_SCALAR_CGAL = 8.0      # scalar path within 8x of CGAL per query
TARGET_BUILD_RATE = 20000.0   # Delaunay points per second


# ------------------------------------------------------------------ options
def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="smoke run: small N and M, 1 round")
    p.add_argument("--n", type=int, nargs="+", default=None,
                   help="site counts (default 1000 10000)")
    p.add_argument("--m", type=int, default=None,
                   help="batched query count (default 100000)")
    p.add_argument("--scalar", type=int, default=None,
                   help="queries for the scalar path (default 10000)")
    p.add_argument("--metpy", type=int, default=None,
                   help="queries for MetPy (default 2000)")
    p.add_argument("--cgal", type=int, default=None,
                   help="queries for CGAL (default 10000)")
    p.add_argument("--repeats", type=int, default=None,
                   help="interleaved rounds (default 3)")
    p.add_argument("--budget", type=float, default=30.0,
                   help="cap in seconds for one sample of one method")
    p.add_argument("--seed", type=int, default=20240601)
    p.add_argument("--json", metavar="PATH", help="write all numbers here")
    p.add_argument("--md", metavar="PATH", default=None,
                   help="write the markdown table here (default "
                        "bench/results/interpolation.md on full runs)")
    p.add_argument("--profile", action="store_true",
                   help="cProfile our build, batched and scalar paths at "
                        "the largest N and print the hotspots")
    p.add_argument("--no-venv", action="store_true",
                   help="run in this interpreter; missing anchors are skipped")
    p.add_argument("--clock", choices=("cpu", "wall"), default="cpu",
                   help="clock that ratios and targets use (default cpu: "
                        "process CPU time, immune to other processes)")
    p.add_argument("--strict", action="store_true",
                   help="exit 1 when a target fails")
    a = p.parse_args(argv)
    quick = a.quick
    a.n = a.n or ([300, 1000] if quick else [1000, 10000])
    a.m = a.m or (5000 if quick else 100000)
    a.scalar = a.scalar or (1000 if quick else 10000)
    a.metpy = a.metpy or (100 if quick else 2000)
    a.cgal = a.cgal or (1000 if quick else 10000)
    a.repeats = a.repeats or (1 if quick else 3)
    for name in ("m", "scalar", "metpy", "cgal", "repeats"):
        if getattr(a, name) < 1:
            p.error(f"--{name} must be >= 1")
    if min(a.n) < 4:
        p.error("--n must be >= 4")
    return a


# ------------------------------------------------------------------ data
def smooth(np, x, y):
    """A smooth positive field on the unit square (a plausible sizing function)."""
    return 1.0 + 0.5 * np.sin(2.0 * np.pi * x) * np.cos(np.pi * y) + 0.25 * x * y


def make_data(np, n, m, seed):
    rng = np.random.default_rng([seed, n])
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    sites = np.vstack([corners, rng.random((n - 4, 2))])
    values = smooth(np, sites[:, 0], sites[:, 1])
    queries = 0.05 + 0.9 * rng.random((m, 2))
    return sites, values, queries


# ------------------------------------------------------------------ anchors
def load_anchors():
    """{name: module-ish or None}, {name: reason it is unavailable}."""
    have, why = {}, {}
    try:
        import scipy.interpolate
        import scipy.spatial
        have["scipy"] = scipy
    except Exception as exc:  # noqa: BLE001 - report any import failure
        why["scipy"] = repr(exc)
    try:
        from metpy.interpolate import natural_neighbor_to_points
        have["metpy"] = natural_neighbor_to_points
    except Exception as exc:  # noqa: BLE001
        why["metpy"] = repr(exc)
    try:
        from CGAL import CGAL_Interpolation, CGAL_Kernel, CGAL_Triangulation_2
        have["cgal"] = (CGAL_Kernel, CGAL_Triangulation_2, CGAL_Interpolation)
    except Exception as exc:  # noqa: BLE001
        why["cgal"] = repr(exc)
    return have, why


class CgalNN:
    """CGAL natural-neighbor interpolation, used per query as a user would.

    ``natural_neighbor_coordinates_2`` fills a list with (Point_2, unnormalized
    coordinate) pairs and returns (norm, ok); ``linear_interpolation`` then
    evaluates sum(lambda_i f_i) / norm from a Point_2 -> value map.
    """

    def __init__(self, mods, sites, values):
        kernel, t2, interp = mods
        self._Point_2 = kernel.Point_2
        self._nnc = interp.natural_neighbor_coordinates_2
        self._lin = interp.linear_interpolation
        pts = [kernel.Point_2(float(x), float(y)) for x, y in sites]
        self.dt = t2.Delaunay_triangulation_2()
        self.dt.insert(pts)
        self.data = interp.Data_access_double_2()
        for p, v in zip(pts, values.tolist()):
            self.data.set(p, v)

    def value(self, x, y):
        coords = []
        norm, ok = self._nnc(self.dt, self._Point_2(x, y), coords)
        if not ok:
            return math.nan
        return self._lin(coords, norm, self.data)


def cgal_build(mods, sites):
    kernel, t2, _ = mods
    pts = [kernel.Point_2(float(x), float(y)) for x, y in sites]
    dt = t2.Delaunay_triangulation_2()
    dt.insert(pts)
    return dt


# ------------------------------------------------------------------ timing
class Sample(float):
    """Wall seconds of one call; ``.cpu`` holds this process's CPU seconds.

    On a shared machine the CPU time is the robust figure (other processes
    stealing a core inflate wall time but not CPU time).
    """

    def __new__(cls, wall, cpu):
        obj = super().__new__(cls, wall)
        obj.cpu = cpu
        return obj


def timed(fn, *args):
    gc.collect()
    c0 = time.process_time()
    t0 = time.perf_counter()
    out = fn(*args)
    t1 = time.perf_counter()
    return Sample(t1 - t0, time.process_time() - c0), out


def snake_order(np, q):
    """The queries reordered along a boustrophedon sweep of sqrt(m) rows.

    Consecutive queries are then close, as the triangulator's are; the
    scalar path walks from its last answer, so this shows the walk's share.
    """
    rows = max(1, int(math.sqrt(len(q))))
    r = np.minimum((q[:, 1] * rows).astype(int), rows - 1)
    x = np.where(r % 2 == 0, q[:, 0], -q[:, 0])
    return q[np.lexsort((x, r))]


def scalar_loop(f, q):
    return [f(x, y) for x, y in q.tolist()]


class Series:
    """Samples of one measurement: seconds for ``count`` items per sample."""

    def __init__(self, label, count, unit):
        self.label, self.count, self.unit = label, count, unit
        self.seconds = []
        self.cpu_seconds = []

    def add(self, sample):
        self.seconds.append(float(sample))
        self.cpu_seconds.append(getattr(sample, "cpu", float(sample)))

    def per_item(self, cpu=False):
        """Per-item values (µs per query, or points per second)."""
        secs = self.cpu_seconds if cpu else self.seconds
        if self.unit == "pts/s":
            return [self.count / max(s, 1e-12) for s in secs]
        return [s / self.count * 1e6 for s in secs]

    def median(self, cpu=False):
        return statistics.median(self.per_item(cpu)) if self.seconds else None

    def as_dict(self):
        return {"label": self.label, "count": self.count, "unit": self.unit,
                "seconds": self.seconds, "cpu_seconds": self.cpu_seconds,
                "per_item": self.per_item(), "median": self.median(),
                "median_cpu": self.median(cpu=True)}


def cap(requested, est_per_item, budget):
    """Largest count <= requested whose estimated time fits in budget."""
    if est_per_item <= 0:
        return requested
    return max(1, min(requested, int(budget / est_per_item)))


# ------------------------------------------------------------------ one N
def bench_one_n(np, core, anchors, n, args, log):
    Delaunay, NNI, LinI = core
    sites, values, queries = make_data(np, n, args.m, args.seed)
    scipy = anchors.get("scipy")
    metpy_nn = anchors.get("metpy")
    cgal = anchors.get("cgal")

    # Calibration (also a warm-up): estimate per-query costs to cap counts.
    log(f"[N={n}] calibrating")
    t_build, tri = timed(Delaunay, sites)
    nn = NNI(sites, values, triangulation=tri)
    k = min(2000, args.m)
    t, _ = timed(nn, queries[:k])
    m_batch = cap(args.m, t / k, args.budget)
    k = min(200, args.scalar)
    t, _ = timed(scalar_loop, nn.value, queries[:k])
    m_scalar = cap(args.scalar, t / k, args.budget)
    m_metpy = m_cgal = 0
    if metpy_nn is not None:
        # One MetPy call triangulates first: fit fixed + slope from two sizes.
        k1, k2 = min(10, args.metpy), min(60, args.metpy)
        t1, _ = timed(metpy_nn, sites, values, queries[:k1])
        t2, _ = timed(metpy_nn, sites, values, queries[:k2])
        slope = (t2 - t1) / (k2 - k1) if k2 > k1 else t2 / k2
        fixed = max(0.0, t1 - k1 * slope)
        m_metpy = cap(args.metpy, max(slope, 1e-9), max(args.budget - fixed, 1e-3))
    if scipy is not None:
        # warm-up only: the first linalg call of a process starts BLAS threads
        stri = scipy.spatial.Delaunay(sites)
        scipy.interpolate.LinearNDInterpolator(stri, values)(queries[:1000])
    if cgal is not None:
        cg = CgalNN(cgal, sites, values)
        k = min(200, args.cgal)
        t, _ = timed(scalar_loop, cg.value, queries[:k])
        m_cgal = cap(args.cgal, t / k, args.budget)
        del cg

    S = {
        "build_ours": Series("Delaunay build (ours)", n, "pts/s"),
        "nn_setup_ours": Series("NN interpolator setup (ours)", n, "pts/s"),
        "nn_batch_ours": Series("NN batched (ours)", m_batch, "us/q"),
        "nn_scalar_ours": Series("NN scalar .value loop (ours)", m_scalar, "us/q"),
        "nn_scalar_sweep": Series("NN scalar loop, snake-sorted queries (ours, info)",
                                  m_scalar, "us/q"),
        "lin_batch_ours": Series("linear batched (ours)", m_batch, "us/q"),
    }
    sweep = snake_order(np, queries[:m_scalar])
    if scipy is not None:
        S["build_scipy"] = Series("Delaunay build (scipy/qhull)", n, "pts/s")
        S["lin_scipy"] = Series("LinearNDInterpolator (scipy)", m_batch, "us/q")
    if cgal is not None:
        S["build_cgal"] = Series("Delaunay build (CGAL, from Python list)", n, "pts/s")
        S["nn_cgal"] = Series("NN per-query loop (CGAL)", m_cgal, "us/q")
    if metpy_nn is not None:
        S["nn_metpy"] = Series("natural_neighbor_to_points (MetPy)", m_metpy, "us/q")

    res = {}
    for r in range(args.repeats):
        log(f"[N={n}] round {r + 1}/{args.repeats}")
        t, tri = timed(Delaunay, sites)
        S["build_ours"].add(t)
        t, nn = timed(NNI, sites, values, tri)
        S["nn_setup_ours"].add(t)
        t, res["nn_batch"] = timed(nn, queries[:m_batch])
        S["nn_batch_ours"].add(t)
        t, res["nn_scalar"] = timed(scalar_loop, nn.value, queries[:m_scalar])
        S["nn_scalar_ours"].add(t)
        t, res["nn_sweep"] = timed(scalar_loop, nn.value, sweep)
        S["nn_scalar_sweep"].add(t)
        lin = LinI(sites, values, triangulation=tri)
        t, res["lin_batch"] = timed(lin, queries[:m_batch])
        S["lin_batch_ours"].add(t)
        if scipy is not None:
            t, stri = timed(scipy.spatial.Delaunay, sites)
            S["build_scipy"].add(t)
            t, res["lin_scipy"] = timed(
                lambda q: scipy.interpolate.LinearNDInterpolator(stri, values)(q),
                queries[:m_batch])
            S["lin_scipy"].add(t)
        if cgal is not None:
            t, _ = timed(cgal_build, cgal, sites)
            S["build_cgal"].add(t)
            cg = CgalNN(cgal, sites, values)
            t, res["nn_cgal"] = timed(scalar_loop, cg.value, queries[:m_cgal])
            S["nn_cgal"].add(t)
            del cg
        if metpy_nn is not None:
            t, res["nn_metpy"] = timed(metpy_nn, sites, values, queries[:m_metpy])
            S["nn_metpy"].add(t)

    agree = agreement(np, nn, lin, sites, values, queries, res)
    return S, agree, (sites, values, queries, m_batch, m_scalar)


# ------------------------------------------------------------------ checks
def _maxdiff(np, a, b):
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    both_nan = np.isnan(a) & np.isnan(b)
    one_nan = np.isnan(a) ^ np.isnan(b)
    d = np.abs(np.where(both_nan | one_nan, 0.0, a - b))
    return {"n": int(len(a)), "max_abs": float(d.max()) if len(d) else 0.0,
            "nan_mismatch": int(one_nan.sum())}


def agreement(np, nn, lin, sites, values, queries, res):
    """Max |difference| between our values and each anchor on shared queries."""
    out = {}
    batch = res["nn_batch"]
    out["nn_batch NaN (queries inside hull)"] = {
        "n": int(len(batch)), "max_abs": 0.0,
        "nan_mismatch": int(np.isnan(batch).sum())}
    k = len(res["nn_scalar"])
    out["nn_scalar vs nn_batch (ours)"] = _maxdiff(np, res["nn_scalar"], batch[:k])
    if "nn_metpy" in res:
        k = len(res["nn_metpy"])
        out["nn_batch vs MetPy"] = _maxdiff(np, batch[:k], res["nn_metpy"])
    if "nn_cgal" in res:
        k = min(len(res["nn_cgal"]), len(batch))
        out["nn_batch vs CGAL"] = _maxdiff(np, batch[:k], res["nn_cgal"][:k])
    if "lin_scipy" in res:
        out["lin_batch vs scipy LinearND"] = _maxdiff(
            np, res["lin_batch"], res["lin_scipy"])
    # weights(): indices into sites, weights >= 0 summing to 1, reproducing value().
    worst_sum = worst_val = 0.0
    negative = 0
    for x, y in queries[:200].tolist():
        idx, w = nn.weights(x, y)
        worst_sum = max(worst_sum, abs(float(np.sum(w)) - 1.0))
        worst_val = max(worst_val, abs(float(np.dot(w, values[idx])) - nn.value(x, y)))
        negative += int(np.sum(w < -1e-15))
    out["weights(): |sum-1|, |w.f - value|"] = {
        "n": 200, "max_abs": max(worst_sum, worst_val), "nan_mismatch": negative}
    # Linear precision: natural-neighbor coordinates reproduce an affine field.
    aff = 0.3 + 2.0 * sites[:, 0] - 1.5 * sites[:, 1]
    nn_aff = type(nn)(sites, aff, triangulation=nn.tri)
    q = queries[:5000]
    out["affine reproduction (ours)"] = _maxdiff(
        np, nn_aff(q), 0.3 + 2.0 * q[:, 0] - 1.5 * q[:, 1])
    for rec in out.values():
        rec["ok"] = rec["max_abs"] <= AGREE_TOL and rec["nan_mismatch"] == 0
    return out


# ------------------------------------------------------------------ report
def fmt_num(x):
    if x is None:
        return "n/a"
    if x >= 1000:
        return f"{x:,.0f}"
    if x >= 10:
        return f"{x:.1f}"
    return f"{x:.2f}"


def speed_phrase(ours, ref, name, unit):
    """'3.2x faster than NAME' (ours vs ref, both per item)."""
    if ours is None or ref is None or ours <= 0 or ref <= 0:
        return ""
    s = ref / ours if unit != "pts/s" else ours / ref
    if s >= 1:
        return f"{s:.2f}x faster than {name}"
    return f"{1 / s:.2f}x slower than {name}"


def ratio_cell(key, S):
    med = {k: v.median(CLOCK["cpu"]) for k, v in S.items()}
    m = med.get(key)
    unit = S[key].unit
    refs = {
        "nn_batch_ours": [("nn_cgal", "CGAL"), ("nn_metpy", "MetPy")],
        "nn_scalar_ours": [("nn_cgal", "CGAL"), ("nn_metpy", "MetPy")],
        "nn_scalar_sweep": [("nn_scalar_ours", "random order")],
        "lin_batch_ours": [("lin_scipy", "scipy")],
        "build_ours": [("build_scipy", "scipy"), ("build_cgal", "CGAL")],
    }.get(key, [])
    return "; ".join(p for p in (speed_phrase(m, med.get(rk), name, unit)
                                 for rk, name in refs if rk in med) if p)


def table(S):
    order = ["nn_batch_ours", "nn_scalar_ours", "nn_scalar_sweep", "lin_batch_ours",
             "nn_cgal", "nn_metpy", "lin_scipy",
             "build_ours", "nn_setup_ours", "build_scipy", "build_cgal"]
    clock = "CPU" if CLOCK["cpu"] else "wall"
    rows = [f"| measurement | items | unit | median, CPU time | median, wall time "
            f"| wall min – max | ratio ({clock} medians) |",
            "|---|---:|---|---:|---:|---|---|"]
    for key in order:
        if key not in S:
            continue
        s = S[key]
        vals = s.per_item()
        unit = "µs/query" if s.unit == "us/q" else "points/s"
        rows.append(
            f"| {s.label} | {s.count:,} | {unit} | {fmt_num(s.median(cpu=True))} | "
            f"{fmt_num(s.median())} | {fmt_num(min(vals))} – {fmt_num(max(vals))} | "
            f"{ratio_cell(key, S)} |")
    return "\n".join(rows)


def agreement_table(agree):
    rows = ["| check | queries | max abs diff | NaN mismatches | |",
            "|---|---:|---:|---:|---|"]
    for name, r in agree.items():
        rows.append(f"| {name} | {r['n']:,} | {r['max_abs']:.2e} | "
                    f"{r['nan_mismatch']} | {'ok' if r['ok'] else '**FAIL**'} |")
    return "\n".join(rows)


def targets(S, n):
    """[(text, passed or None when unmeasured, detail)] at site count n.

    Judged on the medians of the chosen clock (``--clock``); the other
    clock's figure is quoted alongside.
    """
    out = []
    main_cpu = CLOCK["cpu"]
    main_name, other_name = ("CPU", "wall") if main_cpu else ("wall", "CPU")

    def med(key, cpu):
        return S[key].median(cpu) if key in S else None

    if "nn_metpy" in S:
        s, so = (med("nn_metpy", c) / med("nn_batch_ours", c) for c in (main_cpu, not main_cpu))
        out.append((f"batched NN >= {TARGET_METPY_SPEEDUP:.0f}x faster than MetPy (N={n})",
                    s >= TARGET_METPY_SPEEDUP,
                    f"{s:.1f}x ({other_name} time: {so:.1f}x)"))
    else:
        out.append(("batched NN vs MetPy", None, "MetPy unavailable"))
    if "nn_cgal" in S:
        for key, limit, text in (
                ("nn_batch_ours", TARGET_CGAL_RATIO,
                 f"batched NN no slower per query than CGAL (N={n})"),
                ("nn_scalar_ours", TARGET_SCALAR_CGAL,
                 f"scalar path within {TARGET_SCALAR_CGAL:.0f}x of CGAL per query (N={n})")):
            r, ro = (med(key, c) / med("nn_cgal", c) for c in (main_cpu, not main_cpu))
            out.append((text, r <= limit,
                        f"{med(key, main_cpu):.2f} vs {med('nn_cgal', main_cpu):.2f} "
                        f"µs/query = {r:.2f}x CGAL's time, limit {limit:g}x "
                        f"({other_name} time: {ro:.2f}x)"))
    else:
        out.append(("batched NN / scalar path vs CGAL", None, "CGAL unavailable"))
    b, bo = med("build_ours", main_cpu), med("build_ours", not main_cpu)
    gap = "" if b >= TARGET_BUILD_RATE else f", {TARGET_BUILD_RATE / b:.2f}x short"
    out.append((f"Delaunay build >= {TARGET_BUILD_RATE:,.0f} points/s (N={n})",
                b >= TARGET_BUILD_RATE,
                f"{b:,.0f} points/s{gap} ({other_name} time: {bo:,.0f} points/s)"))
    return out


def target_lines(tg, quick):
    lines = []
    for text, ok, detail in tg:
        tag = "SKIP" if ok is None else ("PASS" if ok else "FAIL")
        lines.append(f"- **{tag}** {text}: {detail}")
    if quick:
        lines.append("- (--quick run: small sizes, indicative only)")
    return "\n".join(lines)


def environment(np, anchors_missing):
    env = {
        "python": sys.version.split()[0],
        "executable": sys.executable,
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()),
        "packages": _venv.package_versions(["numpy", "scipy", "metpy", "cgal"]),
        "anchors_missing": anchors_missing,
    }
    env["packages"]["numpy"] = np.__version__
    return env


def profile_ours(core, sites, values, queries, m_batch, m_scalar):
    import cProfile
    import io
    import pstats
    Delaunay, NNI, _ = core
    text = []
    pr = cProfile.Profile()
    pr.enable()
    tri = Delaunay(sites)
    pr.disable()
    text.append(("Delaunay build", pr))
    nn = NNI(sites, values, triangulation=tri)
    pr = cProfile.Profile()
    pr.enable()
    nn(queries[:m_batch])
    pr.disable()
    text.append((f"NN batched, {m_batch} queries", pr))
    pr = cProfile.Profile()
    pr.enable()
    scalar_loop(nn.value, queries[:m_scalar])
    pr.disable()
    text.append((f"NN scalar loop, {m_scalar} queries", pr))
    out = []
    for title, p in text:
        buf = io.StringIO()
        st = pstats.Stats(p, stream=buf)
        st.strip_dirs().sort_stats("tottime").print_stats(12)
        body = buf.getvalue()
        body = body[body.find("   ncalls"):] if "   ncalls" in body else body
        out.append(f"### {title} (top by tottime)\n\n```\n{body.rstrip()}\n```")
    return "\n\n".join(out)


# ------------------------------------------------------------------ main
def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse_args(argv)
    CLOCK["cpu"] = args.clock == "cpu"
    _venv.reexec_in_venv(__file__, argv, no_venv=args.no_venv)
    _venv.add_repo_to_path()

    import numpy as np
    from sizingwb.core.delaunay import Delaunay
    from sizingwb.core.interpolation import (LinearInterpolator,
                                             NaturalNeighborInterpolator)
    core = (Delaunay, NaturalNeighborInterpolator, LinearInterpolator)

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    anchors, missing = load_anchors()
    for name, why in missing.items():
        log(f"[bench] anchor {name} unavailable: {why}")
    env = environment(np, missing)
    log(f"[bench] python {env['python']} numpy {np.__version__} "
        f"anchors {[k for k in anchors]}")

    t_start = time.time()
    per_n, sections, all_ok = {}, [], True
    last = None
    for n in args.n:
        S, agree, last = bench_one_n(np, core, anchors, n, args, log)
        per_n[n] = (S, agree)
        all_ok &= all(r["ok"] for r in agree.values())
    n_top = max(args.n)
    tg = targets(per_n[n_top][0], n_top)
    env["loadavg_end"] = list(os.getloadavg())
    env["wall_seconds"] = round(time.time() - t_start, 1)

    head = (f"# Interpolation benchmark\n\n"
            f"python {env['python']}, numpy {env['packages']['numpy']}, "
            f"scipy {env['packages']['scipy']}, MetPy {env['packages']['metpy']}, "
            f"cgal {env['packages']['cgal']}; {env['cpus']} CPUs, load average "
            f"{env['loadavg_start'][0]:.2f} at start, {env['loadavg_end'][0]:.2f} at end; "
            f"{args.repeats} interleaved round(s), medians quoted; "
            f"{time.strftime('%Y-%m-%d %H:%M')}.\n\n"
            f"Sites uniform in the unit square (corners included), values "
            f"1 + 0.5 sin(2πx) cos(πy) + 0.25xy; queries uniform in "
            f"[0.05, 0.95]², the slow paths on leading subsets of them. "
            f"µs/query = one sample's time / its query count. CPU time is "
            f"this process's (BLAS pinned to one thread; every measured path is "
            f"single-threaded), so it is what survives other load on the "
            f"machine; ratios and targets use {args.clock} time.")
    sections.append(head)
    for n, (S, agree) in per_n.items():
        sections.append(f"## N = {n:,} sites\n\n{table(S)}\n\n"
                        f"Agreement (tolerance {AGREE_TOL:g}):\n\n{agreement_table(agree)}")
    sections.append(f"## Targets (issue 2), judged on {args.clock} time\n\n"
                    f"{target_lines(tg, args.quick)}")
    if not all_ok:
        sections.append("## !!! AGREEMENT FAILURE !!!\n\nOur interpolated values "
                        "differ from an anchor beyond tolerance: see the agreement "
                        "tables. This is a correctness signal, not noise.")
    prof = None
    if args.profile:
        log("[bench] profiling")
        prof = profile_ours(core, *last)
        sections.append(f"## Profile (ours, N = {n_top:,})\n\n{prof}")
    md = "\n\n".join(sections) + "\n"
    print(md)

    md_path = args.md or (None if args.quick else DEFAULT_MD)
    if md_path:
        os.makedirs(os.path.dirname(os.path.abspath(md_path)), exist_ok=True)
        with open(md_path, "w") as fh:
            fh.write(md)
        log(f"[bench] wrote {md_path}")
    if args.json:
        data = {
            "environment": env,
            "args": {k: v for k, v in vars(args).items()},
            "results": {str(n): {"measurements": {k: s.as_dict() for k, s in S.items()},
                                 "agreement": agree}
                        for n, (S, agree) in per_n.items()},
            "targets": [{"target": t, "pass": ok, "detail": d} for t, ok, d in tg],
            "agreement_ok": all_ok,
            "profile": prof,
        }
        with open(args.json, "w") as fh:
            json.dump(data, fh, indent=1)
        log(f"[bench] wrote {args.json}")
    if not all_ok:
        print("!!! AGREEMENT FAILURE: our values disagree with an anchor !!!",
              file=sys.stderr)
        return 3
    if args.strict and any(ok is False for _, ok, _ in tg):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
