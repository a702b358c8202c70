"""Host tables and level arrays on the device (Taichi ndarrays)."""
from __future__ import annotations

import ctypes

import numpy as np
import taichi as ti

from tifish.amr.ghosts import GhostTable, PackedGhosts, int32_indices, pack
from tifish.amr.replay import direct as _direct
from tifish.amr.layout import LevelLayout
from tifish.amr.transfer import RefluxTable


class _Unfilled(ti.lang._ndarray.ScalarNdarray):
    """A scalar ndarray whose memory is not zeroed at creation (`ti.ndarray` zero-fills
    it, a pass over the memory that a table written at once does not need: a regrid
    uploads some 300 MB of tables)."""

    def __init__(self, dtype, shape):
        # what ScalarNdarray.__init__ does, without the zero fill and the call-site trace
        ti.lang._ndarray.Ndarray.__init__(self)
        self.dtype = ti.lang.util.cook_dtype(dtype)
        self.arr = ti.lang.impl.get_runtime().prog.create_ndarray(
            self.dtype, tuple(shape), layout=ti.lang.enums.Layout.NULL, zero_fill=False,
            dbg_info=ti._lib.core.DebugInfo())
        self.shape = tuple(self.arr.shape)
        self.element_type = dtype


_unfilled_ok = True


def _numpy_type(dtype):
    """The NumPy type of a Taichi scalar type this module uses (None for others)."""
    return {ti.f64: np.float64, ti.f32: np.float32, ti.i32: np.int32}.get(dtype)


def host_view(nd) -> np.ndarray | None:
    """A flat NumPy view of a scalar ndarray's memory where the backend keeps it in host
    memory (the CPU backends), else None. Copies through it run at memory speed: Taichi's
    ``from_numpy`` and ``to_numpy`` launch an element-by-element copy kernel, 6-9 times
    slower here (160 MB: 0.26 s and 0.40 s against 0.045 s), which made most of a regrid's
    upload time."""
    dtype = _numpy_type(nd.dtype)
    try:
        if dtype is None or ti.lang.impl.current_cfg().arch not in (ti.x64, ti.arm64):
            return None
        ti.sync()           # kernels that write it have finished
        ptr = ti.lang.impl.get_runtime().prog.get_ndarray_data_ptr_as_int(nd.arr)
    except (AttributeError, TypeError):      # another Taichi
        return None
    count = int(np.prod(nd.shape))
    buf = (ctypes.c_char * (count * np.dtype(dtype).itemsize)).from_address(ptr)
    return np.frombuffer(buf, dtype=dtype)


def upload(nd, a: np.ndarray) -> None:
    """``nd`` ← ``a`` (its shape; converted to the ndarray's type)."""
    view = host_view(nd)
    if view is None:
        nd.from_numpy(np.ascontiguousarray(a, dtype=_numpy_type(nd.dtype)))
        return
    if np.size(a) != view.size:
        raise ValueError(f"{np.size(a)} values for an ndarray of {view.size}")
    view[:] = np.asarray(a).reshape(-1)


def download(nd) -> np.ndarray:
    """A NumPy copy of ``nd`` (its shape)."""
    view = host_view(nd)
    if view is None:
        return nd.to_numpy()
    return view.reshape(nd.shape).copy()


def _uninitialised(dtype, shape):
    """A ``dtype`` ndarray of ``shape`` whose memory is not zeroed (`_Unfilled`), or a
    zeroed one where this Taichi lacks the constructor it uses."""
    global _unfilled_ok
    if _unfilled_ok:
        try:
            return _Unfilled(dtype, shape)
        except (AttributeError, TypeError):   # another Taichi: its public constructor
            _unfilled_ok = False
    return ti.ndarray(dtype, shape=shape)


def _filled_from(a: np.ndarray, dtype):
    """A ``dtype`` ndarray holding ``a`` (its shape; one value if empty)."""
    if not a.size:
        return ti.ndarray(dtype, shape=(1,) + a.shape[1:])
    out = _uninitialised(dtype, a.shape)
    upload(out, a)
    return out


def index_array(a: np.ndarray):
    """An int32 ndarray holding ``a`` (`int32_indices`)."""
    return _filled_from(int32_indices(a), ti.i32)


def real_array(a: np.ndarray, dtype):
    """A ``dtype`` ndarray holding ``a``."""
    a = np.ascontiguousarray(a)
    return _filled_from(a.astype(np.float32 if dtype == ti.f32 else np.float64), dtype)


def scratch(size: int, dtype):
    """A ``dtype`` ndarray of ``size`` values, not initialised: for a kernel that writes
    every value the caller reads."""
    return _uninitialised(dtype, (max(int(size), 1),))


def zeros(size: int, dtype):
    """A zeroed ``dtype`` ndarray of ``size`` values (`ti.ndarray` zero-fills its memory
    on the device at creation: no host copy, no second fill)."""
    return ti.ndarray(dtype, shape=(max(int(size), 1),))


class DeviceGhosts:
    """A `GhostTable` (or its `PackedGhosts`) on the device; ``empty`` when it has no rows.
    Single-entry rows of the level itself go to a copy table (a plain copy kernel, no CSR
    loop) unless ``split`` is False (then ``rows`` ... hold every row, for kernels that walk
    the CSR themselves)."""

    def __init__(self, t: GhostTable | PackedGhosts, dtype, split: bool = True):
        p = t if isinstance(t, PackedGhosts) else pack(t, split)
        self.n_copy = len(p.copy_rows)
        self.copy_rows = index_array(p.copy_rows)
        self.copy_src = index_array(p.copy_src)
        self.copy_weight = real_array(p.copy_weight, dtype)
        self.n_rows = len(p.rows)
        self.empty = p.empty
        self.rows = index_array(p.rows)
        self.ptr = index_array(p.ptr)
        self.src = index_array(p.src)
        self.weight = real_array(p.weight, dtype)

    def fill(self, x, parent, parent_scale: float, launch=None) -> None:
        """Fill the ghosts of level array ``x`` (``parent``: its coarser level's array; its
        entries scaled by ``parent_scale``). launch: how kernels are launched (default now;
        a `tifish.amr.replay.Launches` records them)."""
        from tifish.kernels import amr as K

        launch = _direct if launch is None else launch
        if self.n_copy and self.n_rows:     # one launch for both
            launch(K.fill_ghosts, x, parent, self.copy_rows, self.copy_src, self.copy_weight,
                   self.n_copy, self.rows, self.ptr, self.src, self.weight, self.n_rows,
                   parent_scale)
        elif self.n_copy:
            launch(K.ghost_copy, x, self.copy_rows, self.copy_src, self.copy_weight)
        elif self.n_rows:
            launch(K.ghost_fill, x, parent, self.rows, self.ptr, self.src, self.weight,
                   parent_scale)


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
    return zeros(layout.size, dtype)


class DeviceFluxRows:
    """A `tifish.amr.momentum_flux.FluxRows` group on the device."""

    def __init__(self, t, dtype):
        self.c, self.a, self.on_fine = t.c, t.a, t.on_fine
        self.dst = index_array(t.dst)
        self.ptr = index_array(t.ptr)
        self.level = index_array(t.level)
        self.idx = index_array(t.idx)
        self.weight = real_array(t.weight, dtype)
