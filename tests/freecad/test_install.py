"""The add-on's files and its installation in FreeCAD's user Mod folder."""

import ast
import os
import xml.etree.ElementTree as ET

import pytest

NS = {"p": "https://wiki.freecad.org/Package_Metadata"}


def _metadata(repo_root):
    return ET.parse(repo_root / "package.xml").getroot()


def _text(node, tag):
    found = node.find(f"p:{tag}", NS)
    assert found is not None, f"<{tag}> missing in package.xml"
    return found.text.strip()


def _class_names(path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}


@pytest.mark.parametrize("name", ["InitGui.py", "Init.py"])
def test_init_files_are_shims(repo_root, name):
    """FreeCAD exec()s these (no __file__, names are loader locals): they must
    define nothing themselves and may only import and register."""
    tree = ast.parse((repo_root / name).read_text(encoding="utf-8"))
    for node in tree.body:
        assert isinstance(node, (ast.Import, ast.ImportFrom, ast.Expr)), (
            f"{name} line {node.lineno}: only imports and calls belong in a shim")


def test_initgui_registers_the_class_named_in_package_xml(repo_root):
    classname = _text(_metadata(repo_root).find("p:content/p:workbench", NS), "classname")
    source = (repo_root / "InitGui.py").read_text(encoding="utf-8")
    assert f"addWorkbench({classname})" in source
    assert classname in _class_names(repo_root / "sizingwb" / "gui" / "workbench.py")


def test_package_xml_metadata(repo_root):
    root = _metadata(repo_root)
    assert _text(root, "name") == "sizingwb"
    assert _text(root, "version") == "0.1.0"
    assert _text(root, "license") == "LGPL-2.1-or-later"
    assert _text(root, "freecadmin") == "0.20"
    assert (repo_root / _text(root, "icon")).is_file()
    python_deps = [d.text.strip() for d in root.findall("p:depend", NS) if d.get("type") == "python"]
    assert "numpy" in python_deps

    workbench = root.find("p:content/p:workbench", NS)
    # FreeCAD 0.20 runs Init.py / InitGui.py from <subdirectory> (default:
    # the workbench's <name>), so it must point at the repository root.
    subdir = repo_root / _text(workbench, "subdirectory")
    assert (subdir / "InitGui.py").is_file() and (subdir / "Init.py").is_file()
    assert (subdir / _text(workbench, "icon")).is_file()


def test_freecad_accepts_package_xml(repo_root):
    FreeCAD = pytest.importorskip("FreeCAD")
    meta = FreeCAD.Metadata(str(repo_root / "package.xml"))
    assert meta.Name == "sizingwb"
    assert meta.supportsCurrentFreeCAD()
    (workbench,) = meta.Content["workbench"]
    assert workbench.Classname == "SizingWorkbench"
    assert workbench.supportsCurrentFreeCAD()


def test_icon_is_a_small_svg_mesh(repo_root):
    path = repo_root / "resources" / "icons" / "sizingwb.svg"
    root = ET.parse(path).getroot()
    assert root.tag == "{http://www.w3.org/2000/svg}svg"
    assert root.get("viewBox")
    polygons = root.findall(".//{http://www.w3.org/2000/svg}polygon")
    assert len(polygons) >= 10  # a graded triangle mesh, not a placeholder
    assert all(len(p.get("points").split()) == 3 for p in polygons)
    assert path.stat().st_size < 10_000


def test_user_mod_link_resolves_to_a_sizingwb_checkout():
    """scripts/setup.sh links a checkout as <user data dir>/Mod/sizingwb.

    Only that it resolves to *a* sizingwb checkout is asserted: several
    clones on one machine re-point the link in turn."""
    FreeCAD = pytest.importorskip("FreeCAD")
    link = os.path.join(FreeCAD.getUserAppDataDir(), "Mod", "sizingwb")
    assert os.path.islink(link), f"{link} is not a symlink: run scripts/setup.sh"
    target = os.path.realpath(link)
    for name in ("InitGui.py", "Init.py", "package.xml"):
        assert os.path.isfile(os.path.join(target, name)), f"{link} -> {target} lacks {name}"
    name = ET.parse(os.path.join(target, "package.xml")).getroot().find("p:name", NS).text
    assert name.strip() == "sizingwb"
