"""``import sizingwb`` needs only Python and numpy: no FreeCAD, no Qt.

Each check runs in a fresh interpreter whose sys.path holds the checkout but
not FreeCAD's lib folder: Debian's /usr/bin/python3 and, when setup built
them, .venv-np2 (another Python with numpy 2.x) and .venv-py38 (Python 3.8,
numpy 1.24).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]

FREECAD_MODULES = ["FreeCAD", "FreeCADGui", "Part", "PySide", "PySide2", "PySide6"]


def _interpreters(repo_root):
    found = [pytest.param("/usr/bin/python3", id="debian")]
    np2 = repo_root / ".venv-np2" / "bin" / "python"
    found.append(pytest.param(str(np2), id="venv-np2", marks=pytest.mark.skipif(
        not np2.exists(), reason=".venv-np2 absent: run scripts/setup.sh --venv")))
    # Python 3.8 + numpy 1.24 (the 0.20/0.21 Windows bundles), where setup
    # built it: the FreeCAD 1.0 root has no Python 3.8 (its py38 stage runs
    # on this machine only)
    py38 = repo_root / ".venv-py38" / "bin" / "python"
    if py38.exists():
        found.append(pytest.param(str(py38), id="venv-py38"))
    return found


def _run(python, repo_root, code):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(repo_root)
    proc = subprocess.run(
        [python, "-c", code], cwd="/", env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("python", _interpreters(REPO_ROOT))
def test_import_needs_no_freecad(python, repo_root):
    out = _run(python, repo_root, f"""
import json, sys
import sizingwb, sizingwb.core, sizingwb.cad, sizingwb.gui
print(json.dumps({{
    "version": sizingwb.__version__,
    "loaded": [m for m in {FREECAD_MODULES!r} if m in sys.modules],
    "api_loaded": "sizingwb.api" in sys.modules,
    "file": sizingwb.__file__,
}}))
""")
    assert out["loaded"] == []
    assert out["api_loaded"] is False  # the macro API is loaded lazily
    assert out["file"] == str(repo_root / "sizingwb" / "__init__.py")
    assert out["version"].count(".") == 2


def test_lazy_attributes(repo_root):
    out = _run(sys.executable, repo_root, """
import json, sizingwb
try:
    sizingwb.no_such_name
except AttributeError as exc:
    missing = str(exc)
else:
    missing = None
print(json.dumps({"missing": missing, "dir": dir(sizingwb)}))
""")
    assert "no_such_name" in out["missing"]
    for name in ("SizingField", "mesh", "MeshResult", "__version__"):
        assert name in out["dir"]


def test_api_names_come_from_sizingwb_api(repo_root):
    """The package re-exports the macro API's objects (no skip: api.py exists
    since issue 3, and a missing one is a failure)."""
    assert (repo_root / "sizingwb" / "api.py").exists()
    pytest.importorskip("FreeCAD")
    import sizingwb
    import sizingwb.api
    for name in ("SizingField", "mesh", "MeshResult"):
        assert getattr(sizingwb, name) is getattr(sizingwb.api, name)
    # the errors live in sizingwb.errors (below api and mesher) and stay
    # importable from sizingwb.api, the same classes
    import sizingwb.errors
    import sizingwb.mesher
    for name in ("SizingError", "BuildCancelled"):
        assert getattr(sizingwb.api, name) is getattr(sizingwb.errors, name)
        assert getattr(sizingwb.mesher, name) is getattr(sizingwb.errors, name)
    assert issubclass(sizingwb.errors.SizingError, ValueError)
    assert issubclass(sizingwb.errors.BuildCancelled, RuntimeError)
