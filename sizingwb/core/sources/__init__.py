"""Sizing sources: rules that add sizing vertices to a background mesh.

* :mod:`.boundary_layer`: layer and transition vertices (paper, eq. 6-7).
* :mod:`.curvature`: quadtree of normals and the spanning angle (eq. 8-10).
* :mod:`.examples`: the paper's Figure 5 and Figure 9 models, built in code.

Surfaces are plain callables (see :class:`._geometry.Surface`); sizes and
distances are world lengths, positions uv.
"""

from ._geometry import Surface, as_surface, insert_boundary_vertices, plane_surface
from .boundary_layer import (BoundaryLayer, LayerEdge, LayerReport, add_boundary_layers,
                             layer_thickness, plan_boundary_layers, transition_thickness)
from .curvature import (CurvatureReport, add_curvature_vertices, plan_curvature,
                        radius_from_normals, spanning_angle_size)

__all__ = ["Surface", "as_surface", "plane_surface", "insert_boundary_vertices",
           "BoundaryLayer", "LayerEdge", "LayerReport", "add_boundary_layers",
           "plan_boundary_layers", "layer_thickness", "transition_thickness",
           "CurvatureReport", "add_curvature_vertices", "plan_curvature",
           "radius_from_normals", "spanning_angle_size"]
