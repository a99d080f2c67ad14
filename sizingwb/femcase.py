"""The validation case: a plate with a hole in tension, solved by CalculiX
through FreeCAD FEM's own objects (headless or in the GUI).

Plate W x L x t = 100 x 200 x 1 mm in the xy plane, x along L, a hole of
diameter d = 20 mm in its middle, steel (E = 210 GPa, nu = 0.3); the edge
x = 0 is held in x (free to contract in y, so no Poisson restraint: a fully
fixed edge raised Kt by 0.5 %), the corner (0, 0) in y, both short edges in
z (no rigid motion), and the edge x = L pulled along +x with the nominal
gross stress 100 MPa (a force of 100 MPa x W x t).  The peak sigma_xx on the hole over
the net-section stress (100 MPa x W / (W - d)) is the stress concentration
factor Kt_net; Heywood's formula gives 2 + (1 - d / W)^3 = 2.512.

Needs FreeCAD's FEM module and the ``ccx`` binary (Debian:
``apt-get install calculix-ccx``); :func:`ccx_binary` says when it is missing.
"""

import shutil

import numpy as np

from . import fem

__all__ = ["W", "L", "T", "D", "GROSS_STRESS", "KT_HEYWOOD", "plate_shape", "plate_field",
           "make_analysis", "run_ccx", "kt_net", "solve_plate", "ccx_binary"]

W, L, T, D = 100.0, 200.0, 1.0, 20.0
GROSS_STRESS = 100.0
KT_HEYWOOD = 2.0 + (1.0 - D / W) ** 3
NET_STRESS = GROSS_STRESS * W / (W - D)


def ccx_binary():
    """Path of CalculiX's ``ccx``; FileNotFoundError saying how to install it."""
    path = shutil.which("ccx")
    if path is None:
        raise FileNotFoundError("CalculiX's ccx is not on PATH (Debian: apt-get install "
                                "calculix-ccx)")
    return path


def plate_shape():
    """The plate's face (a Part.Shape holding one face; world mm): edges
    ``left`` (x = 0), ``right`` (x = L), ``bottom`` (y = 0) and ``hole``
    found by :func:`plate_edges`."""
    import FreeCAD
    import Part
    plate = Part.makePlane(L, W)
    hole = Part.Face(Part.Wire([Part.makeCircle(D / 2.0, FreeCAD.Vector(L / 2.0, W / 2.0, 0))]))
    return plate.cut(hole)


def plate_edges(shape):
    """{"left", "right", "bottom", "hole"}: 1-based edge indices of ``shape``."""
    out = {}
    for i, e in enumerate(shape.Edges):
        bb = e.BoundBox
        if bb.XMax < 1e-9:
            out["left"] = i + 1
        elif bb.XMin > L - 1e-9:
            out["right"] = i + 1
        elif bb.YMax < 1e-9:
            out["bottom"] = i + 1
        elif bb.XMin > 1.0 and bb.XMax < L - 1.0:
            out["hole"] = i + 1
    return out


def plate_field(shape, size, hole_size=None, graded="layer", layers=None, growth=1.3):
    """A built SizingField on the plate: uniform ``size`` (world mm), or,
    with ``hole_size``, graded from ``hole_size`` on the hole's edge by a
    boundary layer (first size ``hole_size``, ``growth``, until the layer
    reaches ``size``) -- ``graded="layer"``."""
    import sizingwb
    field = sizingwb.SizingField(shape, global_size=size)
    if hole_size is not None:
        if graded != "layer":
            raise ValueError("graded must be 'layer', got %r" % (graded,))
        hole = shape.Edges[plate_edges(shape)["hole"] - 1]
        if layers is None:
            layers = max(1, int(np.ceil(np.log(size / hole_size) / np.log(growth))))
        field.add_boundary_layer([hole], first_size=hole_size, layers=layers, growth=growth)
    return field.build()


def make_analysis(doc, part, mesh_obj, thickness=T, name="Analysis", analysis=None):
    """A FEM analysis in ``doc`` on the plate ``part`` (a Part::Feature with
    :func:`plate_shape`) with FEM's own objects: a CalculiX (ccxtools)
    solver, steel, ElementGeometry2D ``thickness``, displacement constraints
    (see the module docstring) and a force on the right edge; ``mesh_obj`` (a FEM mesh
    object, e.g. from :func:`sizingwb.app.femmesh.make_fem_mesh`) is added
    unless already a member.  The objects go into ``analysis`` when given,
    else into a new one named ``name``.  Returns (analysis, solver)."""
    fem.fem_module_path()
    import ObjectsFem
    edges = plate_edges(part.Shape)
    an = analysis if analysis is not None else ObjectsFem.makeAnalysis(doc, name)
    # FreeCAD 1.0 spells it CalculiX (0.20: Calculix)
    make_solver = getattr(ObjectsFem, "makeSolverCalculiXCcxTools", None) or \
        ObjectsFem.makeSolverCalculixCcxTools
    solver = make_solver(doc)
    an.addObject(solver)
    mat = ObjectsFem.makeMaterialSolid(doc, "Steel")
    mat.Material = {"Name": "Steel", "YoungsModulus": "210000 MPa", "PoissonRatio": "0.30",
                    "Density": "7900 kg/m^3"}
    an.addObject(mat)
    an.addObject(ObjectsFem.makeElementGeometry2D(doc, thickness, "Thickness"))
    corner = [i + 1 for i, v in enumerate(part.Shape.Vertexes) if v.Point.Length < 1e-9][0]
    for cname, ref, dofs in (("HoldX", "Edge%d" % edges["left"], "xz"),
                             ("HoldZ", "Edge%d" % edges["right"], "z"),
                             ("HoldY", "Vertex%d" % corner, "y")):
        an.addObject(_held(ObjectsFem.makeConstraintDisplacement(doc, cname), part, ref, dofs))
    force = ObjectsFem.makeConstraintForce(doc, "Pull")
    force.References = [(part, "Edge%d" % edges["right"])]
    newtons = GROSS_STRESS * W * thickness
    if force.getTypeIdOfProperty("Force") == "App::PropertyFloat":
        force.Force = newtons            # FreeCAD 0.20, 0.21: a float in N
    else:
        # 1.0: a PropertyForce, whose plain floats are in mN (kg mm / s^2)
        import FreeCAD
        force.Force = FreeCAD.Units.Quantity("%.17g N" % newtons)
    force.Direction = (part, ["Edge%d" % edges["bottom"]])
    doc.recompute()
    if force.DirectionVector.x < 0:
        force.Reversed = True
    an.addObject(force)
    if mesh_obj not in an.Group:
        an.addObject(mesh_obj)
    doc.recompute()
    return an, solver


def _held(c, part, ref, dofs):
    """Constraint ``c`` holding the displacement components ``dofs`` at 0:
    ``xFree = False`` with a zero displacement (FreeCAD 0.20 and 1.0;
    0.20's ``xFix`` too where it exists)."""
    c.References = [(part, ref)]
    for d in dofs:
        setattr(c, d + "Free", False)
        if hasattr(c, d + "Fix"):
            setattr(c, d + "Fix", True)
    return c


def run_ccx(analysis, solver, workdir):
    """Write, run and load CalculiX through ``femtools.ccxtools.FemToolsCcx``
    in ``workdir``; returns the result object (``Fem::FemResultObject``).
    RuntimeError with FEM's message when the analysis is incomplete or ccx
    fails."""
    fem.fem_module_path()
    ccx_binary()
    from femtools import ccxtools
    fea = ccxtools.FemToolsCcx(analysis, solver)
    fea.update_objects()
    fea.setup_working_dir(workdir)
    fea.setup_ccx()
    message = fea.check_prerequisites()
    if message:
        raise RuntimeError("the analysis is incomplete: %s" % message)
    fea.write_inp_file()
    fea.ccx_run()
    fea.load_results()
    results = [o for o in analysis.Group if o.isDerivedFrom("Fem::FemResultObject")]
    if not results:
        raise RuntimeError("ccx gave no results (see %s)" % workdir)
    return results[-1]


def kt_net(result_obj, femmesh):
    """Peak sigma_xx on the hole divided by the net-section stress.

    The hole's nodes are those of ``femmesh`` (the input mesh) within
    1e-6 mm of the hole's radius; their stresses are read at the result
    mesh's nodes over them (in x, y).  FreeCAD 0.20 reports the results on
    the input nodes; 1.0 on the shells as CalculiX expands them into solid
    layers, numbered anew, with coordinates from the .frd file rounded to
    five digits -- hence the match by position, within 1e-3 of the hole's
    diameter, rather than by node number or exact radius."""
    nn = np.asarray(result_obj.NodeNumbers, dtype=int)
    sxx = np.asarray(result_obj.NodeStressXX, dtype=float)
    rmesh = getattr(getattr(result_obj, "Mesh", None), "FemMesh", None) or femmesh
    rp = np.array([tuple(rmesh.getNodeById(int(k)))[:2] for k in nn])
    nodes = femmesh.Nodes
    p = np.array([tuple(v)[:2] for v in nodes.values()])
    r = np.hypot(p[:, 0] - L / 2.0, p[:, 1] - W / 2.0)
    hole = p[np.abs(r - D / 2.0) < 1e-6]
    if not len(hole):
        raise RuntimeError("no mesh node on the hole")
    peak = -np.inf
    for k in range(0, len(hole), 256):
        d = np.linalg.norm(hole[k:k + 256, None, :] - rp[None, :, :], axis=2)
        near = d < 1e-3 * D
        if near.any():
            peak = max(peak, float(sxx[near.any(axis=0)].max()))
    if not np.isfinite(peak):
        raise RuntimeError("no result node on the hole")
    return peak / NET_STRESS


def solve_plate(result, order, workdir, shape=None, doc_name="PlateCheck"):
    """Kt_net of a MeshResult of the plate ``shape`` (default: the field's
    first face) with ``order`` 1 or 2, through a temporary document (closed
    afterwards): returns (Kt_net, number of FEM nodes)."""
    import FreeCAD
    fem.import_fem()
    doc = FreeCAD.newDocument(doc_name)
    try:
        part = doc.addObject("Part::Feature", "Plate")
        part.Shape = shape if shape is not None else result.field.input_faces[0]
        fm = fem.to_femmesh(result, order=order, shape=part.Shape)
        mo = doc.addObject("Fem::FemMeshObjectPython", "FEMMesh")
        mo.FemMesh = fm
        link = fem.part_link_name()
        mo.addProperty("App::PropertyLink", link, "FEM Mesh")
        setattr(mo, link, part)
        an, solver = make_analysis(doc, part, mo)
        res = run_ccx(an, solver, workdir)
        return kt_net(res, fm), int(fm.NodeCount)
    finally:
        FreeCAD.closeDocument(doc.Name)
