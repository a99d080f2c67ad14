"""PNG pictures of a surface mesh coloured by target size (matplotlib, Agg).

The mesh is projected with an isometric-style view and rasterised into a
z-buffer with numpy (so hidden surfaces are really hidden, which a painter's
sort of triangles does not guarantee), coloured by a log-scale colour map of
the target size, shaded by a head light.  Element edges are drawn where the
visible triangle changes from one pixel to the next, so they are occluded
correctly too.  matplotlib (it comes with FreeCAD) only frames the picture and
draws the colour bar; the core does not need it.
"""

import math

import numpy as np

__all__ = ["render_mesh_png", "view_matrix"]


def view_matrix(azimuth=-60.0, elevation=30.0):
    """Rows: screen x, screen y, towards-the-viewer axes (world -> view)."""
    az, el = math.radians(azimuth), math.radians(elevation)
    toward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    return np.vstack([right, up, toward])


def rasterize(points, triangles, width, height, R, margin=0.04, two_sided=False):
    """Z-buffer the front faces (all faces when ``two_sided``, for open
    sheets) of a mesh; returns (triangle id per pixel, -1 where empty;
    facing (m,) cosine of each triangle's normal with the view)."""
    pts = np.asarray(points, dtype=float)
    tri = np.asarray(triangles, dtype=np.int64)
    view = (pts - pts.mean(axis=0)) @ R.T
    lo, hi = view[:, :2].min(axis=0), view[:, :2].max(axis=0)
    scale = (1.0 - 2 * margin) * min(width / max(hi[0] - lo[0], 1e-300),
                                     height / max(hi[1] - lo[1], 1e-300))
    centre = 0.5 * (lo + hi)
    sx = (view[:, 0] - centre[0]) * scale + 0.5 * width
    sy = 0.5 * height - (view[:, 1] - centre[1]) * scale
    depth = view[:, 2]
    normal = np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]])
    nlen = np.linalg.norm(normal, axis=1)
    nlen[nlen == 0] = 1.0
    facing = (normal @ R[2]) / nlen
    zbuf = np.full((height, width), -np.inf)
    ids = np.full((height, width), -1, dtype=np.int64)
    for t in np.nonzero((facing > 0) | two_sided)[0]:
        a, b, c = tri[t]
        xs = (sx[a], sx[b], sx[c])
        ys = (sy[a], sy[b], sy[c])
        x0, x1 = max(int(min(xs)), 0), min(int(max(xs)) + 1, width - 1)
        y0, y1 = max(int(min(ys)), 0), min(int(max(ys)) + 1, height - 1)
        if x1 < x0 or y1 < y0:
            continue
        px, py = np.meshgrid(np.arange(x0, x1 + 1) + 0.5, np.arange(y0, y1 + 1) + 0.5)
        det = (xs[1] - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (ys[1] - ys[0])
        if det == 0:
            continue
        w1 = ((px - xs[0]) * (ys[2] - ys[0]) - (xs[2] - xs[0]) * (py - ys[0])) / det
        w2 = ((xs[1] - xs[0]) * (py - ys[0]) - (px - xs[0]) * (ys[1] - ys[0])) / det
        w0 = 1.0 - w1 - w2
        inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
        if not inside.any():
            continue
        z = w0 * depth[a] + w1 * depth[b] + w2 * depth[c]
        region = zbuf[y0:y1 + 1, x0:x1 + 1]
        win = inside & (z > region)
        region[win] = z[win]
        ids[y0:y1 + 1, x0:x1 + 1][win] = t
    return ids, facing


def render_mesh_png(path, points, triangles, node_sizes, title="", units="mm",
                    azimuth=-60.0, elevation=30.0, size_px=(1200, 900), edges=True):
    """Write a PNG of the mesh coloured by ``node_sizes`` (world lengths).

    ``points`` (n, 3) world, ``triangles`` (m, 3) outward-oriented,
    ``node_sizes`` (n,) target size per node.  Returns ``path``.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    tri = np.asarray(triangles, dtype=np.int64)
    sizes = np.asarray(node_sizes, dtype=float)
    w, h = size_px
    img_w, img_h = int(w * 0.8), int(h * 0.88)
    ids, facing = rasterize(points, tri, img_w, img_h, view_matrix(azimuth, elevation))
    tri_size = np.exp(np.log(np.maximum(sizes[tri], 1e-300)).mean(axis=1))
    lo, hi = float(np.nanmin(sizes)), float(np.nanmax(sizes))
    if not hi > lo:
        lo, hi = lo * 0.9, hi * 1.1
    norm = LogNorm(vmin=lo, vmax=hi)
    cmap = plt.get_cmap("viridis")
    rgb = cmap(norm(tri_size))[:, :3] * (0.45 + 0.55 * np.clip(facing, 0, 1))[:, None]
    img = np.ones((img_h, img_w, 3))
    hit = ids >= 0
    img[hit] = rgb[ids[hit]]
    if edges:
        change = np.zeros_like(hit)
        change[:, 1:] |= ids[:, 1:] != ids[:, :-1]
        change[1:, :] |= ids[1:, :] != ids[:-1, :]
        line = change & hit
        img[line] *= 0.6
    fig = plt.figure(figsize=(w / 100.0, h / 100.0), dpi=100)
    ax = fig.add_axes([0.01, 0.02, 0.8, 0.88])
    ax.imshow(img, interpolation="nearest")
    ax.axis("off")
    sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
    cax = fig.add_axes([0.86, 0.15, 0.025, 0.7])
    cb = fig.colorbar(sm, cax=cax)
    ticks = np.geomspace(lo, hi, 6)
    cb.set_ticks(ticks)
    cb.ax.minorticks_off()
    cb.set_ticklabels(["%.3g" % t for t in ticks])
    cb.set_label("target element size (%s, log scale)" % units)
    fig.suptitle(title or "%d triangles" % len(tri))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
