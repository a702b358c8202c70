"""Taichi fields handed on from owner to owner, so kernels compile once per shape, not per object.

Why: a kernel argument annotated ``ti.template()`` gets one compiled instance per distinct
field object (Taichi keys its template instances on the field itself), and so do a field's own
``to_numpy``, ``from_numpy`` and ``fill``. Without this pool every new `Grid`, `FlowSolver`,
`Multigrid` or immersed body compiles all its kernels again: from an empty offline cache an
LLVM compile of each (0.05 - 4 s apiece), warm a load from the cache. With it, a field whose
owner has been garbage collected goes back to the pool, and the next request for the same
kind, type and shape gets that field, zeroed (as a new one is), and the instances Taichi
already holds in memory for it.

Rule for callers: a field taken here belongs to ``owner``; keep it only in ``owner`` or in
objects that do not outlive it (once the owner is collected, the field may be given to
another owner). The pool belongs to one Taichi program: `tifish.init` (a reset) empties it.
"""
from __future__ import annotations

import weakref

import taichi as ti

_state: dict = {"runtime": None, "free": {}}


def _runtime():
    return ti.lang.impl.get_runtime()


def _pool() -> dict:
    """The free lists of the current Taichi program (emptied when the program changed)."""
    owner = _state["runtime"]
    if owner is None or owner() is not _runtime():
        _state["runtime"] = weakref.ref(_runtime())
        _state["free"] = {}
    return _state["free"]


def _give_back(epoch, key, field) -> None:
    """Finalizer of an owner: its field is free again, unless Taichi was reset since it was
    taken (``epoch``: the weak reference to the program that `_pool` held then)."""
    if epoch is _state["runtime"]:
        _state["free"].setdefault(key, []).append(field)


def field(owner, dtype, shape, n: int = 0):
    """A zeroed Taichi field of ``dtype`` and ``shape`` for ``owner``: scalar for n = 0, else
    of n-vectors. Reused from a collected owner when one left such a field."""
    shape = tuple(int(s) for s in (shape if isinstance(shape, (tuple, list)) else (shape,)))
    key = (int(n), dtype, shape)
    free = _pool().get(key)
    if free:
        f = free.pop()
        f.fill(0)
    elif n:
        f = ti.Vector.field(n, dtype, shape=shape)
    else:
        f = ti.field(dtype, shape=shape)
    weakref.finalize(owner, _give_back, _state["runtime"], key, f)
    return f
