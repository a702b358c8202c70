"""tifish.kernels.threads: which loops run on one CPU thread, and that both paths agree."""

import numpy as np
import pytest

import tifish


@pytest.fixture(scope="module", autouse=True)
def _cpu():
    # two threads, so that large loops take the thread pool and both paths are exercised
    tifish.init(arch="cpu", precision="f64", quiet=True, cpu_threads=2)
    yield
    tifish.init(arch="cpu", precision="f64", quiet=True)


def test_default_thread_count(monkeypatch):
    from tifish.run.runtime import cpu_threads_default

    monkeypatch.setenv("TIFISH_CPU_THREADS", "3")
    assert cpu_threads_default() == 3
    monkeypatch.setenv("TIFISH_CPU_THREADS", "none")
    with pytest.raises(ValueError, match="TIFISH_CPU_THREADS"):
        cpu_threads_default()
    monkeypatch.delenv("TIFISH_CPU_THREADS")
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    assert cpu_threads_default() == 1
    monkeypatch.setattr("os.cpu_count", lambda: 8)
    assert cpu_threads_default() == 8


def test_one_thread_serialises_every_loop():
    from tifish.kernels import threads

    threads.set_cpu_threads(1)
    try:
        assert threads.one_thread((512, 512, 512), threads.MOMENTUM)
    finally:
        threads.set_cpu_threads(2)


def test_small_loops_are_serial_large_ones_parallel():
    from tifish.kernels.threads import LIGHT, MOMENTUM, SERIAL_WORK, one_thread

    assert one_thread((8, 8, 8))
    assert one_thread(32 ** 3, LIGHT)                    # 98 µs of work: below the hand-over
    assert not one_thread((128, 128, 128))
    assert not one_thread(32 ** 3, MOMENTUM)             # 0.8 ms: two threads pay
    assert one_thread(int(SERIAL_WORK // LIGHT), LIGHT)
    assert not one_thread(int(SERIAL_WORK // LIGHT) + 1, LIGHT)


@pytest.mark.parametrize("n", [8, 96])      # serial (8³) and parallel (96³) paths
def test_reductions_match_numpy_on_both_paths(n):
    import taichi as ti

    from tifish.kernels import poisson, readback, reduce
    from tifish.kernels.threads import LIGHT, one_thread

    assert one_thread((n, n, n), LIGHT / 2) == (n == 8)
    rng = np.random.default_rng(n)
    a = rng.standard_normal((n, n, n))
    f = ti.field(ti.f64, shape=(n, n, n))
    f.from_numpy(a)
    out = ti.field(ti.f64, shape=3)
    poisson.field_stats(f, out)
    s, s2, _ = readback.read3(out)
    assert s == pytest.approx(a.sum(), rel=1e-10, abs=1e-9)
    assert s2 == pytest.approx((a * a).sum(), rel=1e-12)
    assert reduce.max_abs(f) == pytest.approx(np.abs(a).max(), rel=1e-15)
    assert reduce.total(f) == pytest.approx(a.sum(), rel=1e-10, abs=1e-9)


def test_smoothing_is_the_same_serial_or_parallel():
    """A red-black half sweep updates cells that do not depend on each other, so the serial
    loop (small grid) and the threaded one must give identical numbers: compare the threaded
    sweep on 64³ against a NumPy red-black sweep."""
    import taichi as ti

    from tifish.kernels import poisson

    n = 64
    rng = np.random.default_rng(1)
    x0 = rng.standard_normal((n, n, n))
    b0 = rng.standard_normal((n, n, n))
    x = ti.field(ti.f64, shape=(n, n, n))
    b = ti.field(ti.f64, shape=(n, n, n))
    x.from_numpy(x0)
    b.from_numpy(b0)
    poisson.smooth(x, b, 0, 7, 0.0)           # periodic on every axis
    i, j, k = np.indices((n, n, n))
    red = (i + j + k) % 2 == 0
    nb = sum(np.roll(x0, s, a) for a in range(3) for s in (1, -1))
    want = np.where(red, (nb - b0) / 6.0, x0)
    np.testing.assert_allclose(x.to_numpy(), want, rtol=1e-13, atol=1e-13)


def test_block_pool_loops_serialise_only_on_one_thread():
    from tifish.kernels import threads

    assert not threads.serial()                     # this module runs two threads
    threads.set_cpu_threads(1)
    try:
        assert threads.serial()
    finally:
        threads.set_cpu_threads(2)


def _amr_tgv_steps(cpu_threads: int) -> list[np.ndarray]:
    """Two time steps of the amr-tgv vortex on a two-level hierarchy (ghost fills, refluxing,
    the FAC projection), at ``cpu_threads``: the face velocities of every level."""
    import math

    import taichi as ti

    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.validate import amr_tgv

    tifish.init(arch="cpu", precision="f64", quiet=True, cpu_threads=cpu_threads)
    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in amr_tgv.BOX)
    hier = Hierarchy.from_boxes((16, 16, 4), L / 16, [(lo, hi)])
    flow = AMRFlow(hier, ti.f64, 1000.0, 1000.0 * amr_tgv.NU)
    flow.set_velocity(amr_tgv.exact(0.0))
    for _ in range(2):
        flow.step(0.25 * hier.finest.h / 2)
    return [u.to_numpy() for lf in flow.levels for u in lf.u]


def test_block_pool_kernels_agree_serial_and_threaded():
    """The block-pool kernels compile serial loops on one thread and parallel ones on two:
    every loop writes each entry once from values no other iteration of it writes (ghost
    rows, red-black colours, per-block sums), so both give the same numbers up to the
    compiler's rounding (the two loop forms are optimised apart: 6e-17 here, on velocities of
    order 1)."""
    threaded = _amr_tgv_steps(2)
    serial = _amr_tgv_steps(1)
    tifish.init(arch="cpu", precision="f64", quiet=True, cpu_threads=2)
    scale = max(np.abs(b).max() for b in serial)
    assert scale > 0.5
    for a, b in zip(threaded, serial):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-13 * scale)
