"""The paper's figures, remade with the workbench on real Part faces.

* Figure 5: background mesh and natural-neighbor contours of a contrived
  model with a 1:200 size transition: a 12 x 6 plate with an elliptical hole
  just above the bottom edge; the bottom edge and the hole carry boundary
  layers of five elements with a maximum growth ratio of 2:1.
* Figures 6 and 7: the triangle mesh of that model, and a close-up of the
  opposing layers in the gap.
* Figure 9: background mesh and contours of the sizing function on a curved
  BSpline surface for maximum spanning angles of 15 and 30 degrees.
* Figure 10: the BSpline surface meshed at 15 and 30 degrees.

Every picture goes through the user path: ``SizingField`` on Part faces,
then ``sizingwb.mesh``.  Needs FreeCAD and matplotlib.
"""

import math
import os

import numpy as np

__all__ = ["figure5_model", "figure9_face", "write_figure5", "write_figures6_7",
           "write_figure9", "write_figure10", "write_all"]

FIG5_GLOBAL = 1.0
FIG5_RATIO = 200.0


def figure5_model():
    """(face, layer edges) of the Figure 5 model (mm, z = 0 plane)."""
    import FreeCAD
    import Part
    V = FreeCAD.Vector
    outer = Part.makePolygon([V(0, 0, 0), V(12, 0, 0), V(12, 6, 0), V(0, 6, 0), V(0, 0, 0)])
    ellipse = Part.Ellipse(V(6, 1.7, 0), 3.0, 0.9).toShape()
    face = Part.Face([outer, Part.Wire(ellipse)])
    face.validate()
    bottom = [e for e in face.Edges
              if type(e.Curve).__name__ in ("Line", "LineSegment")
              and abs(e.Vertexes[0].Point.y) < 1e-9 and abs(e.Vertexes[-1].Point.y) < 1e-9]
    hole = [e for e in face.Edges if type(e.Curve).__name__ == "Ellipse"]
    return face, bottom + hole


def figure5_field():
    """The built Figure 5 sizing field (alpha = d_global / 200, 5 layers, 2:1)."""
    import sizingwb
    face, layer_edges = figure5_model()
    field = sizingwb.SizingField(face, global_size=FIG5_GLOBAL)
    field.add_boundary_layer(layer_edges, first_size=FIG5_GLOBAL / FIG5_RATIO,
                             layers=5, growth=2.0)
    return field.build()


def figure9_face(size=10.0, bump=3.0, n=9, degree=3):
    """A cubic BSpline face over [0, size]^2 with a smooth off-centre bump
    (mm), built from an n x n grid of control poles lifted by a Gaussian.
    Poles rather than interpolation: interpolating the Gaussian rings near
    the border (z < 0 there, curvier than the bump), while a BSpline stays
    in the convex hull of its poles."""
    import FreeCAD
    import Part
    poles = []
    for i in range(n):
        row = []
        for j in range(n):
            x, y = size * i / (n - 1), size * j / (n - 1)
            z = bump * math.exp(-((x - 0.45 * size) ** 2 + (y - 0.55 * size) ** 2)
                                / (0.2 * size) ** 2)
            row.append(FreeCAD.Vector(x, y, z))
        poles.append(row)
    inner = n - degree + 1
    knots = [k / (inner - 1) for k in range(inner)]
    mults = [degree + 1] + [1] * (inner - 2) + [degree + 1]
    surface = Part.BSplineSurface()
    surface.buildFromPolesMultsKnots(poles, mults, mults, knots, knots,
                                     False, False, degree, degree)
    return surface.toShape()


def figure9_field(phi):
    import sizingwb
    return sizingwb.SizingField(figure9_face(), global_size=2.5,
                                max_spanning_angle=phi).build()


# ---------------------------------------------------------------- plotting
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _uv_window(face, x0, x1, y0, y1):
    """The uv box of a world-axis box on a planar face (u, v follow x, y)."""
    import FreeCAD
    (u0, v0), (u1, v1) = (face.Surface.parameter(FreeCAD.Vector(x0, y0, 0)),
                          face.Surface.parameter(FreeCAD.Vector(x1, y1, 0)))
    return min(u0, u1), max(u0, u1), min(v0, v1), max(v0, v1)


def _contour_panel(ax, fs, levels, n=300, window=None, mesh_lw=0.3):
    """Background mesh and natural-neighbor contours of one face, in uv."""
    from matplotlib.colors import LogNorm
    from matplotlib.tri import Triangulation
    umin, umax, vmin, vmax = window or fs.background.bounds
    uu, vv = np.meshgrid(np.linspace(umin, umax, n), np.linspace(vmin, vmax, n))
    uv = fs.background.clamp(np.column_stack([uu.ravel(), vv.ravel()]))
    d = fs.sizes_at(uv).reshape(uu.shape)
    inside = fs.domain.inside(uv).reshape(uu.shape)
    d = np.ma.masked_where(~inside, d)
    cs = ax.contourf(uu, vv, d, levels=levels, norm=LogNorm(), cmap="viridis", extend="both")
    ax.contour(uu, vv, d, levels=levels, colors="k", linewidths=0.4)
    p, t = fs.background_points, fs.background_triangles
    ax.triplot(Triangulation(p[:, 0], p[:, 1], t), color="w", lw=mesh_lw, alpha=0.9)
    ax.set_xlim(umin, umax)
    ax.set_ylim(vmin, vmax)
    ax.set_aspect("equal")
    return cs


def _colorbar(fig, cs, levels, ax, label="target size (mm, log scale)"):
    ticks = levels[:: max(1, len(levels) // 6)]
    cb = fig.colorbar(cs, ax=ax, ticks=ticks, shrink=0.85)
    cb.ax.minorticks_off()
    cb.ax.set_yticklabels(["%.3g" % x for x in ticks])
    cb.set_label(label)


def write_figure5(outdir, field=None):
    plt = _plt()
    field = field or figure5_field()
    fs = field.face(0)
    # the top level sits just under d_global: the field equals it over most of
    # the plate, and a level at exactly that value only draws rounding noise
    levels = np.geomspace(FIG5_GLOBAL / FIG5_RATIO, 0.97 * FIG5_GLOBAL, 16)
    fig, axes = plt.subplots(1, 2, figsize=(15, 5.2), gridspec_kw={"width_ratios": [2, 1]})
    cs = _contour_panel(axes[0], fs, levels, n=320)
    axes[0].set_title("Background mesh (%d sizing vertices) with natural-neighbor contours"
                      % len(fs.background))
    _contour_panel(axes[1], fs, levels, n=240, window=_uv_window(fs.face, 4.0, 7.0, 0.0, 1.5),
                   mesh_lw=0.4)
    axes[1].set_title("Close-up of the gap between the opposing layers")
    _colorbar(fig, cs, levels, list(axes))
    counts = {k: int((fs.sources == k).sum()) for k in ("boundary", "layer", "transition")}
    fig.suptitle("Figure 5: 1:200 size transition, boundary layers of 5 elements, growth "
                 "2:1  (vertices: %s)" % ", ".join("%s %d" % kv for kv in counts.items()))
    return _save(fig, outdir, "figure5_boundary_layer_field.png")


def write_figures6_7(outdir, field=None):
    import sizingwb
    plt = _plt()
    field = field or figure5_field()
    result = sizingwb.mesh(field)
    rep = result.quality()
    uv = result.face_uv[0]
    tri = result.stats["faces"][0]["local_triangles"]
    fig, axes = plt.subplots(1, 2, figsize=(15, 5.4), gridspec_kw={"width_ratios": [2, 1]})
    close = _uv_window(field.face(0).face, 5.6, 6.4, 0.0, 0.85)
    for ax, window in ((axes[0], None), (axes[1], close)):
        ax.triplot(uv[:, 0], uv[:, 1], tri, color="k", lw=0.15 if window is None else 0.3)
        if window:
            ax.set_xlim(window[0], window[1])
            ax.set_ylim(window[2] - 0.01, window[3])
        ax.set_aspect("equal")
    axes[0].set_title("Figure 6: boundary-layer mesh with a 1:200 transition, %d triangles"
                      % len(result.triangles))
    axes[1].set_title("Figure 7: close-up of the overlapping layers")
    fig.suptitle("min angle %.1f deg (%.2f %% >= 20), mean gamma %.3f, %.1f %% of edges "
                 "within [0.7, 1.4] x target" % (rep["min_angle"]["min"],
                                                 100 * rep["frac_min_angle_ok"],
                                                 rep["gamma"]["mean"], 100 * rep["frac_size_ok"]))
    return _save(fig, outdir, "figure6_7_boundary_layer_mesh.png"), result


def write_figure9(outdir, fields=None):
    plt = _plt()
    fields = fields or {phi: figure9_field(phi) for phi in (15.0, 30.0)}
    all_sizes = np.concatenate([f.face(0).background_sizes for f in fields.values()])
    levels = np.geomspace(all_sizes.min(), 0.97 * all_sizes.max(), 14)
    fig, axes = plt.subplots(1, len(fields), figsize=(14, 6.2))
    for ax, (phi, field) in zip(np.atleast_1d(axes), sorted(fields.items())):
        fs = field.face(0)
        cs = _contour_panel(ax, fs, levels)
        n_curv = int((fs.sources == "curvature").sum())
        ax.set_title("phi = %g deg: %d sizing vertices (%d from curvature)"
                     % (phi, len(fs.background), n_curv))
        ax.set_xlabel("u")
        ax.set_ylabel("v")
    _colorbar(fig, cs, levels, list(np.atleast_1d(axes)))
    fig.suptitle("Figure 9: background mesh and natural-neighbor contours on a BSpline surface")
    return _save(fig, outdir, "figure9_curvature_field.png")


def write_figure10(outdir, fields=None):
    import sizingwb
    from .preview import rasterize, view_matrix
    plt = _plt()
    fields = fields or {phi: figure9_field(phi) for phi in (15.0, 30.0)}
    fig, axes = plt.subplots(1, len(fields), figsize=(14, 6))
    R = view_matrix(-55.0, 35.0)
    for ax, (phi, field) in zip(np.atleast_1d(axes), sorted(fields.items())):
        result = sizingwb.mesh(field)
        rep = result.quality()
        ids, facing = rasterize(result.points, result.triangles, 640, 480, R, two_sided=True)
        img = np.ones((480, 640, 3))
        hit = ids >= 0
        shade = 0.35 + 0.6 * np.abs(facing)
        img[hit] = np.array([0.55, 0.7, 0.9])[None, :] * shade[ids[hit]][:, None]
        edge = np.zeros_like(hit)
        edge[:, 1:] |= ids[:, 1:] != ids[:, :-1]
        edge[1:, :] |= ids[1:, :] != ids[:-1, :]
        img[edge & hit] *= 0.45
        ax.imshow(img)
        ax.axis("off")
        ax.set_title("phi = %g deg: %d triangles, chordal dev. max %.3g mm"
                     % (phi, len(result.triangles), rep["chordal"]["max"]))
    fig.suptitle("Figure 10: the BSpline surface meshed with two maximum spanning angles")
    return _save(fig, outdir, "figure10_curvature_meshes.png")


def _save(fig, outdir, name):
    os.makedirs(outdir, exist_ok=True)
    path = os.path.join(outdir, name)
    fig.savefig(path, dpi=110)
    _plt().close(fig)
    return path


def write_all(outdir):
    """Write every figure into outdir; returns the paths."""
    f5 = figure5_field()
    f9 = {phi: figure9_field(phi) for phi in (15.0, 30.0)}
    paths = [write_figure5(outdir, f5), write_figures6_7(outdir, f5)[0],
             write_figure9(outdir, f9), write_figure10(outdir, f9)]
    return paths
