"""Benchmark: every shared CAD model meshed by us and by Gmsh, side by side (issue 14).

Run with Debian's interpreter (it has FreeCAD)::

    /usr/bin/python3 bench/models.py                # all 13 models of ../shared/models
    /usr/bin/python3 bench/models.py --quick        # 3 small models, smoke run
    /usr/bin/python3 bench/models.py --models as1-oc-214.stp --repeats 3
    /usr/bin/python3 bench/models.py --models CrankArm.brep --per-face 10 --chordal-samples 0

Settings, per model: h = bounding-box diagonal / 40 (``--divisions``),
min size h / 100, spanning angle phi = 20 degrees (``--phi``).

* **ours**: the file read as the command line reads it
  (``sizingwb.cli.load_shape``: IGES faces sewn into one shell), then
  ``SizingField(shape, global_size=h, min_size=h/100, max_spanning_angle=phi)``,
  ``field.build()`` and ``sizingwb.mesh(field)``, both given
  ``workers=<cores>`` when their signatures take it (all cores; before
  the parallel build existed this is one core).  Timed: build + mesh, wall
  seconds (the field build's share printed too); reading the file is not
  timed.
* **Gmsh** (the anchor, from PyPI in ``bench/.venv-gmsh``; Debian's
  python3-gmsh 4.8 as a fallback, said in the output): the same file loaded
  by Gmsh's OpenCASCADE kernel (IGES with ``Geometry.OCCSewFaces`` so that
  both mesh the same sewn topology), ``Mesh.MeshSizeMax`` = h,
  ``Mesh.MeshSizeMin`` = h/100, ``Mesh.MeshSizeFromCurvature`` = 360/phi,
  ``Mesh.Algorithm`` 6 (Frontal-Delaunay), ``generate(2)``, with
  ``General.NumThreads`` and ``Mesh.MaxNumThreads2D`` = cores.  Timed:
  ``generate(2)``, wall seconds (the import is not timed).

Each run is a child process of its own (ours under this interpreter, Gmsh
under the venv's), the two interleaved per repeat; times are medians of
``--repeats``.  The meshes of the last repeat are then measured here, by the
same code for both (``bench/_meshcompare.py``): min angle, % of angles below
20 degrees and mean gamma (``sizingwb.core.quality``), and the max chordal
deviation: the distance from the centroid and edge midpoints of
``--chordal-samples`` random triangles (seeded) to the closest point of the
triangle's CAD surface by OCC projection (``--chordal-samples 0``: every
triangle; a sample can miss the worst one, e.g. Gmsh's 0.34 on CrankArm's
Face2 against 0.21 sampled).  Gmsh's surfaces are matched to our
faces by distance (the face nearest to each surface's largest triangles).

Targets (issue 14), per model: wall time at most 2x Gmsh's; triangles at
most 1.2x Gmsh's at an equal or smaller max chordal deviation.  ``--md``
writes a markdown table (default ``bench/results/models.md`` on a full run
of all models), ``--json`` the raw rows.  ``--per-face N`` adds, per model, the N faces with
the largest triangle excess over Gmsh (where it comes from).
"""

import argparse
import inspect
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)
import _meshcompare as MC  # noqa: E402

QUICK_MODELS = ("splinecage.stp", "bug24283_spheres.stp", "face_recognition_sample_part.stp")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="*", default=None, help="subset of model file names")
    ap.add_argument("--quick", action="store_true",
                    help="3 small models (%s), 1 repeat" % ", ".join(QUICK_MODELS))
    ap.add_argument("--divisions", type=float, default=40.0,
                    help="global size h = diagonal / this (default 40)")
    ap.add_argument("--min-fraction", type=float, default=0.01,
                    help="min size = h x this (default 1/100)")
    ap.add_argument("--phi", type=float, default=20.0, help="spanning angle, degrees")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="cores for both (default all: %d)" % (os.cpu_count() or 1))
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--chordal-samples", type=int, default=1500,
                    help="triangles sampled per mesh for the chordal deviation "
                         "(0: every triangle)")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per run")
    ap.add_argument("--md", default=None, help="markdown output (default: "
                                               "bench/results/models.md on a full run)")
    ap.add_argument("--json", default=None, help="write the rows as JSON")
    ap.add_argument("--per-face", type=int, default=0, metavar="N",
                    help="also print, per model, the N faces where ours has the most "
                         "triangles more than Gmsh (surface type, counts, median edge "
                         "lengths): where the excess comes from")
    ap.add_argument("--one-ours", nargs=2, default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.quick and a.models is None:
        a.models = list(QUICK_MODELS)
    if a.md is None and a.models is None and a.one_ours is None:
        a.md = os.path.join(C.RESULTS_DIR, "models.md")
    return a


def workers_kw(fn, workers):
    """{"workers": n} when ``fn`` takes a ``workers`` argument, else {}.
    For ``sizingwb.mesh`` (which passes ``**options`` on), the mesher's own
    ``sizingwb.mesher.mesh`` signature decides."""
    params = inspect.signature(fn).parameters
    if "workers" in params:
        return {"workers": workers}
    if any(p.kind == p.VAR_KEYWORD for p in params.values()):
        from sizingwb import mesher
        if "workers" in inspect.signature(mesher.mesh).parameters:
            return {"workers": workers}
    return {}


# ------------------------------------------------------------ ours (child)
def run_ours(args, path, out):
    C.setup_paths()
    import numpy as np
    import sizingwb
    from sizingwb import cli
    shape = cli.load_shape(path)
    h = MC.diagonal(shape) / args.divisions
    field = sizingwb.SizingField(shape, global_size=h, min_size=h * args.min_fraction,
                                 max_spanning_angle=args.phi)
    kb = workers_kw(field.build, args.workers)
    km = workers_kw(sizingwb.mesh, args.workers)
    t0 = time.perf_counter()
    field.build(**kb)
    t_build = time.perf_counter() - t0
    res = sizingwb.mesh(field, **km)
    t_total = time.perf_counter() - t0
    np.savez(out, points=res.points, triangles=res.triangles, face_ids=res.face_ids)
    row = {"build_s": t_build, "total_s": t_total, "triangles": int(len(res.triangles)),
           "faces": len(field.input_faces), "failed": len(field.failed),
           "mesh_skipped": len(res.stats.get("skipped", [])),
           "workers_build": bool(kb), "workers_mesh": bool(km), "h": h}
    print("RESULT " + json.dumps(row), flush=True)


def child_ours(args, path, out):
    cmd = [sys.executable, os.path.abspath(__file__), "--one-ours", path, out,
           "--divisions", repr(args.divisions), "--min-fraction", repr(args.min_fraction),
           "--phi", repr(args.phi), "--workers", str(args.workers)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
    except subprocess.TimeoutExpired:
        return {"error": "timeout after %.0f s" % args.timeout}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
    return {"error": "crash (exit %d): %s" % (p.returncode, " | ".join(tail))}


# ------------------------------------------------------------ one model
def run_model(args, name, path, gmsh_py, tmp):
    import numpy as np
    import sizingwb
    from sizingwb import cli
    row = {"name": name}
    shape = cli.load_shape(path)
    diag = MC.diagonal(shape)
    h = diag / args.divisions
    faces = sizingwb.SizingField(shape, global_size=h).input_faces
    row["faces"] = len(faces)
    sew = name.lower().endswith((".igs", ".iges"))
    ours_npz, gmsh_npz = os.path.join(tmp, "ours.npz"), os.path.join(tmp, "gmsh.npz")
    ours_runs, gmsh_runs = [], []
    for _ in range(args.repeats):
        r = child_ours(args, path, ours_npz)
        if "error" in r:
            row["ours_error"] = r["error"]
            break
        ours_runs.append(r)
        g = MC.run_gmsh_child(gmsh_py, path, gmsh_npz, h, h * args.min_fraction, args.phi,
                              args.workers, sew, args.timeout)
        if "error" in g:
            row["gmsh_error"] = g["error"]
            break
        gmsh_runs.append(g)
    if ours_runs:
        row["ours_s"] = statistics.median(r["total_s"] for r in ours_runs)
        row["ours_build_s"] = statistics.median(r["build_s"] for r in ours_runs)
        last = ours_runs[-1]
        for k in ("triangles", "failed", "mesh_skipped", "workers_build", "workers_mesh"):
            row["ours_" + k] = last[k]
        m = np.load(ours_npz)
        row["ours_q"] = MC.quality(m["points"], m["triangles"])
        row["ours_chordal"] = MC.chordal_deviation(faces, m["points"], m["triangles"],
                                                   m["face_ids"], args.chordal_samples or None)
    if gmsh_runs:
        row["gmsh_s"] = statistics.median(g["mesh_s"] for g in gmsh_runs)
        row["gmsh_version"] = gmsh_runs[-1]["version"]
        m = np.load(gmsh_npz)
        row["gmsh_triangles"] = int(len(m["triangles"]))
        fmap = MC.match_surfaces(faces, MC.surface_probes(
            m["points"], m["triangles"], m["tri_surface"], m["surfaces"]))
        tag_to_face = dict(zip(m["surfaces"].tolist(), fmap.tolist()))
        tf = np.array([tag_to_face.get(t, -1) for t in m["tri_surface"].tolist()],
                      dtype=np.int64)
        row["gmsh_unmatched_surfaces"] = int(np.sum(fmap < 0))
        row["gmsh_q"] = MC.quality(m["points"], m["triangles"])
        row["gmsh_chordal"] = MC.chordal_deviation(faces, m["points"], m["triangles"], tf,
                                                   args.chordal_samples or None)
        if args.per_face and ours_runs:
            o = np.load(ours_npz)
            row["per_face"] = per_face(faces, (o["points"], o["triangles"], o["face_ids"]),
                                       (m["points"], m["triangles"], tf), args.per_face)
    if ours_runs and gmsh_runs:
        row["time_ratio"] = row["ours_s"] / row["gmsh_s"] if row["gmsh_s"] > 0 else None
        row["tri_ratio"] = (row["ours_triangles"] / row["gmsh_triangles"]
                            if row["gmsh_triangles"] else None)
        co, cg = row["ours_chordal"]["max"], row["gmsh_chordal"]["max"]
        row["chordal_ratio"] = co / cg if cg > 0 else None
        row["pass_time"] = row["time_ratio"] is not None and row["time_ratio"] <= 2.0
        row["pass_tris"] = (row["tri_ratio"] is not None and row["tri_ratio"] <= 1.2
                            and co <= cg * 1.0000001)
    return row


def _median_edge(points, triangles):
    import numpy as np
    if not len(triangles):
        return float("nan")
    t = np.asarray(triangles)
    e = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1),
                  axis=0)
    return float(np.median(np.linalg.norm(points[e[:, 0]] - points[e[:, 1]], axis=1)))


def per_face(faces, ours, gmsh, n):
    """The ``n`` faces with the largest triangle excess (ours - Gmsh), each
    {face, surface, area, ours, gmsh, edge_ours, edge_gmsh}: counts of
    triangles and median world edge lengths per face; ``ours`` and
    ``gmsh`` are (points, triangles, tri_face) with Gmsh's surfaces mapped
    to our faces (-1 unmatched, not counted)."""
    out = []
    for i, f in enumerate(faces):
        to = ours[1][ours[2] == i]
        tg = gmsh[1][gmsh[2] == i]
        out.append({"face": i, "surface": type(f.Surface).__name__, "area": float(f.Area),
                    "ours": int(len(to)), "gmsh": int(len(tg)),
                    "edge_ours": _median_edge(ours[0], to),
                    "edge_gmsh": _median_edge(gmsh[0], tg)})
    out.sort(key=lambda r: r["gmsh"] - r["ours"])
    return out[:n]


PER_FACE_HEADER = ["model", "face", "surface", "area", "tris ours", "tris Gmsh", "excess",
                   "median edge ours", "median edge Gmsh"]


def per_face_rows(rows):
    f = MC.fmt
    return [[r["name"], "Face%d" % (p["face"] + 1), p["surface"], f(p["area"]), p["ours"],
             p["gmsh"], p["ours"] - p["gmsh"], f(p["edge_ours"]), f(p["edge_gmsh"])]
            for r in rows for p in r.get("per_face", ())]


# ------------------------------------------------------------ tables
HEADER = ["model", "faces", "tris ours", "tris Gmsh", "tri ratio", "s ours (field)", "s Gmsh",
          "time ratio", "min angle ours / Gmsh", "% < 20 deg ours / Gmsh",
          "mean gamma ours / Gmsh", "max chordal ours / Gmsh", "chordal ratio", "targets"]


def table_rows(rows):
    f = MC.fmt
    out = []
    for r in rows:
        if "ours_s" not in r or "gmsh_s" not in r:
            out.append([r["name"], r.get("faces", "?"), r.get("ours_triangles", "-"),
                        r.get("gmsh_triangles", "-"), "-", "-", "-", "-", "-", "-", "-", "-",
                        "-", "ERROR " + (r.get("ours_error") or r.get("gmsh_error") or "")[:80]])
            continue
        oq, gq = r["ours_q"], r["gmsh_q"]
        note = []
        note.append("time " + ("PASS" if r["pass_time"] else "FAIL"))
        note.append("tris " + ("PASS" if r["pass_tris"] else "FAIL"))
        if r.get("ours_failed") or r.get("ours_mesh_skipped"):
            note.append("%d failed faces" % (r["ours_failed"] + r["ours_mesh_skipped"]))
        if r.get("gmsh_unmatched_surfaces"):
            note.append("%d Gmsh surfaces unmatched" % r["gmsh_unmatched_surfaces"])
        out.append([
            r["name"], r["faces"], r["ours_triangles"], r["gmsh_triangles"], f(r["tri_ratio"]),
            "%s (%s)" % (f(r["ours_s"]), f(r["ours_build_s"])), f(r["gmsh_s"]),
            f(r["time_ratio"]),
            "%s / %s" % (f(oq["min_angle"]), f(gq["min_angle"])),
            "%.2f / %.2f" % (oq["pct_below_20"], gq["pct_below_20"]),
            "%.3f / %.3f" % (oq["mean_gamma"], gq["mean_gamma"]),
            "%s / %s" % (f(r["ours_chordal"]["max"]), f(r["gmsh_chordal"]["max"])),
            f(r["chordal_ratio"]), ", ".join(note)])
    return out


def summary(rows):
    ok = [r for r in rows if "time_ratio" in r]
    if not ok:
        return "no model ran on both"
    tr = [r["time_ratio"] for r in ok if r["time_ratio"]]
    nr = [r["tri_ratio"] for r in ok if r["tri_ratio"]]
    return ("%d models on both: time ratio median %.2f (max %.2f), %d/%d within 2x; "
            "triangle ratio median %.2f (max %.2f), %d/%d within 1.2x at equal or smaller "
            "max chordal deviation" % (
                len(ok), statistics.median(tr), max(tr), sum(r["pass_time"] for r in ok),
                len(ok), statistics.median(nr), max(nr), sum(r["pass_tris"] for r in ok),
                len(ok)))


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    if args.one_ours:
        run_ours(args, *args.one_ours)
        return 0
    C.setup_paths()
    sys.path.insert(0, C.BENCH_DIR)
    import _venv
    files = C.model_files()
    if not files:
        sys.exit("no models: %s is absent" % C.MODELS_DIR)
    names = args.models if args.models else list(files)
    missing = [n for n in names if n not in files]
    if missing:
        sys.exit("unknown models: %s (have: %s)" % (", ".join(missing), ", ".join(files)))
    gmsh_py, gmsh_note = _venv.ensure_gmsh_venv()
    import sizingwb
    kb = workers_kw(sizingwb.SizingField.build, args.workers)
    km = workers_kw(sizingwb.mesh, args.workers)
    head = ["# Whole models, ours against Gmsh (issue 14)", "",
            C.machine_info(), "",
            "h = diagonal / %g, min size h x %g, phi = %g degrees (Gmsh "
            "MeshSizeFromCurvature %.4g), Frontal-Delaunay; %s; %d cores: ours workers=%d "
            "(build: %s, mesh: %s), Gmsh General.NumThreads = Mesh.MaxNumThreads2D = %d; "
            "wall seconds, median of %d; max chordal deviation over %d sampled triangles "
            "per mesh (centroid and edge midpoints)." % (
                args.divisions, args.min_fraction, args.phi, 360.0 / args.phi, gmsh_note,
                args.workers, args.workers,
                "yes" if kb else "not supported, 1 core", "yes" if km else
                "not supported, 1 core", args.workers, args.repeats, args.chordal_samples), ""]
    print("\n".join(head), flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="sizingwb-models-") as tmp:
        for name in names:
            t0 = time.perf_counter()
            r = run_model(args, name, files[name], gmsh_py, tmp)
            rows.append(r)
            print(C.text_table(HEADER, table_rows([r])).splitlines()[-1]
                  + "   [%.0f s]" % (time.perf_counter() - t0), flush=True)
    version = next((r["gmsh_version"] for r in rows if "gmsh_version" in r), "?")
    head[4] = head[4].replace("Frontal-Delaunay;", "Frontal-Delaunay, Gmsh %s;" % version)
    print()
    print(C.text_table(HEADER, table_rows(rows)))
    print()
    print(summary(rows))
    if args.per_face:
        print()
        print(C.text_table(PER_FACE_HEADER, per_face_rows(rows)))
    if args.md:
        text = "\n".join(head) + "\n" + C.md_table(HEADER, table_rows(rows)) + "\n\n" \
            + summary(rows) + ".\n"
        if args.per_face:
            text += "\n" + C.md_table(PER_FACE_HEADER, per_face_rows(rows)) + "\n"
        print("wrote", C.write_result(args.md, text))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
