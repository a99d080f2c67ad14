"""The bundled sample part, made by the project's own code (no external file).

A 80 x 50 x 20 mm block with filleted vertical edges (fillet faces), a
through hole (a cylinder), and a lofted boss whose side is a periodic
BSpline surface closed by a plane: planes, cylinders, fillets and a BSpline
face, the mix a real part has.
"""

import importlib
import math

importlib.import_module("FreeCAD")
Part = importlib.import_module("Part")

__all__ = ["sample_part", "SAMPLE_NAME"]

SAMPLE_NAME = "sample_part"


def _closed_spline(cx, cy, rx, ry, z, wobble=0.0, n=7):
    from FreeCAD import Vector
    pts = [Vector(cx + rx * math.cos(2 * math.pi * k / n) * (1 + wobble * math.cos(6 * math.pi * k / n)),
                  cy + ry * math.sin(2 * math.pi * k / n), z) for k in range(n)]
    curve = Part.BSplineCurve()
    curve.interpolate(pts, PeriodicFlag=True)
    return Part.Wire(curve.toShape())


def sample_part():
    """The sample solid (a Part.Solid, mm): 13 faces, valid, closed."""
    from FreeCAD import Vector
    block = Part.makeBox(80, 50, 20)
    vertical = [e for e in block.Edges
                if abs(e.Vertexes[0].Point.z - e.Vertexes[1].Point.z) > 1]
    block = block.makeFillet(6, vertical)
    block = block.cut(Part.makeCylinder(8, 40, Vector(22, 25, -10)))
    boss = Part.makeLoft([_closed_spline(56, 25, 14, 12, 20, wobble=0.12),
                          _closed_spline(58, 26, 7, 6, 34)], True, False)
    solid = block.fuse(boss).removeSplitter()
    if not solid.isValid() or len(solid.Solids) != 1:
        raise RuntimeError("the sample part did not build as one valid solid")
    return solid.Solids[0]
