"""The command line's finite-element outputs: .inp, .unv, .vtu, .vtk, .med
through FreeCAD's FemMesh, .msh (Gmsh 4.1) through meshio, --order."""

import json

import numpy as np
import pytest

Part = pytest.importorskip("Part")
import FreeCAD  # noqa: E402

from sizingwb import fem  # noqa: E402
from sizingwb.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def brep(tmp_path_factory):
    """A box with a cylindrical boss, written as BREP."""
    shape = Part.makeBox(30, 20, 5).fuse(Part.makeCylinder(5, 10, FreeCAD.Vector(15, 10, 5)))
    shape = shape.removeSplitter()
    path = tmp_path_factory.mktemp("cad") / "part.brep"
    shape.exportBrep(str(path))
    return str(path), shape


def _run(tmp_path, brep_path, ext, *extra):
    out = str(tmp_path / ("part." + ext))
    assert main(["mesh", brep_path, "-o", out, "--size", "5"] + list(extra)) == 0
    rep = json.load(open(str(tmp_path / "part.json")))
    return out, rep


@pytest.mark.parametrize("ext", ["inp", "unv", "med", "vtu", "vtk"])
def test_femmesh_formats_read_back_with_the_same_counts(tmp_path, brep, ext):
    Fem = fem.import_fem()
    out, rep = _run(tmp_path, brep[0], ext, "--order", "2")
    fm = Fem.read(out)
    assert fm.NodeCount == rep["n_nodes"] + rep["n_midside_nodes"]
    assert fm.FaceCount == fm.TriangleCount == rep["n_triangles"]
    assert len(fm.getElementNodes(fm.FaceCount)) == 6
    assert rep["scaled_jacobian"]["min"] > 0
    if ext in ("unv", "med"):
        # these formats keep the groups: a face group per CAD face
        names = {fm.getGroupName(g) for g in fm.Groups}
        assert {"Face%d" % (i + 1) for i in range(len(brep[1].Faces))} <= names


def test_order1_inp_is_s3_with_sets_per_face_and_edge(tmp_path, brep):
    out, rep = _run(tmp_path, brep[0], "inp")
    text = open(out).read()
    assert "TYPE=S3" in text and "TYPE=S6" not in text
    shape = brep[1]
    for i in range(len(shape.Faces)):
        assert "*ELSET, ELSET=Face%d\n" % (i + 1) in text
    for i in range(len(shape.Edges)):
        assert "*NSET, NSET=Edge%d\n" % (i + 1) in text
    assert "scaled_jacobian" not in rep


def test_msh_is_gmsh41_with_a_physical_group_per_face(tmp_path, brep):
    meshio = pytest.importorskip("meshio", reason="python3-meshio is absent")
    out, rep = _run(tmp_path, brep[0], "msh", "--order", "2")
    head = open(out).read(200)
    assert head.startswith("$MeshFormat\n4.1 0 8\n")
    m = meshio.read(out)
    assert {c.type for c in m.cells} == {"triangle6"}
    assert sum(len(c.data) for c in m.cells) == rep["n_triangles"]
    assert len(m.points) == rep["n_nodes"] + rep["n_midside_nodes"]
    names = set(m.field_data)
    assert {"Face%d" % (i + 1) for i in range(len(brep[1].Faces))} == names
    # the midside nodes lie between their corners
    c = np.vstack([c.data for c in m.cells])
    p = m.points
    mid = p[c[:, 3]]
    a, b = p[c[:, 0]], p[c[:, 1]]
    assert np.all(np.linalg.norm(mid - 0.5 * (a + b), axis=1) < 0.3 * np.linalg.norm(a - b,
                                                                                      axis=1))


def test_order2_needs_a_finite_element_output(tmp_path, brep, capsys):
    out = str(tmp_path / "part.stl")
    assert main(["mesh", brep[0], "-o", out, "--order", "2", "--size", "5"]) == 2
    assert "--order 2 needs a finite-element output" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_stl_still_works(tmp_path, brep):
    out, rep = _run(tmp_path, brep[0], "stl")
    assert open(out, "rb").read(80).startswith(b"sizingwb binary STL")


def test_missing_writer_module_exits_2_and_writes_nothing(tmp_path, brep, capsys,
                                                          monkeypatch):
    import sys
    monkeypatch.setitem(sys.modules, "meshio", None)
    out = str(tmp_path / "part.msh")
    assert main(["mesh", brep[0], "-o", out, "--size", "5"]) == 2
    assert "python3-meshio" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
