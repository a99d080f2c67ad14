"""The overlay and the mesh as a user sees them on real parts, in the real
FreeCAD GUI under Xvfb: ``CrankArm.brep`` (planes, cylinders, cones and
BSpline faces) and ``as1-oc-214.stp`` (160 faces), read with
``Part.Shape().read`` / ``Part.read``, isometric view, 1000 x 750.

A user's session through the commands: *Sizing field* on the whole part,
*Add boundary layer* on the two circular edges of a bore, *Toggle
overlays*, *Mesh*.  Checked:

* the part's own unsaturated grey shading shows on under 0.2 % of the part's
  pixels with the field overlay shown, with and without the boundary layer
  (the covered parts' faces are hidden while the overlay shows, and come
  back when it is hidden);
* no iso-line is drawn at a level within 2 % of its face's smallest or
  largest size, the range measured here by sampling the sizing function
  over the face (interior and boundary), independently of the overlay;
* the mesh is coloured by target size right after *Mesh*: at least 4 of 8
  colour-map bins each cover 0.1 % of the part's pixels, with the legend's bar
  and title on screen;
* the mesh's ``ColorBy`` survives a save and a reopen.

Screenshots (gitignored) in ``out/screenshots/real_<model>_*.png``; the
README's pictures come from the same commands in
``scripts/gui_docs_images.py``.
"""

import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _gui  # noqa: E402  (helpers beside this file)
import _screenshot  # noqa: E402

pytestmark = _gui.GUI_MARKS

W, H = 1000, 750

BODY = _gui.RECORD_BOXES + r'''
import os, time
import numpy as np
import FreeCAD
import Part
from pivy import coin

MODEL, OUTDIR, TAG, W, H, LAYER, MESH = @MODEL@, @OUTDIR@, @TAG@, @W@, @H@, @LAYER@, @MESH@
T0 = time.time()
def log(step):
    os.write(1, ("step %.1f s: %s\n" % (time.time() - T0, step)).encode())

doc = FreeCAD.newDocument("RealPart")
part = doc.addObject("Part::Feature", "Part")
if MODEL.lower().endswith((".brep", ".brp")):
    shape = Part.Shape()
    shape.read(MODEL)
else:
    shape = Part.read(MODEL)
part.Shape = shape
doc.recompute()
view = Gui.ActiveDocument.ActiveView
view.viewIsometric()
Gui.SendMsgToActiveView("ViewFit")
def shot(name):
    Gui.Selection.clearSelection()   # FreeCAD paints selected objects green
    Gui.updateGui()
    view.saveImage(os.path.join(OUTDIR, "real_%s_%s.png" % (TAG, name)), W, H, "White")
shot("before")
result["part_mode"] = part.ViewObject.DisplayMode

def texts():
    """The SoText2 strings under the mesh's view (its legend)."""
    sa = coin.SoSearchAction()
    sa.setType(coin.SoText2.getClassTypeId())
    sa.setInterest(coin.SoSearchAction.ALL)
    sa.setSearchingAll(True)
    sa.apply(mesh.ViewObject.RootNode)
    return [coin.cast(sa.getPaths()[i].getTail(), "SoText2").string.getValues()[0]
            for i in range(sa.getPaths().getLength())]

def mesh_now():
    """Mesh the field through the command; the mesh is coloured by target
    size (shot), then hidden again and the field shown for what follows."""
    global mesh
    log("mesh")
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(field)
    Gui.runCommand("Sizing_Mesh")
    mesh = [o for o in doc.Objects if o.Name.startswith("SizingMesh")][0]
    result["mesh"] = {"triangles": mesh.Triangles, "color_by": mesh.ViewObject.ColorBy,
                      "mode": mesh.ViewObject.DisplayMode,
                      "field_visible": field.ViewObject.Visibility,
                      "part_mode": part.ViewObject.DisplayMode}
    result["mesh_texts"] = texts()
    shot("mesh")
    # the quality dialog (its grab is the README's picture)
    from sizingwb.gui import commands
    Gui.Selection.clearSelection()
    Gui.Selection.addSelection(mesh)
    Gui.runCommand("Sizing_Quality")
    dlg = commands._open_dialogs[-1]
    Gui.updateGui()
    dlg.grab().save(os.path.join(OUTDIR, "real_%s_quality.png" % TAG))
    dlg.close()

    mesh.ViewObject.Visibility = False
    part.ViewObject.Visibility = True
    field.ViewObject.Visibility = True

log("field")
Gui.Selection.addSelection(part)
Gui.runCommand("Sizing_Field")
field = [o for o in doc.Objects if o.Name.startswith("SizingField")][0]
vp = field.ViewObject.Proxy

def levels_report():
    """Per drawn face: the levels of its iso-lines and its size range
    sampled from the sizing function itself."""
    by_name = {getattr(fs, "name", "Face%d" % (i + 1)): fs for i, fs in enumerate(vp._drawn)}
    out = []
    for entry in vp.info["face_levels"]:
        fs = by_name[entry["name"]]
        dom = fs.domain
        uv = np.vstack([dom.sample_interior(600, rng=1)] + [lp.uv for lp in dom.loops])
        d = np.asarray(fs.sizes_at(uv), dtype=float)
        drawn = sorted(set(vp.info["levels"][k] for k in entry.get("lines", [])))
        out.append({"name": entry["name"], "min": float(d.min()), "max": float(d.max()),
                    "drawn": drawn})
    return out

result["field"] = {"global": float(field.GlobalSize), "faces": field.FaceCount,
                   "levels": vp.info["levels"], "part_mode": part.ViewObject.DisplayMode}
result["levels_field"] = levels_report()
shot("field")
if MESH == "field":
    mesh_now()

log("layer")
def curved(e):
    """An edge clearly longer than its chord (an arc or a circle)."""
    a, b = e.Vertexes[0].Point, e.Vertexes[-1].Point
    return e.Length > 1.05 * (a - b).Length

def is_bore(f):
    """A curved face with two curved edges whose outward normal points
    towards its centre of mass: the wall (or half wall) of a hole."""
    if type(f.Surface).__name__ == "Plane" or sum(curved(e) for e in f.Edges) < 2:
        return False
    u0, u1, v0, v1 = f.ParameterRange
    u, v = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    return f.normalAt(u, v).dot(f.CenterOfMass - f.valueAt(u, v)) > 0
if LAYER == "bore":    # the largest bore
    face = max((f for f in part.Shape.Faces if is_bore(f)), key=lambda f: f.Area)
else:                  # the curved face nearest the viewer (a bolt head, a boss)
    toward = -view.getViewDirection()
    face = max((f for f in part.Shape.Faces if type(f.Surface).__name__ != "Plane"
                and sum(curved(e) for e in f.Edges) >= 2),
               key=lambda f: f.CenterOfMass.dot(toward))
circles = [e for e in face.Edges if curved(e)][:2]
names = ["Edge%d" % (1 + [k for k, e in enumerate(part.Shape.Edges) if e.isSame(c)][0])
         for c in circles]
Gui.Selection.clearSelection()
Gui.Selection.addSelection(field)
for n in names:
    Gui.Selection.addSelection(part, n)
Gui.runCommand("Sizing_BoundaryLayer")
result["layer"] = {"edges": names, "face": face.Area, "n_layers": len(field.Layers), "dmin": vp.info["dmin"],
                   "dmax": vp.info["dmax"]}
result["levels_layer"] = levels_report()
shot("layer")

# the other overlay modes keep the part's faces hidden; hiding the overlay
# gives them back
modes = {}
for mode in ("Background mesh", "Sizing vertices", "All"):
    field.ViewObject.DisplayMode = mode
    shot(mode.replace(" ", "_").lower())
    modes[mode] = part.ViewObject.DisplayMode
field.ViewObject.DisplayMode = "Contours"
field.ViewObject.Visibility = False
modes["hidden"] = part.ViewObject.DisplayMode
field.ViewObject.Visibility = True
modes["shown again"] = part.ViewObject.DisplayMode
result["modes"] = modes
if MESH == "layer":
    mesh_now()

log("save and reopen")
mesh.ViewObject.Visibility = True
mesh.ViewObject.ColorBy = "SizeRatio"
path = os.path.join(OUTDIR, "real_%s.FCStd" % TAG)
doc.saveAs(path)
mname = mesh.Name
FreeCAD.closeDocument(doc.Name)
doc = FreeCAD.openDocument(path)
Gui.updateGui()
mesh = doc.getObject(mname)
result["reopened"] = {"color_by": mesh.ViewObject.ColorBy, "mode": mesh.ViewObject.DisplayMode}
view = Gui.ActiveDocument.ActiveView
view.viewIsometric()
Gui.SendMsgToActiveView("ViewFit")
result["mesh_texts_reopened"] = texts()
shot("reopened")
os.remove(path)
result["boxes"] = boxes
log("done")
'''

#: tag: (file, where the boundary layer goes: the largest bore's two curved
#: edges, or those of the curved face nearest the viewer -- as1's bores sit
#: behind its pins --, and when the mesh is made: after the layer, or on the
#: field alone -- as1's layer is on a small pin, and sizes 0.5 .. 10 leave
#: the visible faces in the top colours)
MODELS = {"crankarm": ("CrankArm.brep", "bore", "layer"),
          "as1": ("as1-oc-214.stp", "front", "field")}


def grey_share(before, after, exclude_cols):
    """Share of the part's pixels (non-white in `before`, right of the
    legend) that show an unsaturated grey (channel spread < 24, mean in
    (40, 235): the part's shading, not black edges nor white) in `after`."""
    part = ~np.all(before > 245, axis=2)
    part[:, :exclude_cols] = False
    a = after.astype(int)
    chroma = a.max(axis=2) - a.min(axis=2)
    mean = a.mean(axis=2)
    grey = (chroma < 24) & (mean > 40) & (mean < 235)
    return float(grey[part].mean()), part


def check_levels(faces, margin=0.02):
    """No drawn iso-level within `margin` of its face's sampled min or max."""
    bad = []
    for f in faces:
        for lv in f["drawn"]:
            if not (f["min"] * (1 + margin) < lv < f["max"] / (1 + margin)):
                bad.append((f["name"], lv, f["min"], f["max"]))
    return bad


@pytest.mark.parametrize("tag", sorted(MODELS))
def test_overlay_and_mesh_on_a_real_part(tag, run_freecad, fc_user_home, repo_root,
                                         shared_models_dir):
    from sizingwb.gui.colors import VIRIDIS
    from sizingwb.gui.legend import bar_pixel_box
    name, layer, when = MODELS[tag]
    model = shared_models_dir / name
    if not model.exists():
        pytest.skip("%s is absent" % model)
    outdir = _gui.screenshot_dir(repo_root, "real_%s_*.png" % tag)
    body = _gui.fill(BODY, MODEL=str(model), OUTDIR=str(outdir), TAG=tag, W=W, H=H,
                     LAYER=layer, MESH=when)
    run = run_freecad(body, home=fc_user_home, gui=True, timeout=400)
    run.assert_clean()
    r = run.result
    assert r["boxes"] == []
    c0, c1, r0, r1 = bar_pixel_box(W, H)

    # 1. no grey of the part's own faces through the overlay
    before = _screenshot.read_png(outdir / ("real_%s_before.png" % tag))
    g0, part = grey_share(before, before, c1 + 120)
    assert g0 > 0.5                       # the part alone: grey
    for name in ("field", "layer"):
        img = _screenshot.read_png(outdir / ("real_%s_%s.png" % (tag, name)))
        g, _ = grey_share(before, img, c1 + 120)
        close, _ = _screenshot.colormap_match(img, VIRIDIS)
        print("\n%s %s: grey %.3f %% of %d part pixels, colour map %.1f %%"
              % (tag, name, 100 * g, part.sum(), 100 * close[part].mean()))
        assert close[part].mean() > 0.5   # the overlay is there
        assert g < 0.002, (name, g)
    # the part's faces are hidden in every overlay mode, back when it hides
    mode0 = r["part_mode"]
    assert r["field"]["part_mode"] == "Wireframe"
    assert all(r["modes"][m] == "Wireframe" for m in ("Background mesh", "Sizing vertices",
                                                      "All", "shown again")), r["modes"]
    assert r["modes"]["hidden"] == mode0

    # 2. iso-levels strictly inside each face's range
    assert r["layer"]["n_layers"] == 1 and r["layer"]["dmax"] / r["layer"]["dmin"] > 10
    for key in ("levels_field", "levels_layer"):
        faces = r[key]
        assert sum(len(f["drawn"]) for f in faces) > 0, key   # iso-lines are drawn
        bad = check_levels(faces)
        assert not bad, (key, bad[:5])

    # 3. the mesh coloured by target size, with its legend
    m = r["mesh"]
    assert m["triangles"] > 500 and m["color_by"] == "TargetSize" and m["mode"] == "Colored"
    assert not m["field_visible"]
    assert "Target size [mm]" in r["mesh_texts"]
    img = _screenshot.read_png(outdir / ("real_%s_mesh.png" % tag))
    close, t = _screenshot.colormap_match(img, VIRIDIS, tol=0.08)
    on = part & close
    counts = np.histogram(t[on], bins=8, range=(0.0, 1.0))[0]
    share = counts / max(part.sum(), 1)
    print("%s mesh: colour-map pixels %.1f %%, bins %s" % (tag, 100 * on.sum() / part.sum(),
                                                          np.round(100 * share, 1)))
    assert np.sum(share >= 0.001) >= 4, share    # patches of >= 0.1 % (~90 px)
    bar = close[r0 + 3:r1 - 3, c0 + 3:c1 - 3]
    assert bar.mean() > 0.9                                   # the legend's bar
    dark = _screenshot.dark_mask(img) & ~_screenshot.dark_mask(before)
    assert dark[max(0, r0 - 50):r0, c0:c0 + 160].sum() > 20   # its title

    # 4. ColorBy saved with the document
    assert r["reopened"] == {"color_by": "SizeRatio", "mode": "Colored"}
    assert "Length / target" in r["mesh_texts_reopened"]
