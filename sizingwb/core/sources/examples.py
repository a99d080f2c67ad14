"""The paper's example models, built in code (for figures, demos and tests).

* Figure 5: a contrived 2D model with a 1:200 size transition; boundary
  layers of five elements through the layer and a maximum growth ratio of
  2:1.  Ours: a 12 x 6 channel (d_global = 1) with an elliptical hole 0.8
  above the bottom wall; the bottom wall and the hole carry the layers
  (alpha = d_global / 200), so the two layers oppose each other in the gap
  and the transition is cut back there.
* Figure 9: a "simple parametric surface": a smooth bump on a unit patch
  with a non-uniform (BSpline-like) parametrisation, sized by a maximum
  spanning angle phi.

Lengths are model units; sizes are world lengths.
"""

from dataclasses import dataclass

import numpy as np

from ..background import BackgroundMesh
from ._geometry import Surface, insert_boundary_vertices, plane_surface
from .boundary_layer import BoundaryLayer, LayerEdge, add_boundary_layers
from .curvature import add_curvature_vertices

__all__ = ["Figure5Model", "paper_figure5_model", "figure5_background",
           "paper_figure9_surface", "figure9_background"]


@dataclass
class Figure5Model:
    """A planar face: uv = world.  ``loops[0]`` the outer rectangle
    (counter-clockwise), ``loops[1]`` the hole (clockwise)."""
    surface: Surface
    loops: list
    layer_edges: list
    layer: BoundaryLayer
    d_global: float
    bounds: tuple


def _polyline(points, spacing):
    """Resample the closed-or-open polyline ``points`` at about ``spacing``
    (arc length), endpoints kept; returns the nodes without the last one."""
    p = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(1, int(round(s[-1] / spacing)))
    t = np.linspace(0.0, s[-1], n + 1)[:-1]
    return np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])


def paper_figure5_model(d_global=1.0, ratio=200.0, layers=5, growth=2.0,
                        width=12.0, height=6.0, gap=0.8):
    """The Figure 5 boundary-layer model (see the module docstring).

    The layer edges are discretised at alpha = d_global / ratio, the other
    walls at d_global.  Returns a :class:`Figure5Model`.
    """
    alpha = d_global / ratio
    a, b = 0.25 * width, 0.15 * height
    cx, cy = 0.5 * width, gap + b
    bottom = _polyline([(0.0, 0.0), (width, 0.0)], alpha)
    rest = _polyline([(width, 0.0), (width, height), (0.0, height), (0.0, 0.0)], d_global)
    outer = np.concatenate([bottom, rest])
    theta = np.linspace(0.0, -2.0 * np.pi, 20001)   # clockwise: a hole
    ellipse = np.column_stack([cx + a * np.cos(theta), cy + b * np.sin(theta)])
    hole = _polyline(ellipse, alpha)
    layer = BoundaryLayer(alpha, layers=layers, growth=growth)
    edges = [LayerEdge(0, range(len(bottom)), layer), LayerEdge(1, None, layer)]
    return Figure5Model(plane_surface(), [outer, hole], edges, layer, float(d_global),
                        (0.0, width, 0.0, height))


def figure5_background(model=None, epsilon=0.05, return_report=False, **kw):
    """The Figure 5 background mesh: boundary vertices, then boundary layers.

    ``kw`` go to :func:`paper_figure5_model` when ``model`` is None.
    Returns the BackgroundMesh (and the LayerReport with ``return_report``).
    """
    model = paper_figure5_model(**kw) if model is None else model
    bg = BackgroundMesh(model.bounds)
    insert_boundary_vertices(bg, model.surface, model.loops)
    report = add_boundary_layers(bg, model.surface, model.loops, model.layer_edges,
                                 d_global=model.d_global, epsilon=epsilon)
    return (bg, report) if return_report else bg


def paper_figure9_surface(height=0.3, width=0.22):
    """A bump on the unit uv patch with a non-uniform parametrisation.

    x = u + 0.15 sin(pi u), y = v + 0.1 sin(pi v) (stretched in the middle),
    z = height * exp(-((x - xc)^2 + (y - yc)^2) / width^2), the bump centred
    at uv (0.45, 0.55).  Returns a Surface; bounds are (0, 1, 0, 1).
    """
    pi = np.pi
    xc, yc = 0.45 + 0.15 * np.sin(pi * 0.45), 0.55 + 0.1 * np.sin(pi * 0.55)

    def parts(uv):
        uv = np.asarray(uv, dtype=float)
        u, v = uv[:, 0], uv[:, 1]
        x, y = u + 0.15 * np.sin(pi * u), v + 0.1 * np.sin(pi * v)
        dx, dy = 1 + 0.15 * pi * np.cos(pi * u), 1 + 0.1 * pi * np.cos(pi * v)
        z = height * np.exp(-((x - xc) ** 2 + (y - yc) ** 2) / width ** 2)
        zx, zy = -2 * (x - xc) / width ** 2 * z, -2 * (y - yc) / width ** 2 * z
        zero = np.zeros(len(u))
        p = np.column_stack([x, y, z])
        xu = np.column_stack([dx, zero, zx * dx])
        xv = np.column_stack([zero, dy, zy * dy])
        return p, xu, xv

    def xyz(uv):
        return parts(uv)[0]

    def normal(uv):
        _, a, b = parts(uv)
        n = np.cross(a, b)
        return n / np.linalg.norm(n, axis=1)[:, None]

    def metric(uv):
        _, a, b = parts(uv)
        return np.column_stack([(a * a).sum(1), (a * b).sum(1), (b * b).sum(1)])

    return Surface(xyz, normal, metric)


def figure9_background(phi_deg=15.0, divisions=16, epsilon=0.05, return_report=False,
                       **kw):
    """The Figure 9 background mesh: boundary vertices (``divisions`` per
    side, uniform in uv), then curvature vertices for the spanning angle
    ``phi_deg``.  ``kw`` go to :func:`add_curvature_vertices` (min_size,
    max_depth, grid).  Returns the BackgroundMesh (and the CurvatureReport)."""
    surface = paper_figure9_surface()
    t = np.linspace(0.0, 1.0, divisions + 1)[:-1]
    one, zero = np.ones(divisions), np.zeros(divisions)
    loop = np.concatenate([np.column_stack([t, zero]), np.column_stack([one, t]),
                           np.column_stack([1 - t, one]), np.column_stack([zero, 1 - t])])
    bg = BackgroundMesh((0.0, 1.0, 0.0, 1.0))
    insert_boundary_vertices(bg, surface, [loop])
    report = add_curvature_vertices(bg, surface, phi_deg, epsilon=epsilon, **kw)
    return (bg, report) if return_report else bg
