"""Set-up for tests/app: the document objects under /usr/bin/python3 with
FreeCAD's modules (in-process tests) and inside ``freecadcmd`` (round trips).

Skips the folder's in-process tests with a clear reason when FreeCAD cannot
be imported. Importing FreeCAD puts every user Mod folder on sys.path, where a
Mod/sizingwb link to another checkout could shadow this one, so this
checkout goes first afterwards.
"""

import importlib
import importlib.util
import os
import sys

import pytest

FREECAD_LIB = "/usr/lib/freecad-python3/lib"
_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

if importlib.util.find_spec("FreeCAD") is None and os.path.isdir(FREECAD_LIB):
    sys.path.append(FREECAD_LIB)

HAVE_FREECAD = importlib.util.find_spec("FreeCAD") is not None

if HAVE_FREECAD:
    importlib.import_module("FreeCAD")
    if _REPO in sys.path:
        sys.path.remove(_REPO)
    sys.path.insert(0, _REPO)


@pytest.fixture
def doc():
    """A fresh document with ``Box`` (Part::Box 20 x 10 x 5 mm, recomputed);
    closed after the test."""
    if not HAVE_FREECAD:
        pytest.skip("FreeCAD is not importable (run under /usr/bin/python3 with %s)"
                    % FREECAD_LIB)
    import FreeCAD
    d = FreeCAD.newDocument("sizingwb_app_test")
    box = d.addObject("Part::Box", "Box")
    box.Length, box.Width, box.Height = 20.0, 10.0, 5.0
    d.recompute()
    name = d.Name
    yield d
    if name in FreeCAD.listDocuments():
        FreeCAD.closeDocument(name)
