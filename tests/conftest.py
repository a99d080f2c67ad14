"""Shared pytest set-up for every test folder.

* Under Debian's ``/usr/bin/python3`` FreeCAD's modules live in
  ``/usr/lib/freecad-python3/lib``; that folder is appended to ``sys.path``
  when FreeCAD is not importable otherwise (nothing is imported here). In a
  virtualenv (``.venv-np2``) it is never added: tests/core must run without
  FreeCAD.
* Outside tests/core, FreeCAD is imported before the first test module, so
  an ``import Part`` that comes first cannot crash the interpreter.
* When only tests/core is collected, every core test fails if FreeCAD, Part
  or Qt got imported: ``sizingwb.core`` must stay pure Python + numpy.
* Fixtures: ``repo_root``, ``shared_models_dir`` (skips when ../shared/models
  is absent), ``fc_user_home`` (a private FreeCAD user folder whose Mod folder
  links this checkout) and ``run_freecad`` (runs a script inside
  ``freecadcmd`` or the Xvfb GUI and returns its JSON result).

Only the standard library and pytest are imported at module level, so this
file loads in any interpreter.
"""

import fnmatch
import importlib.util
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
FREECAD_LIB = "/usr/lib/freecad-python3/lib"
FREECAD_MODULES = ("FreeCAD", "FreeCADGui", "Part", "Mesh", "PySide", "PySide2", "PySide6")


def _add_freecad_to_path():
    in_venv = sys.prefix != sys.base_prefix
    if in_venv or sys.base_prefix != "/usr" or not os.path.isdir(FREECAD_LIB):
        return
    if importlib.util.find_spec("FreeCAD") is None and FREECAD_LIB not in sys.path:
        sys.path.append(FREECAD_LIB)


_add_freecad_to_path()


def _is_test_module(file_path, config):
    """True for a file pytest collects as a test module (``python_files``).
    pytest 8 also offers the plain files of every folder on the way to the
    given paths (``tests/conftest.py`` when only tests/core is asked for);
    those must not pull in FreeCAD."""
    return file_path.suffix == ".py" and any(
        fnmatch.fnmatch(file_path.name, pat) for pat in config.getini("python_files"))


def pytest_collect_file(file_path, parent):
    """Import FreeCAD before any test module outside tests/core is imported:
    on 0.20, ``import Part`` before ``import FreeCAD`` kills the interpreter
    with a segmentation fault."""
    if "FreeCAD" in sys.modules or not _is_test_module(file_path, parent.config):
        return None
    try:
        Path(file_path).resolve().relative_to(REPO_ROOT / "tests" / "core")
    except ValueError:
        if importlib.util.find_spec("FreeCAD") is not None:
            importlib.import_module("FreeCAD")
            _pin_checkout()
    return None


def _pin_checkout():
    """Importing FreeCAD puts every user Mod folder first on sys.path; a
    Mod/sizingwb link to another checkout (a CI clone, say) would then shadow
    this one.  Put this checkout first again and drop any sizingwb imported
    from elsewhere."""
    root = str(REPO_ROOT)
    if sys.path[:1] != [root]:
        sys.path.insert(0, root)
    mod = sys.modules.get("sizingwb")
    if mod is not None and not os.path.abspath(mod.__file__).startswith(root + os.sep):
        for name in [m for m in sys.modules if m == "sizingwb" or m.startswith("sizingwb.")]:
            del sys.modules[name]


# --- tests/core never loads FreeCAD or Qt -----------------------------------

_ONLY_CORE = pytest.StashKey[bool]()


def _is_core_item(item):
    try:
        Path(str(item.path)).resolve().relative_to(REPO_ROOT / "tests" / "core")
    except ValueError:
        return False
    return True


def _freecad_modules_loaded():
    return {m for m in FREECAD_MODULES if m in sys.modules}


def pytest_collection_modifyitems(session, config, items):
    # With other folders in the same run their imports would be blamed on core.
    only_core = bool(items) and all(_is_core_item(i) for i in items)
    config.stash[_ONLY_CORE] = only_core
    if only_core and _freecad_modules_loaded():
        raise pytest.UsageError(
            "sizingwb.core layering: collecting tests/core imported "
            + ", ".join(sorted(_freecad_modules_loaded())))


@pytest.fixture(autouse=True)
def _core_stays_free_of_freecad(request):
    before = _freecad_modules_loaded()
    yield
    if request.config.stash.get(_ONLY_CORE, False) and _is_core_item(request.node):
        loaded = _freecad_modules_loaded() - before
        if loaded:
            pytest.fail(f"sizingwb.core layering: this test imported {', '.join(sorted(loaded))}")


# --- fixtures ---------------------------------------------------------------

@pytest.fixture(scope="session")
def repo_root():
    """Absolute path of this checkout (the folder holding InitGui.py)."""
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_models_dir():
    """``../shared/models`` beside the checkout (public STEP files); skips if absent."""
    path = (REPO_ROOT.parent / "shared" / "models").resolve()
    if not path.is_dir():
        pytest.skip(f"public models folder {path} is absent (it sits beside the repository)")
    return path


@pytest.fixture
def fc_user_home(tmp_path):
    """A private FreeCAD user folder (for ``FREECAD_USER_HOME``) whose
    ``Mod/sizingwb`` links this checkout, so a test loads exactly this code
    and never touches (or races on) the real user's settings."""
    home = tmp_path / "fc_home"
    (home / "Mod").mkdir(parents=True)
    (home / "Mod" / "sizingwb").symlink_to(REPO_ROOT, target_is_directory=True)
    return home


class FreeCADRun:
    """Outcome of :func:`run_freecad`: exit code, combined output, JSON result."""

    def __init__(self, returncode, output, result, marker_seen):
        self.returncode = returncode
        self.output = output
        self.result = result
        self.marker_seen = marker_seen

    def assert_clean(self):
        """The script finished, printed its marker and nothing looks like a failure."""
        assert self.returncode == 0, f"exit code {self.returncode}\n{self.output}"
        assert self.marker_seen, f"marker missing\n{self.output}"
        for bad in ("Traceback", "During initialization the error", "Exception while processing"):
            assert bad not in self.output, f"{bad!r} in output\n{self.output}"
        assert "error" not in self.result, self.result["error"]


_MARKER = "SIZINGWB_SCRIPT_DONE"

# The harness runs the test's body with a dict `result` to fill in, then
# writes it as JSON. freecadcmd swallows a script's exception (exit code 0,
# no traceback), and the GUI never quits by itself, hence the explicit exits.
_HARNESS = textwrap.dedent('''\
    import json, os, sys, traceback
    result = {}
    status = 0
    try:
        with open(BODY, encoding="utf-8") as f:
            exec(compile(f.read(), BODY, "exec"), {"result": result, "__name__": "__sizingwb_test__"})
    except BaseException:
        result["error"] = traceback.format_exc()
        status = 1
    with open(RESULT, "w", encoding="utf-8") as f:
        json.dump(result, f, default=repr)
    # os.write: the GUI redirects sys.stdout to its report view.
    sys.stdout.flush()
    os.write(1, (result.get("error", "") + MARKER + "\\n").encode())
    if GUI:
        os._exit(status)
    sys.exit(status)
    ''')


@pytest.fixture
def run_freecad(tmp_path):
    """``run_freecad(body, home=None, gui=False, timeout=120) -> FreeCADRun``.

    Writes ``body`` (Python source that fills a dict named ``result``) to a
    file and runs it in ``freecadcmd`` or, with ``gui=True``, in the FreeCAD
    GUI under ``xvfb-run -a``. ``home`` becomes ``FREECAD_USER_HOME`` (None:
    the real user folder). The working directory is an empty temp folder, so
    the checkout is not importable through the current directory.
    """
    counter = [0]

    def run(body, home=None, gui=False, timeout=120):
        counter[0] += 1
        work = tmp_path / f"run{counter[0]}"
        work.mkdir()
        body_path = work / "body.py"
        result_path = work / "result.json"
        script = work / "script.py"
        body_path.write_text(textwrap.dedent(body), encoding="utf-8")
        script.write_text(
            f"BODY = {str(body_path)!r}\nRESULT = {str(result_path)!r}\n"
            f"MARKER = {_MARKER!r}\nGUI = {bool(gui)!r}\n" + _HARNESS,
            encoding="utf-8",
        )
        env = dict(os.environ)
        env.pop("PYTHONPATH", None)
        if home is not None:
            env["FREECAD_USER_HOME"] = str(home)
        if gui:
            env["QTWEBENGINE_DISABLE_SANDBOX"] = "1"
            env.setdefault("XDG_RUNTIME_DIR", str(work))
            # SIZINGWB_XVFB_SERVERNUM: where `-a` starts looking for a free
            # display (the FreeCAD 1.0 root shares Xvfb's abstract sockets
            # with the host, but not its lock files)
            cmd = ["xvfb-run", "-a", "-n", os.environ.get("SIZINGWB_XVFB_SERVERNUM", "99"),
                   "freecad", str(script)]
        else:
            cmd = ["freecadcmd", str(script)]
        for attempt in range(3):
            proc = subprocess.Popen(
                cmd, cwd=work, env=env, stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
            )
            try:
                out, _ = proc.communicate(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                out, _ = proc.communicate()
                pytest.fail(f"{' '.join(cmd)} timed out after {timeout} s\n{out.decode(errors='replace')}")
            output = out.decode(errors="replace")
            # `xvfb-run -a` can lose the race for a display number to another run.
            if not (gui and "Xvfb failed to start" in output):
                break
        result = {}
        if result_path.exists():
            result = json.loads(result_path.read_text(encoding="utf-8"))
        return FreeCADRun(proc.returncode, output, result, _MARKER in output)

    return run
