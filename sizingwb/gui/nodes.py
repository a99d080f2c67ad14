"""Small Coin3D (pivy) node builders shared by the overlay, the legend and
the view providers.

Each function returns one new node with its fields set (``add_colors``
appends two); none names a node, so callers keep their own names.
"""

import numpy as np
from pivy import coin

__all__ = ["f32", "light_model", "unpickable", "base_color", "coordinates", "add_colors",
           "line_set", "indexed_triangles"]


def f32(a):
    """`a` as a contiguous float32 array (what pivy's setValues reads fast)."""
    return np.ascontiguousarray(a, dtype=np.float32)


def light_model(lit=False):
    """An ``SoLightModel``: PHONG shading when `lit`, else BASE_COLOR
    (colours drawn as they are)."""
    model = coin.SoLightModel()
    model.model = coin.SoLightModel.PHONG if lit else coin.SoLightModel.BASE_COLOR
    return model


def unpickable():
    """An ``SoPickStyle`` that makes what follows it unpickable."""
    pick = coin.SoPickStyle()
    pick.style = coin.SoPickStyle.UNPICKABLE
    return pick


def base_color(rgb):
    """An ``SoBaseColor`` of one RGB colour (components in [0, 1])."""
    col = coin.SoBaseColor()
    col.rgb = tuple(float(c) for c in rgb)
    return col


def coordinates(points):
    """An ``SoCoordinate3`` holding `points` (k, 3)."""
    coords = coin.SoCoordinate3()
    pts = f32(points)
    coords.point.setValues(0, len(pts), pts)
    return coords


def add_colors(sep, colors, binding):
    """Append to `sep` an ``SoMaterial`` with diffuse `colors` (k, 3) and an
    ``SoMaterialBinding`` of value `binding` (e.g.
    ``coin.SoMaterialBinding.PER_VERTEX_INDEXED``)."""
    mat = coin.SoMaterial()
    mat.diffuseColor.setValues(0, len(colors), f32(colors))
    sep.addChild(mat)
    mb = coin.SoMaterialBinding()
    mb.value = binding
    sep.addChild(mb)


def line_set(counts):
    """An ``SoLineSet`` of polylines with `counts` vertices each."""
    ls = coin.SoLineSet()
    ls.numVertices.setValues(0, len(counts), list(counts))
    return ls


def indexed_triangles(triangles):
    """An ``SoIndexedFaceSet`` of `triangles` (m, 3) vertex indices."""
    faces = coin.SoIndexedFaceSet()
    idx = np.empty((len(triangles), 4), dtype=np.int32)
    idx[:, :3] = triangles
    idx[:, 3] = -1
    faces.coordIndex.setValues(0, idx.size, idx.ravel().tolist())
    return faces
