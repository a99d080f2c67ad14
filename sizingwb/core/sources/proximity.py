"""Proximity sizes: boundary edges of a face narrower than the size (world).

The paper's sources (boundary layers, curvature) leave one case the
triangulator cannot repair: a face whose width is far below the size, such as
a chamfer ring or a fillet strip.  Its two long boundaries get nodes a size
``d`` apart and nothing fits between them, so every triangle spans the
strip with only boundary nodes; where the nodes of the two sides face each
other the strip is cut into right triangles whose smallest angle is
``atan(w / d)`` for a width ``w``.  The nodes of such edges must be closer
than ``w / tan(theta)`` for a smallest angle ``theta``.

The width at a boundary point of a face is its world distance to the nearest
other boundary edge of that face that shares no vertex with its own edge (an
edge meeting it at a vertex approaches it to zero there at any corner, which
says nothing of the width), counted only where the nearest point is a foot
of a perpendicular on that edge: across from the point, not the end of an
edge beyond it (two edges joined by a short third edge at a step come that
close at their ends only).  The size there is at most ``PROXIMITY_FACTOR``
times the width: 2.5 gives ``atan(1 / 2.5)`` = 21.8 degrees for facing nodes,
and about 39 degrees when the nodes of the two sides alternate.

Like every source, the sizes then go through the edge mesh's grading and, as
edge-node sizing vertices, through the epsilon filter of the face's
background mesh.
"""

import numpy as np

#: largest size as a multiple of the local width (21.8 degrees for facing
#: nodes, see the module docstring)
PROXIMITY_FACTOR = 2.5

#: without a min_size, faces narrower than this fraction of the global size
#: (divided by PROXIMITY_FACTOR) are slivers that proximity leaves alone
SLIVER_FRACTION = 0.01


def distances_to_polyline(points, polyline, feet_only=False):
    """Euclidean distance (world) from each of ``points`` (n, 3) to the
    polyline through ``polyline`` (m, 3), m >= 1; (n,) floats.

    ``feet_only``: inf where the nearest point of the polyline is one of its
    two ends rather than a foot of a perpendicular (the point is beyond the
    polyline, not across from it); a closed polyline has no ends."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    q = np.asarray(polyline, dtype=float).reshape(-1, 3)
    if len(q) == 1:
        if feet_only:
            return np.full(len(p), np.inf)
        return np.linalg.norm(p - q[0], axis=1)
    a, b = q[:-1], q[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    ap = p[:, None, :] - a[None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = np.where(ll > 0, np.einsum("nmj,mj->nm", ap, ab) / np.where(ll > 0, ll, 1.0), 0.0)
    t = np.clip(raw, 0.0, 1.0)
    d = ap - t[:, :, None] * ab[None, :, :]
    dd = np.einsum("nmj,nmj->nm", d, d)
    k = dd.argmin(axis=1)
    out = np.sqrt(dd[np.arange(len(p)), k])
    closed = np.linalg.norm(q[0] - q[-1]) <= 1e-9 * np.linalg.norm(q.max(axis=0) - q.min(axis=0))
    if feet_only and not closed:
        # beyond an end, not merely across from it (round-off allowed)
        tk = raw[np.arange(len(p)), k]
        end = ((k == 0) & (tk < -1e-6)) | ((k == len(a) - 1) & (tk > 1.0 + 1e-6))
        out[end] = np.inf
    return out


def face_widths(samples, polylines, ends, limit):
    """Width of one face at the sizing samples of each of its boundary edges.

    ``samples``: list of (k_i, 3) world points on boundary edge i, where the
    widths are wanted;
    ``polylines``: list of (m_i, 3) world polylines of the same edges, close
    enough to the curves that their deviation is small against ``limit``;
    ``ends``: list of (vertex id, vertex id) of the same edges;
    ``limit``: widths at or above it (world) are not needed and come back as
    inf (edges farther apart than that are not compared at all).

    Returns a list of (k_i,) widths (world), inf where no edge sharing no
    vertex with edge i lies across from the sample within ``limit``."""
    boxes = [(q.min(axis=0), q.max(axis=0)) for q in polylines]
    out = [np.full(len(q), np.inf) for q in samples]
    for i in range(len(samples)):
        for j in range(i + 1, len(samples)):
            if set(ends[i]) & set(ends[j]):
                continue
            lo = np.maximum(boxes[i][0], boxes[j][0])
            hi = np.minimum(boxes[i][1], boxes[j][1])
            if np.linalg.norm(np.maximum(lo - hi, 0.0)) >= limit:
                continue
            for a, b in ((i, j), (j, i)):
                # only the samples within limit of the other edge's box
                near = np.all((samples[a] > boxes[b][0] - limit)
                              & (samples[a] < boxes[b][1] + limit), axis=1)
                if near.any():
                    d = distances_to_polyline(samples[a][near], polylines[b], feet_only=True)
                    out[a][near] = np.minimum(out[a][near], d)
    return [np.where(w < limit, w, np.inf) for w in out]


def proximity_target(width, floor=0.0, factor=PROXIMITY_FACTOR):
    """Largest size (world) at a boundary point of local ``width`` (world):
    ``factor * width``, but inf where that is below ``floor`` (world).  A
    sliver face (a split artifact 0.001 wide on a part sized 5) cannot get
    well-shaped triangles at any size above the floor, and capping its edges
    at the floor would only spread tiny sizes to its neighbors."""
    target = factor * np.asarray(width, dtype=float)
    return np.where(target >= floor, target, np.inf)
