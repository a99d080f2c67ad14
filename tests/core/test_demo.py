"""The Figure 1 demo: natural neighbor is smooth where linear is not."""

import os

import numpy as np
import pytest

from sizingwb.demo import figure1_background


def second_differences(bm, v, method):
    u = np.linspace(0.05, 9.95, 2000)
    d = bm.sizes_at(np.c_[u, np.full_like(u, v)], method=method)
    du = u[1] - u[0]
    return np.abs(np.diff(d, 2)) / du ** 2


def test_boundary_only_background_mesh_has_skinny_triangles():
    bm, outer, hole = figure1_background()
    assert len(bm) == len(outer) + len(hole)
    p = bm.points
    t = bm.triangles
    e = [np.linalg.norm(p[t[:, i]] - p[t[:, (i + 1) % 3]], axis=1) for i in range(3)]
    longest, shortest = np.max(e, axis=0), np.min(e, axis=0)
    assert np.mean(longest / shortest > 5) > 0.3   # the Figure 1 situation


def test_linear_has_abrupt_changes_natural_neighbor_does_not():
    bm, _, _ = figure1_background()
    for v in (1.0, 3.0):
        lin = second_differences(bm, v, "linear")
        nat = second_differences(bm, v, "natural")
        # kinks show up as isolated spikes of the second derivative
        assert lin.max() > 20 * nat.max()


def test_figure1_writes_png(tmp_path):
    pytest.importorskip("matplotlib")
    from sizingwb.demo import write_figure1
    path = write_figure1(str(tmp_path))
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    assert os.path.getsize(path) > 50_000
