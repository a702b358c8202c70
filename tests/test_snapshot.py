"""Snapshots of the flow solver (`tifish.snapshot`): the same entries before and after steps,
a restored solver continues exactly as the original, a snapshot of another build is refused."""
import math

import numpy as np
import pytest

import tifish

ti = pytest.importorskip("taichi")

#: Unequal steps (s): the AB2 weights use dt / dt_prev, so a lost dt_prev shows.
STEPS = (0.05, 0.08, 0.06, 0.07, 0.04)


def _solver(n: int = 8):
    """A Taylor-Green vortex on an n × n × 4 periodic box (tifish.validate.tgv)."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver
    from tifish.validate import tgv

    tifish.init(arch="cpu", precision="f64", quiet=True)
    g = Grid((n, 8, 4), 2 * math.pi / 8)
    s = FlowSolver(g, tgv.DENSITY, tgv.NU * tgv.DENSITY, Boundary.periodic())
    g.set_velocity(*tgv.exact_velocity(g, 0.0))
    return s


def _state(s) -> list[np.ndarray]:
    return [*s.grid.velocity_numpy(), s.grid.pressure_numpy(), s.psi.to_numpy()]


def _names(arrays: dict) -> set[str]:
    return {k.split(":", 1)[1] for k in arrays}


def test_entries_do_not_depend_on_whether_a_step_was_taken():
    from tifish.snapshot import capture

    s = _solver()
    before = capture({"solver": s})
    s.step(STEPS[0])
    after = capture({"solver": s})
    assert _names(before) == _names(after)
    # dt_prev is None before the first step and an entry all the same (issue 19).
    assert "z:solver.dt_prev" in before and float(after["s:solver.dt_prev"]) == STEPS[0]


def _continue(solver, steps) -> list[np.ndarray]:
    for dt in steps:
        solver.step(dt)
    return _state(solver)


def test_a_restored_solver_continues_bit_for_bit():
    """Second method: the uninterrupted solver. A solver given the snapshot after 2 steps
    (or before any) ends the remaining steps with the same fields, to the last bit; the same
    snapshot without its dt_prev (an AB2 first step) ends elsewhere, so the check can fail."""
    from tifish.snapshot import capture, restore

    original = _solver()
    at_start = capture({"solver": original})
    _continue(original, STEPS[:2])
    after_two = capture({"solver": original})
    final = _continue(original, STEPS[2:])
    resumed = _solver()
    resumed.grid.set_velocity(*[np.zeros_like(a) for a in resumed.grid.velocity_numpy()])
    for snap, rest in ((after_two, STEPS[2:]), (at_start, STEPS)):
        restore({"solver": resumed}, snap)
        for a, b in zip(final, _continue(resumed, rest)):
            np.testing.assert_array_equal(a, b)
        assert resumed.step_count == original.step_count == len(STEPS)
        assert resumed.time == original.time and resumed.dt_prev == original.dt_prev
    # No dt_prev: the resumed run is on a first step again (the number a None replaces).
    restore({"solver": resumed}, {k: v for k, v in after_two.items() if k != "s:solver.dt_prev"}
            | {"z:solver.dt_prev": np.zeros(0)})
    assert resumed.dt_prev is None
    u0, u1 = final[0], _continue(resumed, STEPS[2:])[0]
    assert np.max(np.abs(u1 - u0)) > 1e-6 * np.max(np.abs(u0))


def test_a_snapshot_of_another_build_is_refused_untouched():
    from tifish.snapshot import SnapshotMismatch, capture, restore

    s = _solver()
    s.step(STEPS[0])
    snap = capture({"solver": s})
    other = _solver(16)
    u_before = other.grid.velocity_numpy()[0]
    with pytest.raises(SnapshotMismatch, match=r"solver\.grid\.u is float64 \(9, 8, 4\) in the snapshot, "
                                                r"float64 \(17, 8, 4\) here"):
        restore({"solver": other}, snap)
    np.testing.assert_array_equal(other.grid.velocity_numpy()[0], u_before)
    assert other.dt_prev is None
    with pytest.raises(SnapshotMismatch, match=r"holds solver\.extra, which this run does not have"):
        restore({"solver": other}, snap | {"s:solver.extra": np.asarray(1.0)})
    snap.pop("f:solver.H.1")
    with pytest.raises(SnapshotMismatch, match=r"lacks solver\.H\.1"):
        restore({"solver": s}, snap)
    assert s.step_count == 1
