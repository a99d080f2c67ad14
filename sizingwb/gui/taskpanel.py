"""Task panel that edits a sizing field's parameters with a live preview.

Every edit is written to the object and recomputed after a short pause
(:data:`PREVIEW_DELAY_MS`), so the view provider redraws the contour
overlay while the panel is open.  OK keeps the values (one undo step);
Cancel writes the values the object had when the panel opened back and
recomputes, so the field and its overlay are as before.

The form is built in code (no .ui file): lengths in QDoubleSpinBox with
the unit as suffix (FreeCAD's internal mm), a check box for curvature, a
combo box for the interpolation.
"""

import FreeCAD
import FreeCADGui
from PySide import QtCore, QtGui

from ..core.sources.curvature import MAX_GRID, MIN_GRID
from .progress import Progress, busy

__all__ = ["SizingFieldTaskPanel", "PREVIEW_DELAY_MS", "PARAMETERS"]

PREVIEW_DELAY_MS = 350

#: Object properties the panel edits, in form order.
PARAMETERS = ("GlobalSize", "MinSize", "UseProximity", "UseCurvature", "MaxSpanningAngle",
              "Epsilon", "Interpolation", "QuadtreeGrid")


def _value(q):
    """A property value as a plain float (Quantity or number)."""
    return float(getattr(q, "Value", q))


def read_parameters(obj):
    """The edited parameters of `obj` as plain Python values."""
    return {"GlobalSize": _value(obj.GlobalSize), "MinSize": _value(obj.MinSize),
            "UseProximity": bool(obj.UseProximity),
            "UseCurvature": bool(obj.UseCurvature),
            "MaxSpanningAngle": _value(obj.MaxSpanningAngle),
            "Epsilon": float(obj.Epsilon), "Interpolation": str(obj.Interpolation),
            "QuadtreeGrid": [int(k) for k in obj.QuadtreeGrid]}


def write_parameters(obj, values):
    """Set the properties of `obj` whose value differs from `values`;
    returns the names changed."""
    now = read_parameters(obj)
    changed = []
    for name in PARAMETERS:
        if name in values and values[name] != now[name]:
            setattr(obj, name, values[name])
            changed.append(name)
    return changed



def _grid_value(spin_box):
    """A quadtree spin box's value as the QuadtreeGrid property stores it
    (0 for "auto")."""
    n = spin_box.value()
    return n if n >= MIN_GRID else 0

class SizingFieldTaskPanel:
    """FreeCAD task panel (``form``, ``accept``, ``reject``) for one field.

    Attributes for scripts and tests: ``widgets`` (name -> widget),
    ``saved`` (the values at opening), ``status`` (QLabel with the last
    recompute's outcome), ``recomputes`` (previews run)."""

    def __init__(self, obj):
        self.obj = obj
        self.doc = obj.Document
        self.saved = read_parameters(obj)
        self.recomputes = 0
        self._closing = False
        self.form = self._build_form()
        self.form.setWindowTitle("Sizing field: %s" % obj.Label)
        self._timer = QtCore.QTimer()
        self._timer.setSingleShot(True)
        self._timer.timeout.connect(self.preview_now)
        self._load(self.saved)
        self._connect()
        self.doc.openTransaction("Edit %s" % obj.Label)

    # ------------------------------------------------------------ the form
    def _build_form(self):
        form = QtGui.QWidget()
        form.setObjectName("SizingFieldTaskPanel")
        try:
            from .icons import icon
            form.setWindowIcon(QtGui.QIcon(icon("Sizing_Field")))
        except Exception:
            pass
        layout = QtGui.QFormLayout(form)
        w = {}

        def length(name, lo, tip):
            box = QtGui.QDoubleSpinBox()
            box.setObjectName(name)
            box.setDecimals(4)
            box.setRange(lo, 1e9)
            box.setSuffix(" mm")
            box.setToolTip(tip)
            w[name] = box
            return box

        layout.addRow("Global size", length(
            "GlobalSize", 1e-4, "d_global: the largest element size, used away from "
            "every size source"))
        layout.addRow("Minimum size", length(
            "MinSize", 0.0, "Lower bound of the sizing function (0 = automatic)"))
        for name, text, tip in (
                ("UseProximity", "Refine narrow faces",
                 "Put the boundary nodes of faces narrower than the size (chamfer rings, "
                 "fillet strips) close enough for angles above about 20 degrees"),
                ("UseCurvature", "Refine by curvature",
                 "Keep every element within the maximum spanning angle of a curved surface")):
            cb = QtGui.QCheckBox(text)
            cb.setObjectName(name)
            cb.setToolTip(tip)
            w[name] = cb
            layout.addRow(cb)
        ang = QtGui.QDoubleSpinBox()
        ang.setObjectName("MaxSpanningAngle")
        ang.setRange(0.1, 179.9)
        ang.setDecimals(1)
        ang.setSuffix(" \u00b0")
        ang.setToolTip("phi: the largest angle an element may span on a curved surface")
        w["MaxSpanningAngle"] = ang
        layout.addRow("Max. spanning angle", ang)
        eps = QtGui.QDoubleSpinBox()
        eps.setObjectName("Epsilon")
        eps.setRange(0.0, 0.99)
        eps.setDecimals(3)
        eps.setSingleStep(0.01)
        eps.setToolTip("Insertion filter: a sizing vertex is added only if it changes "
                       "the interpolated size by more than this fraction")
        w["Epsilon"] = eps
        layout.addRow("Epsilon", eps)
        combo = QtGui.QComboBox()
        combo.setObjectName("Interpolation")
        combo.addItems(list(self.obj.getEnumerationsOfProperty("Interpolation")
                            or ["Natural neighbor", "Linear"]))
        combo.setToolTip("Interpolation of sizes on the background mesh")
        w["Interpolation"] = combo
        layout.addRow("Interpolation", combo)
        row = QtGui.QHBoxLayout()
        for k, name in enumerate(("QuadtreeN", "QuadtreeM")):
            sb = QtGui.QSpinBox()
            sb.setObjectName(name)
            # the API's rule (check_quadtree_grid): MIN_GRID..MAX_GRID, or
            # "auto" (the value below MIN_GRID, stored as 0) for both
            sb.setRange(MIN_GRID - 1, MAX_GRID)
            sb.setSpecialValueText("auto")
            sb.setToolTip("Root grid of the curvature quadtree (%s, %d to %d points); "
                          "auto auto = chosen per face" % (("N", "M")[k], MIN_GRID, MAX_GRID))
            w[name] = sb
            row.addWidget(sb)
        layout.addRow("Quadtree grid", row)
        self.status = QtGui.QLabel("")
        self.status.setObjectName("SizingStatus")
        self.status.setWordWrap(True)
        layout.addRow(self.status)
        self.widgets = w
        return form

    def _load(self, v):
        w = self.widgets
        for name in ("GlobalSize", "MinSize", "MaxSpanningAngle", "Epsilon"):
            w[name].blockSignals(True)
            w[name].setValue(v[name])
            w[name].blockSignals(False)
        w["UseCurvature"].setChecked(v["UseCurvature"])
        w["UseProximity"].setChecked(v["UseProximity"])
        i = w["Interpolation"].findText(v["Interpolation"])
        w["Interpolation"].setCurrentIndex(max(i, 0))
        grid = (list(v["QuadtreeGrid"]) + [0, 0])[:2]
        for name, n in zip(("QuadtreeN", "QuadtreeM"), grid):
            w[name].setValue(n if n >= MIN_GRID else MIN_GRID - 1)
        w["MaxSpanningAngle"].setEnabled(v["UseCurvature"])

    def _connect(self):
        w = self.widgets
        for name in ("GlobalSize", "MinSize", "MaxSpanningAngle", "Epsilon"):
            w[name].valueChanged.connect(self._changed)
        w["UseCurvature"].toggled.connect(self._changed)
        w["UseProximity"].toggled.connect(self._changed)
        w["Interpolation"].currentIndexChanged.connect(self._changed)
        w["QuadtreeN"].valueChanged.connect(self._changed)
        w["QuadtreeM"].valueChanged.connect(self._changed)

    def values(self):
        """The parameters the form shows, as plain values."""
        w = self.widgets
        return {"GlobalSize": w["GlobalSize"].value(), "MinSize": w["MinSize"].value(),
                "UseProximity": w["UseProximity"].isChecked(),
                "UseCurvature": w["UseCurvature"].isChecked(),
                "MaxSpanningAngle": w["MaxSpanningAngle"].value(),
                "Epsilon": w["Epsilon"].value(),
                "Interpolation": w["Interpolation"].currentText(),
                "QuadtreeGrid": [_grid_value(w["QuadtreeN"]), _grid_value(w["QuadtreeM"])]}

    # ------------------------------------------------------------ preview
    def _changed(self, *args):
        self.widgets["MaxSpanningAngle"].setEnabled(self.widgets["UseCurvature"].isChecked())
        if not self._closing:
            self._timer.start(PREVIEW_DELAY_MS)

    def preview_now(self):
        """Write the form's values to the object and recompute now (the
        overlay follows); returns True when the recompute succeeded."""
        self._timer.stop()
        return self._apply(self.values(), "Preview")

    def _apply(self, values, what):
        if busy():
            self._timer.start(PREVIEW_DELAY_MS)  # a build is running: try later
            return False
        try:
            changed = write_parameters(self.obj, values)
        except Exception as exc:
            self._say("%s: %s" % (what, exc), error=True)
            return False
        if not changed and "Invalid" not in self.obj.State:
            return True
        with Progress("Sizing field %s" % self.obj.Label) as p:
            self.doc.recompute()
        self.recomputes += 1
        if p.cancelled:
            self._say("Cancelled: the overlay shows the last complete build.", error=True)
            return False
        if not self.obj.isValid():
            self._say(self.obj.getStatusString() or "recompute failed", error=True)
            return False
        faces = getattr(self.obj, "FaceCount", 0)
        self._say("%d faces, %d sizing vertices, %.2f s"
                  % (faces, getattr(self.obj, "BackgroundVertices", 0),
                     getattr(self.obj, "BuildTime", 0.0)))
        return True

    def _say(self, text, error=False):
        self.status.setText(text)
        self.status.setStyleSheet("color: #b00000;" if error else "")
        if error:
            FreeCAD.Console.PrintWarning("sizingwb: %s\n" % text)

    # ------------------------------------------------------------ buttons
    def getStandardButtons(self):
        # the flags themselves: int() of a flag fails under PySide6 (Qt6,
        # FreeCAD 1.1), and FreeCAD takes the flags on both
        return QtGui.QDialogButtonBox.Ok | QtGui.QDialogButtonBox.Cancel

    def accept(self):
        """Keep the form's values (recomputed) as one undo step; close."""
        self._closing = True
        self._timer.stop()
        self._apply(self.values(), "Accept")
        self.doc.commitTransaction()
        self._close()
        return True

    def reject(self):
        """Restore the values at opening, recompute, close."""
        self._closing = True
        self._timer.stop()
        try:
            write_parameters(self.obj, self.saved)
        finally:
            self.doc.abortTransaction()
        # abortTransaction undoes the edits where undo is on; recompute in
        # either case so the field and overlay are those of the old values
        self.obj.touch()
        with Progress("Sizing field %s" % self.obj.Label):
            self.doc.recompute()
        self._close()
        return True

    def _close(self):
        gdoc = FreeCADGui.getDocument(self.doc.Name)
        if gdoc is not None and gdoc.getInEdit() is not None:
            gdoc.resetEdit()
        else:
            FreeCADGui.Control.closeDialog()
