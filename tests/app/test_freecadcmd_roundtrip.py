"""Field, layer and mesh objects made by a macro in headless ``freecadcmd``,
saved, and reopened in a *fresh* ``freecadcmd`` process (issue 5, headless).

Each run loads this checkout through a private Mod folder (``fc_user_home``).
The second process must find the mesh in the file before any recompute,
rebuild identical counts on a forced recompute, and follow a GlobalSize
change (marked for recompute first, then more triangles for a smaller size).
"""

import shutil
import time

import pytest

pytestmark = [
    pytest.mark.freecad,
    pytest.mark.skipif(shutil.which("freecadcmd") is None, reason="freecadcmd not installed"),
]

# Part::Box plus Part::Cylinder in one field (curvature on), a boundary layer
# on an edge of the box's Face1, and the mesh; counts written to `result`.
CREATE_PRIMITIVES = """
import FreeCAD
from sizingwb.app import objects as O
doc = FreeCAD.newDocument("roundtrip")
box = doc.addObject("Part::Box", "Box")
box.Length, box.Width, box.Height = 20.0, 10.0, 5.0
cyl = doc.addObject("Part::Cylinder", "Cyl")
cyl.Radius, cyl.Height = 4.0, 6.0
cyl.Placement.Base = FreeCAD.Vector(40, 0, 0)
doc.recompute()
edge = next("Edge%d" % i for i, e in enumerate(box.Shape.Edges, 1)
            if any(e.isSame(fe) for fe in box.Shape.Faces[0].Edges))
field = O.make_sizing_field(doc, [(box, []), (cyl, [])], global_size=4.0,
                            use_curvature=True, max_spanning_angle=30.0)
layer = O.make_boundary_layer(field, [(box, [edge])], first_size=0.4, layers=3, growth=1.5)
mesh = O.make_sizing_mesh(field)
"""

# The same for a public STEP model as a Part::Feature (all its faces).
CREATE_MODEL = """
import FreeCAD, Part
from sizingwb.app import objects as O
doc = FreeCAD.newDocument("roundtrip")
model = doc.addObject("Part::Feature", "Model")
model.Shape = Part.read(MODEL)
doc.recompute()
field = O.make_sizing_field(doc, [model], global_size=20.0)
mesh = O.make_sizing_mesh(field)
"""

COUNTS = """
def of_type(doc, typ):
    return [o for o in doc.Objects if getattr(getattr(o, "Proxy", None), "Type", None) == typ]

def field_figures(fld):
    # boundary vertices and the largest size (world) over the background
    # meshes of a built SizingField
    built = [fs for fs in fld.faces if fs.ok] if fld is not None else []
    return (sum(1 for fs in built for s in fs.sources if s == "boundary"),
            max((float(max(fs.background_sizes)) for fs in built), default=None))

def counts(doc):
    f, = of_type(doc, "Sizing::Field")
    m, = of_type(doc, "Sizing::Mesh")
    boundary, largest = field_figures(f.Proxy.field)
    return {"field": f.Name, "mesh": m.Name, "faces": f.FaceCount,
            "background_vertices": f.BackgroundVertices, "failed": list(f.FailedFaces),
            "layers": [lay.Name for lay in f.Layers], "triangles": m.Triangles,
            "nodes": m.Nodes, "facets": m.Mesh.CountFacets, "points": m.Mesh.CountPoints,
            "area": m.Mesh.Area, "min_angle": m.MinAngle, "watertight": m.Watertight,
            "global_size": f.GlobalSize.Value, "boundary_vertices": boundary,
            "largest_size": largest}
"""

SAVE = COUNTS + """
result["created"] = counts(doc)
result["guiup"] = bool(FreeCAD.GuiUp)
import sys
result["qt_modules"] = sorted(m for m in sys.modules
                              if m.split(".")[0] in ("PySide", "PySide2", "PySide6", "shiboken2",
                                                     "PyQt5", "FreeCADGui", "pivy"))
doc.saveAs(PATH)
FreeCAD.closeDocument(doc.Name)
"""

REOPEN = COUNTS + """
import FreeCAD
doc = FreeCAD.openDocument(PATH)
f = doc.getObject(FIELD)
m = doc.getObject(MESH)
# straight from the file, before any recompute
result["types"] = sorted(o.Proxy.Type for o in doc.Objects if hasattr(o, "Proxy")
                         and hasattr(o.Proxy, "Type"))
result["mesh_type"] = m.TypeId
result["before_recompute"] = {"facets": m.Mesh.CountFacets, "triangles": m.Triangles,
                              "must_execute": bool(doc.mustExecute()),
                              "field_built": f.Proxy.field is not None,
                              "report_triangles": m.Proxy.report["n_triangles"]}
# a forced recompute of everything in this fresh process
for o in doc.Objects:
    o.touch()
doc.recompute()
result["invalid"] = [o.Name for o in doc.Objects if not o.isValid()]
result["recomputed"] = counts(doc)
# GlobalSize: marks the objects for recompute, then changes the mesh
f.GlobalSize = f.GlobalSize.Value / 2.0
result["after_edit"] = {"field_state": list(f.State), "mesh_must_execute": bool(m.MustExecute),
                        "doc_must_execute": bool(doc.mustExecute())}
doc.recompute()
result["finer"] = counts(doc)
result["invalid_after_edit"] = [o.Name for o in doc.Objects if not o.isValid()]
doc.save()
FreeCAD.closeDocument(doc.Name)
"""


def _round_trip(run_freecad, home, tmp_path, create, prelude=""):
    path = tmp_path / "sizing_roundtrip.FCStd"
    t0 = time.perf_counter()
    first = run_freecad(prelude + "PATH = %r\n" % str(path) + create + SAVE, home=home)
    t1 = time.perf_counter()
    first.assert_clean()
    assert path.is_file()
    assert first.result["guiup"] is False
    assert first.result["qt_modules"] == [], "headless objects must not load Qt or the GUI"
    c = first.result["created"]
    second = run_freecad("PATH = %r\nFIELD = %r\nMESH = %r\n" % (str(path), c["field"], c["mesh"])
                         + REOPEN, home=home)
    t2 = time.perf_counter()
    second.assert_clean()
    print("freecadcmd round trip: create+save %.1f s, reopen+recompute+edit %.1f s"
          % (t1 - t0, t2 - t1))
    return c, second.result


def _check(created, reopened):
    assert created["facets"] == created["triangles"] > 0
    before = reopened["before_recompute"]
    # the Mesh property came back from the file, no recompute needed
    assert before["facets"] == created["facets"]
    assert before["triangles"] == created["triangles"] == before["report_triangles"]
    assert before["must_execute"] is False and before["field_built"] is False
    assert reopened["mesh_type"] == "Mesh::FeaturePython"
    assert reopened["invalid"] == []
    # a fresh process rebuilds exactly the same field and mesh
    again = reopened["recomputed"]
    for key in ("faces", "background_vertices", "failed", "layers", "triangles", "nodes",
                "facets", "points", "watertight"):
        assert again[key] == created[key], key
    assert again["area"] == pytest.approx(created["area"], rel=1e-9)
    # halving GlobalSize marks field and mesh for recompute and refines the mesh
    edit = reopened["after_edit"]
    assert "Touched" in edit["field_state"]
    assert edit["mesh_must_execute"] and edit["doc_must_execute"]
    finer = reopened["finer"]
    assert reopened["invalid_after_edit"] == []
    assert finer["global_size"] == created["global_size"] / 2
    # the field is rebuilt at the new size: no size above it (the coarse
    # field had some), and finer edges give more boundary vertices.  The
    # total may fall: the paper's transition vertices grade small sizes up
    # to the global size, and fewer are needed when it is smaller.
    assert created["largest_size"] > finer["global_size"]
    assert finer["largest_size"] <= finer["global_size"] * (1 + 1e-9)
    assert finer["boundary_vertices"] > created["boundary_vertices"]
    assert finer["triangles"] > created["triangles"]
    assert finer["facets"] == finer["triangles"]


def test_primitives_round_trip_in_fresh_freecadcmd(run_freecad, fc_user_home, tmp_path):
    created, reopened = _round_trip(run_freecad, fc_user_home, tmp_path, CREATE_PRIMITIVES)
    assert created["faces"] == 6 + 3
    assert created["layers"] and created["failed"] == []
    assert created["watertight"] is True
    assert sorted(reopened["types"]) == ["Sizing::BoundaryLayer", "Sizing::Field",
                                         "Sizing::Mesh"]
    _check(created, reopened)


def test_step_model_round_trip_in_fresh_freecadcmd(run_freecad, fc_user_home, tmp_path,
                                                   shared_models_dir):
    model = shared_models_dir / "face_recognition_sample_part.stp"
    if not model.is_file():
        pytest.skip("%s is absent" % model)
    created, reopened = _round_trip(run_freecad, fc_user_home, tmp_path, CREATE_MODEL,
                                    prelude="MODEL = %r\n" % str(model))
    assert created["faces"] > 10
    _check(created, reopened)
