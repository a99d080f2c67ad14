"""Parametric FreeCAD objects: sizing field, boundary layer, sizing mesh.

::

    from sizingwb.app import objects
    field = objects.make_sizing_field(doc, [(box, ["Face1", "Face6"])], global_size=4)
    layer = objects.make_boundary_layer(field, [(box, ["Edge1"])], first_size=0.2)
    mesh = objects.make_sizing_mesh(field)
    mesh.Mesh.CountFacets, mesh.Triangles, mesh.MinAngle

* ``SizingField`` (``App::FeaturePython``, ``Proxy.Type == "Sizing::Field"``):
  links the faces, holds the parameters of :class:`sizingwb.api.SizingField`
  and rebuilds it on recompute; the built field lives transiently in
  ``obj.Proxy.field`` (``obj.Proxy.get_field(obj)`` builds it when missing,
  e.g. after a reload).
* ``BoundaryLayer`` (``App::FeaturePython``, ``"Sizing::BoundaryLayer"``):
  edges plus the layer's alpha, beta (layers or thickness) and chi (growth
  or transition); listed in its field's ``Layers``.
* ``SizingMesh`` (``Mesh::FeaturePython``, ``"Sizing::Mesh"``): the
  triangulation of its ``Field``, stored in its ``Mesh`` property (saved in
  the FCStd file), with read-only quality figures.

Every property is a FreeCAD property, so a document saves, reloads and
recomputes in a fresh session (GUI or ``freecadcmd``); the proxies keep only
their ``Type``.  All lengths are world lengths in model units (mm), angles in
degrees.  Each ``make_*`` runs in one undo transaction and recomputes; on a
bad parameter it raises sizingwb's ValueError (or TypeError) and leaves the
document as it was.  Progress and cancel: :mod:`sizingwb.app.progress`.
"""

import importlib
import importlib.util
import json
import math
import sys

import FreeCAD

from .. import api
from . import progress as _progress
from .links import links_of as _links_of, normalize_links as _normalize_links
from .persistence import StateHooks
from .properties import (FIELD_DEFAULTS, FIELD_OUTPUTS, FIELD_PROPERTIES, HIDDEN,
                         INTERPOLATIONS, READ_ONLY, LAYER_DEFAULTS, LAYER_MODES,
                         LAYER_PROPERTIES, MESH_OUTPUTS, MESH_PROPERTIES, add_properties)

__all__ = ["make_sizing_field", "make_boundary_layer", "make_sizing_mesh",
           "field_spec", "is_field", "is_layer", "is_mesh",
           "SizingFieldProxy", "BoundaryLayerProxy", "SizingMeshProxy",
           "TYPE_FIELD", "TYPE_LAYER", "TYPE_MESH", "INTERPOLATIONS", "LAYER_MODES"]

TYPE_FIELD = "Sizing::Field"
TYPE_LAYER = "Sizing::BoundaryLayer"
TYPE_MESH = "Sizing::Mesh"

#: Module the GUI provides; its attach_field / attach_layer / attach_mesh
#: functions get the new object's ViewObject when FreeCAD.GuiUp.
VIEWPROVIDER_MODULE = "sizingwb.gui.viewproviders"


# ------------------------------------------------------------------ field

def _length_or_none(q):
    v = float(q.Value)
    return v if v > 0 else None


def _field_kwargs(obj):
    grid = list(obj.QuadtreeGrid)
    if len(grid) != 2:
        raise ValueError("QuadtreeGrid must be [N, M], got %r" % (grid,))
    return dict(
        global_size=float(obj.GlobalSize.Value),
        min_size=_length_or_none(obj.MinSize),
        max_spanning_angle=float(obj.MaxSpanningAngle.Value) if obj.UseCurvature else None,
        epsilon=float(obj.Epsilon),
        interpolation=INTERPOLATIONS[obj.Interpolation],
        quadtree_grid=None if grid == [0, 0] else tuple(grid),
        proximity=bool(obj.UseProximity),
    )


def _layer_kwargs(layer):
    mode = layer.Mode
    by_thickness = mode.startswith("Thickness")
    by_transition = mode.endswith("transition")
    return dict(
        first_size=float(layer.FirstSize.Value),
        layers=None if by_thickness else int(layer.Layers),
        thickness=float(layer.Thickness.Value) if by_thickness else None,
        growth=None if by_transition else float(layer.GrowthRate),
        transition=float(layer.Transition.Value) if by_transition else None,
    )


def _relabel(exc, label):
    """The same exception type with the object's label in front."""
    msg = "%s: %s" % (label, exc)
    try:
        new = type(exc)(msg)
    except Exception:
        new = ValueError(msg)
    return new


def field_spec(obj, extra_layers=(), **overrides):
    """An unbuilt :class:`sizingwb.api.SizingField` from a SizingField
    object's properties and layers, with keyword ``overrides`` of the API's
    parameters (``global_size=...``; for previews of edits) and
    ``extra_layers``: ``[(label, links, layer kwargs)]`` not yet in the
    document.

    Raises sizingwb's ValueError / TypeError (prefixed with the object's
    label) for a bad parameter or an edge not on the field's faces.
    """
    kwargs = _field_kwargs(obj)
    unknown = set(overrides) - set(kwargs)
    if unknown:
        raise TypeError("unknown SizingField parameters: %s" % ", ".join(sorted(unknown)))
    kwargs.update(overrides)
    if not obj.Faces:
        raise ValueError("%s: no faces linked" % obj.Label)
    try:
        field = api.SizingField(_links_of(obj.Faces), **kwargs)
    except (ValueError, TypeError) as exc:
        raise _relabel(exc, obj.Label) from exc
    layers = [(lay.Label, _links_of(lay.Edges), _layer_kwargs(lay))
              for lay in obj.Layers if is_layer(lay)]
    layers += [(label, links, kw) for label, links, kw in extra_layers]
    for label, links, kw in layers:
        try:
            if not links:
                raise ValueError("no edges linked")
            field.add_boundary_layer(links, **kw)
        except (ValueError, TypeError) as exc:
            raise _relabel(exc, label) from exc
    return field


def _proxy_type(obj):
    return getattr(getattr(obj, "Proxy", None), "Type", None)


def is_field(obj):
    """True for a SizingField document object."""
    return _proxy_type(obj) == TYPE_FIELD


def is_layer(obj):
    """True for a BoundaryLayer document object."""
    return _proxy_type(obj) == TYPE_LAYER


def is_mesh(obj):
    """True for a SizingMesh document object."""
    return _proxy_type(obj) == TYPE_MESH


def _dependency_touched(obj):
    """True when something ``obj`` depends on is waiting for a recompute
    (so ``obj.MustExecute`` reports it before ``doc.recompute()``)."""
    return any("Touched" in o.State for o in obj.OutListRecursive)


class _Proxy(StateHooks):
    """Shared persistence: only ``Type`` is saved; the rest is transient.

    Subclasses name their property table (``PROPERTIES``), its read-only
    outputs (``OUTPUTS``) and the values of properties :meth:`setup` adds
    (``DEFAULTS``); a new object and a restored one both go through
    :meth:`setup`, so a file saved by an older version gains new
    properties."""

    Type = None
    PROPERTIES = ()
    OUTPUTS = ()
    DEFAULTS = {}
    _last_error = None

    def __init__(self, obj):
        self.Type = type(self).Type
        self._reset()
        obj.Proxy = self
        self.setup(obj)

    def setup(self, obj):
        """Add the properties ``obj`` lacks, with their defaults; returns
        the names added."""
        return add_properties(obj, self.PROPERTIES, read_only=self.OUTPUTS,
                              defaults=self.DEFAULTS)

    def onDocumentRestored(self, obj):
        self._reset()
        self.setup(obj)

    def dumps(self):
        return {"Type": self.Type}

    def loads(self, state):
        if isinstance(state, dict) and state.get("Type"):
            self.Type = state["Type"]
        self._reset()
        return None

    def _reset(self):
        self._last_error = None

    #: True after a cancelled build: the result is older than the properties
    stale = False

    def mustExecute(self, obj):
        return bool(self.stale) or _dependency_touched(obj)

    def _run(self, obj, fn):
        """Run ``fn()`` remembering the exception for the make_* functions
        (FreeCAD only keeps its message).

        A cancelled build is a user's choice, not an error: it keeps the
        previous result, says so on the console and returns None instead of
        raising (FreeCAD prints a traceback for anything raised in
        ``execute``); the proxy is marked ``stale``, so that the next
        recompute rebuilds it (``mustExecute``); :func:`_created` raises it
        for the make_* functions."""
        self._last_error = None
        try:
            result = fn()
        except api.BuildCancelled as exc:
            self._last_error = exc
            self.stale = True
            FreeCAD.Console.PrintWarning("%s: %s; the previous result is kept\n"
                                         % (obj.Label, exc))
            return None
        except BaseException as exc:
            self._last_error = exc
            raise
        self.stale = False
        return result


class SizingFieldProxy(_Proxy):
    """Proxy of a SizingField object.  ``field``: the built
    :class:`sizingwb.api.SizingField` of the last successful recompute (or
    None after a reload until :meth:`get_field` or a recompute)."""

    Type = TYPE_FIELD
    PROPERTIES, OUTPUTS, DEFAULTS = FIELD_PROPERTIES, FIELD_OUTPUTS, FIELD_DEFAULTS
    field = None

    def _reset(self):
        super()._reset()
        self.field = None

    def build(self, obj):
        """Build a new field from the properties (progress / cancel hooks of
        :mod:`sizingwb.app.progress`); ``self.field`` is not changed."""
        field = field_spec(obj)
        report, cancel = _progress.hooks("Sizing field %s" % obj.Label)
        try:
            field.build(progress=report, cancel=cancel)
        except (ValueError, TypeError) as exc:
            raise _relabel(exc, obj.Label) from exc
        return field

    def get_field(self, obj):
        """The built field, built now (without touching the document) when
        missing."""
        if self.field is None:
            self.field = self._run(obj, lambda: self.build(obj))
        return self.field

    def execute(self, obj):
        field = self._run(obj, lambda: self.build(obj))
        if field is None:          # cancelled: the previous field stays
            return
        # only a complete build replaces the previous field
        self.field = field
        s = field.summary()
        obj.FaceCount = int(s["faces"])
        obj.BackgroundVertices = int(s["background_vertices"])
        obj.FailedFaces = ["%s: %s" % (n, why) for n, why in s["failed"]]
        obj.BuildTime = float(s["build_time_s"])


# ------------------------------------------------------------------ layer

class BoundaryLayerProxy(_Proxy):
    """Proxy of a BoundaryLayer object (all its data are properties)."""

    Type = TYPE_LAYER
    PROPERTIES, DEFAULTS = LAYER_PROPERTIES, LAYER_DEFAULTS

    def setup(self, obj):
        added = super().setup(obj)
        self._mode_editors(obj)
        return added

    def onChanged(self, obj, prop):
        if prop == "Mode":
            self._mode_editors(obj)

    @staticmethod
    def _mode_editors(obj):
        """Grey out the two of Layers / Thickness / GrowthRate / Transition
        that the Mode does not use."""
        if "Mode" not in obj.PropertiesList or not obj.Mode:
            return
        by_thickness = obj.Mode.startswith("Thickness")
        by_transition = obj.Mode.endswith("transition")
        for name, unused in (("Layers", by_thickness), ("Thickness", not by_thickness),
                             ("GrowthRate", by_transition), ("Transition", not by_transition)):
            if name in obj.PropertiesList:
                obj.setEditorMode(name, READ_ONLY if unused else 0)

    def execute(self, obj):
        """Check the layer against every field that lists it."""
        def check():
            fields = [o for o in obj.InList if is_field(o)]
            if not fields:
                try:
                    api.BoundaryLayer(**_layer_kwargs(obj))
                except (ValueError, TypeError) as exc:
                    raise _relabel(exc, obj.Label) from exc
            for f in fields:
                field_spec(f)
        self._run(obj, check)


# ------------------------------------------------------------------ mesh

def _json_default(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return repr(x)


class SizingMeshProxy(_Proxy):
    """Proxy of a SizingMesh object.  ``result``: the
    :class:`sizingwb.mesher.MeshResult` of the last recompute in this
    session (None after a reload); ``report``: its quality dict (restored
    from ``QualityReport`` after a reload)."""

    Type = TYPE_MESH
    PROPERTIES, OUTPUTS = MESH_PROPERTIES, MESH_OUTPUTS
    result = None
    report = None

    def setup(self, obj):
        added = super().setup(obj)
        obj.setEditorMode("QualityReport", HIDDEN)
        obj.setEditorMode("NodeSizes", HIDDEN)
        return added

    def _reset(self):
        super()._reset()
        self.result = None
        self.report = None

    def onDocumentRestored(self, obj):
        super().onDocumentRestored(obj)
        if obj.QualityReport:
            try:
                self.report = json.loads(obj.QualityReport)
            except ValueError:
                self.report = None

    def execute(self, obj):
        self._run(obj, lambda: self._mesh(obj))

    def _mesh(self, obj):
        field_obj = obj.Field
        if field_obj is None:
            raise ValueError("%s: no Field linked" % obj.Label)
        if not is_field(field_obj):
            raise TypeError("%s: Field %s is not a SizingField" % (obj.Label, field_obj.Label))
        if field_obj.Proxy.stale:
            # its build was cancelled: meshing the older field would only
            # redo the current mesh
            raise api.BuildCancelled("%s was cancelled" % field_obj.Label)
        field = field_obj.Proxy.get_field(field_obj)
        report, cancel = _progress.hooks("Mesh %s" % obj.Label)
        try:
            result = api.mesh(field, progress=report, cancel=cancel)
        except (ValueError, TypeError) as exc:
            raise _relabel(exc, obj.Label) from exc
        rep = result.quality()
        obj.Mesh = result.to_mesh()
        self.result, self.report = result, rep
        obj.Triangles = int(rep["n_triangles"])
        obj.Nodes = int(rep["n_nodes"])
        obj.MinAngle = _finite(rep["min_angle"]["min"])
        obj.MeanGamma = _finite(rep["gamma"]["mean"])
        obj.FractionMinAngleOk = _finite(rep["frac_min_angle_ok"])
        obj.FractionSizeOk = _finite(rep.get("frac_size_ok", float("nan")))
        obj.Watertight = bool(rep["watertight"])
        obj.MeshTime = float(result.stats["time_s"])
        obj.QualityReport = json.dumps(rep, default=_json_default)
        obj.NodeSizes = [float(x) for x in _mesh_order(result.node_sizes(), result.points,
                                                       obj.Mesh)]


def _mesh_order(values, points, mesh):
    """Per-node `values` of `points` (n, 3) reordered to the points of the
    FreeCAD Mesh `mesh` (which stores float32 coordinates and may number
    its points differently): matched on the float32 coordinates; NaN where
    a point has no match."""
    import numpy as np
    mp = np.array([(p.x, p.y, p.z) for p in mesh.Topology[0]], dtype=np.float32)
    own = np.asarray(points, dtype=np.float32)
    out = np.full(len(mp), np.nan)
    if len(mp) == 0 or len(own) == 0:
        return out
    both = np.vstack([own, mp]).view(np.uint32)
    _, first, inv = np.unique(both, axis=0, return_index=True, return_inverse=True)
    inv = inv.reshape(-1)
    owner = np.full(len(first), -1, dtype=np.int64)
    owner[inv[:len(own)][::-1]] = np.arange(len(own))[::-1]
    hit = owner[inv[len(own):]]
    vals = np.asarray(values, dtype=float)
    out[hit >= 0] = vals[hit[hit >= 0]]
    return out


def _finite(x):
    """A float property value: NaN (nothing measured) becomes -1."""
    x = float(x)
    return x if math.isfinite(x) else -1.0


# ------------------------------------------------------------------ creation

def _attach_view(obj, function):
    """Give a new object its view provider when the GUI is up and the GUI
    module exists (headless: nothing)."""
    if not FreeCAD.GuiUp:
        return
    module = sys.modules.get(VIEWPROVIDER_MODULE)
    if module is None:
        if importlib.util.find_spec(VIEWPROVIDER_MODULE) is None:
            return
        module = importlib.import_module(VIEWPROVIDER_MODULE)
    fn = getattr(module, function, None)
    if fn is not None and getattr(obj, "ViewObject", None) is not None:
        fn(obj.ViewObject)


def _add_object(doc, created, type_id, proxy_class, name):
    """Add a new ``type_id`` object `name` to `doc`, append it to `created`
    (the list :func:`_created` removes on failure), give it a
    ``proxy_class`` proxy (which adds its properties) and label it `name`."""
    obj = doc.addObject(type_id, name)
    created.append(obj)
    proxy_class(obj)
    obj.Label = name
    return obj


def _document_of_field(field_obj):
    """The document of a SizingField object; TypeError for anything else."""
    if not is_field(field_obj):
        raise TypeError("%r is not a SizingField" % (getattr(field_obj, "Label", field_obj),))
    return field_obj.Document


def _created(doc, title, create, check, undo=None):
    """Run ``create(created)`` (it appends each new object, main one first)
    in an undo transaction, recompute, and commit only when every object in
    ``check`` and every new one recomputed cleanly.  On any error: abort the
    transaction, then ``undo()`` and remove the new objects (which also
    works when the document records no undo: ``UndoMode`` 0, the headless
    default), and raise the error again."""
    doc.openTransaction(title)
    created = []
    try:
        create(created)
        doc.recompute()
        for o in list(check) + list(created):
            cancelled = getattr(getattr(o, "Proxy", None), "_last_error", None)
            if isinstance(cancelled, api.BuildCancelled):
                raise cancelled
            if not o.isValid():
                exc = getattr(getattr(o, "Proxy", None), "_last_error", None)
                if exc is None:
                    exc = RuntimeError("%s: %s" % (o.Label, o.getStatusString()))
                raise exc
            if "Touched" in o.State:
                raise RuntimeError("%s was not recomputed: %s"
                                   % (o.Label, o.getStatusString()))
    except BaseException:
        names = [o.Name for o in created]   # abort may delete them
        doc.abortTransaction()
        if undo is not None:
            undo()
        for name in reversed(names):
            if doc.getObject(name) is not None:
                doc.removeObject(name)
        if undo is not None:
            doc.recompute()
        raise
    doc.commitTransaction()
    return created[0]


def make_sizing_field(doc, links, global_size=5.0, min_size=0.0, use_curvature=False,
                      max_spanning_angle=20.0, epsilon=0.05, interpolation="Natural neighbor",
                      quadtree_grid=(0, 0), name="SizingField", use_proximity=True):
    """A new SizingField on ``links`` (``[(object, ["Face1", ...])]``; an
    empty list: all faces of the object), recomputed.

    Sizes are world lengths (mm); ``min_size`` 0 = automatic;
    ``max_spanning_angle`` in degrees, used when ``use_curvature``;
    ``interpolation`` "Natural neighbor" or "Linear"; ``quadtree_grid``
    (0, 0) = automatic; ``use_proximity``: refine the edges of faces
    narrower than the size.  Raises ValueError / TypeError (nothing is added).
    """
    if interpolation not in INTERPOLATIONS:
        raise ValueError("interpolation must be one of %s, got %r"
                         % (list(INTERPOLATIONS), interpolation))
    faces = _normalize_links(doc, links, "Face")
    grid = [int(k) for k in quadtree_grid]
    if len(grid) != 2:
        raise ValueError("quadtree_grid must be (N, M), got %r" % (quadtree_grid,))
    kwargs = dict(
        global_size=global_size, min_size=min_size if min_size else None,
        max_spanning_angle=max_spanning_angle if use_curvature else None,
        epsilon=epsilon, interpolation=INTERPOLATIONS[interpolation],
        quadtree_grid=None if grid == [0, 0] else grid, proximity=bool(use_proximity))
    # the API's checks first: a bad value never reaches the document
    api.SizingField(_links_of(faces), **kwargs)

    def create(created):
        obj = _add_object(doc, created, "App::FeaturePython", SizingFieldProxy, name)
        obj.Faces = faces
        obj.GlobalSize = float(global_size)
        obj.MinSize = float(min_size or 0.0)
        obj.UseCurvature = bool(use_curvature)
        obj.MaxSpanningAngle = float(max_spanning_angle)
        obj.Epsilon = (float(epsilon), 0.0, 0.99, 0.01)
        obj.Interpolation = interpolation
        obj.QuadtreeGrid = grid
        obj.UseProximity = bool(use_proximity)
        _attach_view(obj, "attach_field")

    return _created(doc, "Create sizing field", create, ())


def make_boundary_layer(field_obj, links, first_size, layers=5, growth=1.3, thickness=0.0,
                        transition=0.0, name="BoundaryLayer"):
    """A new BoundaryLayer on ``links`` (edges of the field's faces), added
    to ``field_obj.Layers``; the field is recomputed.

    ``first_size`` alpha (world length); beta from ``thickness`` when it is
    > 0, else from ``layers``; chi from ``transition`` when > 0, else from
    ``growth``.  Raises ValueError / TypeError (e.g. an edge not on the
    field's faces); the document is then left as it was.
    """
    doc = _document_of_field(field_obj)
    edges = _normalize_links(doc, links, "Edge")
    by_thickness = float(thickness) > 0
    by_transition = float(transition) > 0
    kw = dict(first_size=float(first_size),
              layers=None if by_thickness else int(layers),
              thickness=float(thickness) if by_thickness else None,
              growth=None if by_transition else float(growth),
              transition=float(transition) if by_transition else None)
    mode = _mode_of(kw)
    field_spec(field_obj, extra_layers=[(name, _links_of(edges), kw)])
    old_layers = list(field_obj.Layers)

    def create(created):
        obj = _add_object(doc, created, "App::FeaturePython", BoundaryLayerProxy, name)
        obj.Edges = edges
        obj.FirstSize = float(first_size)
        obj.Mode = mode
        obj.Layers = int(layers)
        obj.GrowthRate = float(growth)
        obj.Thickness = float(thickness)
        obj.Transition = float(transition)
        field_obj.Layers = old_layers + [obj]
        _attach_view(obj, "attach_layer")

    def undo():
        if list(field_obj.Layers) != old_layers:
            field_obj.Layers = old_layers

    return _created(doc, "Add boundary layer", create, [field_obj], undo)


def _mode_of(kw):
    return LAYER_MODES[(0, 2, 3, 1)[2 * (kw["thickness"] is not None)
                                    + (kw["transition"] is not None)]]


def make_sizing_mesh(field_obj, name="SizingMesh"):
    """A new SizingMesh of ``field_obj``, meshed now (its ``Mesh`` holds the
    triangles, the Quality group the figures).  Raises the mesher's error
    (e.g. too many triangles) and then adds nothing."""
    doc = _document_of_field(field_obj)

    def create(created):
        obj = _add_object(doc, created, "Mesh::FeaturePython", SizingMeshProxy, name)
        obj.Field = field_obj
        _attach_view(obj, "attach_mesh")

    return _created(doc, "Create sizing mesh", create, [field_obj])
