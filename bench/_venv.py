"""Benchmark-only virtualenv for the anchor libraries (bench/.venv).

The anchors the benchmarks compare against (scipy, MetPy, CGAL's Python
bindings) are never dependencies of sizingwb: they live only in
``bench/.venv``, which this module creates on first use and reuses after.
A benchmark script calls :func:`reexec_in_venv` first thing in ``main``; when
it is not already running inside the venv, the script is executed again by the
venv's interpreter with the same arguments, so the anchors and our code share
one process, one numpy (2.x) and the same random data.

Environment knobs:

* ``SIZINGWB_BENCH_PYTHON``: base interpreter used to create the venv
  (default: the first of the running interpreter and ``python3`` on PATH
  that can create virtualenvs with pip).
* ``SIZINGWB_BENCH_NO_VENV=1``: never re-execute (same as ``--no-venv``);
  anchors that are not importable are then reported as unavailable.
"""

import os
import shutil
import subprocess
import sys

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO_ROOT = os.path.dirname(BENCH_DIR)
VENV_DIR = os.path.join(BENCH_DIR, ".venv")
STAMP = os.path.join(VENV_DIR, ".sizingwb-anchors")

# Lower bounds only: the installed versions are recorded in every result.
ANCHORS = ("numpy>=2", "scipy>=1.10", "metpy>=1.5", "cgal>=6.0")

_GUARD = "SIZINGWB_BENCH_IN_VENV"


def venv_python():
    """Path of the venv's interpreter (it may not exist yet)."""
    return os.path.join(VENV_DIR, "bin", "python")


def inside_venv():
    """True when the running interpreter is bench/.venv's."""
    return os.path.realpath(sys.prefix) == os.path.realpath(VENV_DIR)


def add_repo_to_path():
    """Make ``import sizingwb`` load the working tree, not an installed copy."""
    if REPO_ROOT not in sys.path:
        sys.path.insert(0, REPO_ROOT)


def _can_make_venv(python):
    try:
        res = subprocess.run(
            [python, "-c", "import venv, ensurepip"],
            capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


def _base_python():
    env = os.environ.get("SIZINGWB_BENCH_PYTHON")
    if env:
        return env
    for cand in (sys.executable, shutil.which("python3")):
        if cand and _can_make_venv(cand):
            return cand
    raise RuntimeError(
        "no interpreter here can create a virtualenv with pip; set "
        "SIZINGWB_BENCH_PYTHON or install python3-venv")


def _stamp_text():
    return "\n".join(ANCHORS) + "\n"


def ensure_venv(quiet=False):
    """Create bench/.venv with the anchors unless it already holds them.

    Returns the venv's interpreter path. Installation goes through pip from
    PyPI; a failing install raises ``RuntimeError`` with pip's output.
    """
    py = venv_python()
    if os.path.exists(py) and os.path.exists(STAMP):
        with open(STAMP) as fh:
            if fh.read() == _stamp_text():
                return py
    if not os.path.exists(py):
        base = _base_python()
        _log(quiet, f"[bench] creating {VENV_DIR} with {base}")
        subprocess.run([base, "-m", "venv", VENV_DIR], check=True)
    _log(quiet, f"[bench] installing anchors: {' '.join(ANCHORS)}")
    res = subprocess.run(
        [py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
         *ANCHORS],
        capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError("pip install of the anchors failed:\n"
                           + res.stdout + res.stderr)
    with open(STAMP, "w") as fh:
        fh.write(_stamp_text())
    return py


GMSH_VENV_DIR = os.path.join(BENCH_DIR, ".venv-gmsh")
GMSH_PACKAGES = ("gmsh>=4.15", "numpy")
DEBIAN_PYTHON = "/usr/bin/python3"


def ensure_gmsh_venv(quiet=False):
    """(interpreter, note) of an interpreter whose ``import gmsh`` is the anchor.

    First choice: bench/.venv-gmsh with Gmsh from PyPI (``pip install
    gmsh>=4.15 numpy``, created on first use, reused after; a venv apart from
    bench/.venv so the anchors there are not reinstalled).  When pip cannot
    install it (PyPI unreachable), falls back to Debian's ``python3-gmsh``
    under /usr/bin/python3 (Gmsh 4.8) and says so in ``note``; raises
    ``RuntimeError`` when neither works.
    """
    py = os.path.join(GMSH_VENV_DIR, "bin", "python")
    stamp = os.path.join(GMSH_VENV_DIR, ".sizingwb-gmsh")
    want = "\n".join(GMSH_PACKAGES) + "\n"
    if os.path.exists(py) and os.path.exists(stamp):
        with open(stamp) as fh:
            if fh.read() == want:
                return py, "Gmsh from PyPI (bench/.venv-gmsh)"
    err = ""
    try:
        if not os.path.exists(py):
            base = _base_python()
            _log(quiet, f"[bench] creating {GMSH_VENV_DIR} with {base}")
            subprocess.run([base, "-m", "venv", GMSH_VENV_DIR], check=True)
        _log(quiet, f"[bench] installing {' '.join(GMSH_PACKAGES)} from PyPI")
        res = subprocess.run(
            [py, "-m", "pip", "install", "--quiet", "--disable-pip-version-check",
             *GMSH_PACKAGES], capture_output=True, text=True)
        if res.returncode == 0:
            with open(stamp, "w") as fh:
                fh.write(want)
            return py, "Gmsh from PyPI (bench/.venv-gmsh)"
        err = (res.stdout + res.stderr)[-500:]
    except (OSError, RuntimeError, subprocess.CalledProcessError) as exc:
        err = str(exc)
    res = subprocess.run([DEBIAN_PYTHON, "-c", "import gmsh"], capture_output=True)
    if res.returncode == 0:
        return DEBIAN_PYTHON, ("FALLBACK: PyPI's gmsh could not be installed (%s); "
                               "Debian's python3-gmsh used instead" % err.strip()[-200:])
    raise RuntimeError("no Gmsh: pip install gmsh failed (%s) and Debian's "
                       "python3-gmsh is missing" % err)


def reexec_in_venv(script, argv, no_venv=False):
    """Re-run ``script argv`` inside bench/.venv unless already there.

    Returns only when the current process should carry on (already inside
    the venv, or ``no_venv``); otherwise the process image is replaced.
    """
    if (no_venv or inside_venv() or os.environ.get(_GUARD)
            or os.environ.get("SIZINGWB_BENCH_NO_VENV") == "1"):
        return
    py = ensure_venv()
    env = dict(os.environ)
    env[_GUARD] = "1"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(py, [py, os.path.abspath(script), *argv], env)


def package_versions(names):
    """{name: version or None} for the distributions in ``names``."""
    from importlib import metadata
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _log(quiet, msg):
    if not quiet:
        print(msg, file=sys.stderr, flush=True)
