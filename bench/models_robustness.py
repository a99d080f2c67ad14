"""Benchmark: every shared real CAD model, end to end, as a new user runs it (issue 10).

Run with Debian's interpreter (it has FreeCAD)::

    /usr/bin/python3 bench/models_robustness.py                 # all 13 models
    /usr/bin/python3 bench/models_robustness.py --models hammer.iges
    /usr/bin/python3 bench/models_robustness.py --json before.json --label before

Per model in ``../shared/models`` (STEP, IGES and BREP), at the issue's
settings: h = bounding-box diagonal / 40, min size h / 100, spanning angle
phi = 20 degrees:

* the shape is read as the command line reads it (``sizingwb.cli.load_shape``:
  IGES faces sewn into one shell), healed first when the API has a ``heal``
  option and ``--no-heal`` is not given;
* ``SizingField(shape, h, min_size=h/100, max_spanning_angle=20).build()``:
  faces, failed faces (name and reason), build time and time per face;
* ``sizingwb.mesh(field)``: mesh time, triangles, worst angle, the fraction of
  angles below 20 degrees, watertightness and orientation.

Each model runs in its own child process with a time limit (``--timeout``
seconds, default 900), so a crash or a hang in one model is reported as such
and the others go on.  An exception that escapes ``build()`` or ``mesh()``
is recorded as "aborted" with its message: the whole model failed.

Times are wall seconds of the child (the machine is shared: treat them as
indications).  ``--md`` writes a markdown table (default
``bench/results/models_robustness.md`` on a run over all models), ``--json``
the raw rows.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="*", default=None, help="subset of model file names")
    ap.add_argument("--divisions", type=float, default=40.0,
                    help="global size h = diagonal / this (default 40)")
    ap.add_argument("--min-fraction", type=float, default=0.01,
                    help="min size = h x this (default 1/100)")
    ap.add_argument("--phi", type=float, default=20.0, help="spanning angle, degrees")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per model")
    ap.add_argument("--no-heal", action="store_true", help="do not heal the shapes")
    ap.add_argument("--no-mesh", action="store_true", help="build the fields only")
    ap.add_argument("--label", default="", help="a name for this run in the tables")
    ap.add_argument("--json", default=None, help="write the rows as JSON")
    ap.add_argument("--md", default=None, help="markdown table (default: results file "
                                               "on a full run)")
    ap.add_argument("--from-json", default=None,
                    help="only rewrite the tables from the rows of an earlier --json")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.md is None and not a.models and a.one is None:
        a.md = os.path.join(C.RESULTS_DIR, "models_robustness.md")
    return a


# ------------------------------------------------------------ one model (child)
def run_one(args, path):
    C.setup_paths()
    import numpy as np
    import sizingwb
    from sizingwb import cli
    from sizingwb.core import quality as q

    row = {"name": os.path.basename(path)}
    t0 = time.perf_counter()
    shape = cli.load_shape(path)
    row["load_s"] = time.perf_counter() - t0
    row["valid"] = bool(shape.isValid())
    row["solids"] = len(shape.Solids)
    row["shells"] = len(shape.Shells)
    diag = shape.BoundBox.DiagonalLength
    h = diag / args.divisions
    row["h"] = h
    kw = {}
    import inspect
    if "heal" in inspect.signature(sizingwb.SizingField).parameters:
        kw["heal"] = not args.no_heal
    field = sizingwb.SizingField(shape, global_size=h, min_size=h * args.min_fraction,
                                 max_spanning_angle=args.phi, **kw)
    row["faces"] = len(field.input_faces)
    t0 = time.perf_counter()
    try:
        field.build()
    except Exception as exc:
        row["build_s"] = time.perf_counter() - t0
        row["aborted"] = "build: %s: %s" % (type(exc).__name__, exc)
        row["failed"] = []
        return row
    row["build_s"] = time.perf_counter() - t0
    s = field.summary()
    row["failed"] = [list(f) for f in s["failed"]]
    row["background_vertices"] = s["background_vertices"]
    times = [fs.build_time for fs in field.faces]
    row["face_time_median_s"] = float(np.median(times)) if times else 0.0
    row["face_time_max_s"] = float(max(times)) if times else 0.0
    if times:
        k = int(np.argmax(times))
        row["slowest_face"] = field.faces[k].name
    row["warnings"] = [list(w) for w in getattr(field, "warnings", [])]
    row["healed"] = getattr(field, "heal_report", None)
    if args.no_mesh:
        return row
    t0 = time.perf_counter()
    try:
        res = sizingwb.mesh(field)
    except Exception as exc:
        row["mesh_s"] = time.perf_counter() - t0
        row["aborted"] = "mesh: %s: %s" % (type(exc).__name__, exc)
        return row
    row["mesh_s"] = time.perf_counter() - t0
    row["mesh_failed"] = [list(f) for f in res.stats.get("skipped", [])]
    tri = res.triangles
    row["triangles"] = int(len(tri))
    if len(tri):
        ang = q.triangle_angles(res.points, tri) if hasattr(q, "triangle_angles") else None
        if ang is None:
            p = res.points[tri]
            a = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
            b = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
            c = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                A = np.arccos(np.clip((b * b + c * c - a * a) / (2 * b * c), -1, 1))
                B = np.arccos(np.clip((a * a + c * c - b * b) / (2 * a * c), -1, 1))
            ang = np.degrees(np.column_stack([A, B, math.pi - A - B]))
        ang = np.nan_to_num(np.asarray(ang, float), nan=0.0)
        row["worst_angle"] = float(ang.min())
        row["frac_angles_below_20"] = float(np.mean(ang < 20.0))
        row["watertight"] = bool(q.is_watertight(tri))
        row["oriented"] = bool(q.is_consistently_oriented(tri))
        e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
        _, cnt = np.unique(e, axis=0, return_counts=True)
        row["open_edges"] = int(np.sum(cnt == 1))
        # segments of BRep edges that bound one face: the only edges a
        # conforming mesh of these faces may leave open
        em, uses = field.edge_mesh, {}
        for fs in field.faces:
            for e in fs.face.Edges:
                if not e.Degenerated:
                    i = em.edge_id(e)
                    uses[i] = uses.get(i, 0) + (2 if e.isSeam(fs.face) else 1)
        row["free_edge_segments"] = int(sum(len(em.node_ids[i]) - 1
                                            for i, n in uses.items() if n == 1))
        row["nonmanifold_edges"] = int(np.sum(cnt > 2))
    return row


# ------------------------------------------------------------ driver
def run_child(args, name, path):
    cmd = [sys.executable, os.path.abspath(__file__), "--one", path,
           "--divisions", str(args.divisions), "--min-fraction", str(args.min_fraction),
           "--phi", str(args.phi)]
    if args.no_heal:
        cmd.append("--no-heal")
    if args.no_mesh:
        cmd.append("--no-mesh")
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"name": name, "aborted": "timeout after %.0f s" % args.timeout,
                "failed": [], "total_s": args.timeout}
    wall = time.perf_counter() - t0
    for line in p.stdout.splitlines():
        if line.startswith("ROW "):
            row = json.loads(line[4:])
            row["total_s"] = wall
            return row
    tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
    return {"name": name, "aborted": "crash (exit %d): %s" % (p.returncode, " | ".join(tail)),
            "failed": [], "total_s": wall}


def fmt_row(r):
    faces = r.get("faces", "?")
    failed = len(_failures(r))
    if r.get("aborted"):
        status = "ABORTED (%s)" % r["aborted"][:120]
    else:
        status = "%d failed" % failed
    per_face = ("%.3g" % (1e3 * r["build_s"] / max(1, faces))) if "build_s" in r and \
        isinstance(faces, int) else "–"
    per_vertex = ("%.2g" % (1e3 * r["build_s"] / r["background_vertices"])) \
        if r.get("background_vertices") else "–"
    return [r["name"], str(faces), "yes" if r.get("valid") else ("no" if "valid" in r else "?"),
            status, per_face, per_vertex,
            ("%.3g" % r["mesh_s"]) if "mesh_s" in r and "triangles" in r else "–",
            str(r.get("triangles", "–")),
            ("%.1f" % r["worst_angle"]) if "worst_angle" in r else "–",
            ("%.2f" % (100 * r["frac_angles_below_20"])) if "frac_angles_below_20" in r else "–",
            ("%s" % r.get("watertight")) if "watertight" in r else "–",
            ("%d / %d" % (r["open_edges"], r["free_edge_segments"]))
            if "free_edge_segments" in r else "–"]


def _failures(r):
    """[(face, reason)]: the mesher's skipped list includes the field's."""
    return r["mesh_failed"] if "mesh_failed" in r else r.get("failed", [])


HEADER = ["model", "faces", "valid", "failed faces", "field build ms / face",
          "ms / background vertex", "mesh s",
          "triangles", "worst angle", "% angles < 20", "watertight",
          "open edges / free BRep edge segments"]


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    if args.one:
        row = run_one(args, args.one)
        print("ROW " + json.dumps(row))
        return 0
    if args.from_json:
        with open(args.from_json) as f:
            rows = json.load(f)
        return report(args, rows)
    models = C.model_files()
    if not models:
        print("SKIP: %s not found" % C.MODELS_DIR)
        return 0
    if args.models:
        models = {k: v for k, v in models.items() if k in args.models}
    rows = []
    for name, path in models.items():
        print("%s ..." % name, flush=True)
        r = run_child(args, name, path)
        rows.append(r)
        print("  " + " | ".join(fmt_row(r)), flush=True)
        for f in _failures(r):
            print("    failed %s: %s" % tuple(f), flush=True)
        for w in r.get("warnings", []) or []:
            print("    warning %s: %s" % tuple(w), flush=True)
    return report(args, rows)


def report(args, rows):
    table = [fmt_row(r) for r in rows]
    print()
    print(C.text_table(HEADER, table))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    if args.md:
        text = ("# Real CAD models, %s%s\n\n%s\n\nh = diagonal / %g, min size h x %g, "
                "phi = %g degrees; %s.\n\n%s\n"
                % ("sizing fields only (--no-mesh)" if args.no_mesh else "end to end",
                   (" (%s)" % args.label) if args.label else "", C.machine_info(),
                   args.divisions, args.min_fraction, args.phi,
                   "healed (heal=True) as the command line does"
                   if any(isinstance(r.get("healed"), dict) for r in rows) else "no healing",
                   C.md_table(HEADER, table)))
        fails = ["* %s %s: %s" % (r["name"], f[0], f[1]) for r in rows
                 for f in _failures(r)]
        if fails:
            text += "\nFailed faces:\n\n" + "\n".join(fails) + "\n"
        C.write_result(args.md, text)
        print("wrote %s" % args.md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
