"""The host's share of a (re)grid in parallel threads.

Building a hierarchy's index tables (ghost rows, transfers, refluxing rows) is NumPy work on
the host, a few seconds per regrid at ℓ/128, and the tables of different levels, components
and solvers do not depend on one another. NumPy releases the interpreter lock inside its
array operations, so worker threads build them side by side (measured on two cores: the
finest level's five ghost tables 1.46 s serially, 0.95 s in two threads) while the caller's
thread uploads what is ready: Taichi is only ever called from the caller's thread. Each job
returns its own tables, so the result is the same as a serial build, bit for bit.
"""
from __future__ import annotations

import os
from concurrent.futures import Future, ThreadPoolExecutor

_pool: ThreadPoolExecutor | None = None


def _forget_pool() -> None:
    # a forked child has none of the parent's threads: it must start its own pool
    global _pool
    _pool = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def workers() -> int:
    """Worker threads: the machine's cores, at most 8."""
    return max(1, min(8, os.cpu_count() or 1))


def submit(fn, *args, **kwargs) -> Future:
    """Run ``fn(*args, **kwargs)`` (NumPy only, no Taichi call) on a worker thread."""
    global _pool
    if _pool is None:
        _pool = ThreadPoolExecutor(workers(), thread_name_prefix="tifish-host")
    return _pool.submit(fn, *args, **kwargs)


def run_all(jobs) -> list:
    """The results of the callables ``jobs``, in order, built on the worker threads."""
    jobs = list(jobs)
    if len(jobs) < 2 or workers() == 1:
        return [job() for job in jobs]
    return [f.result() for f in [submit(job) for job in jobs]]
