"""Runnable check (not a test): mesh a plate with a hole, print speed and
quality.

    python -m sizingwb.core.triangulate.demo [h_min] [repeats]

The plate is [0, 2] x [0, 1] (world = uv, identity metric) with a round hole
of radius 0.2 at (0.5, 0.5); the sizing function grows smoothly from h_min at
the hole to 4 h_min at the far edge. Prints triangles per second for the whole
``triangulate`` call (boundary CDT, front, optimisation) and the quality
report figures.
"""

import math
import sys
import time

import numpy as np

from sizingwb.core import quality
from sizingwb.core.triangulate import Domain, triangulate


def _resample(points, size, closed=True, n=4000):
    """Nodes along a dense polyline whose spacing follows size(u, v)."""
    p = np.asarray(points, dtype=float)
    if closed:
        p = np.vstack([p, p[:1]])
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n + 1)
    q = np.column_stack([np.interp(t, s, p[:, 0]), np.interp(t, s, p[:, 1])])
    mid = 0.5 * (q[1:] + q[:-1])
    h = np.array([size(u, v) for u, v in mid])
    phi = np.concatenate([[0.0], np.cumsum(np.diff(t) / h)])
    k = max(3, int(round(phi[-1])))
    tt = np.interp(np.linspace(0.0, phi[-1], k + 1)[:-1], phi, t)
    return np.column_stack([np.interp(tt, s, p[:, 0]), np.interp(tt, s, p[:, 1])])


def plate_domain(h_min=0.01):
    """The demo plate: Domain and its sizing function."""
    def size(u, v):
        r = math.hypot(u - 0.5, v - 0.5) - 0.2
        return h_min * (1.0 + 3.0 * min(1.0, max(r, 0.0) / 1.3))

    outer = _resample([(0, 0), (2, 0), (2, 1), (0, 1)], size)
    a = -np.linspace(0.0, 2.0 * np.pi, 2000, endpoint=False)
    hole = _resample(np.column_stack([0.5 + 0.2 * np.cos(a), 0.5 + 0.2 * np.sin(a)]), size)
    return Domain([outer, hole], size), size


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    h_min = float(argv[0]) if argv else 0.005
    repeats = int(argv[1]) if len(argv) > 1 else 3
    best = None
    for _ in range(repeats):
        d, size = plate_domain(h_min)
        t0 = time.perf_counter()
        res = triangulate(d)
        dt = time.perf_counter() - t0
        if best is None or dt < best[0]:
            best = (dt, res)
    dt, res = best
    n = len(res.triangles)
    print(f"plate with hole, h_min={h_min}: {n} triangles, {len(res.uv)} points")
    print(f"best of {repeats}: {dt:.3f} s -> {n / dt:.0f} triangles/s "
          f"(cdt {res.stats['time_cdt']:.3f} s, front {res.stats['time_front']:.3f} s, "
          f"optimise {res.stats['time_optimise']:.3f} s)")
    xyz = np.column_stack([res.uv, np.zeros(len(res.uv))])
    rep = quality.report(xyz, res.triangles, uv=res.uv,
                         target=lambda m: np.array([size(u, v) for u, v in m]))
    print(f"min angle: min {rep['min_angle']['min']:.1f} deg, "
          f">= 20 deg on {100 * rep['frac_min_angle_ok']:.2f} %; "
          f"gamma mean {rep['gamma']['mean']:.3f} min {rep['gamma']['min']:.3f}; "
          f"edges within [0.7, 1.4] of target: {100 * rep['frac_size_ok']:.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
