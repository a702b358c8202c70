"""Host tables built on worker threads (tifish.amr.host_pool) are the serial build's."""
import numpy as np
import taichi as ti

import tifish
from tifish.amr import host_pool


def test_submitted_jobs_keep_their_results_and_errors():
    jobs = [host_pool.submit(lambda k=k: np.full(3, k)) for k in range(7)]
    assert [int(j.result()[0]) for j in jobs] == list(range(7))

    def bad():
        raise ValueError("nesting")
    try:
        host_pool.submit(bad).result()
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

    host_pool.submit(lambda: 1).result()               # the parent's pool is running
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        assert pool.apply_async(_child_jobs).get(timeout=60) == [0, 1, 2]


def _child_jobs():
    return [j.result() for j in [host_pool.submit(lambda k=k: k) for k in range(3)]]


def _count_blocks(layout, k):
    import os
    import time
    return layout.n_blocks + k, os.getpid(), time.perf_counter_ns()


def test_a_prepared_job_is_taken_by_the_same_job_on_equal_layouts():
    """`prepare` runs a job once, in the worker process; a `submit` of it on another but
    equal layout takes the prepared result; a different argument is a different job, run
    here; `forget_prepared` drops what was not taken."""
    import os

    from tifish.amr.layout import LevelLayout

    def layout(blocks):
        return LevelLayout(0.1, (16, 16, 16), 8, 2, np.asarray(blocks), (True,) * 3)

    host_pool.prepare(_count_blocks, layout([[0, 0, 0], [1, 0, 0]]), 10)
    host_pool.prepare(_count_blocks, layout([[0, 0, 0], [1, 0, 0]]), 10)   # not twice
    assert host_pool.prepared() == 1
    # blocks given in another order: the same layout (sorted by key)
    value, pid, _ = host_pool.submit(_count_blocks, layout([[1, 0, 0], [0, 0, 0]]), 10).result()
    assert value == 12 and pid != os.getpid() and host_pool.prepared() == 0
    host_pool.prepare(_count_blocks, layout([[0, 0, 0]]), 20)
    value, pid, _ = host_pool.submit(_count_blocks, layout([[0, 0, 0]]), 21).result()
    assert value == 22 and pid == os.getpid()
    value, pid, _ = host_pool.submit(_count_blocks, layout([[0, 1, 0]]), 20).result()
    assert value == 21 and pid == os.getpid()
    assert host_pool.prepared() == 1
    host_pool.forget_prepared()
    assert host_pool.prepared() == 0


def test_a_regrid_onto_prepared_tables_is_the_unprepared_one():
    """`tifish.amr.regrid.prepare` builds every host job the regrid submits (none is left
    over or built again), and the flow it gives is bit for bit the cold regrid's, one step
    on."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.regrid import prepare, regrid

    tifish.init(arch="cpu", precision="f64", quiet=True)
    boxes = [((0.25, 0.25, 0.25), (0.75, 0.75, 0.75)), ((0.375, 0.375, 0.375), (0.625, 0.625, 0.5))]
    old = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, boxes, refine_ratio=2, block=8)
    moved = [((a[0] + 0.125, a[1], a[2]), (b[0] + 0.125, b[1], b[2])) for a, b in boxes]
    new = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, moved, refine_ratio=2, block=8)
    flow = AMRFlow(old, ti.f64, 1.0, 0.01)
    rng = np.random.default_rng(3)
    for lf in flow.levels:
        for u in lf.u:
            u.from_numpy(rng.standard_normal(u.shape))
    flow.project(None)
    cold = regrid(flow, new)
    prepare(flow, Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, moved, refine_ratio=2,
                                       block=8))
    assert host_pool.prepared() >= 10
    warm = regrid(flow, new)
    assert host_pool.prepared() == 0
    for g in (cold, warm):
        g.step(1e-3)
    for a, b in zip(cold.levels, warm.levels):
        for c in range(3):
            assert np.array_equal(a.u[c].to_numpy(), b.u[c].to_numpy())
