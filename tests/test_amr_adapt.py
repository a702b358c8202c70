"""The adaptive hierarchy over time (tifish.amr.adapt): the vorticity kernel against the
analytic curl, tags against the analytic threshold set, the cadence rule, and a moving
body's points always on the finest level."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.validate.amr_tgv import exact
from tifish.amr import device
from tifish.kernels import amr_tag as KT
from tifish.amr.adapt import Adaptive, holds, regrid_interval, tagged_cells
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.tagging import TagRule


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


# the Taylor-Green face means of `amr-tgv` (U = k = 1: solenoidal)
_tgv = exact(0.0)


def _flow(n0):
    L = 2 * math.pi
    hier = Hierarchy.from_boxes((n0, n0, n0 // 4), L / n0,
                                [((L / 4, L / 4, 0), (3 * L / 4, 3 * L / 4, L / 4))],
                                refine_ratio=2)
    f = AMRFlow(hier, ti.f64, 1.0, 0.01)
    f.set_velocity(_tgv)
    return f


def _vorticity_error(f, l):
    lay, lf = f.hier.levels[l], f.levels[l]
    w = device.level_array(lay, ti.f64)
    KT.cell_vorticity(*lf.u, w, lf.lay, lay.n_blocks, lay.block, lay.ghost, 1.0 / lay.h)
    flat, G = lay.interior_cells()
    X = (G + 0.5) * lay.h
    want = np.abs(2 * np.sin(X[:, 0]) * np.sin(X[:, 1]))    # ω_z of the vortex
    return float(np.max(np.abs(w.to_numpy()[flat] - want)))


def test_cell_vorticity_converges_to_the_analytic_curl_at_second_order():
    e = []
    for n0 in (16, 32):
        f = _flow(n0)
        f.synchronise_velocity()
        e.append(_vorticity_error(f, 1))
    assert e[1] < 0.05
    assert math.log2(e[0] / e[1]) > 1.8


def test_tagged_cells_are_those_above_the_threshold():
    f = _flow(32)
    tags = tagged_cells(f, (1.0,))
    lay = f.hier.levels[0]
    _, G = lay.interior_cells()
    X = (G + 0.5) * lay.h
    w = np.abs(2 * np.sin(X[:, 0]) * np.sin(X[:, 1]))
    got = {tuple(g) for g in tags[0]}
    sure = {tuple(g) for g in G[w > 1.1]}
    never = {tuple(g) for g in G[w < 0.9]}
    assert sure <= got and not (got & never)
    assert len(tagged_cells(f, (np.inf,))[0]) == 0
    # the same cells in the same order as a mask over every interior cell's flat index
    lf = f.levels[0]
    full = device.level_array(lay, ti.f64)
    KT.cell_vorticity(*lf.u, full, lf.lay, lay.n_blocks, lay.block, lay.ghost, 1.0 / lay.h)
    flat, G = lay.interior_cells()
    assert np.array_equal(tags[0], G[full.to_numpy()[flat] > 1.0])


def test_the_regrid_interval_bounds_the_travel_by_the_buffer():
    assert regrid_interval(2.0, 0.01, 0.1, 4, 50) == 20      # 4 · 0.1 / (2 · 0.01)
    assert regrid_interval(2.0, 0.5, 0.1, 4, 50) == 1
    assert regrid_interval(0.0, 0.01, 0.1, 4, 50) == 50
    assert regrid_interval(1e-3, 0.01, 0.1, 4, 50) == 50


def test_a_moving_cloud_stays_on_the_finest_level_through_regrids():
    L = 2 * math.pi
    hier = Hierarchy.from_boxes((32, 32, 32), L / 32, [((2.0,) * 3, (3.0,) * 3)],
                                refine_ratio=2, periodic=(False,) * 3)
    from tifish.flow.boundary import Boundary
    f = AMRFlow(hier, ti.f64, 1.0, 0.01, boundary=Boundary.closed_box())
    rng = np.random.default_rng(0)
    cloud = rng.uniform(-0.3, 0.3, (40, 3))
    speed = np.array([0.6, 0.3, 0.0])

    def points(t):
        return np.array([2.0, 2.0, 3.0]) + cloud + speed * t
    a = Adaptive(TagRule((np.inf,), body_pad=4, buffer=4), points, float(np.linalg.norm(speed)),
                 max_interval=10)
    dt = 0.02
    rebuilt = 0
    for _ in range(150):
        if a.due(f):
            g = a.regrid(f, dt)
            rebuilt += g is not f
            f = g
        # the clock moves without flow (the test is about the blocks): the points until the
        # next regrid lie on the finest level with the pad
        h = f.hier.finest.h
        for t in np.linspace(f.time, f.time + dt, 3):
            G = np.floor((points(t) - f.hier.origin) / h).astype(int)
            for d in ((-4, -4, -4), (4, 4, 4), (-4, 4, 0)):
                assert f.hier.finest.covers(G + np.asarray(d)).all()
        f.time += dt
        f.step_count += 1
    assert rebuilt >= 2
    assert holds(f.hier.finest, f.hier.finest)
    # rebuilds onto hierarchies planned ahead (their tables built meanwhile) happened, and
    # plans that kept the blocks for half an interval when they held no more; the points
    # stayed on the finest level through both (above)
    assert sum(h["ahead"] for h in a.history) >= 1, a.history
    assert any(h["deferred"] for h in a.history), a.history


def test_a_rebuild_onto_the_plan_ahead_takes_the_box_look_ups_prepared_with_it(monkeypatch):
    """The body's box moves onto the rebuilt hierarchy with the look-ups the worker built
    beside its tables (they were once dropped before the box was bound, and built again
    on the regrid's thread: 0.2 s of each rebuild at ℓ/128)."""
    from tifish.amr import host_pool
    from tifish.amr.patch import FinestPatch, box_face_slots
    from tifish.flow.boundary import Boundary

    L = 2 * math.pi
    hier = Hierarchy.from_boxes((32, 32, 32), L / 32, [((2.0,) * 3, (3.0,) * 3)],
                                refine_ratio=2, periodic=(False,) * 3)
    f = AMRFlow(hier, ti.f64, 1.0, 0.01, boundary=Boundary.closed_box())
    speed = np.array([0.6, 0.3, 0.0])

    def points(t):
        return np.array([2.0, 2.0, 3.0]) + np.array([[-0.3, 0.0, 0.0], [0.3, 0.3, 0.3]]) \
            + speed * t
    a = Adaptive(TagRule((np.inf,), body_pad=4, buffer=4), points, float(np.linalg.norm(speed)),
                 max_interval=10)
    h = hier.finest.h
    lo = np.floor((points(0.0).min(0) - hier.origin) / h).astype(np.int64) - 6
    patch = FinestPatch(f, lo=lo, hi=lo + 24)
    taken = []
    submit = host_pool.submit

    def watched(fn, *args):
        if fn is box_face_slots:
            taken.append(host_pool.job_key(fn, args) in host_pool._prepared)
        return submit(fn, *args)
    monkeypatch.setattr(host_pool, "submit", watched)
    dt = 0.02
    for _ in range(150):
        if a.due(f):
            before = len(taken)
            f = a.regrid(f, dt, patch)
            if a.history[-1]["ahead"]:
                assert taken[before:] == [True] * 3, a.history[-1]
        f.time += dt
        f.step_count += 1
    assert sum(h["ahead"] for h in a.history) >= 1, a.history
    assert patch.holds(points(f.time), a.margin)


def test_the_body_is_never_asked_for_after_the_motions_end():
    asked = []

    def points(t):
        if t > 1.0 + 1e-12:
            raise ValueError("time outside the sequence")
        asked.append(t)
        return np.zeros((1, 3)) + t

    a = Adaptive(TagRule((np.inf,)), points, 1.0, t_end=1.0)
    hier = Hierarchy.from_boxes((16, 16, 16), 0.02, [((0.1,) * 3, (0.2,) * 3)],
                                refine_ratio=2, periodic=(False,) * 3)
    corners, _ = a.swept(hier, 0.9, 1.3)
    assert max(asked) == 1.0 and len(corners) == 2 * len(asked)


def test_the_reduced_sweep_plans_and_places_the_box_as_every_point_does():
    """`Adaptive.swept`'s corners and cube centres give the tagging and the box tests the
    answers all the swept points give (a brute-force comparison)."""
    from tifish.amr.patch import FinestPatch
    from tifish.amr.tagging import adapted_hierarchy
    from tifish.flow.boundary import Boundary

    L = 2 * math.pi
    hier = Hierarchy.from_boxes((32, 32, 32), L / 32, [((2.0,) * 3, (3.5,) * 3)],
                                refine_ratio=2, periodic=(False,) * 3)
    f = AMRFlow(hier, ti.f64, 1.0, 0.01, boundary=Boundary.closed_box())
    rng = np.random.default_rng(5)
    cloud = rng.normal(0.0, 0.25, (300, 3))

    def points(t):
        return (np.array([2.6, 2.7, 2.8]) + cloud * (1.0 + 0.3 * t)
                + np.array([0.5, 0.2, 0.0]) * t)
    a = Adaptive(TagRule((np.inf,), body_pad=4, buffer=4), points, 0.9, max_interval=10)
    times = a.sample_times(0.0, 0.6, hier.finest.h)
    every = np.concatenate([points(t) for t in times])
    corners, cubes = a.swept(hier, 0.0, 0.6)
    rule = TagRule((np.inf,), body_pad=4, buffer=4)
    got = adapted_hierarchy(hier, [np.zeros((0, 3), dtype=np.int64)], cubes, rule)
    want = adapted_hierarchy(hier, [np.zeros((0, 3), dtype=np.int64)], every, rule)
    assert got.signature() == want.signature()
    lo = a.patch_lo(f, every, (40, 40, 40))
    assert np.array_equal(a.patch_lo(f, corners, (40, 40, 40)), lo)
    patch = FinestPatch(f, lo=lo, hi=lo + 40)
    held = [patch.holds(every, margin) for margin in range(0, 20)]
    assert True in held and False in held      # both answers are asked for
    assert [patch.holds(corners, margin) for margin in range(0, 20)] == held
