"""Host tables and level arrays on the device (Taichi ndarrays)."""
from __future__ import annotations

import numpy as np
import taichi as ti

from tifish.amr.ghosts import GhostTable
from tifish.amr.layout import LevelLayout
from tifish.amr.transfer import RefluxTable


def index_array(a: np.ndarray):
    """An int32 ndarray holding ``a`` (flat indices fit: a level has < 2³¹ values)."""
    a = np.ascontiguousarray(np.asarray(a, dtype=np.int64))
    if a.size and a.max() >= 2 ** 31:
        raise OverflowError("flat index beyond int32")
    out = ti.ndarray(ti.i32, shape=a.shape if a.size else (1,) + a.shape[1:])
    if a.size:
        out.from_numpy(a.astype(np.int32))
    return out


def real_array(a: np.ndarray, dtype):
    """A ``dtype`` ndarray holding ``a``."""
    a = np.ascontiguousarray(a)
    out = ti.ndarray(dtype, shape=a.shape if a.size else (1,) + a.shape[1:])
    if a.size:
        out.from_numpy(a.astype(np.float32 if dtype == ti.f32 else np.float64))
    return out


class DeviceGhosts:
    """A `GhostTable` on the device; ``empty`` when it has no rows."""

    def __init__(self, t: GhostTable, dtype):
        self.empty = t.n_rows == 0
        self.rows = index_array(t.rows)
        self.ptr = index_array(t.ptr)
        self.src = index_array(t.src)
        self.from_parent = index_array(t.from_parent)
        self.weight = real_array(t.weight, dtype)


class DeviceReflux:
    """A `RefluxTable` on the device."""

    def __init__(self, t: RefluxTable):
        self.empty = t.n_faces == 0
        self.start = index_array(t.start)
        self.coarse = index_array(t.coarse)
        self.covered = index_array(t.covered)
        self.fine = index_array(t.fine)
        self.ghost = index_array(t.ghost)


def level_array(layout: LevelLayout, dtype):
    """A zeroed flat cell array of a level."""
    a = ti.ndarray(dtype, shape=(max(layout.size, 1),))
    a.fill(0)
    return a
