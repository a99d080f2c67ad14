"""How narrow a small-size region the triangulator resolves (issue 11).

A step sizing function on the unit square: ``small`` (0.02) inside a disk,
``coarse`` (0.2) outside, the disk's diameter a fraction (0.8, 0.5, 0.25) of
the coarse size, its centre at 30 random places.  The sizing function's
only trace for the triangulator's sampled queries is the disk itself; the
disk's centre is also given as a *sizing vertex* (``Domain.size_sites``),
as a background mesh gives its vertices.

A trial counts as *resolved* when the triangle that contains the disk's
centre has its longest edge within ``2 x small`` (a missed disk leaves it
near the coarse size, 10x small).  Run it with and without the sizing
vertices (``--no-sites`` gives the triangulator only the sampled queries,
the state before issue 11).

    /usr/bin/python3 bench/narrow_size.py [--trials 30] [--no-sites]

Prints one line per diameter: resolved trials, the worst ratio of that
longest edge over ``small``, the smallest angle of all the meshes (a step
from 0.02 to 0.2 within one element), CPU time.
"""

import argparse
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from sizingwb.core.triangulate import Domain, triangulate  # noqa: E402

COARSE, SMALL = 0.2, 0.02
DIAMETERS = (0.8, 0.5, 0.25)      # x COARSE


def square_loop(h=COARSE):
    n = int(round(1.0 / h))
    t = np.arange(n) / n
    one, zero = np.ones(n), np.zeros(n)
    return np.concatenate([np.column_stack([t, zero]), np.column_stack([one, t]),
                           np.column_stack([1 - t, one]), np.column_stack([zero, 1 - t])])


def step_domain(centre, diameter, sites=True):
    """The square with the step sizing function around ``centre`` (uv)."""
    cu, cv = centre
    r = 0.5 * diameter

    def size(u, v):
        return SMALL if math.hypot(u - cu, v - cv) < r else COARSE

    def sizes(uv):
        uv = np.asarray(uv, dtype=float)
        return np.where(np.hypot(uv[:, 0] - cu, uv[:, 1] - cv) < r, SMALL, COARSE)

    site = np.array([[cu, cv, SMALL]]) if sites else None
    return Domain([square_loop()], size, sizes=sizes, size_sites=site)


def longest_edge_at(res, point):
    """Longest uv edge (world = uv here) of the triangle containing point."""
    uv, tri = res.uv, res.triangles
    a, b, c = uv[tri[:, 0]], uv[tri[:, 1]], uv[tri[:, 2]]
    p = np.asarray(point, dtype=float)

    def cross(o, x):
        return (x[:, 0] - o[:, 0]) * (p[1] - o[:, 1]) - (x[:, 1] - o[:, 1]) * (p[0] - o[:, 0])
    inside = (cross(a, b) >= 0) & (cross(b, c) >= 0) & (cross(c, a) >= 0)
    k = np.nonzero(inside)[0]
    if not len(k):
        raise RuntimeError("no triangle contains %r" % (point,))
    t = tri[k[0]]
    p3 = uv[t]
    return max(np.linalg.norm(p3[i] - p3[(i + 1) % 3]) for i in range(3))


def trial(centre, diameter, sites=True):
    """(resolved, longest edge / small, smallest angle in degrees) of one run."""
    res = triangulate(step_domain(centre, diameter, sites))
    ratio = longest_edge_at(res, centre) / SMALL
    p = res.uv[res.triangles]
    ang = []
    for i in range(3):
        a, b, c = p[:, i], p[:, (i + 1) % 3], p[:, (i + 2) % 3]
        u, w = b - a, c - a
        cos = (u * w).sum(1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1))
        ang.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return ratio <= 2.0, ratio, float(np.min(ang))


def centres(trials, seed=11):
    return np.random.default_rng(seed).uniform(0.2, 0.8, (trials, 2))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=30)
    p.add_argument("--no-sites", action="store_true",
                   help="do not give the disk centre as a sizing vertex")
    args = p.parse_args(argv)
    cs = centres(args.trials)
    print("step sizing function %g in a disk, %g outside; %d centres; sizing vertex %s"
          % (SMALL, COARSE, args.trials, "off" if args.no_sites else "at the centre"))
    for d in DIAMETERS:
        t0 = time.process_time()
        out = [trial(c, d * COARSE, not args.no_sites) for c in cs]
        ok = sum(r for r, _, _ in out)
        worst = max(x for _, x, _ in out)
        angle = min(a for _, _, a in out)
        print("diameter %.2f x coarse: resolved %d of %d (worst longest edge %.1f x small), "
              "smallest angle %.1f deg, %.1f s CPU"
              % (d, ok, len(out), worst, angle, time.process_time() - t0))


if __name__ == "__main__":
    main()
