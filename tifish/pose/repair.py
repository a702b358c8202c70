"""Repairing a noisy pose track: drop what is not the body, bridge short gaps, smooth in time.

- `screen`: a keypoint is dropped when its likelihood is below the threshold, when it lies
  outside the image (negative pixel coordinates), or when both body segments that meet at it
  (the one segment, for the end points) are far from their median length over the recording
  (a point on something else makes its neighbouring segments too long or too short);
- `jumps`: a frame whose fitted snout lies far from the median of its neighbours (a jump no
  larva makes in one frame) is not used;
- `segments`: runs of usable frames, gaps of at most ``max_gap`` frames bridged; longer gaps
  split the recording;
- `bridge_and_smooth`: the per-frame fit parameters smoothed in time by a Savitzky-Golay
  filter (local cubic fit over ``window`` frames) and interpolated across bridged gaps (cubic
  spline through the smoothed usable frames), so the midline is smooth in space and in time.
"""
from __future__ import annotations

import numpy as np


def screen(points: np.ndarray, likelihood: np.ndarray, min_likelihood: float = 0.5,
           image: bool = True, tolerance: float = 0.5) -> tuple[np.ndarray, dict]:
    """Keypoints to keep (T,K) bool and the counts of each reason to drop one.

    points: (T,K,2) in file units. likelihood: (T,K). image: pixel coordinates (negative ones
    are outside the frame). tolerance: a segment is off when its length differs from its
    median by more than this fraction of the median.
    """
    finite = np.all(np.isfinite(points), axis=-1)
    low = finite & (likelihood < min_likelihood)
    outside = finite & ~low & np.any(points < 0, axis=-1) if image else np.zeros_like(finite)
    good = finite & ~low & ~outside
    seg = np.linalg.norm(np.diff(points, axis=1), axis=-1)  # (T,K-1)
    both = good[:, 1:] & good[:, :-1]
    median = np.array([np.median(seg[both[:, k], k]) if both[:, k].any() else np.nan
                       for k in range(seg.shape[1])])
    off = both & (np.abs(seg - median[None, :]) > tolerance * median[None, :])
    before = np.concatenate([off[:, :1], off], axis=1)  # segment ending at each point
    after = np.concatenate([off, off[:, -1:]], axis=1)  # segment starting at each point
    off_body = good & before & after
    good &= ~off_body
    counts = {"missing": int((~finite).sum()), "low_likelihood": int(low.sum()),
              "outside_image": int(outside.sum()), "off_body": int(off_body.sum())}
    return good, counts


def repair_angles(tail: np.ndarray, spike: float = 0.5, longest: int = 2) -> tuple[np.ndarray, dict]:
    """Tail-angle table (T,n) rad with spikes removed and short interior holes filled.

    Cumulative segment angles change smoothly along the body (their second difference is the
    change of curvature over a segment), so an angle more than ``spike`` rad from the mean of
    its neighbours (from the straight extrapolation of the two before it, for the last one) is
    a tracking error and removed. Runs of up to ``longest`` missing angles with tracked ones
    on both sides are filled by linear interpolation along the body; longer or trailing runs
    stay missing (every point behind them is then unknown). Returns the table and counts.
    """
    a = np.array(tail, dtype=float)
    spikes = np.zeros_like(a, dtype=bool)
    if a.shape[1] >= 3:
        dev = np.zeros_like(a)
        dev[:, 1:-1] = np.abs(a[:, 1:-1] - 0.5 * (a[:, :-2] + a[:, 2:]))
        mid = dev > spike
        mid[:, -1] = np.abs(a[:, -1] - (2 * a[:, -2] - a[:, -3])) > 1.5 * spike
        # A spike also offsets its neighbours' tests; blame only local maxima of the deviation.
        peak = np.ones_like(mid)
        peak[:, 1:-1] = (dev[:, 1:-1] >= dev[:, :-2]) & (dev[:, 1:-1] >= dev[:, 2:])
        spikes = mid & peak & np.isfinite(a)
        a[spikes] = np.nan
    filled = 0
    idx = np.arange(a.shape[1])
    for row in a:
        hole = ~np.isfinite(row)
        for s0, s1 in segments(hole, 0):
            if s0 > 0 and s1 < len(row) and s1 - s0 <= longest:
                row[s0:s1] = np.interp(idx[s0:s1], idx[~hole], row[~hole])
                filled += s1 - s0
    return a, {"angle_spikes": int(spikes.sum()), "angles_filled": filled}


def jumps(snout: np.ndarray, length: float, limit: float = 0.1, half: int = 2) -> np.ndarray:
    """Frames (T,) bool whose snout (T,2) m is more than ``limit`` × ℓ from the median of the
    frames within ``half`` on either side (NaN frames ignored)."""
    T = snout.shape[0]
    pad = np.full((T + 2 * half, 2), np.nan)
    pad[half:half + T] = snout
    windows = np.stack([pad[i:i + T] for i in range(2 * half + 1) if i != half], axis=0)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            med = np.nanmedian(windows, axis=0)
    d = np.linalg.norm(snout - med, axis=-1)
    return np.isfinite(d) & (d > limit * length)


def segments(usable: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """Runs [start, stop) of frames that start and end usable, with no gap of more than
    ``max_gap`` unusable frames inside."""
    idx = np.nonzero(usable)[0]
    if idx.size == 0:
        return []
    breaks = np.nonzero(np.diff(idx) > max_gap + 1)[0]
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    stops = np.concatenate([idx[breaks], [idx[-1]]]) + 1
    return [(int(a), int(b)) for a, b in zip(starts, stops)]


def savgol_window(fps: float, smooth_time: float, order: int = 3) -> int:
    """Odd Savitzky-Golay window (frames) spanning about ``smooth_time`` (s), at least order + 2."""
    n = int(round(smooth_time * fps))
    n = max(n, order + 2)
    return n if n % 2 == 1 else n + 1


def bridge_and_smooth(values: np.ndarray, usable: np.ndarray, window: int,
                      order: int = 3) -> np.ndarray:
    """values (N,P) over one segment, with ``usable`` (N,) or (N,P) marking the frames (per
    column) to trust.

    Each run of usable frames is smoothed by a Savitzky-Golay filter of ``window`` frames (a
    shorter odd window on short runs); each other frame is filled by a cubic fitted by least
    squares to the usable frames on both sides, within ``window`` frames of the gap's edges
    (the noise then averages over both sides, where a spline through the edge values would
    carry their noise into the gap). Beyond the first or last usable frame the value is held.
    """
    from scipy.signal import savgol_filter

    out = np.array(values, dtype=float)
    mask = np.broadcast_to(usable.reshape(len(out), -1), out.shape) & np.isfinite(out)
    t = np.arange(out.shape[0])
    for j in range(out.shape[1]):
        col, keep = out[:, j], mask[:, j]
        for a, b in segments(keep, 0):
            n = b - a
            w = min(window, n if n % 2 == 1 else n - 1)
            if w > order:
                col[a:b] = savgol_filter(col[a:b], w, order, mode="interp")
        if (~keep).any():
            _bridge(t, col, keep, window, order)
            # Once more over the whole column: the bridge's joins carry kinks that the beam's
            # accelerations (second time derivatives) would see.
            n = len(col)
            w = min(window, n if n % 2 == 1 else n - 1)
            if w > order:
                col[:] = savgol_filter(col, w, order, mode="interp")
    return out


def _bridge(t: np.ndarray, col: np.ndarray, keep: np.ndarray, window: int, order: int,
            lags: int = 6) -> None:
    """Fill ``col`` (N,) in place where not ``keep`` (see `bridge_and_smooth`).

    Interior gaps: linear prediction, forward from the frames before the gap and backward from
    those after it, cross-faded linearly (the gap interpolation of Janssen et al. 1986, for
    oscillating signals such as a tail beat, where a polynomial over the gap cannot follow the
    wave). The prediction coefficients (``lags`` of them) are fitted by least squares to every
    run of usable frames in the segment. Gaps at either end hold the nearest usable value.
    """
    runs = [(a, b) for a, b in segments(keep, 0) if b - a > lags]
    ar = None
    if runs:
        rows = [np.lib.stride_tricks.sliding_window_view(col[a:b], lags + 1) for a, b in runs]
        X = np.concatenate(rows)
        if X.shape[0] >= 2 * lags:
            ar = np.linalg.lstsq(X[:, :-1], X[:, -1], rcond=None)[0]  # x_n from x_{n-lags}..x_{n-1}
            back = np.linalg.lstsq(X[:, 1:], X[:, 0], rcond=None)[0]  # x_n from x_{n+1}..x_{n+lags}
    for a, b in segments(~keep, 0):
        if a == 0 and b == len(t):
            continue  # nothing trusted in this column: leave the fits as they are
        if a == 0 or b == len(t):
            col[a:b] = col[b] if a == 0 else col[a - 1]
            continue
        if ar is None or a < lags or b + lags > len(t) or not (keep[a - lags:a].all() and keep[b:b + lags].all()):
            col[a:b] = np.interp(t[a:b], t[keep], col[keep])
            continue
        fwd = list(col[a - lags:a])
        for _ in range(b - a):
            fwd.append(float(np.dot(ar, fwd[-lags:])))
        bwd = list(col[b:b + lags][::-1])
        for _ in range(b - a):
            bwd.append(float(np.dot(back[::-1], bwd[-lags:])))
        f = np.array(fwd[lags:])
        g = np.array(bwd[lags:])[::-1]
        w = (np.arange(b - a) + 1.0) / (b - a + 1.0)
        col[a:b] = (1.0 - w) * f + w * g
