"""Validation case import-synthetic (tifish.validate.import_synthetic)."""
import numpy as np

from tifish.validate import available, run_case
from tifish.validate.import_synthetic import REFERENCE, keypoints, spoil


def test_spoiling_has_the_advertised_amounts():
    world = np.zeros((400, 14, 2))
    world[..., 0] = np.linspace(0, 4e-3, 14)
    px, lik, low, gross = spoil(world)
    assert abs(low.mean() - 0.05) < 0.01 and abs(gross.mean() - 0.01) < 0.004
    assert (lik < 0.1).all(axis=1).sum() == 10  # the one 10-frame gap
    clean = ~low & ~gross
    clean[195:205] = False
    d = np.linalg.norm(np.diff(px, axis=1), axis=-1)[clean[:, 1:] & clean[:, :-1]]
    assert abs(np.std(d) - np.sqrt(2.0)) < 0.1  # 1 px noise on each coordinate


def test_keypoints_lie_on_the_truth():
    from tifish.synth.steady import steady_swimmer

    truth = steady_swimmer(cycles=1.0, fps=1000.0, stations=41)
    k = keypoints(truth)
    np.testing.assert_allclose(k[:, 0], truth.head_position[:, :2], atol=1e-12)
    seg = np.linalg.norm(np.diff(k, axis=1), axis=-1)
    assert np.all(seg <= truth.length / 13 + 1e-12) and np.all(seg > 0.98 * truth.length / 13)


def test_quick_case_meets_the_issue_for_dlc_sleap_and_steady_angles():
    assert "import-synthetic" in available()
    out = run_case("import-synthetic", "quick")
    m = out["metrics"]
    for fmt in ("dlc", "sleap"):
        for case in ("steady", "fast_start"):
            for key in ("curvature_rms_rel", "heading_err_deg", "position_err_over_L"):
                assert m[f"{key}_{fmt}_{case}"] <= REFERENCE[key], (key, fmt, case)
    # The tail-angle table meets them on the steady swimmer (its fast start: 0.108, README).
    for key in ("curvature_rms_rel", "heading_err_deg", "position_err_over_L"):
        assert m[f"{key}_angles_steady"] <= REFERENCE[key], key
    assert out["passed"] == all(m[k] <= REFERENCE[k] for k in out["reference"])
