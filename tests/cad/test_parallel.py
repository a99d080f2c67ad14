"""Faces in worker processes (``workers=``, ``executor=``; issue 14).

The properties: the mesh does not depend on the number of workers or on
how the workers get the faces (fork, spawn, a foreign executor, dask); a
face that fails in a worker is reported as in a serial run; progress
reaches every face and cancel stops the workers; when the pool cannot be
used the work is done serially and the reason recorded.
"""

import concurrent.futures as cf
import multiprocessing as mp
import os
import time

import numpy as np
import pytest

import sizingwb
from sizingwb import api, mesher, parallel
from sizingwb.errors import BuildCancelled

pytestmark = pytest.mark.freecad


@pytest.fixture(scope="module")
def part(fc):
    from sizingwb.cad.sample import sample_part
    return sample_part()


def _field(shape, **kw):
    args = dict(global_size=5.0, max_spanning_angle=20.0)
    args.update(kw)
    return sizingwb.SizingField(shape, **args)


@pytest.fixture(scope="module")
def serial(part):
    field = _field(part)
    field.build(workers=1)
    return field, sizingwb.mesh(field, workers=1)


def _same_mesh(a, b):
    assert a.points.shape == b.points.shape
    assert np.array_equal(a.points, b.points)
    assert np.array_equal(a.triangles, b.triangles)
    assert np.array_equal(a.face_ids, b.face_ids)
    for na, nb in zip(a.face_nodes, b.face_nodes):
        assert np.array_equal(na, nb)


def _no_children_left(within=30.0):
    """Every worker process has exited within ``within`` seconds (a killed
    worker on a loaded machine, two test stages at once, can take more
    than a few seconds to be reaped; one that never exits still fails)."""
    deadline = time.monotonic() + within
    for p in mp.active_children():
        p.join(max(0.0, deadline - time.monotonic()))
    assert not mp.active_children()


@pytest.mark.parametrize("workers", [2, 3, 8])
def test_same_mesh_for_any_worker_count(part, serial, workers):
    _, ref = serial
    field = _field(part)
    field.build(workers=workers)
    assert field.workers == min(workers, len(field.faces)) and field.parallel_note is None
    res = sizingwb.mesh(field, workers=workers)
    assert res.stats["workers"] == min(workers, len(field.faces))
    assert "parallel_note" not in res.stats
    _same_mesh(ref, res)
    _no_children_left()


def test_faces_built_in_workers_are_this_process_faces(part, serial):
    ref, _ = serial
    field = _field(part)
    field.build(workers=2)
    rng = np.random.default_rng(1)
    for fa, fb, face in zip(ref.faces, field.faces, field.input_faces):
        # the Part objects are the caller's own, not copies from the worker
        assert fb.face is face and fb.domain.face is face
        assert fb.name == fa.name
        assert np.array_equal(fa.background_points, fb.background_points)
        assert np.array_equal(fa.background_sizes, fb.background_sizes)
        assert list(fa.sources) == list(fb.sources)
        assert np.array_equal(fa.boundary.node_ids, fb.boundary.node_ids)
        uv = fb.domain.sample_interior(20, rng)
        assert np.allclose(fa.sizes_at(uv), fb.sizes_at(uv), rtol=0, atol=0)
        # the re-attached surface answers as the original
        assert np.array_equal(fa.domain.xyz(uv), fb.domain.xyz(uv))
        assert np.array_equal(fa.domain.metric(uv), fb.domain.metric(uv))


def test_spawned_workers_and_boundary_layers(part, monkeypatch):
    """Spawned workers get the faces and layer edges as binary BREP; the
    boundary layer's sizes survive the trip."""
    def build(workers):
        field = _field(part)
        edges = [e for e in part.Edges if e.Curve.__class__.__name__ == "Circle"][:2]
        field.add_boundary_layer(edges, first_size=0.2, layers=4, growth=1.5)
        field.build(workers=workers)
        return field, sizingwb.mesh(field, workers=workers)

    f1, r1 = build(1)
    monkeypatch.setenv("SIZINGWB_START_METHOD", "spawn")
    f2, r2 = build(2)
    assert f2.workers == 2 and r2.stats["workers"] == 2, (f2.parallel_note, r2.stats.get("parallel_note"))
    assert sum(list(fs.sources).count("layer") for fs in f2.faces if fs.ok) > 0
    _same_mesh(r1, r2)
    _no_children_left()


def test_foreign_executor(part, serial):
    _, ref = serial
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        field = _field(part)
        field.build(executor=pool)
        assert field.workers >= 2 and field.parallel_note is None
        res = sizingwb.mesh(field, executor=pool)
        assert res.stats["workers"] >= 2
    _same_mesh(ref, res)


def test_dask_local_cluster(part, serial):
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (Debian: apt-get install "
                              "python3-distributed); the executor= route is then untested")
    _, ref = serial
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        field = _field(part)
        field.build(executor=client.get_executor())
        res = sizingwb.mesh(field, executor=client.get_executor())
        assert res.stats["workers"] >= 2 and "parallel_note" not in res.stats
    _same_mesh(ref, res)


def test_a_face_failing_in_a_worker_is_reported_as_serially(part, monkeypatch):
    real = mesher._mesh_face_robust

    def refuse_face3(fs, budget_s, options):
        if fs.name == "Face3":
            raise ValueError("refused on purpose")
        return real(fs, budget_s, options)

    real_build = api.SizingField._build_face

    def refuse_face5(self, fs, layer_ids, budget=None):
        if fs.name == "Face5":
            raise ValueError("no background on purpose")
        return real_build(self, fs, layer_ids, budget)

    # forked workers inherit the patched functions
    monkeypatch.setattr(mesher, "_mesh_face_robust", refuse_face3)
    monkeypatch.setattr(api.SizingField, "_build_face", refuse_face5)
    out = {}
    for w in (1, 2):
        field = _field(part)
        field.build(workers=w)
        res = sizingwb.mesh(field, workers=w)
        assert res.stats["workers"] == w
        out[w] = (field.failed, res.stats["skipped"], res)
    assert out[1][0] == out[2][0]
    assert [n for n, _ in out[2][0]] == ["Face5"]
    assert "no background on purpose" in out[2][0][0][1]
    assert out[1][1] == out[2][1]
    names = [n for n, _ in out[2][1]]
    assert names == ["Face3", "Face5"]
    assert "refused on purpose" in dict(out[2][1])["Face3"]
    _same_mesh(out[1][2], out[2][2])


def test_progress_reaches_every_face(part):
    calls = []
    field = _field(part)
    field.build(workers=2, progress=lambda d, t, n: calls.append(("b", d, t, n)))
    sizingwb.mesh(field, workers=2, progress=lambda d, t, n: calls.append(("m", d, t, n)))
    total = len(field.faces)
    for stage in "bm":
        got = [c for c in calls if c[0] == stage]
        assert [c[1] for c in got] == list(range(1, total + 1))
        assert all(c[2] == total for c in got)
        assert sorted(c[3] for c in got) == sorted(field.face_names)


def test_cancel_stops_the_workers(part):
    field = _field(part)
    field.build(workers=1)
    seen = []
    with pytest.raises(BuildCancelled):
        sizingwb.mesh(field, workers=2, progress=lambda d, t, n: seen.append(d),
                      cancel=lambda: len(seen) >= 1)
    assert len(seen) < len(field.faces)
    _no_children_left()
    with pytest.raises(BuildCancelled):
        _field(part).build(workers=2, cancel=lambda: True)
    _no_children_left()


def test_unusable_pool_falls_back_to_serial(part, serial, monkeypatch):
    _, ref = serial
    monkeypatch.setenv("SIZINGWB_START_METHOD", "no-such-method")
    field = _field(part)
    field.build(workers=2)
    assert field.workers == 1 and "no-such-method" in field.parallel_note
    res = sizingwb.mesh(field, workers=2)
    assert res.stats["workers"] == 1 and "no-such-method" in res.stats["parallel_note"]
    _same_mesh(ref, res)


def test_resolve_workers(monkeypatch):
    monkeypatch.delenv("SIZINGWB_WORKERS", raising=False)
    cores = parallel.cpu_count()
    assert parallel.resolve_workers(None, 100) == min(cores, 100)
    assert parallel.resolve_workers(None, 100, big_enough=False) == 1
    assert parallel.resolve_workers(0, 100) == min(cores, 100)
    assert parallel.resolve_workers(5, 3) == 3
    assert parallel.resolve_workers(1, 100) == 1
    assert parallel.resolve_workers(None, 1) == 1
    assert parallel.resolve_workers(None, 10, big_enough=False, executor=object()) == 2
    monkeypatch.setenv("SIZINGWB_WORKERS", "3")
    assert parallel.resolve_workers(None, 100, big_enough=False) == 3
    assert parallel.resolve_workers(2, 100) == 2
    for bad in ("two", "-1", "0"):
        monkeypatch.setenv("SIZINGWB_WORKERS", bad)
        with pytest.raises(ValueError, match="SIZINGWB_WORKERS"):
            parallel.resolve_workers(None, 10)
    monkeypatch.delenv("SIZINGWB_WORKERS")
    with pytest.raises(ValueError):
        parallel.resolve_workers(-2, 10)
    with pytest.raises(TypeError):
        parallel.resolve_workers(2.5, 10)
    with pytest.raises(TypeError):
        parallel.resolve_workers(True, 10)


def test_cli_workers(tmp_path, capsys):
    from sizingwb import cli
    outs = {}
    for w in ("1", "2"):
        path = tmp_path / ("w%s.stl" % w)
        assert cli.main(["mesh", "--workers", w, "--angle", "20", "-o", str(path)]) == 0
        outs[w] = path.read_bytes()
        import json
        rep = json.loads((tmp_path / ("w%s.json" % w)).read_text())
        assert rep["workers"] == {"build": int(w), "mesh": int(w)}
    assert outs["1"] == outs["2"]
    capsys.readouterr()
    for bad, why in (("many", "whole number"), ("-3", "0 (every core) or more")):
        with pytest.raises(SystemExit):
            cli.main(["mesh", "--workers", bad, "-o", str(tmp_path / "x.stl")])
        assert why in capsys.readouterr().err
    assert not (tmp_path / "x.stl").exists()
    assert os.path.exists(str(tmp_path / "w2.png"))


def _pid_job(field, fi, arg):
    """A run_jobs job: the id of the process that ran it."""
    return os.getpid()


def test_this_process_is_one_of_the_workers(part):
    """run_jobs with workers=2 starts one process and runs jobs here too:
    the started worker takes the dearest job, this process the cheapest;
    with more jobs both run some, and every job runs once."""
    field = _field(part)
    out = dict(parallel.run_jobs(field, [(_pid_job, 0, None), (_pid_job, 1, None)], 2,
                                 costs=[1.0, 5.0]))
    assert out[0] == os.getpid() and out[1] != os.getpid()
    jobs = [(_pid_job, i, None) for i in range(12)]
    seen = list(parallel.run_jobs(field, jobs, 2, costs=list(range(12))))
    assert sorted(j for j, _ in seen) == list(range(12))
    assert {pid for _, pid in seen} >= {os.getpid()} and len({pid for _, pid in seen}) == 2
    _no_children_left()


def _pid_and_edge_job(edge_mesh, i, arg):
    return os.getpid(), i


def test_edge_jobs_run_on_the_build_workers_and_give_the_same_nodes(fc, monkeypatch):
    """On a plate with 24 holes (84 edges, above api.EDGE_JOBS_MIN) the edge
    mesh's per-edge jobs run in chunks on the workers: a job answers from
    two processes, this one and a forked worker, in job order; the edge
    mesh built so is the serial one, array for array; and
    SizingField.build(workers=2) builds its edges that way."""
    import Part
    import FreeCAD
    from sizingwb.cad.edges import EdgeMesh
    plate = Part.makeBox(120, 80, 4)
    for k in range(24):
        x, y = 10 + 20 * (k % 6), 10 + 20 * (k // 6)
        plate = plate.cut(Part.makeCylinder(3, 4, FreeCAD.Vector(x, y, 0)))
    faces = plate.Faces
    n_edges = len(plate.Edges)
    assert n_edges >= api.EDGE_JOBS_MIN
    serial = EdgeMesh(faces, 4.0, min_size=0.04, max_spanning_angle=20)
    parallel_mesh = EdgeMesh(faces, 4.0, min_size=0.04, max_spanning_angle=20,
                             mapper=api._edge_mapper(2, None))
    for name in ("params", "points", "node_ids", "sizes"):
        for a, b in zip(getattr(serial, name), getattr(parallel_mesh, name)):
            np.testing.assert_array_equal(a, b, err_msg=name)
    np.testing.assert_array_equal(serial.nodes, parallel_mesh.nodes)
    got = api._edge_mapper(2, None)(serial, _pid_and_edge_job,
                                   [(i, None) for i in range(n_edges)])
    assert [i for _, i in got] == list(range(n_edges))
    pids = {p for p, _ in got}
    assert len(pids) == 2 and os.getpid() in pids
    _no_children_left()

    made = []
    real = api._edge_mapper
    monkeypatch.setattr(api, "_edge_mapper", lambda w, c: made.append(w) or real(w, c))
    field = sizingwb.SizingField(plate, global_size=4.0, min_size=0.04,
                                 max_spanning_angle=20).build(workers=2)
    assert made == [2]
    np.testing.assert_array_equal(field.edge_mesh.nodes, serial.nodes)
    _no_children_left()
