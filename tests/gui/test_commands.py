"""The five Sizing commands in the real FreeCAD GUI (Xvfb), on a public STEP
model: workbench activation, selection through ``Gui.Selection``, every
command through ``Gui.runCommand``, objects and overlay nodes, screenshots
checked pixel by pixel, the quality dialog, and a cancelled mesh.

Screenshots (artifacts, gitignored) in ``out/screenshots/``:
``cmd_before.png`` (model), ``cmd_field.png`` (contours + legend),
``cmd_overlay_<mode>.png`` (each overlay mode), ``cmd_layer.png`` (after a
boundary layer), ``cmd_mesh.png``, ``cmd_mesh_gamma.png`` (mesh coloured by
gamma) and ``cmd_quality_dialog.png`` (the dialog's own grab).
"""

import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)
import _screenshot  # noqa: E402

pytestmark = _gui.GUI_MARKS

NAMES = ("Sizing_Field", "Sizing_BoundaryLayer", "Sizing_Mesh", "Sizing_Overlay",
         "Sizing_Quality")

BODY = r'''
import os, sys
import FreeCAD, FreeCADGui as Gui
import Part
from PySide import QtCore, QtGui

MODEL, OUTDIR = @MODEL@, @OUTDIR@
NAMES = @NAMES@
import time
T0 = time.time()
def log(step):  # progress in the output, to place a hang or a slow step
    os.write(1, ("step %.1f s: %s\n" % (time.time() - T0, step)).encode())
messages = []
def fake_box(*args, **kw):
    messages.append(str(args[2]) if len(args) > 2 else repr(args))
    return QtGui.QMessageBox.Ok
QtGui.QMessageBox.warning = fake_box
QtGui.QMessageBox.critical = fake_box
questions = []
def fake_question(*args, **kw):  # FreeCAD's "abort?" question must not come up
    questions.append(str(args[2]) if len(args) > 2 else repr(args))
    return QtGui.QMessageBox.No
QtGui.QMessageBox.question = fake_question

Gui.activateWorkbench("SizingWorkbench")
wb = Gui.activeWorkbench()
result["toolbar"] = wb.getToolbarItems().get("Sizing")
result["menus"] = wb.listMenus()
result["info"] = {n: Gui.Command.get(n).getInfo() for n in NAMES}

doc = FreeCAD.newDocument("CommandsTest")
model = doc.addObject("Part::Feature", "Model")
model.Shape = Part.read(MODEL)
doc.recompute()
view = Gui.ActiveDocument.ActiveView
view.viewIsometric()
Gui.SendMsgToActiveView("ViewFit")
Gui.updateGui()
def shot(name):
    Gui.updateGui()
    view.saveImage(os.path.join(OUTDIR, name), 1000, 750, "White")
shot("cmd_before.png")

from sizingwb.gui import overlay, legend, commands, viewproviders
sg = view.getSceneGraph()
def found():
    return {n: overlay.find_node(sg, n) is not None
            for n in (overlay.ROOT_NAME, overlay.SURFACE_NAME, overlay.ISOLINES_NAME,
                      legend.LEGEND_NAME, *overlay.SWITCH_NAMES.values())}
def active():
    return {n: bool(Gui.Command.get(n).isActive()) for n in NAMES}

result["active_nothing"] = active()
n_faces = len(model.Shape.Faces)
for i in range(n_faces):
    Gui.Selection.addSelection(model, "Face%d" % (i + 1))
result["n_selected"] = len(Gui.Selection.getSelectionEx()[0].SubElementNames)
result["n_faces"] = n_faces
result["active_faces"] = active()
result["found_before"] = found()

log('field')
Gui.runCommand("Sizing_Field")
fields = [o for o in doc.Objects if getattr(getattr(o, "Proxy", None), "Type", "") == "Sizing::Field"]
result["n_fields"] = len(fields)
field = fields[0]
result["field"] = {"FaceCount": field.FaceCount, "GlobalSize": float(field.GlobalSize),
                   "BackgroundVertices": field.BackgroundVertices,
                   "valid": field.isValid(), "mode": field.ViewObject.DisplayMode,
                   "vp": type(field.ViewObject.Proxy).__name__,
                   "icon": field.ViewObject.Proxy.getIcon()}
# the 23 faces were built in worker processes forked from the GUI
from sizingwb import parallel
built = field.Proxy.field
result["workers"] = {"used": built.workers, "note": built.parallel_note,
                     "cores": parallel.cpu_count()}
result["found_field"] = found()
vp = field.ViewObject.Proxy
result["overlay"] = {k: vp.info[k] for k in ("faces", "faces_drawn", "dmin", "dmax", "levels")}
result["active_field"] = active()
shot("cmd_field.png")

# a property change recomputes into a new overlay: curvature refinement
info_before = vp.info
field.UseCurvature = True
field.MaxSpanningAngle = 30.0
doc.recompute()
result["curvature"] = {"new_overlay": vp.info is not info_before, "dmin": vp.info["dmin"],
                       "vertices": field.BackgroundVertices, "valid": field.isValid()}
shot("cmd_field_curvature.png")

log('overlay cycle')
# the overlay command cycles the display modes, then hides, then shows again
cycle = []
for k in range(5):
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(field)
    Gui.runCommand("Sizing_Overlay")
    vis = field.ViewObject.Visibility
    cycle.append(field.ViewObject.DisplayMode if vis else None)
    if vis:
        cycle_modes = list(overlay.visible_modes(vp.root))
        cycle.append(cycle_modes)
        shot("cmd_overlay_%s.png" % field.ViewObject.DisplayMode.replace(" ", "_").lower())
result["cycle"] = cycle
Gui.runCommand("Sizing_Overlay")
result["back_to"] = [field.ViewObject.DisplayMode, field.ViewObject.Visibility]

# boundary layer on a circular edge of the largest cylinder, field selected too
cyl = max((i for i, f in enumerate(model.Shape.Faces) if type(f.Surface).__name__ == "Cylinder"),
          key=lambda i: model.Shape.Faces[i].Area)
cedge = [e for e in model.Shape.Faces[cyl].Edges if type(e.Curve).__name__ == "Circle"][0]
ename = "Edge%d" % (1 + [k for k, e in enumerate(model.Shape.Edges) if e.isSame(cedge)][0])
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
Gui.Selection.addSelection(model, ename)
result["active_edges"] = active()
log('layer')
Gui.runCommand("Sizing_BoundaryLayer")
field.ViewObject.DisplayMode = "Contours"
layers = list(field.Layers)
result["layers"] = [(l.Label, float(l.FirstSize), [list(s) for _, s in l.Edges]) for l in layers]
result["layer_edge"] = ename
result["field_after_layer"] = {"valid": field.isValid(), "vertices": field.BackgroundVertices}
result["overlay_after_layer"] = {k: vp.info[k] for k in ("dmin", "dmax")}
result["layer_children"] = [o.Name for o in vp.claimChildren()]
shot("cmd_layer.png")

# mesh, then the quality report
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
log('mesh')
Gui.runCommand("Sizing_Mesh")
meshes = [o for o in doc.Objects if getattr(getattr(o, "Proxy", None), "Type", "") == "Sizing::Mesh"]
result["n_meshes"] = len(meshes)
mesh = meshes[0]
result["mesh"] = {"Triangles": mesh.Triangles, "facets": mesh.Mesh.CountFacets,
                  "MinAngle": mesh.MinAngle, "vp": type(mesh.ViewObject.Proxy).__name__}
result["active_mesh"] = active()
field.ViewObject.Visibility = False
shot("cmd_mesh.png")
pts, tri = mesh.Mesh.Topology
result["mesh_points"] = [[p.x, p.y, p.z] for p in pts]
result["mesh_tris"] = [list(t) for t in tri]

log('quality')
Gui.runCommand("Sizing_Quality")
dlg = commands._open_dialogs[-1]
Gui.updateGui()
result["dialog"] = {"visible": dlg.isVisible(), "rows": dlg.table.rowCount(),
                    "table": [[dlg.table.item(r, c).text() for c in range(3)]
                              for r in range(dlg.table.rowCount())],
                    "has_pixmap": dlg.histograms.pixmap() is not None
                                  and not dlg.histograms.pixmap().isNull(),
                    "gamma_enabled": dlg.gamma_box.isEnabled()}
log('grab')
dlg.grab().save(os.path.join(OUTDIR, "cmd_quality_dialog.png"))
log('gamma')
dlg.gamma_box.setChecked(True)
result["mesh_mode"] = [mesh.ViewObject.ColorBy, mesh.ViewObject.DisplayMode]
shot("cmd_mesh_gamma.png")
dlg.gamma_box.setChecked(False)
result["mesh_mode_after"] = mesh.ViewObject.ColorBy
dlg.close()

log('cancel')
# a cancelled mesh (Esc pressed while it runs) adds nothing
n_before = len(doc.Objects)
mw = Gui.getMainWindow()
def press_esc():
    QtGui.QApplication.postEvent(mw, QtGui.QKeyEvent(QtCore.QEvent.KeyPress,
                                                     QtCore.Qt.Key_Escape,
                                                     QtCore.Qt.NoModifier))
QtCore.QTimer.singleShot(0, press_esc)
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
Gui.runCommand("Sizing_Mesh")
result["objects_after_cancel"] = [len(doc.Objects), n_before]
result["status_after_cancel"] = mw.statusBar().currentMessage()
result["undo_names"] = list(doc.UndoNames)
result["messages"] = messages
result["questions"] = questions
log("done")
'''


def _box_pixels(img0):
    return ~np.all(img0 > 245, axis=2)


def test_commands_in_the_gui(run_freecad, fc_user_home, repo_root, shared_models_dir):
    from sizingwb.gui.colors import VIRIDIS
    from sizingwb.gui.legend import bar_pixel_box
    model = _gui.sample_model(shared_models_dir)
    outdir = _gui.screenshot_dir(repo_root, "cmd_*.png")
    body = _gui.fill(BODY, MODEL=str(model), OUTDIR=str(outdir), NAMES=NAMES)
    run = run_freecad(body, home=fc_user_home, gui=True, timeout=300)
    run.assert_clean()   # no traceback at all, the cancel included
    r = run.result

    # workbench: every command on the toolbar, with a tooltip and an icon that resolves
    assert r["toolbar"] == list(NAMES) + ["Sizing_FemMesh", "Sizing_GmshMesh"]   # its own test: test_fem_command.py
    assert "&Sizing" in r["menus"]
    for n in NAMES:
        info = r["info"][n]
        assert info["menuText"] and info["toolTip"], info
        icon = info["pixmap"]
        assert os.path.isfile(icon) and os.path.basename(icon) == n + ".svg", icon
        assert ET.parse(icon).getroot().tag.endswith("svg")

    # IsActive follows the selection
    assert not any(r["active_nothing"].values())
    assert r["active_faces"] == {"Sizing_Field": True, "Sizing_BoundaryLayer": False,
                                 "Sizing_Mesh": False, "Sizing_Overlay": False,
                                 "Sizing_Quality": False}
    assert r["active_field"]["Sizing_Mesh"] and r["active_field"]["Sizing_Overlay"]
    assert not r["active_field"]["Sizing_Quality"]
    assert r["active_edges"]["Sizing_BoundaryLayer"]
    assert r["active_mesh"]["Sizing_Quality"] and not r["active_mesh"]["Sizing_Mesh"]

    # the field: one object over every selected face, its overlay in the scene graph
    assert r["n_selected"] == r["n_faces"] > 10
    assert r["n_fields"] == 1
    f = r["field"]
    assert f["valid"] and f["FaceCount"] == r["n_faces"]
    assert f["vp"] == "ViewProviderSizingField" and os.path.isfile(f["icon"])
    assert f["mode"] == "Contours"
    # worker processes forked from the GUI (a worker that dies would leave
    # the note of the serial fallback)
    w = r["workers"]
    if w["cores"] > 1:
        assert w["used"] > 1 and w["note"] is None, w
    assert not any(r["found_before"].values())
    assert all(r["found_field"].values()), r["found_field"]
    ov = r["overlay"]
    assert ov["faces_drawn"] == ov["faces"] == r["n_faces"]
    assert ov["dmin"] <= ov["dmax"] <= f["GlobalSize"] * (1 + 1e-9)

    cu = r["curvature"]
    assert cu["valid"] and cu["new_overlay"]
    assert cu["dmin"] < ov["dmin"] and cu["vertices"] > f["BackgroundVertices"]

    # overlay cycle: each mode shows exactly its overlay parts; then hidden; then back
    c = r["cycle"]
    assert c[0::2][:3] == ["Background mesh", "Sizing vertices", "All"]
    assert c[1] == ["Background mesh"] and c[3] == ["Sizing vertices"]
    assert c[5] == ["Contours", "Background mesh", "Sizing vertices"]
    assert c[6] is None and c[7] == "Contours"
    assert r["back_to"] == ["Background mesh", True]

    # boundary layer: on the chosen edge, a child of the field, smaller sizes drawn
    assert len(r["layers"]) == 1
    label, first, edges = r["layers"][0]
    assert edges == [[r["layer_edge"]]]
    assert first < f["GlobalSize"]
    assert r["field_after_layer"]["valid"]
    assert r["field_after_layer"]["vertices"] > f["BackgroundVertices"]
    assert r["overlay_after_layer"]["dmin"] < cu["dmin"]
    assert len(r["layer_children"]) == 1

    # mesh and quality dialog
    assert r["n_meshes"] == 1
    m = r["mesh"]
    assert m["Triangles"] == m["facets"] > 100 and m["vp"] == "ViewProviderSizingMesh"
    d = r["dialog"]
    assert d["visible"] and d["has_pixmap"] and d["gamma_enabled"]
    assert d["rows"] == 15
    # oracle: gamma = 16 A^2 / ((a + b + c) a b c), computed here from the mesh
    P = np.array(r["mesh_points"])
    T = np.array(r["mesh_tris"])
    a = np.linalg.norm(P[T[:, 1]] - P[T[:, 2]], axis=1)
    b = np.linalg.norm(P[T[:, 2]] - P[T[:, 0]], axis=1)
    cc = np.linalg.norm(P[T[:, 0]] - P[T[:, 1]], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]),
                                axis=1)
    gamma = 16 * area ** 2 / ((a + b + cc) * a * b * cc)
    rows = d["table"]
    idx = [int(row[0]) for row in rows]
    assert abs(float(rows[0][2]) - gamma.min()) < 1e-3
    # the stored MinAngle agrees with the smallest angle of the mesh's facets
    cos_a = np.einsum("ij,ij->i", P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]) / (b * cc)
    cos_b = np.einsum("ij,ij->i", P[T[:, 2]] - P[T[:, 1]], P[T[:, 0]] - P[T[:, 1]]) / (a * cc)
    cos_c = np.einsum("ij,ij->i", P[T[:, 0]] - P[T[:, 2]], P[T[:, 1]] - P[T[:, 2]]) / (a * b)
    angles = np.degrees(np.arccos(np.clip(np.stack([cos_a, cos_b, cos_c]), -1, 1)))
    assert abs(m["MinAngle"] - angles.min()) < 0.05, (m["MinAngle"], angles.min())
    assert np.allclose([float(row[2]) for row in rows], gamma[idx], atol=1e-3)
    assert all(float(x[2]) <= float(y[2]) for x, y in zip(rows, rows[1:]))
    # the check box colours by gamma, unchecked back to the target size
    assert r["mesh_mode"] == ["Gamma", "Colored"] and r["mesh_mode_after"] == "TargetSize"

    # cancel: Esc while meshing adds no object; no error box for it
    assert r["objects_after_cancel"][0] == r["objects_after_cancel"][1]
    assert r["messages"] == [] and r["questions"] == [], (r["messages"], r["questions"])
    assert r["status_after_cancel"].startswith("Mesh cancelled")

    _check_screenshots(outdir, VIRIDIS, bar_pixel_box)


def _check_screenshots(outdir, viridis, bar_pixel_box):
    img0 = _screenshot.read_png(outdir / "cmd_before.png")
    img = _screenshot.read_png(outdir / "cmd_field.png")
    h, w = img.shape[:2]
    assert (h, w) == (750, 1000)
    c0, c1, r0, r1 = bar_pixel_box(w, h)
    outside = np.ones((h, w), dtype=bool)
    outside[:, :c1 + 120] = False
    model_px = outside & _box_pixels(img0)
    close0, _ = _screenshot.colormap_match(img0, viridis)
    close, t = _screenshot.colormap_match(img, viridis)
    frac = close[model_px].mean()
    print("\ncolour-map pixels on the model: %.1f %% (before %.1f %%)"
          % (100 * frac, 100 * close0[model_px].mean()))
    assert close0[model_px].mean() < 0.02
    assert frac > 0.5
    # with curvature refinement the colours spread over the colour map
    cimg = _screenshot.read_png(outdir / "cmd_field_curvature.png")
    cclose, ct = _screenshot.colormap_match(cimg, viridis)
    assert cclose[model_px].mean() > 0.5
    spread = ct[model_px & cclose]
    assert np.percentile(spread, 95) - np.percentile(spread, 5) > 0.2
    # the legend: bar in colour-map colours, bottom (t = 0) to top (t = 1), labels
    bar = close[r0 + 3:r1 - 3, c0 + 3:c1 - 3]
    assert bar.mean() > 0.9
    tb = t[r0 + 3:r1 - 3, c0 + 3:c1 - 3]
    ok_rows = bar.mean(axis=1) > 0.5
    rows = np.array([np.median(tb[i][bar[i]]) for i in np.flatnonzero(ok_rows)])
    assert rows[0] > 0.9 and rows[-1] < 0.1
    dark = _screenshot.dark_mask(img) & ~_screenshot.dark_mask(img0)
    assert dark[r0:r1, c1 + 4:c1 + 110].sum() > 60        # tick labels
    assert dark[max(0, r0 - 50):r0, c0:c0 + 140].sum() > 20  # "Size [mm]"

    # background-mesh mode: fewer colour-map pixels, dark blue mesh lines
    bg = _screenshot.read_png(outdir / "cmd_overlay_background_mesh.png")
    bclose, _ = _screenshot.colormap_match(bg, viridis)
    assert bclose[model_px].mean() < 0.5 * frac
    blue = (bg[..., 2].astype(int) - bg[..., 0] > 40) & (bg[..., 0] < 110)
    assert blue[model_px].mean() > 0.01
    # no legend without contours: the bar's pixels are background
    assert not _screenshot.colormap_match(bg, viridis)[0][r0 + 3:r1 - 3, c0 + 3:c1 - 3].any()
    # sizing-vertex mode: points in the source colours (boundary blue)
    sv = _screenshot.read_png(outdir / "cmd_overlay_sizing_vertices.png")
    boundary = np.all(np.abs(sv.astype(int) - [26, 89, 242]) < 40, axis=2)
    assert boundary[model_px].sum() > 50

    # mesh coloured by gamma: red-to-green colours on the model, none before
    gm = _screenshot.read_png(outdir / "cmd_mesh_gamma.png").astype(int)
    warm = (gm[..., 2] < 90) & (np.maximum(gm[..., 0], gm[..., 1]) > 140)
    i0 = img0.astype(int)
    warm0 = (i0[..., 2] < 90) & (np.maximum(i0[..., 0], i0[..., 1]) > 140)
    print("gamma colours on the model: %.1f %%" % (100 * warm[model_px].mean()))
    assert warm0[model_px].mean() < 0.02 and warm[model_px].mean() > 0.3
    assert os.path.getsize(outdir / "cmd_quality_dialog.png") > 5000
