"""Swim bouts: stretches of tail activity in a recording, and their tail-beat frequency.

Tail activity is the speed of the tail-tip angle relative to the head, |d(θ(ℓ) − ψ)/dt|
(rad/s), averaged over a sliding window of ``window`` seconds. A bout is a run where the
activity exceeds ``threshold`` (default: the largest of 6 robust standard deviations above the rest level,
taken from the quietest fifth of the recording, a fifth of the swimming level, its 95th
percentile, and ``floor`` rad/s, so a still recording yields no bout), with runs closer
than ``merge`` seconds joined, runs shorter than ``min_duration`` dropped and ``pad`` seconds
of rest kept on either side. The tail-beat frequency is half the number of sign changes of
the tail angle (about its bout mean, with hysteresis) per second between the first and last.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Bout:
    """One bout: frames [start, stop) of the recording, its times (s) and tail-beat frequency
    (Hz, NaN with fewer than three zero crossings)."""

    start: int
    stop: int
    t_start: float
    duration: float
    frequency: float


def tail_activity(time: np.ndarray, tail_angle: np.ndarray, window: float = 0.02) -> np.ndarray:
    """Sliding mean (over ``window`` s) of |d tail_angle / dt| (rad/s); time (T,) s, angle (T,) rad."""
    speed = np.abs(np.gradient(tail_angle, time))
    dt = float(np.median(np.diff(time)))
    n = max(1, int(round(window / dt)))
    kernel = np.ones(n) / n
    return np.convolve(speed, kernel, mode="same")


def tail_beat_frequency(time: np.ndarray, tail_angle: np.ndarray, hysteresis: float = 0.2) -> float:
    """Tail-beat frequency (Hz): half the sign changes of the mean-removed tail angle per second,
    NaN with fewer than three.

    A sign change counts only once the angle has gone beyond ``hysteresis`` × its largest
    excursion on the other side (noise around zero during rest does not chatter); it is timed
    where the angle crosses that level, which for a periodic beat is one period apart.
    """
    a = np.asarray(tail_angle, dtype=float) - np.mean(tail_angle)
    h = hysteresis * float(np.max(np.abs(a), initial=0.0))
    state, times = 0, []
    for i in range(1, len(a)):
        for sign in (1, -1):
            if state != sign and sign * a[i] > h >= sign * a[i - 1]:
                state = sign
                # Interpolated time of crossing the level sign × h.
                times.append(time[i - 1] + (time[i] - time[i - 1]) * (sign * h - a[i - 1]) / (a[i] - a[i - 1]))
    if len(times) < 3:
        return float("nan")
    return float((len(times) - 1) / (2.0 * (times[-1] - times[0])))


def find_bouts(time: np.ndarray, tail_angle: np.ndarray, threshold: float | None = None,
               floor: float = 10.0, window: float = 0.02, merge: float = 0.03,
               min_duration: float = 0.03, pad: float = 0.01) -> list[Bout]:
    """Bouts in one continuous stretch (module docstring). time (T,) s, tail_angle (T,) rad."""
    time = np.asarray(time, dtype=float)
    act = tail_activity(time, tail_angle, window)
    if threshold is None:
        # The rest level from the quietest fifth of the recording (a clip cut around a bout is
        # mostly activity, so the median would be a swimming level).
        rest = act[act <= np.quantile(act, 0.2)]
        base = float(np.median(rest))
        spread = float(np.median(np.abs(rest - base))) * 1.4826
        # A fifth of the swimming level (95th percentile) keeps slow drifts of the tail out.
        threshold = max(floor, base + 6.0 * spread, 0.2 * float(np.quantile(act, 0.95)))
    on = act > threshold
    edges = np.diff(np.concatenate([[0], on.astype(int), [0]]))
    runs = list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]))
    dt = float(np.median(np.diff(time)))
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and (time[a] - time[merged[-1][1] - 1]) < merge:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    bouts = []
    p = int(round(pad / dt))
    for a, b in merged:
        if time[b - 1] - time[a] < min_duration:
            continue
        a, b = max(0, a - p), min(len(time), b + p)
        bouts.append(Bout(start=int(a), stop=int(b), t_start=float(time[a]),
                          duration=float(time[b - 1] - time[a]),
                          frequency=tail_beat_frequency(time[a:b], tail_angle[a:b])))
    return bouts


def beat_bandwidth(time: np.ndarray, tail_angle: np.ndarray, cutoff: float = 3.8,
                   floor: float = 10.0) -> float | None:
    """Temporal smoothing bandwidth h (s) for `repair.smooth_in_time`: the smoothing halves a
    wave ``cutoff`` times the frequency f of the fastest tail beat among the stretch's bouts
    (the whole stretch's beat when it swims throughout, its median tail activity above
    ``floor`` rad/s, so that no rest stands out as bouts): h = 1 / (2π cutoff f). None without
    a beat (a still stretch, whose zero crossings are noise).

    Why not cross-validation alone: it picks the smoothing that best predicts the values, and
    on tracked data (648 frames/s, a 28 Hz beat) that leaves a frame-to-frame jitter of a few
    per cent, which the beam's accelerations amplify by (π fps / 2π f)² ≈ 130 into stripes of
    M in time. A swimming larva's midline moves at the beat and its first harmonics; what
    changes faster is the tracker's noise, so the cut-off is put between the beat's third
    and fourth harmonics. ``cutoff`` 3.8 passes about as much white noise as the cubic
    smoothing spline of the first version did at its 99.7 %-of-the-beat rule, a cut-off of
    4.27 f (∫ gain² dω = 0.90 × 3.8 f against 0.83 × 4.27 f: 4 % less), and keeps more of the
    beat and its harmonics. On validation import-synthetic (the
    steady swimmer through DeepLabCut; the angle table's fast start) it gives m_rel_diff 0.084
    and curvature_rms_rel 0.103 (4.27: 0.063 and 0.109; 3.16: 0.136 and 0.098, the smoothing
    taking the harmonics that the beam's accelerations need).
    """
    bouts = find_bouts(time, tail_angle)
    rates = [b.frequency for b in bouts]
    if not bouts and np.median(tail_activity(time, tail_angle)) > floor:
        rates = [tail_beat_frequency(time, tail_angle)]
    rates = [f for f in rates if np.isfinite(f) and f > 0]
    if not rates:
        return None
    f = max(rates)
    return float(1.0 / (2.0 * np.pi * cutoff * f))
