"""Generated CAD for robustness tests (issue 10): seeded random shapes and a
mesh validity check.

`random_shape(rng)` returns ``(description, Part.Shape)``, one of:

* ``boolean``: unions and cuts of 2 to 4 random boxes, cylinders, spheres,
  cones and tori;
* ``fillet`` / ``chamfer``: a box or a box-cylinder union with random
  ``makeFillet`` / ``makeChamfer`` on a few edges;
* ``bspline``: a random BSpline patch trimmed by a random closed BSpline
  curve (projected onto it);
* ``short_edge``: a box cut by a slightly tilted box, giving edges far
  shorter than the global size, and ``sliver``: a box fused with a box that
  overlaps it by a sliver.

A generator step that OCC refuses (a failed fillet, an empty boolean) falls
back to the shape before that step, so every call returns a non-null shape
with faces.  `mesh_problems(result)` lists what makes a MeshResult invalid:
non-manifold edges, zero-area or flipped triangles (against the face's
outward normal).
"""

import math

import numpy as np

__all__ = ["random_shape", "mesh_problems", "KINDS"]

KINDS = ("boolean", "fillet", "chamfer", "bspline", "short_edge", "sliver")


def _vec(*x):
    import FreeCAD
    return FreeCAD.Vector(*[float(c) for c in x])


def _primitive(rng):
    import Part
    k = rng.integers(5)
    c = rng.uniform(-5, 5, 3)
    d = _vec(*rng.normal(size=3))
    if d.Length < 1e-3:
        d = _vec(0, 0, 1)
    d.normalize()
    if k == 0:
        b = Part.makeBox(*rng.uniform(2, 10, 3), _vec(*c))
        return "box", b
    if k == 1:
        return "cylinder", Part.makeCylinder(rng.uniform(1, 5), rng.uniform(2, 10), _vec(*c), d)
    if k == 2:
        return "sphere", Part.makeSphere(rng.uniform(1, 5), _vec(*c))
    if k == 3:
        r1, r2 = rng.uniform(0, 5), rng.uniform(0.5, 5)
        return "cone", Part.makeCone(r1, r2, rng.uniform(2, 10), _vec(*c), d)
    big = rng.uniform(2, 6)
    return "torus", Part.makeTorus(big, rng.uniform(0.5, 0.8 * big), _vec(*c), d)


def _ok(s):
    try:
        return (s is not None and not s.isNull() and len(s.Faces) > 0
                and s.Area > 1e-9 and s.isValid())
    except Exception:
        return False


def _boolean(rng):
    name, shape = _primitive(rng)
    desc = [name]
    for _ in range(int(rng.integers(1, 4))):
        other_name, other = _primitive(rng)
        op = "fuse" if rng.random() < 0.5 else "cut"
        try:
            res = getattr(shape, op)(other)
            if len(res.Solids) > 1 or not res.Solids:
                res = None
            elif res.Solids:
                res = res.Solids[0] if len(res.Solids) == 1 else res
        except Exception:
            res = None
        if _ok(res):
            shape = res
            desc.append("%s %s" % (op, other_name))
    return " ".join(desc), shape


def _edge_feature(rng, kind):
    import Part
    base = Part.makeBox(*rng.uniform(5, 15, 3))
    desc = "box"
    if rng.random() < 0.5:
        bb = base.BoundBox
        cyl = Part.makeCylinder(rng.uniform(1, 0.45 * min(bb.XLength, bb.YLength)),
                                rng.uniform(2, 8),
                                _vec(bb.Center.x, bb.Center.y, bb.ZMax - 0.5))
        fused = base.fuse(cyl)
        if _ok(fused) and len(fused.Solids) == 1:
            base, desc = fused.Solids[0], "box+cylinder"
    edges = list(base.Edges)
    k = int(rng.integers(1, min(4, len(edges)) + 1))
    pick = [edges[i] for i in rng.choice(len(edges), size=k, replace=False)]
    size = rng.uniform(0.2, 1.5)
    try:
        res = base.makeFillet(size, pick) if kind == "fillet" else base.makeChamfer(size, pick)
    except Exception:
        res = None
    if _ok(res):
        return "%s %s %d edges r=%.2g" % (desc, kind, k, size), res
    return desc + " (%s refused)" % kind, base


def _bspline(rng):
    import Part
    n = int(rng.integers(4, 7))
    poles = []
    for i in range(n):
        row = []
        for j in range(n):
            row.append(_vec(10.0 * i / (n - 1), 10.0 * j / (n - 1), rng.normal(0, 1.5)))
        poles.append(row)
    s = Part.BSplineSurface()
    mults = [4] + [1] * (n - 4) + [4]
    s.buildFromPolesMultsKnots(poles, mults, mults,
                               list(range(n - 2)), list(range(n - 2)), False, False, 3, 3)
    face = s.toShape()
    # a random star-shaped closed trimming curve in uv, mapped through the
    # surface and projected back on the face
    u0, u1, v0, v1 = face.ParameterRange
    m = int(rng.integers(5, 9))
    ang = np.sort(rng.uniform(0, 2 * math.pi, m))
    rad = rng.uniform(0.2, 0.45, m)
    pts = []
    for a, r in zip(ang, rad):
        u = u0 + (u1 - u0) * (0.5 + r * math.cos(a))
        v = v0 + (v1 - v0) * (0.5 + r * math.sin(a))
        pts.append(s.value(u, v))
    curve = Part.BSplineCurve()
    try:
        curve.interpolate(pts, PeriodicFlag=True)
        wire = Part.Wire(curve.toShape())
        proj = face.makeParallelProjection(wire, _vec(0, 0, 1))
        trimmed = None
        if proj.Edges:
            w = Part.Wire(proj.Edges)
            if w.isClosed():
                trimmed = Part.Face(face, w) if hasattr(Part, "Face") else None
                if trimmed is not None:
                    trimmed.validate()
                    if not _ok(trimmed) or trimmed.Area > face.Area:
                        trimmed = None
        if trimmed is not None:
            return "bspline %dx%d trimmed by %d-point curve" % (n, n, m), trimmed
    except Exception:
        pass
    return "bspline %dx%d untrimmed" % (n, n), face


def _short_edge(rng):
    import Part
    base = Part.makeBox(10, 10, 10)
    eps = 10.0 ** rng.uniform(-4, -2.5)
    tool = Part.makeBox(20, 20, 20, _vec(-5, -5, 10 - eps))
    tool.rotate(_vec(0, 0, 10), _vec(1, 0, 0), math.degrees(rng.uniform(0.001, 0.05)))
    res = base.cut(tool)
    if _ok(res) and len(res.Solids) == 1:
        return "box cut near its top (edges down to %.2g)" % eps, res.Solids[0]
    return "box", base


def _sliver(rng):
    import Part
    base = Part.makeBox(10, 10, 10)
    eps = 10.0 ** rng.uniform(-3, -1.5)
    other = Part.makeBox(10, 10, 5, _vec(rng.uniform(1, 5), 10 - eps, rng.uniform(1, 4)))
    res = base.fuse(other)
    if _ok(res) and len(res.Solids) == 1:
        return "box fused with a sliver overlap %.2g" % eps, res.Solids[0]
    return "box", base


def random_shape(rng):
    """(description, shape) for one random shape of a random kind; `rng` a
    numpy Generator (the shape depends only on its state)."""
    kind = KINDS[int(rng.integers(len(KINDS)))]
    if kind == "boolean":
        desc, shape = _boolean(rng)
    elif kind in ("fillet", "chamfer"):
        desc, shape = _edge_feature(rng, kind)
    elif kind == "bspline":
        desc, shape = _bspline(rng)
    elif kind == "short_edge":
        desc, shape = _short_edge(rng)
    else:
        desc, shape = _sliver(rng)
    return "%s: %s" % (kind, desc), shape


def mesh_problems(result):
    """[str] what is wrong with a MeshResult: non-manifold edges, zero-area
    triangles, triangles whose normal opposes their face's outward normal
    (at the triangle's centroid in uv).  Empty when valid."""
    problems = []
    tri = result.triangles
    if not len(tri):
        return ["no triangles"]
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, cnt = np.unique(e, axis=0, return_counts=True)
    if (cnt > 2).any():
        problems.append("%d non-manifold edges" % int((cnt > 2).sum()))
    p = result.points[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(n, axis=1)
    longest = np.max(np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2), axis=1)
    zero = area <= 1e-12 * longest ** 2
    if zero.any():
        problems.append("%d zero-area triangles" % int(zero.sum()))
    flipped = 0
    for fi, fs in enumerate(result.field.faces):
        sel = np.nonzero(result.face_ids == fi)[0]
        if not len(sel):
            continue
        loc = result.stats["faces"][fi]["local_triangles"]
        c = result.face_uv[fi][loc].mean(axis=1)
        ns = fs.domain.normal(c)
        flipped += int(np.count_nonzero(np.einsum("ij,ij->i", n[sel], ns) <= 0))
    if flipped:
        problems.append("%d flipped triangles" % flipped)
    return problems
