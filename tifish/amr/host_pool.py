"""The host's share of a (re)grid in parallel threads.

Building a hierarchy's index tables (ghost rows, transfers, refluxing rows) is NumPy work on
the host, a few seconds per regrid at ℓ/128, and the tables of different levels, components
and solvers do not depend on one another. NumPy releases the interpreter lock inside its
array operations, so worker threads build them side by side (measured on two cores: the
finest level's five ghost tables 1.46 s serially, 0.95 s in two threads) while the caller's
thread uploads what is ready: Taichi is only ever called from the caller's thread. Each job
returns its own tables, so the result is the same as a serial build, bit for bit.

A regrid's tables can also be started ahead (`prepare`), while the old hierarchy still
steps (`tifish.amr.adapt`): the caller's thread runs Taichi on one CPU thread on a two-core
machine, so the second core is idle meanwhile. Those jobs run in a worker *process*, not a
thread: a Taichi launch holds the interpreter lock, and a busy Python thread beside the
stepping one doubled its step here (5 steps at ℓ/128: 0.91 s alone, 1.87 s with a thread
spinning, which itself got a quarter of its idle speed). The process is started once
(`tifish.amr.table_worker`); where none can be started or it stopped, threads do it. A later `submit` of the same job (the same function and arguments, layouts compared by
their blocks: `signature`) takes the prepared result instead of building it again; the
results are the same NumPy computations, so bit for bit the same tables.
"""
from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial

_pool: ThreadPoolExecutor | None = None
_process = None             # the `tifish.amr.table_worker.TableWorker`
_no_process = False


def _forget_pool() -> None:
    # a forked child has none of the parent's threads or processes: it starts its own
    global _pool, _process
    _pool = None
    _process = None
    _prepared.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def workers() -> int:
    """Worker threads: the machine's cores, at most 8."""
    return max(1, min(8, os.cpu_count() or 1))


def _start(fn, *args) -> Future:
    global _pool
    if _pool is None:
        _pool = ThreadPoolExecutor(workers(), thread_name_prefix="tifish-host")
    return _pool.submit(fn, *args)


def submit(fn, *args) -> Future:
    """Run ``fn(*args)`` (NumPy only, no Taichi call) on a worker thread; a job `prepare`
    started already is not started again."""
    if _prepared:
        job = _prepared.pop(job_key(fn, args), None)
        if job is not None:
            return _Taken(job, fn, args)
    return _start(fn, *args)


class _Taken:
    """A prepared job handed to `submit`'s caller: its result read from the worker's file
    (`tifish.amr.table_worker.Stored`) when asked for. If the prepared job failed (the
    worker stopped, its file could not be written or read), the job runs again here: a
    job's own error (a nesting violation) then comes from that run."""

    def __init__(self, job: Future, fn, args: tuple):
        self.job, self.fn, self.args = job, fn, args

    def done(self) -> bool:
        return self.job.done()

    def result(self):
        from tifish.amr.table_worker import Stored

        try:
            value = self.job.result()
            return value.load() if isinstance(value, Stored) else value
        except Exception:
            return self.fn(*self.args)


#: jobs started ahead by `prepare`, by `job_key`
_prepared: dict[tuple, Future] = {}


def signature(x):
    """A hashable stand-in for a job's argument: objects with a ``signature()`` (layouts,
    hierarchies) by it, lists and tuples item by item, anything else as itself."""
    sig = getattr(x, "signature", None)
    if callable(sig):
        return sig()
    if isinstance(x, (list, tuple)):
        return tuple(signature(v) for v in x)
    return x


def job_key(fn, args: tuple) -> tuple:
    """What makes two jobs the same: the function (a `functools.partial`'s own arguments
    included) and the arguments' `signature`."""
    if isinstance(fn, partial):
        return job_key(fn.func, fn.args + tuple(args)) + (signature(tuple(sorted(
            fn.keywords.items()))),)
    return (fn.__module__, fn.__qualname__, signature(tuple(args)))


def prepare(fn, *args) -> None:
    """Start ``fn(*args)`` now in the worker process (picklable: module-level functions,
    layouts), for a later `submit` of the same job."""
    key = job_key(fn, args)
    if key not in _prepared:
        _prepared[key] = _start_ahead(fn, *args)


def _start_ahead(fn, *args) -> Future:
    global _process, _no_process
    if not _no_process:
        from tifish.amr.table_worker import TableWorker

        try:
            if _process is None:
                _process = TableWorker()
            if _process.alive():
                return _process.submit(fn, *args)
        except OSError:
            pass
        _no_process = True
    return _start(fn, *args)


def prepared() -> int:
    """Jobs started ahead and not yet taken."""
    return len(_prepared)


def pending() -> int:
    """Jobs started ahead that are not finished yet."""
    return sum(not job.done() for job in _prepared.values())


def forget_prepared() -> None:
    """Drop the jobs started ahead and not taken (those not finished are cancelled, the
    files of those finished removed)."""
    from tifish.amr.table_worker import Stored

    for job in _prepared.values():
        if not job.cancel() and job.done() and job.exception() is None:
            value = job.result()
            if isinstance(value, Stored):
                value.discard()
    _prepared.clear()

