"""The batch command line: outputs, bad input, and nothing half-written."""

import json
import os
import subprocess
import sys

import pytest

Part = pytest.importorskip("Part")
import FreeCAD  # noqa: E402
import Mesh  # noqa: E402

from sizingwb.cli import CliError, main, parse_layer  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_mesh_a_step_file_writes_mesh_report_and_png(tmp_path, capsys):
    path = tmp_path / "box.step"
    Part.makeCylinder(5, 12).exportStep(str(path))
    out = tmp_path / "o" / "cyl.obj"
    assert main(["mesh", str(path), "-o", str(out), "--size", "1.5", "--angle", "20"]) == 0
    text = capsys.readouterr().out
    assert "meshing face 3/3" in text and "sizing face 1/3" in text
    rep = json.load(open(tmp_path / "o" / "cyl.json"))
    assert rep["watertight"] and rep["n_triangles"] > 100
    assert rep["parameters"]["global_size"] == 1.5
    assert png_size(tmp_path / "o" / "cyl.png") == (1200, 900)
    with open(out) as f:
        faces = sum(1 for line in f if line.startswith("f "))
    assert faces == rep["n_triangles"]
    assert not [p for p in os.listdir(tmp_path / "o") if ".part" in p]


def test_layer_option_and_fcstd_input(tmp_path):
    doc = FreeCAD.newDocument("cli_fcstd")
    try:
        box = doc.addObject("Part::Box", "Box")
        box.Length, box.Width, box.Height = 20, 10, 5
        doc.recompute()
        path = str(tmp_path / "box.FCStd")
        doc.saveAs(path)
    finally:
        FreeCAD.closeDocument(doc.Name)
    out = str(tmp_path / "box.stl")
    assert main(["mesh", path, "-o", out, "--size", "2",
                 "--layer", "Edge1:first=0.2,layers=3,growth=1.5"]) == 0
    rep = json.load(open(str(tmp_path / "box.json")))
    assert rep["parameters"]["layers"][0]["edges"] == ["Edge1"]
    assert rep["field"]["sources"].get("layer", 0) > 0


@pytest.mark.parametrize("text, message", [
    ("Edge1", "expected EDGE_NAMES"),
    ("Face1:first=0.1,layers=2,growth=2", "edge names"),
    ("Edge1:layers=2,growth=2", "first=.. is required"),
    ("Edge1:first=0.1,growth=2", "exactly one of layers"),
    ("Edge1:first=0.1,layers=2", "exactly one of growth"),
    ("Edge1:first=abc,layers=2,growth=2", "not a number"),
    ("Edge1:first=0.1,layers=2.5,growth=2", "whole number"),
    ("Edge1:first=0.1,layers=2,growth=2,colour=red", "unknown key"),
])
def test_malformed_layer_is_refused(text, message):
    with pytest.raises(CliError, match=message):
        parse_layer(text)


def test_parse_layer_accepts_lists():
    names, kw = parse_layer("Edge1,Edge5:first=0.1,thickness=0.5,transition=2")
    assert names == ["Edge1", "Edge5"]
    assert kw == {"first_size": 0.1, "thickness": 0.5, "transition": 2.0}


def run_cli(args, cwd):
    env = dict(os.environ, PYTHONPATH=REPO + os.pathsep + "/usr/lib/freecad-python3/lib")
    return subprocess.run([sys.executable, "-m", "sizingwb"] + args, cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("args, message", [
    (["mesh", "missing.step"], "input file not found"),
    (["mesh", "{box}", "--size", "1e-9"], "would give at least"),
    (["mesh", "{box}", "--size", "0.01"], "would give at least"),
    (["mesh", "{box}", "--layer", "Edge1:first=0.1"], "exactly one of layers"),
    (["mesh", "{box}", "--layer", "Edge99:first=0.1,layers=2,growth=2"], "does not exist"),
    (["mesh", "{box}", "--size", "-1"], "global_size"),
    (["mesh", "{box}", "-o", "out.xyz"], "output must end in"),   # .vtk is an FE format now
    (["mesh", "{txt}"], "unsupported input type"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, args, message):
    box = tmp_path / "box.brep"
    Part.makeBox(100, 100, 100).exportBrep(str(box))
    txt = tmp_path / "notes.txt"
    txt.write_text("not a model")
    args = [a.format(box=str(box), txt=str(txt)) for a in args]
    proc = run_cli(args, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "out").exists()
    assert sorted(os.listdir(tmp_path)) == ["box.brep", "notes.txt"]


def _broken_face():
    """A plane face whose circle lies off its plane: its loops cannot be built."""
    return Part.Face(Part.Plane(FreeCAD.Vector(0, 0, 50), FreeCAD.Vector(0, 0, 1)),
                     Part.Wire(Part.makeCircle(3, FreeCAD.Vector(0, 0, 0),
                                               FreeCAD.Vector(1, 0, 0))))


def test_broken_face_is_refused_by_name(tmp_path):
    """A broken face stops the run with its name and nothing written,
    unless --skip-broken asks for the rest (reported by name)."""
    box = Part.makeBox(10, 10, 10)
    # Compound.add, not makeCompound([good, broken]): FreeCAD 1.0 (OCCT 7.8)
    # crashes building the element map of a compound that mixes them
    two = Part.Compound([box.Faces[0]])
    two.add(_broken_face())
    two.exportBrep(str(tmp_path / "two.brep"))
    args = ["mesh", str(tmp_path / "two.brep"), "-o", "two.stl", "--size", "2"]
    proc = run_cli(args, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Face2" in proc.stderr and "nothing written" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["two.brep"]
    proc = run_cli(args + ["--skip-broken"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "skipped Face2" in proc.stdout
    rep = json.load(open(tmp_path / "two.json"))
    assert [f[0] for f in rep["field"]["failed"]] == ["Face2"]


def test_only_broken_faces_give_a_clear_error(tmp_path):
    _broken_face().exportBrep(str(tmp_path / "bad.brep"))
    proc = run_cli(["mesh", str(tmp_path / "bad.brep"), "--size", "2", "--skip-broken"],
                   tmp_path)
    assert proc.returncode == 2, proc.stderr
    # the reason names the edge's 3D curve lying off the surface (issue 10's
    # pcurve check; before it, the loop that did not close)
    assert "no face can be meshed" in proc.stderr
    assert "loop" in proc.stderr or "3D curve" in proc.stderr
    assert "Traceback" not in proc.stderr and "RuntimeWarning" not in proc.stderr
    assert sorted(os.listdir(tmp_path)) == ["bad.brep"]


def test_runs_under_freecadcmd(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(
        "import sys\n"
        "sys.path.insert(0, %r)\n"
        "from sizingwb.cli import main\n"
        "code = main(['mesh', '-o', %r, '--size', '4'])\n"
        "open(%r, 'w').write(str(code))\n"
        % (REPO, str(tmp_path / "sample.stl"), str(tmp_path / "code.txt")))
    proc = subprocess.run(["freecadcmd", str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert (tmp_path / "code.txt").read_text() == "0", proc.stdout + proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    rep = json.load(open(tmp_path / "sample.json"))
    assert rep["input"] == "bundled sample part"
    assert rep["watertight"] and rep["euler_characteristic"] == 0   # one through hole


def test_iges_input_ply_output_min_size_and_explicit_report_paths(tmp_path, capsys):
    """IGES in (its faces share no edges, and a cylinder's rims come as
    BSplines beside the disks' circles: sewn on reading, the mesh is
    closed), PLY out, --report and --png where asked, --min-size recorded."""
    path = tmp_path / "part.igs"
    Part.makeCylinder(5, 12).exportIges(str(path))
    out, report, png = tmp_path / "m.ply", tmp_path / "r" / "q.json", tmp_path / "p.png"
    assert main(["mesh", str(path), "-o", str(out), "--size", "2",
                 "--min-size", "1.2", "--report", str(report), "--png", str(png)]) == 0
    rep = json.load(open(report))
    assert rep["parameters"]["min_size"] == 1.2
    assert rep["watertight"] and rep["n_triangles"] > 50
    assert png_size(png) == (1200, 900)
    with open(out, "rb") as f:
        head = f.read(400).split(b"end_header")[0].decode("ascii", "replace")
    assert head.startswith("ply")
    counts = {ln.split()[1]: int(ln.split()[2]) for ln in head.splitlines()
              if ln.startswith("element")}
    assert counts == {"vertex": rep["n_nodes"], "face": rep["n_triangles"]}
    assert sorted(os.listdir(tmp_path)) == ["m.ply", "p.png", "part.igs", "r"]


def test_no_proximity_gives_the_plate_its_slivers_back(tmp_path):
    """A plate 0.4 thick at size 5: by default its side faces' triangles
    keep every angle above 20 degrees; --no-proximity meshes them with the
    size alone (fewer triangles, right triangles of atan(0.4 / 5))."""
    path = tmp_path / "plate.brep"
    Part.makeBox(60, 30, 0.4).exportBrep(str(path))
    reps = {}
    for flag in ([], ["--no-proximity"]):
        report = tmp_path / ("r%d.json" % len(flag))
        assert main(["mesh", str(path), "-o", str(tmp_path / "m.stl"), "--size", "5",
                     "--report", str(report)] + flag) == 0
        reps[bool(flag)] = json.load(open(report))
    on, off = reps[False], reps[True]
    assert on["parameters"]["proximity"] is True and off["parameters"]["proximity"] is False
    assert on["min_angle"]["min"] > 20.0
    assert off["min_angle"]["min"] < 6.0
    assert off["n_triangles"] < on["n_triangles"]
    assert on["watertight"] and off["watertight"]


def test_default_output_goes_to_out_name_stl(tmp_path):
    path = tmp_path / "blk.brep"
    Part.makeBox(10, 10, 10).exportBrep(str(path))
    proc = run_cli(["mesh", str(path), "--size", "3"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert sorted(os.listdir(tmp_path / "out")) == ["blk.json", "blk.png", "blk.stl"]
    back = Mesh.Mesh(str(tmp_path / "out" / "blk.stl"))
    assert back.isSolid() and back.CountFacets == json.load(
        open(tmp_path / "out" / "blk.json"))["n_triangles"]


def test_a_writer_failing_midway_leaves_nothing(tmp_path, monkeypatch, capsys):
    """The PNG writer fails after the mesh was written to its temporary
    file: exit 1 with the reason, and no mesh, report, temporary file or
    output folder is left."""
    import sizingwb.preview

    def broken_png(path, *a, **k):
        with open(path, "wb") as f:
            f.write(b"half a png")
        raise OSError("disk full")

    monkeypatch.setattr(sizingwb.preview, "render_mesh_png", broken_png)
    path = tmp_path / "blk.brep"
    Part.makeBox(10, 10, 10).exportBrep(str(path))
    code = main(["mesh", str(path), "--size", "3", "-o", str(tmp_path / "a" / "b" / "blk.stl")])
    assert code == 1
    assert "disk full" in capsys.readouterr().err
    assert sorted(os.listdir(tmp_path)) == ["blk.brep"]
