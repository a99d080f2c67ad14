"""Per-face jobs in worker processes: ``workers=`` and ``executor=``.

Once the shared :class:`~sizingwb.cad.edges.EdgeMesh` is built, every face's
sizing function and triangulation depend only on that face and on the edge
nodes, so faces run independently.  This module runs them in a process pool
of which the calling process is one worker (``workers - 1`` are started;
see :func:`run_jobs`), or on any :class:`concurrent.futures.Executor`, such
as a ``dask.distributed`` client's ``get_executor()``, and hands each outcome back
to the caller, which assembles the results in face order: the mesh is the
same whatever the number of workers or the order the jobs finish in.

How a worker gets the faces:

* ``fork`` (Linux, the default there): the worker is a copy of this process
  and uses the very field object, so its geometry is bit-identical to a
  serial run's.
* ``spawn`` (other systems, or ``SIZINGWB_START_METHOD=spawn``) and foreign
  executors: the faces (and boundary-layer edges) travel once as one binary
  BREP compound; the worker loads it, rebuilds the same field and checks
  that its edge nodes hash to the parent's.  OCC's binary format keeps the
  geometry's doubles, with rare last-bit differences (a line's direction is
  normalised again on reading), so a spawned run may differ from a serial
  one at round-off.

Results travel back as pickles: a :class:`~sizingwb.api.FaceSizing` without
its Part objects (the caller re-attaches its own face, see
:meth:`sizingwb.cad.face.FaceDomain.attach`), and plain arrays for meshes.

The process pool is an implementation detail: when it cannot start (no
Python interpreter to spawn, a worker that dies) the caller falls back to
the serial loop and records why (``field.parallel_note``).
"""

import hashlib
import os
import pickle
import sys
import warnings

__all__ = ["resolve_workers", "run_jobs", "forks", "ParallelUnavailable", "cpu_count",
           "AUTO_MIN_FACES", "AUTO_MIN_TRIANGLES"]

#: ``workers=None`` (auto) runs a field build in parallel from this many faces.
AUTO_MIN_FACES = 8
#: ``workers=None`` (auto) runs meshing in parallel from this many expected
#: triangles (about a second of serial work): below it starting workers
#: costs more than it saves.
AUTO_MIN_TRIANGLES = 20000


class ParallelUnavailable(RuntimeError):
    """The worker pool could not run the jobs; the caller runs them serially."""


def cpu_count():
    """Cores this process may run on (its affinity mask where known)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def resolve_workers(workers, jobs, big_enough=True, executor=None):
    """The number of worker processes to use (1 = serial, in this process).

    ``workers``: None (auto: every core, when ``big_enough`` and there are
    at least two jobs; the environment variable ``SIZINGWB_WORKERS``
    overrides it), or a positive int (0 means auto too).  With an
    ``executor`` the answer is at least 2 whenever there are two jobs: the
    executor decides how many run at once.
    """
    if workers is None or workers == 0:
        env = os.environ.get("SIZINGWB_WORKERS", "").strip()
        if env:
            try:
                workers = int(env)
            except ValueError:
                raise ValueError("SIZINGWB_WORKERS must be a whole number, got %r" % env)
            if workers < 1:
                raise ValueError("SIZINGWB_WORKERS must be at least 1, got %r" % env)
        elif executor is not None:
            workers = 2
        else:
            workers = cpu_count() if big_enough else 1
    else:
        if isinstance(workers, bool) or not isinstance(workers, int):
            raise TypeError("workers must be a whole number or None, got %r" % (workers,))
        if workers < 0:
            raise ValueError("workers must be at least 1 (or 0/None for all cores), got %r"
                             % (workers,))
    if executor is not None:
        workers = max(workers, 2)
    return max(1, min(workers, jobs))


# ---------------------------------------------------------------- parent side
def _start_method():
    forced = os.environ.get("SIZINGWB_START_METHOD", "").strip()
    if forced:
        return forced
    return "fork" if sys.platform.startswith("linux") else "spawn"


def forks(executor=None):
    """True when :func:`run_jobs` with this ``executor`` forks its workers
    (they then share the caller's field, built faces included)."""
    return executor is None and _start_method() == "fork"


def _python_executable():
    """A Python interpreter that can import this FreeCAD, for spawned workers:
    ``sys.executable`` inside FreeCAD is FreeCAD itself."""
    exe = sys.executable or ""
    base = os.path.basename(exe).lower()
    if base.startswith("python"):
        return exe
    folder = os.path.dirname(exe)
    for name in ("python3", "python", "python.exe", "python3.exe"):
        cand = os.path.join(folder, name)
        if os.path.isfile(cand) and os.access(cand, os.X_OK):
            return cand
    import shutil
    for name in ("python%d.%d" % sys.version_info[:2], "python3"):
        cand = shutil.which(name)
        if cand:
            return cand
    raise ParallelUnavailable("no Python interpreter found next to %r to start workers"
                              % exe)


def _payload(field):
    """What a spawned worker needs to rebuild ``field``: its faces and layer
    edges as one binary BREP compound, the parameters and the edge nodes'
    digest."""
    import tempfile
    import Part
    n = len(field.input_faces)
    shapes = list(field.input_faces) + [edge for _, edge, _ in field.layers]
    comp = Part.Compound(shapes)
    fd, path = tempfile.mkstemp(suffix=".bin", prefix="sizingwb-")
    os.close(fd)
    try:
        comp.exportBinary(path)
        with open(path, "rb") as fh:
            brep = fh.read()
    finally:
        os.unlink(path)
    params = {"global_size": field.global_size, "min_size": field.min_size,
              "max_spanning_angle": field.max_spanning_angle, "epsilon": field.epsilon,
              "interpolation": field.interpolation, "quadtree_grid": field.quadtree_grid,
              "face_budget": field.face_budget, "proximity": field.proximity}
    layers = [(name, n + k, spec) for k, (name, _, spec) in enumerate(field.layers)]
    payload = {"cls": type(field), "brep": brep, "n_faces": n,
               "names": list(field.face_names),
               "params": params, "layers": layers,
               "nodes": _digest(field.edge_mesh.nodes)}
    blob = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    return hashlib.sha1(blob).hexdigest(), blob


def _job_value(fut):
    """The value of a finished job's future; ParallelUnavailable when the
    worker died, its result could not travel, or it could not run the job."""
    try:
        status, value = fut.result()
    except Exception as exc:  # the worker died, or unpicklable
        raise ParallelUnavailable("a worker failed: %s: %s" % (type(exc).__name__, exc))
    if status == "unavailable":
        raise ParallelUnavailable(value)
    return value


def _digest(nodes):
    import numpy as np
    return hashlib.sha1(np.ascontiguousarray(nodes, dtype=float).tobytes()).hexdigest()


def run_jobs(field, jobs, workers, executor=None, cancel=None, poll=0.1, costs=None):
    """Run ``jobs`` [(function, face index, argument)] for ``field``;
    yields (job index, outcome) in completion order.

    Each job runs ``function(worker_field, face index, argument)``, where
    worker_field is the worker's copy of ``field`` (with its edge mesh; for
    a fork, the very object); ``function`` must be a module-level function
    (it travels by name) returning a picklable outcome
    (:func:`sizingwb.api._build_job`, :func:`sizingwb.mesher._mesh_job`).

    With this module's own pool, ``workers`` processes run jobs at once:
    this one and ``workers - 1`` started ones.  This process is one of them
    (it runs a job with its own ``field`` whenever no other job is done
    yet), so a small model pays for one process start fewer, and its own
    outcomes do not travel.  ``costs`` (one number per job, optional) is the
    expected work: the started workers take the dearest jobs first and this
    process the cheapest, so the last job to finish is a short one.  With a
    foreign ``executor`` every job goes to it.

    ``cancel()`` is polled between jobs and while waiting; when it returns
    True the pending jobs are dropped, the workers stopped and
    :class:`~sizingwb.errors.BuildCancelled` raised.  Raises
    :class:`ParallelUnavailable` when the pool cannot run the jobs (the
    caller then runs the missing ones serially); an exception inside a
    started worker's job is the job's own outcome, never raised here.
    """
    if executor is not None:
        yield from _run_on_executor(field, jobs, executor, cancel, poll)
        return
    import collections
    import concurrent.futures as cf
    import queue as queue_mod
    import threading
    from .errors import BuildCancelled
    method = _start_method()
    global _FORKED_FIELD
    import multiprocessing as mp
    try:
        ctx = mp.get_context(method)
    except ValueError as exc:
        raise ParallelUnavailable(str(exc))
    if method == "fork":
        _FORKED_FIELD = field
        key, init_args = "fork", ("fork", None)
    else:
        ctx.set_executable(_python_executable())
        key, blob = _payload(field)
        init_args = (key, blob)
    order = list(range(len(jobs)))
    if costs is not None:
        order.sort(key=lambda j: -costs[j])  # stable: ties keep the job order
    todo = collections.deque(order)
    lock = threading.Lock()
    finished = queue_mod.Queue()
    futures = {}
    state = {"stop": False}
    try:
        pool = cf.ProcessPoolExecutor(max_workers=max(1, workers - 1), mp_context=ctx,
                                      initializer=_init_worker, initargs=init_args)
    except Exception as exc:
        _FORKED_FIELD = None
        raise ParallelUnavailable("cannot start %d workers: %s" % (workers - 1, exc))

    def feed(_done=None):
        # a started worker is free (at the start, or its job is done, this
        # being that job's callback): give it the dearest job left
        with lock:
            if state["stop"] or not todo:
                return
            j = todo.popleft()
        fn, fi, arg = jobs[j]
        try:
            fut = pool.submit(_run_job, key, None, fn, fi, arg)
        except Exception as exc:
            finished.put((j, None, "cannot submit face jobs: %s" % exc))
            return
        futures[fut] = j
        fut.add_done_callback(lambda f, j=j: (finished.put((j, f, None)), feed()))

    remaining = len(jobs)
    done_ok = False
    try:
        # a new process closes sys.stdin first, which FreeCAD's GUI replaces
        # by an object that cannot be closed (the worker would die of an
        # AttributeError); the workers start at the first submission
        stdin = sys.stdin
        if not callable(getattr(stdin, "close", None)):
            sys.stdin = open(os.devnull)
        try:
            with warnings.catch_warnings():
                # Python 3.12+ warns on fork() beside other threads (FreeCAD
                # 1.0's own): a child deadlocks only if it needs a lock such a
                # thread held at the fork; the children run only this
                # module's numpy / OCC jobs and none hung in the FreeCAD 1.0
                # tests.  SIZINGWB_START_METHOD=spawn avoids fork altogether.
                warnings.filterwarnings("ignore", category=DeprecationWarning,
                                        message=".*fork.*")
                for _ in range(max(1, workers - 1)):
                    feed()
        finally:
            if sys.stdin is not stdin:
                sys.stdin.close()
                sys.stdin = stdin

        def outcome(item):
            j, fut, why = item
            if why is not None:
                raise ParallelUnavailable(why)
            return j, _job_value(fut)

        while remaining:
            if cancel is not None and cancel():
                raise BuildCancelled("cancelled with %d of %d faces left"
                                     % (remaining, len(jobs)))
            try:
                item = finished.get_nowait()
            except queue_mod.Empty:
                item = None
            if item is None:
                with lock:
                    j = todo.pop() if todo else None
                if j is not None:
                    # this process's own share: the cheapest job left
                    fn, fi, arg = jobs[j]
                    value = fn(field, fi, arg)
                    remaining -= 1
                    yield j, value
                    continue
                try:
                    item = finished.get(timeout=poll)
                except queue_mod.Empty:
                    continue
            j, value = outcome(item)
            remaining -= 1
            yield j, value
        done_ok = True
    finally:
        with lock:
            state["stop"] = True
            todo.clear()
        for fut in list(futures):
            fut.cancel()
        if done_ok:
            pool.shutdown(wait=True)  # every job is done: the workers exit
        else:
            _stop_pool(pool)
        _FORKED_FIELD = None


def _run_on_executor(field, jobs, executor, cancel, poll):
    """run_jobs on a foreign executor: every job goes to it, with the
    field's payload (its workers are spawned: they rebuild the field)."""
    import concurrent.futures as cf
    from .errors import BuildCancelled
    key, blob = _payload(field)
    futures = {}
    try:
        try:
            for j, (fn, fi, arg) in enumerate(jobs):
                futures[executor.submit(_run_job, key, blob, fn, fi, arg)] = j
        except Exception as exc:
            raise ParallelUnavailable("cannot submit face jobs: %s" % exc)
        pending = set(futures)
        while pending:
            if cancel is not None and cancel():
                raise BuildCancelled("cancelled with %d of %d faces left"
                                     % (len(pending), len(futures)))
            done, pending = cf.wait(pending, timeout=poll, return_when=cf.FIRST_COMPLETED)
            for fut in sorted(done, key=lambda f: futures[f]):
                yield futures[fut], _job_value(fut)
    finally:
        for fut in futures:
            fut.cancel()


def _stop_pool(pool):
    """Shut the pool down without waiting for jobs that still run (cancel,
    or an error): their processes are terminated."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    try:
        pool.shutdown(wait=False)
    except Exception:
        pass
    for p in procs:
        try:
            if p.is_alive():
                p.terminate()
        except Exception:
            pass
    for p in procs:
        try:
            p.join(5)
            if p.is_alive():  # SIGTERM handled (FreeCAD installs handlers)
                p.kill()
                p.join(5)
        except Exception:
            pass


# ---------------------------------------------------------------- worker side
_FORKED_FIELD = None
_STATE = {}


def _init_worker(key, blob):
    if key == "fork":
        _STATE["fork"] = _FORKED_FIELD
    elif blob is not None:
        try:
            _STATE[key] = _field_from_payload(pickle.loads(blob))
        except Exception as exc:
            _STATE[key] = exc


def _field_from_payload(payload):
    """Rebuild the parent's field (inputs and edge mesh) from a payload."""
    import importlib
    import tempfile
    importlib.import_module("FreeCAD")  # Part segfaults when imported before FreeCAD
    import Part
    fd, path = tempfile.mkstemp(suffix=".bin", prefix="sizingwb-")
    os.close(fd)
    try:
        with open(path, "wb") as fh:
            fh.write(payload["brep"])
        comp = Part.Shape()
        comp.importBinary(path)
    finally:
        os.unlink(path)
    subs = comp.SubShapes
    n = payload["n_faces"]
    field = payload["cls"](subs[:n], **payload["params"])
    field.face_names = list(payload["names"])
    field.layers = [(name, subs[k], spec) for name, k, spec in payload["layers"]]
    field._build_edges()
    if _digest(field.edge_mesh.nodes) != payload["nodes"]:
        raise ParallelUnavailable("the worker's edge nodes differ from the parent's "
                                  "(the shape did not survive the binary BREP copy)")
    field.faces = [None] * n
    return field


def _worker_field(key, blob):
    state = _STATE.get(key)
    if state is None:
        if blob is None:
            raise ParallelUnavailable("worker has no field for %r" % key)
        try:
            state = _field_from_payload(pickle.loads(blob))
        except Exception as exc:
            state = exc
        _STATE.clear()  # a new field replaces the last one (foreign executors)
        _STATE[key] = state
    if isinstance(state, Exception):
        if isinstance(state, ParallelUnavailable):
            raise state
        raise ParallelUnavailable("worker cannot load the faces: %s: %s"
                                  % (type(state).__name__, state))
    return state


def _run_job(key, blob, fn, fi, arg):
    """One face job in a worker: ("ok", fn(field, fi, arg)) or
    ("unavailable", why) when the worker has no usable field."""
    try:
        field = _worker_field(key, blob)
    except ParallelUnavailable as exc:
        return "unavailable", str(exc)
    return "ok", fn(field, fi, arg)
