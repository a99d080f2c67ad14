"""Bad selections give a message box, not a traceback (real GUI, Xvfb).

QMessageBox.warning / critical / question are replaced inside the GUI
script so the boxes are recorded instead of blocking.  Shapes are made in
code (two boxes and a mesh), so no model file is needed.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)

pytestmark = _gui.GUI_MARKS

BODY = r'''
import FreeCAD, FreeCADGui as Gui
import Part, Mesh
from PySide import QtGui
''' + _gui.RECORD_BOXES + r'''
from sizingwb.gui import commands
doc = FreeCAD.newDocument("BadSelection")
box = doc.addObject("Part::Box", "Box")
other = doc.addObject("Part::Box", "Other")
other.Placement.Base = FreeCAD.Vector(50, 0, 0)
mesh = doc.addObject("Mesh::Feature", "MeshObject")
mesh.Mesh = Mesh.createBox(5, 5, 5)
doc.recompute()

def attempt(case, name, select, direct=False):
    """Select, run the command, record the new boxes and object count."""
    Gui.Selection.clearSelection()
    for item in select:
        Gui.Selection.addSelection(*item)
    n_boxes, n_objects = len(boxes), len(doc.Objects)
    active = bool(Gui.Command.get(name).isActive())
    if direct:
        commands.COMMAND_OBJECTS[name].Activated()   # what a macro can still call
    else:
        Gui.runCommand(name)
    result.setdefault("cases", {})[case] = {
        "active": active, "boxes": boxes[n_boxes:],
        "objects_added": len(doc.Objects) - n_objects}

for name in commands.COMMAND_NAMES:
    attempt("nothing:" + name, name, [], direct=True)
attempt("vertex", "Sizing_Field", [(box, "Vertex1")])
attempt("edge", "Sizing_Field", [(box, "Edge1")])
attempt("mesh object", "Sizing_Field", [(mesh,)])

# a field on Face1 of the box only
attempt("good field", "Sizing_Field", [(box, "Face1")])
field = [o for o in doc.Objects if getattr(getattr(o, "Proxy", None), "Type", "") == "Sizing::Field"][0]
f1 = box.Shape.Faces[0]
off_face = [i + 1 for i, e in enumerate(box.Shape.Edges)
            if not any(e.isSame(fe) for fe in f1.Edges)][0]
attempt("edge of another object", "Sizing_BoundaryLayer", [(field,), (other, "Edge1")])
attempt("edge off the field's faces", "Sizing_BoundaryLayer",
        [(field,), (box, "Edge%d" % off_face)])
attempt("edges, no field holds them", "Sizing_BoundaryLayer", [(other, "Edge2")])
attempt("a face for a layer", "Sizing_BoundaryLayer", [(field,), (box, "Face2"), (box, "Edge1")])
attempt("mesh without a field", "Sizing_Mesh", [(box,)], direct=True)
attempt("quality of a field", "Sizing_Quality", [(field,)], direct=True)
attempt("field of a field", "Sizing_Field", [(field,)], direct=True)
result["layers"] = len(field.Layers)
result["field_valid"] = field.isValid()
'''


def test_bad_selections_give_messages(run_freecad, fc_user_home):
    run = run_freecad(BODY, home=fc_user_home, gui=True, timeout=180)
    run.assert_clean()
    cases = run.result["cases"]
    good = cases.pop("good field")
    assert good["boxes"] == [] and good["objects_added"] == 1
    for case, c in cases.items():
        assert len(c["boxes"]) == 1, (case, c)
        title, text = c["boxes"][0]
        assert title and len(text) > 20, (case, c)
        assert "Traceback" not in text and "Error" not in text.split(":")[0], (case, text)
        assert c["objects_added"] == 0, (case, c)
    # IsActive: nothing selected greys every command out
    assert not any(c["active"] for k, c in cases.items() if k.startswith("nothing:"))
    # a vertex, an edge and a mesh object still reach the command, which explains
    for case, word in (("vertex", "vertex"), ("edge", "edge"), ("mesh object", "mesh")):
        assert cases[case]["active"], case
        assert word in cases[case]["boxes"][0][1].lower(), cases[case]
    assert cases["edge of another object"]["active"]
    assert "not on the faces" in cases["edge of another object"]["boxes"][0][1]
    assert "not on the faces" in cases["edge off the field's faces"]["boxes"][0][1]
    assert "not an edge" in cases["a face for a layer"]["boxes"][0][1]
    assert not cases["quality of a field"]["active"]
    assert run.result["layers"] == 0 and run.result["field_valid"]
