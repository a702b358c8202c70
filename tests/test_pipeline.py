"""`track_videos` end to end on rendered video, smoothing, and its input errors."""
import numpy as np
import pytest

from tifish.errors import InputError
from tifish.io.sequence import read_sequence, write_sequence
from tifish.synth.steady import steady_swimmer
from tifish.track.cameras import three_camera_setup
from tifish.track.pipeline import smooth_states, track_videos
from tifish.track.render import render_videos
from tifish.validate.track_synthetic import compare, window


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    d = tmp_path_factory.mktemp("track")
    truth = window(steady_swimmer(cycles=3.0), 0.025, 8)
    write_sequence(d / "truth.h5", truth)
    from tifish.body.centreline import centreline_from_curvature, head_to_world
    pts = head_to_world(centreline_from_curvature(truth.s, truth.curvature).r,
                        truth.head_position, truth.head_rotation).reshape(-1, 3)
    three_camera_setup(d / "cams.json", centre=0.5 * (pts.min(0) + pts.max(0)), field_of_view=5.5e-3,
                       image_size=(320, 320), azimuth_deg=45.0)
    render_videos(d / "truth.h5", d / "cams.json", d / "videos")
    return d, truth


@pytest.fixture(scope="module")
def tracked(rendered):
    d, truth = rendered
    summary = track_videos(d / "videos", d / "cams.json", d / "out.h5", age_dpf=3.0)
    return d, truth, summary


def test_track_recovers_rendered_swimmer(tracked):
    d, truth, summary = tracked
    out = read_sequence(d / "out.h5")
    err = compare(truth, out)
    # An 8-frame clip: the first frame is found from scratch and its thin tail is the weakest
    # part of the fit, which an 8-frame average does not dilute (the 36-frame validation case
    # `track-synthetic` is where issue 7's 0.01 ℓ is checked).
    assert err["centreline_rms_over_L"] < 0.03
    assert err["heading_err_deg"] < 2.0
    assert np.allclose(out.time, truth.time, atol=1e-12) and out.fps == 2000.0
    assert "top.avi" in out.source and summary["frames"] == 8


def test_track_then_simulate_end_to_end(tracked):
    """Issue 7: the tracked seq.h5 (a clip starting at t = 25 ms) runs through `tifish simulate`
    at the ci preset; the results carry the tracked clip's times and its body kinematics."""
    import subprocess
    import sys

    from tifish.io.results import read_results

    d, truth, _ = tracked
    res_path = d / "out.results.h5"
    proc = subprocess.run([sys.executable, "-m", "tifish.cli", "simulate", str(d / "out.h5"),
                           "-o", str(res_path), "--preset", "ci", "--arch", "cpu", "--quiet"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    res = read_results(res_path)
    assert res["time"][0] == pytest.approx(truth.time[0], abs=1e-12)
    assert res["time"][-1] <= truth.time[-1] + 1e-12 and len(res["time"]) >= 2
    assert np.all(np.isfinite(res["beam/M"])) and np.abs(res["beam/M"]).max() > 0
    # The fluid force on a swimming larva is tiny but not zero, and finite.
    assert np.all(np.isfinite(res["fluid/total_force"]))


def test_bad_inputs(rendered, tmp_path):
    d, _ = rendered
    with pytest.raises(InputError, match="no such videos folder"):
        track_videos(tmp_path / "nothing", d / "cams.json", tmp_path / "o.h5")
    cams = three_camera_setup(image_size=(320, 320))
    cams[2].name = "fourth"
    from tifish.track.cameras import write_cameras
    write_cameras(tmp_path / "c.json", cams)
    with pytest.raises(InputError, match="fourth"):
        track_videos(d / "videos", tmp_path / "c.json", tmp_path / "o.h5")
    three_camera_setup(tmp_path / "small.json", image_size=(100, 100))
    with pytest.raises(InputError, match="calibration"):
        track_videos(d / "videos", tmp_path / "small.json", tmp_path / "o.h5")
    assert not (tmp_path / "o.h5").exists()


def test_smoothing_keeps_cubic_trajectories():
    t = np.linspace(0, 1, 21)
    pos = np.column_stack([t ** 3, 2 * t, 1 - t ** 2])
    ctl = np.column_stack([t ** 2, t ** 3 - t])
    yaw = 0.3 * t
    R = np.zeros((21, 3, 3))
    R[:, 0, 0] = R[:, 1, 1] = np.cos(yaw)
    R[:, 0, 1], R[:, 1, 0] = -np.sin(yaw), np.sin(yaw)
    R[:, 2, 2] = 1
    rng = np.random.default_rng(0)
    p2, R2, c2 = smooth_states(pos, R, ctl, 7)
    assert np.allclose(p2, pos, atol=1e-12) and np.allclose(c2, ctl, atol=1e-12)
    assert np.allclose(R2, R, atol=1e-4)  # quaternion components are nearly cubic in t
    noisy = pos + rng.normal(0, 1e-2, pos.shape)
    assert np.std(smooth_states(noisy, R, ctl, 7)[0] - pos) < 0.8 * np.std(noisy - pos)
