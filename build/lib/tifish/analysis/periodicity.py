"""Periodic stretches of a sequence and phase averages over them (SPEC.md §7).

Periodicity of a window of frames ``[i0, i1)`` (the paper's formula was lost; this is the
documented definition, after Van Leeuwen et al. 2015): the absolute-difference function

    D(τ) = mean over frames t in [i0, i1 − τ) and all stations of |κ(t + τ, s) − κ(t, s)|

for lags τ = 1 .. n/2 frames (so at least two periods fit the window). A periodic signal makes
D rise to a maximum near half a period and dip back near one period. Periodicity is the dip's
depth in per cent, ``100 (D(τ_max) − D(τ_min)) / D(τ_max)``, where τ_max is D's first local
maximum and τ_min the lag of least D after it; 0 when D has no interior maximum. It is 100 for
an exactly periodic window and a few per cent for noise. The periodic stretch is the longest
window (starts and ends on a grid of ``step`` frames) whose periodicity exceeds ``threshold``
(paper: 35); ties go to the larger periodicity. Aperiodic frames inside a window lower the
measure roughly in proportion to their share, so at 35 a stretch can still hold about a third of
aperiodic frames; a higher threshold gives a tighter stretch (tests/test_periodicity.py).

Phase averaging: half-beats run between consecutive extrema of the body angle (tail tangent
relative to the head, ``∫₀^ℓ κ ds``), found as alternating peaks and troughs with prominence ≥
``prominence`` × the angle's range in the stretch and refined by a parabola through three
samples. Each half-beat is resampled onto phase φ ∈ [0, 1]; quantities odd under the left-right
mirror (curvature, M) are multiplied by the half-beat's direction (+1 trough→peak, −1
peak→trough) so that both strokes align; even ones (powers) are not. The average over a full
tail beat is the averaged half-beat followed by its mirror image.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.analysis.patterns import resample


@dataclass
class Stretch:
    """A periodic window: frames [i0, i1), its periodicity (%) and period (s)."""

    i0: int
    i1: int
    periodicity: float
    period: float


def difference_function(kappa: np.ndarray, i0: int, i1: int) -> np.ndarray:
    """D(τ) for τ = 1 .. (i1 − i0)//2 over the window [i0, i1) of ``kappa`` (T, S)."""
    k = np.asarray(kappa, float)[i0:i1]
    n = k.shape[0]
    return np.array([np.mean(np.abs(k[tau:] - k[:-tau])) for tau in range(1, n // 2 + 1)])


def periodicity_of(D: np.ndarray) -> tuple[float, int]:
    """(periodicity %, lag τ_min in frames) of a difference function D (index 0 is τ = 1)."""
    D = np.asarray(D, float)
    if D.size < 3:
        return 0.0, 0
    interior = np.flatnonzero((D[1:-1] > D[:-2]) & (D[1:-1] >= D[2:])) + 1
    if interior.size == 0:
        return 0.0, 0
    a = int(interior[0])
    b = a + int(np.argmin(D[a:]))
    if b == a or D[a] <= 0:
        return 0.0, 0
    return float(100.0 * (D[a] - D[b]) / D[a]), b + 1


class _Differences:
    """Cumulative sums of |κ(t+τ) − κ(t)| per lag, so any window's D(τ) costs O(1) per lag."""

    def __init__(self, kappa: np.ndarray, max_lag: int | None = None):
        k = np.asarray(kappa, float)
        T = k.shape[0]
        self.max_lag = min(T // 2, max_lag or T)
        self.cum = np.zeros((self.max_lag + 1, T + 1))
        for tau in range(1, self.max_lag + 1):
            d = np.mean(np.abs(k[tau:] - k[:-tau]), axis=1)
            self.cum[tau, 1:T - tau + 1] = np.cumsum(d)
            self.cum[tau, T - tau + 1:] = self.cum[tau, T - tau]

    def window(self, i0: int, i1: int) -> np.ndarray:
        taus = np.arange(1, min((i1 - i0) // 2, self.max_lag) + 1)
        ends = i1 - taus
        return (self.cum[taus, ends] - self.cum[taus, i0]) / (ends - i0)


def find_periodic_stretch(t: np.ndarray, kappa: np.ndarray, threshold: float = 35.0,
                          step: int | None = None, min_frames: int = 8,
                          max_period: float = 0.1) -> Stretch | None:
    """Longest window of ``kappa`` (T, S) at times ``t`` (T,) s with periodicity > threshold.

    step: frame grid of window ends (default T // 100, at least 1). max_period: s, longest
    period looked for (lags beyond 1.5 × it are not computed; 0.1 s is below 10 Hz, slower
    than larval tail beats). None if no window passes.
    """
    t = np.asarray(t, float)
    T = t.size
    step = step or max(1, T // 100)
    dt = float(np.median(np.diff(t)))
    diff = _Differences(kappa, int(np.ceil(1.5 * max_period / dt)) + 2)
    ends = np.unique(np.r_[np.arange(0, T, step), T])
    for length in sorted({int(b - a) for a in ends for b in ends if b - a >= min_frames}, reverse=True):
        best = None
        for i0 in ends:
            i1 = i0 + length
            if i1 > T or i1 not in ends:
                continue
            p, lag = periodicity_of(diff.window(int(i0), int(i1)))
            if p > threshold and (best is None or p > best.periodicity):
                best = Stretch(int(i0), int(i1), p, lag * dt)
        if best is not None:
            return best
    return None


def body_angle(s: np.ndarray, kappa: np.ndarray) -> np.ndarray:
    """Tail angle relative to the head (rad), ``∫₀^ℓ κ ds`` per frame: (T,)."""
    return np.trapezoid(np.asarray(kappa, float), np.asarray(s, float), axis=1)


def angle_extrema(t: np.ndarray, angle: np.ndarray, prominence: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """Alternating extrema of the body angle: (times (n,) s, kinds (n,) +1 peak / −1 trough)."""
    from scipy.signal import find_peaks

    a = np.asarray(angle, float)
    t = np.asarray(t, float)
    prom = prominence * float(np.ptp(a)) if a.size else 0.0
    pk, _ = find_peaks(a, prominence=prom)
    tr, _ = find_peaks(-a, prominence=prom)
    idx = np.r_[pk, tr]
    kind = np.r_[np.ones(pk.size), -np.ones(tr.size)]
    order = np.argsort(idx)
    idx, kind = idx[order], kind[order]
    keep_i, keep_k = [], []
    for i, k in zip(idx, kind):               # two peaks in a row: keep the more extreme
        if keep_k and keep_k[-1] == k:
            if k * a[i] > k * a[keep_i[-1]]:
                keep_i[-1] = i
            continue
        keep_i.append(i)
        keep_k.append(k)
    times = []
    for i in keep_i:
        if 0 < i < a.size - 1:                # parabola through three samples
            y0, y1, y2 = a[i - 1], a[i], a[i + 1]
            den = y0 - 2 * y1 + y2
            off = 0.5 * (y0 - y2) / den if den != 0 else 0.0
            times.append(t[i] + off * (t[i + 1] - t[i - 1]) / 2)
        else:
            times.append(t[i])
    return np.asarray(times), np.asarray(keep_k)


def phase_average(t: np.ndarray, s: np.ndarray, field: np.ndarray, boundaries: np.ndarray,
                  kinds: np.ndarray, odd: bool, n_phase: int = 51) -> np.ndarray:
    """Average of ``field`` (T, S) over the half-beats between ``boundaries`` (n+1,) s.

    kinds: (n+1,) ±1 type of each boundary extremum (peak/trough). Returns (S, 2 n_phase − 1):
    one full tail beat, phase 0 .. 1 along axis 1 (the averaged half-beat, then its mirror).
    """
    phase = np.linspace(0.0, 1.0, n_phase)
    acc = np.zeros((n_phase, np.asarray(s).size))
    n = len(boundaries) - 1
    for k in range(n):
        a, b = boundaries[k], boundaries[k + 1]
        direction = float(kinds[k + 1])          # ends at a peak: +1
        g = resample(t, s, field, a + phase * (b - a), np.asarray(s, float))
        acc += direction * g if odd else g
    half = acc / n
    second = -half if odd else half
    return np.concatenate([half, second[1:]], axis=0).T
