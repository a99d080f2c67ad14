"""FreeCAD Part / OpenCASCADE adapters of sizingwb (headless-safe, no Qt).

Turns ``Part.Face`` and ``Part.Shape`` into the plain data and callables that
:mod:`sizingwb.core` consumes (face domains in uv, shared edge meshes). This
file imports no submodule, so importing the package does not load FreeCAD.
"""
