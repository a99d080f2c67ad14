"""The README's GUI pictures, made in the FreeCAD GUI the way a user would.

Run (from the checkout, with sizingwb linked into FreeCAD's Mod folder)::

    xvfb-run -a freecad scripts/gui_docs_images.py

On ``../shared/models/CrankArm.brep`` (planes, cylinders, cones, BSpline
faces): *Sizing field* on the whole part, *Add boundary layer* on the two
circular edges of its widest bore, *Mesh*, *Quality report*; writes
``docs/images/gui_overlay.png`` (contours, 1000 x 750, isometric),
``gui_mesh.png`` (the mesh coloured by target size) and ``gui_quality.png``
(the dialog).  Look at them before committing.
"""

import os
import traceback

import FreeCAD
import FreeCADGui as Gui
import Part

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODEL = os.path.join(os.path.dirname(ROOT), "shared", "models", "CrankArm.brep")
OUT = os.path.join(ROOT, "docs", "images")


def curved(e):
    """An edge clearly longer than its chord (an arc or a circle)."""
    a, b = e.Vertexes[0].Point, e.Vertexes[-1].Point
    return e.Length > 1.05 * (a - b).Length


def is_bore(f):
    """A curved face with two curved edges whose outward normal points
    towards its centre of mass: the wall of a hole."""
    if type(f.Surface).__name__ == "Plane" or sum(curved(e) for e in f.Edges) < 2:
        return False
    u0, u1, v0, v1 = f.ParameterRange
    u, v = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    return f.normalAt(u, v).dot(f.CenterOfMass - f.valueAt(u, v)) > 0


def main():
    Gui.activateWorkbench("SizingWorkbench")
    doc = FreeCAD.newDocument("CrankArm")
    part = doc.addObject("Part::Feature", "CrankArm")
    shape = Part.Shape()
    shape.read(MODEL)
    part.Shape = shape
    doc.recompute()
    view = Gui.ActiveDocument.ActiveView
    view.viewIsometric()
    Gui.SendMsgToActiveView("ViewFit")

    def shot(name):
        Gui.Selection.clearSelection()   # selected objects are painted green
        Gui.updateGui()
        view.saveImage(os.path.join(OUT, name), 1000, 750, "White")

    Gui.Selection.addSelection(part)
    Gui.runCommand("Sizing_Field")
    field = [o for o in doc.Objects if o.Name.startswith("SizingField")][0]
    bore = max((f for f in part.Shape.Faces if is_bore(f)),
               key=lambda f: getattr(f.Surface, "Radius", 0.0))
    names = ["Edge%d" % (1 + [k for k, e in enumerate(part.Shape.Edges) if e.isSame(c)][0])
             for c in [e for e in bore.Edges if curved(e)][:2]]
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(field)
    for n in names:
        Gui.Selection.addSelection(part, n)
    Gui.runCommand("Sizing_BoundaryLayer")
    field.ViewObject.DisplayMode = "Contours"
    shot("gui_overlay.png")
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(field)
    Gui.runCommand("Sizing_Mesh")
    mesh = [o for o in doc.Objects if o.Name.startswith("SizingMesh")][0]
    shot("gui_mesh.png")
    from sizingwb.gui import commands
    Gui.Selection.addSelection(mesh)
    Gui.runCommand("Sizing_Quality")
    dlg = commands._open_dialogs[-1]
    Gui.updateGui()
    dlg.grab().save(os.path.join(OUT, "gui_quality.png"))


try:
    main()
except Exception:
    os.write(2, traceback.format_exc().encode())
    os._exit(1)
os._exit(0)
