"""Bending-moment patterns of half-beats on a common grid (SPEC.md §7).

Each half-beat's ``M(s, t)`` is resampled (linear in t and s) onto ``s/ℓ ∈ [0, 1]`` × half-beat
phase ``φ = (t − t_start) / T ∈ [0, 1]``, multiplied by the sign of the half-beat's extreme at
mid-body (so every main lobe is positive), and divided by its peak (largest ``|M|`` on the
grid, option ``norm="max"``; or the 95th percentile of ``|M|``, ``norm="p95"``, the same
number used for effort).

Centre of volume: the centroid ``(s/ℓ, φ)`` of the volume under the pattern, weighted by its
positive part (``weight="positive"``, the main lobe; default) or by ``|pattern|``
(``weight="absolute"``), integrated with the trapezoidal rule in both directions.
Statistics: mean and standard deviation maps (``ddof=1``), the mean absolute difference of
each pattern to the mean map (one number per half-beat), reported as mean ± sd (``ddof=1``).
"""
from __future__ import annotations

import numpy as np


def resample(t: np.ndarray, s: np.ndarray, field: np.ndarray, times: np.ndarray,
             stations: np.ndarray) -> np.ndarray:
    """Bilinear resampling of ``field`` (T, S) at ``times`` (P,) s and ``stations`` (Q,) m.

    Returns (P, Q). Times and stations outside the data are clamped to the ends.
    """
    t = np.asarray(t, float)
    s = np.asarray(s, float)
    F = np.asarray(field, float)
    i = np.clip(np.searchsorted(t, times) - 1, 0, t.size - 2)
    wt = np.clip((times - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)[:, None]
    rows = F[i] * (1 - wt) + F[i + 1] * wt                     # (P, S)
    j = np.clip(np.searchsorted(s, stations) - 1, 0, s.size - 2)
    ws = np.clip((stations - s[j]) / (s[j + 1] - s[j]), 0.0, 1.0)[None, :]
    return rows[:, j] * (1 - ws) + rows[:, j + 1] * ws


def halfbeat_pattern(t: np.ndarray, s: np.ndarray, M: np.ndarray, length: float,
                     t_start: float, t_end: float, sign: float, n_s: int = 51,
                     n_phase: int = 51, norm: str = "max") -> np.ndarray:
    """Sign-aligned, normalised pattern (n_s, n_phase) of one half-beat; rows s/ℓ, columns φ."""
    phase = np.linspace(0.0, 1.0, n_phase)
    grid = resample(t, s, M, t_start + phase * (t_end - t_start), np.linspace(0.0, 1.0, n_s) * length)
    p = sign * grid.T
    if norm == "max":
        peak = np.max(np.abs(p))
    elif norm == "p95":
        peak = np.percentile(np.abs(p), 95.0)
    else:
        raise ValueError(f"norm must be 'max' or 'p95', not {norm!r}")
    return p / peak if peak > 0 else p


def _trapz_weights(n: int) -> np.ndarray:
    w = np.full(n, 1.0 / (n - 1))
    w[[0, -1]] *= 0.5
    return w


def centre_of_volume(pattern: np.ndarray, weight: str = "positive") -> tuple[float, float]:
    """Centroid (s/ℓ, φ) of the volume under a pattern (n_s, n_phase) on the unit grid."""
    p = np.asarray(pattern, float)
    w = np.clip(p, 0.0, None) if weight == "positive" else np.abs(p)
    n_s, n_phase = p.shape
    ws, wp = _trapz_weights(n_s), _trapz_weights(n_phase)
    vol = ws @ w @ wp
    s = np.linspace(0.0, 1.0, n_s)
    ph = np.linspace(0.0, 1.0, n_phase)
    return float((ws * s) @ w @ wp / vol), float(ws @ w @ (wp * ph) / vol)


def pattern_statistics(patterns: np.ndarray) -> dict:
    """Mean and sd maps of patterns (n, n_s, n_phase), and each one's mean |difference| to the mean.

    Returns {"mean" (n_s, n_phase), "std" (n_s, n_phase), "difference" (n,),
    "difference_mean", "difference_sd", "std_peak", "std_peak_at" (s/ℓ, φ)}.
    """
    P = np.asarray(patterns, float)
    mean = P.mean(axis=0)
    std = P.std(axis=0, ddof=1) if len(P) > 1 else np.zeros_like(mean)
    diff = np.abs(P - mean[None]).mean(axis=(1, 2))
    k = np.unravel_index(int(np.argmax(std)), std.shape)
    return {"mean": mean, "std": std, "difference": diff,
            "difference_mean": float(diff.mean()),
            "difference_sd": float(diff.std(ddof=1)) if len(diff) > 1 else 0.0,
            "std_peak": float(std[k]),
            "std_peak_at": [float(k[0] / (std.shape[0] - 1)), float(k[1] / (std.shape[1] - 1))]}
