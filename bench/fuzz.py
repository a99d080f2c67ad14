"""Fuzz: sizing fields and meshes of generated CAD (issue 10).

Run with Debian's interpreter (it has FreeCAD)::

    /usr/bin/python3 bench/fuzz.py                    # 1000 shapes, seeds 0..999
    /usr/bin/python3 bench/fuzz.py --n 50 --start 7   # seeds 7..56
    /usr/bin/python3 bench/fuzz.py --md bench/results/fuzz.md

Shapes come from :func:`sizingwb.cad.fuzz.random_shape` with
``numpy.random.default_rng(seed)``: unions and cuts of random boxes,
cylinders, spheres, cones and tori; random fillets and chamfers; BSpline
patches with random trimming curves; edges far shorter than the global size
and sliver faces.  Each is sized with h = diagonal / ``--divisions``
(default 10), min size h / 100, spanning angle ``--phi`` (default 30
degrees), a face budget of ``--budget`` seconds (default 60), then meshed.

Reported: failures by reason (an exception escaping build() or mesh(), a
face failed or skipped, an invalid mesh: non-manifold edges, zero-area or
flipped triangles, see :func:`sizingwb.cad.fuzz.mesh_problems`), faces that
needed a fallback, and the time per face (build + mesh, median and max).
Exit status 1 when any shape fails.
"""

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402  (pins BLAS threads before numpy loads)


def run(seed, args):
    import numpy as np
    import sizingwb
    from sizingwb.cad.fuzz import mesh_problems, random_shape
    rng = np.random.default_rng(seed)
    out = {"seed": seed, "problems": [], "fallbacks": 0, "faces": 0}
    try:
        desc, shape = random_shape(rng)
    except Exception as exc:
        out["desc"] = "generator"
        out["problems"].append(("generator error", "%s: %s" % (type(exc).__name__, exc)))
        return out
    out["desc"] = desc
    h = shape.BoundBox.DiagonalLength / args.divisions
    t0 = time.perf_counter()
    try:
        field = sizingwb.SizingField(shape, h, min_size=h / 100.0,
                                     max_spanning_angle=args.phi,
                                     face_budget=args.budget).build()
        res = sizingwb.mesh(field)
    except Exception as exc:
        out["problems"].append(("exception escaped", "%s: %s" % (type(exc).__name__, exc)))
        return out
    out["time_s"] = time.perf_counter() - t0
    out["faces"] = len(field.faces)
    for name, why in res.stats["skipped"]:
        reason = why.split(": ", 2)[-1] if why else "?"
        out["problems"].append(("face skipped", "%s: %s" % (name, reason)))
    out["problems"] += [("invalid mesh", p) for p in mesh_problems(res)]
    out["fallbacks"] = len(res.stats["fallbacks"]) + sum(
        1 for fs in field.faces if fs.ok and fs.domain.project)
    return out


def _kind_of(reason):
    # group reasons without their numbers and face names
    import re
    return re.sub(r"[-+]?\d[\d.e+-]*", "#", reason)[:90]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--divisions", type=float, default=10.0)
    ap.add_argument("--phi", type=float, default=30.0)
    ap.add_argument("--budget", type=float, default=60.0)
    ap.add_argument("--md", default=None, help="markdown summary")
    args = ap.parse_args(argv)
    C.setup_paths()
    rows = []
    t0 = time.perf_counter()
    for seed in range(args.start, args.start + args.n):
        r = run(seed, args)
        rows.append(r)
        flag = "FAIL" if r["problems"] else "ok"
        print("%5d %-4s %2d faces %6.2f s  %s%s%s" % (
            seed, flag, r["faces"], r.get("time_s", 0.0), r["desc"],
            "  [%d face(s) through a fallback route]" % r["fallbacks"] if r["fallbacks"] else "",
            "".join("\n        %s: %s" % p for p in r["problems"])), flush=True)
    wall = time.perf_counter() - t0
    per_face = [r["time_s"] / r["faces"] for r in rows if r.get("faces")]
    by_reason = {}
    for r in rows:
        for cat, why in r["problems"]:
            key = "%s: %s" % (cat, _kind_of(why))
            by_reason.setdefault(key, []).append(r["seed"])
    by_kind = {}
    for r in rows:
        k = r["desc"].split(":")[0]
        a = by_kind.setdefault(k, [0, 0])
        a[0] += 1
        a[1] += bool(r["problems"])
    failed = sum(1 for r in rows if r["problems"])
    lines = ["# Fuzz: %d generated shapes (seeds %d..%d)" % (
        args.n, args.start, args.start + args.n - 1), "",
        C.machine_info(), "",
        "h = diagonal / %g, min size h / 100, phi = %g degrees, face budget %g s; "
        "%.0f s in all." % (args.divisions, args.phi, args.budget, wall), "",
        "* shapes failing: %d of %d" % (failed, len(rows)),
        "* faces: %d; faces through a fallback route: %d%s" % (
            sum(r["faces"] for r in rows), sum(r["fallbacks"] for r in rows),
            " (seeds %s)" % " ".join(str(r["seed"]) for r in rows if r["fallbacks"])
            if any(r["fallbacks"] for r in rows) else "")]
    if per_face:
        lines.append("* time per face (build + mesh): median %.3g s, max %.3g s"
                     % (statistics.median(per_face), max(per_face)))
    lines += ["", C.md_table(["kind", "shapes", "failing"],
                             [[k, v[0], v[1]] for k, v in sorted(by_kind.items())])]
    if by_reason:
        lines += ["", "Failures by reason:", "",
                  C.md_table(["reason", "shapes", "seeds"],
                             [[k, len(v), " ".join(map(str, v[:10]))]
                              for k, v in sorted(by_reason.items(), key=lambda t: -len(t[1]))])]
    text = "\n".join(lines) + "\n"
    print()
    print(text)
    if args.md:
        C.write_result(args.md, text)
        print("wrote %s" % args.md)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
