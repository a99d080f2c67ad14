"""Benchmark: the spanning angle our meshes realize per element, against phi and against Gmsh (issue 14, item 4).

Run with Debian's interpreter (it has FreeCAD and matplotlib)::

    /usr/bin/python3 bench/spanning_angle.py            # all cases, a few minutes
    /usr/bin/python3 bench/spanning_angle.py --quick    # sphere, torus, bump
    /usr/bin/python3 bench/spanning_angle.py --phi 15 --cases sphere torus

Measurement only: this script judges the sizing, it does not change it.

**Realized spanning angle** of a triangle: the largest angle between the
surface normals at two of its nodes (each node projected onto the
triangle's CAD face by OCC, the normal taken there).  This is the paper's
quantity: eqs. 8-9 size an element edge so that the normals at its two ends
differ by at most phi (d_phi = 2 r_c sin(phi / 2), r_c from the normals at
two points a distance h apart); a triangle's is the worst of its three edges.

**Curvature-governed** triangles: those with a node where the spanning angle
size 2 sin(phi / 2) / kappa_max (kappa_max the largest principal curvature
there, ``Surface.curvature``) is below the global size h; only there does
phi bound the element.  The percentiles (50, 90, 99, max) are over those
triangles; the issue's aim is the 99th percentile within phi and the median
at least 0.8 phi.

Cases (phi = 20 degrees by default, min size h / 100):

* ``sphere``: radius 10 mm, h = 10 mm; ``torus``: radii 10 and 3 mm, h = 10 mm
  (curvature governs everywhere);
* ``bump``: the paper's Figure 9 BSpline surface
  (``sizingwb.figures.figure9_face``), h = 2.5 mm as in the figure;
* ``splinecage``, ``trj7``, ``hammer``: shared BSpline models, h = diagonal / 40
  (as bench/models.py), read as the command line reads them.

For each, ours (``SizingField(..., global_size=h, min_size=h/100,
max_spanning_angle=phi)`` then ``sizingwb.mesh``) and Gmsh at the same
settings (as bench/models.py: ``MeshSizeMax`` h, ``MeshSizeMin`` h/100,
``MeshSizeFromCurvature`` 360/phi, Frontal-Delaunay; the analytic cases
through a BREP file): triangle counts, the spanning-angle percentiles and
the max chordal deviation (bench/_meshcompare.py, same code for both).
Writes ``bench/results/spanning_angle.md`` and
``docs/images/spanning_angle.png`` (histograms) on a full run.
"""

import argparse
import json
import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)
import _meshcompare as MC  # noqa: E402

import numpy as np  # noqa: E402

CASES = ("sphere", "torus", "bump", "splinecage", "trj7", "hammer")
QUICK = ("sphere", "torus", "bump")
MODEL_FILES = {"splinecage": "splinecage.stp", "trj7": "trj7_k1-al-214.stp",
               "hammer": "hammer.iges"}
PNG = os.path.join(C.REPO_ROOT, "docs", "images", "spanning_angle.png")


def parse(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", nargs="+", choices=CASES, default=None)
    ap.add_argument("--quick", action="store_true", help="the analytic cases only")
    ap.add_argument("--phi", type=float, default=20.0, help="spanning angle, degrees")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                    help="Gmsh threads (ours: workers when the API takes them)")
    ap.add_argument("--chordal-samples", type=int, default=1500)
    ap.add_argument("--timeout", type=float, default=1200.0)
    ap.add_argument("--md", default=None)
    ap.add_argument("--png", default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    full = a.cases is None and not a.quick
    if a.cases is None:
        a.cases = list(QUICK if a.quick else CASES)
    if full:
        a.md = a.md or os.path.join(C.RESULTS_DIR, "spanning_angle.md")
        a.png = a.png or PNG
    return a


def load_case(case, tmp):
    """(shape, gmsh input path, sew, h) of a case."""
    import FreeCAD
    import Part
    if case in MODEL_FILES:
        from sizingwb import cli
        path = os.path.join(C.MODELS_DIR, MODEL_FILES[case])
        shape = cli.load_shape(path)
        return shape, path, path.lower().endswith((".igs", ".iges")), \
            MC.diagonal(shape) / 40.0
    if case == "sphere":
        shape, h = Part.makeSphere(10.0), 10.0
    elif case == "torus":
        shape, h = Part.makeTorus(10.0, 3.0), 10.0
    elif case == "bump":
        from sizingwb.figures import figure9_face
        shape, h = figure9_face(), 2.5
    else:
        raise ValueError(case)
    del FreeCAD
    path = os.path.join(tmp, case + ".brep")
    shape.exportBrep(path)
    return shape, path, False, h


def governed(faces, points, triangles, tri_face, phi, h):
    """(m,) bool: a node of the triangle has 2 sin(phi/2) / kappa_max < h."""
    import math
    tri = np.asarray(triangles, np.int64)
    tf = np.asarray(tri_face, np.int64)
    out = np.zeros(len(tri), dtype=bool)
    k_need = 2.0 * math.sin(math.radians(phi) / 2.0) / h   # kappa above this governs
    for fi in np.unique(tf[tf >= 0]):
        s = faces[int(fi)].Surface
        ids = np.nonzero(tf == fi)[0]
        nodes, inv = np.unique(tri[ids].reshape(-1), return_inverse=True)
        _, uv = MC._project(s, points[nodes])
        kap = np.zeros(len(nodes))
        for i, (u, v) in enumerate(uv):
            try:
                kap[i] = max(abs(s.curvature(u, v, "Max")), abs(s.curvature(u, v, "Min")))
            except Exception:  # undefined at a pole: leave 0, another node decides
                kap[i] = 0.0
        out[ids] = (kap[inv.reshape(-1, 3)] > k_need).any(axis=1)
    return out


def measure(faces, points, triangles, tri_face, phi, h, samples):
    ang = MC.spanning_angles(faces, points, triangles, tri_face)
    gov = governed(faces, points, triangles, tri_face, phi, h)
    a = ang[gov & np.isfinite(ang)]
    pct = np.percentile(a, [50, 90, 99]).tolist() if len(a) else [float("nan")] * 3
    return {"triangles": int(len(triangles)), "governed": int(gov.sum()),
            "p50": pct[0], "p90": pct[1], "p99": pct[2],
            "max": float(a.max()) if len(a) else float("nan"),
            "angles": a.tolist(),
            "chordal": MC.chordal_deviation(faces, points, triangles, tri_face, samples)}


def run_case(args, case, gmsh_py, tmp):
    import inspect
    import sizingwb
    shape, path, sew, h = load_case(case, tmp)
    field = sizingwb.SizingField(shape, global_size=h, min_size=h / 100.0,
                                 max_spanning_angle=args.phi)
    faces = field.input_faces
    kb = {"workers": args.workers} if "workers" in inspect.signature(field.build).parameters \
        else {}
    field.build(**kb)
    km = {}
    from sizingwb import mesher
    if "workers" in inspect.signature(mesher.mesh).parameters:
        km["workers"] = args.workers
    res = sizingwb.mesh(field, **km)
    row = {"case": case, "h": h, "faces": len(faces)}
    row["ours"] = measure(faces, res.points, res.triangles, res.face_ids, args.phi, h,
                          args.chordal_samples)
    out = os.path.join(tmp, case + "_gmsh.npz")
    g = MC.run_gmsh_child(gmsh_py, path, out, h, h / 100.0, args.phi, args.workers, sew,
                          args.timeout)
    if "error" in g:
        row["gmsh_error"] = g["error"]
        return row
    row["gmsh_version"] = g["version"]
    m = np.load(out)
    fmap = MC.match_surfaces(faces, MC.surface_probes(m["points"], m["triangles"],
                                                      m["tri_surface"], m["surfaces"]))
    t2f = dict(zip(m["surfaces"].tolist(), fmap.tolist()))
    tf = np.array([t2f.get(t, -1) for t in m["tri_surface"].tolist()], dtype=np.int64)
    row["gmsh"] = measure(faces, m["points"], m["triangles"], tf, args.phi, h,
                          args.chordal_samples)
    row["gmsh_unmatched"] = int(np.sum(fmap < 0))
    return row


HEADER = ["case", "h", "mesh", "triangles", "governed", "p50", "p90", "p99", "max",
          "p50 / phi", "p99 / phi", "max chordal", "aim (p99 <= phi, p50 >= 0.8 phi)"]


def table_rows(rows, phi):
    f = MC.fmt
    out = []
    for r in rows:
        for who in ("ours", "gmsh"):
            m = r.get(who)
            if m is None:
                out.append([r["case"], f(r["h"]), who, "-", "-", "-", "-", "-", "-", "-", "-",
                            "-", "ERROR " + r.get("gmsh_error", "")[:60]])
                continue
            ok = m["p99"] <= phi and m["p50"] >= 0.8 * phi
            out.append([r["case"], f(r["h"]), who, m["triangles"], m["governed"],
                        "%.1f" % m["p50"], "%.1f" % m["p90"], "%.1f" % m["p99"],
                        "%.1f" % m["max"], "%.2f" % (m["p50"] / phi), "%.2f" % (m["p99"] / phi),
                        f(m["chordal"]["max"]), "yes" if ok else "no"])
        if r.get("ours") and r.get("gmsh"):
            o, g = r["ours"], r["gmsh"]
            out.append([r["case"], "", "ours / Gmsh", "%.2f" % (o["triangles"] / g["triangles"]),
                        "", "", "", "", "", "", "",
                        "%.2f" % (o["chordal"]["max"] / g["chordal"]["max"])
                        if g["chordal"]["max"] > 0 else "-", ""])
    return out


def plot(rows, phi, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(rows)
    cols = min(3, n)
    nrow = (n + cols - 1) // cols
    fig, axes = plt.subplots(nrow, cols, figsize=(4.2 * cols, 3.2 * nrow), squeeze=False)
    top = 2.0 * phi
    bins = np.linspace(0, top, 41)
    for ax, r in zip(axes.flat, rows):
        for who, color in (("ours", "C0"), ("gmsh", "C1")):
            m = r.get(who)
            if not m or not m["angles"]:
                continue
            a = np.minimum(np.asarray(m["angles"]), top)
            label = "%s (%d, p99 %.1f)" % ("ours" if who == "ours" else "Gmsh",
                                           m["triangles"], m["p99"])
            ax.hist(a, bins=bins, histtype="step", color=color, density=True, label=label,
                    lw=1.3)
        ax.axvline(phi, color="k", lw=0.9)
        ax.axvline(0.8 * phi, color="k", lw=0.7, ls=":")
        ax.set_title(r["case"], fontsize=10)
        ax.set_xlabel("realized spanning angle (degrees)")
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle("Spanning angle per curvature-governed triangle, phi = %g deg "
                 "(solid: phi, dotted: 0.8 phi)" % phi, fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    args = parse(sys.argv[1:] if argv is None else argv)
    C.setup_paths()
    import _venv
    gmsh_py, gmsh_note = _venv.ensure_gmsh_venv()
    head = ["# Realized spanning angle per element (issue 14, item 4)", "", C.machine_info(),
            "", "phi = %g degrees, min size h / 100; %s; spanning angle of a triangle = the "
            "largest angle between the surface normals at two of its nodes; percentiles over "
            "the curvature-governed triangles (a node with 2 sin(phi/2) / kappa_max < h); max "
            "chordal deviation over %d sampled triangles (centroid and edge midpoints)."
            % (args.phi, gmsh_note, args.chordal_samples), ""]
    print("\n".join(head), flush=True)
    rows = []
    with tempfile.TemporaryDirectory(prefix="sizingwb-span-") as tmp:
        for case in args.cases:
            r = run_case(args, case, gmsh_py, tmp)
            rows.append(r)
            for line in C.text_table(HEADER, table_rows([r], args.phi)).splitlines()[2:]:
                print(line, flush=True)
    print()
    print(C.text_table(HEADER, table_rows(rows, args.phi)))
    if args.md:
        text = "\n".join(head) + "\n" + C.md_table(HEADER, table_rows(rows, args.phi)) + \
            "\n\n![spanning angle](../../docs/images/spanning_angle.png)\n"
        print("wrote", C.write_result(args.md, text))
    if args.png:
        print("wrote", plot(rows, args.phi, args.png))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
