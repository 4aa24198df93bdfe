"""Executors for studies that run on many cores: a process pool of spawned workers that
recycles them by batches (pydrake leaks every Python system built, so long studies must), each
worker started once by `worker_start` (one BLAS thread, the loop's modules and compiled kernels
loaded), and the tasks' failures recorded as results (`recorded`): a study does not die with its
first failed run."""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import ctypes
import dataclasses
import glob
import importlib
import multiprocessing
import os

from c4drake.errors import InputError


#: Tasks a pool worker runs before it is replaced: pydrake 1.51 never frees a Python LeafSystem
#: that declares an input port (drake#22515, #24162), about 1 MB per closed loop built, so long
#: sweeps recycle their workers to bound the memory.
TASKS_PER_WORKER = 200

#: The modules a worker imports once when it starts (`worker_start`): the closed loop's build and
#: simulation and the studies' tasks, with the compiled kernels they import.
WORKER_MODULES = ("c4drake.run.simulation", "c4drake.studies.cascade_loop",
                  "c4drake.design.lqr_schedule")

#: The environment variables that cap the BLAS and OpenMP thread pools of libraries loaded later
#: (and of the worker's own children).
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

#: The entry points that set and get an OpenBLAS build's thread count (numpy's and SciPy's
#: wheels rename them).
_OPENBLAS_SETTERS = ("openblas_set_num_threads", "scipy_openblas_set_num_threads64_",
                     "scipy_openblas_set_num_threads_64_", "scipy_openblas_set_num_threads")
_OPENBLAS_GETTERS = ("openblas_get_num_threads", "scipy_openblas_get_num_threads64_",
                     "scipy_openblas_get_num_threads_64_", "scipy_openblas_get_num_threads")


def _openblas_libraries() -> list:
    """The OpenBLAS shared libraries of the installed wheels (numpy's, SciPy's) as ctypes
    handles: the same handles as the libraries already loaded."""
    import numpy

    folder = os.path.dirname(numpy.__file__)
    paths = {os.path.realpath(p) for pattern in ("../*.libs/*openblas*", ".dylibs/*openblas*")
             for p in glob.glob(os.path.join(folder, pattern))}
    libraries = []
    for path in sorted(paths):
        try:
            libraries.append(ctypes.CDLL(path))
        except OSError:
            continue
    return libraries


def _entry(library, names):
    return next((getattr(library, n) for n in names if hasattr(library, n)), None)


def blas_threads() -> list:
    """The thread count of each OpenBLAS library found (`_openblas_libraries`)."""
    getters = (_entry(library, _OPENBLAS_GETTERS) for library in _openblas_libraries())
    return [int(get()) for get in getters if get is not None]


def single_threaded_blas() -> int:
    """Cap the BLAS of this process at one thread; returns how many libraries were capped.

    A pool runs one task per core, so a worker's BLAS threads only compete with the other
    workers: on the shared 2-core machine a 147 × 147 `eigvals` (a certificate's delay-line
    check) took 1.8 s with OpenBLAS's two threads and 9 ms with one. The variables
    (`THREAD_VARIABLES`) are read when a library loads, so the libraries numpy already loaded
    are set through their own entry point (as threadpoolctl does)."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"
    setters = [_entry(library, _OPENBLAS_SETTERS) for library in _openblas_libraries()]
    for set_threads in setters:
        if set_threads is not None:
            set_threads(ctypes.c_int(1))
    return sum(s is not None for s in setters)


def worker_start(modules=WORKER_MODULES) -> None:
    """Start a study's worker (a pool's initializer, once per worker, not per task): one BLAS
    thread (`single_threaded_blas`) and `modules` imported, so that the first task pays neither
    the imports nor, with the kernels' on-disk cache, their compilation."""
    single_threaded_blas()
    for name in modules:
        importlib.import_module(name)


class RecyclingProcessPool(concurrent.futures.Executor):
    """A process pool of spawned workers (no fork of a Drake process) that recycles them by
    batches: after `max_workers` × `tasks_per_worker` submissions the next task goes to a fresh
    pool, and the full one is shut down once its tasks are done. Each worker runs
    `initializer(*initargs)` once when it starts (default `worker_start`).

    Not `ProcessPoolExecutor(max_tasks_per_child=…)`: on Python 3.11 that pool deadlocks once it
    replaces spawned workers (every worker gone, the parent waiting for ever), e.g. a 451-point
    `gain_sweep` on two workers; here no pool ever replaces a worker.
    """

    def __init__(self, max_workers, tasks_per_worker=None, initializer=worker_start,
                 initargs=()):
        tasks_per_worker = TASKS_PER_WORKER if tasks_per_worker is None else tasks_per_worker
        if not (int(max_workers) >= 1 and int(tasks_per_worker) >= 1):
            raise InputError(f"max_workers = {max_workers!r}, tasks_per_worker = "
                             f"{tasks_per_worker!r}: both must be ≥ 1")
        self.max_workers = int(max_workers)
        self.batch = self.max_workers * int(tasks_per_worker)
        self.initializer, self.initargs = initializer, tuple(initargs)
        self._pools, self._submitted = [], 0
        self.pools_started = 0  # one per batch of `batch` tasks

    def submit(self, fn, /, *args, **kwargs):
        if not self._pools or self._submitted >= self.batch:
            if self._pools:
                self._pools[-1].shutdown(wait=False)
            self._pools.append(concurrent.futures.ProcessPoolExecutor(
                max_workers=self.max_workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=self.initializer, initargs=self.initargs))
            self._submitted = 0
            self.pools_started += 1
        self._submitted += 1
        return self._pools[-1].submit(fn, *args, **kwargs)

    def shutdown(self, wait=True, *, cancel_futures=False):
        for pool in self._pools:
            pool.shutdown(wait=wait, cancel_futures=cancel_futures)
        if wait:
            self._pools = []


def default_executor(max_workers=None, tasks_per_worker=None) -> concurrent.futures.Executor:
    """A process pool over the machine's cores (`RecyclingProcessPool`): spawned workers,
    replaced by a fresh pool after about `tasks_per_worker` (default `TASKS_PER_WORKER`) tasks
    each."""
    return RecyclingProcessPool(max_workers or os.cpu_count() or 1, tasks_per_worker)


@contextlib.contextmanager
def chosen_executor(dask=None, workers=None):
    """The executor a command's `--dask ADDRESS` / `--workers N` ask for, closed on exit: a Dask
    client's executor, a `default_executor(workers)`, or None (the study's own default)."""
    if dask is not None:
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError("--dask: needs dask[distributed] (pip install "
                             "'dask[distributed]')") from None
        client = Client(dask)
        try:
            client.run(worker_start)                      # the workers there now, once each
            yield client.get_executor()
        finally:
            client.close()
    elif workers is not None:
        executor = default_executor(workers)
        try:
            yield executor
        finally:
            executor.shutdown()
    else:
        yield None


@dataclasses.dataclass(frozen=True)
class Failed:
    """What a task that raised gives back (`recorded`): `kind`, the exception's type name, and
    `cause`, "Kind: the first line of its message"."""

    kind: str
    cause: str


def failed(error: BaseException) -> Failed:
    """The `Failed` record of `error`."""
    kind = type(error).__name__
    lines = str(error).strip().splitlines()
    return Failed(kind, f"{kind}: {lines[0]}" if lines else kind)


def recorded(task, *args):
    """`task(*args)` (runs in a worker), or its `Failed` record if it raises: a failed run, point
    or case is a result of its study and the others go on. A user's mistake (`InputError`: the
    studies check the scenario before any task starts) and an interruption
    (KeyboardInterrupt, not an `Exception`) still stop the study."""
    try:
        return task(*args)
    except InputError:
        raise
    except Exception as error:
        return failed(error)


def cause_kind(cause: str) -> str:
    """The kind of a `Failed.cause` (the exception's type, before the first colon)."""
    return cause.split(":", 1)[0]


def failure_counts(kinds) -> dict:
    """{kind: how many} of the non-empty `kinds` (a study's failures by cause), most first."""
    return dict(collections.Counter(k for k in kinds if k).most_common())
