"""Iso-lines of the sizing-function overlay, headless (Part and pivy, no GUI):
levels strictly inside each face's range, none on a plateau, smooth lines
from a display triangulation refined where they run; and the linear scale
and per-triangle measures that colour a SizingMesh.
"""

import importlib.util
import math
import os
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _screenshot  # noqa: E402

HAVE_FREECAD = importlib.util.find_spec("FreeCAD") is not None
HAVE_PIVY = importlib.util.find_spec("pivy") is not None
needs_coin = pytest.mark.skipif(not (HAVE_FREECAD and HAVE_PIVY),
                                reason="needs FreeCAD (Part) and pivy")


@needs_coin
def test_face_levels_keep_clear_of_the_ends_of_the_range():
    from sizingwb.gui.overlay import face_levels
    levels = [1.0, 2.0, 5.0, 10.0]
    # a face from 1.0 (a clamp) to 5.0 (the global size): only 2 is inside
    assert face_levels(levels, [1.0, 3.0, 5.0]) == [2.0]
    # 1 % away from an end is round-off, not a crossing worth a line
    assert face_levels(levels, [0.99, 5.05]) == [2.0]
    # 5 % away is a real crossing
    assert face_levels(levels, [0.95, 5.3]) == [1.0, 2.0, 5.0]
    assert face_levels(levels, [5.0, 5.0]) == []             # a plateau
    assert face_levels(levels, []) == []


@pytest.fixture(scope="module")
def plate():
    if not (HAVE_FREECAD and HAVE_PIVY):
        pytest.skip("needs FreeCAD (Part) and pivy")
    importlib.import_module("FreeCAD")  # before Part
    from sizingwb.cad import shapes
    return shapes.plate_with_holes()


class _Clamped:
    """A face sizing whose sizes are a graded field clamped to [lo, hi]
    (plateaus at both clamps, as the global size and the minimum size
    give), duck-typed for build_overlay."""

    def __init__(self, base, fn, lo, hi):
        self._b, self._fn, self._lo, self._hi = base, fn, lo, hi
        self.name, self.face, self.domain, self.ok = base.name, base.face, base.domain, True
        self.background_points = base.background_points
        self.background_triangles = base.background_triangles
        self.background_sizes = base.background_sizes
        self.sources = base.sources

    def sizes_at(self, uv):
        xyz = self.domain.xyz(np.asarray(uv, dtype=float))
        # the clamp carries interpolation-like round-off
        noise = 1.0 + 1e-4 * np.sin(37.0 * xyz[:, 0] + 11.0 * xyz[:, 1])
        return np.clip(self._fn(xyz), self._lo, self._hi) * noise


@needs_coin
def test_overlay_draws_no_iso_line_at_a_clamp(plate):
    """On faces that sit at a clamp over a plateau, no iso-line is drawn at
    the clamp value (it would trace the round-off along the plateau's
    edge); the levels of each face's lines lie inside its sampled range by
    more than 2 %."""
    from sizingwb.gui import overlay
    base = _screenshot.standin_face_sizings(plate, 1.0)
    fn = lambda p: 0.2 * np.exp(0.25 * p[:, 0])         # noqa: E731  0.2 .. 30 along x
    sizings = [_Clamped(b, fn, 0.5, 5.0) for b in base]
    _, info = overlay.build_overlay(sizings, levels=[0.5, 1.0, 2.0, 5.0])
    drawn = 0
    for entry, fs in zip(info["face_levels"], sizings):
        uv = np.vstack([fs.domain.sample_interior(400, rng=0)] + [lp.uv for lp in fs.domain.loops])
        d = fs.sizes_at(uv)
        for k in set(entry.get("lines", [])):
            lv = info["levels"][k]
            drawn += 1
            assert d.min() * 1.02 < lv < d.max() / 1.02, (entry["name"], lv, d.min(), d.max())
    assert drawn > 0
    # the clamp values are on the legend, but no face draws them
    levels_drawn = {info["levels"][k] for e in info["face_levels"] for k in e.get("lines", [])}
    assert 0.5 not in levels_drawn and 5.0 not in levels_drawn
    assert levels_drawn <= {1.0, 2.0}


@needs_coin
def test_refined_iso_lines_follow_the_level_set(plate):
    """A radial size field on the plate's top face: iso-line vertices lie on
    the true circle of their level, much closer after the refinement where
    the lines run than on the plain display mesh."""
    from sizingwb.gui import overlay
    base = _screenshot.standin_face_sizings(plate, 1.0)
    top = [b for b in base if abs(b.face.CenterOfMass.z - 2.0) < 1e-9 and
           abs(b.face.normalAt(0, 0).z) > 0.99][0]
    c = np.array([10.0, 5.0, 2.0])
    fn = lambda p: 0.3 * np.exp(0.5 * np.linalg.norm(p - c, axis=1))  # noqa: E731
    fs = _Clamped(top, fn, 1e-3, 1e3)
    level = 0.3 * math.exp(0.5 * 3.2)                       # the circle r = 3.2
    # build_overlay refines where its lines run (more, shorter segments)
    segs = {}
    for label, iso in (("plain", 0), ("refined", 3000)):
        _, info = overlay.build_overlay([fs], levels=[level], iso_triangles=iso,
                                        iso_length=0.05, max_edge=2.0)
        segs[label] = info["iso_segments"]
    # the same display mesh, plain and refined: distance of the iso-line's
    # points from the true circle
    from sizingwb.cad.display import refine_at_levels
    m, _ = overlay.face_display_mesh(fs, 2e-3, 2.0, 3.0, 0.01, 20000, adaptive=False)
    out = {}
    for label, mesh in (("plain", m),
                        ("refined", refine_at_levels(m, fs.domain, fs.sizes_at, [level], 0.05,
                                                     len(m.triangles) + 20000))):
        polys = overlay.iso_polylines(mesh.xyz, mesh.values, mesh.triangles, [level])
        pts = np.vstack([p for p, _ in polys])
        out[label] = np.abs(np.linalg.norm(pts - c, axis=1) - 3.2).max()
    print("\nmax distance of iso-line points from the circle: plain %.4f, refined %.4f"
          % (out["plain"], out["refined"]))
    assert out["refined"] < 0.25 * out["plain"]
    assert out["refined"] < 0.05
    assert segs["refined"] > 2 * segs["plain"]


@needs_coin
def test_linear_scale_and_mesh_measures():
    from sizingwb.gui.colors import GAMMA_TABLE, LinearScale, colormap
    from sizingwb.gui.viewproviders import facet_size_ratio, gamma_colors
    s = LinearScale(0.0, 60.0)
    assert np.allclose(s.t([0.0, 30.0, 60.0, 90.0]), [0.0, 0.5, 1.0, 1.0])
    assert np.allclose(s.size(s.t([12.0, 45.0])), [12.0, 45.0])
    with pytest.raises(ValueError):
        LinearScale(1.0, 1.0)
    # the legend's gamma table gives the colours the quality dialog states
    g = np.linspace(0.0, 1.0, 41)
    assert np.allclose(colormap(g, GAMMA_TABLE), gamma_colors(g))
    # size ratio: a right triangle with legs 1, target 1 everywhere: the
    # hypotenuse (sqrt 2) is the worst edge; with target 2, the legs (0.5)
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    tri = np.array([[0, 1, 2]])
    assert np.allclose(facet_size_ratio(pts, tri, [1.0, 1.0, 1.0]), [math.sqrt(2.0)])
    assert np.allclose(facet_size_ratio(pts, tri, [2.0, 2.0, 2.0]), [0.5])
