"""Executors for studies that run on many cores: a process pool of spawned workers that
recycles them by batches (pydrake leaks every Python system built, so long studies must), and
the tasks' failures recorded as results (`recorded`): a study does not die with its first
failed run."""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import dataclasses
import multiprocessing
import os

from c4drake.errors import InputError


#: Tasks a pool worker runs before it is replaced: pydrake 1.51 never frees a Python LeafSystem
#: that declares an input port (drake#22515, #24162), about 1 MB per closed loop built, so long
#: sweeps recycle their workers to bound the memory.
TASKS_PER_WORKER = 200


class RecyclingProcessPool(concurrent.futures.Executor):
    """A process pool of spawned workers (no fork of a Drake process) that recycles them by
    batches: after `max_workers` × `tasks_per_worker` submissions the next task goes to a fresh
    pool, and the full one is shut down once its tasks are done.

    Not `ProcessPoolExecutor(max_tasks_per_child=…)`: on Python 3.11 that pool deadlocks once it
    replaces spawned workers (every worker gone, the parent waiting for ever), e.g. a 451-point
    `gain_sweep` on two workers; here no pool ever replaces a worker.
    """

    def __init__(self, max_workers, tasks_per_worker=None):
        tasks_per_worker = TASKS_PER_WORKER if tasks_per_worker is None else tasks_per_worker
        if not (int(max_workers) >= 1 and int(tasks_per_worker) >= 1):
            raise InputError(f"max_workers = {max_workers!r}, tasks_per_worker = "
                             f"{tasks_per_worker!r}: both must be ≥ 1")
        self.max_workers = int(max_workers)
        self.batch = self.max_workers * int(tasks_per_worker)
        self._pools, self._submitted = [], 0
        self.pools_started = 0  # one per batch of `batch` tasks

    def submit(self, fn, /, *args, **kwargs):
        if not self._pools or self._submitted >= self.batch:
            if self._pools:
                self._pools[-1].shutdown(wait=False)
            self._pools.append(concurrent.futures.ProcessPoolExecutor(
                max_workers=self.max_workers, mp_context=multiprocessing.get_context("spawn")))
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
