"""Benchmark: building sizing fields on real CAD, and querying them (issue 3).

Run with Debian's interpreter (it has FreeCAD)::

    /usr/bin/python3 bench/sizing_field.py              # full run, a few minutes
    /usr/bin/python3 bench/sizing_field.py --quick      # smoke run
    /usr/bin/python3 bench/sizing_field.py --profile    # + cProfile of the largest build
    /usr/bin/python3 bench/sizing_field.py --real-models  # issue 10's real-models table, fields only

What is measured, in one process:

1. Per shared model (``../shared/models/*.stp``; a missing folder or model is
   skipped with a message): ``SizingField(shape, global_size=h,
   max_spanning_angle=phi).build()`` with h = bounding-box diagonal / N
   (N = ``--divisions``, default 30) and phi = ``--phi`` (default 20 degrees),
   everything else default (epsilon 5 %, natural-neighbor interpolation).
   Reported: build time, faces per second, microseconds per background
   (sizing) vertex, and the vertex counts.
2. The anchor, same model, same run: FreeCAD's own ``MeshPart.meshFromShape``.
   *Standard* (OCC BRepMesh, a tessellator) with ``AngularDeflection`` = phi
   (the same spanning-angle criterion as our curvature sizing) and
   ``LinearDeflection`` = (h / 2) tan(phi / 4), the sagitta of a chord of
   length h that spans phi (so on a surface whose d_phi equals h both ask for
   the same chord); it never refines planes, so its triangle count is lower.
   *Mefisto* with ``MaxLength`` = h is FreeCAD's size-driven mesher and the
   closer comparison for a global size; both are printed.  Ours is also meshed
   (``sizingwb.mesh(field)``, once unless ``--mesh-repeats``) so the table has
   a triangle count and an end-to-end time next to the anchors'.
3. Query throughput on a real BSpline face (the most curved BSpline face of
   ``splinecage.stp``, sized with h = face diagonal / 20 and phi = 15 degrees
   so it has curvature vertices): batched ``sizes_at`` (natural and linear)
   on random interior uv points, and the scalar ``size_at`` in a Python loop,
   in random order and snake-sorted (consecutive queries close together, as
   the triangulator asks them).  Microseconds per query.

Each timing is repeated (``--repeats``, default 3; more when the spread is
large, the machine is shared) and the median quoted with its min – max.
CPU time of this process is the default clock (``--clock wall`` to change).
Full runs write ``bench/results/sizing_field.md``.
"""

import argparse
import math
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)

import numpy as np  # noqa: E402


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--divisions", type=float, default=30.0,
                    help="global size = bounding-box diagonal / this (default 30)")
    ap.add_argument("--phi", type=float, default=20.0,
                    help="max spanning angle in degrees (default 20)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mesh-repeats", type=int, default=1,
                    help="runs of sizingwb.mesh(field) per model (default 1; 0 = skip)")
    ap.add_argument("--no-mefisto", action="store_true", help="skip the Mefisto anchor")
    ap.add_argument("--models", nargs="*", default=None, help="subset of model file names")
    ap.add_argument("--batch", type=int, default=100_000, help="batched queries")
    ap.add_argument("--scalar", type=int, default=10_000, help="scalar queries")
    ap.add_argument("--query-divisions", type=float, nargs="+", default=[20.0, 100.0],
                    help="query face sized with h = face diagonal / each of these")
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--quick", action="store_true",
                    help="1 repeat, no meshing, fewer queries, no results file")
    ap.add_argument("--profile", action="store_true",
                    help="cProfile the largest model's build; top functions by own time")
    ap.add_argument("--md", default=None,
                    help="markdown output (default bench/results/sizing_field.md on full runs)")
    ap.add_argument("--real-models", action="store_true",
                    help="the real-models table instead (issue 10): every shared model read "
                         "and healed as the command line does, h = diagonal / 40, min h / 100, "
                         "phi = 20; faces, failed faces with reasons, field build per face and "
                         "per background vertex (bench/models_robustness.py --no-mesh; "
                         "--models and --md pass through)")
    a = ap.parse_args(argv)
    if a.quick:
        a.repeats, a.mesh_repeats, a.batch, a.scalar = 1, 0, 20_000, 2_000
    if a.md is None and not a.quick:
        a.md = os.path.join(C.RESULTS_DIR, "sizing_field.md")
    return a


# --------------------------------------------------------------- building
def bench_models(args, out):
    import MeshPart
    import Part
    import sizingwb

    models = C.model_paths()
    if not models:
        print("SKIP models: %s not found" % C.MODELS_DIR)
        return []
    if args.models:
        missing = [m for m in args.models if m not in models]
        for m in missing:
            print("SKIP %s: not in %s" % (m, C.MODELS_DIR))
        models = {k: v for k, v in models.items() if k in args.models}
    phi = args.phi
    rows = []
    for name, path in models.items():
        shape = Part.read(path)
        diag = shape.BoundBox.DiagonalLength
        h = diag / args.divisions
        lin = 0.5 * h * math.tan(math.radians(phi) / 4.0)
        print("\n%s: %d faces, %d edges, diagonal %.4g -> global_size h = %.4g, phi = %g deg"
              % (name, len(shape.Faces), len(shape.Edges), diag, h, phi), flush=True)

        def build():
            return sizingwb.SizingField(shape, global_size=h,
                                        max_spanning_angle=phi).build()

        tb = C.repeat(build, args.repeats, args.clock, label="build")
        field = tb.result
        s = field.summary()
        nv = s["background_vertices"]
        print("  ours build: %s  (wall %.3g s); %d/%d faces ok, %d background vertices, "
              "%d edge nodes, sources %s" % (tb.fmt(), tb.wall, s["faces_ok"], s["faces"],
                                             nv, s["edge_nodes"], s["sources"]), flush=True)
        for fname, why in s["failed"]:
            print("  skipped face %s: %s" % (fname, why))

        ts = C.repeat(lambda: MeshPart.meshFromShape(
            Shape=shape, LinearDeflection=lin, AngularDeflection=math.radians(phi),
            Relative=False), args.repeats, args.clock, label="standard")
        print("  MeshPart Standard (LinearDeflection=%.4g, AngularDeflection=%g deg): %s, "
              "%d triangles" % (lin, phi, ts.fmt(), ts.result.CountFacets), flush=True)
        tm = None
        if not args.no_mefisto:
            tm = C.repeat(lambda: MeshPart.meshFromShape(Shape=shape, MaxLength=h),
                          args.repeats, args.clock, label="mefisto")
            print("  MeshPart Mefisto (MaxLength=%.4g): %s, %d triangles"
                  % (h, tm.fmt(), tm.result.CountFacets), flush=True)
        tmesh = None
        if args.mesh_repeats > 0:
            tmesh = C.repeat(lambda: sizingwb.mesh(field), args.mesh_repeats, args.clock,
                             noisy=1e9)
            print("  ours mesh (sizingwb.mesh on the built field): %s, %d triangles"
                  % (tmesh.fmt(), len(tmesh.result.triangles)), flush=True)
        rows.append(dict(name=name, faces=s["faces"], faces_ok=s["faces_ok"], h=h, lin=lin,
                         nv=nv, edge_nodes=s["edge_nodes"], build=tb, standard=ts,
                         mefisto=tm, mesh=tmesh, sources=s["sources"]))
    return rows


def model_tables(rows, args):
    head = ["model", "faces", "h", "background vertices", "build (ours)", "faces/s",
            "µs / bg vertex", "Standard", "build / Standard", "Mefisto",
            "build / Mefisto", "ours build + mesh", "(build+mesh) / Mefisto"]
    out = []
    for r in rows:
        b, s, m, me = r["build"], r["standard"], r["mefisto"], r["mesh"]
        cells = [r["name"], "%d (%d ok)" % (r["faces"], r["faces_ok"]), "%.4g" % r["h"],
                 "%d" % r["nv"], "%.3g s" % b.median, "%.0f" % (r["faces"] / b.median),
                 "%.0f" % (1e6 * b.median / max(r["nv"], 1)),
                 "%.3g s, %d tri" % (s.median, s.result.CountFacets),
                 "%.0fx" % (b.median / s.median)]
        if m is not None:
            cells += ["%.3g s, %d tri" % (m.median, m.result.CountFacets),
                      "%.2fx" % (b.median / m.median)]
        else:
            cells += ["–", "–"]
        if me is not None:
            tot = b.median + me.median
            cells += ["%.3g s, %d tri" % (tot, len(me.result.triangles)),
                      ("%.2fx" % (tot / m.median)) if m is not None else "–"]
        else:
            cells += ["–", "–"]
        out.append(cells)
    return head, out


# --------------------------------------------------------------- queries
def bench_queries(args):
    import Part

    models = C.model_paths()
    if "splinecage.stp" not in models:
        print("SKIP queries: splinecage.stp not in %s" % C.MODELS_DIR)
        return None
    shape = Part.read(models["splinecage.stp"])
    fi = C.most_curved_bspline(shape)
    if fi is None:
        print("SKIP queries: no BSpline face in splinecage.stp")
        return None
    return [_queries_on(args, shape, fi, div) for div in args.query_divisions]


def _queries_on(args, shape, fi, div):
    import sizingwb
    face = shape.Faces[fi]
    h = face.BoundBox.DiagonalLength / div
    field = sizingwb.SizingField(face, global_size=h, max_spanning_angle=15.0).build()
    fs = field.face(0)
    bg = fs.background
    print("\nqueries: splinecage.stp Face%d (BSplineSurface, area %.4g), h = diagonal / %g = %.4g, "
          "phi = 15 deg: %d sizing vertices (%s)" % (fi + 1, face.Area, div, h, len(bg),
                                       field.summary()["sources"]), flush=True)
    rng = np.random.default_rng(1)
    uv = fs.domain.sample_interior(args.batch, rng)
    m = len(uv)
    res = {"face": "Face%d" % (fi + 1), "h": h, "nv": len(bg), "m": m, "div": div}
    for method in ("natural", "linear"):
        t = C.repeat(lambda: fs.sizes_at(uv, method=method), args.repeats, args.clock,
                     label="batched " + method)
        res["batched_" + method] = t
        print("  batched sizes_at (%s), %d queries: %s -> %.3g µs/query"
              % (method, m, t.fmt(), 1e6 * t.median / m), flush=True)
    ns = min(args.scalar, m)
    sub = uv[:ns]
    # snake order: rows of width ~ 1/sqrt(ns) of the v range, alternating in u
    v0, v1 = sub[:, 1].min(), sub[:, 1].max()
    rows_n = max(1, int(math.sqrt(ns) / 2))
    row = np.minimum(((sub[:, 1] - v0) / max(v1 - v0, 1e-300) * rows_n).astype(int), rows_n - 1)
    key = np.where(row % 2 == 0, sub[:, 0], -sub[:, 0])
    snake = sub[np.lexsort((key, row))]
    for label, pts in (("random order", sub), ("snake-sorted", snake)):
        for method in ("natural", "linear"):
            lst = pts.tolist()

            def loop():
                size_at = fs.size_at
                return [size_at(u, v, method) for u, v in lst]

            t = C.repeat(loop, args.repeats, args.clock, label="scalar")
            res["scalar_%s_%s" % (method, label)] = t
            print("  scalar size_at (%s, %s), %d queries: %s -> %.3g µs/query"
                  % (method, label, ns, t.fmt(), 1e6 * t.median / ns), flush=True)
            vals = np.array(t.result)
            ref = fs.sizes_at(pts, method=method)
            err = float(np.max(np.abs(vals - ref) / ref))
            if err > 1e-9:
                print("  WARNING: scalar and batched %s sizes differ by %.3g (relative)"
                      % (method, err))
    res["ns"] = ns
    return res


def query_table(q):
    head = ["path", "queries", "time", "µs / query"]
    rows = []
    for method in ("natural", "linear"):
        t = q["batched_" + method]
        rows.append(["batched sizes_at, %s" % method, q["m"], t.fmt(),
                     "%.3g" % (1e6 * t.median / q["m"])])
    for label in ("random order", "snake-sorted"):
        for method in ("natural", "linear"):
            t = q["scalar_%s_%s" % (method, label)]
            rows.append(["scalar size_at, %s, %s" % (method, label), q["ns"], t.fmt(),
                         "%.3g" % (1e6 * t.median / q["ns"])])
    return head, rows


def profile_largest(args):
    import cProfile
    import pstats
    import Part
    import sizingwb
    models = C.model_paths()
    if not models:
        return None
    name, path = max(models.items(), key=lambda kv: os.path.getsize(kv[1]))
    shape = Part.read(path)
    h = shape.BoundBox.DiagonalLength / args.divisions
    pr = cProfile.Profile()
    pr.enable()
    sizingwb.SizingField(shape, global_size=h, max_spanning_angle=args.phi).build()
    pr.disable()
    st = pstats.Stats(pr)
    items = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:15]
    rows = [["`%s:%d(%s)`" % (fn.replace(C.REPO_ROOT + os.sep, ""), ln, func), nc,
             "%.3f" % tt, "%.3f" % ct] for (fn, ln, func), (cc, nc, tt, ct, _) in items]
    head = ["function", "calls", "own s", "cum s"]
    print("\ncProfile of the %s build (%.3g s under the profiler), top 15 by own time:"
          % (name, st.total_tt))
    print(C.text_table(head, rows))
    return ["## Profile", "", "cProfile of the %s build (%.3g s under the profiler), top 15 "
            "functions by own time:" % (name, st.total_tt), "", C.md_table(head, rows), ""]


def real_models(args, mesh):
    """Run bench/models_robustness.py (the real-models table of issue 10) with
    this script's --models and --md; ``mesh`` False builds the fields only."""
    import models_robustness
    argv = [] if mesh else ["--no-mesh"]
    if args.models:
        argv += ["--models"] + list(args.models)
    md = args.md
    if md is None and not mesh and not args.models:
        # a field-only run must not overwrite the end-to-end table
        md = os.path.join(C.RESULTS_DIR, "models_robustness_fields.md")
    if md:
        argv += ["--md", md]
    return models_robustness.main(argv)


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    if args.real_models:
        return real_models(args, mesh=False)
    C.setup_paths()
    import FreeCAD
    print("sizing field benchmark; %s; FreeCAD %s; clock: %s time, medians of %d runs"
          % (C.machine_info(), ".".join(FreeCAD.Version()[:3]), args.clock, args.repeats))
    info = C.machine_info()
    rows = bench_models(args, None)
    q = bench_queries(args)
    text = ["# Sizing field benchmark (issue 3)", "",
            "`/usr/bin/python3 bench/sizing_field.py %s`" % " ".join(sys.argv[1:] if argv is None
                                                                  else argv), "",
            info + ", FreeCAD " + ".".join(FreeCAD.Version()[:3]) + ". Clock: "
            + args.clock + " time of this process; medians of %d runs [min – max]." % args.repeats,
            ""]
    if rows:
        head, body = model_tables(rows, args)
        print("\n" + C.text_table(head, body))
        text += ["## Building the field on the shared models", "",
                 "h = bounding-box diagonal / %g, max_spanning_angle = %g deg, epsilon 5 %%, "
                 "natural-neighbor interpolation. Standard = `MeshPart.meshFromShape(Shape, "
                 "LinearDeflection=(h/2) tan(phi/4), AngularDeflection=phi, Relative=False)` "
                 "(OCC BRepMesh: a tessellator, planes get no interior nodes). Mefisto = "
                 "`MeshPart.meshFromShape(Shape, MaxLength=h)`. Ours build + mesh adds one "
                 "`sizingwb.mesh(field)` run." % (args.divisions, args.phi), "",
                 C.md_table(head, body), ""]
    if q:
        text += ["## Query throughput on a BSpline face", ""]
    for qq in q or ():
        head, body = query_table(qq)
        print("\n" + C.text_table(head, body))
        text += ["splinecage.stp %s (BSplineSurface, the most curved BSpline face), h = face "
                 "diagonal / %g = %.4g, phi = 15 deg: **%d sizing vertices**; random interior "
                 "uv points (snake-sorted: the same points in a boustrophedon order)."
                 % (qq["face"], qq["div"], qq["h"], qq["nv"]), "",
                 C.md_table(head, body), ""]
    if args.profile:
        text += profile_largest(args) or []
    if args.md:
        print("\nwrote", C.write_result(args.md, "\n".join(text)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
