"""Every face of every public model in ../shared/models builds a FaceDomain
(or raises FaceDomainError naming the face); EdgeMesh and face_boundary
build for each model.  Run with -s to see the per-model report."""

import time

import numpy as np
import pytest

FreeCAD = pytest.importorskip("FreeCAD", reason="FreeCAD is not importable")
Part = pytest.importorskip("Part", reason="FreeCAD's Part module is not importable")

from sizingwb.cad.edges import EdgeMesh, face_boundary  # noqa: E402
from sizingwb.cad.face import FaceDomain, FaceDomainError, signed_area  # noqa: E402


def _models(shared_models_dir):
    paths = sorted(shared_models_dir.glob("*.stp")) + sorted(shared_models_dir.glob("*.step"))
    if not paths:
        pytest.skip("no STEP files in %s" % shared_models_dir)
    return paths


#: Faces of the public models whose FaceDomain may fail, with the reason.
#: None since issue 10: the four bug24595 faces ("loop does not close in
#: uv") close within the model's tolerances.  Every face must build.
EXPECTED_FAILURES = {}


def test_every_model_face_builds(shared_models_dir):
    failures = {}
    for path in _models(shared_models_dir):
        t0 = time.perf_counter()
        shape = Part.read(str(path))
        t_load = time.perf_counter() - t0
        diag = shape.BoundBox.DiagonalLength
        t0 = time.perf_counter()
        domains, failed = [], []
        for i, f in enumerate(shape.Faces):
            name = "%s:Face%d" % (path.name, i + 1)
            try:
                domains.append(FaceDomain(f, name))
            except FaceDomainError as err:
                assert err.face_name == name
                assert name in str(err)
                failed.append(str(err))
                failures[name] = str(err)
        t_faces = time.perf_counter() - t0
        t0 = time.perf_counter()
        em = EdgeMesh(shape, diag / 40.0, max_spanning_angle=20.0)
        t_edges = time.perf_counter() - t0
        t0 = time.perf_counter()
        worst = 0.0
        tol = max([e.Tolerance for e in shape.Edges] + [v.Tolerance for v in shape.Vertexes])
        for d in domains:
            fb = face_boundary(d, em)
            for lp, dl in zip(fb.loops, d.loops):
                assert len(lp.uv) >= 3, d.name
                assert (signed_area(lp.uv) > 0) == dl.outer, d.name
                assert np.all(lp.sizes > 0), d.name
                dev = np.abs(d.xyz(lp.uv) - lp.xyz).max()
                worst = max(worst, dev)
                # Boundary nodes map back onto the face within the model's own
                # geometric tolerance (exact models: 1e-7 of the diagonal).
                assert dev <= max(1e-7 * diag, 10 * tol), (d.name, dev)
        t_bound = time.perf_counter() - t0
        kinds = {}
        for d in domains:
            kinds[d.evaluator_kind] = kinds.get(d.evaluator_kind, 0) + 1
        print("\n%s: %d faces, %d OK, %d failed; %d edges, %d edge nodes; evaluators %s; "
              "load %.2fs, domains %.2fs, edge mesh %.2fs, boundaries %.2fs; "
              "max boundary deviation %.2e (diag %.1f, tol %.1e)"
              % (path.name, len(shape.Faces), len(domains), len(failed), len(em.edges),
                 len(em.nodes), kinds, t_load, t_faces, t_edges, t_bound, worst, diag, tol))
        for msg in failed:
            print("   ", msg)
    # exactly the expected faces fail, each for the expected reason (a face
    # that raises anything but FaceDomainError fails the test above)
    assert sorted(failures) == sorted(EXPECTED_FAILURES), failures
    for name, why in EXPECTED_FAILURES.items():
        assert why in failures[name], failures[name]
