"""Every shared real CAD model end to end at the issue-10 settings: h =
diagonal / 40, min size h / 100, spanning angle 20 degrees, read and healed as
the command line does.

Per model: no failed face (in the field or the mesher); a model whose faces
are exactly its solids' faces gives a watertight, consistently oriented mesh;
any other model (open shells, IGES surface sets) gives a mesh whose only open
edges are the segments of the BRep edges that bound one face (an independent
count from the shape's topology: shared edges conform); fewer than 0.5 % of
the angles below 20 degrees.  Run with -s for the per-model report (faces,
triangles, time, worst angle).  Slow: a few minutes for the 13 models,
piattello's 0.72 million triangles included (about 60 s on two idle cores;
SLOW lists models whose mesh runs only with SIZINGWB_SLOW_MODELS=1, none
now).

Known failures are marked xfail(strict=True) with the reason, so they show in
the summary and turn into errors the day they pass.
"""

import os
import time

import numpy as np
import pytest

Part = pytest.importorskip("Part")

import sizingwb  # noqa: E402
from sizingwb import cli  # noqa: E402
from sizingwb.core import quality as q  # noqa: E402

MODELS = [
    "CrankArm.brep", "M6-1x12-countersunk-screw.step", "OCC8842_cone_CATIA.igs",
    "as1-oc-214.stp", "bearing.iges", "bug22869_Spring.igs", "bug24283_spheres.stp",
    "bug24595_281390.stp", "bug27453_165-174_piattello.stp",
    "face_recognition_sample_part.stp", "hammer.iges", "splinecage.stp",
    "trj7_k1-al-214.stp",
]

#: model -> reason it still fails (strict xfail: passing makes the test fail)
KNOWN = {}


#: models whose mesh takes too long for the default test run (the field is
#: still built and checked; the mesh runs with SIZINGWB_SLOW_MODELS=1)
SLOW = {}


def _expected_open_edges(field):
    """Mesh segments on BRep edges used by exactly one face (a seam used twice
    by one face counts as shared): the only edges a conforming mesh of the
    faces may leave open."""
    em = field.edge_mesh
    uses = {}
    for fs in field.faces:
        for e in fs.face.Edges:
            if e.Degenerated:
                continue
            i = em.edge_id(e)
            uses[i] = uses.get(i, 0) + (2 if e.isSeam(fs.face) else 1)
    return sum(len(em.node_ids[i]) - 1 for i, n in uses.items() if n == 1)


@pytest.mark.parametrize("name", [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=KNOWN[m])) if m in KNOWN
    else m for m in MODELS])
def test_model_meshes_whole(shared_models_dir, name):
    path = shared_models_dir / name
    if not path.exists():
        pytest.fail("%s is missing from %s (the test expects all 13 models)"
                    % (name, shared_models_dir))
    t0 = time.perf_counter()
    shape = cli.load_shape(str(path))
    h = shape.BoundBox.DiagonalLength / 40.0
    field = sizingwb.SizingField(shape, global_size=h, min_size=h / 100.0,
                                 max_spanning_angle=20.0, heal=True)
    field.build()
    assert field.failed == [], field.failed
    if name in SLOW and not os.environ.get("SIZINGWB_SLOW_MODELS"):
        # the field is built and checked above; its mesh is not made here
        est = sizingwb.mesher.estimate_triangles(field)
        pytest.skip("%s: field built with 0 failed faces; meshing it (about %.3g "
                    "triangles, %s) runs with SIZINGWB_SLOW_MODELS=1"
                    % (name, est, SLOW[name]))
    res = sizingwb.mesh(field)
    elapsed = time.perf_counter() - t0
    tri = res.triangles
    ang = q.triangle_angles(res.points, tri)
    frac = float(np.mean(ang < 20.0))
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, cnt = np.unique(e, axis=0, return_counts=True)
    closed = bool(field.input_faces) and len(shape.Solids) > 0 and \
        sum(len(s.Faces) for s in shape.Solids) == len(field.input_faces)
    print("\n%s: %d faces, %d triangles, %.1f s, worst angle %.2f, %.3f %% below 20, "
          "%s, %d open edges, warnings %d, fallbacks %s"
          % (name, len(field.faces), len(tri), elapsed, ang.min(), 100 * frac,
             "closed solids" if closed else "shells", int((cnt == 1).sum()),
             len(field.warnings), res.stats["fallbacks"]))
    assert field.failed == [], field.failed
    assert res.stats["skipped"] == [], res.stats["skipped"]
    assert not (cnt > 2).any(), "non-manifold edges"
    if closed:
        assert q.is_watertight(tri)
        assert q.is_consistently_oriented(tri)
    else:
        assert int((cnt == 1).sum()) == _expected_open_edges(field)
    assert frac < 0.005
