"""View providers of the sizing document objects (Coin3D through pivy).

* :class:`ViewProviderSizingField` draws the field's sizing function on the
  real 3D faces with :func:`sizingwb.gui.overlay.build_overlay` (a
  per-vertex coloured surface on a log scale with iso-lines) and a
  screen-space legend with values and units.  Display modes
  (:data:`FIELD_DISPLAY_MODES`) pick the overlay's parts: contours, the
  background mesh, the sizing vertices coloured by source, or all.  The
  overlay is rebuilt when a recompute gives the object a new
  ``Proxy.field``; double-clicking opens the task panel.
* :class:`ViewProviderBoundaryLayer` draws the layer's edges.
* :class:`ViewProviderSizingMesh` adds a "Colored" display mode to FreeCAD's
  mesh display, chosen by the view property ``ColorBy``: the target size
  (per node, log scale, as the field), gamma = 2 r_in / R_circ, the minimum
  angle or edge length / target (per triangle), with a legend.

Proxies keep no state worth saving: ``dumps``/``loads`` (and
``__getstate__``/``__setstate__``) return None.  :func:`attach` gives a
document object made by a macro its view provider.
"""

import numpy as np
import FreeCAD
from pivy import coin

from ..app.persistence import StateHooks
from . import overlay
from .icons import icon
from .legend import build_legend
from .selection_check import FIELD_TYPE, LAYER_TYPE, MESH_TYPE, sizing_type

__all__ = ["FIELD_DISPLAY_MODES", "COLOR_BY", "COLOR_MODE", "MESH_COLOR_NAME",
           "MESH_LEGEND_NAME", "mesh_coloring", "facet_min_angle", "facet_size_ratio",
           "GAMMA_MODE", "GAMMA_NAME", "ViewProviderSizingField",
           "attach_field", "attach_layer", "attach_mesh",
           "ViewProviderBoundaryLayer", "ViewProviderSizingMesh", "attach", "icon",
           "gamma_colors", "facet_gamma"]

#: Field display modes and the overlay parts each shows.
FIELD_DISPLAY_MODES = {
    "Contours": ("Contours",),
    "Background mesh": ("Background mesh",),
    "Sizing vertices": ("Sizing vertices",),
    "All": overlay.MODES,
}
#: Kept for macros: colouring by gamma is now ``ColorBy = "Gamma"``.
GAMMA_MODE = "Gamma"
GAMMA_NAME = "SizingQuality_Gamma"
LAYER_EDGES_NAME = "SizingLayer_Edges"
LEGEND_SWITCH_NAME = "SizingField_Legend"
#: While a field's overlay shows, the parts whose faces it covers are put in
#: this display mode (their edges stay, their faces go), so nothing of the
#: part's own shading can show through the overlay at any zoom.
HIDE_MODE = "Wireframe"
#: Hidden view property of a field: "ObjectName=PreviousDisplayMode" of each
#: part it switched to HIDE_MODE (saved with the document, so a reopened file
#: still restores them).
HIDDEN_PROPERTY = "HiddenFaces"
# Outputs that execute() sets after a (re)build: a change means a new field.
_RESULT_PROPS = ("BuildTime", "FaceCount", "BackgroundVertices", "FailedFaces")


class _Stateless(StateHooks):
    """Nothing to save: ``dumps`` / ``loads`` (and so FreeCAD 0.20's
    ``__getstate__`` / ``__setstate__``) return None."""

    def dumps(self):
        return None

    def loads(self, state):
        return None


class _ViewProvider(_Stateless):
    """What every sizing view provider does alike: install itself as the
    ViewObject's proxy, keep ``ViewObject`` and ``Object`` on attach, show
    the icon named ``ICON`` and ignore view property changes unless a
    subclass says otherwise."""

    ICON = None

    def __init__(self, vobj):
        vobj.Proxy = self

    def attach(self, vobj):
        self.ViewObject = vobj
        self.Object = vobj.Object

    def getIcon(self):
        return icon(self.ICON)

    def onChanged(self, vobj, prop):
        pass


def _display_group(vobj, name, mode):
    """A new separator named `name`, added to `vobj` as display `mode`."""
    group = coin.SoSeparator()
    group.setName(name)
    vobj.addDisplayMode(group, mode)
    return group


def _replace_children(group, nodes):
    group.removeAllChildren()
    for n in nodes:
        group.addChild(n)


# ----------------------------------------------------------------------------
# sizing field
# ----------------------------------------------------------------------------

class ViewProviderSizingField(_ViewProvider):
    """Contour overlay, background mesh and sizing vertices of a field."""

    ICON = "Sizing_Field"

    def attach(self, vobj):
        super().attach(vobj)
        if HIDDEN_PROPERTY not in vobj.PropertiesList:
            vobj.addProperty("App::PropertyStringList", HIDDEN_PROPERTY, "Overlay",
                             "Parts whose faces the overlay hides while it shows, with "
                             "their display mode to restore")
            vobj.setEditorMode(HIDDEN_PROPERTY, 2)
        self.groups = {mode: _display_group(vobj, "SizingField_" + mode.replace(" ", ""), mode)
                       for mode in FIELD_DISPLAY_MODES}
        self.root = None
        self.info = None
        self._drawn = None
        self._lazy_pending = False
        self._refresh_lazily()

    # -- FreeCAD hooks ------------------------------------------------------
    def getDisplayModes(self, vobj):
        return list(FIELD_DISPLAY_MODES)

    def getDefaultDisplayMode(self):
        return "Contours"

    def setDisplayMode(self, mode):
        self._apply_mode(mode)
        return mode

    def onChanged(self, vobj, prop):
        if prop == "DisplayMode":
            self._apply_mode(vobj.DisplayMode)
        elif prop == "Visibility":
            self.sync_hidden_faces()

    def onDelete(self, vobj, subelements):
        self.restore_faces()
        return True

    def updateData(self, fp, prop):
        if prop in _RESULT_PROPS:
            self.refresh()
        elif prop == "Faces" and self._drawn is not None:
            self.sync_hidden_faces()

    def claimChildren(self):
        obj = getattr(self, "Object", None)
        kids = list(getattr(obj, "Layers", []) or [])
        kids += [o for o in getattr(obj, "Group", []) or [] if all(o is not k for k in kids)]
        return kids

    def doubleClicked(self, vobj):
        vobj.Document.setEdit(vobj.Object.Name, 0)
        return True

    def setEdit(self, vobj, mode=0):
        if mode != 0:
            return None  # FreeCAD's own transform etc.
        import FreeCADGui
        from .taskpanel import SizingFieldTaskPanel
        self.panel = SizingFieldTaskPanel(vobj.Object)
        FreeCADGui.Control.showDialog(self.panel)
        return True

    def unsetEdit(self, vobj, mode=0):
        if mode != 0:
            return None
        import FreeCADGui
        FreeCADGui.Control.closeDialog()
        self.panel = None
        return True

    # -- the overlay -------------------------------------------------------
    def _field(self, build=False):
        proxy = getattr(getattr(self, "Object", None), "Proxy", None)
        field = getattr(proxy, "field", None)
        if field is None and build and hasattr(proxy, "get_field"):
            field = proxy.get_field(self.Object)
        if field is None or not getattr(field, "faces", None):
            return None
        return field

    def _apply_mode(self, mode):
        if self.root is not None and mode in FIELD_DISPLAY_MODES:
            overlay.set_modes(self.root, FIELD_DISPLAY_MODES[mode])
            # the colour legend belongs to the contours
            self.legend_switch.whichChild = (coin.SO_SWITCH_ALL if "Contours"
                                             in FIELD_DISPLAY_MODES[mode] else coin.SO_SWITCH_NONE)

    def refresh(self, force=False):
        """Rebuild the overlay if the object holds a field not drawn yet
        (always with `force`); returns the overlay's info dict or None."""
        field = self._field()
        if field is None:
            if self._drawn is not None:
                self.clear()
            return None
        if field is self._drawn and not force:
            return self.info
        try:
            mode = self.ViewObject.DisplayMode
            root, info = overlay.build_overlay(field, modes=FIELD_DISPLAY_MODES.get(
                mode, ("Contours",)), plain_faces=self._plain_faces())
            legend = coin.SoSwitch()
            legend.setName(LEGEND_SWITCH_NAME)
            legend.addChild(build_legend(info["scale"], info["levels"], title="Size",
                                         units="mm"))
        except Exception as exc:  # a broken overlay must not break the document
            FreeCAD.Console.PrintError("sizingwb: overlay of %s failed: %s\n"
                                       % (self.Object.Label, exc))
            self.clear()
            return None
        for name, why in info["skipped"]:
            FreeCAD.Console.PrintWarning("sizingwb: %s not drawn: %s\n" % (name, why))
        for g in self.groups.values():
            # one overlay shared by every display mode group (Coin nodes may
            # have several parents); the switches inside pick the parts
            _replace_children(g, [root, legend])
        self.root, self.info, self._drawn = root, info, field
        self.legend_switch = legend
        self._apply_mode(mode)
        self.sync_hidden_faces()
        return info

    def clear(self):
        for g in self.groups.values():
            g.removeAllChildren()
        self.root = self.info = self._drawn = None
        self.restore_faces()

    # -- the parts' own faces ---------------------------------------------
    def _covered(self):
        """{object: set of covered face indices (0-based), or None for all}
        of the field's links whose view can hide its faces."""
        from ..app.links import links_of
        out = {}
        for obj, subs in links_of(getattr(self.Object, "Faces", []) or []):
            v = getattr(obj, "ViewObject", None)
            try:
                if v is None or HIDE_MODE not in v.listDisplayModes():
                    continue
            except Exception:
                continue
            if not subs:
                out[obj] = None
            elif out.get(obj, set()) is not None:
                out.setdefault(obj, set()).update(int(n[4:]) - 1 for n in subs
                                                  if n.startswith("Face"))
        return out

    def _plain_faces(self):
        """(face, rgb) of the faces of hidden parts that the field does not
        cover (the overlay draws them shaded instead)."""
        out = []
        for obj, covered in self._covered().items():
            if covered is None:
                continue
            rgb = tuple(getattr(obj.ViewObject, "ShapeColor", overlay.FACE_COLOR))[:3]
            out += [(f, rgb) for i, f in enumerate(obj.Shape.Faces) if i not in covered]
        return out

    def _records(self):
        vobj = self.ViewObject
        rec = {}
        for item in (getattr(vobj, HIDDEN_PROPERTY, None) or []):
            name, _, mode = item.partition("=")
            rec[name] = mode
        return rec

    def _set_records(self, rec):
        value = ["%s=%s" % kv for kv in sorted(rec.items())]
        if list(getattr(self.ViewObject, HIDDEN_PROPERTY, []) or []) != value:
            setattr(self.ViewObject, HIDDEN_PROPERTY, value)

    def sync_hidden_faces(self):
        """While the overlay shows: the covered parts in :data:`HIDE_MODE`
        (their previous display mode recorded); otherwise: restored."""
        vobj = getattr(self, "ViewObject", None)
        if vobj is None or HIDDEN_PROPERTY not in vobj.PropertiesList:
            return
        if not (vobj.Visibility and self.root is not None):
            self.restore_faces()
            return
        rec = self._records()
        try:
            for obj in self._covered():
                v = obj.ViewObject
                if v.DisplayMode != HIDE_MODE:
                    rec[obj.Name] = v.DisplayMode
                    v.DisplayMode = HIDE_MODE
                else:
                    rec.setdefault(obj.Name, _hiding_field_mode(obj, self.Object) or "Flat Lines")
        except Exception as exc:  # the overlay still shows, over the faces
            FreeCAD.Console.PrintWarning("sizingwb: part faces not hidden: %s\n" % exc)
        self._set_records(rec)

    def restore_faces(self):
        """Give the parts this field hid their display mode back (unless
        another shown field still covers them: it takes the record over)."""
        vobj = getattr(self, "ViewObject", None)
        if vobj is None or HIDDEN_PROPERTY not in vobj.PropertiesList:
            return
        rec = self._records()
        if not rec:
            return
        doc = self.Object.Document
        for name, mode in rec.items():
            obj = doc.getObject(name) if doc is not None else None
            v = getattr(obj, "ViewObject", None)
            if v is None or v.DisplayMode != HIDE_MODE:
                continue
            other = _other_hiding_field(obj, self.Object)
            if other is not None:
                orec = other.Proxy._records()
                orec.setdefault(name, mode)
                other.Proxy._set_records(orec)
                continue
            try:
                v.DisplayMode = mode or "Flat Lines"
            except Exception:
                pass
        self._set_records({})

    def _refresh_lazily(self):
        """After a document is opened the field is not built yet: build it
        (``Proxy.get_field``) once the event loop is idle, then draw."""
        if self._lazy_pending or not FreeCAD.GuiUp:
            return
        try:
            from PySide import QtCore
        except ImportError:
            return
        self._lazy_pending = True

        def later():
            self._lazy_pending = False
            try:
                obj = self.Object
                if obj.Document is None or self._field() is not None:
                    self.refresh()
                    return
                if "Invalid" in obj.State or "Touched" in obj.State:
                    return  # the next recompute draws it
                if self._field(build=True) is not None:
                    self.refresh()
            except Exception as exc:
                FreeCAD.Console.PrintWarning("sizingwb: overlay not drawn: %s\n" % exc)

        QtCore.QTimer.singleShot(0, later)


def _shown_fields(obj, but):
    doc = obj.Document
    for o in (doc.Objects if doc is not None else []):
        if o is but or sizing_type(o) != FIELD_TYPE:
            continue
        vp = getattr(getattr(o, "ViewObject", None), "Proxy", None)
        if isinstance(vp, ViewProviderSizingField) and o.ViewObject.Visibility \
                and vp.root is not None and obj in vp._covered():
            yield o


def _other_hiding_field(obj, but):
    """Another shown field whose overlay covers `obj`, or None."""
    return next(_shown_fields(obj, but), None)


def _hiding_field_mode(obj, but):
    """The display mode another field recorded for `obj`, or None."""
    for o in _shown_fields(obj, but):
        mode = o.ViewObject.Proxy._records().get(obj.Name)
        if mode:
            return mode
    return None


# ----------------------------------------------------------------------------
# boundary layer
# ----------------------------------------------------------------------------

class ViewProviderBoundaryLayer(_ViewProvider):
    """Draws the layer's edges as thick red lines."""

    ICON = "Sizing_BoundaryLayer"

    def attach(self, vobj):
        super().attach(vobj)
        self.group = _display_group(vobj, LAYER_EDGES_NAME, "Edges")
        self._draw()

    def getDisplayModes(self, vobj):
        return ["Edges"]

    def getDefaultDisplayMode(self):
        return "Edges"

    def setDisplayMode(self, mode):
        return mode

    def updateData(self, fp, prop):
        if prop == "Edges":
            self._draw()

    def _draw(self):
        self.group.removeAllChildren()
        polylines = []
        for obj, subs in getattr(self.Object, "Edges", []) or []:
            subs = [subs] if isinstance(subs, str) else list(subs)
            edges = getattr(getattr(obj, "Shape", None), "Edges", [])
            for sub in subs:
                try:
                    e = edges[int(sub[4:]) - 1]
                    pts = e.discretize(Deflection=max(e.Length * 1e-3, 1e-6))
                except Exception:
                    continue
                polylines.append(np.array([(p.x, p.y, p.z) for p in pts]))
        if polylines:
            self.group.addChild(overlay.lines_node(polylines, (0.85, 0.1, 0.1), 4.0))


# ----------------------------------------------------------------------------
# sizing mesh
# ----------------------------------------------------------------------------

def facet_gamma(mesh):
    """(points (n, 3), triangles (m, 3), gamma (m,)) of a FreeCAD Mesh.Mesh:
    gamma = 2 r_in / R_circ per facet (1 for an equilateral triangle)."""
    from ..core.quality import radius_ratio
    pts, tri = mesh.Topology
    pts = np.array([(p.x, p.y, p.z) for p in pts], dtype=float).reshape(-1, 3)
    tri = np.array(tri, dtype=np.int64).reshape(-1, 3)
    g = radius_ratio(pts, tri) if len(tri) else np.zeros(0)
    return pts, tri, np.nan_to_num(np.asarray(g, dtype=float), nan=0.0)


def gamma_colors(gamma):
    """RGB (m, 3) of gamma values in [0, 1]: red (0) through yellow (0.5)
    to green (1); the scale the quality dialog's legend states."""
    g = np.clip(np.asarray(gamma, dtype=float), 0.0, 1.0)
    r = np.clip(2.0 * (1.0 - g), 0.0, 1.0)
    gr = np.clip(2.0 * g, 0.0, 1.0) * 0.8
    return np.column_stack([r, gr, np.full_like(g, 0.1)])


def facet_min_angle(pts, tri):
    """Smallest angle (degrees) of each triangle (m,)."""
    from ..core.quality import min_max_angles
    if not len(tri):
        return np.zeros(0)
    return np.nan_to_num(np.asarray(min_max_angles(pts, tri)[0], dtype=float), nan=0.0)


def facet_size_ratio(pts, tri, node_sizes):
    """Size conformance of each triangle (m,): of its three edges, the ratio
    edge length / target farthest from 1 (in log), the target at an edge
    being the geometric mean of the target sizes at its two ends (world)."""
    h = np.asarray(node_sizes, dtype=float)
    ratios = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        length = np.linalg.norm(pts[tri[:, a]] - pts[tri[:, b]], axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratios.append(length / np.sqrt(h[tri[:, a]] * h[tri[:, b]]))
    r = np.column_stack(ratios) if ratios else np.zeros((0, 3))
    with np.errstate(invalid="ignore", divide="ignore"):
        worst = np.argmax(np.abs(np.log(np.where(r > 0, r, np.nan))), axis=1) \
            if len(r) else np.zeros(0, dtype=int)
    return r[np.arange(len(r)), worst] if len(r) else np.zeros(0)


#: ColorBy values of a SizingMesh (view property) and what each shows:
#: (title, units, per-node values?).
COLOR_BY = ("None", "TargetSize", "Gamma", "MinAngle", "SizeRatio")
COLOR_MODE = "Colored"
MESH_COLOR_NAME = "SizingMesh_Colored"
MESH_LEGEND_NAME = "SizingMesh_Legend"


def mesh_coloring(obj, color_by):
    """What the mesh of SizingMesh `obj` looks like coloured by `color_by`
    (one of :data:`COLOR_BY` but "None"): dict with "points" (n, 3),
    "triangles" (m, 3), "values" (n,) per node for TargetSize else (m,)
    per triangle, "per_node", "scale", "table", "levels", "title", "units".
    Target sizes come from the object's ``NodeSizes`` (saved with it);
    raises ValueError when it does not match the mesh (remesh)."""
    from .colors import (GAMMA_TABLE, RATIO_TABLE, LinearScale, LogScale, nice_levels)
    pts, tri, gamma = facet_gamma(obj.Mesh)
    out = {"points": pts, "triangles": tri, "per_node": False, "table": None, "units": ""}

    def node_sizes():
        h = np.asarray(getattr(obj, "NodeSizes", []) or [], dtype=float)
        if len(h) != len(pts) or not np.all(np.isfinite(h) & (h > 0)):
            raise ValueError("%s has no target sizes for its %d nodes (mesh it again)"
                             % (obj.Label, len(pts)))
        return h

    if color_by == "TargetSize":
        h = node_sizes()
        scale = LogScale.of(h)
        out.update(values=h, per_node=True, scale=scale, title="Target size", units="mm",
                   levels=nice_levels(scale.dmin, scale.dmax, 7))
    elif color_by == "Gamma":
        out.update(values=gamma, scale=LinearScale(0.0, 1.0), table=GAMMA_TABLE,
                   title="Gamma", levels=[0.0, 0.25, 0.5, 0.75, 1.0])
    elif color_by == "MinAngle":
        out.update(values=facet_min_angle(pts, tri), scale=LinearScale(0.0, 60.0),
                   title="Min. angle", units="deg", levels=[0, 10, 20, 30, 40, 50, 60])
    elif color_by == "SizeRatio":
        out.update(values=facet_size_ratio(pts, tri, node_sizes()),
                   scale=LogScale(0.5, 2.0), table=RATIO_TABLE,
                   title="Length / target", levels=[0.5, 0.7, 1.0, 1.4, 2.0])
    else:
        raise ValueError("unknown ColorBy %r (one of %s)" % (color_by, ", ".join(COLOR_BY)))
    return out


class ViewProviderSizingMesh(_ViewProvider):
    """FreeCAD's mesh display plus a "Colored" display mode: the mesh
    coloured by the view property ``ColorBy`` (TargetSize per node on the
    field's log scale, or per triangle Gamma, MinAngle, SizeRatio), element
    edges on top and a legend.  ``ColorBy`` = None shows FreeCAD's own
    display modes; a new mesh starts with TargetSize.  The choice is a view
    property, saved with the document."""

    ICON = "Sizing_Mesh"

    def __init__(self, vobj, color_by="TargetSize"):
        super().__init__(vobj)
        if color_by and getattr(vobj, "ColorBy", None) != color_by:
            vobj.ColorBy = color_by

    def attach(self, vobj):
        super().attach(vobj)
        if "ColorBy" not in vobj.PropertiesList:
            vobj.addProperty("App::PropertyEnumeration", "ColorBy", "Display Options",
                             "Colour the mesh by the target size of the sizing function "
                             "(log scale), gamma, minimum angle or edge length / target "
                             "size; None: FreeCAD's mesh display")
            vobj.ColorBy = list(COLOR_BY)
        self.group = _display_group(vobj, MESH_COLOR_NAME, COLOR_MODE)
        self._drawn_for = None
        self._mode_before = None
        self.coloring = None

    def getDisplayModes(self, vobj):
        return [COLOR_MODE]

    def getDefaultDisplayMode(self):
        return "Flat Lines"

    def setDisplayMode(self, mode):
        if mode == COLOR_MODE:
            self.draw()
        return mode

    def onChanged(self, vobj, prop):
        if prop == "ColorBy":
            by = vobj.ColorBy
            if by != "None":
                self.draw()
                if vobj.DisplayMode != COLOR_MODE:
                    self._mode_before = vobj.DisplayMode
                    vobj.DisplayMode = COLOR_MODE
            elif vobj.DisplayMode == COLOR_MODE:
                vobj.DisplayMode = self._mode_before or "Flat Lines"
        elif prop == "DisplayMode":
            by = getattr(vobj, "ColorBy", "None")
            if vobj.DisplayMode == COLOR_MODE and by == "None":
                vobj.ColorBy = "TargetSize"
            elif vobj.DisplayMode != COLOR_MODE and by != "None":
                self._mode_before = vobj.DisplayMode
                vobj.ColorBy = "None"

    def updateData(self, fp, prop):
        if prop in ("Mesh", "NodeSizes"):
            self._drawn_for = None
            if getattr(self.ViewObject, "DisplayMode", None) != COLOR_MODE:
                return
            if prop == "Mesh" and self.ViewObject.ColorBy in ("TargetSize", "SizeRatio") \
                    and len(getattr(fp, "NodeSizes", [])) != fp.Mesh.CountPoints:
                return  # a remesh: its NodeSizes come next
            self.draw()

    def draw(self):
        """Build the Colored display mode's nodes for the current
        ``ColorBy``; returns :func:`mesh_coloring`'s dict (None when
        ColorBy is None or the colouring failed)."""
        from .legend import build_legend
        by = getattr(getattr(self, "ViewObject", None), "ColorBy", "None")
        if by == "None" or not hasattr(self, "group"):
            return None
        mesh = self.Object.Mesh
        if mesh.CountFacets == 0:   # a new object, not meshed yet
            self.group.removeAllChildren()
            self._drawn_for = None
            return None
        key = (by, mesh.CountFacets, mesh.CountPoints, len(getattr(self.Object, "NodeSizes", [])))
        if self._drawn_for == key:
            return self.coloring
        self.group.removeAllChildren()
        self._drawn_for = key
        try:
            c = mesh_coloring(self.Object, by)
        except ValueError as exc:
            FreeCAD.Console.PrintWarning("sizingwb: %s\n" % exc)
            self.coloring = None
            return None
        pts, tri = c["points"], c["triangles"]
        if len(tri):
            # unlit, exact legend colours; the polygon offset puts the
            # triangles behind the element edges, in front of the CAD
            # faces' (1, 1)
            self.group.addChild(overlay.surface_node(
                pts, None, c["scale"].colors(c["values"], c["table"]), tri,
                polygon_offset=(0.5, 0.5), per_face=not c["per_node"], name=None))
            e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
            e = np.unique(e, axis=0)
            self.group.addChild(overlay.lines_node(pts[e], (0.1, 0.1, 0.1), 1.0))
            legend = build_legend(c["scale"], c["levels"], title=c["title"], units=c["units"],
                                  table=c["table"])
            legend.setName(MESH_LEGEND_NAME)
            self.group.addChild(legend)
        self.coloring = c
        return c

    def draw_gamma(self):
        """Colour by gamma (``ColorBy`` = Gamma); returns the per-facet
        gamma array."""
        self.ViewObject.ColorBy = "Gamma"
        c = self.draw()
        return None if c is None else c["values"]


# ----------------------------------------------------------------------------

_BY_TYPE = {FIELD_TYPE: ViewProviderSizingField, LAYER_TYPE: ViewProviderBoundaryLayer,
            MESH_TYPE: ViewProviderSizingMesh}


def attach(obj):
    """Give a sizing document object (field, layer, mesh) its view provider
    unless it has one; returns the view provider proxy (None headless or for
    other objects)."""
    vobj = getattr(obj, "ViewObject", None)
    cls = _BY_TYPE.get(sizing_type(obj))
    if vobj is None or cls is None:
        return None
    if isinstance(getattr(vobj, "Proxy", None), cls):
        return vobj.Proxy
    cls(vobj)
    return vobj.Proxy



# Called by sizingwb.app.objects on every new object when the GUI is up.
def attach_field(vobj):
    """Give a SizingField's ViewObject its view provider."""
    return ViewProviderSizingField(vobj)


def attach_layer(vobj):
    """Give a BoundaryLayer's ViewObject its view provider."""
    return ViewProviderBoundaryLayer(vobj)


def attach_mesh(vobj):
    """Give a SizingMesh's ViewObject its view provider (coloured by target
    size)."""
    return ViewProviderSizingMesh(vobj)
