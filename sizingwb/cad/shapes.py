"""Small sample shapes built in code (for tests, examples and benchmarks).

All lengths are world units (mm).  Every function returns a new Part.Shape.
"""

from FreeCAD import Vector  # FreeCAD must load before Part
import Part


def plate_with_holes(length=20.0, width=10.0, thickness=2.0, holes=((5.0, 5.0, 1.5),
                                                                     (14.0, 5.0, 2.0))):
    """A box plate with through holes; `holes` are (x, y, radius)."""
    shape = Part.makeBox(length, width, thickness)
    for x, y, r in holes:
        shape = shape.cut(Part.makeCylinder(r, thickness, Vector(x, y, 0.0)))
    return shape


def cylinder(radius=2.0, height=5.0):
    """A solid cylinder along z: one seamed lateral face and two disks."""
    return Part.makeCylinder(radius, height)


def sphere(radius=3.0):
    """A solid sphere: one face with a seam and two poles."""
    return Part.makeSphere(radius)


def cone(radius1=3.0, radius2=0.0, height=5.0):
    """A solid cone (an apex pole when radius2 == 0)."""
    return Part.makeCone(radius1, radius2, height)


def torus(major=5.0, minor=1.0):
    """A solid torus: one face with two seams."""
    return Part.makeTorus(major, minor)


def filleted_box(size=10.0, radius=2.0):
    """A cube with every edge filleted: planes, cylinders, sphere corners."""
    box = Part.makeBox(size, size, size)
    return box.makeFillet(radius, box.Edges)


def bspline_patch(n=4, size=10.0, bump=2.0):
    """A single non-rational BSpline face over [0, size]^2 with a bump."""
    pts = []
    for i in range(n):
        row = []
        for j in range(n):
            x, y = size * i / (n - 1), size * j / (n - 1)
            z = bump if 0 < i < n - 1 and 0 < j < n - 1 else 0.0
            row.append(Vector(x, y, z))
        pts.append(row)
    s = Part.BSplineSurface()
    s.interpolate(pts)
    return s.toShape()
