"""The FEM mesh object: a ``Fem::FemMeshObjectPython`` made from a SizingMesh.

::

    from sizingwb.app.femmesh import make_fem_mesh
    fem_obj = make_fem_mesh(mesh_obj, order=2, analysis=analysis)
    fem_obj.FemMesh.NodeCount, fem_obj.Part      # .Shape on FreeCAD >= 0.22 / 1.0

The object (``Proxy.Type == "Sizing::FemMesh"``) holds the 3-node or 6-node
shell triangles of its ``SizingMesh`` (see :mod:`sizingwb.fem`) in its
``FemMesh`` property, which FreeCAD saves in the FCStd file, with an
element group per CAD face and a node group per CAD edge.  It is linked
to the part the mesh's field was made on through ``Part`` (FreeCAD 0.20
and 0.21, the name of FEM's Gmsh objects there) or ``Shape`` (0.22 / 1.0):
FEM's solver writers find the geometry of constraints and element sets
through that link.  It recomputes when its SizingMesh does.  Errors name
the object: no FEM module, no or a wrong mesh link, a mesh whose build
was cancelled (stale) or failed.

FCStd files store the proxy's class path
(``sizingwb.app.femmesh.SizingFemMeshProxy``): never move it.
"""

import FreeCAD

from .. import api, fem
from .objects import _Proxy, _created, _relabel, is_mesh

__all__ = ["make_fem_mesh", "is_fem_mesh", "SizingFemMeshProxy",
           "TYPE_FEM_MESH", "FEM_MESH_TYPE_ID"]

TYPE_FEM_MESH = "Sizing::FemMesh"
FEM_MESH_TYPE_ID = "Fem::FemMeshObjectPython"

_PROPERTIES = (
    ("App::PropertyLink", "SizingMesh", "Sizing", "The SizingMesh this FEM mesh is made of"),
    ("App::PropertyIntegerConstraint", "ElementOrder", "Sizing",
     "1: 3-node triangles (S3), 2: 6-node triangles with midside nodes on the CAD "
     "geometry (S6)"),
    ("App::PropertyInteger", "Nodes", "Quality", "Number of FEM nodes"),
    ("App::PropertyInteger", "Elements", "Quality", "Number of shell elements"),
    ("App::PropertyFloat", "MinScaledJacobian", "Quality",
     "Smallest scaled Jacobian of the 6-node elements (1 straight, <= 0 inverted; "
     "1 for order 1)"),
)
_OUTPUTS = ("Nodes", "Elements", "MinScaledJacobian")


def is_fem_mesh(obj):
    """True for a FEM mesh object made by :func:`make_fem_mesh`."""
    return getattr(getattr(obj, "Proxy", None), "Type", None) == TYPE_FEM_MESH


def _field_part(mesh_obj):
    """(part object or None, its Shape for naming or None) of the field
    behind ``mesh_obj``: its one linked object; with several objects the
    first is linked and the names come from the field (see
    :func:`sizingwb.fem.sub_names`)."""
    field_obj = getattr(mesh_obj, "Field", None)
    links = list(getattr(field_obj, "Faces", None) or [])
    objs = []
    for obj, _subs in links:
        if obj not in objs:
            objs.append(obj)
    if not objs:
        return None, None
    return objs[0], (objs[0].Shape if len(objs) == 1 else None)


class SizingFemMeshProxy(_Proxy):
    """Proxy of the FEM mesh object; ``report``: the quadratic quality
    dict of the last recompute in this session."""

    Type = TYPE_FEM_MESH
    report = None

    def setup(self, obj):
        added = []
        for type_id, name, group, doc in _PROPERTIES:
            if not hasattr(obj, name):
                obj.addProperty(type_id, name, group, doc)
                added.append(name)
        link = fem.part_link_name()
        if not hasattr(obj, link):
            obj.addProperty("App::PropertyLink", link, "FEM Mesh",
                            "The part this mesh is made of (FEM finds constraint and set "
                            "geometry through it)")
            added.append(link)
        if "ElementOrder" in added:
            obj.ElementOrder = (2, 1, 2, 1)
        for name in _OUTPUTS:
            obj.setEditorMode(name, 1)
        return added

    def _reset(self):
        super()._reset()
        self.report = None

    def execute(self, obj):
        self._run(obj, lambda: self._build(obj))

    def _build(self, obj):
        mesh_obj = obj.SizingMesh
        if mesh_obj is None:
            raise ValueError("%s: no SizingMesh linked" % obj.Label)
        if not is_mesh(mesh_obj):
            raise TypeError("%s: %s is not a SizingMesh" % (obj.Label, mesh_obj.Label))
        if getattr(mesh_obj.Proxy, "stale", False):
            # like a cancelled build: keep the previous FEM mesh, rebuild
            # on the next recompute (see objects._Proxy._run)
            raise api.BuildCancelled("%s is stale (its last build was cancelled): recompute "
                                     "it first" % mesh_obj.Label)
        if not mesh_obj.isValid():
            raise ValueError("%s: %s failed (%s): fix it first"
                             % (obj.Label, mesh_obj.Label, mesh_obj.getStatusString()))
        result = _mesh_result(mesh_obj)
        part, shape = _field_part(mesh_obj)
        link = fem.part_link_name()
        if part is not None and getattr(obj, link, None) is not part:
            setattr(obj, link, part)
        order = int(obj.ElementOrder)
        try:
            fm = fem.to_femmesh(result, order=order, shape=shape)
        except (ValueError, TypeError) as exc:
            raise _relabel(exc, obj.Label) from exc
        obj.FemMesh = fm
        obj.Nodes = int(fm.NodeCount)
        obj.Elements = int(fm.FaceCount)
        if order == 2:
            self.report = fem.quadratic_report(result)
            obj.MinScaledJacobian = float(self.report["scaled_jacobian"]["min"])
        else:
            self.report = None
            obj.MinScaledJacobian = 1.0


def _mesh_result(mesh_obj):
    """The MeshResult of a valid SizingMesh: the one of its last recompute,
    or (after a reload, when only its Mesh was saved) meshed again from its
    field (the mesher is deterministic) and kept on its proxy."""
    proxy = mesh_obj.Proxy
    if proxy.result is not None:
        return proxy.result
    field_obj = mesh_obj.Field
    if field_obj is None:
        raise ValueError("%s has no Field" % mesh_obj.Label)
    field = field_obj.Proxy.get_field(field_obj)
    proxy.result = api.mesh(field)
    return proxy.result


def _active_analysis():
    if not FreeCAD.GuiUp:
        return None
    try:
        import FemGui
        return FemGui.getActiveAnalysis()
    except Exception:
        return None


def make_fem_mesh(mesh_obj, order=2, analysis=None, name="SizingFemMesh"):
    """A new FEM mesh object (``Fem::FemMeshObjectPython``) of the SizingMesh
    ``mesh_obj``, built now: ``order`` 1 (S3) or 2 (S6).  It goes into
    ``analysis`` (a ``Fem::FemAnalysis``), or the active analysis in the
    GUI when there is one.  One undo transaction; raises (FemUnavailable
    without FreeCAD's FEM module, ValueError / TypeError for a bad mesh
    link or order, a SizingMesh that failed or is stale) and then adds
    nothing."""
    if not is_mesh(mesh_obj):
        raise TypeError("%r is not a SizingMesh" % (getattr(mesh_obj, "Label", mesh_obj),))
    if order not in (1, 2) or isinstance(order, bool):
        raise ValueError("order must be 1 or 2, got %r" % (order,))
    fem.import_fem()
    failed = [o for o in [mesh_obj] + list(mesh_obj.OutListRecursive)
              if hasattr(o, "isValid") and not o.isValid()]
    if failed:
        raise ValueError("%s cannot be made into a FEM mesh: %s failed (%s)"
                         % (mesh_obj.Label, failed[0].Label, failed[0].getStatusString()))
    if getattr(mesh_obj.Proxy, "stale", False):
        raise ValueError("%s is stale (its last build was cancelled): recompute it first"
                         % mesh_obj.Label)
    if analysis is None:
        analysis = _active_analysis()
    elif not (hasattr(analysis, "isDerivedFrom") and analysis.isDerivedFrom("Fem::FemAnalysis")):
        raise TypeError("%r is not a FEM analysis" % (getattr(analysis, "Label", analysis),))
    doc = mesh_obj.Document
    old_group = list(analysis.Group) if analysis is not None else None

    def create(created):
        obj = doc.addObject(FEM_MESH_TYPE_ID, name)
        created.append(obj)
        SizingFemMeshProxy(obj)
        obj.Label = name
        obj.SizingMesh = mesh_obj
        obj.ElementOrder = int(order)
        if analysis is not None:
            analysis.addObject(obj)

    def undo():
        if analysis is not None and list(analysis.Group) != old_group:
            analysis.Group = old_group

    return _created(doc, "Create FEM mesh", create, [mesh_obj], undo)
