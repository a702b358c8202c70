"""Readers of DeepLabCut, SLEAP and tail-angle files (tifish.pose.formats)."""
import csv

import numpy as np
import pytest

from tifish.errors import InputError
from tifish.pose.formats import (read_angles, read_dlc, read_sleap, write_angles_csv, write_dlc_csv,
                                 write_sleap)


def _points(T=6, K=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(10, 500, (T, K, 2)), rng.uniform(0, 1, (T, K))


def test_dlc_csv_picks_the_spine_in_the_order_asked(tmp_path):
    pts, lik = _points()
    names = ["Head", "eye", "Mid", "Tail"]
    write_dlc_csv(tmp_path / "a.csv", pts, lik, names)
    tr = read_dlc(tmp_path / "a.csv", ["Head", "Mid", "Tail"])
    assert tr.names == ["Head", "Mid", "Tail"]
    np.testing.assert_allclose(tr.points, pts[:, [0, 2, 3]], rtol=1e-5)
    np.testing.assert_allclose(tr.likelihood, lik[:, [0, 2, 3]], rtol=1e-5)
    assert tr.y_down and tr.scale is None and tr.kind == "dlc"


def test_dlc_csv_written_by_hand_like_deeplabcut(tmp_path):
    # The layout of DeepLabCut's own CSV (scorer row repeated, index column), empty cells.
    rows = [["scorer"] + ["DLC_x"] * 9, ["bodyparts", "A", "A", "A", "B", "B", "B", "C", "C", "C"],
            ["coords"] + ["x", "y", "likelihood"] * 3, ["0", "1", "2", "0.9", "3", "4", "0.8", "5", "6", "0.7"],
            ["1", "", "", "", "3.5", "4.5", "0.6", "5.5", "6.5", "0.5"]]
    with open(tmp_path / "h.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    tr = read_dlc(tmp_path / "h.csv", ["A", "B", "C"])
    np.testing.assert_allclose(tr.points[0], [[1, 2], [3, 4], [5, 6]])
    assert tr.likelihood[1, 0] == 0.0 and np.isnan(tr.points[1, 0]).all()
    np.testing.assert_allclose(tr.likelihood[1, 1:], [0.6, 0.5])


def test_dlc_h5_matches_the_csv(tmp_path):
    pd = pytest.importorskip("pandas")
    pytest.importorskip("tables")
    pts, lik = _points()
    names = ["a", "b", "c", "d"]
    write_dlc_csv(tmp_path / "a.csv", pts, lik, names)
    cols = pd.MultiIndex.from_product([["scorer"], names, ["x", "y", "likelihood"]],
                                      names=["scorer", "bodyparts", "coords"])
    data = np.concatenate([pts, lik[..., None]], -1).reshape(len(pts), -1)
    pd.DataFrame(data, columns=cols).to_hdf(tmp_path / "a.h5", key="df_with_missing", format="table")
    a = read_dlc(tmp_path / "a.csv", names)
    b = read_dlc(tmp_path / "a.h5", names)
    np.testing.assert_allclose(a.points, b.points, rtol=1e-5)
    np.testing.assert_allclose(a.likelihood, b.likelihood, rtol=1e-5)


def test_sleap_layout_and_occupancy(tmp_path):
    import h5py

    pts, lik = _points(T=5, K=3)
    write_sleap(tmp_path / "s.h5", pts, lik, ["n0", "n1", "n2"])
    with h5py.File(tmp_path / "s.h5", "a") as f:
        assert f["tracks"].shape == (1, 2, 3, 5)  # SLEAP's MATLAB order
        assert f["tracks"][0, 1, 2, 4] == pts[4, 2, 1]
        occ = f["track_occupancy"][()]
        occ[3, 0] = 0
        del f["track_occupancy"]
        f["track_occupancy"] = occ
    tr = read_sleap(tmp_path / "s.h5", ["n2", "n0", "n1"])
    np.testing.assert_allclose(tr.points, pts[:, [2, 0, 1]])
    assert np.all(tr.likelihood[3] == 0) and np.allclose(tr.likelihood[2], lik[2, [2, 0, 1]])


def test_angles_table_builds_the_chain(tmp_path):
    # Head at (1, 2) mm pointing along −x: the body axis is +x; H = 0.5 mm, S = 0.25 mm,
    # segment angles 0 and π/2 (cumulative from the axis): points (1.5, 2), (1.75, 2), (1.75, 2.25).
    write_angles_csv(tmp_path / "t.csv", np.array([[1.0, 2.0]]).repeat(2, 0), np.array([np.pi, np.pi]),
                     np.array([[0.0, np.pi / 2], [0.0, np.nan]]))
    tr = read_angles(tmp_path / "t.csv", 0.5e-3, 0.25e-3)
    np.testing.assert_allclose(tr.points[0], [[1, 2], [1.5, 2], [1.75, 2], [1.75, 2.25]], atol=1e-12)
    assert tr.scale == 1e-3 and not tr.y_down
    # A lost angle leaves the others valid: its chord is placed (by the nearest measured angle)
    # but marked unmeasured, so no fit uses it.
    np.testing.assert_allclose(tr.points[1], [[1, 2], [1.5, 2], [1.75, 2], [2.0, 2]], atol=1e-12)
    assert tr.chords[0, :3].all() and tr.chords[1, :2].all() and not tr.chords[1, 2] and not tr.chords[:, 3].any()


@pytest.mark.parametrize("case, message", [
    ("missing", "no such file"), ("angles_as_dlc", "not a DeepLabCut CSV"), ("name", "no keypoint 'Tail'"),
    ("multi", "multi-animal"), ("short_spine", "at least 3"),
])
def test_dlc_bad_input(tmp_path, case, message):
    path = tmp_path / "x.csv"
    names = ["Head", "Mid", "Tip"]
    if case == "angles_as_dlc":
        write_angles_csv(path, np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)))
    elif case == "multi":
        with open(path, "w") as fh:
            fh.write("scorer,s,s,s\nindividuals,i,i,i\nbodyparts,Head,Head,Head\ncoords,x,y,likelihood\n0,1,2,1\n")
    elif case != "missing":
        pts, lik = _points(K=3)
        write_dlc_csv(path, pts, lik, names)
    spine = {"name": ["Head", "Mid", "Tail"], "short_spine": ["Head", "Tip"]}.get(case, names)
    with pytest.raises(InputError, match=message) as err:
        read_dlc(path, spine)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_sleap_bad_input(tmp_path):
    import h5py

    with h5py.File(tmp_path / "n.h5", "w") as f:
        f["tracks"] = np.zeros((1, 2, 3, 4))
    with pytest.raises(InputError, match="/node_names: missing"):
        read_sleap(tmp_path / "n.h5", ["a", "b", "c"])
    pts, lik = _points(K=3)
    write_dlc_csv(tmp_path / "d.csv", pts, lik, ["a", "b", "c"])
    with pytest.raises(InputError, match="not an HDF5 file"):
        read_sleap(tmp_path / "d.csv", ["a", "b", "c"])
    write_sleap(tmp_path / "s.h5", pts, lik, ["a", "b", "c"])
    with pytest.raises(InputError, match="track 2 not in the file"):
        read_sleap(tmp_path / "s.h5", ["a", "b", "c"], track=2)


def test_angles_bad_input(tmp_path):
    (tmp_path / "a.csv").write_text("head_x,head_y,tail_angle_0\n0,0,0\n")
    with pytest.raises(InputError, match="head_angle: column missing"):
        read_angles(tmp_path / "a.csv", 1e-3, 1e-4)
    write_angles_csv(tmp_path / "b.csv", np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(InputError, match="--head-length"):
        read_angles(tmp_path / "b.csv", None, 1e-4)
