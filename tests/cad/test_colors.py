"""Colour map, log scale and iso-levels of the overlay (sizingwb.gui.colors).

numpy only; lives beside the display tests because both feed the overlay.
"""

import math

import numpy as np
import pytest

from sizingwb.gui.colors import (VIRIDIS, LogScale, colormap, format_size, nice_levels,
                                 source_color, SOURCE_COLORS)


def test_log_scale_is_monotone_and_logarithmic():
    s = LogScale(0.05, 50.0)
    d = np.sort(np.random.default_rng(1).uniform(0.05, 50.0, 500))
    t = s.t(d)
    assert np.all(np.diff(t) >= 0)
    assert s.t(0.05) == pytest.approx(0.0) and s.t(50.0) == pytest.approx(1.0)
    assert s.t(math.sqrt(0.05 * 50.0)) == pytest.approx(0.5)   # geometric mean -> middle
    assert s.t(5.0) - s.t(0.5) == pytest.approx(1.0 / 3.0)     # a decade is a third of 1:1000
    assert np.allclose(s.size(t), d)
    assert s.t(1e-9) == 0.0 and s.t(1e9) == 1.0                # clipped
    assert np.isnan(s.t(-1.0))


def test_log_scale_of_values_and_bad_input():
    s = LogScale.of([3.0, np.nan, 0.0, 0.3, 30.0])
    assert (s.dmin, s.dmax) == (0.3, 30.0)
    flat = LogScale(2.0, 2.0)                                  # constant field
    assert flat.dmin < 2.0 < flat.dmax and flat.t(2.0) == pytest.approx(0.5)
    for lo, hi in ((0.0, 1.0), (-1.0, 1.0), (2.0, 1.0), (1.0, math.inf)):
        with pytest.raises(ValueError):
            LogScale(lo, hi)
    with pytest.raises(TypeError):
        LogScale("a", 1.0)
    with pytest.raises(ValueError):
        LogScale.of([np.nan, -1.0])


def test_colormap_matches_matplotlib_viridis():
    cm = pytest.importorskip("matplotlib").colormaps["viridis"]
    t = np.linspace(0, 1, 201)
    assert np.abs(colormap(t) - cm(t)[:, :3]).max() < 0.02
    assert np.allclose(colormap([0.0, 1.0]), VIRIDIS[[0, -1]])
    assert np.allclose(colormap([-1.0, 2.0]), VIRIDIS[[0, -1]])


def test_colormap_lightness_increases():
    # viridis is built so that lightness grows with t: a reader can order colours
    rgb = colormap(np.linspace(0, 1, 101))
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum) > 0)
    assert np.allclose(colormap([np.nan]), [[0.6, 0.6, 0.6]])
    with pytest.raises(ValueError):
        colormap([0.5], table=[[0, 0, 0]])


def _is_round(x):
    m = x / 10.0 ** math.floor(math.log10(x) + 1e-12)
    return any(abs(m - c) < 1e-9 for c in (1, 1.5, 2, 3, 4, 5, 6, 7, 8, 9, 10))


@pytest.mark.parametrize("lo,hi,n", [(0.05, 20.0, 8), (1.6, 8.3, 7), (0.001, 1000.0, 7),
                                     (0.001, 1000.0, 3), (1e-4, 1e6, 4), (2.1, 2.9, 6),
                                     (17.0, 23.0, 5), (0.3, 0.9, 4)])
def test_nice_levels_are_round_and_cover_the_range(lo, hi, n):
    levels = nice_levels(lo, hi, n)
    assert 1 <= len(levels) <= n
    assert all(lo * (1 - 1e-9) <= v <= hi * (1 + 1e-9) for v in levels)
    assert all(b > a for a, b in zip(levels, levels[1:]))
    if len(levels) >= 2:
        logs = np.log(levels)
        gap = np.diff(logs).max()
        # no part of the range is left further from a level than the widest gap
        assert logs[0] - math.log(lo) <= gap + 1e-9
        assert math.log(hi) - logs[-1] <= gap + 1e-9
    if hi / lo > 1.5:
        assert len(levels) >= 2
    # 1-2-5 style levels, or an evenly spaced round step in a narrow range
    if not all(_is_round(v) for v in levels):
        steps = np.diff(levels)
        assert np.allclose(steps, steps[0]) and _is_round(steps[0])


def test_nice_levels_prefers_1_2_5_and_handles_edge_cases():
    assert nice_levels(1.0, 100.0, 7) == [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0]
    assert nice_levels(1.0, 1000.0, 4) == [1.0, 10.0, 100.0, 1000.0]
    assert nice_levels(7.0, 7.0, 5) == [7.0]
    for args in ((0.0, 1.0), (2.0, 1.0), (1.0, 2.0, 0)):
        with pytest.raises(ValueError):
            nice_levels(*args)


def test_labels_and_source_colours():
    assert format_size(20.0) == "20" and format_size(0.05) == "0.05"
    assert format_size(1.5) == "1.5" and format_size(1234.0) == "1234"
    assert format_size(1e-5) == "1e-05"
    cols = [source_color(s) for s in SOURCE_COLORS]
    assert len(set(cols)) == len(cols)                          # one colour per source
    assert source_color("something new") not in cols
