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


def test_license_file_is_the_full_lgpl_named_in_package_xml(repo_root):
    lic = _metadata(repo_root).find("p:license", NS)
    path = repo_root / lic.get("file")
    text = path.read_text(encoding="utf-8")
    assert "GNU LESSER GENERAL PUBLIC LICENSE" in text and "Version 2.1, February 1999" in text
    # the whole text, not a notice: it ends with the "How to Apply" appendix
    assert "END OF TERMS AND CONDITIONS" in text and "Ty Coon, President of Vice" in text
    assert len(text) > 25_000


def test_package_xml_has_no_placeholders(repo_root):
    text = (repo_root / "package.xml").read_text(encoding="utf-8")
    for bad in ("example.invalid", "example.com", "example.org", "TODO", "FIXME", "@"):
        assert bad not in text, f"package.xml carries a placeholder: {bad!r}"


def test_pythonmin_is_the_python_the_py38_stage_tests(repo_root):
    """scripts/run_tests.sh py38 byte-compiles everything and runs tests/core
    under Python 3.8; package.xml promises no older Python than that."""
    assert _text(_metadata(repo_root), "pythonmin") == "3.8"
    stages = (repo_root / "scripts" / "run_tests.sh").read_text(encoding="utf-8")
    assert "stage_py38()" in stages and "ALL_STAGES=(lint core core-np2 py38 freecad fc1)" in stages


def test_addon_manager_reads_package_xml(repo_root):
    """The Addon Manager's own reader (FreeCAD 0.21+; FreeCAD 0.20 has only
    the C++ FreeCAD.Metadata, checked above) and its developer-mode rules
    for a workbench."""
    FreeCAD = pytest.importorskip("FreeCAD")
    import sys
    am = os.path.join(FreeCAD.getResourceDir(), "Mod", "AddonManager")
    if not os.path.exists(os.path.join(am, "addonmanager_metadata.py")):
        pytest.skip("this FreeCAD's Addon Manager has no Python metadata reader (0.20)")
    # the reader imports FreeCAD's PySide shim, which lives in Ext/
    extra = [am, os.path.join(FreeCAD.getResourceDir(), "Ext")]
    sys.path[:0] = extra
    try:
        import addonmanager_metadata as amm
    finally:
        for p in extra:
            sys.path.remove(p)
    meta = amm.MetadataReader.from_file(str(repo_root / "package.xml"))
    assert meta.name == "sizingwb" and str(meta.version).strip() == "0.1.0"
    assert str(meta.freecadmin).strip().startswith("0.20") and meta.freecadmax is None
    assert str(meta.pythonmin).strip().startswith("3.8")
    assert [(d.package, d.dependency_type.name) for d in meta.depend] == [("numpy", "python")]
    assert [lic.name for lic in meta.license] == ["LGPL-2.1-or-later"]
    (wb,) = meta.content["workbench"]
    assert wb.classname == "SizingWorkbench" and wb.subdirectory == "./"
    assert (repo_root / wb.subdirectory / wb.icon).is_file()
    assert amm.get_first_supported_freecad_version(meta) <= amm.Version(from_string="0.20")
