"""`simulate` on an adaptive hierarchy (`tifish.run.adaptive_loop`) against the fixed refined
run (a second method), and a resume across regrids against the uninterrupted run."""
import numpy as np
import pytest

from conftest import run_to_end, small_swimmer, two_level_preset

pytest.importorskip("taichi")


def test_the_adaptive_run_gives_the_fixed_hierarchys_loads():
    """Level 1 around the body at each regrid (and where |ω| > 50 1/s) against level 1 over
    the whole swept box: the body sees the same finest faces, so the same loads (measured:
    2.6e-5 of the peak |M| over 2 ms)."""
    from tifish.run.adaptive_loop import AdaptiveFlowRun
    from tifish.run.refined_loop import RefinedFlowRun

    kin = small_swimmer()
    a = AdaptiveFlowRun(kin, two_level_preset(duration=0.001, vorticity_thresholds=(50.0,)))
    f = RefinedFlowRun(kin, two_level_preset(duration=0.001))
    ra, rf = run_to_end(a), run_to_end(f)
    assert a.steps == f.steps
    M_a, M_f = ra["beam/M"], rf["beam/M"]
    assert np.linalg.norm(M_a - M_f) <= 1e-3 * np.linalg.norm(M_f)
    assert ra["grid/cells"].shape == (len(a.output_times), 2)
    assert a.adapt.regrids >= 1


def test_a_resume_across_regrids_finishes_bit_for_bit(monkeypatch):
    from tifish.run import adaptive_loop
    from tifish.run.adaptive_loop import AdaptiveFlowRun

    from tifish.amr import adapt

    # a plan every 3 steps, each for one interval (the hierarchy the resumed run rebuilds is
    # the adapted one, not its own first; the plans after the resume follow the saved clock)
    monkeypatch.setattr(adaptive_loop, "MAX_INTERVAL", 3)
    monkeypatch.setattr(adapt, "LOOKAHEAD", 1)
    kin = small_swimmer()
    # with the energy split: its sums go through the capture too
    cfg = two_level_preset(duration=0.0015, vorticity_thresholds=(50.0,), energy_budget=True)
    original = AdaptiveFlowRun(kin, cfg)
    for _ in range(2):
        original.advance_to_next_output()
    arrays, meta = original.capture()
    plans = len(original.adapt.history)
    assert original.adapt.regrids >= 1 and plans >= 3
    resumed = AdaptiveFlowRun(kin, cfg)
    assert not np.array_equal(resumed.hier.levels[1].blocks, original.hier.levels[1].blocks)
    resumed.restore(arrays, meta)
    assert np.array_equal(resumed.hier.levels[1].blocks, original.hier.levels[1].blocks)
    a, b = run_to_end(original), run_to_end(resumed)
    assert len(original.adapt.history) > plans
    assert resumed.adapt.regrids == original.adapt.regrids
    assert [h["step"] for h in resumed.adapt.history] == [
        h["step"] for h in original.adapt.history[plans:]]
    assert sorted(a) == sorted(b) and "flow/forcing_energy" in a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_checkpoint_keeps_the_hierarchy_planned_ahead(monkeypatch):
    """A capture while a hierarchy is planned ahead (its tables started on the worker)
    stores its blocks and the body's box there; the resumed run has the same plan ahead
    and finishes bit for bit as the uninterrupted one."""
    from tifish.amr import adapt
    from tifish.run import adaptive_loop
    from tifish.run.adaptive_loop import AdaptiveFlowRun

    monkeypatch.setattr(adaptive_loop, "MAX_INTERVAL", 3)
    monkeypatch.setattr(adapt, "LOOKAHEAD", 1)
    kin = small_swimmer()
    cfg = two_level_preset(duration=0.001, vorticity_thresholds=(50.0,))
    original = AdaptiveFlowRun(kin, cfg)
    original.advance_to_next_output()
    a, flow = original.adapt, original.solver
    # as a plan that expects a rebuild at the next one does (`Adaptive.prepare_ahead`)
    hier, pts, _ = a.plan(flow, original.time_step(), 2)
    a.resume_ahead(flow, hier, a.patch_lo(flow, pts, original.patch.grid.shape),
                   original.patch)
    arrays, meta = original.capture()
    assert "amr:ahead:1" in arrays and "amr:ahead_lo" in arrays
    resumed = AdaptiveFlowRun(kin, cfg)
    resumed.restore(arrays, meta)
    assert resumed.adapt.ahead.signature() == a.ahead.signature()
    assert np.array_equal(resumed.adapt.ahead_lo, a.ahead_lo)
    ra, rb = run_to_end(original), run_to_end(resumed)
    assert sorted(ra) == sorted(rb)
    for key in ra:
        np.testing.assert_array_equal(ra[key], rb[key], err_msg=key)


def test_simulate_reports_the_regrid_time(tmp_path):
    """An adaptive `simulate` returns and stores the wall seconds spent tagging, planning and
    rebuilding (part of the loop's) and the number of rebuilds."""
    from tifish.io.results import read_results
    from tifish.io.sequence import write_sequence
    from tifish.run.simulate import simulate

    write_sequence(tmp_path / "seq.h5", small_swimmer().seq)
    over = dict(levels=2, refine_ratio=2, cells_per_length=20.0, margin=1.0, duration=0.001,
                vorticity_thresholds=[50.0], precision="f64")
    out = simulate(tmp_path / "seq.h5", preset="ci", arch="cpu", quiet=True, overrides=over)
    assert 0.0 < out["regrid_s"] < out["wall_s"] and out["regrids"] >= 0
    attrs = read_results(out["output"]).attrs
    assert attrs["regrid_s"] == out["regrid_s"] and attrs["regrids"] == out["regrids"]
