"""Shared helpers of the FreeCAD-side benchmarks (sizing_field.py, triangulate.py).

These benchmarks run under Debian's ``/usr/bin/python3``, the interpreter that
has FreeCAD (and, for triangulate.py, Debian's ``python3-gmsh``), so that our
code and the anchors share one process.  Nothing here is imported by
``sizingwb``.

Timing: every sample records wall time and this process's CPU time
(``time.process_time``).  The machine is shared (2 cores, other people's
jobs), so CPU time is the default clock for ratios and targets: it is what the
process itself spent, and every timed path is single-threaded (BLAS pinned
to one thread, Gmsh's ``General.NumThreads`` = 1).
"""

import os

# Pin BLAS before numpy loads: stray OpenBLAS threads would steal the second
# core and make CPU time exceed wall time.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import importlib
import platform
import statistics
import sys
import time

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO_ROOT = os.path.dirname(BENCH_DIR)
MODELS_DIR = os.path.normpath(os.path.join(REPO_ROOT, "..", "shared", "models"))
RESULTS_DIR = os.path.join(BENCH_DIR, "results")
FREECAD_LIB = "/usr/lib/freecad-python3/lib"


def setup_paths():
    """Put the working tree first on sys.path (``import sizingwb`` loads it)
    and FreeCAD's library folder last; import FreeCAD then Part (the other
    order crashes FreeCAD 0.20).  Exits with a message when FreeCAD is
    missing (run with ``/usr/bin/python3``)."""
    if REPO_ROOT not in sys.path:
        sys.path.insert(0, REPO_ROOT)
    if os.path.isdir(FREECAD_LIB) and FREECAD_LIB not in sys.path:
        sys.path.append(FREECAD_LIB)
    try:
        importlib.import_module("FreeCAD")
        importlib.import_module("Part")
    except ImportError as exc:
        sys.exit("FreeCAD is not importable from %s (%s); run this benchmark with "
                 "Debian's /usr/bin/python3, which has FreeCAD" % (sys.executable, exc))
    # FreeCAD puts its Mod folders in front; the working tree must win
    if sys.path[0] != REPO_ROOT:
        sys.path.remove(REPO_ROOT)
        sys.path.insert(0, REPO_ROOT)


#: The CAD files the benches read from ../shared/models.
CAD_EXTENSIONS = (".stp", ".step", ".igs", ".iges", ".brep", ".brp")


def model_paths(extensions=(".stp", ".step")):
    """{name: path} of the shared models whose names end in ``extensions``
    (default STEP only; empty when the folder is absent)."""
    if not os.path.isdir(MODELS_DIR):
        return {}
    return {f: os.path.join(MODELS_DIR, f) for f in sorted(os.listdir(MODELS_DIR))
            if f.lower().endswith(extensions)}


def model_files():
    """{name: path} of every STEP, IGES and BREP file in ../shared/models."""
    return model_paths(CAD_EXTENSIONS)


class Sample:
    """One timed run: ``wall`` and ``cpu`` seconds, and the function's result."""

    __slots__ = ("wall", "cpu", "result")

    def __init__(self, wall, cpu, result):
        self.wall, self.cpu, self.result = wall, cpu, result


def timed(fn, *args, **kw):
    """Run ``fn(*args, **kw)`` once; returns a :class:`Sample`."""
    c0, w0 = time.process_time(), time.perf_counter()
    res = fn(*args, **kw)
    return Sample(time.perf_counter() - w0, time.process_time() - c0, res)


class Timing:
    """Median and spread of repeated samples, for one clock."""

    def __init__(self, samples, clock="cpu"):
        self.samples = list(samples)
        self.clock = clock
        vals = [getattr(s, clock) for s in self.samples]
        self.values = vals
        self.median = statistics.median(vals)
        self.min = min(vals)
        self.max = max(vals)
        self.wall = statistics.median([s.wall for s in self.samples])
        self.cpu = statistics.median([s.cpu for s in self.samples])

    @property
    def spread(self):
        """(max - min) / median: a noise indicator."""
        return (self.max - self.min) / self.median if self.median > 0 else 0.0

    @property
    def result(self):
        return self.samples[-1].result

    def fmt(self, scale=1.0, unit="s", digits=3):
        return "%.*g %s [%.*g – %.*g]" % (digits, self.median * scale, unit, digits,
                                          self.min * scale, digits, self.max * scale)


def repeat(fn, repeats, clock="cpu", noisy=0.25, max_extra=2, label=None):
    """Run ``fn()`` ``repeats`` times; when the spread exceeds ``noisy``, run up
    to ``max_extra`` more (the machine is shared).  Returns a :class:`Timing`."""
    samples = [timed(fn) for _ in range(repeats)]
    t = Timing(samples, clock)
    extra = 0
    while t.spread > noisy and extra < max_extra:
        if label:
            print("    (noisy: %s spread %.0f %%, one more run)" % (label, 100 * t.spread),
                  flush=True)
        samples.append(timed(fn))
        extra += 1
        t = Timing(samples, clock)
    return t


def machine_info():
    """A one-line description of the interpreter and machine."""
    try:
        load = "%.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "?"
    return "Python %s on %s, %d CPUs, load average %s" % (
        platform.python_version(), platform.platform(terse=True), os.cpu_count() or 0, load)


def md_table(header, rows):
    """A GitHub markdown table from a header list and rows of cell strings."""
    out = ["| " + " | ".join(header) + " |",
           "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        out.append("| " + " | ".join(str(c) for c in r) + " |")
    return "\n".join(out)


def text_table(header, rows):
    """The same table aligned in plain text for the terminal."""
    cells = [list(map(str, header))] + [[str(c) for c in r] for r in rows]
    w = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in cells]
    lines.insert(1, "  ".join("-" * x for x in w))
    return "\n".join(lines)


def write_result(path, text):
    """Write a results file (folders created); returns the path."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write(text)
    return path


def most_curved_bspline(shape):
    """Index of the BSpline face with the largest max curvature x face size."""
    import numpy as np  # here: this module must load before numpy (BLAS pinning)
    best, best_k = None, -1.0
    for i, f in enumerate(shape.Faces):
        if type(f.Surface).__name__ != "BSplineSurface":
            continue
        u0, u1, v0, v1 = f.ParameterRange
        k = 0.0
        for a in np.linspace(0.1, 0.9, 5):
            for b in np.linspace(0.1, 0.9, 5):
                try:
                    c = f.Surface.curvature(u0 + a * (u1 - u0), v0 + b * (v1 - v0), "Max")
                except Exception:  # a degenerate point: skip it
                    continue
                k = max(k, abs(c))
        k *= f.BoundBox.DiagonalLength
        if k > best_k:
            best, best_k = i, k
    if best is None:
        raise RuntimeError("no BSpline face in the model")
    return best
