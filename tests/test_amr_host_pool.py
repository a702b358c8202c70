"""Host tables built on worker threads (tifish.amr.host_pool) are the serial build's."""
import numpy as np
import taichi as ti

import tifish
from tifish.amr import host_pool


def test_run_all_keeps_order_and_raises():
    out = host_pool.run_all([lambda k=k: np.full(3, k) for k in range(7)])
    assert [int(a[0]) for a in out] == list(range(7))

    def bad():
        raise ValueError("nesting")
    try:
        host_pool.run_all([lambda: 1, bad])
    except ValueError as e:
        assert "nesting" in str(e)
    else:
        raise AssertionError("the job's error was lost")


def _tables(flow):
    out = []
    for lf in flow.levels:
        for g in lf.ghosts:
            out += [g.copy_rows, g.copy_src, g.copy_weight, g.rows, g.ptr, g.src, g.weight]
    for m in flow.poisson.mg:
        for g in [m.ghosts_face, m.ghosts_all] + list(m.ghosts_colour):
            out += [g.rows, g.ptr, g.src, g.weight, g.copy_rows, g.copy_src]
    for groups in flow._flux_rows[1]:
        for t in groups:
            out += [t.dst, t.ptr, t.idx, t.weight]
    return [a.to_numpy() for a in out]


def test_threaded_build_equals_serial(monkeypatch):
    """A three-level hierarchy's flow built on the worker threads and on the caller's
    thread alone: every device table equal, value for value."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy

    tifish.init(arch="cpu", precision="f64", quiet=True)
    hier = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16,
                                [((0.25, 0.25, 0.25), (0.75, 0.75, 0.75)),
                                 ((0.375, 0.375, 0.375), (0.625, 0.625, 0.5))],
                                refine_ratio=2, block=8)
    threaded = _tables(AMRFlow(hier, ti.f64, 1.0, 0.01))
    monkeypatch.setattr(host_pool, "workers", lambda: 1)
    monkeypatch.setattr(host_pool, "submit", _inline)
    serial = _tables(AMRFlow(hier, ti.f64, 1.0, 0.01))
    assert len(threaded) == len(serial)
    for a, b in zip(threaded, serial):
        assert np.array_equal(a, b)


class _Done:
    def __init__(self, value):
        self.value = value

    def result(self):
        return self.value


def _inline(fn, *args, **kwargs):
    return _Done(fn(*args, **kwargs))


def test_a_forked_child_builds_with_its_own_threads():
    """A process forked after the pool started (a batch worker) still gets its jobs run."""
    import multiprocessing as mp

    host_pool.run_all([lambda: 1, lambda: 2])          # the parent's pool is running
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        assert pool.apply_async(_child_jobs).get(timeout=60) == [0, 1, 2]


def _child_jobs():
    return host_pool.run_all([lambda k=k: k for k in range(3)])
