"""The paper's figures as meshes (issue 4): Figure 10 renders both spanning
angles, and what it draws is a mesh (shaded pixels with dark edge lines)."""

import pytest

pytest.importorskip("Part")
matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")

import matplotlib.image as mpimg  # noqa: E402

from sizingwb.figures import figure9_field, write_figure10  # noqa: E402


def test_figure10_draws_two_meshes(tmp_path):
    fields = {phi: figure9_field(phi) for phi in (15.0, 30.0)}
    path = write_figure10(str(tmp_path), fields)
    img = mpimg.imread(path)[:, :, :3]
    h, w, _ = img.shape
    assert w > 1000 and h > 400
    # each half shows a shaded surface (bluish, not white) crossed by edges
    for half in (img[:, : w // 2], img[:, w // 2:]):
        blue = (half[:, :, 2] > half[:, :, 0] + 0.1) & (half.sum(axis=2) < 2.9)
        dark = half.sum(axis=2) < 1.0
        assert blue.mean() > 0.05, blue.mean()
        assert dark.mean() > 0.002, dark.mean()
    # the finer angle gives more triangles: count them from the fields' meshes
    import sizingwb
    n = {phi: len(sizingwb.mesh(f).triangles) for phi, f in fields.items()}
    assert n[15.0] > 1.5 * n[30.0], n
