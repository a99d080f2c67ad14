"""Benchmark: the workbench's triangulator against Gmsh, same sizing function (issue 4).

Run with Debian's interpreter (it has FreeCAD and ``python3-gmsh``)::

    /usr/bin/python3 bench/triangulate.py            # full run, about 10 minutes
    /usr/bin/python3 bench/triangulate.py --quick    # smaller cases, 1 repeat
    /usr/bin/python3 bench/triangulate.py --profile  # + cProfile of ours on each case
    /usr/bin/python3 bench/triangulate.py --cases plate cylinder
    /usr/bin/python3 bench/triangulate.py --real-models  # issue 10's real-models table, end to end

Gmsh is the anchor and a benchmark-only tool: the script installs Debian's
``python3-gmsh`` with apt when it is missing and it runs as root (otherwise
it says how to install it); ``sizingwb`` never imports it.

In one process, per case, one CAD face (a ``Part.Face``) and one
``sizingwb.SizingField`` on it:

* **ours**: ``sizingwb.mesh(field)`` (the field is built once beforehand and
  its build time printed separately; the boundary nodes come from our
  EdgeMesh, built in ``field.build()``; the triangulator answers its
  interior size queries from its size cache, ``core/triangulate/sizecache.py``);
* **Gmsh**, ``Mesh.Algorithm`` 6 (Frontal-Delaunay) and 5 (Delaunay), on the
  same face written with ``Face.exportBrep`` and read by
  ``gmsh.model.occ.importShapes``, with our sizing function as the size
  callback (``gmsh.model.mesh.setSizeCallback``): the callback maps the world
  point to the face's (u, v) by ``face.Surface.parameter`` (OCC projection)
  and returns ``FaceSizing.size_at(u, v)``.  ``Mesh.MeshSizeExtendFromBoundary``,
  ``Mesh.MeshSizeFromPoints`` and ``Mesh.MeshSizeFromCurvature`` are 0, so
  the callback is Gmsh's only size source; Gmsh discretises its own edges
  from it (ours use our EdgeMesh).  Timed: ``gmsh.model.mesh.generate(2)``
  (1D + 2D + Gmsh's default smoothing), single thread.  Gmsh's time includes
  the time spent in our Python callback, which is printed too ("cb").

Quality is computed for every mesh by the same code
(``sizingwb.core.quality.report``) on the world points and triangles: minimum
angle (its minimum, and the fraction of triangles >= 20 degrees), mean gamma
(2 r_in / R_circ).  Size conformance: the fraction of unique edges whose world
length is within [0.7, 1.4] times the target, the target being OUR sizing
function at the edge's world midpoint mapped to (u, v) by the same
``Surface.parameter`` projection for both meshes.

Targets (PASS/FAIL per case): size conformance and quality (fraction of
min angle >= 20 deg, mean gamma) at least Gmsh's best of the two algorithms;
time at most 4x Gmsh's (against each algorithm, with and without its
callback time); at least 10 000 triangles per second on the plate.

Timings are medians of ``--repeats`` runs (more when the spread is large: the
machine is shared); CPU time of this process is the default clock.  Full runs
write ``bench/results/triangulate.md``.
"""

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)

import numpy as np  # noqa: E402

CASE_NAMES = ("plate", "layer200", "cylinder", "bspline")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", choices=CASE_NAMES, default=list(CASE_NAMES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    ap.add_argument("--scale", type=float, default=1.0,
                    help="multiply every case's sizes by this (2 = about 4x fewer triangles)")
    ap.add_argument("--quick", action="store_true",
                    help="sizes x 2.5, 1 repeat, no results file")
    ap.add_argument("--profile", action="store_true",
                    help="cProfile one run of ours per case; top functions by own time")
    ap.add_argument("--md", default=None,
                    help="markdown output (default bench/results/triangulate.md on full runs)")
    ap.add_argument("--real-models", action="store_true",
                    help="the real-models table instead (issue 10): every shared model meshed "
                         "end to end at h = diagonal / 40, min h / 100, phi = 20; faces, failed "
                         "faces, field build per face, mesh time, triangles, worst angle, "
                         "watertightness (bench/models_robustness.py; --md passes through)")
    ap.add_argument("--models", nargs="*", default=None,
                    help="with --real-models: a subset of model file names")
    a = ap.parse_args(argv)
    if a.real_models:
        return a
    if a.quick:
        a.repeats, a.scale = 1, 2.5 * a.scale
    if a.md is None and not a.quick and a.scale == 1.0:
        a.md = os.path.join(C.RESULTS_DIR, "triangulate.md")
    return a


# --------------------------------------------------------------- gmsh
def import_gmsh():
    """Import Debian's gmsh module, installing python3-gmsh when possible."""
    try:
        import gmsh
        return gmsh
    except ImportError:
        pass
    if os.geteuid() == 0 and shutil.which("apt-get"):
        print("[bench] installing Debian's python3-gmsh (benchmark-only anchor) ...",
              flush=True)
        env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
        res = subprocess.run(["apt-get", "install", "-y", "python3-gmsh"], env=env,
                             capture_output=True, text=True)
        if res.returncode != 0:
            sys.exit("apt-get install python3-gmsh failed:\n" + res.stdout[-2000:]
                     + res.stderr[-2000:])
        import importlib
        importlib.invalidate_caches()
        import gmsh
        return gmsh
    sys.exit("Gmsh is missing: install Debian's python3-gmsh "
             "(sudo apt-get install python3-gmsh) and run with /usr/bin/python3")


class Projector:
    """World point -> (u, v) on one face, by OCC projection, clipped to the
    face's parameter box (the sizing function refuses points outside it)."""

    def __init__(self, face, bounds):
        self.surface = face.Surface
        self.lo = (bounds[0], bounds[2])
        self.hi = (bounds[1], bounds[3])
        from FreeCAD import Vector
        self.Vector = Vector

    def uv(self, x, y, z):
        u, v = self.surface.parameter(self.Vector(x, y, z))
        lo, hi = self.lo, self.hi
        u = lo[0] if u < lo[0] else (hi[0] if u > hi[0] else u)
        v = lo[1] if v < lo[1] else (hi[1] if v > hi[1] else v)
        return u, v

    def uv_many(self, xyz):
        return np.array([self.uv(x, y, z) for x, y, z in np.asarray(xyz).tolist()],
                        dtype=float).reshape(-1, 2)


class GmshCase:
    """One face imported into Gmsh, meshed with our sizing function as callback."""

    def __init__(self, gmsh, brep_path, fs, projector):
        self.gmsh = gmsh
        self.fs = fs
        self.proj = projector
        self.calls = 0
        self.cb_time = 0.0
        gmsh.clear()
        gmsh.model.add("case")
        gmsh.model.occ.importShapes(brep_path)
        gmsh.model.occ.synchronize()
        surfaces = gmsh.model.getEntities(2)
        if len(surfaces) != 1:
            raise RuntimeError("expected one surface in %s, Gmsh sees %d"
                               % (brep_path, len(surfaces)))
        for name, val in (("General.NumThreads", 1), ("Mesh.MaxNumThreads2D", 1),
                          ("Mesh.MeshSizeExtendFromBoundary", 0),
                          ("Mesh.MeshSizeFromPoints", 0),
                          ("Mesh.MeshSizeFromCurvature", 0)):
            gmsh.option.setNumber(name, val)
            if gmsh.option.getNumber(name) != val:
                raise RuntimeError("Gmsh option %s did not take" % name)
        size_at, uvf = fs.size_at, projector.uv
        clock = time.process_time

        self.fallbacks = []

        def callback(dim, tag, x, y, z, *_):
            t = clock()
            u, v = uvf(x, y, z)
            try:
                h = size_at(u, v)
            except ZeroDivisionError:
                # natural-neighbor scalar path fails for a query collinear
                # with a cavity boundary edge (reported upstream); linear
                # interpolation there instead of letting Gmsh crash
                self.fallbacks.append((u, v))
                h = size_at(u, v, "linear")
            self.cb_time += clock() - t
            self.calls += 1
            return h

        self._callback = callback  # keep a reference: Gmsh holds a C pointer
        gmsh.model.mesh.setSizeCallback(callback)

    def run(self, algorithm):
        gmsh = self.gmsh
        gmsh.model.mesh.clear()
        gmsh.option.setNumber("Mesh.Algorithm", algorithm)
        self.calls, self.cb_time, self.fallbacks[:] = 0, 0.0, []
        gmsh.model.mesh.generate(2)
        return self.calls, self.cb_time

    def mesh(self):
        """(points (n, 3), triangles (m, 3)) of the current Gmsh mesh."""
        gmsh = self.gmsh
        tags, coords, _ = gmsh.model.mesh.getNodes()
        pts = np.asarray(coords, dtype=float).reshape(-1, 3)
        index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        index[np.asarray(tags, dtype=np.int64)] = np.arange(len(tags))
        etypes, _, enodes = gmsh.model.mesh.getElements(2)
        tri = []
        for et, nodes in zip(etypes, enodes):
            if et != 2:
                raise RuntimeError("Gmsh produced 2D elements of type %d, not triangles" % et)
            tri.append(index[np.asarray(nodes, dtype=np.int64)].reshape(-1, 3))
        tri = np.vstack(tri)
        used = np.unique(tri)
        remap = np.full(len(pts), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        return pts[used], remap[tri]


class SizingSpy:
    """Within ``with``: counts the calls of a BackgroundMesh's ``size_at``,
    ``sizes_at`` and ``size_and_gradient`` (the exact evaluations behind the
    triangulator's size cache) and the CPU time spent in them (the analogue
    of the time Gmsh spends in its size callback); instance attributes
    shadow the methods."""

    def __init__(self, bm):
        self.bm = bm
        self.reset()

    def reset(self):
        self.calls, self.grad_calls, self.time = 0, 0, 0.0

    def __enter__(self):
        bm, clock = self.bm, time.process_time
        scalar, batched, gradient = bm.size_at, bm.sizes_at, bm.size_and_gradient

        def size_at(u, v, method=None):
            t = clock()
            h = scalar(u, v, method)
            self.time += clock() - t
            self.calls += 1
            return h

        def sizes_at(uv, method=None):
            t = clock()
            h = batched(uv, method)
            self.time += clock() - t
            self.calls += len(h)
            return h

        def size_and_gradient(u, v):
            t = clock()
            r = gradient(u, v)
            self.time += clock() - t
            self.grad_calls += 1
            return r

        bm.size_at, bm.sizes_at, bm.size_and_gradient = size_at, sizes_at, size_and_gradient
        return self

    def __exit__(self, *exc):
        del self.bm.size_at, self.bm.sizes_at, self.bm.size_and_gradient
        return False


# --------------------------------------------------------------- cases
class Case:
    """A face, its sizing field and a description (what the field is)."""

    def __init__(self, key, title, face, field, note):
        self.key, self.title, self.face, self.field, self.note = key, title, face, field, note


def make_case(key, scale):
    import Part
    import sizingwb
    from FreeCAD import Vector as V
    if key == "plate":
        h = 1.0 * scale
        face = Part.makePlane(100.0, 50.0).cut(
            Part.Face(Part.Wire(Part.makeCircle(10.0, V(30.0, 25.0, 0.0))))).Faces[0]
        hole = [e for e in face.Edges if type(e.Curve).__name__ == "Circle"]
        field = sizingwb.SizingField(face, global_size=h)
        field.add_boundary_layer(hole, first_size=h / 4, thickness=h / 4, transition=20.0)
        note = ("plane 100 x 50 with a hole of radius 10 at (30, 25); global size %.3g; "
                "the hole edge carries a layer with first_size = thickness = %.3g and "
                "transition 20, so the size grades smoothly from %.3g at the hole to %.3g "
                "over 20 mm (natural-neighbor interpolation; no curvature sizing)"
                % (h, h / 4, h / 4, h))
        return Case(key, "plate with hole, graded", face, field, note)
    if key == "layer200":
        d = 1.0 * scale
        w, ht = 8.0 * scale, 4.0 * scale
        face = Part.makePlane(w, ht)
        bottom = [e for e in face.Edges
                  if abs(e.BoundBox.YMax) < 1e-9 and abs(e.BoundBox.YMin) < 1e-9]
        field = sizingwb.SizingField(face, global_size=d)
        field.add_boundary_layer(bottom, first_size=d / 200.0, layers=5, growth=2.0)
        note = ("paper Figures 5-7, 1:200: a %.3g x %.3g rectangle (plane), global size %.3g; "
                "the bottom edge carries a boundary layer with first_size = global / 200 = "
                "%.3g, 5 elements through the layer, growth 2:1" % (w, ht, d, d / 200.0))
        return Case(key, "1:200 boundary layer", face, field, note)
    if key == "cylinder":
        r, length = 10.0, 60.0
        phi = 5.0 * scale
        face = Part.makeCylinder(r, length).Faces[0]
        field = sizingwb.SizingField(face, global_size=2.0 * scale, max_spanning_angle=phi)
        note = ("lateral face of a cylinder r = %g, height %g (one seam); global size %.3g, "
                "max_spanning_angle %.3g deg, so d_phi = 2 r sin(phi/2) = %.3g"
                % (r, length, 2.0 * scale, phi, 2 * r * math.sin(math.radians(phi) / 2)))
        return Case(key, "cylinder face", face, field, note)
    if key == "bspline":
        models = C.model_paths()
        if "splinecage.stp" not in models:
            print("SKIP bspline: splinecage.stp not in %s" % C.MODELS_DIR)
            return None
        shape = Part.read(models["splinecage.stp"])
        fi = C.most_curved_bspline(shape)
        face = shape.Faces[fi]
        diag = face.BoundBox.DiagonalLength
        h = diag / 100.0 * scale
        field = sizingwb.SizingField(face, global_size=h, max_spanning_angle=10.0)
        note = ("splinecage.stp Face%d, the most curved BSplineSurface face (area %.4g); "
                "global size = face diagonal / 100 = %.3g, max_spanning_angle 10 deg"
                % (fi + 1, face.Area, h))
        return Case(key, "BSpline face (splinecage)", face, field, note)
    raise ValueError(key)


# --------------------------------------------------------------- measures
def measure(points, triangles, fs, proj):
    """Quality dict by sizingwb.core.quality, with targets from our sizing
    function at each unique edge's world midpoint projected to (u, v)."""
    from sizingwb.core import quality as q
    e = q.unique_edges(triangles)
    mid = 0.5 * (points[e[:, 0]] + points[e[:, 1]])
    target = fs.sizes_at(proj.uv_many(mid))
    rep = q.report(points, triangles, target=target)
    return rep


def row_of(name, n_tri, timing, rep, extra=""):
    t = timing.median
    return dict(name=name, n=n_tri, t=t, tmin=timing.min, tmax=timing.max,
                rate=n_tri / t if t > 0 else float("nan"),
                amin=rep["min_angle"]["min"], f20=rep["frac_min_angle_ok"],
                gmean=rep["gamma"]["mean"], gmin=rep["gamma"]["min"],
                fsize=rep["frac_size_ok"], ratio_med=rep["size_ratio"]["p50"], extra=extra)


def run_case(case, gmsh, args, tmpdir):
    import sizingwb
    print("\n== %s: %s" % (case.key, case.note), flush=True)
    tb = C.timed(case.field.build)
    fs = case.field.face(0)
    if not fs.ok:
        print("SKIP %s: the field could not be built: %s" % (case.key, fs.error))
        return None
    s = case.field.summary()
    print("  field build: %.3g s cpu, %d sizing vertices %s, %d edge nodes"
          % (tb.cpu, s["background_vertices"], s["sources"], s["edge_nodes"]), flush=True)
    proj = Projector(case.face, fs.background.bounds)
    rows = []

    spy = SizingSpy(fs.background)
    info = {}

    def ours():
        spy.reset()
        out = sizingwb.mesh(case.field)
        info["calls"], info["grad"], info["cb"] = spy.calls, spy.grad_calls, spy.time
        return out

    with spy:
        tm = C.repeat(ours, args.repeats, args.clock, label="ours")
    res = tm.result
    rep = measure(res.points, res.triangles, fs, proj)
    r = row_of("ours", len(res.triangles), tm, rep,
               extra="%d exact size queries + %d value-and-gradient evaluations (size "
               "cache), %.3g s in the sizing function" % (info["calls"], info["grad"],
                                                          info["cb"]))
    r["cb"], r["calls"] = info["cb"], info["calls"]
    rows.append(r)
    print("  ours: %d triangles, %s; %s" % (len(res.triangles), tm.fmt(), r["extra"]),
          flush=True)

    brep = os.path.join(tmpdir, case.key + ".brep")
    case.face.exportBrep(brep)
    g = GmshCase(gmsh, brep, fs, proj)
    for alg, label in ((6, "Gmsh Frontal-Delaunay (6)"), (5, "Gmsh Delaunay (5)")):
        info = {}

        def go():
            info["calls"], info["cb"] = g.run(alg)

        tg = C.repeat(go, args.repeats, args.clock, label=label)
        pts, tri = g.mesh()
        rep = measure(pts, tri, fs, proj)
        cb = info["cb"]
        extra = "%d size calls, %.3g s in the callback" % (info["calls"], cb)
        if g.fallbacks:
            extra += "; %d calls fell back to linear" % len(g.fallbacks)
            print("  WARNING: %d natural-neighbor size_at calls raised ZeroDivisionError, "
                  "e.g. at uv %s" % (len(g.fallbacks), ", ".join(
                      "(%.17g, %.17g)" % p for p in g.fallbacks[:3])))
        r = row_of(label, len(tri), tg, rep, extra=extra)
        r["cb"] = cb
        r["calls"] = info["calls"]
        rows.append(r)
        print("  %s: %d triangles, %s; %s" % (label, len(tri), tg.fmt(), r["extra"]),
              flush=True)
    if args.profile:
        profile_ours(case)
    return dict(case=case, rows=rows, build=tb.cpu, summary=s)


def profile_ours(case, top=12):
    import cProfile
    import pstats
    import sizingwb
    pr = cProfile.Profile()
    pr.enable()
    sizingwb.mesh(case.field)
    pr.disable()
    st = pstats.Stats(pr)
    total = st.total_tt
    items = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:top]
    print("  cProfile of ours on %s (%.3g s under the profiler), top %d by own time:"
          % (case.key, total, top))
    for (fn, line, func), (cc, nc, tt, ct, _) in items:
        short = fn.replace(C.REPO_ROOT + os.sep, "")
        print("    %7.3f s own %5.1f %%  %7.3f s cum  %8d calls  %s:%d(%s)"
              % (tt, 100 * tt / total, ct, nc, short, line, func))
    case.profile = [(fn.replace(C.REPO_ROOT + os.sep, ""), line, func, nc, tt, ct)
                    for (fn, line, func), (cc, nc, tt, ct, _) in items]
    case.profile_total = total


# --------------------------------------------------------------- report
def case_table(result):
    head = ["mesher", "triangles", "time", "triangles/s", "min angle", "≥ 20°",
            "mean gamma", "edges in [0.7, 1.4]", "median length/target", "notes"]
    body = []
    for r in result["rows"]:
        body.append([r["name"], r["n"], "%.3g s [%.3g – %.3g]" % (r["t"], r["tmin"], r["tmax"]),
                     "%.0f" % r["rate"], "%.1f°" % r["amin"], "%.2f %%" % (100 * r["f20"]),
                     "%.3f" % r["gmean"], "%.1f %%" % (100 * r["fsize"]),
                     "%.3f" % r["ratio_med"], r["extra"]])
    return head, body


def ratio_rows(result):
    ours = result["rows"][0]
    out = []
    for g in result["rows"][1:]:
        t_k = g["t"] - g["cb"]
        o_k = ours["t"] - ours["cb"]
        out.append([g["name"], "%.2fx" % (ours["t"] / g["t"]),
                    "%.2fx" % (o_k / t_k) if t_k > 0 else "–",
                    "%.2f" % (ours["n"] / g["n"]),
                    "%.2f" % (ours["rate"] / g["rate"]),
                    "%.3f" % (ours["f20"] / g["f20"]) if g["f20"] > 0 else "–",
                    "%.3f" % (ours["gmean"] / g["gmean"]),
                    "%.3f" % (ours["fsize"] / g["fsize"]) if g["fsize"] > 0 else "–"])
    head = ["ours / ...", "time", "time without sizing function / callback", "triangles",
            "triangles/s", "≥ 20° fraction", "mean gamma", "size conformance"]
    return head, out


def targets(result):
    """[(target, PASS/FAIL, detail)] for one case."""
    ours, gm = result["rows"][0], result["rows"][1:]
    best = lambda k: max(g[k] for g in gm)  # noqa: E731
    out = []
    for key, what in (("fsize", "size conformance >= Gmsh's best"),
                      ("f20", "fraction of min angle >= 20 deg >= Gmsh's best"),
                      ("gmean", "mean gamma >= Gmsh's best")):
        b = best(key)
        out.append((what, ours[key] >= b, "%.4f vs %.4f" % (ours[key], b)))
    for g in gm:
        out.append(("time <= 4x %s" % g["name"], ours["t"] <= 4 * g["t"],
                    "%.3g s vs 4 x %.3g s" % (ours["t"], g["t"])))
    ok_ = ours["t"] - ours["cb"]
    for g in gm:
        k = g["t"] - g["cb"]
        out.append(("(info) triangulator only: ours minus sizing function <= 4x %s minus "
                    "callback" % g["name"], k > 0 and ok_ <= 4 * k,
                    "%.3g s vs 4 x %.3g s" % (ok_, k)))
    if result["case"].key == "plate":
        out.append((">= 10 000 triangles/s (ours, plate)", ours["rate"] >= 10_000,
                    "%.0f triangles/s over %d triangles" % (ours["rate"], ours["n"])))
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse(argv)
    if args.real_models:
        import sizing_field
        return sizing_field.real_models(args, mesh=True)
    C.setup_paths()
    gmsh = import_gmsh()
    import FreeCAD
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    head_line = ("triangulator benchmark; %s; FreeCAD %s; Gmsh %s; clock: %s time, medians of "
                 "%d runs" % (C.machine_info(), ".".join(FreeCAD.Version()[:3]),
                              gmsh.option.getString("General.Version"), args.clock,
                              args.repeats))
    print(head_line, flush=True)
    results = []
    with tempfile.TemporaryDirectory(prefix="sizingwb-bench-") as tmp:
        for key in args.cases:
            case = make_case(key, args.scale)
            if case is None:
                continue
            r = run_case(case, gmsh, args, tmp)
            if r is not None:
                results.append(r)
    gmsh.finalize()
    md = ["# Triangulator benchmark (issue 4): ours vs Gmsh, same sizing function", "",
          "`/usr/bin/python3 bench/triangulate.py %s`" % " ".join(argv), "",
          head_line + ".", "",
          "Ours: `sizingwb.mesh(field)` on a built field (boundary nodes from our EdgeMesh; "
          "interior size queries answered by the triangulator's error-controlled size cache, "
          "relative tolerance 1 %, which calls the exact value and gradient lazily; quality "
          "and conformance below always use the exact sizing function). "
          "Gmsh: `generate(2)` (its own 1D + 2D meshing and default smoothing) on the same "
          "face via `occ.importShapes` of a .brep, our sizing function as size callback "
          "(world point -> uv by `Surface.parameter`, then `size_at`), "
          "MeshSizeExtendFromBoundary = MeshSizeFromPoints = MeshSizeFromCurvature = 0, one "
          "thread. Gmsh's time includes our Python callback (its share is in the notes); ours "
          "includes the same sizing function (its share is in the notes too, timed the same "
          "way); the ratio 'time without sizing function / callback' compares the two "
          "triangulators alone. Quality: `sizingwb.core.quality.report` "
          "for every mesh; target = our sizing function at each edge's world midpoint "
          "projected to uv, for every mesh.", ""]
    all_ok = True
    for r in results:
        case = r["case"]
        head, body = case_table(r)
        rhead, rbody = ratio_rows(r)
        tg = targets(r)
        print("\n### %s\n%s\n" % (case.title, case.note))
        print(C.text_table(head, body))
        print()
        print(C.text_table(rhead, rbody))
        print()
        for what, ok, detail in tg:
            info = what.startswith("(info")
            all_ok &= ok or info
            print("  %s  %s: %s" % ("PASS" if ok else "FAIL", what, detail))
        md += ["## %s" % case.title, "", case.note + ". Field build %.3g s, %d sizing vertices."
               % (r["build"], r["summary"]["background_vertices"]), "",
               C.md_table(head, body), "", C.md_table(rhead, rbody), "",
               C.md_table(["target", "result", "detail"],
                          [[w, "**PASS**" if ok else "**FAIL**", d] for w, ok, d in tg]), ""]
        prof = getattr(case, "profile", None)
        if prof:
            md += ["cProfile of ours (%.3g s under the profiler), top functions by own time:"
                   % case.profile_total, "",
                   C.md_table(["function", "calls", "own s", "cum s"],
                              [["`%s:%d(%s)`" % (f, ln, fn), nc, "%.3f" % tt, "%.3f" % ct]
                               for f, ln, fn, nc, tt, ct in prof]), ""]
    print("\nall targets %s" % ("PASS" if all_ok else "NOT met (see FAIL lines)"))
    if args.md:
        print("wrote", C.write_result(args.md, "\n".join(md)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
