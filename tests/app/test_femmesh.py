"""The FEM mesh object (make_fem_mesh): Fem::FemMeshObjectPython from a
SizingMesh, linked to its part, in an analysis, rebuilt on recompute,
saved and reloaded (also in a fresh freecadcmd), errors and undo."""

import shutil

import pytest

FreeCAD = pytest.importorskip("FreeCAD")

from sizingwb import fem  # noqa: E402
from sizingwb.app import objects as O  # noqa: E402
from sizingwb.app import progress  # noqa: E402
from sizingwb.app.femmesh import is_fem_mesh, make_fem_mesh  # noqa: E402


def _analysis(doc):
    fem.fem_module_path()
    import ObjectsFem
    return ObjectsFem.makeAnalysis(doc, "Analysis")


@pytest.fixture
def sized(doc):
    box = doc.getObject("Box")
    field = O.make_sizing_field(doc, [(box, [])], global_size=4.0)
    return box, field, O.make_sizing_mesh(field)


def test_fem_mesh_object_from_a_sizing_mesh(doc, sized):
    box, field, mesh = sized
    an = _analysis(doc)
    obj = make_fem_mesh(mesh, order=2, analysis=an)
    assert obj.TypeId == "Fem::FemMeshObjectPython" and is_fem_mesh(obj)
    assert obj.isDerivedFrom("Fem::FemMeshObject")    # what FEM's solvers look for
    link = fem.part_link_name()
    assert link == ("Part" if FreeCAD.Version()[:2] < ["0", "22"] else "Shape")
    assert getattr(obj, link) is box
    assert obj in an.Group
    fm = obj.FemMesh
    res = mesh.Proxy.result
    assert fm.FaceCount == obj.Elements == mesh.Triangles
    # every mesh edge once: E = 3 T / 2 on the closed box
    assert fm.NodeCount == obj.Nodes == mesh.Nodes + 3 * mesh.Triangles // 2
    assert all(len(fm.getElementNodes(k)) == 6 for k in (1, fm.FaceCount))
    names = {fm.getGroupName(g) for g in fm.Groups}
    assert names == {"Face%d" % i for i in range(1, 7)} | {"Edge%d" % i for i in range(1, 13)}
    assert obj.MinScaledJacobian == pytest.approx(1.0)   # flat faces: straight elements
    assert res is not None


def test_order1_and_rebuild_on_recompute(doc, sized):
    box, field, mesh = sized
    obj = make_fem_mesh(mesh, order=1)
    assert obj.FemMesh.NodeCount == mesh.Nodes
    nodes = obj.Nodes
    field.GlobalSize = 2.0
    doc.recompute()
    assert obj.isValid() and obj.FemMesh.NodeCount == mesh.Nodes > nodes
    obj.ElementOrder = 2
    doc.recompute()
    assert obj.FemMesh.NodeCount > mesh.Nodes


def test_save_and_reload_keep_the_fem_mesh(doc, sized, tmp_path):
    box, field, mesh = sized
    obj = make_fem_mesh(mesh, order=2)
    n, obj_name = obj.FemMesh.NodeCount, obj.Name
    path = str(tmp_path / "fem.FCStd")
    doc.saveAs(path)
    name = doc.Name
    FreeCAD.closeDocument(name)
    d = FreeCAD.openDocument(path)
    try:
        o = d.getObject(obj_name)
        assert is_fem_mesh(o) and o.FemMesh.NodeCount == n
        assert getattr(o, fem.part_link_name()).Name == "Box"
        # after a reload the SizingMesh has no MeshResult: a recompute
        # meshes again (deterministically)
        o.touch()
        d.recompute()
        assert o.isValid() and o.FemMesh.NodeCount == n
    finally:
        FreeCAD.closeDocument(d.Name)


def test_errors_are_clear_and_add_nothing(doc, sized):
    box, field, mesh = sized
    names = [o.Name for o in doc.Objects]
    with pytest.raises(TypeError, match="not a SizingMesh"):
        make_fem_mesh(field)
    with pytest.raises(ValueError, match="order"):
        make_fem_mesh(mesh, order=3)
    with pytest.raises(TypeError, match="not a FEM analysis"):
        make_fem_mesh(mesh, analysis=box)
    # a failed mesh
    mesh.Field = None
    doc.recompute()
    assert not mesh.isValid()
    with pytest.raises(ValueError, match="SizingMesh.*failed"):
        make_fem_mesh(mesh)
    assert [o.Name for o in doc.Objects] == names
    mesh.Field = field
    doc.recompute()
    # a stale mesh (its build was cancelled)
    field.GlobalSize = 3.0
    with progress.hooks_set(cancel=lambda: True):
        doc.recompute()
        assert mesh.Proxy.stale
        with pytest.raises(ValueError, match="SizingMesh is stale"):
            make_fem_mesh(mesh)
    assert [o.Name for o in doc.Objects] == names


def test_stale_mesh_keeps_the_previous_fem_mesh(doc, sized):
    box, field, mesh = sized
    obj = make_fem_mesh(mesh, order=1)
    n = obj.Nodes
    field.GlobalSize = 2.0
    with progress.hooks_set(cancel=lambda: True):
        doc.recompute()
    assert obj.isValid() and obj.Nodes == n and obj.Proxy.stale
    doc.recompute()
    assert not obj.Proxy.stale and obj.Nodes > n


def test_undo_removes_the_fem_mesh(doc, sized):
    box, field, mesh = sized
    doc.UndoMode = 1
    an = _analysis(doc)
    obj = make_fem_mesh(mesh, analysis=an)
    name = obj.Name
    assert "Create FEM mesh" in doc.UndoNames
    doc.undo()
    assert doc.getObject(name) is None
    assert [o for o in an.Group if o.Name == name] == []


@pytest.mark.skipif(shutil.which("freecadcmd") is None, reason="freecadcmd not installed")
def test_fem_mesh_round_trip_in_fresh_freecadcmd(run_freecad, fc_user_home, tmp_path):
    path = str(tmp_path / "fem_roundtrip.FCStd")
    first = run_freecad("""
import FreeCAD, sys
from sizingwb.app import objects as O
from sizingwb.app.femmesh import make_fem_mesh
from sizingwb import fem
doc = FreeCAD.newDocument("femrt")
cyl = doc.addObject("Part::Cylinder", "Cyl")
doc.recompute()
field = O.make_sizing_field(doc, [(cyl, [])], global_size=3.0)
mesh = O.make_sizing_mesh(field)
fem.fem_module_path()
import ObjectsFem
an = ObjectsFem.makeAnalysis(doc, "Analysis")
obj = make_fem_mesh(mesh, order=2, analysis=an)
result["nodes"] = obj.FemMesh.NodeCount
result["name"] = obj.Name
result["qt"] = sorted(m for m in sys.modules if m.split(".")[0] in ("PySide", "PySide2",
                      "FreeCADGui", "pivy"))
doc.saveAs(PATH)
""".replace("PATH", repr(path)), home=fc_user_home)
    first.assert_clean()
    assert first.result["qt"] == []
    second = run_freecad("""
import FreeCAD
doc = FreeCAD.openDocument(PATH)
o = doc.getObject(NAME)
result["type"] = o.Proxy.Type
result["nodes"] = o.FemMesh.NodeCount
result["in_analysis"] = o in doc.getObject("Analysis").Group
doc.getObject("SizingField").GlobalSize = 2.0
doc.recompute()
result["after"] = o.FemMesh.NodeCount
result["valid"] = o.isValid()
""".replace("PATH", repr(path)).replace("NAME", repr(first.result["name"])),
        home=fc_user_home)
    second.assert_clean()
    r = second.result
    assert r["type"] == "Sizing::FemMesh" and r["in_analysis"] and r["valid"]
    assert r["nodes"] == first.result["nodes"]
    assert r["after"] > r["nodes"]


def test_no_fem_module_is_a_clear_error(doc, sized, monkeypatch):
    import sys
    box, field, mesh = sized
    names = [o.Name for o in doc.Objects]
    monkeypatch.setitem(sys.modules, "Fem", None)     # "import Fem" fails
    with pytest.raises(fem.FemUnavailable, match="FEM module is not available"):
        make_fem_mesh(mesh)
    assert [o.Name for o in doc.Objects] == names
