"""The sizing field's task panel in the real GUI (Xvfb): double-click opens
it, an edit previews (recompute + new overlay), Cancel restores the old
value and overlay, OK keeps the new one as an undo step.  The dialog's own
Cancel / OK buttons are clicked.  Screenshot: ``out/screenshots/
taskpanel_preview.png`` (the main window with the panel open)."""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)

pytestmark = _gui.GUI_MARKS

BODY = r'''
import os, time
import FreeCAD, FreeCADGui as Gui
from PySide import QtGui

OUTDIR = @OUTDIR@
''' + _gui.RECORD_BOXES + r'''
doc = FreeCAD.newDocument("TaskPanel")
box = doc.addObject("Part::Box", "Box")
box.Length, box.Width, box.Height = 40, 20, 10
doc.recompute()
Gui.Selection.addSelection(box)
Gui.runCommand("Sizing_Field")
field = doc.getObject("SizingField")
vobj = field.ViewObject
vp = vobj.Proxy
old = float(field.GlobalSize)
result["old"] = old
result["old_dmax"] = vp.info["dmax"]

def wait(seconds):
    t = time.time()
    while time.time() - t < seconds:
        QtGui.QApplication.processEvents()
        time.sleep(0.02)

def click(which):
    """Click the task dialog's button `which` (QDialogButtonBox.Ok / Cancel)."""
    for bb in Gui.getMainWindow().findChildren(QtGui.QDialogButtonBox):
        b = bb.button(which)
        if b is not None and b.isVisible():
            b.click()
            return True
    return False

def open_panel():
    vp.doubleClicked(vobj)
    wait(0.2)
    return vp.panel

panel = open_panel()
result["open"] = bool(Gui.Control.activeDialog())
result["form_value"] = panel.widgets["GlobalSize"].value()
result["proximity_shown"] = panel.widgets["UseProximity"].isChecked()
panel.widgets["GlobalSize"].setValue(old / 4)
wait(1.5)                                   # the preview runs after a pause
result["preview"] = {"GlobalSize": float(field.GlobalSize), "recomputes": panel.recomputes,
                     "dmax": vp.info["dmax"], "status": panel.status.text()}
Gui.updateGui()
Gui.getMainWindow().grab().save(os.path.join(OUTDIR, "taskpanel_preview.png"))
result["cancel_clicked"] = click(QtGui.QDialogButtonBox.Cancel)
wait(0.3)
result["after_cancel"] = {"GlobalSize": float(field.GlobalSize), "dmax": vp.info["dmax"],
                          "open": bool(Gui.Control.activeDialog()), "valid": field.isValid(),
                          "in_edit": Gui.ActiveDocument.getInEdit() is not None}

panel = open_panel()
panel.widgets["GlobalSize"].setValue(old / 2)
panel.widgets["UseCurvature"].setChecked(True)
panel.widgets["UseProximity"].setChecked(False)
result["ok_clicked"] = click(QtGui.QDialogButtonBox.Ok)  # before the preview pause ends
wait(0.5)
result["after_ok"] = {"GlobalSize": float(field.GlobalSize), "dmax": vp.info["dmax"],
                      "UseCurvature": bool(field.UseCurvature),
                      "UseProximity": bool(field.UseProximity),
                      "proximity_api": field.Proxy.field.proximity,
                      "open": bool(Gui.Control.activeDialog()), "valid": field.isValid(),
                      "touched": "Touched" in field.State}
result["undo"] = list(doc.UndoNames)

# the quadtree grid spin boxes: what each value they can show becomes
panel = open_panel()
grid = {}
for name in ("QuadtreeN", "QuadtreeM"):
    sb = panel.widgets[name]
    shown = {}
    for n in range(sb.minimum(), sb.maximum() + 1):
        sb.setValue(n)
        shown[n] = [sb.text(), panel.values()["QuadtreeGrid"]]
    grid[name] = {"min": sb.minimum(), "max": sb.maximum(), "shown": shown}
result["grid"] = grid
click(QtGui.QDialogButtonBox.Cancel)
wait(0.3)
result["grid_after_cancel"] = list(field.QuadtreeGrid)
result["boxes"] = boxes
'''


def test_taskpanel_cancel_restores_and_ok_keeps(run_freecad, fc_user_home, repo_root):
    outdir = _gui.screenshot_dir(repo_root)
    body = _gui.fill(BODY, OUTDIR=str(outdir))
    run = run_freecad(body, home=fc_user_home, gui=True, timeout=180)
    run.assert_clean()
    r = run.result
    old = r["old"]
    assert r["open"] and r["form_value"] == pytest.approx(old)
    assert r["proximity_shown"] is True          # the property's default
    p = r["preview"]
    assert p["GlobalSize"] == pytest.approx(old / 4) and p["recomputes"] == 1
    # a box has no size sources: the field is uniform, so the overlay's
    # colour range scales with GlobalSize -- the overlay followed the edit
    assert p["dmax"] == pytest.approx(r["old_dmax"] / 4, rel=1e-6)
    assert "faces" in p["status"]
    c = r["after_cancel"]
    assert r["cancel_clicked"]
    assert c["GlobalSize"] == pytest.approx(old)
    assert c["dmax"] == pytest.approx(r["old_dmax"])            # recomputed back
    assert not c["open"] and not c["in_edit"] and c["valid"]
    k = r["after_ok"]
    assert r["ok_clicked"]
    assert k["GlobalSize"] == pytest.approx(old / 2) and k["UseCurvature"]
    assert k["UseProximity"] is False and k["proximity_api"] is False
    assert k["dmax"] == pytest.approx(r["old_dmax"] / 2, rel=1e-6)   # flat faces: no curvature
    assert not k["open"] and k["valid"] and not k["touched"]
    assert r["undo"] and r["undo"][0].startswith("Edit"), r["undo"]
    # the spin boxes follow the API's one rule: every number they show is
    # accepted by check_quadtree_grid, "auto" (their minimum) is stored as 0
    from sizingwb.core.sources.curvature import check_quadtree_grid
    for k, name in enumerate(("QuadtreeN", "QuadtreeM")):
        g = r["grid"][name]
        auto = g["min"]
        for n, (text, stored) in g["shown"].items():
            n = int(n)
            if n == auto:
                assert text == "auto" and stored[k] == 0
            else:
                assert stored[k] == n
                assert check_quadtree_grid((n, n)) == (n, n)
        # the value below "auto" and above the maximum are what the rule refuses
        for bad in (auto, g["max"] + 1):
            with pytest.raises(ValueError):
                check_quadtree_grid((bad, 5))
    assert r["grid_after_cancel"] == [0, 0]
    assert r["boxes"] == []
