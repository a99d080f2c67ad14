"""Benchmark: time per triangle and peak memory of our triangulator, 10^3 to 10^6 triangles (issue 14, item 6).

Run with Debian's interpreter (it has FreeCAD and matplotlib)::

    /usr/bin/python3 bench/scaling.py                 # 10^3 .. 10^6, about 10 minutes
    /usr/bin/python3 bench/scaling.py --quick         # 10^3 .. 3 10^4, under a minute
    /usr/bin/python3 bench/scaling.py --max 300000    # stop earlier

Two cases, one CAD face each, every size in a child process of its own
(so its peak memory is its own):

* **plate**: a 100 x 100 mm planar face, global size h, a boundary layer on
  its bottom edge (first size h / 10, 5 layers, growth 1.5: every length
  scales with h; the layer's triangles go as h^-1, the rest as h^-2);
* **sphere**: a full sphere of radius 10 mm, global size h and spanning
  angle 20 degrees (curvature sizing is built but h stays below d_phi).

The global size of each target count is extrapolated from the two runs
closest to it (n ~ h^-p, p fitted; 2 at first), a small size run again
(up to 3 times) when its count missed the target by more than 1.5x; the
counts reached are printed beside the targets.  Timed, in the child: ``sizingwb.mesh(field)`` (the
triangulator, with ``workers=1`` when the API takes it: one face), median
of several runs at small sizes (``--min-seconds`` per size), and the field
build separately; process CPU time is the clock (single-threaded; the
machine is shared), wall time is printed too.  Peak memory: the child's
``ru_maxrss`` (it includes FreeCAD's import, printed as the baseline).

Targets: time per triangle flat within 1.5x (max / min over the sizes, per
case); peak memory under 2 GB at 10^6 triangles.  Writes
``bench/results/scaling.md`` and ``docs/images/scaling.png`` on a full run
(``--md`` / ``--png`` to choose), ``--json`` the rows; ``--replot JSON``
redraws the table and plot from such a file.
"""

import argparse
import inspect
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)

CASES = ("plate", "sphere")
TARGETS = (1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6)
PNG = os.path.join(C.REPO_ROOT, "docs", "images", "scaling.png")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    ap.add_argument("--max", type=float, default=1e6, help="largest target count")
    ap.add_argument("--quick", action="store_true", help="up to 3e4 triangles")
    ap.add_argument("--min-seconds", type=float, default=3.0,
                    help="repeat a size until its runs took this long (at most 5 runs)")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per size")
    ap.add_argument("--md", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--json", default=None)
    ap.add_argument("--replot", default=None, help="tables and plot from a --json file")
    ap.add_argument("--one", nargs=2, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.quick:
        a.max = min(a.max, 3e4)
        a.min_seconds = min(a.min_seconds, 1.0)
    full = not a.quick and a.max >= 1e6 and a.one is None
    if a.md is None and (full or a.replot):
        a.md = os.path.join(C.RESULTS_DIR, "scaling.md")
    if a.png is None and (full or a.replot):
        a.png = PNG
    return a


# ------------------------------------------------------------ child
def make_field(case, h):
    import FreeCAD
    import Part
    import sizingwb
    if case == "plate":
        face = Part.makePlane(100.0, 100.0)
        field = sizingwb.SizingField(face, global_size=h)
        bottom = [e for e in face.Edges
                  if abs(e.Vertexes[0].Point.y) < 1e-9 and abs(e.Vertexes[-1].Point.y) < 1e-9]
        field.add_boundary_layer(bottom, first_size=h / 10.0, layers=5, growth=1.5)
        return field
    if case == "sphere":
        face = Part.makeSphere(10.0, FreeCAD.Vector(0, 0, 0)).Faces[0]
        return sizingwb.SizingField(face, global_size=h, max_spanning_angle=20.0)
    raise ValueError(case)


def run_one(case, h, min_seconds):
    C.setup_paths()
    import sizingwb
    kw = {}
    params = inspect.signature(sizingwb.mesh).parameters
    from sizingwb import mesher
    if "workers" in params or "workers" in inspect.signature(mesher.mesh).parameters:
        kw["workers"] = 1
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    field = make_field(case, h)
    c0, w0 = time.process_time(), time.perf_counter()
    field.build(max_triangles=None)
    build_cpu, build_wall = time.process_time() - c0, time.perf_counter() - w0
    cpu, wall, n = [], [], None
    spent = 0.0
    while not cpu or (spent < min_seconds and len(cpu) < 5):
        c0, w0 = time.process_time(), time.perf_counter()
        res = sizingwb.mesh(field, **kw)
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
        spent += wall[-1]
        n = int(len(res.triangles))
        del res
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print("RESULT " + json.dumps({
        "case": case, "h": h, "triangles": n, "runs": len(cpu),
        "mesh_cpu_s": statistics.median(cpu), "mesh_wall_s": statistics.median(wall),
        "build_cpu_s": build_cpu, "build_wall_s": build_wall,
        "background_vertices": int(sum(len(fs.background_points) for fs in field.faces)),
        "baseline_rss_mb": base / 1024.0, "peak_rss_mb": peak / 1024.0}), flush=True)


def child(args, case, h):
    cmd = [sys.executable, os.path.abspath(__file__), "--one", case, repr(h),
           "--min-seconds", repr(args.min_seconds)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"case": case, "h": h, "error": "timeout after %.0f s" % args.timeout}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
    return {"case": case, "h": h, "error": "crash (exit %d): %s" % (p.returncode,
                                                                    " | ".join(tail))}


def fit_h(runs, target):
    """Global size expected to give ``target`` triangles: n ~ h^-p through the
    two runs closest to the target (p = 2 with one run, clipped to [1, 2.5])."""
    runs = sorted(runs, key=lambda r: abs(math.log(r["triangles"] / target)))
    a = runs[0]
    p = 2.0
    if len(runs) >= 2 and runs[1]["h"] != a["h"] and runs[1]["triangles"] != a["triangles"]:
        b = runs[1]
        p = math.log(a["triangles"] / b["triangles"]) / math.log(b["h"] / a["h"])
        p = min(max(p, 1.0), 2.5)
    return a["h"] * (a["triangles"] / target) ** (1.0 / p)


def first_h(case, target):
    area = 100.0 * 100.0 if case == "plate" else 4.0 * math.pi * 10.0 ** 2
    return math.sqrt(area / (target * math.sqrt(3.0) / 4.0))


# ------------------------------------------------------------ tables, plot
HEADER = ["case", "target", "triangles", "h (mm)", "mesh CPU s", "mesh wall s",
          "us / triangle (CPU)", "field build CPU s", "peak RSS MB (baseline)"]


def us_per_tri(r):
    return 1e6 * r["mesh_cpu_s"] / r["triangles"]


def table_rows(rows):
    out = []
    for r in rows:
        if "error" in r:
            out.append([r["case"], "%.0e" % r.get("target", 0), "-", "%.4g" % r["h"], "-",
                        "-", "-", "-", "ERROR " + r["error"][:60]])
            continue
        out.append([r["case"], "%.0e" % r.get("target", 0), r["triangles"], "%.4g" % r["h"],
                    "%.3g" % r["mesh_cpu_s"], "%.3g" % r["mesh_wall_s"],
                    "%.1f" % us_per_tri(r), "%.3g" % r["build_cpu_s"],
                    "%.0f (%.0f)" % (r["peak_rss_mb"], r["baseline_rss_mb"])])
    return out


def verdicts(rows):
    lines = []
    for case in CASES:
        ok = sorted([r for r in rows if r["case"] == case and "error" not in r],
                    key=lambda r: r["triangles"])
        if len(ok) < 2:
            continue
        t = [us_per_tri(r) for r in ok]
        spread = max(t) / min(t)
        lines.append("%s: time per triangle %.1f to %.1f us over %d to %d triangles: "
                     "max / min %.2f (target <= 1.5: %s)" % (
                         case, min(t), max(t), ok[0]["triangles"], ok[-1]["triangles"],
                         spread, "PASS" if spread <= 1.5 else "FAIL"))
        big = [r for r in ok if r["triangles"] >= 0.9e6]
        if big:
            m = max(r["peak_rss_mb"] for r in big)
            lines.append("%s: peak memory at %d triangles %.0f MB (target < 2048 MB: %s)" % (
                case, big[-1]["triangles"], m, "PASS" if m < 2048 else "FAIL"))
        else:
            lines.append("%s: no run reached 10^6 triangles (memory target not judged)" % case)
    return lines


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for case, mk in zip(CASES, ("o-", "s-")):
        ok = sorted([r for r in rows if r["case"] == case and "error" not in r],
                    key=lambda r: r["triangles"])
        if not ok:
            continue
        n = [r["triangles"] for r in ok]
        t = [us_per_tri(r) for r in ok]
        a1.plot(n, t, mk, label="%s (max / min %.2f)" % (case, max(t) / min(t)))
        a2.plot(n, [r["peak_rss_mb"] for r in ok], mk, label=case)
    lo = min([r["triangles"] for r in rows if "error" not in r] or [1e3])
    for a in (a1, a2):
        a.set_xscale("log")
        a.set_xlabel("triangles")
        a.grid(True, which="both", alpha=0.3)
        a.legend()
    a1.set_ylim(bottom=0)
    a1.set_ylabel("mesh CPU time per triangle (us)")
    a1.set_title("sizingwb triangulator: time per triangle")
    a2.axhline(2048, color="r", lw=0.8, ls="--")
    a2.text(lo, 2048, " 2 GB target", va="bottom", color="r", fontsize=8)
    a2.set_yscale("log")
    a2.set_ylabel("peak RSS of the process (MB)")
    a2.set_title("peak memory (FreeCAD import included)")
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report(args, rows, head):
    print()
    print(C.text_table(HEADER, table_rows(rows)))
    print()
    v = verdicts(rows)
    print("\n".join(v))
    if args.md:
        text = "\n".join(head) + "\n\n" + C.md_table(HEADER, table_rows(rows)) + "\n\n" + \
            "\n".join("* " + x for x in v) + "\n\n![scaling](../../docs/images/scaling.png)\n"
        print("wrote", C.write_result(args.md, text))
    if args.png:
        print("wrote", plot(rows, args.png))


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    if args.one:
        run_one(args.one[0], float(args.one[1]), args.min_seconds)
        return 0
    head = ["# Scaling of the triangulator (issue 14, item 6)", "", C.machine_info(), "",
            "One face per case (plate: 100 x 100 mm with a boundary layer of 5 layers, first "
            "size h / 10, growth 1.5, on the bottom edge; sphere: radius 10 mm, phi = 20 "
            "degrees); each size in its own process; mesh CPU time = sizingwb.mesh(field), "
            "median of up to 5 runs; peak RSS = the process's ru_maxrss."]
    if args.replot:
        with open(args.replot) as fh:
            rows = json.load(fh)
        report(args, rows, head)
        return 0
    print("\n".join(head), flush=True)
    targets = [t for t in TARGETS if t <= args.max * 1.0001]
    rows = []
    tries = {c: [] for c in args.cases}     # every run of a case, for the fit
    h = {c: first_h(c, targets[0]) for c in args.cases}
    for t in targets:
        for case in list(args.cases):
            for attempt in range(3):
                r = child(args, case, fit_h(tries[case], t) if tries[case] else h[case])
                r["target"] = t
                if "error" in r:
                    break
                tries[case].append(r)
                # small sizes are cheap: run again when the count missed by 1.5x
                if r["triangles"] > 1e5 or 1 / 1.5 <= r["triangles"] / t <= 1.5:
                    break
            rows.append(r)
            print(C.text_table(HEADER, table_rows([r])).splitlines()[-1], flush=True)
            if "error" in r:
                args.cases.remove(case)
        if not args.cases:
            break
    report(args, rows, head)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
