"""Pure Python + numpy geometry kernel of sizingwb.

Robust predicates, the Delaunay background mesh, natural-neighbor and linear
interpolation of the sizing function, sizing sources (boundary layers,
curvature) and the surface triangulator. Nothing in this package imports
FreeCAD or Qt; it runs on numpy 1.24 and 2.x. Submodules are imported
explicitly (``from sizingwb.core import delaunay``); this file imports none.
"""
