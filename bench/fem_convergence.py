"""The paper's claim, quantified by CalculiX: graded vs uniform sizing.

Plate with a hole in tension (``sizingwb.femcase``: W = 100, L = 200,
t = 1, d = 20 mm, steel, 100 MPa gross), 6-node shells (S6), solved by
CalculiX through FreeCAD FEM's own objects.  Error = |Kt_net - 2.512| /
2.512 against Heywood's formula, for

* uniform sizes h (the whole plate at h);
* graded sizing: a boundary layer on the hole's edge, first size h0,
  growth 1.3, up to the global size 20 mm.

For each, the FEM node count needed to reach 2 % (interpolated in log-log
between the two runs around 2 %) and the ratio; the plot of error against
FEM nodes goes to ``docs/images/fem_convergence.png`` and the table to
``bench/results/fem_convergence.md``.

Run: ``/usr/bin/python3 bench/fem_convergence.py`` (about 5 minutes on the
shared 2 cores; ``--quick`` runs three sizes of each).
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common  # noqa: E402

UNIFORM = (10.0, 8.0, 6.0, 5.0, 4.0, 3.0, 2.5, 2.0, 1.6)
GRADED = (8.0, 6.0, 4.0, 3.0, 2.0, 1.5, 1.0, 0.7)
QUICK_UNIFORM = (6.0, 3.0, 2.0)
QUICK_GRADED = (2.0, 1.0, 0.5)
GLOBAL = 20.0
TARGET = 0.02


def run(kind, h, order=2):
    import sizingwb
    from sizingwb import femcase
    shape = femcase.plate_shape()
    if kind == "uniform":
        field = femcase.plate_field(shape, h)
    else:
        field = femcase.plate_field(shape, GLOBAL, hole_size=h)
    t0 = time.perf_counter()
    result = sizingwb.mesh(field)
    t_mesh = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        kt, nodes = femcase.solve_plate(result, order, tmp, shape=shape)
        t_ccx = time.perf_counter() - t0
    err = abs(kt - femcase.KT_HEYWOOD) / femcase.KT_HEYWOOD
    return {"kind": kind, "h": h, "order": order, "kt": kt, "error": err, "fem_nodes": nodes,
            "corner_nodes": int(len(result.points)), "elements": int(len(result.triangles)),
            "mesh_s": t_mesh, "ccx_s": t_ccx}


def nodes_at(rows, target=TARGET):
    """FEM nodes from which on every run is within ``target``: log-log
    interpolation between the last run above it and the next run (rows
    sorted by node count); None when the finest run is above it."""
    rows = sorted(rows, key=lambda r: r["fem_nodes"])
    above = [i for i, r in enumerate(rows) if r["error"] > target]
    if not above:
        return float(rows[0]["fem_nodes"]) if rows else None
    i = above[-1]
    if i == len(rows) - 1:
        return None
    a, b = rows[i], rows[i + 1]
    la, lb = math.log(a["error"]), math.log(b["error"])
    s = (math.log(target) - la) / (lb - la)
    return math.exp(math.log(a["fem_nodes"])
                    + s * (math.log(b["fem_nodes"]) - math.log(a["fem_nodes"])))


def plot(rows, path, n_uniform, n_graded):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    graded = "graded: h on the hole (boundary layer, growth 1.3), 20 mm elsewhere"
    for kind, style, label in (("uniform", "o-", "uniform size h"),
                               ("graded", "s-", graded)):
        rs = sorted((r for r in rows if r["kind"] == kind), key=lambda r: r["fem_nodes"])
        ax.loglog([r["fem_nodes"] for r in rs], [100 * r["error"] for r in rs], style,
                  label=label)
        for r in rs:
            ax.annotate("%g" % r["h"], (r["fem_nodes"], 100 * r["error"]),
                        textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.axhline(100 * TARGET, color="grey", ls="--", lw=0.8)
    ax.text(ax.get_xlim()[0] * 1.1, 100 * TARGET * 1.08, "2 %", color="grey", fontsize=8)
    for n, c in ((n_uniform, "C0"), (n_graded, "C1")):
        if n:
            ax.axvline(n, color=c, ls=":", lw=0.8)
    ratio = (" - %.1fx fewer nodes at 2 %%" % (n_uniform / n_graded)
             if n_uniform and n_graded else "")
    ax.set_title("Plate with a hole, S6 shells, CalculiX%s" % ratio, fontsize=9)
    ax.set_xlabel("FEM nodes (corner + midside)")
    ax.set_ylabel("|Kt_net - 2.512| / 2.512 (%)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--png", default=os.path.join(_common.REPO_ROOT, "docs", "images",
                                                  "fem_convergence.png"))
    ap.add_argument("--md", default=os.path.join(_common.RESULTS_DIR, "fem_convergence.md"))
    ap.add_argument("--json")
    ap.add_argument("--replot", metavar="JSON", help="only redraw the PNG from a --json file")
    args = ap.parse_args(argv)
    if args.replot:
        with open(args.replot) as f:
            data = json.load(f)
        plot(data["rows"], args.png, data["uniform_nodes"], data["graded_nodes"])
        return 0
    _common.setup_paths()
    rows = []
    uniform = QUICK_UNIFORM if args.quick else UNIFORM
    graded = QUICK_GRADED if args.quick else GRADED
    for kind, sizes in (("graded", graded), ("uniform", uniform)):
        for h in sizes:
            r = run(kind, h)
            rows.append(r)
            print("%-8s h=%-5g FEM nodes %6d  Kt_net %.4f  error %5.2f %%  (mesh %.1f s, "
                  "ccx %.1f s)" % (kind, h, r["fem_nodes"], r["kt"], 100 * r["error"],
                                   r["mesh_s"], r["ccx_s"]), flush=True)
    n_u = nodes_at([r for r in rows if r["kind"] == "uniform"])
    n_g = nodes_at([r for r in rows if r["kind"] == "graded"])
    ratio = n_u / n_g if n_u and n_g else None
    print("nodes at 2 %%: uniform %s, graded %s, ratio %s"
          % (n_u and "%.0f" % n_u, n_g and "%.0f" % n_g, ratio and "%.2f" % ratio))
    plot(rows, args.png, n_u, n_g)
    if not args.quick:
        with open(args.md, "w") as f:
            f.write("# Plate with a hole: graded vs uniform sizing (S6, CalculiX)\n\n")
            f.write("`/usr/bin/python3 bench/fem_convergence.py`; %s\n\n" % _common.machine_info())
            f.write("| sizing | h (mm) | FEM nodes | elements | Kt_net | error vs 2.512 |\n")
            f.write("| --- | --- | --- | --- | --- | --- |\n")
            for r in rows:
                f.write("| %s | %g | %d | %d | %.4f | %.2f %% |\n"
                        % (r["kind"], r["h"], r["fem_nodes"], r["elements"], r["kt"],
                           100 * r["error"]))
            f.write("\nFEM nodes to reach 2 %%: uniform %.0f, graded %.0f: **%.1fx fewer** "
                    "with graded sizing.\n" % (n_u or float("nan"), n_g or float("nan"),
                                                ratio or float("nan")))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "uniform_nodes": n_u, "graded_nodes": n_g,
                       "ratio": ratio}, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
