"""``Sizing_FemMesh``: a FEM mesh object (6-node shell triangles) from the
selected SizingMesh, for FreeCAD FEM's solvers; registered on import.

The object is made by :func:`sizingwb.app.femmesh.make_fem_mesh` (one undo
transaction; it goes into the active FEM analysis when there is one).  A
bad selection, a missing FEM module or a mesh that failed or is stale is
reported in a message box, never as a traceback (see
:mod:`sizingwb.gui.commands`).
"""

import FreeCADGui as Gui

from . import selection_check as sc
from .commands import COMMAND_OBJECTS, _build, _Command, _status

__all__ = ["FemMeshCommand"]


class FemMeshCommand(_Command):
    name = "Sizing_FemMesh"
    menu = "FEM mesh"
    tip = ("Make a FEM mesh object (second-order shell triangles, midside nodes on the "
           "CAD geometry, a group per face and edge) from the selected sizing mesh, in "
           "the active analysis")

    def active(self, selection):
        return any(sc.is_sizing_mesh(s.Object) for s in selection)

    def run(self, doc, selection):
        from ..app.femmesh import make_fem_mesh
        mesh = _selected_mesh(selection)
        obj = _build("FEM mesh of %s" % mesh.Label, lambda: make_fem_mesh(mesh, order=2))
        where = [o.Label for o in obj.InList if o.isDerivedFrom("Fem::FemAnalysis")]
        _status("%s: %d nodes, %d 6-node triangles%s" % (
            obj.Label, obj.Nodes, obj.Elements, " in " + where[0] if where else ""))
        return obj


def _selected_mesh(selection):
    """The one SizingMesh in the selection (SelectionError otherwise)."""
    meshes = []
    for s in selection:
        if sc.is_sizing_mesh(s.Object) and all(s.Object is not m for m in meshes):
            meshes.append(s.Object)
    if len(meshes) != 1:
        raise sc.SelectionError(
            "Select one sizing mesh (made by the Mesh command) for the FEM mesh."
            if not meshes else "Select exactly one sizing mesh (%d are selected)." % len(meshes))
    return meshes[0]


COMMAND_OBJECTS[FemMeshCommand.name] = FemMeshCommand()
Gui.addCommand(FemMeshCommand.name, COMMAND_OBJECTS[FemMeshCommand.name])
