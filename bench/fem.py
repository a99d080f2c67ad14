"""FEM meshes: sizingwb's ``to_femmesh`` and ``.inp`` writing against FEM's
own Gmsh mesher (``femmesh.gmshtools``), and the CalculiX Kt of both.

Per model (the bundled sample part, ``as1-oc-214.stp`` from the shared
models):

* ours: ``sizingwb.mesh`` (global size = bounding-box diagonal / 40, as the
  CLI), then ``to_femmesh(order=1)`` and ``(order=2)`` (CPU time, medians),
  and writing ``.inp`` (``sizingwb.fem.write``, S6 with groups);
* anchor: a ``Fem::FemMeshGmsh`` object with ``ElementDimension`` "2D",
  second order, ``CharacteristicLengthMax`` tuned so that its node count is
  within 15 % of ours, meshed by ``GmshTools.create_mesh()`` (writes the
  geometry, runs the gmsh binary, reads the mesh back: FEM's whole path),
  and ``FemMesh.writeABAQUS`` of its mesh.

The plate with a hole (``sizingwb.femcase``): our graded S6 mesh (2 mm on the
hole, 20 mm elsewhere) and FEM's Gmsh mesh at a comparable node count
(``CharacteristicLengthMax`` tuned; and with a ``FemMeshRegion`` of 2 mm on
the hole, FEM's way of refining there), both solved by CalculiX: Kt_net
against Heywood's 2.512.

Run: ``/usr/bin/python3 bench/fem.py`` (needs the ``gmsh`` and ``ccx``
binaries: ``apt-get install gmsh calculix-ccx``); ``--quick`` skips
as1-oc-214; results in ``bench/results/fem.md``.
"""

import argparse
import os
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common  # noqa: E402


def cpu(fn, repeats=3):
    """(median CPU seconds, last value) of ``fn()`` over ``repeats`` runs."""
    times, value = [], None
    for _ in range(repeats):
        t0 = time.process_time()
        value = fn()
        times.append(time.process_time() - t0)
    times.sort()
    return times[len(times) // 2], value


def gmsh_mesh(doc, part, clmax, region=None):
    """FEM's Gmsh mesh (2D, second order) of ``part`` with the largest size
    ``clmax``; ``region`` = (edge name, size) adds a FemMeshRegion.
    Returns (the mesh object, CPU + child seconds of create_mesh)."""
    import ObjectsFem
    from femmesh.gmshtools import GmshTools
    from sizingwb import fem
    mo = ObjectsFem.makeMeshGmsh(doc, "GmshMesh")
    setattr(mo, fem.part_link_name(), part)
    mo.ElementDimension = "2D"
    mo.ElementOrder = "2nd"
    mo.CharacteristicLengthMax = clmax
    if region is not None:
        r = ObjectsFem.makeMeshRegion(doc, mo, region[1], "HoleRegion")
        r.References = [(part, region[0])]
    doc.recompute()
    t0 = time.process_time()
    c0 = os.times()
    err = GmshTools(mo).create_mesh()
    c1 = os.times()
    t = time.process_time() - t0 + (c1.children_user - c0.children_user
                                    + c1.children_system - c0.children_system)
    if err:
        raise RuntimeError("gmsh: %s" % err)
    return mo, t


def gmsh_matching(doc, part, nodes, start, region=None, tol=0.15, tries=6):
    """FEM's Gmsh mesh whose node count is within ``tol`` of ``nodes``:
    secant steps on log(clmax) (nodes ~ clmax^-2)."""
    import math
    h = start
    best = None
    for _ in range(tries):
        mo, t = gmsh_mesh(doc, part, h, region)
        n = mo.FemMesh.NodeCount
        if best is None or abs(math.log(n / nodes)) < abs(math.log(best[3] / nodes)):
            best = (mo, t, h, n)
        if abs(n - nodes) <= tol * nodes:
            break
        h *= math.sqrt(n / nodes)
    return best[:3]


def bench_model(name, shape, repeats):
    import FreeCAD
    import sizingwb
    from sizingwb import fem
    size = shape.BoundBox.DiagonalLength / 40.0
    field = sizingwb.SizingField(shape, global_size=size)
    t0 = time.process_time()
    result = sizingwb.mesh(field)
    t_mesh = time.process_time() - t0
    t1, fm1 = cpu(lambda: fem.to_femmesh(result, order=1), repeats)

    def order2():
        result._quadratic_nodes = None   # time the midside placement too
        return fem.to_femmesh(result, order=2)
    t2, fm2 = cpu(order2, repeats)
    tmp = tempfile.mkdtemp()
    try:
        t_inp, _ = cpu(lambda: fem.write(result, os.path.join(tmp, "ours.inp"), order=2),
                       repeats)
        doc = FreeCAD.newDocument("BenchFem")
        try:
            part = doc.addObject("Part::Feature", "Part")
            part.Shape = shape
            doc.recompute()
            gmo, t_gmsh, h = gmsh_matching(doc, part, fm2.NodeCount, size)
            gfm = gmo.FemMesh
            t_ginp, _ = cpu(lambda: gfm.writeABAQUS(os.path.join(tmp, "gmsh.inp"), 1, False),
                            repeats)
        finally:
            FreeCAD.closeDocument(doc.Name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"model": name, "faces": len(shape.Faces), "size": size, "mesh_s": t_mesh,
            "tri": len(result.triangles), "nodes1": fm1.NodeCount, "nodes2": fm2.NodeCount,
            "to_femmesh1_s": t1, "to_femmesh2_s": t2, "inp_s": t_inp,
            "gmsh_clmax": h, "gmsh_nodes": gfm.NodeCount, "gmsh_elements": gfm.FaceCount,
            "gmsh_s": t_gmsh, "gmsh_inp_s": t_ginp}


def bench_plate():
    import FreeCAD
    import sizingwb
    from sizingwb import fem, femcase
    shape = femcase.plate_shape()
    result = sizingwb.mesh(femcase.plate_field(shape, 20.0, hole_size=2.0))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        kt, n = femcase.solve_plate(result, 2, os.path.join(tmp, "ours"), shape=shape)
        rows.append(("sizingwb graded (2 mm at the hole, 20 mm elsewhere)", n, kt))
        for label, region in (("FEM Gmsh, CharacteristicLengthMax only", None),
                              ("FEM Gmsh, MeshRegion 2 mm on the hole", True)):
            doc = FreeCAD.newDocument("BenchPlate")
            try:
                part = doc.addObject("Part::Feature", "Plate")
                part.Shape = shape
                doc.recompute()
                reg = None
                if region:
                    reg = ("Edge%d" % femcase.plate_edges(shape)["hole"], 2.0)
                mo, t, h = gmsh_matching(doc, part, n, 10.0, region=reg)
                gfm = mo.FemMesh
                an, solver = femcase.make_analysis(doc, part, mo)
                res = femcase.run_ccx(an, solver, os.path.join(tmp, "gmsh%d" % len(rows)))
                rows.append(("%s (clmax %.2f)" % (label, h), gfm.NodeCount,
                             femcase.kt_net(res, gfm)))
            finally:
                FreeCAD.closeDocument(doc.Name)
    del fem
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--md", default=os.path.join(_common.RESULTS_DIR, "fem.md"))
    args = ap.parse_args(argv)
    _common.setup_paths()
    import Part
    from sizingwb import fem
    fem.fem_module_path()
    from sizingwb.cad.sample import sample_part
    models = [("sample part", sample_part())]
    as1 = _common.model_paths().get("as1-oc-214.stp")
    if as1 and not args.quick:
        models.append(("as1-oc-214", Part.read(as1)))
    rows = []
    for name, shape in models:
        r = bench_model(name, shape, args.repeats)
        rows.append(r)
        print(r, flush=True)
    plate = bench_plate()
    for p in plate:
        print("plate: %s: %d nodes, Kt_net %.4f (%+.2f %% vs 2.512)"
              % (p[0], p[1], p[2], 100 * (p[2] / 2.512 - 1)), flush=True)
    header = ["model", "faces", "triangles", "to_femmesh order 1", "order 2 (nodes)",
              ".inp S6", "FEM Gmsh 2D 2nd order (nodes)", "Gmsh .inp",
              "ours mesh + order 2 / Gmsh"]
    table = []
    for r in rows:
        table.append([r["model"], r["faces"], r["tri"], "%.3f s" % r["to_femmesh1_s"],
                      "%.3f s (%d)" % (r["to_femmesh2_s"], r["nodes2"]), "%.3f s" % r["inp_s"],
                      "%.2f s (%d, clmax %.2f)" % (r["gmsh_s"], r["gmsh_nodes"],
                                                   r["gmsh_clmax"]),
                      "%.3f s" % r["gmsh_inp_s"],
                      "%.2fx" % ((r["mesh_s"] + r["to_femmesh2_s"]) / r["gmsh_s"])])
    print(_common.text_table(header, table))
    text = ["# FEM meshes: to_femmesh and .inp vs FEM's Gmsh mesher (bench/fem.py)", "",
            "`/usr/bin/python3 bench/fem.py`; CPU seconds, medians of %d; %s"
            % (args.repeats, _common.machine_info()), "",
            "Our meshing time (not in the to_femmesh columns): "
            + ", ".join("%s %.2f s" % (r["model"], r["mesh_s"]) for r in rows)
            + ". Gmsh's time is FEM's whole `GmshTools.create_mesh()` (geometry export, "
              "the gmsh process, reading the mesh back), CPU of this process and its "
              "children.", "",
            _common.md_table(header, table), "",
            "## Plate with a hole (S6, CalculiX), Kt_net against Heywood's 2.512", "",
            _common.md_table(["mesh", "FEM nodes", "Kt_net", "vs 2.512"],
                             [[p[0], p[1], "%.4f" % p[2], "%+.2f %%" % (100 * (p[2] / 2.512
                                                                                - 1))]
                              for p in plate]), ""]
    if not args.quick:
        _common.write_result(args.md, "\n".join(text))
        print("wrote", args.md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
