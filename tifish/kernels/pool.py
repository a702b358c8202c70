"""Taichi fields handed on from owner to owner, so kernels compile once per shape, not per object.

Why: a kernel argument annotated ``ti.template()`` gets one compiled instance per distinct
field object (Taichi keys its template instances on the field itself), and so do a field's own
``to_numpy``, ``from_numpy`` and ``fill``. Without this pool every new `Grid`, `FlowSolver`,
`Multigrid` or immersed body compiles all its kernels again: from an empty offline cache an
LLVM compile of each, warm a load from the cache. With it, when an owner has been garbage
collected its fields go back to the pool, and the next owner asking for the same set gets
them, zeroed (as new fields are), with the instances Taichi already holds for them.

Whole sets only: an owner's fields are reused together or not at all. Taichi places the
fields allocated between two kernel launches in one SNode tree, and the compiled code of a
kernel depends on which of its fields share a tree: `stencil.divergence`, which stores
``b`` and sums into ``stats`` in one loop, rounds its sums differently when the two lie in
different trees (measured: Σ b differed by 4e-15 on a 12 x 12 x 16 box). Handing back a set
keeps every pair of one owner's fields in one tree, as freshly allocated ones are, so results
stay bit-identical. (Fields of different owners may share a tree or not, depending on the
launches between their allocations, as before; no kernel here is sensitive to that.)

Rule for callers: the fields belong to ``owner``; keep them only in ``owner`` or in objects
that do not outlive it (once the owner is collected they may be given to another owner).
The pool belongs to one Taichi program: a reset by `tifish.init` empties it.
"""
from __future__ import annotations

import weakref

import taichi as ti

_state: dict = {"runtime": None, "free": {}}

#: one field of a set: (vector length, 0 for a scalar field; dtype; shape)
Spec = tuple


def _pool() -> dict:
    """The free sets of the current Taichi program (emptied when the program changed)."""
    now = ti.lang.impl.get_runtime()
    ref = _state["runtime"]
    if ref is None or ref() is not now:
        _state["runtime"] = weakref.ref(now)
        _state["free"] = {}
    return _state["free"]


def _give_back(epoch, key, fields) -> None:
    """Finalizer of an owner: its set is free again, unless Taichi was reset since it was
    taken (``epoch``: the weak reference to the program that `_pool` held then)."""
    if epoch is _state["runtime"]:
        _state["free"].setdefault(key, []).append(fields)


def _new(n: int, dtype, shape):
    return ti.Vector.field(n, dtype, shape=shape) if n else ti.field(dtype, shape=shape)


def spec(dtype, shape, n: int = 0) -> Spec:
    """One field of a set: ``dtype``, ``shape`` (int or tuple), scalar (n = 0) or n-vectors."""
    shape = tuple(int(s) for s in (shape if isinstance(shape, (tuple, list)) else (shape,)))
    return (int(n), dtype, shape)


def fields(owner, specs) -> list:
    """Zeroed Taichi fields of ``specs`` (a sequence of `spec`) for ``owner``, in order:
    a collected owner's set of the same specs when there is one, else new fields."""
    key = tuple(specs)
    free = _pool().get(key)
    if free:
        out = free.pop()
        for f in out:
            f.fill(0)
    else:
        out = [_new(*s) for s in key]
    weakref.finalize(owner, _give_back, _state["runtime"], key, out).atexit = False
    return list(out)
