"""The whole import, provenance, bouts and bad input (tifish.pose.convert, `tifish import`)."""
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from tifish.cli import main
from tifish.io.digest import file_sha256
from tifish.io.sequence import read_sequence
from tifish.pose.convert import import_file
from tifish.pose.formats import write_angles_csv, write_dlc_csv
from tifish.synth.steady import steady_swimmer
from tifish.validate.import_synthetic import PIXEL, keypoints, to_pixels

NAMES = [f"k{i}" for i in range(14)]
REAL = Path(__file__).resolve().parents[1] / "demos" / "real"


@pytest.fixture(scope="module")
def swimmer():
    return steady_swimmer(cycles=2.0, fps=1000.0, stations=41)


def _dlc(tmp_path, truth, rest=0):
    """A noise-free DLC CSV of ``truth`` with ``rest`` still frames before and after."""
    px = to_pixels(keypoints(truth))
    if rest:
        px = np.concatenate([np.repeat(px[:1], rest, 0), px, np.repeat(px[-1:], rest, 0)])
    path = tmp_path / "fish.csv"
    write_dlc_csv(path, px, np.ones(px.shape[:2]), NAMES)
    return path


def test_noise_free_import_matches_the_truth_and_records_provenance(tmp_path, swimmer):
    path = _dlc(tmp_path, swimmer)
    out = tmp_path / "seq.h5"
    summary = import_file("dlc", path, out, fps=1000.0, spine=",".join(NAMES), scale=PIXEL, age_dpf=3.0)
    seq = read_sequence(out)
    assert abs(seq.length - swimmer.length) < 2e-3 * swimmer.length  # chords of a bent body
    sig = np.linspace(0, 1, 41)
    ka = np.array([np.interp(sig, swimmer.s / swimmer.length, k) for k in swimmer.curvature])
    kb = np.array([np.interp(sig, seq.s / seq.length, k) for k in seq.curvature])
    # Noise-free: what is left is the smoothing's bias (7-frame window on a 20-frame beat).
    assert np.sqrt(np.mean((ka - kb) ** 2) / np.mean(ka ** 2)) < 0.08
    assert np.allclose(seq.head_position[:, 2], 0.0) and seq.fps == 1000.0 and seq.age_dpf == 3.0
    with h5py.File(out) as f:
        prov = json.loads(f.attrs["provenance"])
        assert "planar" in f.attrs["planar"]
    assert prov["sha256"] == file_sha256(path) and prov["frames_kept"] == [0, len(swimmer.time)]
    assert prov["options"]["scale"] == PIXEL and prov["keypoints"] == NAMES
    assert summary["counts"]["frames_bridged"] == 0


def test_length_sets_the_scale(tmp_path, swimmer):
    path = _dlc(tmp_path, swimmer)
    import_file("dlc", path, tmp_path / "a.h5", fps=1000.0, spine=NAMES, length=5e-3)
    seq = read_sequence(tmp_path / "a.h5")
    assert seq.length == pytest.approx(5e-3)
    assert seq.morphology.s[-1] == pytest.approx(5e-3)  # the default larva scaled to ℓ


def test_bouts_split_a_recording_with_rest(tmp_path, swimmer):
    path = _dlc(tmp_path, swimmer, rest=150)
    summary = import_file("dlc", path, tmp_path / "bouts", fps=1000.0, spine=NAMES, scale=PIXEL, bouts=True)
    assert len(summary["bouts"]) == 1
    bout = summary["bouts"][0]
    # The swimmer beats at 50 Hz for 40 ms (its first beat a ramp) from frame 150.
    assert abs(bout["start_frame"] - 150) <= 25 and abs(bout["tail_beat_hz"] - 50.0) < 5.0
    rows = (tmp_path / "bouts" / "bouts.csv").read_text().splitlines()
    assert rows[0].startswith("file,start_frame") and rows[1].startswith("bout_000.h5")
    read_sequence(tmp_path / "bouts" / "bout_000.h5")


def _run(args):
    result = CliRunner().invoke(main, args)
    return result.exit_code, result.output.strip()


@pytest.mark.parametrize("kind", ["missing_keypoints", "wrong_spine", "no_fps", "other_format",
                                  "too_short", "no_scale"])
def test_bad_input_is_one_line_and_exit_2(tmp_path, swimmer, kind):
    path = _dlc(tmp_path, swimmer)
    spine = ",".join(NAMES)
    args = ["import", "dlc", str(path), "--fps", "1000", "--spine", spine, "--scale", str(PIXEL),
            "-o", str(tmp_path / "o.h5")]
    if kind == "missing_keypoints":
        px = to_pixels(keypoints(swimmer))
        lik = np.ones(px.shape[:2])
        lik[:, 5] = 0.0  # never tracked
        write_dlc_csv(path, px, lik, NAMES)
        want = "'k4' and 'k5' are never both tracked"
    elif kind == "wrong_spine":
        args[args.index(spine)] = spine.replace("k3", "K3")
        want = "no keypoint 'K3'"
    elif kind == "no_fps":
        del args[3:5]
        want = "--fps: the frame rate is required"
    elif kind == "other_format":
        write_angles_csv(tmp_path / "t.csv", np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)))
        args[2] = str(tmp_path / "t.csv")
        want = "not a DeepLabCut CSV"
    elif kind == "too_short":
        args += ["--frames", "10:15"]
        want = "no stretch of at least"
    else:
        del args[7:9]
        want = "--scale: give --scale"
    code, out = _run(args)
    assert code == 2 and want in out and len(out.splitlines()) == 1 and "Traceback" not in out
    assert not (tmp_path / "o.h5").exists()


def test_sleap_file_given_as_dlc_and_dlc_as_sleap(tmp_path, swimmer):
    path = _dlc(tmp_path, swimmer)
    code, out = _run(["import", "sleap", str(path), "--fps", "1000", "--spine", ",".join(NAMES), "-o",
                      str(tmp_path / "o.h5")])
    assert code == 2 and "not an HDF5 file" in out


@pytest.mark.skipif(not (REAL / "bout_a.csv").exists(), reason="demos/real not present")
def test_real_bout_imports(tmp_path):
    spine = "Head,BF,SB,T1,T2,T3,T4,T5,T6,T7,T8,T9,T10,ET"
    summary = import_file("dlc", REAL / "bout_a.csv", tmp_path / "bouts", fps=648.0, spine=spine,
                          scale=1.825 * 0.02 / 1450, bouts=True)
    assert 3.5e-3 < summary["length"] < 4.8e-3
    assert summary["bouts"] and all(10 < b["tail_beat_hz"] < 60 for b in summary["bouts"])
