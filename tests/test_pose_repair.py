"""Screening, angle repair, jumps, segments, bridging and smoothing (tifish.pose.repair)."""
import numpy as np

from tifish.pose.repair import bridge_and_smooth, jumps, repair_angles, savgol_window, screen, segments


def _straight(T=20, K=6, spacing=10.0):
    x = 50.0 + spacing * np.arange(K)
    return np.stack([np.broadcast_to(x, (T, K)), np.full((T, K), 80.0)], -1).copy()


def test_screen_drops_each_kind_and_nothing_else():
    pts = _straight()
    lik = np.ones(pts.shape[:2])
    lik[3, 1] = 0.2                 # unlikely
    pts[5, 2] = [-5.0, 10.0]        # outside the image
    pts[7, 3] += [0.0, 30.0]        # off the body: both its segments ~3x too long
    pts[9, 4] = np.nan              # missing
    good, counts = screen(pts, lik, 0.5)
    expected = np.ones_like(good)
    expected[3, 1] = expected[5, 2] = expected[7, 3] = expected[9, 4] = False
    np.testing.assert_array_equal(good, expected)
    assert counts == {"missing": 1, "low_likelihood": 1, "outside_image": 1, "off_body": 1}


def test_repair_angles_removes_a_spike_and_fills_it_back():
    line = np.linspace(0.0, 0.6, 8)[None, :].repeat(3, 0)
    bad = line.copy()
    bad[1, 4] += 0.9
    bad[2, 2:4] = np.nan           # a hole of two: filled
    bad[0, 5:] = np.nan            # trailing: stays
    out, counts = repair_angles(bad)
    np.testing.assert_allclose(out[1], line[1], atol=1e-12)
    np.testing.assert_allclose(out[2], line[2], atol=1e-12)
    assert np.isnan(out[0, 5:]).all() and counts == {"angle_spikes": 1, "angles_filled": 3}


def test_jumps_flags_only_the_jump():
    t = np.arange(30) * 1e-3
    snout = np.stack([0.01 * t, np.zeros_like(t)], -1)
    snout[12] += [0.002, 0.0]       # 0.5 ℓ for ℓ = 4 mm
    flags = jumps(snout, 4e-3)
    assert np.nonzero(flags)[0].tolist() == [12]


def test_segments_bridge_short_gaps_and_split_long_ones():
    usable = np.ones(30, bool)
    usable[[0, 5, 6, 14, 15, 16, 17]] = False
    assert segments(usable, 2) == [(1, 14), (18, 30)]
    assert segments(usable, 4) == [(1, 30)]
    assert segments(np.zeros(4, bool), 3) == []


def test_smoothing_keeps_a_cubic_and_the_gap_of_a_wave_is_predicted():
    t = np.arange(120.0)
    cubic = 1e-4 * (t - 40) ** 3 - 0.01 * t
    out = bridge_and_smooth(cubic[:, None], np.ones(120, bool), savgol_window(2000.0, 0.006))
    np.testing.assert_allclose(out[:, 0], cubic, atol=1e-9)  # Savitzky-Golay of order 3 is exact
    # A pure oscillation obeys a two-term linear recurrence, so a 12-frame gap is predicted
    # from both sides to rounding, where a cubic over the gap would miss by a lot.
    wave = np.stack([np.sin(2 * np.pi * t / 40.0), np.cos(2 * np.pi * t / 28.0)], 1)
    usable = np.ones(120, bool)
    usable[60:72] = False
    spoilt = wave.copy()
    spoilt[60:72] = 7.0
    out = bridge_and_smooth(spoilt, usable, 1)
    np.testing.assert_allclose(out, wave, atol=1e-6)


def test_per_column_mask_bridges_only_that_column():
    t = np.arange(60.0)
    wave = np.stack([np.sin(t / 5.0), np.sin(t / 7.0)], 1)
    mask = np.ones((60, 2), bool)
    mask[30:34, 1] = False
    spoilt = wave.copy()
    spoilt[30:34, 1] = 99.0
    out = bridge_and_smooth(spoilt, mask, 1)
    np.testing.assert_allclose(out, wave, atol=1e-6)


def test_savgol_window_is_odd_and_long_enough():
    assert savgol_window(648.0, 0.006) == 5
    assert savgol_window(2000.0, 0.006) == 13
    assert savgol_window(100.0, 0.006) == 5
