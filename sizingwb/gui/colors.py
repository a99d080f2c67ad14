"""Colour maps and the log scale of sizing-function overlays (numpy only).

Sizes span 1:1000 (a boundary layer's first size against the global size),
so colours and iso-levels follow log(size).  Nothing here needs Qt, Coin or
FreeCAD: the module is importable (and tested) headless.

* :data:`VIRIDIS`: the viridis colour map (van der Walt & Smith, CC0),
  17 control colours, interpolated linearly in RGB by :func:`colormap`.
* :class:`LogScale`: size (world length) <-> position t in [0, 1] on a log
  axis, and colours of sizes.
* :func:`nice_levels`: round iso-levels (1, 2, 5 x 10^k, coarser or finer as
  the range asks) inside a size range.
* :data:`SOURCE_COLORS`: one fixed colour per sizing-vertex source.
"""

import math

import numpy as np

__all__ = ["VIRIDIS", "GAMMA_TABLE", "RATIO_TABLE", "SOURCE_COLORS", "colormap",
           "LogScale", "LinearScale", "nice_levels", "format_size", "source_color"]


def _hex_table(codes):
    return np.array([[int(c[i:i + 2], 16) / 255.0 for i in (0, 2, 4)] for c in codes])


#: viridis sampled at t = 0, 1/16, ..., 1 (RGB in [0, 1]); small t is dark purple.
VIRIDIS = _hex_table([
    "440154", "48186a", "472d7b", "424086", "3b528b", "33638d", "2c728e", "26828e",
    "21918c", "1fa088", "28ae80", "3fbc73", "5ec962", "84d44b", "addc30", "d8e219",
    "fde725"])

#: Colour (RGB in [0, 1]) per sizing-vertex source (BackgroundMesh.sources).
SOURCE_COLORS = {
    "corner": (0.55, 0.55, 0.55),
    "boundary": (0.10, 0.35, 0.95),
    "layer": (0.90, 0.10, 0.10),
    "transition": (1.00, 0.55, 0.00),
    "curvature": (0.00, 0.75, 0.20),
}
_OTHER_SOURCE = (0.85, 0.00, 0.85)

#: Colour of a NaN size (no value).
NAN_COLOR = (0.6, 0.6, 0.6)


def source_color(source):
    """RGB of a sizing-vertex source name (magenta for an unknown one)."""
    return SOURCE_COLORS.get(str(source), _OTHER_SOURCE)


def colormap(t, table=None):
    """RGB colours (m, 3) in [0, 1] at positions t (m,), clipped to [0, 1],
    linearly interpolated between the control colours of `table` (default
    :data:`VIRIDIS`); NaN positions get :data:`NAN_COLOR`."""
    table = VIRIDIS if table is None else np.asarray(table, dtype=float)
    if table.ndim != 2 or table.shape[1] != 3 or len(table) < 2:
        raise ValueError("a colour table must be (k >= 2, 3) RGB rows")
    t = np.atleast_1d(np.asarray(t, dtype=float))
    nan = np.isnan(t)
    x = np.clip(np.where(nan, 0.0, t), 0.0, 1.0) * (len(table) - 1)
    i = np.minimum(x.astype(int), len(table) - 2)
    f = (x - i)[:, None]
    out = (1.0 - f) * table[i] + f * table[i + 1]
    out[nan] = NAN_COLOR
    return out


#: Quality gamma: red (0) through yellow (0.5) to green (1), linear in RGB.
GAMMA_TABLE = np.array([[1.0, 0.0, 0.1], [1.0, 0.8, 0.1], [0.0, 0.8, 0.1]])
#: Size conformance (edge length / target, on a log axis centred on 1):
#: blue (too small) through light grey (on target) to red (too long).
RATIO_TABLE = np.array([[0.23, 0.30, 0.75], [0.87, 0.87, 0.87], [0.71, 0.02, 0.15]])


class LinearScale:
    """A linear axis from `dmin` to `dmax`: ``t(x) = (x - dmin) / (dmax -
    dmin)`` clipped to [0, 1]; the same interface as :class:`LogScale` (for
    quality measures: gamma, angles)."""

    def __init__(self, dmin, dmax):
        lo, hi = float(dmin), float(dmax)
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise ValueError("a linear scale needs finite dmin < dmax, got %r, %r"
                             % (dmin, dmax))
        self.dmin, self.dmax = lo, hi

    def t(self, x):
        """Positions in [0, 1] (array) of values x; NaN stays NaN."""
        return np.clip((np.asarray(x, dtype=float) - self.dmin) / (self.dmax - self.dmin),
                       0.0, 1.0)

    def size(self, t):
        """Inverse of :meth:`t`."""
        return self.dmin + np.asarray(t, dtype=float) * (self.dmax - self.dmin)

    def colors(self, x, table=None):
        """RGB colours (m, 3) of values x (m,)."""
        return colormap(self.t(np.atleast_1d(x)), table)

    def __repr__(self):
        return "LinearScale(%g, %g)" % (self.dmin, self.dmax)


class LogScale:
    """A log axis from `dmin` to `dmax` (positive world lengths).

    ``t(d) = (log d - log dmin) / (log dmax - log dmin)``, clipped to [0, 1].
    A degenerate range (dmin == dmax, a constant field) is widened by a
    factor 1.25 each way so colours stay defined.
    """

    def __init__(self, dmin, dmax):
        try:
            lo, hi = float(dmin), float(dmax)
        except (TypeError, ValueError):
            raise TypeError("dmin and dmax must be numbers, got %r, %r" % (dmin, dmax))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0 and hi > 0):
            raise ValueError("a log scale needs finite positive sizes, got %r, %r"
                             % (dmin, dmax))
        if hi < lo:
            raise ValueError("dmax (%g) is below dmin (%g)" % (hi, lo))
        if hi <= lo * (1.0 + 1e-9):
            lo, hi = lo / 1.25, hi * 1.25
        self.dmin, self.dmax = lo, hi
        self._l0 = math.log(lo)
        self._span = math.log(hi) - self._l0

    @classmethod
    def of(cls, values):
        """The scale spanning the finite positive entries of `values`."""
        v = np.asarray(values, dtype=float).ravel()
        v = v[np.isfinite(v) & (v > 0)]
        if len(v) == 0:
            raise ValueError("no finite positive size to scale")
        return cls(v.min(), v.max())

    def t(self, d):
        """Positions in [0, 1] (array) of sizes d; NaN where d <= 0 or NaN."""
        d = np.asarray(d, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (np.log(np.where(d > 0, d, np.nan)) - self._l0) / self._span
        return np.clip(t, 0.0, 1.0)

    def size(self, t):
        """Inverse of :meth:`t`: the size at positions t (array)."""
        return np.exp(self._l0 + np.asarray(t, dtype=float) * self._span)

    def colors(self, d, table=None):
        """RGB colours (m, 3) of sizes d (m,)."""
        return colormap(self.t(np.atleast_1d(d)), table)

    def __repr__(self):
        return "LogScale(%g, %g)" % (self.dmin, self.dmax)


# Mantissa sets per decade, finest first; nice_levels takes the finest that
# gives at most n levels.
_MANTISSAS = ((1, 1.5, 2, 3, 4, 5, 6, 7, 8, 9), (1, 1.5, 2, 3, 5, 7), (1, 2, 5), (1, 3), (1,))


def nice_levels(dmin, dmax, n=8):
    """Round iso-levels inside [dmin, dmax] for a log axis, at most `n`.

    Levels are m x 10^k with m from the finest of {1..9}, {1, 1.5, 2, 3, 5,
    7}, {1, 2, 5}, {1, 3}, {1} giving at most n levels, or every 10^s-th
    decade for huge ranges.  A range too narrow for two such levels gets
    evenly spaced round levels (step 1, 2 or 5 x 10^k).  Returns a sorted
    list of floats; [dmin] for a constant field.
    """
    lo, hi = float(dmin), float(dmax)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0 and hi > 0):
        raise ValueError("nice_levels needs finite positive sizes, got %r, %r" % (dmin, dmax))
    if hi < lo:
        raise ValueError("dmax (%g) is below dmin (%g)" % (hi, lo))
    n = int(n)
    if n < 1:
        raise ValueError("n must be >= 1")
    if hi <= lo * (1.0 + 1e-9):
        return [_round_sig(lo)]
    tol = 1e-9
    k0, k1 = math.floor(math.log10(lo)) - 1, math.ceil(math.log10(hi)) + 1
    best = None
    for mset in _MANTISSAS:
        levels = [m * 10.0 ** k for k in range(k0, k1 + 1) for m in mset]
        levels = sorted(_round_sig(x) for x in levels
                        if lo * (1 - tol) <= x <= hi * (1 + tol))
        if len(levels) <= n:
            best = levels
            break
    if best is None:  # even decades are too many: every s-th decade
        s = 2
        while True:
            levels = [10.0 ** k for k in range(k0, k1 + 1) if k % s == 0
                      and lo * (1 - tol) <= 10.0 ** k <= hi * (1 + tol)]
            if len(levels) <= n:
                best = levels
                break
            s += 1
    if len(best) >= 2 or n == 1:
        return best[:n] if best else [_round_sig(math.sqrt(lo * hi))]
    # Narrow range: evenly spaced round levels.
    raw = (hi - lo) / max(n - 1, 1)
    e = 10.0 ** math.floor(math.log10(raw))
    step = next(m * e for m in (1, 2, 5, 10) if m * e >= raw)
    first = math.ceil(lo / step - tol) * step
    levels = []
    x = first
    while x <= hi * (1 + tol) and len(levels) < n:
        levels.append(_round_sig(x))
        x += step
    return levels or [_round_sig(math.sqrt(lo * hi))]


def _round_sig(x, digits=12):
    if x == 0:
        return 0.0
    return round(x, digits - 1 - int(math.floor(math.log10(abs(x)))))


def format_size(d):
    """A short label for a size: 3 significant digits, no trailing zeros."""
    d = float(d)
    if d == 0 or 1e-3 <= abs(d) < 1e5:
        s = "%.3g" % d
        if "e" in s:
            s = "%.0f" % d
        return s
    return "%.2g" % d
