"""Benchmark: per-face field build time, background-vertex counts and mesh
time per triangle on the shared models, this tree against a baseline tree
(issue 14, items 3 and 5).

Run with Debian's interpreter (it has FreeCAD)::

    /usr/bin/python3 bench/field_build.py                   # against ../main
    /usr/bin/python3 bench/field_build.py --base /path/to/tree --models CrankArm.brep
    /usr/bin/python3 bench/field_build.py --no-mesh          # field build only

Per model (``../shared/models``; the bundled sample part is ``sample``):
``SizingField(shape, global_size=d/40, min_size=d/4000,
max_spanning_angle=20).build()`` then ``sizingwb.mesh(field)``, d the
bounding-box diagonal.  Every (tree, model) pair runs in a fresh
subprocess (so the two trees' modules never mix), one core (BLAS pinned),
the trees interleaved per model and each pair ``--repeats`` times; the
figures quoted are medians of CPU time of the subprocess's timed calls.

Printed per model and tree: the median field-build CPU time per face
(each face's ``SizingField._build_one``, timed by a wrapper in the
subprocess; the whole ``build()``, with the shared edge mesh, in CPU seconds
too), background vertices (total, the
largest face, and how many of them are not boundary nodes), the
curvature source's proposals (quadtree leaves inside the face, total and
the largest face: what the epsilon filter has to judge), mesh CPU time
per triangle, triangle count, min angle, share of angles under 20 degrees,
mean gamma (radius ratio), and size conformance (median and 5th / 95th
percentile of edge length over the field's size at the edge midpoint).
The ratio columns are base / this tree (above 1: this tree is faster).
Full runs write ``bench/results/field_build.md``.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)

DEFAULT_MODELS = ["sample", "face_recognition_sample_part.stp", "as1-oc-214.stp",
                  "CrankArm.brep", "bug24595_281390.stp", "bug24283_spheres.stp",
                  "bug27453_165-174_piattello.stp"]

_CHILD = r'''
import json, os, statistics, sys, time
for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[v] = "1"
repo, model, do_mesh = sys.argv[1], sys.argv[2], sys.argv[3] == "1"
sys.path.insert(0, repo)
sys.path.append("/usr/lib/freecad-python3/lib")
import FreeCAD, Part  # noqa
if sys.path[0] != repo:
    sys.path.remove(repo)
    sys.path.insert(0, repo)
import numpy as np
import sizingwb
from sizingwb.core import quality as Q
if model == "sample":
    from sizingwb.cad.sample import sample_part
    shape = sample_part()
else:
    shape = Part.Shape()
    shape.read(os.path.join(os.environ["SIZINGWB_MODELS"], model))
d = shape.BoundBox.DiagonalLength
field = sizingwb.SizingField(shape, global_size=d / 40, min_size=d / 4000,
                             max_spanning_angle=20)
# per-face CPU time (FaceSizing.build_time is wall time, noisy on a shared machine)
cpu_times = []
_one = sizingwb.api.SizingField._build_one
def _timed_one(self, *a, **k):
    c = time.process_time()
    try:
        return _one(self, *a, **k)
    finally:
        cpu_times.append(time.process_time() - c)
sizingwb.api.SizingField._build_one = _timed_one
c0 = time.process_time()
field.build()
build_cpu = time.process_time() - c0
ok = [fs for fs in field.faces if fs.ok]
out = {"faces": len(field.faces), "faces_ok": len(ok), "build_cpu": build_cpu,
       "face_times": cpu_times,
       "bg": [len(fs.background) for fs in ok],
       "bg_inner": [int(sum(1 for s in fs.sources[4:] if s != "boundary")) for fs in ok],
       "proposed": [fs.curvature_report.proposed if fs.curvature_report is not None else 0
                    for fs in ok]}
if do_mesh:
    c0 = time.process_time()
    res = sizingwb.mesh(field)
    out["mesh_cpu"] = time.process_time() - c0
    out["triangles"] = int(len(res.triangles))
    ang = Q.triangle_angles(res.points, res.triangles)
    out["min_angle"] = float(ang.min())
    out["below20"] = float((ang.min(axis=1) < 20.0).mean())
    out["gamma"] = float(Q.radius_ratio(res.points, res.triangles).mean())
    ratios = []
    for fi, st in enumerate(res.stats["faces"]):
        loc = st.get("local_triangles") if isinstance(st, dict) else None
        fs = field.faces[fi]
        if loc is None or not len(loc) or not fs.ok:
            continue
        pts = res.points[res.face_nodes[fi]]
        r, _ = Q.size_conformance(pts, loc, fs.sizes_at, uv=res.face_uv[fi])
        ratios.append(r)
    if ratios:
        r = np.concatenate(ratios)
        out["conf"] = [float(np.percentile(r, 5)), float(np.median(r)),
                       float(np.percentile(r, 95))]
print("RESULT " + json.dumps(out))
'''


def parse(argv):
    here = C.REPO_ROOT
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", default=os.path.normpath(os.path.join(here, "..", "main")),
                    help="baseline tree (default ../main); '' for this tree only")
    ap.add_argument("--models", nargs="*", default=DEFAULT_MODELS)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--no-mesh", action="store_true")
    ap.add_argument("--md", default=None, help="results file (default: "
                    "bench/results/field_build.md on a full run)")
    ap.add_argument("--json", default=None)
    return ap.parse_args(argv)


def run_one(repo, model, mesh):
    env = dict(os.environ, SIZINGWB_MODELS=C.MODELS_DIR, PYTHONPATH="")
    p = subprocess.run(["/usr/bin/python3", "-c", _CHILD, repo, model, "1" if mesh else "0"],
                       capture_output=True, text=True, env=env, cwd="/tmp")
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError("%s on %s failed:\n%s" % (repo, model, p.stderr[-3000:]))


def _median_runs(runs, key):
    vals = [r[key] for r in runs if key in r]
    return statistics.median(vals) if vals else None


def summarize(runs):
    r0 = runs[-1]
    s = {"faces": r0["faces"], "faces_ok": r0["faces_ok"],
         "face_ms": statistics.median(statistics.median(r["face_times"]) for r in runs) * 1e3,
         "build_cpu": _median_runs(runs, "build_cpu"),
         "bg": sum(r0["bg"]), "bg_max": max(r0["bg"]) if r0["bg"] else 0,
         "bg_inner": sum(r0["bg_inner"]),
         "proposed_max": max(r0.get("proposed") or [0]),
         "proposed": sum(r0.get("proposed") or [0])}
    if "mesh_cpu" in r0:
        s["mesh_cpu"] = _median_runs(runs, "mesh_cpu")
        s["triangles"] = r0["triangles"]
        s["us_tri"] = 1e6 * s["mesh_cpu"] / max(1, r0["triangles"])
        for k in ("min_angle", "below20", "gamma", "conf"):
            s[k] = r0.get(k)
    return s


def main(argv=None):
    a = parse(argv)
    trees = [("this", C.REPO_ROOT)]
    if a.base:
        trees.append(("base", os.path.abspath(a.base)))
    results = {}
    for model in a.models:
        if model != "sample" and not os.path.exists(os.path.join(C.MODELS_DIR, model)):
            print("skip %s: not in %s" % (model, C.MODELS_DIR))
            continue
        runs = {name: [] for name, _ in trees}
        for _ in range(a.repeats):
            for name, repo in (trees if len(runs["this"]) % 2 == 0 else trees[::-1]):
                runs[name].append(run_one(repo, model, not a.no_mesh))
        results[model] = {name: summarize(r) for name, r in runs.items()}
        print(model, json.dumps(results[model]), flush=True)

    header = ["model", "tree", "faces", "field CPU ms/face (median)", "build CPU s",
              "bg vertices (max face, non-boundary)", "curvature proposals (max face)"]
    if not a.no_mesh:
        header += ["triangles", "mesh µs/tri", "min angle", "< 20°", "mean gamma",
                   "conformance p5 / median / p95"]
    rows, ratio_rows = [], []
    for model, per in results.items():
        for name, _ in trees:
            s = per[name]
            row = [model, name, "%d (%d ok)" % (s["faces"], s["faces_ok"]),
                   "%.1f" % s["face_ms"], "%.2f" % s["build_cpu"],
                   "%d (%d, %d)" % (s["bg"], s["bg_max"], s["bg_inner"]),
                   "%d (%d)" % (s.get("proposed", 0), s.get("proposed_max", 0))]
            if not a.no_mesh:
                c = s.get("conf") or [float("nan")] * 3
                row += [s["triangles"], "%.1f" % s["us_tri"], "%.2f°" % s["min_angle"],
                        "%.2f %%" % (100 * s["below20"]), "%.4f" % s["gamma"],
                        "%.3f / %.3f / %.3f" % tuple(c)]
            rows.append(row)
        if "base" in per:
            b, t = per["base"], per["this"]
            rr = [model, "%.2fx" % (b["face_ms"] / t["face_ms"]),
                  "%.2fx" % (b["build_cpu"] / t["build_cpu"])]
            if not a.no_mesh:
                rr += ["%.2fx" % (b["us_tri"] / t["us_tri"]),
                       "%.2fx" % (b["mesh_cpu"] / t["mesh_cpu"])]
            ratio_rows.append(rr)
    print()
    print(C.text_table(header, rows))
    rheader = ["model", "field ms/face base/this", "build CPU base/this"]
    if not a.no_mesh:
        rheader += ["mesh µs/tri base/this", "mesh CPU base/this"]
    if ratio_rows:
        print()
        print(C.text_table(rheader, ratio_rows))
    md = a.md
    if md is None and a.models == DEFAULT_MODELS and not a.no_mesh:
        md = os.path.join(C.RESULTS_DIR, "field_build.md")
    if md:
        text = ["# Field build and mesh time per face (issue 14, items 3 and 5)", "",
                "`/usr/bin/python3 bench/field_build.py %s`" % " ".join(argv or sys.argv[1:]),
                "", C.machine_info() + ".", "",
                "global_size = d/40, min_size = d/4000, max_spanning_angle = 20 deg "
                "(d the bounding-box diagonal). *this* = this tree, *base* = %s. "
                "Each (tree, model) in its own subprocess, interleaved, %d run(s) "
                "each; medians." % (a.base or "-", a.repeats), "",
                C.md_table(header, rows), ""]
        if ratio_rows:
            text += ["Ratios base / this (above 1: this tree is faster):", "",
                     C.md_table(rheader, ratio_rows), ""]
        C.write_result(md, "\n".join(text))
        print("wrote", md)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(results, fh, indent=1)


if __name__ == "__main__":
    main(sys.argv[1:])
