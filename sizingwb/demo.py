"""The bundled 2D demonstration: the paper's Figure 1 situation.

A plate with a hole whose boundary is divided finely along the bottom edge and
around the hole and coarsely along the top.  Only the boundary nodes (plus the
four corner nodes) are tessellated, so the background mesh is full of long,
skinny triangles.  The sizing function is drawn with linear interpolation
(equation 1) and with natural-neighbor interpolation (equations 3-4) side by
side, together with the size along a horizontal cut: linear interpolation
shows kinks and abrupt changes at triangle edges, natural neighbor does not.

Run ``python -m sizingwb.demo [OUTDIR]`` (default ``out/demo``).  Needs
matplotlib (it comes with FreeCAD); the core itself does not.
"""

import math
import os
import sys

import numpy as np

from .core.background import BackgroundMesh

__all__ = ["plate_with_hole", "figure1_background", "write_figure1", "main"]


def _graded_edge(p0, p1, h0, h1):
    """Nodes from p0 to p1 (excluded) whose spacing grades from h0 to h1."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = float(np.linalg.norm(p1 - p0))
    # spacing h(s) = h0 + (h1 - h0) s / L; node count from the integral of 1/h
    if abs(h1 - h0) < 1e-12:
        total = length / h0
        frac = lambda k, n: k / n  # noqa: E731
    else:
        total = length * math.log(h1 / h0) / (h1 - h0)
        def frac(k, n):
            # invert integral_0^s ds / h(s) = k/n * total
            g = (h1 - h0) / length
            return (h0 * (math.exp(g * k / n * total) - 1.0) / g) / length
    n = max(1, int(round(total)))
    return [tuple(p0 + frac(k, n) * (p1 - p0)) for k in range(n)]


def plate_with_hole():
    """Boundary loops of the demo plate (uv = world, mm).

    Returns (outer loop counter-clockwise, hole loop clockwise) as lists of
    (u, v) nodes.
    """
    outer = []
    outer += _graded_edge((0, 0), (10, 0), 0.15, 0.15)   # fine bottom edge
    outer += _graded_edge((10, 0), (10, 4), 0.15, 1.0)
    outer += _graded_edge((10, 4), (0, 4), 1.0, 1.0)     # coarse top edge
    outer += _graded_edge((0, 4), (0, 0), 1.0, 0.15)
    n = 36
    hole = [(6.5 + 0.7 * math.cos(-2 * math.pi * k / n),
             2.2 + 0.7 * math.sin(-2 * math.pi * k / n)) for k in range(n)]
    return outer, hole


def boundary_sizes(loop):
    """Size at each loop node: the mean length of its two adjacent segments."""
    p = np.asarray(loop, float)
    seg = np.linalg.norm(np.roll(p, -1, axis=0) - p, axis=1)
    return 0.5 * (seg + np.roll(seg, 1))


def figure1_background(interpolation="natural"):
    """Background mesh of the demo plate: boundary nodes only, plus corners."""
    outer, hole = plate_with_hole()
    bm = BackgroundMesh((0.0, 10.0, 0.0, 4.0), interpolation=interpolation)
    for loop in (outer, hole):
        for (u, v), d in zip(loop, boundary_sizes(loop)):
            bm.add_vertex(u, v, d, source="boundary")
    return bm, outer, hole


def _inside_plate(uv, hole):
    h = np.asarray(hole)
    c = h.mean(axis=0)
    r = np.linalg.norm(h - c, axis=1).mean()
    return np.linalg.norm(uv - c, axis=1) > r


def write_figure1(outdir):
    """Write figure1_interpolation.png into outdir; returns its path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm
    from matplotlib.tri import Triangulation

    bm, outer, hole = figure1_background()
    nu, nv = 500, 200
    uu, vv = np.meshgrid(np.linspace(0, 10, nu), np.linspace(0, 4, nv))
    uv = np.column_stack([uu.ravel(), vv.ravel()])
    mask = _inside_plate(uv, hole).reshape(nv, nu)
    sizes = bm.sizes
    levels = np.geomspace(sizes.min() * 0.999, sizes.max() * 1.001, 14)
    pts, tris = bm.points, bm.triangles
    fig = plt.figure(figsize=(14, 6.6))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.25, 0.8], hspace=0.3, wspace=0.1,
                            left=0.05, right=0.895, top=0.9, bottom=0.08)
    for col, method in enumerate(("linear", "natural")):
        ax = fig.add_subplot(grid[0, col])
        d = bm.sizes_at(uv, method=method).reshape(nv, nu)
        d = np.ma.masked_where(~mask, d)
        cs = ax.contourf(uu, vv, d, levels=levels, norm=LogNorm(), cmap="viridis")
        ax.contour(uu, vv, d, levels=levels, colors="k", linewidths=0.5)
        ax.triplot(Triangulation(pts[:, 0], pts[:, 1], tris), color="0.85", lw=0.5)
        ax.plot(*np.vstack([hole, hole[:1]]).T, color="k", lw=1.0)
        ax.set_xlim(-0.6, 10.6)
        ax.set_ylim(-0.4, 4.4)
        ax.set_aspect("equal")
        title = ("Linear interpolation (eq. 1)" if method == "linear"
                 else "Natural-neighbor interpolation (eqs. 3-4)")
        ax.set_title(title)
        ax.set_xlabel("u")
        ax.set_ylabel("v")
    cax = fig.add_axes([0.91, 0.47, 0.012, 0.42])
    cbar = fig.colorbar(cs, cax=cax, ticks=levels[::2])
    cbar.ax.minorticks_off()
    cbar.ax.set_yticklabels(["%.2f" % t for t in levels[::2]])
    cbar.set_label("target size (mm, log scale)")
    ax = fig.add_subplot(grid[1, :])
    cut_u = np.linspace(0.0, 10.0, 1200)
    for v_cut, style in ((1.0, "-"), (3.0, "--")):
        line = np.column_stack([cut_u, np.full_like(cut_u, v_cut)])
        for method, color in (("linear", "tab:red"), ("natural", "tab:blue")):
            ax.plot(cut_u, bm.sizes_at(line, method=method), style, color=color,
                    label="%s, v = %g" % (method, v_cut))
    ax.set_xlabel("u along the cut")
    ax.set_ylabel("size (mm)")
    ax.set_title("Size along horizontal cuts: kinks of linear interpolation at "
                 "background-triangle edges")
    ax.legend(ncol=4, fontsize=8)
    fig.suptitle("Background mesh of boundary nodes only (paper Figure 1): %d sizing "
                 "vertices + 4 corners, %d triangles" % (len(bm), len(tris)))
    os.makedirs(outdir, exist_ok=True)
    path = os.path.join(outdir, "figure1_interpolation.png")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv=None):
    """Write Figure 1 and, where FreeCAD is importable, the paper's
    Figures 5-7, 9 and 10 (see sizingwb.figures) into OUTDIR."""
    argv = sys.argv[1:] if argv is None else argv
    outdir = argv[0] if argv else os.path.join("out", "demo")
    paths = [write_figure1(outdir)]
    import importlib.util
    if importlib.util.find_spec("FreeCAD") is None:
        print("FreeCAD not importable: only Figure 1 was drawn")
    else:
        from .figures import write_all
        paths += write_all(outdir)
    for path in paths:
        print("wrote", path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
