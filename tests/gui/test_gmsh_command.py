"""``Sizing_GmshMesh`` in the real FreeCAD GUI (Xvfb): on the bundled sample
part, a selected sizing field gives a FEM Gmsh mesh object with
tetrahedra (dim 3), in one undo step; the document saves and reloads with
the mesh."""

import os
import shutil
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402

pytestmark = _gui.GUI_MARKS + [pytest.mark.skipif(shutil.which("gmsh") is None,
                                                  reason="needs the gmsh binary")]

BODY = _gui.RECORD_BOXES + r'''
import os
import FreeCAD
import FreeCADGui as Gui
from sizingwb.cad.sample import sample_part
from sizingwb.app.objects import make_sizing_field
doc = FreeCAD.newDocument("GmshGui")
doc.UndoMode = 1
part = doc.addObject("Part::Feature", "Sample")
part.Shape = sample_part()
doc.recompute()
field = make_sizing_field(doc, [(part, [])], global_size=5.0, use_curvature=True,
                          max_spanning_angle=25)
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
result["active"] = bool(Gui.Command.get("Sizing_GmshMesh").isActive())
n_before = len(doc.Objects)
Gui.runCommand("Sizing_GmshMesh")
new = [o for o in doc.Objects if o.isDerivedFrom("Fem::FemMeshObject")]
result["boxes"] = boxes
result["new"] = len(doc.Objects) - n_before
result["fem"] = [(o.Name, o.FemMesh.VolumeCount, o.FemMesh.NodeCount,
                  o.ElementDimension, o.ElementOrder) for o in new]
link = "Shape" if "Shape" in new[0].PropertiesList else "Part"
result["link"] = getattr(new[0], link).Name if new else None
result["undo"] = list(doc.UndoNames)
path = os.path.join(@OUTDIR@, "gmsh_gui.FCStd")
doc.saveAs(path)
FreeCAD.closeDocument(doc.Name)
d = FreeCAD.openDocument(path)
back = [o for o in d.Objects if o.isDerivedFrom("Fem::FemMeshObject")]
result["reloaded"] = [(o.Name, o.FemMesh.VolumeCount, o.FemMesh.NodeCount) for o in back]
FreeCAD.closeDocument(d.Name)
'''


def test_gmsh_mesh_command_in_the_gui(run_freecad, fc_user_home, tmp_path):
    body = BODY.replace("@OUTDIR@", repr(str(tmp_path)))
    run = run_freecad(body, home=fc_user_home, gui=True, timeout=300)
    run.assert_clean()
    r = run.result
    assert r["active"]
    assert r["boxes"] == [], r["boxes"]
    assert r["new"] == 1 and len(r["fem"]) == 1
    name, tets, nodes, dim, order = r["fem"][0]
    assert tets > 1000 and dim == "3D" and order == "2nd"
    assert r["link"] == "Sample"
    assert any("Gmsh" in u for u in r["undo"]), r["undo"]
    assert r["reloaded"] == [[name, tets, nodes]]
