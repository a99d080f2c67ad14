"""What the real-GUI tests (FreeCAD under Xvfb) share: the marks that skip
them without ``freecad`` / ``xvfb-run``, the start of a GUI script that
records message boxes and activates the workbench, the screenshot folder,
the sample model, and filling ``@NAME@`` placeholders of a script.

Importable without FreeCAD (pytest only).
"""

import shutil

import pytest

__all__ = ["NEEDS_GUI", "GUI_MARKS", "RECORD_BOXES", "SAMPLE_MODEL", "fill",
           "screenshot_dir", "sample_model"]

#: Skips a test when FreeCAD's GUI cannot be started headless.
NEEDS_GUI = pytest.mark.skipif(shutil.which("freecad") is None or shutil.which("xvfb-run") is None,
                               reason="needs freecad and xvfb-run")

#: ``pytestmark`` of a module of GUI tests.
GUI_MARKS = [pytest.mark.gui, NEEDS_GUI]

#: GUI-script lines: QMessageBox.warning / critical / question append
#: ``[title, text]`` to ``boxes`` instead of blocking (answering Ok), then
#: the Sizing workbench is activated.
RECORD_BOXES = r'''
from PySide import QtGui
import FreeCADGui as Gui

boxes = []
def record(*args, **kw):
    boxes.append([str(a) for a in args[1:3]])
    return QtGui.QMessageBox.Ok
QtGui.QMessageBox.warning = QtGui.QMessageBox.critical = QtGui.QMessageBox.question = record

Gui.activateWorkbench("SizingWorkbench")
'''

#: The public STEP model the GUI tests draw on (in ../shared/models).
SAMPLE_MODEL = "face_recognition_sample_part.stp"


def fill(body, **values):
    """`body` with each ``@NAME@`` replaced by ``repr(values[NAME])``."""
    for name, value in values.items():
        body = body.replace("@%s@" % name, repr(value))
    return body


def screenshot_dir(repo_root, *stale):
    """``out/screenshots`` of the checkout (created), with the files
    matching the glob patterns `stale` removed (left over from a run
    before, they must not pass for this run's)."""
    outdir = repo_root / "out" / "screenshots"
    outdir.mkdir(parents=True, exist_ok=True)
    for pattern in stale:
        for p in outdir.glob(pattern):
            p.unlink()
    return outdir


def sample_model(shared_models_dir):
    """Path of :data:`SAMPLE_MODEL`; skips the test when it is absent."""
    model = shared_models_dir / SAMPLE_MODEL
    if not model.exists():
        pytest.skip("%s is absent" % model)
    return model
