"""sizingwb inside the real headless ``freecadcmd``, found through a Mod folder.

Each run uses a private FreeCAD user folder (``fc_user_home``) whose
``Mod/sizingwb`` links this checkout, from an empty working directory: the
package can only be found the way FreeCAD finds an installed workbench.
"""

import os
import shutil
import xml.etree.ElementTree as ET

import pytest

pytestmark = [
    pytest.mark.freecad,
    pytest.mark.skipif(shutil.which("freecadcmd") is None, reason="freecadcmd not installed"),
]

NS = {"p": "https://wiki.freecad.org/Package_Metadata"}


def _package_version(repo_root):
    root = ET.parse(repo_root / "package.xml").getroot()
    return root.find("p:version", NS).text.strip()


BODY = """
import os, sys
import FreeCAD, Part
import sizingwb
import sizingwb.core
import sizingwb.cad

result["guiup"] = bool(FreeCAD.GuiUp)
result["user_dir"] = FreeCAD.getUserAppDataDir()
result["version"] = sizingwb.__version__
result["file"] = os.path.realpath(sizingwb.__file__)
result["core_file"] = os.path.realpath(sizingwb.core.__file__)
result["sys_path"] = [os.path.realpath(p) for p in sys.path if p]

box = Part.makeBox(2.0, 3.0, 5.0)
result["box"] = {"volume": box.Volume, "area": box.Area, "faces": len(box.Faces)}
result["freecad_version"] = FreeCAD.Version()[:3]
"""


def test_package_imports_and_works_in_freecadcmd(run_freecad, fc_user_home, repo_root):
    run = run_freecad(BODY, home=fc_user_home)
    run.assert_clean()
    r = run.result

    assert r["guiup"] is False
    assert r["user_dir"].rstrip("/") == str(fc_user_home)
    # Imported from this checkout, via the Mod link FreeCAD put on sys.path.
    assert r["file"] == str(repo_root / "sizingwb" / "__init__.py")
    assert r["core_file"] == str(repo_root / "sizingwb" / "core" / "__init__.py")
    assert str(repo_root) in r["sys_path"]
    assert r["version"] == _package_version(repo_root)

    # Oracle: a 2 x 3 x 5 box, computed here by hand.
    assert r["box"]["faces"] == 6
    assert r["box"]["volume"] == pytest.approx(2 * 3 * 5)
    assert r["box"]["area"] == pytest.approx(2 * (2 * 3 + 3 * 5 + 2 * 5))


def test_without_mod_link_sizingwb_is_not_found(run_freecad, tmp_path):
    """Negative control: the test above passes only because of the Mod link."""
    empty_home = tmp_path / "empty_home"
    empty_home.mkdir()
    run = run_freecad(
        """
        try:
            import sizingwb
        except ImportError:
            result["found"] = False
        else:
            result["found"] = sizingwb.__file__
        """,
        home=empty_home,
    )
    run.assert_clean()
    assert run.result["found"] is False


def test_script_failure_is_reported(run_freecad, fc_user_home):
    """The harness turns an exception into a non-zero exit and a traceback
    (freecadcmd on its own exits 0 and prints no traceback)."""
    run = run_freecad("raise RuntimeError('deliberate failure')", home=fc_user_home)
    assert run.returncode == 1
    assert run.marker_seen
    assert "RuntimeError: deliberate failure" in run.result["error"]
    assert "Traceback" in run.output


def test_installed_link_is_what_freecadcmd_imports(run_freecad):
    """Through the real user folder (as set up by scripts/setup.sh), not a
    private one: the imported package is the one the Mod link points at."""
    run = run_freecad(
        """
        import os, FreeCAD, sizingwb
        link = os.path.join(FreeCAD.getUserAppDataDir(), "Mod", "sizingwb")
        result["link_target"] = os.path.realpath(link)
        result["file"] = os.path.realpath(sizingwb.__file__)
        """
    )
    run.assert_clean()
    r = run.result
    assert r["file"] == os.path.join(r["link_target"], "sizingwb", "__init__.py")
