"""Tests of tifish.run.free_loop: the free body's pose as kinematics and as a swum sequence."""
from pathlib import Path

import numpy as np
import pytest

import tifish


def _run():
    tifish.init(arch="cpu", quiet=True)
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.free_loop import FreeFlowRun
    from tifish.synth.steady import steady_swimmer

    kin = BodyKinematics(steady_swimmer(cycles=1.0))
    cfg = load_preset("ci", cells_per_length=12.0, margin=0.3)
    return kin, FreeFlowRun(kin, cfg)


def test_free_body_starts_in_the_sequences_first_pose_and_replays_a_followed_path():
    """Placing the free body on the prescribed path (head frame of the sequence at every
    step) must give back the prescribed sequence: kinematics and swum sequence agree with
    the input to rounding (an independent path: the sequence's own splines)."""
    kin, run = _run()
    body = run.body
    hf, hf0 = run.stress.kin.head_frame(kin.t_start), kin.head_frame(kin.t_start)
    assert np.allclose(hf.position, hf0.position, atol=1e-15)
    assert np.allclose(hf.rotation, hf0.rotation, atol=1e-15)
    assert np.allclose(body._pos_now, run.cloud.positions(kin.t_start), atol=1e-15)
    for t in np.linspace(kin.t_start, kin.t_end, 161)[1:]:
        h = kin.head_frame(t)
        body.position = h.position + h.rotation @ body.body_centroid(t)
        body.orientation = h.quaternion
        body.trajectory.append(body._snapshot(t))
    swum = run.swum_sequence()
    seq = kin.seq
    assert np.array_equal(swum.time, seq.time)
    assert np.allclose(swum.head_position, seq.head_position, atol=1e-9 * kin.length)
    assert np.allclose(swum.head_rotation, seq.head_rotation, atol=1e-9)
    assert np.allclose(swum.curvature, seq.curvature, rtol=0, atol=1e-9 * np.abs(seq.curvature).max())


def test_the_deformation_carries_no_momentum_about_the_centroid():
    kin, run = _run()
    body = run.body
    r, u_def = body.cloud(0.5 * (kin.t_start + kin.t_end), body.orientation)
    assert np.allclose((r * body.volume_np[:, None]).sum(0), 0.0, atol=1e-18)
    speed = np.abs(u_def).max()
    assert speed > 0.0
    assert np.abs((u_def * body.volume_np[:, None]).sum(0)).max() < 1e-12 * speed * body.volume


@pytest.mark.slow  # two runs in one process compile every kernel twice (as tests/test_loop.py)
def test_a_free_run_resumed_from_a_capture_finishes_bit_for_bit_as_the_uninterrupted_one():
    """Second method: the uninterrupted run; a capture without the body's trajectory is
    refused before anything changes."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.free_loop import FreeFlowRun
    from tifish.run.snapshot import SnapshotMismatch
    from tifish.synth.steady import steady_swimmer

    tifish.init(arch="cpu", precision="f64", quiet=True)

    def build():
        cfg = load_preset("ci", None, cells_per_length=10.0, margin=0.3, duration=0.0015)
        return FreeFlowRun(BodyKinematics(steady_swimmer(cycles=0.5, stations=41)), cfg)

    original = build()
    for _ in range(2):
        original.advance_to_next_output()
    arrays, meta = original.capture()
    resumed = build()
    partial = {k: v for k, v in arrays.items() if k != "free/trajectory/time"}
    with pytest.raises(SnapshotMismatch, match="lacks free/trajectory/time"):
        resumed.restore(partial, meta)
    assert resumed.steps == 0 and len(resumed.body.trajectory) == 1   # refused untouched
    resumed.restore(arrays, meta)
    for run in (original, resumed):
        while not run.finished:
            run.advance_to_next_output()
    assert resumed.steps == original.steps > 0
    # every entry of the final state: solver fields, frames, the body and its trajectory
    # (too short a run for results(), whose swum sequence needs six frames)
    a, b = original.capture()[0], resumed.capture()[0]
    assert sorted(a) == sorted(b) and len(a["free/trajectory/time"]) == original.steps + 1
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.mark.slow  # one free run of the demo's 60 ms at ci (about a minute here)
def test_bundled_free_demo_is_what_its_command_makes(tmp_path):
    """demos/steady_3dpf_free.h5 (`make demo`'s sequence) is `tifish synth steady --free --age 3
    --cycles 3 --arch cpu` as README and demos/run_demo.py say: remade here, the same motion."""
    import subprocess
    import sys

    from tifish.io.sequence import read_sequence

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "free.h5"
    subprocess.run([sys.executable, "-m", "tifish.cli", "synth", "steady", "--free", "--age", "3",
                    "--cycles", "3", "--arch", "cpu", "-o", str(out)], check=True,
                   capture_output=True)
    a, b = read_sequence(root / "demos" / "steady_3dpf_free.h5"), read_sequence(out)
    np.testing.assert_array_equal(a.time, b.time)
    # 1e-6 ℓ: rounding may differ on another CPU and grows over the coupled run
    np.testing.assert_allclose(a.head_position, b.head_position, rtol=0, atol=1e-6 * a.length)
    np.testing.assert_allclose(a.head_rotation, b.head_rotation, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(a.curvature, b.curvature)
