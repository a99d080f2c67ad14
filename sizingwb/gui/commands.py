"""The "Sizing" toolbar and menu commands; registered on import.

==================== =====================================================
``Sizing_Field``      sizing field from the selected faces (or whole objects)
``Sizing_BoundaryLayer`` boundary layer on selected edges of a field's faces
``Sizing_Mesh``       mesh the selected field (a SizingMesh object)
``Sizing_Overlay``    cycle the field's overlay: contours, background mesh,
                      sizing vertices, all, hidden
``Sizing_Quality``    quality report of the selected SizingMesh
``Sizing_GmshMesh``   FEM Gmsh tetrahedra of the field's part, sized by it
==================== =====================================================

Each command checks the selection itself and reports a bad one in a message
box (and on the console), never as a traceback: FreeCAD swallows exceptions
raised in ``Activated``, so every error is caught here.  Objects are made by
:mod:`sizingwb.app.objects`, whose ``make_*`` functions run in an undo
transaction and add nothing when they fail or are cancelled.  ``IsActive``
follows the selection cheaply (no geometry); the detailed checks run on
activation.  :data:`COMMAND_OBJECTS` maps names to the command instances, so
macros and tests can call ``Activated()`` even where ``IsActive`` is False.
"""

import math

import FreeCAD
import FreeCADGui as Gui

from . import selection_check as sc
from .progress import Progress, busy
from .icons import icon
from .viewproviders import FIELD_DISPLAY_MODES, attach

__all__ = ["COMMAND_OBJECTS", "COMMAND_NAMES", "OVERLAY_CYCLE", "report_error",
           "default_global_size", "nice_round"]

#: The overlay command's cycle of field display modes (None = hidden).
OVERLAY_CYCLE = tuple(FIELD_DISPLAY_MODES) + (None,)

#: Dialogs kept alive while open (Qt would delete them otherwise).
_open_dialogs = []


def _main_window():
    try:
        return Gui.getMainWindow()
    except Exception:
        return None


def report_error(title, text):
    """Tell the user `text`: a warning box in the GUI, a console error
    line in either case."""
    FreeCAD.Console.PrintError("sizingwb: %s: %s\n" % (title, text))
    if not FreeCAD.GuiUp:
        return
    try:
        from PySide import QtGui
        QtGui.QMessageBox.warning(_main_window(), title, text)
    except Exception as exc:  # no Qt: the console line is the message
        FreeCAD.Console.PrintWarning("sizingwb: no message box (%s)\n" % exc)


def _status(text):
    FreeCAD.Console.PrintMessage("sizingwb: %s\n" % text)
    mw = _main_window()
    if mw is not None:
        mw.statusBar().showMessage(text, 5000)


def nice_round(x):
    """`x` > 0 rounded to 1, 2 or 5 times a power of ten (nearest in log)."""
    if not (x > 0 and math.isfinite(x)):
        raise ValueError("need a positive finite number, got %r" % (x,))
    k = math.floor(math.log10(x))
    steps = [1.0, 2.0, 5.0, 10.0]
    m = x / 10.0 ** k
    best = min(steps, key=lambda s: abs(math.log(m / s)))
    return best * 10.0 ** k


def default_global_size(links):
    """A round global size for new fields: about 1/25 of the diagonal of the
    selected faces' bounding box (world length, mm)."""
    box = None
    for obj, subs in links:
        faces = obj.Shape.Faces
        for f in ([faces[int(s[4:]) - 1] for s in subs] if subs else faces):
            bb = f.BoundBox
            if box is None:
                box = FreeCAD.BoundBox(bb)
            else:
                box.add(bb)
    diag = box.DiagonalLength if box is not None else 0.0
    return nice_round(diag / 25.0) if diag > 0 else 5.0


class _Command:
    name = ""
    menu = ""
    tip = ""

    def GetResources(self):
        return {"Pixmap": icon(self.name), "MenuText": self.menu, "ToolTip": self.tip}

    def IsActive(self):
        if busy() or FreeCAD.ActiveDocument is None:
            return False
        try:
            return bool(self.active(Gui.Selection.getSelectionEx()))
        except Exception:
            return False

    def Activated(self):
        if busy():
            report_error(self.menu, "A build is running; wait for it or press Esc.")
            return
        doc = FreeCAD.ActiveDocument
        if doc is None:
            report_error(self.menu, "Open or create a document first.")
            return
        try:
            self.run(doc, Gui.Selection.getSelectionEx())
        except sc.SelectionError as exc:
            report_error(self.menu, str(exc))
        except Exception as exc:
            if type(exc).__name__ == "BuildCancelled":
                _status("%s cancelled: nothing was changed." % self.menu)
            else:
                report_error(self.menu, "%s failed: %s" % (self.menu, exc))

    # subclasses
    def active(self, selection):
        """Whether the command applies to `selection` (cheap: no geometry).
        The default: a sizing field is selected."""
        return _any_field(selection)

    def run(self, doc, selection):
        raise NotImplementedError


def _select(obj):
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(obj)


def _build(title, make, select=None):
    """Make a new object with ``make()`` under a :class:`Progress` titled
    `title`, attach its view provider and select `select` (default: the new
    object).  Returns the new object; what ``make`` raises propagates."""
    with Progress(title):
        obj = make()
    attach(obj)
    _select(obj if select is None else select)
    return obj


def _any_field(selection):
    """Whether a sizing field is among the selected objects (cheap, for
    ``IsActive``)."""
    return any(sc.is_field(s.Object) for s in selection)


class FieldCommand(_Command):
    name = "Sizing_Field"
    menu = "Sizing field from selection"
    tip = ("Create a sizing field on the selected faces (a selected Part object means "
           "all its faces) and show its sizing function on them")

    def active(self, selection):
        return sc.has_non_sizing_object(selection)

    def run(self, doc, selection):
        from ..app.objects import make_sizing_field
        links = sc.field_links(selection)
        obj = _build("Sizing field", lambda: make_sizing_field(
            doc, links, global_size=default_global_size(links)))
        _status("%s: %d faces, %d sizing vertices" % (obj.Label, obj.FaceCount,
                                                      obj.BackgroundVertices))
        return obj


class BoundaryLayerCommand(_Command):
    name = "Sizing_BoundaryLayer"
    menu = "Add boundary layer"
    tip = ("Add a boundary layer (small elements growing away from the edges) on the "
           "selected edges of a sizing field's faces")

    def active(self, selection):
        doc = FreeCAD.ActiveDocument
        return sc.has_edges(selection) and any(sc.is_field(o) for o in doc.Objects)

    def run(self, doc, selection):
        from ..app.objects import make_boundary_layer
        field, links = sc.layer_target(selection, doc.Objects)
        first = nice_round(float(field.GlobalSize) / 20.0)
        obj = _build("Boundary layer",
                     lambda: make_boundary_layer(field, links, first_size=first),
                     select=field)
        _status("%s on %s: first size %g mm" % (obj.Label, field.Label, first))
        return obj


class MeshCommand(_Command):
    name = "Sizing_Mesh"
    menu = "Mesh"
    tip = "Triangulate the faces of the selected sizing field following its sizing function"

    def run(self, doc, selection):
        from ..app.objects import make_sizing_mesh
        field = sc.selected_field(selection, "meshing")
        obj = _build("Meshing %s" % field.Label, lambda: make_sizing_mesh(field))
        _show_only_mesh(field)
        _status("%s: %d triangles, min angle %.1f deg" % (obj.Label, obj.Triangles,
                                                          obj.MinAngle))
        return obj


def _show_only_mesh(field):
    """After meshing: hide the field's overlay and the parts under it, so
    the new mesh (coloured by target size) is seen alone; Space (or the
    overlay command) shows them again."""
    from ..app.links import links_of
    try:
        field.ViewObject.Visibility = False
        for obj, _ in links_of(field.Faces):
            if getattr(obj, "ViewObject", None) is not None:
                obj.ViewObject.Visibility = False
    except Exception as exc:
        FreeCAD.Console.PrintWarning("sizingwb: could not hide the field: %s\n" % exc)


class GmshMeshCommand(_Command):
    name = "Sizing_GmshMesh"
    menu = "FEM Gmsh mesh with sizing field"
    tip = ("Mesh the selected sizing field's part with FEM's Gmsh mesher (second-order "
           "tetrahedra), the sizing field as Gmsh's background size")

    def run(self, doc, selection):
        from ..app.gmshmesh import make_gmsh_mesh
        field = sc.selected_field(selection, "Gmsh meshing")
        with Progress("Gmsh meshing %s" % field.Label):
            obj = make_gmsh_mesh(field, dim=3, order=2)
        _select(obj)
        _status("%s: %d tetrahedra, %d nodes" % (obj.Label, obj.FemMesh.VolumeCount,
                                                obj.FemMesh.NodeCount))
        return obj


class OverlayCommand(_Command):
    name = "Sizing_Overlay"
    menu = "Toggle overlays"
    tip = ("Cycle the selected field's overlay: contours, background mesh, sizing "
           "vertices coloured by source, all of them, hidden")

    def run(self, doc, selection):
        field = sc.selected_field(selection, "the overlay")
        vp = attach(field)
        vobj = field.ViewObject
        now = vobj.DisplayMode if vobj.Visibility else None
        k = OVERLAY_CYCLE.index(now) if now in OVERLAY_CYCLE else -1
        nxt = OVERLAY_CYCLE[(k + 1) % len(OVERLAY_CYCLE)]
        if nxt is None:
            vobj.Visibility = False
            _status("%s: overlay hidden" % field.Label)
            return None
        vobj.DisplayMode = nxt
        vobj.Visibility = True
        if vp is not None and vp.refresh() is None:
            # not built yet (e.g. just opened): build now
            vp._field(build=True)
            vp.refresh()
        _status("%s: overlay shows %s" % (field.Label, nxt.lower()))
        return nxt


class QualityCommand(_Command):
    name = "Sizing_Quality"
    menu = "Quality report"
    tip = ("Histograms of minimum angle, gamma and size conformance of the selected "
           "sizing mesh, its worst triangles, and colouring by gamma")

    def active(self, selection):
        return any(sc.is_sizing_mesh(s.Object) for s in selection)

    def run(self, doc, selection):
        from .quality_dialog import QualityDialog
        obj = sc.selected_mesh(selection)
        attach(obj)
        dlg = QualityDialog(obj, _main_window())
        _open_dialogs[:] = [d for d in _open_dialogs if d.isVisible()] + [dlg]
        dlg.show()
        return dlg


COMMAND_OBJECTS = {c.name: c for c in (FieldCommand(), BoundaryLayerCommand(), MeshCommand(),
                                       OverlayCommand(), QualityCommand(), GmshMeshCommand())}
COMMAND_NAMES = tuple(COMMAND_OBJECTS)

for _name, _cmd in COMMAND_OBJECTS.items():
    Gui.addCommand(_name, _cmd)
