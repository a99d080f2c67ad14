"""Edge discretisation shared by faces: `EdgeMesh` and `face_boundary`.

Every edge of the faces is discretised once; a face sees the edge's nodes
through its own pcurve, so two faces sharing an edge use exactly the same
world nodes (and the same global node ids).

Node spacing on an edge follows the sizing rules of the paper applied along
the curve:

* the global size d_global;
* curvature under the maximum spanning angle phi: the target
  f x d_phi, d_phi = 2 r sin(phi / 2) (eq. 8, the maximum size; f from
  ``anisotropic_fraction``, see ``core/sources/curvature.py``) with
  r = 1 / curvature of the edge (f = CYLINDER_FRACTION: a curve bends along
  itself only), and r = the smallest principal radius of every face the
  edge bounds, f from that face's |k2| / |k1| there (its nodes are those
  faces' boundary, sized by the faces' interior rule; where OCC cannot
  evaluate a face's curvature, at a cone's apex or a pole, the sample takes
  its evaluated neighbors' curvature);
* proximity: at most PROXIMITY_FACTOR times the width of each face the edge
  bounds, where the face is narrower than the size (a chamfer ring, a
  fillet strip; ``core/sources/proximity.py``);
* on boundary-layer edges the first-layer size alpha;
* clipped below by min_size;
* graded: the size may grow at most by about `growth_ratio` (GROWTH_RATIO,
  1.25; within EPS_LENGTH) from one segment to the
  next, along edges and across vertices (small sizes spread from where they
  are set).  The paper has no such limit (sizes between sources come from
  the background mesh's interpolation); it is ours, so that the boundary
  triangles grown from neighboring segments stay well shaped.  It costs
  triangles: a small size a spreads over a length of about (d - a) / lip
  to reach d, lip = 2 (g - 1) / (g + 1) (0.22 at 1.25, 0.4 at 1.5), so the
  triangles that a fine boundary seeds in the faces around it fall as
  1 / lip (along a fine edge: bug24595's 12 mm thread edge at min size
  beside an r = 0.064 fillet) to 1 / lip^2 (around a point: CrankArm's
  0.076 mm edge).  GROWTH_RATIO says why it stays 1.25.

The number of segments is the nearest whole number to a = integral ds / h(s),
but at least ceil(a / (1 + EPS_LENGTH)), and nodes sit at equal increments of
that integral, so no segment is longer than the local size by more than
EPS_LENGTH (5 %, the paper's epsilon).  A plain
ceil would put up to one segment too many on short edges: a half circle asked
for 12.03 segments of d_phi would get 13, 8 % below d_phi, and the boundary
sizes would then undercut the curvature size over the whole face.

`face_boundary(domain, edge_mesh)` returns the face's boundary in uv, ready for
the background mesh: loops of node uv, world points, node and edge ids, and
the size at each boundary vertex = mean world length of its two adjacent
boundary segments (section "Background Mesh").

Units: sizes and lengths are world units; uv is the face's parameter space.
"""

import heapq
import math

import numpy as np

from ..core.sources.curvature import curvature_ratio, curvature_target
from ..core.sources.proximity import (PROXIMITY_FACTOR, SLIVER_FRACTION, face_widths,
                                      proximity_target)
from .topology import ShapeRegistry

#: Segments may exceed the local size by this fraction (see module docstring).
EPS_LENGTH = 0.05

#: Default largest ratio between neighboring edge segments (`EdgeMesh`
#: ``growth_ratio``).  Why not 1.5, measured with h = diagonal / 40, min
#: h / 100, phi = 20 against Gmsh 4.15 (one thread, Frontal-Delaunay; the
#: face interiors then graded at 1.5 too): triangles fall a lot, CrankArm
#: 12 080 -> 10 544 (Gmsh 8 280), bug24595 33 676 -> 27 174 (18 822),
#: trj7 12 440 -> 10 810 (9 298), hammer 18 536 -> 16 097 (19 414), M6
#: 24 350 -> 21 272 (22 078), the max chordal deviation over every
#: triangle staying within Gmsh's (trj7 0.193 -> 0.225 against 0.229, M6
#: 0.0131 -> 0.0155 against 0.0159), but bug24595's share of angles below
#: 20 degrees rises from 0.32 % to 0.71 % (1.35: 0.52 %), over the 0.5 %
#: of tests/cad/test_real_models.py, on its thread run-out faces (Face6,
#: 10, 14, 18).  The face interiors grade faster instead
#: (``api.FACE_GRADING``).
GROWTH_RATIO = 1.25

#: Pole segments per full turn of the face's parameter range (see face_boundary).
POLE_FAN = 6

#: A segment is halved (at its parameter midpoint) while, on a face the edge
#: bounds, the surface point at the midpoint of its straight uv chord lies
#: further than UV_CHORD_DEVIATION x the segment's world length from the
#: surface point at the pcurve's parameter midpoint, in at most
#: UV_CHORD_ROUNDS rounds and adding at most UV_CHORD_MAX_ADDED nodes per
#: edge (or as many as it had).  Measured against the face's own pcurve, not
#: the 3D curve, so a pcurve that is off by the model's tolerance does not
#: count.
#: A face meshes the straight uv chords between its boundary nodes; near a
#: pole a chord that sweeps a wide range of u runs far from the edge in
#: world (fuzz seed 426: a sphere-cone boundary passing 0.001 from the
#: sphere's pole had one segment from u = 3.6 to u = 2 pi), its uv polygon
#: then holds points outside the face and every triangulation of it has
#: triangles inverted in world.  A faithful chord deviates by its sag, about
#: 0.07 of its length at phi = 30 degrees.
UV_CHORD_DEVIATION = 0.25
UV_CHORD_ROUNDS = 16
UV_CHORD_MAX_ADDED = 32


def _is_shape(obj, kind=None):
    st = getattr(obj, "ShapeType", None)
    return st is not None and (kind is None or st == kind)


def collect_faces(shape_or_faces):
    """List of Part.Face from a Part.Face, a shape with faces, or a sequence
    of those.  Raises TypeError for non-shapes / faceless shapes and
    ValueError for an empty input."""
    if _is_shape(shape_or_faces):
        items = [shape_or_faces]
    elif isinstance(shape_or_faces, (list, tuple)):
        items = list(shape_or_faces)
    else:
        raise TypeError("expected a Part.Shape, a Part.Face or a list of faces, got %s"
                        % type(shape_or_faces).__name__)
    if not items:
        raise ValueError("no faces given (empty selection)")
    faces = []
    for it in items:
        if not _is_shape(it):
            raise TypeError("expected Part shapes, got %s" % type(it).__name__)
        if it.ShapeType == "Face":
            faces.append(it)
        elif it.ShapeType in ("Edge", "Vertex", "Wire"):
            raise TypeError("a %s is not a face" % it.ShapeType)
        else:
            if not it.Faces:
                raise TypeError("the %s has no faces" % it.ShapeType)
            faces.extend(it.Faces)
    return faces


def _vec(p):
    return np.array([p.x, p.y, p.z], dtype=float)


class EdgeMesh:
    """Discretisation of every edge of the given faces, shared by its faces.

    Parameters
    ----------
    shape_or_faces : Part.Shape | Part.Face | list of Part.Face
    global_size : float          d_global (world units, > 0)
    min_size : float or None     lower bound of every size (world units)
    max_spanning_angle : float or None
                                 phi in degrees (0 < phi < 180): edge segments
                                 span at most phi of their curve's turning
    layer_edges : mapping {edge: alpha} or None
                                 boundary-layer edges and their first size;
                                 keys are Part.Edge, an edge id (int), or
                                 "EdgeN" (N-th edge of a shape given as input)
    growth_ratio : float > 1     largest ratio between neighboring segments
    proximity : bool             cap sizes by the width of narrow faces
    mapper : callable or None    ``mapper(edge_mesh, function, jobs)``
                                 runs the per-edge jobs [(edge id,
                                 argument)] as ``function(edge_mesh, edge
                                 id, argument)`` and returns their values in
                                 job order; None: here, one after the
                                 other.  The values do not depend on where
                                 they ran (``SizingField.build`` gives its
                                 forked workers' mapper).

    Attributes (per edge id i, 0 <= i < len(edges))
    ----------
    edges[i] : Part.Edge
    params[i] : (k,) edge parameters of the nodes, increasing
    points[i] : (k, 3) world nodes; the end nodes are the vertices' points
    node_ids[i] : (k,) global node ids; vertex nodes are shared between edges
    sizes[i] : (k,) the graded target size at each node
    degenerated[i] : bool   a pole: params = (first, last), both nodes are the
                            vertex; faces subdivide it in uv (face_boundary)
    nodes : (N, 3) world coordinates of all global node ids
    faces : list of Part.Face
    """

    def __init__(self, shape_or_faces, global_size, min_size=None,
                 max_spanning_angle=None, layer_edges=None, growth_ratio=GROWTH_RATIO,
                 proximity=True, mapper=None):
        self.global_size = _positive(global_size, "global_size")
        self.min_size = None if min_size is None else _positive(min_size, "min_size")
        if self.min_size is not None and self.min_size > self.global_size:
            raise ValueError("min_size (%g) exceeds global_size (%g)"
                             % (self.min_size, self.global_size))
        if max_spanning_angle is not None:
            phi = float(max_spanning_angle)
            if not (0.0 < phi < 180.0):
                raise ValueError("max_spanning_angle must be in (0, 180) degrees, got %r"
                                 % max_spanning_angle)
            self.max_spanning_angle = phi
        else:
            self.max_spanning_angle = None
        self.proximity = bool(proximity)
        self.growth_ratio = float(growth_ratio)
        if not (self.growth_ratio > 1.0 and math.isfinite(self.growth_ratio)):
            raise ValueError("growth_ratio must be > 1, got %r" % growth_ratio)

        self._input_shape = shape_or_faces if (
            _is_shape(shape_or_faces) and shape_or_faces.ShapeType != "Face") else None
        self.faces = collect_faces(shape_or_faces)
        self._edges = ShapeRegistry()
        self._vertices = ShapeRegistry()
        self._edge_faces = {}
        for f in self.faces:
            for e in f.Edges:
                self._edge_faces.setdefault(self._edges.add(e), []).append(f)
        self.edges = self._edges.items
        self.degenerated = [bool(e.Degenerated) for e in self.edges]
        self._ends = []
        for e in self.edges:
            va, vb = self._end_vertices(e)
            self._ends.append((self._vertices.add(va), self._vertices.add(vb)))
        self.layer_sizes = self._resolve_layers(layer_edges or {})
        self._map = mapper or _serial_map
        try:
            self._mesh()
        finally:
            del self._map

    # -- identity ------------------------------------------------------------

    def edge_id(self, edge):
        """Id of `edge` (any orientation); ValueError if not on these faces."""
        if not _is_shape(edge, "Edge"):
            raise TypeError("expected a Part.Edge, got %r"
                            % getattr(edge, "ShapeType", type(edge).__name__))
        k = self._edges.find(edge)
        if k is None:
            raise ValueError("the edge is not on the given faces")
        return k

    def _resolve_layers(self, layer_edges):
        out = {}
        for key, alpha in dict(layer_edges).items():
            if isinstance(key, str):
                if self._input_shape is None or not key.startswith("Edge"):
                    raise ValueError("edge name %r needs a shape input (not a face list)"
                                     % key)
                try:
                    edge = self._input_shape.Edges[int(key[4:]) - 1]
                except (ValueError, IndexError):
                    raise ValueError("no edge named %r in the shape" % key)
                k = self.edge_id(edge)
            elif isinstance(key, (int, np.integer)) and not isinstance(key, bool):
                if not 0 <= key < len(self.edges):
                    raise ValueError("edge id %r out of range" % key)
                k = int(key)
            else:
                k = self.edge_id(key)
            out[k] = _positive(alpha, "boundary layer size alpha")
        return out

    @staticmethod
    def _end_vertices(e):
        """(vertex at FirstParameter, vertex at LastParameter)."""
        vs = e.Vertexes
        if len(vs) == 1:
            return vs[0], vs[0]
        if e.Degenerated:
            return vs[0], vs[-1]
        t0, t1 = e.ParameterRange
        p0 = _vec(e.valueAt(t0))
        d = [np.linalg.norm(_vec(v.Point) - p0) for v in vs]
        a = int(np.argmin(d))
        return vs[a], vs[1 - a] if len(vs) == 2 else vs[-1]

    # -- sizing --------------------------------------------------------------

    def _samples(self, e):
        """Parameters, arc lengths, curve-driven sizes and world points along
        one edge."""
        t0, t1 = e.ParameterRange
        try:
            curve_type = type(e.Curve).__name__
        except Exception:
            curve_type = "?"
        if curve_type in ("Line", "LineSegment"):
            k = 16
        else:
            k = 64
            try:
                k = int(min(512, max(64, 4 * e.Curve.NbKnots)))
            except Exception:
                pass
        t = np.linspace(t0, t1, k + 1)
        p = np.array([_vec(e.valueAt(float(x))) for x in t])
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        length = float(e.Length)
        if s[-1] > 0:
            s *= length / s[-1]
        h = np.full(len(t), self.global_size)
        phi = self.max_spanning_angle
        if phi is not None and curve_type not in ("Line", "LineSegment"):
            kappa = np.zeros(len(t))
            for j, x in enumerate(t.tolist()):
                try:
                    kappa[j] = abs(float(e.curvatureAt(x)))
                except Exception:
                    pass
            bent = kappa > 0
            if bent.any():
                # a curve bends along itself only: the fraction of a
                # cylinder's k1 direction (ratio 0); its segments run
                # at most EPS_LENGTH long, well within d_phi
                h[bent] = np.minimum(h[bent], curvature_target(1.0 / kappa[bent], phi, 0.0))
        if phi is not None:
            for f in self._edge_faces.get(self._edges.find(e), ()):
                radius, ratio = self._surface_radius(f, e, t)
                h = np.minimum(h, curvature_target(radius, phi, ratio))
        return t, s, h, curve_type, p

    def _proximity(self, samples, points):
        """Cap the sample sizes of every edge by the width of each face it
        bounds there (``core/sources/proximity.py``), in place; not below
        min_size (nor SLIVER_FRACTION of the global size): narrower faces
        are slivers it leaves alone.  The widths
        are measured from the sizing samples to polylines of the other edges
        within 3 % of the largest width that matters in deviation (the
        sizing samples alone are too coarse on a helix: 64 points on nine
        turns sag 0.3 mm, more than the thread's 0.125 mm strip)."""
        limit = self.global_size / PROXIMITY_FACTOR
        floor = max(self.min_size or 0.0, SLIVER_FRACTION * self.global_size)
        dense = {}

        def polyline(k, deflection):
            if (k, deflection) not in dense:
                try:
                    q = np.array([_vec(p) for p in
                                  self.edges[k].discretize(Deflection=deflection)])
                except Exception:
                    q = points[k]
                dense[k, deflection] = q if len(q) >= 2 else points[k]
            return dense[k, deflection]

        for f in self.faces:
            ids = []
            for e in f.Edges:
                k = self._edges.find(e)
                if k is not None and samples[k] is not None and k not in ids:
                    ids.append(k)
            if len(ids) < 2:
                continue
            deflection = 0.03 * limit
            while True:
                widths = face_widths([points[k] for k in ids],
                                     [polyline(k, deflection) for k in ids],
                                     [self._ends[k] for k in ids], limit)
                narrowest = min(float(w.min()) for w in widths)
                # a gap within a few deflections is not measured: measure
                # again with polylines a twentieth of it
                if narrowest >= 3.0 * deflection or deflection <= 1e-6 * self.global_size:
                    break
                deflection = max(narrowest / 20.0, 1e-6 * self.global_size)
            for k, w in zip(ids, widths):
                if np.isfinite(w).any():
                    cap = proximity_target(w, floor)
                    cap = np.minimum(cap, self._sag_caps(k, samples[k][0], w))
                    samples[k][2] = np.minimum(samples[k][2], cap)

    def _sag_caps(self, k, t, width):
        """Largest chord (world) at the edge parameters ``t`` whose sag stays
        within half the face's ``width`` there: sqrt(4 r w) for a radius of
        curvature r (sag = L^2 / 8 r).  Even a sliver gap below min_size
        needs it: two concentric arcs 0.001 apart in one loop (piattello's
        Face13) otherwise get chords that cross in uv, and no triangulation
        of that loop exists.  inf on lines and where the width is inf."""
        out = np.full(len(t), np.inf)
        e = self.edges[k]
        try:
            if type(e.Curve).__name__ in ("Line", "LineSegment"):
                return out
        except Exception:
            pass
        for j in np.nonzero(np.isfinite(width))[0]:
            try:
                kappa = abs(float(e.curvatureAt(float(t[j]))))
            except Exception:
                continue
            if kappa > 0:
                out[j] = math.sqrt(4.0 * width[j] / kappa)
        return out

    @staticmethod
    def _surface_radius(face, edge, t, samples=33):
        """Smallest principal radius of curvature of ``face`` along ``edge``
        (world), at the edge parameters ``t``: the edge's nodes are also the
        boundary of that surface, so they must honor its curvature (a torus
        seam circle of radius R + r would otherwise get sizes of the curve's
        own radius, several times the surface's tube radius r).

        Returns (radius, ratio), both (len(t),): ratio = |k2| / |k1| there
        (``curvature_ratio``), for the face's target fraction
        (``anisotropic_fraction``, the same rule as the face interior's
        quadtree leaves, so the boundary does not undercut the interior)."""
        if type(face.Surface).__name__ == "Plane":
            return np.full(len(t), np.inf), np.ones(len(t))
        try:
            c2d, a, b = face.curveOnSurface(edge)
        except Exception:
            return np.full(len(t), np.inf), np.ones(len(t))
        t0, t1 = float(t[0]), float(t[-1])
        ts = np.linspace(t0, t1, min(samples, len(t)))
        kmax = np.full(len(ts), np.nan)  # largest |principal curvature|, 1/world
        k1s = np.zeros(len(ts))
        k2s = np.zeros(len(ts))
        for j, x in enumerate(ts.tolist()):
            xp = a + (x - t0) * (b - a) / (t1 - t0) if t1 != t0 else a
            try:
                uv = c2d.value(float(xp))
                k1, k2 = face.curvatureAt(uv.x, uv.y)
                k = max(abs(k1), abs(k2))
            except Exception:
                continue
            if math.isfinite(k):
                kmax[j] = k
                k1s[j], k2s[j] = k1, k2
        # curvature_ratio is 1 where both vanish (k = 0), as a flat spot needs
        ok = np.isfinite(kmax)
        ratio = np.where(ok, curvature_ratio(k1s, k2s), np.nan)
        if not ok.any():
            return np.full(len(t), np.inf), np.ones(len(t))
        if not ok.all():
            # a failed evaluation (a cone's apex, a pole) takes the larger
            # curvature of its nearest evaluated neighbors on either side,
            # never the tightest of the whole edge (that sized a cone's
            # 160-long generatrix everywhere by its apex: 3x Gmsh's
            # triangles on OCC8842_cone)
            j = np.arange(len(ts))
            left = np.maximum.accumulate(np.where(ok, j, -1))
            right = np.minimum.accumulate(np.where(ok, j, len(ts))[::-1])[::-1]
            kl = np.where(left >= 0, kmax[np.clip(left, 0, None)], -np.inf)
            kr = np.where(right < len(ts), kmax[np.clip(right, None, len(ts) - 1)], -np.inf)
            ql = np.where(left >= 0, ratio[np.clip(left, 0, None)], -np.inf)
            qr = np.where(right < len(ts), ratio[np.clip(right, None, len(ts) - 1)], -np.inf)
            kmax = np.where(ok, kmax, np.maximum(kl, kr))
            ratio = np.where(ok, ratio, np.maximum(ql, qr))
        # conservative between samples: the larger curvature of the two
        # neighbors, and the larger ratio (the smaller fraction); a flat
        # spot (k = 0) interpolates like any other value
        khi = np.maximum(kmax, np.r_[kmax[1:], kmax[-1]])
        qhi = np.maximum(ratio, np.r_[ratio[1:], ratio[-1]])
        k_t = np.interp(t, ts, khi)
        with np.errstate(divide="ignore"):
            radius = np.where(k_t > 0, 1.0 / np.where(k_t > 0, k_t, 1.0), np.inf)
        return radius, np.interp(t, ts, qhi)

    def _mesh(self):
        n_edges = len(self.edges)
        lip = 2.0 * (self.growth_ratio - 1.0) / (self.growth_ratio + 1.0)
        samples = [None] * n_edges
        points = [None] * n_edges
        offsets = [0] * n_edges
        total = 0
        live = [i for i in range(n_edges) if not self.degenerated[i]]
        for i, out in zip(live, self._map(self, _samples_job, [(i, None) for i in live])):
            t, s, h, ctype, points[i] = out
            samples[i] = [t, s, h, ctype]
            offsets[i] = total
            total += len(t)
        if self.proximity:
            self._proximity(samples, points)
        for i, smp in enumerate(samples):
            if smp is None:
                continue
            if i in self.layer_sizes:
                smp[2][:] = self.layer_sizes[i]
            if self.min_size is not None:
                smp[2] = np.maximum(smp[2], self.min_size)
        n_vert = len(self._vertices.items)
        # Grading: h(x) <= h(y) + lip * dist(x, y) along the edge graph, where
        # lip = 2 (g - 1) / (g + 1) makes adjacent segments differ by <= g.
        # Multi-source Dijkstra over edge samples and vertices.
        hv = np.full(total + n_vert, np.inf)
        adj = [[] for _ in range(total + n_vert)]
        for i, smp in enumerate(samples):
            if smp is None:
                continue
            t, s, h, _ = smp
            o = offsets[i]
            hv[o:o + len(t)] = h
            ds = np.diff(s)
            for j in range(len(t) - 1):
                adj[o + j].append((o + j + 1, ds[j]))
                adj[o + j + 1].append((o + j, ds[j]))
            va, vb = self._ends[i]
            for node, v in ((o, va), (o + len(t) - 1, vb)):
                adj[node].append((total + v, 0.0))
                adj[total + v].append((node, 0.0))
        heap = [(hv[k], k) for k in range(total) if math.isfinite(hv[k])]
        heapq.heapify(heap)
        while heap:
            hk, k = heapq.heappop(heap)
            if hk > hv[k]:
                continue
            for nb, w in adj[k]:
                c = hk + lip * w
                if c < hv[nb]:
                    hv[nb] = c
                    heapq.heappush(heap, (c, nb))
        self.vertex_sizes = hv[total:]

        # Node placement and global ids: vertices first.
        self.nodes_list = [_vec(v.Point) for v in self._vertices.items]
        self.params, self.points, self.node_ids, self.sizes = [], [], [], []
        seg_count = [0] * n_edges
        for i, e in enumerate(self.edges):
            if samples[i] is not None:
                t, s, _, ctype = samples[i]
                o = offsets[i]
                samples[i][2] = hv[o:o + len(t)]
                seg_count[i] = self._segment_count(e, s, samples[i][2])
        self._ensure_loop_segments(seg_count)
        placed = dict(zip(live, self._map(self, _nodes_job, [
            (i, (samples[i][0], samples[i][1], samples[i][2], seg_count[i], samples[i][3]))
            for i in live])))
        for i, e in enumerate(self.edges):
            va, vb = self._ends[i]
            if samples[i] is None:
                t0, t1 = e.ParameterRange
                pv = self.nodes_list[va]
                self.params.append(np.array([t0, t1]))
                self.points.append(np.array([pv, pv]))
                self.node_ids.append(np.array([va, va]))
                self.sizes.append(np.full(2, np.nan))
                continue
            t, s, h, ctype = samples[i]
            tn, inner = placed[i]
            inner = list(inner)
            first = len(self.nodes_list)
            self.nodes_list.extend(inner)
            ids = np.concatenate([[va], np.arange(first, first + len(inner)), [vb]]).astype(int)
            self.params.append(tn)
            self.points.append(np.array([self.nodes_list[va]] + inner + [self.nodes_list[vb]]))
            self.node_ids.append(ids)
            self.sizes.append(np.interp(tn, t, h))
        self.nodes = np.array(self.nodes_list)
        del self.nodes_list
        self._merge_tangent_overlaps()

    #: Two edges leaving a vertex count as running together (a tangent end)
    #: when the first node of one is within this sine of the angle from the
    #: other's curve, seen from the vertex (and within the edges' tolerance).
    OVERLAP_SINE = math.sin(math.radians(5.0))

    @staticmethod
    def _param_on(edge, xyz):
        """(distance, edge parameter) of the point of `edge` nearest the world
        point `xyz` (OCC's extrema), or (inf, None) when OCC gives none."""
        import FreeCAD
        import Part
        try:
            d, _, info = edge.distToShape(Part.Vertex(FreeCAD.Vector(*map(float, xyz))))
            # nearest at an end vertex: OCC gives no edge parameter there
            t = info[0][2] if info[0][0] == "Edge" else None
            return float(d), (None if t is None else float(t))
        except Exception:
            return math.inf, None

    def _merge_tangent_overlaps(self):
        """Share nodes where two edges of one face leave a common vertex and
        run together within their BRep tolerance (a ground spring's tangent
        end: the plane's trim curve follows the tube's boundary for tens of
        millimetres, a few micrometres off it).

        Left alone, the face between them is a zero-width sliver whose uv
        boundary segments cross.  Here the stretch of the `slave` edge (the
        higher id) is given the `master` edge's nodes (ids and world points;
        parameters are their projections onto the slave, so the slave's other
        face sees them through its own pcurve): the faces on either side then
        share those segments directly, and ``face_boundary`` drops the
        resulting back-and-forth spike from the sliver face's loop.  Every
        node moved is within min(Edge.Tolerance) of both curves.  Records
        ``self.merged``: (slave id, master id, vertex id, nodes shared), and
        ``self.merged_nodes``: the ids of the shared nodes and of their
        vertices (the only nodes a spike may be cut at)."""
        self.merged = []
        self.merged_nodes = set()
        touched, masters = set(), set()
        ends = {}
        for i in range(len(self.edges)):
            if self.degenerated[i] or len(self.params[i]) < 3:
                continue
            va, vb = self._ends[i]
            if va == vb:
                continue
            ends.setdefault(va, []).append((i, 0))
            ends.setdefault(vb, []).append((i, 1))
        for v, at in ends.items():
            for x in range(len(at)):
                for y in range(x + 1, len(at)):
                    (m, me), (s, se) = sorted((at[x], at[y]))
                    # an edge whose nodes another edge copied keeps them
                    if (m, me) in touched or (s, se) in touched or s in masters:
                        continue
                    if not any(f2.isSame(f1) for f1 in self._edge_faces[m]
                               for f2 in self._edge_faces[s]):
                        continue
                    k = self._merge_end(m, me, s, se, v)
                    if k:
                        touched.update(((m, me), (s, se)))
                        masters.add(m)
                        self.merged.append((s, m, v, k))

    def _outward(self, i, end):
        """(params, points, ids, sizes) of edge i ordered from its `end`
        vertex (0: first parameter, 1: last) towards the other."""
        arrs = (self.params[i], self.points[i], self.node_ids[i], self.sizes[i])
        return tuple(a[::-1] for a in arrs) if end else arrs

    def _merge_end(self, m, me, s, se, v):
        """Give slave edge s, from its end `se` at vertex v, the nodes of
        master edge m (from its end `me`) while they lie on s within
        tolerance; returns the number of master nodes shared (0: none)."""
        tm, pm, im, _ = self._outward(m, me)
        ts, ps, ids, hs = self._outward(s, se)
        o = pm[0]
        # tangent at v: both first segments leave v in one direction
        dm, ds = pm[1] - o, ps[1] - o
        lm, ls = np.linalg.norm(dm), np.linalg.norm(ds)
        if not (lm > 0 and ls > 0):
            return 0
        if np.linalg.norm(np.cross(dm, ds)) > self.OVERLAP_SINE * lm * ls or dm @ ds <= 0:
            return 0
        em, es = self.edges[m], self.edges[s]
        tol = min(float(em.Tolerance), float(es.Tolerance))
        t_lo, t_hi = sorted((float(ts[0]), float(ts[-1])))
        sign = 1.0 if ts[-1] > ts[0] else -1.0
        shared, last_t = [], float(ts[0])
        for j in range(1, len(tm) - 1):
            d, t = self._param_on(es, pm[j])
            if (t is None or not d <= tol or not d <= self.OVERLAP_SINE * np.linalg.norm(pm[j] - o)
                    or not t_lo < t < t_hi or sign * (t - last_t) <= 0):
                break
            shared.append((j, t))
            last_t = t
        while shared:
            # the slave's own nodes up to the last shared one must lie on the
            # master within tolerance too (no bump of the slave is cut off)
            j, t = shared[-1]
            skip = sign * (ts - t) <= 0
            if all(self._param_on(em, p)[0] <= tol for p in ps[1:-1][skip[1:-1]]):
                break
            shared.pop()
        if not shared:
            return 0
        # the slave's first own node after the stretch keeps at least half
        # the last shared segment's length (its far vertex always stays)
        while shared:
            j, t = shared[-1]
            gap = 0.5 * np.linalg.norm(pm[j] - pm[j - 1])
            far = [sign * (tk - t) > 0 and np.linalg.norm(p - pm[j]) >= gap
                   for tk, p in zip(ts[1:], ps[1:])]
            if any(far):
                first = 1 + far.index(True)
                break
            shared.pop()
        if not shared:
            return 0
        js = [jj for jj, _ in shared]
        new_t = np.concatenate([[ts[0]], [tt for _, tt in shared], ts[first:]])
        new_p = np.vstack([ps[:1], pm[js], ps[first:]])
        new_i = np.concatenate([ids[:1], im[js], ids[first:]]).astype(int)
        order = np.argsort(ts)
        new_h = np.interp(new_t, ts[order], hs[order])
        if se:
            new_t, new_p, new_i, new_h = new_t[::-1], new_p[::-1], new_i[::-1], new_h[::-1]
        self.params[s], self.points[s], self.node_ids[s], self.sizes[s] = \
            new_t, new_p, new_i, new_h
        self.merged_nodes.update(int(x) for x in im[js])
        self.merged_nodes.add(int(ids[0]))
        return len(js)

    @staticmethod
    def _integral(s, h):
        """Cumulative integral of ds / h for h linear between samples."""
        ds = np.diff(s)
        h0, h1 = h[:-1], h[1:]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(np.abs(h1 - h0) > 1e-12 * h0,
                         ds * np.log(h1 / h0) / (h1 - h0), ds / h0)
        return np.concatenate([[0.0], np.cumsum(r)])

    @classmethod
    def _invert(cls, s, h, n):
        """Arc lengths of the n - 1 interior nodes at equal increments of
        N(s) = int ds / h, inverted exactly for h linear between samples:
        h(s) = h0 + m (s - s0) gives h = h0 exp(m (N - N0))."""
        cum = cls._integral(s, h)
        targets = np.linspace(0.0, cum[-1], n + 1)[1:-1]
        j = np.clip(np.searchsorted(cum, targets, side="right") - 1, 0, len(s) - 2)
        s0, h0, n0 = s[j], h[j], cum[j]
        ds = s[j + 1] - s0
        m = (h[j + 1] - h0) / np.where(ds > 0, ds, 1.0)
        x = targets - n0
        with np.errstate(over="ignore", invalid="ignore"):
            curved = np.abs(m * x) > 1e-9
            step = np.where(curved, h0 * np.expm1(m * x) / np.where(curved, m, 1.0), h0 * x)
        return np.clip(s0 + step, s0, s[j + 1])

    def _segment_count(self, e, s, h):
        a = self._integral(s, h)[-1]
        # the nearest count, but never segments more than EPS_LENGTH too long
        n = max(int(math.ceil(a / (1.0 + EPS_LENGTH) - 1e-6)), int(round(a)))
        closed = e.isClosed()
        return max(3 if closed else 1, n)

    def _ensure_loop_segments(self, seg_count):
        """Every wire needs at least 3 boundary segments in uv."""
        for _ in range(3):
            changed = False
            for f in self.faces:
                for w in f.Wires:
                    ids = [self._edges.find(e) for e in w.Edges]
                    live = [k for k in ids if k is not None and not self.degenerated[k]]
                    if live and sum(seg_count[k] for k in live) < 3:
                        k = max(live, key=lambda k: self.edges[k].Length)
                        seg_count[k] += 3 - sum(seg_count[j] for j in live)
                        changed = True
            if not changed:
                break

    def _place(self, e, t, s, h, n, ctype):
        """Edge parameters of n + 1 nodes at equal increments of int ds/h."""
        sk = self._invert(s, h, n)
        t0, t1 = t[0], t[-1]
        if ctype in ("Line", "LineSegment"):
            tk = t0 + (t1 - t0) * sk / s[-1]
        else:
            tk = np.empty(len(sk))
            for j, x in enumerate(sk):
                try:
                    tk[j] = e.getParameterByLength(float(x))
                except Exception:
                    tk[j] = np.interp(x, s, t)
            fallback = ~((tk > t0) & (tk < t1))
            tk[fallback] = np.interp(sk[fallback], s, t)
            tk = np.sort(tk)
        return np.concatenate([[t0], tk, [t1]])

    def _faithful_in_uv(self, i, tn):
        """Edge parameters ``tn`` (increasing) of edge i with segments halved
        until, on every non-planar face the edge bounds (where its pcurve is
        not a line), each straight uv chord between consecutive nodes stays
        near the pcurve: the surface points at the chord's midpoint and at
        the pcurve's parameter midpoint within UV_CHORD_DEVIATION of the
        segment's world length (see UV_CHORD_DEVIATION).  Adds at most
        max(UV_CHORD_MAX_ADDED, len(tn)) nodes."""
        e = self.edges[i]
        maps = []
        for f in self._edge_faces.get(i, ()):
            try:
                if type(f.Surface).__name__ == "Plane":
                    continue
                c2d, a, b = f.curveOnSurface(e)
                if type(c2d).__name__ == "Line2d":
                    continue  # every uv chord lies on the pcurve
                maps.append((f.Surface, c2d, float(a), float(b)))
            except Exception:
                continue
        if not maps:
            return tn
        t0, t1 = float(tn[0]), float(tn[-1])
        tiny = 1e-9 * max(float(e.BoundBox.DiagonalLength), 1e-300)
        budget = max(UV_CHORD_MAX_ADDED, len(tn))
        tn = [float(x) for x in tn]
        pts = {x: _vec(e.valueAt(x)) for x in tn}

        def uv_at(c2d, a, b, x):
            # edge parameters map linearly onto the pcurve's range
            q = c2d.value(a + (x - t0) * (b - a) / (t1 - t0) if t1 != t0 else a)
            return np.array([q.x, q.y])

        for _ in range(UV_CHORD_ROUNDS):
            split = []
            for x0, x1 in zip(tn[:-1], tn[1:]):
                if len(split) >= budget:
                    break
                length = float(np.linalg.norm(pts[x1] - pts[x0]))
                if not length > tiny:
                    continue
                xm = 0.5 * (x0 + x1)
                for surface, c2d, a, b in maps:
                    try:
                        chord = 0.5 * (uv_at(c2d, a, b, x0) + uv_at(c2d, a, b, x1))
                        on = uv_at(c2d, a, b, xm)
                        off = (_vec(surface.value(float(chord[0]), float(chord[1])))
                               - _vec(surface.value(float(on[0]), float(on[1]))))
                    except Exception:
                        continue
                    if np.linalg.norm(off) > UV_CHORD_DEVIATION * length:
                        split.append(xm)
                        pts[xm] = _vec(e.valueAt(xm))
                        break
            if not split:
                break
            budget -= len(split)
            tn = sorted(tn + split)
            if budget <= 0:
                break
        return np.array(tn)

    # -- face side -----------------------------------------------------------

    def occurrence_nodes(self, occurrence):
        """Nodes of one edge occurrence of a face loop (a face.LoopEdge), in
        loop order: (edge id, params (k,), uv (k, 2), xyz (k, 3), ids (k,))."""
        i = self.edge_id(occurrence.edge)
        t = self.params[i]
        xyz = self.points[i]
        ids = self.node_ids[i]
        if occurrence.t_start > occurrence.t_end:
            t, xyz, ids = t[::-1], xyz[::-1], ids[::-1]
        lo, hi = sorted((occurrence.t_start, occurrence.t_end))
        t0, t1 = self.params[i][0], self.params[i][-1]
        if abs(lo - t0) > 1e-9 * max(1.0, abs(t1 - t0)) or abs(hi - t1) > 1e-9 * max(1.0, abs(t1 - t0)):
            # pcurve range differs from the edge range (not SameRange): map linearly
            tp = lo + (t - t0) * (hi - lo) / (t1 - t0)
        else:
            tp = t
        return i, t, occurrence.uv(tp), xyz, ids


def _serial_map(edge_mesh, function, jobs):
    """EdgeMesh's default mapper: the jobs here, in order."""
    return [function(edge_mesh, i, arg) for i, arg in jobs]


def _samples_job(edge_mesh, i, arg):
    """Job: edge i's sizing samples (EdgeMesh._samples) on the EdgeMesh
    being built (or a forked copy of it)."""
    return edge_mesh._samples(edge_mesh.edges[i])


def _nodes_job(edge_mesh, i, arg):
    """Job: edge i's node parameters and inner world nodes (k, 3) from its
    samples ``arg`` = (t, s, h, segment count, curve type)."""
    t, s, h, n, ctype = arg
    e = edge_mesh.edges[i]
    tn = edge_mesh._faithful_in_uv(i, edge_mesh._place(e, t, s, h, n, ctype))
    inner = np.array([_vec(e.valueAt(float(x))) for x in tn[1:-1]]).reshape(-1, 3)
    return tn, inner


class BoundaryLoop:
    """One boundary loop of a face, as nodes in uv (closed implicitly).

    uv (k, 2), xyz (k, 3) world, node_ids (k,), sizes (k,) world lengths;
    per segment i (node i -> node (i+1) % k): edge_ids (k,), pole (k,) bool
    (degenerated edge: both ends are the same world point), seam (k,) bool.
    outer: True for the outer loop (counter-clockwise in uv), else a hole
    (clockwise).
    """

    def __init__(self, uv, xyz, node_ids, edge_ids, pole, seam, outer):
        self.uv = uv
        self.xyz = xyz
        self.node_ids = node_ids
        self.edge_ids = edge_ids
        self.pole = pole
        self.seam = seam
        self.outer = outer
        self.segment_lengths = np.linalg.norm(np.roll(xyz, -1, axis=0) - xyz, axis=1)
        self.sizes = _vertex_sizes(self.segment_lengths, pole)


def _vertex_sizes(seg, pole):
    """Mean of the two adjacent segment lengths; pole segments (length 0 by
    construction) are ignored, and nodes between two pole segments take the
    size of the nearest node that has one along the loop."""
    seg = np.where(pole, np.nan, seg)
    prev = np.roll(seg, 1)
    both = np.vstack([prev, seg])
    count = np.sum(~np.isnan(both), axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        size = np.where(count > 0, np.nansum(both, axis=0) / count, np.nan)
    bad = np.isnan(size)
    if bad.any() and not bad.all():
        good = np.flatnonzero(~bad)
        k = len(size)
        for j in np.flatnonzero(bad):
            d = np.minimum((good - j) % k, (j - good) % k)
            size[j] = size[good[np.argmin(d)]]
    return size


class FaceBoundary:
    """Boundary of one face in uv: `loops` (BoundaryLoop, the outer first).

    `uv`, `xyz`, `sizes`, `node_ids`: all loops' nodes stacked, for the
    background mesh (size at each boundary vertex = mean adjacent 3D segment
    length)."""

    def __init__(self, domain, loops):
        self.domain = domain
        self.loops = loops
        self.uv = np.vstack([lp.uv for lp in loops])
        self.xyz = np.vstack([lp.xyz for lp in loops])
        self.sizes = np.concatenate([lp.sizes for lp in loops])
        self.node_ids = np.concatenate([lp.node_ids for lp in loops])


def face_boundary(face_domain, edge_mesh):
    """Boundary of `face_domain` built from the shared nodes of `edge_mesh`.

    Each loop of the domain becomes a BoundaryLoop whose nodes are the edge
    nodes (world points and ids identical for every face of an edge) with uv
    from this face's pcurves.  A pole (degenerated edge) is subdivided in uv
    into about POLE_FAN segments per full turn of the face's parameter range
    (so the 3D fan around the pole has angles near 60 degrees); all its
    nodes carry the pole's vertex id and world point.  Raises ValueError when
    a loop edge is not in `edge_mesh`."""
    loops = []
    # edges given another edge's nodes (EdgeMesh._merge_tangent_overlaps)
    slaves = {sl for sl, _, _, _ in getattr(edge_mesh, "merged", ())}
    for lp in face_domain.loops:
        parts = [edge_mesh.occurrence_nodes(le) for le in lp.edges]
        # A pole becomes a fan of triangles around one world point: about
        # POLE_FAN segments per full turn of the parameter give fan angles
        # near 60 degrees (finer pole spacing only makes slivers in 3D).
        umin, umax, vmin, vmax = face_domain.bounds
        for k, le in enumerate(lp.edges):
            if not le.degenerated:
                continue
            i, t, uv, xyz, ids = parts[k]
            du, dv = np.abs(uv[-1] - uv[0])
            turn = du / max(umax - umin, 1e-300) + dv / max(vmax - vmin, 1e-300)
            n = int(min(64, max(2, round(POLE_FAN * turn))))
            tt = np.linspace(t[0], t[-1], n + 1)
            tp = np.linspace(le.t_start, le.t_end, n + 1)
            parts[k] = (i, tt, le.uv(tp), np.repeat(xyz[:1], n + 1, axis=0),
                        np.repeat(ids[:1], n + 1))
        uv, xyz, nid, eid, pole, seam = [], [], [], [], [], []
        for le, (i, t, uvk, xk, idk) in zip(lp.edges, parts):
            m = len(t) - 1  # drop the last node: the next occurrence starts there
            uv.append(uvk[:m])
            xyz.append(xk[:m])
            nid.append(idk[:m])
            eid.append(np.full(m, i))
            pole.append(np.full(m, le.degenerated))
            seam.append(np.full(m, le.seam))
        arrays = [np.vstack(uv), np.vstack(xyz), np.concatenate(nid), np.concatenate(eid),
                  np.concatenate(pole), np.concatenate(seam)]
        if slaves.intersection(int(i) for i, _, _, _, _ in parts):
            tol = max([le.tolerance() for le in lp.edges] + [1e-7 * face_domain.scale])
            arrays = _drop_spikes(arrays, face_domain, 2.0 * tol, edge_mesh.merged_nodes)
        loops.append(BoundaryLoop(*arrays, lp.outer))
    return FaceBoundary(face_domain, loops)


def _drop_spikes(arrays, domain, tol, tips):
    """Remove the back-and-forth spikes of one loop: node i, one of the ids
    `tips`, whose neighbors are one node (the same id) at one place (world
    gap of their uv within `tol`, so a seam's two sides, a period apart,
    stay).  Such spikes are
    left where EdgeMesh gave two edges of the face the same nodes along a
    stretch where they run together (`EdgeMesh.merged`): the face there has
    no width, and its neighbors share those segments directly.  `arrays`:
    [uv, xyz, node ids, edge ids, pole, seam] of the loop (per node; the
    segment attributes are of the segment leaving the node); returns them
    with each spike's tip and its second visit of the base node removed
    (the base node keeps the attributes of the segment leaving the spike)."""
    uv, xyz, nid, eid, pole, seam = arrays
    keep = list(range(len(nid)))
    k, clean = 0, 0
    while clean < len(keep) and len(keep) > 3:
        n = len(keep)
        k %= n
        a, b, c = keep[k - 1], keep[k], keep[(k + 1) % n]
        if (nid[a] != nid[c] or nid[b] == nid[a] or pole[a] or pole[b] or int(nid[b]) not in tips
                or domain._world_gap(uv[a], uv[c]) > tol):
            k, clean = k + 1, clean + 1
            continue
        # node a stays, with the segment attributes of c (leaving the spike)
        eid[a], pole[a], seam[a] = eid[c], pole[c], seam[c]
        for x in sorted((k, (k + 1) % n), reverse=True):
            del keep[x]
        k, clean = max(k - 1, 0), 0
    if len(keep) == len(nid):
        return arrays
    keep = np.array(sorted(keep)) if keep else np.zeros(0, dtype=int)
    return [a[keep] for a in (uv, xyz, nid, eid, pole, seam)]


def _positive(x, what):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise TypeError("%s must be a number, got %r" % (what, x))
    if not (v > 0 and math.isfinite(v)):
        raise ValueError("%s must be a positive finite length, got %r" % (what, x))
    return v
