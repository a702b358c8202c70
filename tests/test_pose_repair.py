"""Screening, angle repair, jumps, segments, smoothing and bridging in time (tifish.pose.repair)."""
import numpy as np

from tifish.pose.repair import jumps, repair_angles, screen, segments, smooth_in_time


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


def test_noise_free_frames_are_kept_and_the_gap_of_a_wave_is_predicted():
    t = np.arange(120.0) / 2000.0
    # Two damped or pure oscillations: each obeys a two-term linear recurrence, so a 12-frame
    # gap is predicted from both sides, where a cubic over the gap would flatten the beat.
    wave = np.stack([np.sin(2 * np.pi * t * 50.0), np.exp(-8.0 * t) * np.cos(2 * np.pi * t * 71.4)], 1)
    usable = np.ones(120, bool)
    usable[60:72] = False
    spoilt = wave.copy()
    spoilt[60:72] = 7.0
    out = smooth_in_time(t, spoilt, usable.astype(float))
    # Noise-free data: cross-validation leaves the frames as they are (an interpolating spline).
    np.testing.assert_allclose(out[usable], wave[usable], atol=1e-3)
    np.testing.assert_allclose(out[~usable], wave[~usable], atol=5e-3)


def test_cross_validation_smooths_as_well_as_the_best_bandwidth():
    rng = np.random.default_rng(3)
    t = np.arange(400) / 648.0
    truth = np.sin(2 * np.pi * 28.0 * t)  # 23 frames per beat, as the real recording
    noise = 0.1
    data = truth + rng.normal(0.0, noise, t.shape)
    out = smooth_in_time(t, data[:, None], np.ones(len(t)))[:, 0]
    err = np.sqrt(np.mean((out - truth) ** 2))
    # Against the best fixed λ of the same cubic spline, found knowing the truth (which the
    # import does not).
    from scipy.interpolate import make_smoothing_spline

    frames = np.arange(400.0)
    best = min(np.sqrt(np.mean((make_smoothing_spline(frames, data, lam=h ** 4)(frames) - truth) ** 2))
               for h in np.linspace(0.5, 6.0, 23))
    assert err < 0.5 * noise and err < 1.1 * best
    # and the order-4 smoother at its best bandwidth does at least as well as either
    ours = min(np.sqrt(np.mean((smooth_in_time(t, data[:, None], np.ones(len(t)), bandwidth=h)[:, 0]
                                - truth) ** 2)) for h in np.linspace(0.5, 6.0, 23) / 648.0)
    assert ours <= best


def test_given_bandwidth_damps_a_wave_as_the_whittaker_filter_does():
    # On uniform frames the order-4 Whittaker smoother is the filter 1 / (1 + λ (2 sin(ω/2))⁸),
    # ω in rad per frame: a wave of 20 frames under h = 3 frames keeps that with λ =
    # whittaker_lambda(3), and half of a wave of angular frequency 1/h (the bandwidth's meaning).
    from tifish.pose.repair import whittaker_lambda

    t = np.arange(400) / 1000.0
    for omega in (2 * np.pi / 20.0, 1.0 / 3.0):
        wave = np.sin(omega * np.arange(400))
        out = smooth_in_time(t, wave[:, None], np.ones(len(t)), bandwidth=3e-3)[:, 0]
        gain = np.max(np.abs(out[100:300])) / np.max(np.abs(wave[100:300]))
        assert abs(gain - 1.0 / (1.0 + whittaker_lambda(3.0) * (2 * np.sin(omega / 2)) ** 8)) < 0.01
    assert abs(1.0 / (1.0 + whittaker_lambda(3.0) * (2 * np.sin(1 / 6.0)) ** 8) - 0.5) < 1e-12


def test_whittaker_is_the_penalised_least_squares_solution():
    # The banded solve against the dense normal equations (W + λ DᵀD) z = W y, with lost frames.
    from tifish.pose.repair import whittaker

    rng = np.random.default_rng(3)
    y, w = rng.standard_normal(40), rng.random(40)
    w[10:16] = 0.0
    for order in (2, 3, 4):
        D = np.diff(np.eye(40), order, axis=0)
        dense = np.linalg.solve(np.diag(w) + 2.5 * D.T @ D, w * y)
        np.testing.assert_allclose(whittaker(y, w, 2.5, order), dense, atol=1e-10)


def test_accelerations_at_a_segment_end_follow_the_data():
    # A beat cut mid-stroke: the cubic spline's natural end condition pulls the second
    # derivative to zero in the last frames; the order-4 smoother keeps it (exact: −ω² sin).
    from scipy.interpolate import make_interp_spline, make_smoothing_spline

    fps, f, h = 2000.0, 50.0, 0.7e-3
    frames = np.arange(121.0)
    wave = np.sin(2 * np.pi * f * frames / fps + 0.3) + 0.3 * np.sin(4 * np.pi * f * frames / fps + 1.0)
    w = 2 * np.pi * f / fps
    exact = -w ** 2 * np.sin(w * frames + 0.3) - 0.3 * (2 * w) ** 2 * np.sin(2 * w * frames + 1.0)

    def end_error(z):
        acc = make_interp_spline(frames, z, k=5).derivative(2)(frames)
        return np.max(np.abs(acc - exact)[-4:]) / np.max(np.abs(exact))

    ours = smooth_in_time(frames / fps, wave[:, None], np.ones(121), bandwidth=h)[:, 0]
    cubic = make_smoothing_spline(frames, wave, lam=(h * fps) ** 4)(frames)
    assert end_error(ours) < 0.1 < 0.5 < end_error(cubic)


def test_per_column_mask_bridges_only_that_column():
    t = np.arange(60.0) / 1000.0
    wave = np.stack([np.sin(t * 200.0), np.sin(t * 140.0)], 1)
    mask = np.ones((60, 2))
    mask[30:34, 1] = 0.0
    spoilt = wave.copy()
    spoilt[30:34, 1] = 99.0
    out = smooth_in_time(t, spoilt, mask)
    np.testing.assert_allclose(out, wave, atol=1e-4)


def test_smooth_chords_averages_the_angles_in_time_and_fills_a_lost_one():
    from tifish.pose.repair import smooth_chords

    rng = np.random.default_rng(4)
    T, K = 200, 8
    t = np.arange(T) / 500.0
    # A chain of K points, unit chords, a travelling wave of relative angles at 10 Hz (50 frames).
    rel = 0.4 * np.sin(2 * np.pi * (10.0 * t[:, None] - np.arange(K - 1)[None, :] / 7.0))
    rel[:, 0] = 0.0
    heading = 0.3 + 0.1 * t[:, None]
    def chain(r):
        steps = np.stack([np.cos(heading + r), np.sin(heading + r)], -1)
        return np.concatenate([np.zeros((T, 1, 2)), np.cumsum(steps, axis=1)], axis=1)
    noisy = rel + rng.normal(0.0, 0.05, rel.shape) * (np.arange(K - 1) > 0)
    chords = np.ones((T, K), bool)
    chords[:, -1] = False
    chords[100, 3] = False  # one lost angle
    pts, made = smooth_chords(t, chain(noisy), chords, bandwidth=4e-3)
    d = np.diff(pts, axis=1)
    out = np.arctan2(d[..., 1], d[..., 0]) - heading
    err = np.sqrt(np.mean((out[20:-20, 1:] - rel[20:-20, 1:]) ** 2))
    # The spline filter keeps the wave (1 / (1 + (2π 10 Hz · 4 ms)⁴) = 0.996 of it) and, h being
    # 2 frames, leaves ∫ dω / (1 + (hω)⁴)² / 2π = 3π / (4√2) / (2π · 2) = 0.13 of the noise's
    # variance: 0.018 rad of the 0.05 rad.
    assert err < 0.5 * 0.05
    assert abs(out[100, 3] - rel[100, 3]) < 0.06 and made[100, :K - 1].all()
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-9)  # chords keep their lengths
