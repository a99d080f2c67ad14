"""``Sizing_FemMesh`` in the real FreeCAD GUI (Xvfb): a SizingMesh selected
inside an active FEM analysis becomes a FEM mesh object in that analysis,
and a CalculiX run from the script gives a result with a finite, positive
maximum von Mises stress (and the plate's Kt near Heywood's)."""

import os
import shutil
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)

import pytest  # noqa: E402

pytestmark = _gui.GUI_MARKS + [
    pytest.mark.skipif(shutil.which("ccx") is None,
                       reason="CalculiX's ccx is absent (apt-get install calculix-ccx)")]

BODY = _gui.RECORD_BOXES + r'''
import math, os
import FreeCAD
import FemGui
from sizingwb import femcase, fem
from sizingwb.app import objects as O

WORK = @WORK@
doc = FreeCAD.newDocument("FemCommand")
part = doc.addObject("Part::Feature", "Plate")
part.Shape = femcase.plate_shape()
doc.recompute()
hole = femcase.plate_edges(part.Shape)["hole"]
field = O.make_sizing_field(doc, [(part, [])], global_size=20.0)
O.make_boundary_layer(field, [(part, ["Edge%d" % hole])], first_size=2.0, layers=8,
                      growth=1.3)
mesh = O.make_sizing_mesh(field)
fem.fem_module_path()
import ObjectsFem
an = ObjectsFem.makeAnalysis(doc, "Analysis")
FemGui.setActiveAnalysis(an)
Gui.updateGui()

# a wrong selection: a message, nothing made
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
from sizingwb.gui.commands import COMMAND_OBJECTS
result["active_on_field"] = bool(Gui.Command.get("Sizing_FemMesh").isActive())
COMMAND_OBJECTS["Sizing_FemMesh"].Activated()
result["boxes_bad"] = list(boxes)
del boxes[:]
before = [o.Name for o in doc.Objects]

Gui.Selection.clearSelection()
Gui.Selection.addSelection(mesh)
result["active_on_mesh"] = bool(Gui.Command.get("Sizing_FemMesh").isActive())
Gui.runCommand("Sizing_FemMesh")
Gui.updateGui()
new = [o for o in doc.Objects if o.Name not in before]
result["new"] = [o.TypeId for o in new]
fo = new[0]
link = fem.part_link_name()
result["linked"] = getattr(fo, link).Name
result["in_analysis"] = fo in an.Group
result["nodes"] = fo.FemMesh.NodeCount
result["six_node"] = len(fo.FemMesh.getElementNodes(1))
result["vp"] = fo.ViewObject.TypeId if fo.ViewObject is not None else None
result["undo"] = list(doc.UndoNames)[:1] if doc.UndoMode else None

an, solver = femcase.make_analysis(doc, part, fo, analysis=an)
res = femcase.run_ccx(an, solver, WORK)
vm = max(res.vonMises)
result["vm_max"] = vm if math.isfinite(vm) else repr(vm)
result["kt"] = femcase.kt_net(res, fo.FemMesh)
result["boxes"] = list(boxes)
'''


def test_fem_mesh_command_in_an_analysis_then_ccx(run_freecad, fc_user_home, tmp_path):
    work = tmp_path / "ccx"
    work.mkdir()
    run = run_freecad(_gui.fill(BODY, WORK=str(work)), home=fc_user_home, gui=True,
                      timeout=300)
    run.assert_clean()
    r = run.result
    print({k: r[k] for k in ("nodes", "vm_max", "kt", "vp", "undo")})
    assert not r["active_on_field"] and r["active_on_mesh"]
    assert len(r["boxes_bad"]) == 1 and "sizing mesh" in r["boxes_bad"][0][1]
    assert r["new"] == ["Fem::FemMeshObjectPython"]
    assert r["linked"] == "Plate" and r["in_analysis"]
    assert r["vp"] == "FemGui::ViewProviderFemMeshPython"   # FEM draws it
    assert r["undo"] == ["Create FEM mesh"]                  # one undo step
    assert r["six_node"] == 6 and r["nodes"] > 500
    assert r["boxes"] == []
    assert isinstance(r["vm_max"], float) and r["vm_max"] > 0
    # the peak stress of the plate with a hole in tension
    assert abs(r["kt"] - 2.512) / 2.512 < 0.05
