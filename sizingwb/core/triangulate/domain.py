"""The input of the triangulator: one face domain in uv.

A :class:`Domain` holds the fixed boundary nodes (uv), the sizing function
(world lengths) and the surface metric (first fundamental form), and checks
them once so that the meshing kernel can trust its input.
"""

from dataclasses import dataclass, field
from typing import Callable, Optional, Sequence

import math

import numpy as np

__all__ = ["Domain", "signed_area"]


def signed_area(loop):
    """Signed area (uv units squared) of a closed polygon given as (k, 2) nodes.

    Positive for a counter-clockwise loop; the last node connects to the first.
    """
    p = np.asarray(loop, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


@dataclass
class Domain:
    """One face domain in the parameter space (u, v) of a surface.

    loops
        list of (k_i, 2) arrays of fixed boundary nodes in uv. ``loops[0]`` is
        the outer loop (counter-clockwise), the others are holes (clockwise).
        Each loop is closed implicitly (its last node connects to its first).
        The nodes are kept exactly and appear first in the output, in order.
        Periodic faces come "cut open" along the seam: the seam is part of
        the outer loop twice, once on each side.
    size
        ``size(u, v) -> float``: the sizing function, a target edge length in
        world units (the paper's ``d_x = f(x, y)``). Must return finite > 0.
    metric
        ``metric(uv (m, 2)) -> (m, 3)`` the first fundamental form (E, F, G)
        at each uv point; ``None`` means the identity (uv is world).
    sizes
        optional batched ``sizes(uv (m, 2)) -> (m,)``, used where the
        triangulator can batch its size queries.
    xyz
        optional ``xyz(uv (m, 2)) -> (m, 3)`` world points; when given, the
        optimisation measures element quality on the world triangles.
    size_grad
        optional ``size_grad(u, v) -> (h, dh/du, dh/dv)``: the same sizing
        function with its exact gradient (per uv unit), or None at points
        where it has none. When given, the triangulator answers its size
        queries from an error-controlled cache built from it (see
        ``sizecache``); without it every query goes to ``size``.
    size_sites
        optional (k, 3) array of (u, v, h): the points where the sizing
        function is not smooth (the sizing vertices of a background mesh) and
        their sizes; the cache never smooths over them (see ``sizecache``).
    size_scale
        optional ``(su, sv)``: the plane ``(su u, sv v)`` the sizing
        function's natural neighbors live in (``BackgroundMesh.scale``);
        the cache measures what is near a site there.  None: uv itself.
    d1
        optional scalar ``d1(u, v) -> (xyz, xu, xv)``: the world point and
        the two tangents as 3-tuples. When given (and the metric is not
        constant) each front point is corrected onto its world position.
    normal
        optional batched ``normal(uv (m, 2)) -> (m, 3)``: the unit surface
        normal along Su x Sv (the side counter-clockwise uv triangles face),
        any finite limit or 0 where it is undefined (a pole). With ``xyz``,
        the optimisation refuses a world triangle that faces against the
        normals at its vertices: near a pole a triangle counter-clockwise in
        uv can be inverted in world.
    normal_at
        optional scalar ``normal_at(u, v) -> (nx, ny, nz)``: ``normal`` at
        one point, for the optimiser's trial positions (the batched call
        costs numpy's per-call overhead for every single point: a third of
        CrankArm's optimisation time).  Without it, ``normal`` is called
        with one row.
    metric_grid
        optional ``metric_grid(us, vs) -> (len(vs) * len(us), 3)``: ``metric``
        on the tensor grid of the 1-D arrays ``us`` and ``vs``, in
        ``numpy.meshgrid(us, vs)`` order (faster on some surfaces; the
        metric grid of the triangulator uses it).
    max_spanning_angle
        optional maximum spanning angle phi in degrees, in (0, 180) (the
        paper's eqs. 8-9): with ``normal`` and ``xyz``, the final pass
        splits every unconstrained edge whose end normals differ by more
        than phi where its target size is below the edge's own d_phi
        (``FrontalMesher``'s ``_refine_spanning``).  None: no such check.
    min_size
        optional floor of the sizing function (world length, >= 0): the
        spanning-angle check splits no edge shorter than twice it.
    pole_segments
        optional, one sequence of booleans per loop; ``pole_segments[i][j]``
        marks the segment from node j to node j + 1 of loop i as a pole (all
        of its uv nodes map to one world point). Such segments are meshed with
        exactly one (necessarily zero-area in world) triangle each and never
        measured as degenerate in uv.
    seam_segments
        optional, like ``pole_segments``: marks the segments that lie on a
        seam (the two uv copies of one world edge of a periodic face). The
        front starts from them first, so the element lattice is aligned with
        the seam and continues across it in world (see ``frontal``).
    """

    loops: Sequence
    size: Callable[[float, float], float]
    metric: Optional[Callable] = None
    sizes: Optional[Callable] = None
    xyz: Optional[Callable] = None
    pole_segments: Optional[Sequence] = None
    seam_segments: Optional[Sequence] = None
    size_grad: Optional[Callable] = None
    size_sites: Optional[object] = None
    size_scale: Optional[tuple] = None
    d1: Optional[Callable] = None
    normal: Optional[Callable] = None
    normal_at: Optional[Callable] = None
    metric_grid: Optional[Callable] = None
    max_spanning_angle: Optional[float] = None
    min_size: Optional[float] = None
    _checked: bool = field(default=False, init=False, repr=False)

    def check(self):
        """Validate and normalise the input; raise ValueError/TypeError.

        After the call ``self.loops`` is a list of float (k, 2) arrays and
        ``self.pole_segments`` and ``self.seam_segments`` lists of bool
        arrays (one per loop).
        """
        if not callable(self.size):
            raise TypeError("Domain.size must be a callable size(u, v) -> float")
        for name in ("metric", "sizes", "xyz", "size_grad", "d1", "normal", "normal_at",
                     "metric_grid"):
            f = getattr(self, name)
            if f is not None and not callable(f):
                raise TypeError(f"Domain.{name} must be callable or None")
        self.max_spanning_angle = self._number(
            "max_spanning_angle", "a number of degrees", "in (0, 180) degrees",
            lambda x: 0.0 < x < 180.0)
        self.min_size = self._number("min_size", "a length", "a finite length >= 0",
                                     lambda x: x >= 0.0 and math.isfinite(x))
        if isinstance(self.loops, np.ndarray) and self.loops.ndim == 2:
            raise TypeError("Domain.loops must be a list of (k, 2) arrays, "
                            "not a single array")
        loops = []
        for i, loop in enumerate(self.loops):
            a = np.asarray(loop, dtype=float)
            if a.ndim != 2 or a.shape[1] != 2:
                raise ValueError(f"loop {i} must have shape (k, 2), got {a.shape}")
            if len(a) < 3:
                raise ValueError(f"loop {i} needs at least 3 nodes, has {len(a)}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"loop {i} has non-finite coordinates")
            if np.any(np.all(a == np.roll(a, -1, axis=0), axis=1)):
                raise ValueError(f"loop {i} repeats a node consecutively "
                                 "(zero-length segment in uv)")
            area = signed_area(a)
            if i == 0 and not area > 0:
                raise ValueError("the outer loop (loops[0]) must be "
                                 "counter-clockwise (positive uv area)")
            if i > 0 and not area < 0:
                raise ValueError(f"hole loop {i} must be clockwise "
                                 "(negative uv area)")
            loops.append(a)
        if not loops:
            raise ValueError("Domain needs at least the outer loop")
        allpts = np.concatenate(loops)
        if len(np.unique(allpts, axis=0)) != len(allpts):
            raise ValueError("boundary nodes must be distinct in uv "
                             "(a seam appears as two different uv copies)")
        self.loops = loops
        if self.size_sites is not None:
            sites = np.asarray(self.size_sites, dtype=float)
            if sites.ndim != 2 or sites.shape[1] != 3 or not np.all(np.isfinite(sites)):
                raise ValueError("Domain.size_sites must be a finite (k, 3) array "
                                 "of (u, v, size)")
            self.size_sites = sites
        self.pole_segments = _segment_flags(self.pole_segments, loops, "pole_segments")
        self.seam_segments = _segment_flags(self.seam_segments, loops, "seam_segments")
        u0, v0 = allpts.min(axis=0)
        u1, v1 = allpts.max(axis=0)
        s = self.size(float(0.5 * (u0 + u1)), float(0.5 * (v0 + v1)))
        if not isinstance(s, (float, int, np.floating, np.integer)):
            raise TypeError("Domain.size(u, v) must return a float")
        self._checked = True
        return self

    def _number(self, name, kind, rule, valid):
        """The float of field ``name`` (None stays None): TypeError unless
        it is ``kind``, ValueError unless ``valid(x)`` (it must be
        ``rule``)."""
        value = getattr(self, name)
        if value is None:
            return None
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise TypeError(f"Domain.{name} must be {kind} or None, got {value!r}")
        if not valid(x):
            raise ValueError(f"Domain.{name} must be {rule}, got {x!r}")
        return x

    @property
    def n_boundary(self):
        """Number of fixed boundary nodes (they come first in the output)."""
        return int(sum(len(a) for a in self.loops))

    def boundary_nodes(self):
        """(n_boundary, 2) uv nodes of all loops, in order."""
        return np.concatenate([np.asarray(a, dtype=float) for a in self.loops])

    def area(self):
        """Area in uv of the domain (outer loop minus the holes)."""
        return float(sum(signed_area(a) for a in self.loops))


def _segment_flags(flags, loops, name):
    """One bool array per loop (all False when ``flags`` is None)."""
    if flags is None:
        return [np.zeros(len(a), dtype=bool) for a in loops]
    if len(flags) != len(loops):
        raise ValueError(f"{name} needs one entry per loop")
    out = []
    for i, (m, a) in enumerate(zip(flags, loops)):
        m = np.asarray(m, dtype=bool).reshape(-1)
        if len(m) != len(a):
            raise ValueError(f"{name}[{i}] must have one flag "
                             f"per segment ({len(a)}), got {len(m)}")
        out.append(m)
    return out


def check_size_value(h, u, v):
    """Return ``h`` as a float, or raise ValueError if it is not finite > 0."""
    h = float(h)
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"size({u!r}, {v!r}) returned {h!r}; the sizing "
                         "function must be finite and > 0")
    return h
