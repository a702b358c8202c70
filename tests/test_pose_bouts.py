"""Swim bouts from tail activity (tifish.pose.bouts)."""
import numpy as np

from tifish.pose.bouts import beat_bandwidth, find_bouts, tail_beat_frequency

FPS = 648.0


def _recording():
    """2 s at 648 frames/s: rest, 30 Hz for 150 ms from 0.4 s, rest, 40 Hz for 100 ms from 1.2 s."""
    t = np.arange(int(2.0 * FPS)) / FPS
    a = np.zeros_like(t)
    for t0, dur, f in ((0.4, 0.15, 30.0), (1.2, 0.10, 40.0)):
        on = (t >= t0) & (t < t0 + dur)
        a[on] = 0.5 * np.sin(2 * np.pi * f * (t[on] - t0))
    return t, a + np.random.default_rng(0).normal(0, 0.005, t.shape)


def test_two_bouts_found_with_their_frequencies():
    t, a = _recording()
    bouts = find_bouts(t, a)
    assert len(bouts) == 2
    for bout, (t0, dur, f) in zip(bouts, ((0.4, 0.15, 30.0), (1.2, 0.10, 40.0))):
        # Padding (10 ms) and the activity window (20 ms) blur the edges by at most ~20 ms.
        assert abs(bout.t_start - t0) < 0.025 and abs(bout.duration - dur) < 0.05
        assert abs(bout.frequency - f) < 0.05 * f


def test_still_recording_has_no_bout():
    t = np.arange(600) / FPS
    assert find_bouts(t, np.random.default_rng(1).normal(0, 0.005, t.shape)) == []


def test_frequency_of_a_sine_and_too_few_crossings():
    t = np.arange(0, 0.2, 1 / FPS)
    assert abs(tail_beat_frequency(t, np.sin(2 * np.pi * 25.0 * t + 0.3)) - 25.0) < 0.2
    assert np.isnan(tail_beat_frequency(t[:40], np.sin(2 * np.pi * 5.0 * t[:40])))


def test_beat_bandwidth_keeps_the_fastest_beat():
    from tifish.pose.repair import smooth_in_time

    t, a = _recording()
    h = beat_bandwidth(t, a)
    # Set by the 40 Hz bout, the faster one: the smoother's gain 1 / (1 + λ (2 sin(ω/2))⁸) (ω
    # rad per frame) keeps all but 1e-4 of a 40 Hz wave, halves one at 3.8 × 40 Hz and keeps
    # 92 % of the third harmonic at this frame rate.
    from tifish.pose.repair import whittaker_lambda

    lam = whittaker_lambda(h * FPS)
    assert abs(1.0 / (2 * np.pi * h) - 3.8 * 40.0) < 2.0
    for f in (40.0, 3.8 * 40.0, 120.0):
        wave = np.sin(2 * np.pi * f * t)
        out = smooth_in_time(t, wave[:, None], np.ones(len(t)), bandwidth=h)[:, 0]
        gain = 1.0 / (1.0 + lam * (2 * np.sin(np.pi * f / FPS)) ** 8)
        assert abs(np.max(np.abs(out[200:-200])) / np.max(np.abs(wave[200:-200])) - gain) < 0.005, f
    assert abs(1.0 / (1.0 + lam * (2 * np.sin(0.5 / (h * FPS))) ** 8) - 0.5) < 1e-12
    still = np.random.default_rng(1).normal(0, 0.005, 600)
    assert beat_bandwidth(np.arange(600) / FPS, still) is None
    # Swimming throughout (no rest to stand out from): the whole stretch's beat.
    t = np.arange(300) / FPS
    h = beat_bandwidth(t, 0.5 * np.sin(2 * np.pi * 25.0 * t))
    assert abs(1.0 / (2 * np.pi * 3.8 * h) - 25.0) < 0.2  # the beat found
