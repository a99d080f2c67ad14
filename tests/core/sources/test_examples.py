"""The paper's Figure 5 and Figure 9 models build and show what the paper says."""

import numpy as np
import pytest

from sizingwb.core.sources.examples import (figure5_background, figure9_background,
                                            paper_figure5_model, paper_figure9_surface)


def test_figure5_model_has_a_1_to_200_transition():
    model = paper_figure5_model()
    outer, hole = model.loops

    def area(p):
        return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    assert area(outer) > 0 > area(hole)          # outer CCW, hole CW
    bg, rep = figure5_background(model, return_report=True)
    print(rep.summary())
    alpha, beta, chi = rep.plan.params[0]
    assert model.d_global / alpha == pytest.approx(200.0)
    assert beta == pytest.approx(5 * alpha)           # five elements through the layer
    assert chi == pytest.approx((model.d_global - alpha) / (2.0 - 1.0))   # growth 2:1
    sizes = bg.sizes[4:]
    assert sizes.min() == pytest.approx(alpha, rel=0.01)
    assert sizes.max() == pytest.approx(model.d_global, rel=0.01)
    assert rep.inserted_layer > 0 and rep.inserted_transition > 0
    # the layers of the bottom wall and of the hole oppose each other in the gap
    assert rep.plan.transition.cut.any()
    pt = rep.plan.transition
    from_wall = pt.origin[:, 1] == 0.0
    # P_t from the wall keep at least their own distance from the hole...
    h = np.vstack([hole, hole[:1]])
    a, b = h[:-1], h[1:]
    for q, d in zip(pt.uv[from_wall], pt.distance[from_wall]):
        t = np.clip(((q - a) * (b - a)).sum(1) / ((b - a) ** 2).sum(1), 0, 1)
        assert np.linalg.norm(a + t[:, None] * (b - a) - q, axis=1).min() >= d * (1 - 1e-6)
    # ...and those from the hole from the wall (y is the distance to it)
    assert np.all(pt.uv[~from_wall, 1] >= pt.distance[~from_wall] * (1 - 1e-6))
    # away from the walls the size is d_global
    assert bg.size_at(6.0, 5.0) == pytest.approx(model.d_global, rel=0.05)


def test_figure9_background_for_two_spanning_angles():
    fine, rep15 = figure9_background(15.0, return_report=True)
    coarse, rep30 = figure9_background(30.0, return_report=True)
    print(rep15.summary())
    print(rep30.summary())
    assert rep15.inserted > rep30.inserted > 0
    assert fine.sizes[fine.sources == "curvature"].min() < coarse.sizes[coarse.sources == "curvature"].min()
    # the bump's top is the most curved place: smallest size there
    s = paper_figure9_surface()
    z = s.xyz(fine.points[4:])[:, 2]
    curv = fine.sources[4:] == "curvature"
    small = np.argmin(fine.sizes[4:][curv])
    assert z[curv][small] > 0.5 * z.max()
