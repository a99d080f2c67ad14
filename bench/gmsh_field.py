"""Benchmark: the workbench's sizing field driving Gmsh (issue 13).

Run with Debian's interpreter (FreeCAD and ``python3-gmsh``)::

    /usr/bin/python3 bench/gmsh_field.py [--md bench/results/gmsh_field.md] [--no-3d]

Cases: the bundled sample part, ``as1-oc-214.stp`` (shared models) and the
paper's 1:200 boundary-layer model (Figures 5-7).  For each:

* (a) our triangulator with our field (``sizingwb.mesh``);
* (b) Gmsh with our field as its background view (``mesher="gmsh"``, the
  time includes writing the ``.pos``);
* (c) Gmsh with its own best-matching native options: ``MeshSizeMax`` =
  the global size, ``MeshSizeMin`` = the field's smallest size,
  ``MeshSizeFromCurvature`` = 360 / spanning angle elements per 2 pi, and on
  the 1:200 model a Distance + Threshold field on the layer edges (SizeMin
  alpha up to DistMin = beta, the layers' thickness, then linear to SizeMax
  d_global at DistMax = beta + the transition chi: the field's own profile;
  DistMin 0.5 alpha, the earlier choice, ramped up inside the layers and met
  59.6 % of our targets against 91.4 %).

Columns: wall time, triangles, min angle, mean gamma, conformance to our
field (fraction of edges within [0.7, 1.4] x target).  3D (solids): (a) our
surface + Gmsh's tetrahedra inside it, (b) Gmsh volume with our field, (c)
Gmsh volume native: tetrahedra and wall time.  Gmsh single-threaded.
"""

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)


def _cases():
    import Part
    import sizingwb
    from sizingwb.cad.sample import sample_part
    from sizingwb.figures import FIG5_GLOBAL, FIG5_RATIO, figure5_model
    out = []
    out.append(("sample part", lambda: sizingwb.SizingField(
        sample_part(), global_size=4.0, max_spanning_angle=20), None, 20.0, True))
    path = os.path.join(C.MODELS_DIR, "as1-oc-214.stp")
    if os.path.exists(path):
        shape = Part.read(path)
        out.append(("as1-oc-214.stp", lambda: sizingwb.SizingField(
            shape, global_size=shape.BoundBox.DiagonalLength / 40.0, max_spanning_angle=20),
            None, 20.0, True))
    face, layer_edges = figure5_model()

    def fig5():
        f = sizingwb.SizingField(face, global_size=FIG5_GLOBAL)
        f.add_boundary_layer(layer_edges, first_size=FIG5_GLOBAL / FIG5_RATIO, layers=5,
                             growth=2.0)
        return f
    out.append(("1:200 model", fig5, layer_edges, None, False))
    return out


def _row(label, variant, res, t):
    rep = res.quality()
    return [label, variant, "%.2f" % t, str(len(res.triangles)),
            "%.1f" % rep["min_angle"]["min"], "%.3f" % rep["gamma"]["mean"],
            "%.1f %%" % (100 * rep["frac_size_ok"])]


def gmsh_native(field, layer_edges, phi, volume):
    """Gmsh with its own size options (see the module docstring); returns
    (MeshResult, seconds)."""
    import numpy as np
    import gmsh
    from sizingwb import gmsh as G
    t0 = time.perf_counter()
    shape = G._shape_of(field, volume)
    tmp = "/tmp/sizingwb_bench_native.brep"
    shape.exportBrep(tmp)
    gmsh.initialize(readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)
        gmsh.model.occ.importShapes(tmp)
        gmsh.model.occ.synchronize()
        face_of = G._surface_to_face(gmsh, field)
        hmin = min(float(np.min(fs.background.sizes)) for fs in field.faces if fs.ok)
        gmsh.option.setNumber("Mesh.MeshSizeMax", field.global_size)
        gmsh.option.setNumber("Mesh.MeshSizeMin", hmin)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        if phi:
            gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", max(1, int(round(360.0 / phi))))
        if layer_edges:
            _, beta, chi = field.layers[0][2].resolve(field.global_size)
            alpha = field.layers[0][2].first_size
            cm = [np.array(tuple(e.CenterOfMass)) for e in layer_edges]
            curves = []
            for _, tag in gmsh.model.getEntities(1):
                c = np.array(gmsh.model.occ.getCenterOfMass(1, tag))
                if min(np.linalg.norm(c - x) for x in cm) < 1e-6:
                    curves.append(tag)
            d = gmsh.model.mesh.field.add("Distance")
            gmsh.model.mesh.field.setNumbers(d, "CurvesList", curves)
            try:
                gmsh.model.mesh.field.setNumber(d, "Sampling", 2000)           # >= 4.11
            except Exception:
                gmsh.model.mesh.field.setNumber(d, "NumPointsPerCurve", 2000)  # 4.8
            th = gmsh.model.mesh.field.add("Threshold")
            gmsh.model.mesh.field.setNumber(th, "InField", d)
            gmsh.model.mesh.field.setNumber(th, "SizeMin", alpha)
            gmsh.model.mesh.field.setNumber(th, "SizeMax", field.global_size)
            gmsh.model.mesh.field.setNumber(th, "DistMin", beta)
            gmsh.model.mesh.field.setNumber(th, "DistMax", beta + chi)
            gmsh.model.mesh.field.setAsBackgroundMesh(th)
            gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.model.mesh.generate(3 if volume else 2)
        res = G._collect(gmsh, field, face_of, 1, volume, t0)
    finally:
        gmsh.finalize()
    return res, time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--md", help="markdown output")
    ap.add_argument("--no-3d", action="store_true")
    a = ap.parse_args(argv)
    C.setup_paths()
    import sizingwb
    from sizingwb import gmsh as G
    rows, rows3 = [], []
    for label, make, layer_edges, phi, solid in _cases():
        field = make().build()
        t = time.perf_counter()
        ours = sizingwb.mesh(field)
        rows.append(_row(label, "(a) ours + our field", ours, time.perf_counter() - t))
        t = time.perf_counter()
        gm = sizingwb.mesh(field, mesher="gmsh")
        rows.append(_row(label, "(b) Gmsh + our field", gm, time.perf_counter() - t))
        try:
            nat, tn = gmsh_native(field, layer_edges, phi, False)
            rows.append(_row(label, "(c) Gmsh native", nat, tn))
        except Exception as exc:
            rows.append([label, "(c) Gmsh native", "failed: %s" % str(exc)[:40], "", "", "", ""])
        print("\n".join(" | ".join(r) for r in rows[-3:]), flush=True)
        if solid and not a.no_3d:
            for variant, run in (
                    ("(a) our surface + Gmsh tets", lambda: G.volume_from_surface(
                        sizingwb.mesh(field))),
                    ("(b) Gmsh volume + our field", lambda: sizingwb.mesh(
                        field, mesher="gmsh", volume=True)),
                    ("(c) Gmsh volume native", lambda: gmsh_native(field, None, phi, True)[0])):
                t = time.perf_counter()
                try:
                    r = run()
                    rows3.append([label, variant, str(len(r.tetrahedra)),
                                  "%.2f" % (time.perf_counter() - t)])
                except Exception as exc:
                    rows3.append([label, variant, "failed: %s" % str(exc)[:50], ""])
                print(" | ".join(rows3[-1]), flush=True)
    text = ["# Gmsh driven by the sizing field (bench/gmsh_field.py)", "",
            C.machine_info(), "",
            C.md_table(["case", "mesher", "time (s)", "triangles", "min angle",
                        "mean gamma", "edges in [0.7, 1.4] x target"], rows), ""]
    if rows3:
        text += ["3D:", "", C.md_table(["case", "mesher", "tetrahedra", "time (s)"], rows3), ""]
    out = "\n".join(str(t) for t in text)
    print(out)
    if a.md:
        C.write_result(a.md, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
