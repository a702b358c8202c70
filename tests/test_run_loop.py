"""The time loop of `simulate` (`tifish.run_loop.FlowRun`): a capture has the same entries
before and after steps, and a freshly built run given it finishes with the same results."""
import numpy as np
import pytest

import tifish

pytest.importorskip("taichi")


def _run():
    """A tiny swimmer run: 4 outputs (0 to 1.5 ms), 10 steps between outputs."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.config import load_preset
    from tifish.run_loop import FlowRun
    from tifish.synth.steady import steady_swimmer

    tifish.init(arch="cpu", precision="f64", quiet=True)
    cfg = load_preset("ci", None, cells_per_length=10.0, margin=0.3, duration=0.0015)
    return FlowRun(BodyKinematics(steady_swimmer(cycles=0.5, stations=41)), cfg)


@pytest.mark.slow  # two runs in one process: the second compiles every kernel again (330 s here)
def test_a_fresh_run_given_a_capture_after_steps_finishes_the_same():
    """Second method: the uninterrupted run. Issue 19: a fresh run (no previous step, no
    previous body momentum) refused a capture taken after a step."""
    from tifish.run_loop import META_ENTRIES
    from tifish.snapshot import SnapshotMismatch

    original = _run()
    fresh_arrays, fresh_meta = original.capture()
    for _ in range(2):
        original.advance_to_next_output()
    arrays, meta = original.capture()
    assert original.steps == 10 and original.solver.dt_prev is not None
    assert set(arrays) - set(fresh_arrays) == {"s:solver.dt_prev"}
    assert set(fresh_arrays) - set(arrays) == {"z:solver.dt_prev"}
    assert set(META_ENTRIES) <= set(meta) and set(meta) == set(fresh_meta)
    assert fresh_arrays["body/momentum_prev"].shape == (0, 3) and arrays["body/momentum_prev"].shape == (2, 3)

    resumed = _run()
    partial = {k: v for k, v in arrays.items() if k != "frames/slip"}
    with pytest.raises(SnapshotMismatch, match="lacks frames/slip"):
        resumed.restore(partial, meta)
    assert resumed.steps == 0 and resumed.solver.dt_prev is None   # refused untouched
    resumed.restore(arrays, meta)
    for run in (original, resumed):
        while not run.finished:
            run.advance_to_next_output()
    assert resumed.steps == original.steps == 30
    a, b = original.results(), resumed.results()
    assert sorted(a) == sorted(b)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
