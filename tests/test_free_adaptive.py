"""Free swimming on an adaptive hierarchy (`tifish.run.free_adaptive`): the forecast the regrids
tag around, against an analytic motion; the run against the same free body on a hierarchy
fixed over the whole neighbourhood (a second method); a resume across regrids against the
uninterrupted run."""
import numpy as np
import pytest

from conftest import run_to_end, small_swimmer, two_level_preset

pytest.importorskip("taichi")


def test_the_forecast_is_exact_for_constant_accelerations():
    """A rigid body whose centre and yaw accelerate uniformly: the second-order forecast from
    its trajectory gives the analytic positions (the trajectory's states are exact here)."""
    from tifish.body.free import FreeBody, rigid_shape, rotation_quaternion

    rng = np.random.default_rng(3)
    pts = rng.normal(scale=1e-3, size=(40, 3))
    c0, U0, A = np.array([1e-3, 2e-3, 0.0]), np.array([0.02, -0.01, 0.0]), np.array([3.0, 1.0, 0.0])
    w0, alpha = 40.0, -2.0e4        # yaw rate rad/s, yaw acceleration rad/s²
    q0 = rotation_quaternion(np.array([0.0, 0.0, 0.3]))
    body = FreeBody(rigid_shape(pts), 1e-12, 0.0, c0, q0, 1000.0)

    def pose(t):
        c = c0 + U0 * t + 0.5 * A * t * t
        q = body._turn(q0, np.array([0.0, 0.0, w0 * t + 0.5 * alpha * t * t]))
        return c, q, U0 + A * t, np.array([0.0, 0.0, w0 + alpha * t])

    body.trajectory = [(t, *pose(t)) for t in np.arange(0.0, 2.01e-4, 1e-5)]
    t_now = body.trajectory[-1][0]
    xc = body.body_centroid(0.0)
    for t in (t_now, t_now + 5e-4, t_now + 2e-3):
        c, q, _, _ = pose(t)
        from tifish.body.centreline import quat_to_matrix

        want = c + (pts - xc) @ quat_to_matrix(q).T
        np.testing.assert_allclose(body.forecast(t), want, rtol=0, atol=1e-15)
    # without accelerations (a linear forecast) it would be off by ½ A τ² at 2 ms: 6 µm
    assert np.linalg.norm(0.5 * A * 2e-3 ** 2) > 5e-6


def test_the_free_adaptive_run_swims_as_on_a_fixed_hierarchy(monkeypatch):
    """Level 1 around the forecast body at each regrid (and where |ω| > 50 1/s) against level
    1 over the whole neighbourhood of the path, same level 0: the free body sees the same
    finest faces, so it swims the same path and carries the same loads. (Measured: the centre's
    velocity 4.5e-5 of its peak apart, the angular velocity 2e-6, M 9e-6; a plan every 3
    steps here, so the forecast is taken often.)"""
    from tifish.amr import adapt
    from tifish.run import adaptive_loop
    from tifish.run.free_adaptive import FreeAdaptiveFlowRun
    from tifish.run.free_loop import FreeFlowRun
    from tifish.run.refined_loop import RefinedFlowRun

    class FreeFixed(FreeFlowRun, RefinedFlowRun):
        """The free body on a hierarchy over the free box, fixed over the prescribed path."""

    monkeypatch.setattr(adaptive_loop, "MAX_INTERVAL", 3)
    monkeypatch.setattr(adapt, "LOOKAHEAD", 1)
    kin = small_swimmer(fps=4000.0)
    a = FreeAdaptiveFlowRun(kin, two_level_preset(duration=0.002, vorticity_thresholds=(50.0,)))
    f = FreeFixed(kin, two_level_preset(duration=0.002))
    assert np.array_equal(a.hier.levels[0].cells, f.hier.levels[0].cells)
    ra, rf = run_to_end(a), run_to_end(f)
    assert a.steps == f.steps and a.adapt.regrids >= 1
    for key in ("free/velocity", "free/angular_velocity"):
        peak = np.max(np.abs(rf[key]))
        assert peak > 0.0
        assert np.max(np.abs(ra[key] - rf[key])) <= 1e-3 * peak, key
    assert np.linalg.norm(ra["beam/M"] - rf["beam/M"]) <= 1e-3 * np.linalg.norm(rf["beam/M"])


def test_a_free_adaptive_resume_across_regrids_finishes_bit_for_bit(monkeypatch):
    from tifish.amr import adapt
    from tifish.run import adaptive_loop
    from tifish.run.free_adaptive import FreeAdaptiveFlowRun

    monkeypatch.setattr(adaptive_loop, "MAX_INTERVAL", 3)
    monkeypatch.setattr(adapt, "LOOKAHEAD", 1)
    kin = small_swimmer(fps=4000.0)
    cfg = two_level_preset(duration=0.0015, vorticity_thresholds=(50.0,))
    original = FreeAdaptiveFlowRun(kin, cfg)
    for _ in range(2):
        original.advance_to_next_output()
    arrays, meta = original.capture()
    plans = len(original.adapt.history)
    assert original.adapt.regrids >= 1 and plans >= 3
    resumed = FreeAdaptiveFlowRun(kin, cfg)
    resumed.restore(arrays, meta)
    assert np.array_equal(resumed.hier.levels[1].blocks, original.hier.levels[1].blocks)
    a, b = run_to_end(original), run_to_end(resumed)
    assert [h["step"] for h in resumed.adapt.history] == [
        h["step"] for h in original.adapt.history[plans:]]
    assert sorted(a) == sorted(b) and "free/centre" in a
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(original.swum_sequence().head_position,
                                  resumed.swum_sequence().head_position)


def test_simulate_free_on_an_adaptive_preset_writes_results_and_the_swum_sequence(tmp_path):
    """`simulate --free` with vorticity thresholds runs `FreeAdaptiveFlowRun` (it was refused
    before): results.h5 with the hierarchy's cells per level and the free trajectory, and the
    swum seq.h5 beside it at the input's frames with the input's deformation."""
    from tifish.io.results import read_results
    from tifish.io.sequence import read_sequence, write_sequence
    from tifish.run.simulate import simulate

    kin = small_swimmer(fps=4000.0)
    seq_path = tmp_path / "s.h5"
    write_sequence(seq_path, kin.seq)
    out = tmp_path / "s.results.h5"
    summary = simulate(seq_path, out, preset="ci", arch="cpu", quiet=True, free=True,
                       overrides={"cells_per_length": 20.0, "margin": 1.0, "levels": 2,
                                  "refine_ratio": 2, "vorticity_thresholds": [50.0],
                                  "duration": 0.0015, "precision": "f64"})
    res = read_results(out)
    assert res["grid/cells"].shape == (len(res["time"]), 2)
    assert res["free/time"][-1] == pytest.approx(kin.t_start + 0.0015)
    swum = read_sequence(summary["swum"])
    np.testing.assert_array_equal(swum.time, kin.time[kin.time <= kin.t_start + 0.0015 + 1e-12])
    np.testing.assert_allclose(swum.curvature, kin.curvature(swum.time), rtol=0,
                               atol=1e-9 * np.abs(kin.seq.curvature).max())
