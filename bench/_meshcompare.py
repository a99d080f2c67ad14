"""Measuring two meshes of the same CAD faces the same way (bench/models.py,
bench/spanning_angle.py).  Runs under FreeCAD's interpreter (``/usr/bin/python3``).

A mesh here is world ``points`` (n, 3), ``triangles`` (m, 3) and
``tri_face`` (m,): the index of the CAD face (in ``faces``, a list of
``Part.Face``) each triangle belongs to.  For our meshes that is
``MeshResult.face_ids``; for Gmsh's, the Gmsh surface tag mapped to a face
by :func:`match_surfaces` (the face nearest to its largest triangles).

* :func:`quality`: min angle, % of angles below 20 degrees, mean gamma, all by
  ``sizingwb.core.quality`` on the world triangles.
* :func:`chordal_deviation`: distance (world length) from triangle centroids
  and edge midpoints to the triangle's CAD surface, the closest point found
  by OCC's projection (``Surface.parameter``) -- on a random sample of the
  triangles (seeded), the same sample size for both meshes.
* :func:`spanning_angles`: per triangle, the largest angle (degrees) between
  the surface normals at two of its nodes -- the paper's spanning angle
  (eqs. 8-9: an edge of length d between points whose normals differ by
  phi spans phi; d_phi = 2 r_c sin(phi / 2)), nodes projected onto the
  triangle's face the same way.
"""

import math

import numpy as np


def run_gmsh_child(py, path, out_npz, size_max, size_min, phi, threads, sew, timeout):
    """Run bench/_gmsh_child.py under ``py``; returns its RESULT dict (or a
    dict with ``error``) -- ``phi`` in degrees (curvature = 360 / phi)."""
    import json
    import os
    import subprocess
    child = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_gmsh_child.py")
    cmd = [py, child, path, out_npz, repr(size_max), repr(size_min),
           repr(360.0 / phi), str(threads)]
    if sew:
        cmd.append("--sew")
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)  # FreeCAD's numpy must not shadow the venv's
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"error": "timeout after %.0f s" % timeout}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    import re
    text = re.sub(r"\x1b\[[0-9;]*m", "", p.stderr or p.stdout)  # Gmsh's terminal colors
    tail = [x.strip() for x in text.strip().splitlines()[-3:] if x.strip()]
    return {"error": "gmsh crashed (exit %d): %s" % (p.returncode, " | ".join(tail))}


def surface_probes(points, triangles, tri_surface, surfaces, k=3):
    """[(p, 3)] per surface tag in ``surfaces``: the centroids of its ``k``
    largest triangles (the points :func:`match_surfaces` identifies it by)."""
    points = np.asarray(points, float)
    tri = np.asarray(triangles, np.int64)
    ts = np.asarray(tri_surface)
    a, b, c = points[tri[:, 0]], points[tri[:, 1]], points[tri[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    cen = (a + b + c) / 3.0
    out = []
    for s in surfaces:
        ids = np.nonzero(ts == s)[0]
        if not len(ids):
            out.append(np.zeros((0, 3)))
            continue
        top = ids[np.argsort(-area[ids], kind="stable")[:k]]
        out.append(cen[top])
    return out


def match_surfaces(faces, probes):
    """(k,) index into ``faces`` of each of k foreign surfaces (Gmsh's), each
    given by probe points on it (world, see :func:`surface_probes`): the face
    with the smallest summed distance to its probes (OCC ``distToShape`` to
    the trimmed face, among the faces whose bounding box, grown by 2 % of the
    model's diagonal, holds them); -1 when that is more than 1 % of the
    diagonal per probe, or the surface has no probes."""
    import FreeCAD
    import Part
    fb = np.array([[f.BoundBox.XMin, f.BoundBox.YMin, f.BoundBox.ZMin,
                    f.BoundBox.XMax, f.BoundBox.YMax, f.BoundBox.ZMax] for f in faces])
    diag = float(np.linalg.norm(fb[:, 3:].max(0) - fb[:, :3].min(0))) or 1.0
    grow = 0.02 * diag
    out = np.full(len(probes), -1, dtype=np.int64)
    for k, p in enumerate(probes):
        p = np.asarray(p, float).reshape(-1, 3)
        if not len(p):
            continue
        inside = np.all((fb[:, None, :3] - grow <= p[None]) & (p[None] <= fb[:, None, 3:] + grow),
                        axis=(1, 2))
        cand = np.nonzero(inside)[0]
        if not len(cand):
            continue
        verts = [Part.Vertex(FreeCAD.Vector(*q)) for q in p]
        best, best_d = -1, float("inf")
        for j in cand:
            d = sum(faces[int(j)].distToShape(v)[0] for v in verts)
            if d < best_d:
                best, best_d = int(j), d
        if best_d <= 0.01 * diag * len(p):
            out[k] = best
    return out


def quality(points, triangles):
    """{min_angle, pct_below_20 (of all angles), mean_gamma} (degrees, %)."""
    from sizingwb.core import quality as q
    if len(triangles) == 0:
        return {"min_angle": float("nan"), "pct_below_20": float("nan"),
                "mean_gamma": float("nan")}
    ang = np.nan_to_num(q.triangle_angles(points, triangles), nan=0.0)
    g = np.nan_to_num(q.radius_ratio(points, triangles), nan=0.0)
    return {"min_angle": float(ang.min()), "pct_below_20": float(100.0 * np.mean(ang < 20.0)),
            "mean_gamma": float(g.mean())}


def _project(surface, pts):
    """Closest points (p, 3) of an untrimmed ``Part`` surface to ``pts`` and
    their (u, v) (p, 2), by OCC's ``Surface.parameter``."""
    import FreeCAD
    V = FreeCAD.Vector
    uv = np.empty((len(pts), 2))
    xyz = np.empty((len(pts), 3))
    for i, p in enumerate(pts):
        u, v = surface.parameter(V(*p))
        s = surface.value(u, v)
        uv[i] = (u, v)
        xyz[i] = (s.x, s.y, s.z)
    return xyz, uv


def sample_triangles(n_triangles, samples, seed=0):
    """Sorted indices of at most ``samples`` triangles (all when fewer), seeded."""
    if samples is None or n_triangles <= samples:
        return np.arange(n_triangles)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n_triangles, size=samples, replace=False))


def chordal_deviation(faces, points, triangles, tri_face, samples=1500, seed=0):
    """Chordal deviation of a mesh of ``faces`` (world lengths).

    For each sampled triangle (``samples`` of them, uniform, seeded; all if
    None or fewer) and each of its centroid and three edge midpoints: the
    distance to the closest point of the triangle's face's surface
    (untrimmed, by OCC projection).  Triangles whose ``tri_face`` is -1 are
    skipped.  Returns {max, p99, mean, n_points, n_triangles}.
    """
    points = np.asarray(points, float)
    tri = np.asarray(triangles, np.int64)
    tf = np.asarray(tri_face, np.int64)
    sel = sample_triangles(len(tri), samples, seed)
    sel = sel[tf[sel] >= 0]
    dev = []
    for fi in np.unique(tf[sel]):
        t = tri[sel[tf[sel] == fi]]
        a, b, c = points[t[:, 0]], points[t[:, 1]], points[t[:, 2]]
        q = np.concatenate([(a + b + c) / 3.0, (a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0])
        xyz, _ = _project(faces[int(fi)].Surface, q)
        dev.append(np.linalg.norm(q - xyz, axis=1))
    d = np.concatenate(dev) if dev else np.zeros(0)
    if not len(d):
        return {"max": float("nan"), "p99": float("nan"), "mean": float("nan"),
                "n_points": 0, "n_triangles": 0}
    return {"max": float(d.max()), "p99": float(np.percentile(d, 99)),
            "mean": float(d.mean()), "n_points": int(len(d)), "n_triangles": int(len(sel))}


def _normal(surface, u, v, bounds):
    """Unit surface normal at (u, v); where OCC cannot define it (a pole),
    the normal a hair inside the parameter box (toward its centre)."""
    try:
        n = surface.normal(u, v)
        if n.Length > 0:
            return np.array([n.x, n.y, n.z]) / n.Length
    except Exception:  # undefined normal (degenerate first derivatives)
        pass
    u0, u1, v0, v1 = bounds
    cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    for t in (1e-6, 1e-4, 1e-2):
        try:
            n = surface.normal(u + t * (cu - u), v + t * (cv - v))
            if n.Length > 0:
                return np.array([n.x, n.y, n.z]) / n.Length
        except Exception:
            continue
    return np.full(3, np.nan)


def spanning_angles(faces, points, triangles, tri_face):
    """(m,) realized spanning angle of each triangle, degrees: the largest
    angle between the surface normals at two of its nodes, each node projected
    onto the triangle's face's surface (OCC projection) and its normal taken
    there; NaN for triangles without a face (``tri_face`` -1) or normals."""
    points = np.asarray(points, float)
    tri = np.asarray(triangles, np.int64)
    tf = np.asarray(tri_face, np.int64)
    out = np.full(len(tri), np.nan)
    for fi in np.unique(tf[tf >= 0]):
        face = faces[int(fi)]
        s = face.Surface
        bounds = face.ParameterRange
        ids = np.nonzero(tf == fi)[0]
        t = tri[ids]
        nodes, inv = np.unique(t.reshape(-1), return_inverse=True)
        _, uv = _project(s, points[nodes])
        nrm = np.array([_normal(s, u, v, bounds) for u, v in uv])
        n3 = nrm[inv.reshape(-1, 3)]
        worst = np.zeros(len(t))
        for i, j in ((0, 1), (1, 2), (2, 0)):
            c = np.clip(np.einsum("ij,ij->i", n3[:, i], n3[:, j]), -1.0, 1.0)
            worst = np.maximum(worst, np.degrees(np.arccos(c)))
        out[ids] = worst
    return out


def diagonal(shape):
    return float(shape.BoundBox.DiagonalLength)


def fmt(x, digits=3):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return "%.*g" % (digits, x)
