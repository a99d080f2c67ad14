"""Set-up for tests/cad: headless FreeCAD (Part) under /usr/bin/python3.

The root conftest puts FreeCAD's lib folder on sys.path; this one adds it
again if needed and skips the whole folder with a clear reason when FreeCAD
still cannot be imported.
"""

import importlib
import importlib.util
import os
import sys

import pytest

FREECAD_LIB = "/usr/lib/freecad-python3/lib"

if importlib.util.find_spec("FreeCAD") is None and os.path.isdir(FREECAD_LIB):
    sys.path.append(FREECAD_LIB)

HAVE_FREECAD = importlib.util.find_spec("FreeCAD") is not None

if not HAVE_FREECAD:
    collect_ignore_glob = ["test_*.py"]
else:
    # Importing FreeCAD prepends every user Mod folder to sys.path; a
    # Mod/sizingwb link to another checkout would then shadow this one.
    # Load FreeCAD now, then put this checkout first and import it.
    importlib.import_module("FreeCAD")
    _REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    if "sizingwb" in sys.modules and not os.path.abspath(
            sys.modules["sizingwb"].__file__).startswith(_REPO + os.sep):
        raise RuntimeError("sizingwb was imported from %s, not from this checkout %s"
                           % (sys.modules["sizingwb"].__file__, _REPO))
    sys.path.insert(0, _REPO)
    _pkg = importlib.import_module("sizingwb")
    assert os.path.abspath(_pkg.__file__).startswith(_REPO + os.sep), _pkg.__file__


def pytest_report_header(config):
    if not HAVE_FREECAD:
        return "tests/cad skipped: FreeCAD is not importable (run under /usr/bin/python3 " \
               "with %s present)" % FREECAD_LIB
    return None


@pytest.fixture(scope="session")
def fc():
    """The FreeCAD and Part modules (skips when they cannot be imported)."""
    FreeCAD = pytest.importorskip("FreeCAD", reason="FreeCAD is not importable")
    Part = pytest.importorskip("Part", reason="FreeCAD's Part module is not importable")
    return FreeCAD, Part


@pytest.fixture(scope="session")
def sample_shapes(fc):
    """Named solids built in code: plate with holes, cylinder, sphere, cone,
    frustum, torus, box, filleted box, and placed/mirrored copies."""
    FreeCAD, Part = fc
    from sizingwb.cad import shapes
    out = {
        "plate": shapes.plate_with_holes(),
        "box": Part.makeBox(10, 7, 5),
        "cylinder": shapes.cylinder(),
        "sphere": shapes.sphere(),
        "cone": shapes.cone(),
        "frustum": shapes.cone(3.0, 1.0, 4.0),
        "torus": shapes.torus(),
        "filleted_box": shapes.filleted_box(),
    }
    pl = FreeCAD.Placement(FreeCAD.Vector(3, -2, 7),
                           FreeCAD.Rotation(FreeCAD.Vector(1, 2, 3), 37))
    for name in ("cylinder", "sphere", "cone", "torus"):
        s = out[name].copy()
        s.Placement = pl
        out[name + "_placed"] = s
        out[name + "_mirrored"] = out[name].mirror(FreeCAD.Vector(1, 1, 0),
                                                   FreeCAD.Vector(1, 0.3, 0.2))
    return out


@pytest.fixture(scope="session")
def seam_pole_shapes(fc):
    """Booleans from the fuzz suite (bench/fuzz.py) that hit seams and poles:

    * "torus_cut" / "torus_fused": a torus (R 5, r 2, axis z) cut by or fused
      with a sphere (r 1) across its u seam (the meridian at u = 0): the
      v-seam circle stays whole and meets the cut u seam only at the seams'
      corner vertex, which the torus face's outer loop passes four times
      (fuzz seeds 97, 318, 340, 495, 559, 656, 865, 898);
    * "sphere_cone": fuzz seed 426, a sphere fused with a cone whose
      intersection curve crosses the sphere's seam 0.0011 from its pole.
    """
    FreeCAD, Part = fc
    V = FreeCAD.Vector
    out = {}
    for name, op in (("torus_cut", "cut"), ("torus_fused", "fuse")):
        res = getattr(Part.makeTorus(5, 2), op)(Part.makeSphere(1, V(5, 0, 2)))
        out[name] = res.Solids[0]
    sphere = Part.makeSphere(4.163864427027411, V(-3.399347772580561, -3.9589509478495764,
                                                  -1.4268007740533917))
    cone = Part.makeCone(3.0993708745742268, 1.180336236273126, 7.8029925484835205,
                         V(-1.8251108579078181, -3.308226631150691, 2.5643560650320127),
                         V(0.3928301591662812, -0.8727632948671611, 0.28977352740029766))
    out["sphere_cone"] = sphere.fuse(cone).Solids[0]
    for name, s in out.items():
        assert s.isValid() and len(s.Solids) == 1, name
    return out
