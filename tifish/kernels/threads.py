"""Which loops run on one CPU thread.

With one CPU thread (`tifish.init`'s ``cpu_threads``; the default on machines with two or
fewer cores, where the second core measured no faster) every loop is serialised. With more,
Taichi's CPU backend hands every parallel top-level loop to a thread pool, which costs about
70-90 µs per loop on the project's machines (measured: an empty 4-iteration loop takes 87 µs
parallel, 5 µs serialised), as much as a light stencil pass over 32³ cells on one thread.
Loops whose work is below that are therefore serialised: each kernel states, at compile time,
its item count and the rough single-thread cost per item (ns), and `one_thread` decides. On a
GPU nothing is serialised (one GPU thread would be thousands of times slower)."""

import math

import taichi as ti

# Serialise a loop when its single-thread work is below this (ns): twice the hand-over cost,
# so that two threads would at best break even.
SERIAL_WORK = 150_000.0

# Rough single-thread cost per item on this class of machine (ns), for the kernels' calls.
LIGHT = 3.0        # a 7-point stencil update or a copy per cell
MOMENTUM = 25.0    # QUICK convection + viscous term at one face
POINT = 400.0      # one Lagrangian point spread or interpolated on three face components


_cpu = {"threads": 1}


def set_cpu_threads(n: int) -> None:
    """The CPU thread count `tifish.init` chose; with 1 every loop is serialised (kernels
    compile lazily, after init, so they see it)."""
    _cpu["threads"] = int(n)


def _on_cpu() -> bool:
    return ti.lang.impl.current_cfg().arch in (ti.x64, ti.arm64)


def serial_scatter() -> bool:
    """True when loops that scatter-add onto a grid (immersed-boundary spreading) should run
    on one thread: on the CPU, where a float atomic add is a compare-and-swap loop and two
    cores contend for the same cache lines. Measured on the 128³ bench sphere (38 800 points,
    float32): 3.8 ms on one thread with plain adds against 10.6 ms on two with atomics. On a
    GPU the atomics are cheap and the loop stays parallel."""
    return _on_cpu()


def serial() -> bool:
    """True when every loop should run serially: on a CPU backend with one thread, where
    Taichi's thread pool still costs a hand-over per loop (measured here: 78 against 46 µs
    for a launch of a 1 000-item loop, and 191 against 173 µs at 100 000 items). For
    kernels whose item count is only known at run time (the block pools' ndarrays). Call
    inside ``ti.static``."""
    return _on_cpu() and _cpu["threads"] <= 1


def one_thread(items, cost: float = LIGHT) -> bool:
    """True when a loop of ``items`` iterations (a count, or a field shape whose product is
    the count) of about ``cost`` ns each should run serially (CPU backends only). Call inside
    ``ti.static`` (its result is a compile-time constant)."""
    if not _on_cpu():
        return False
    if _cpu["threads"] <= 1:
        return True
    count = math.prod(items) if isinstance(items, (tuple, list)) else int(items)
    return count * cost <= SERIAL_WORK
