"""Copies between a level's block pool and a dense box of it (`tifish.amr.patch`)."""
import taichi as ti

from tifish.kernels.threads import serial

nd = ti.types.ndarray()


@ti.kernel
def gather(dense: ti.template(), pool: nd, table: nd):
    """dense[I] = pool[table[I]], 0 where table[I] < 0 (the level does not hold I)."""
    ti.loop_config(serialize=ti.static(serial()))
    for I in ti.grouped(ti.ndrange(*dense.shape)):   # a range-for: it can be serialised
        idx = table[I]
        dense[I] = ti.select(idx >= 0, pool[ti.max(idx, 0)], 0.0)


@ti.kernel
def scatter(dense: ti.template(), pool: nd, table: nd):
    """pool[table[I]] = dense[I] where table[I] ≥ 0 (each pool entry appears once)."""
    ti.loop_config(serialize=ti.static(serial()))
    for I in ti.grouped(ti.ndrange(*dense.shape)):   # a range-for: it can be serialised
        idx = table[I]
        if idx >= 0:
            pool[idx] = dense[I]
