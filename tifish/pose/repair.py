"""Repairing a noisy pose track: drop what is not the body, bridge short gaps, smooth in time.

- `screen`: a keypoint is dropped when its likelihood is below the threshold, when it lies
  outside the image (negative pixel coordinates), or when both body segments that meet at it
  (the one segment, for the end points) are far from their median length over the recording
  (a point on something else makes its neighbouring segments too long or too short);
- `jumps`: a frame whose fitted snout lies far from the median of its neighbours (a jump no
  larva makes in one frame) is not used;
- `segments`: runs of usable frames, gaps of at most ``max_gap`` frames bridged; longer gaps
  split the recording;
- `smooth_in_time`: the per-frame fit parameters smoothed in time by smoothing splines (the
  penalty from a bandwidth, or from generalised cross-validation) and predicted across bridged
  gaps, so the midline is smooth in space and in time;
- `smooth_chords`: the same for the angles of a chain (tail-angle tables) before their fit.
"""
from __future__ import annotations

import math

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


def _bridge(col: np.ndarray, keep: np.ndarray, refit=None, lags: int = 2,
            tries: int = 12) -> None:
    """Fill the interior gaps of ``col`` (N,) in place where not ``keep`` (see `smooth_in_time`).

    Ways across a gap, and the data choose: a cubic spline through the frames on either side
    (what a cubic smoothing spline does), linear prediction, forward from the frames before the
    gap and backward from those after it, cross-faded linearly (the gap interpolation of Janssen
    et al. 1986, for oscillations such as a tail beat, across which a cubic flattens the beat),
    and, given ``refit(drop) -> (values, first frame)``, the smoother's own fill (the order-4
    Whittaker smoother carries the derivatives up to the third across: close on clean data,
    loose where noise sets them; the fast start's angle table bridged by it missed its gap by
    0.27 against the spline's 0.17). The prediction coefficients (``lags`` of them; two
    describe one damped oscillation exactly) are fitted by least squares to the already
    smoothed runs of kept frames, where noise no longer biases them. Each gap takes the way
    that best predicts the ``tries`` windows of its length cut from the kept frames nearest to
    it (none to test: the spline's values stay).
    """
    runs = [(a, b) for a, b in segments(keep, 0) if b - a > lags]
    if not runs:
        return
    X = np.concatenate([np.lib.stride_tricks.sliding_window_view(col[a:b], lags + 1) for a, b in runs])
    if X.shape[0] < 2 * lags:
        return
    ahead = np.linalg.lstsq(X[:, :-1], X[:, -1], rcond=None)[0]  # x_n from x_{n-lags}..x_{n-1}
    back = np.linalg.lstsq(X[:, 1:], X[:, 0], rcond=None)[0]  # x_n from x_{n+1}..x_{n+lags}
    n = len(col)
    for a, b in segments(~keep, 0):
        g = b - a
        side = max(lags, g)
        if a < side or b + side > n or not (_firm(keep[a - side:a]) and _firm(keep[b:b + side])):
            continue
        tests = [c for c in range(side, n - g - side + 1, g)
                 if keep[c:c + g].all() and _firm(keep[c - side:c]) and _firm(keep[c + g:c + g + side])]
        tests = sorted(tests, key=lambda c: abs(c - a))[:tries]  # the nearest: the beat there
        if not tests:
            continue
        ways = [lambda c, e: _across_spline(col, c, e, side),
                lambda c, e: _across_ar(col, c, e, ahead, back)]
        if refit is not None:
            ways.append(lambda c, e: _across_refit(refit, c, e))
        miss = np.zeros(len(ways))
        for c in tests:
            for m, way in enumerate(ways):
                miss[m] += np.sum((way(c, c + g) - col[c:c + g]) ** 2)
        col[a:b] = ways[int(np.argmin(miss))](a, b)


def _across_spline(col: np.ndarray, a: int, b: int, side: int) -> np.ndarray:
    """Values on [a, b) of the natural cubic spline through ``side`` frames on each side."""
    from scipy.interpolate import CubicSpline

    x = np.concatenate([np.arange(a - side, a), np.arange(b, b + side)])
    return CubicSpline(x, col[x], bc_type="natural")(np.arange(a, b))


def _firm(keep: np.ndarray) -> bool:
    """Enough trusted frames beside a gap to carry a prediction across it (three in four; a
    lost frame among them holds the smoothed value)."""
    return bool(keep.size) and keep.mean() >= 0.75


def _across_refit(refit, a: int, b: int) -> np.ndarray:
    """Values on [a, b) of the smoother refitted without those frames."""
    z, lo = refit(slice(a, b))
    return z[a - lo:b - lo]


def _across_ar(col: np.ndarray, a: int, b: int, ahead: np.ndarray, back: np.ndarray) -> np.ndarray:
    """Values on [a, b) predicted forward and backward by linear prediction, cross-faded."""
    lags = len(ahead)
    fwd = list(col[a - lags:a])
    bwd = list(col[b:b + lags][::-1])
    for _ in range(b - a):
        fwd.append(float(np.dot(ahead, fwd[-lags:])))
        bwd.append(float(np.dot(back[::-1], bwd[-lags:])))
    w = (np.arange(b - a) + 1.0) / (b - a + 1.0)
    return (1.0 - w) * np.array(fwd[lags:]) + w * np.array(bwd[lags:])[::-1]


#: order of the difference penalty of `whittaker` (the smoothing with a bandwidth)
ORDER = 4


def whittaker(y: np.ndarray, w: np.ndarray, lam: float, order: int = ORDER) -> np.ndarray:
    """The Whittaker smoother (Whittaker 1923; Eilers 2003, Anal. Chem. 75) of y (N,) on
    uniform frames with weights w (N,) (0: no data): z minimising Σ w (y − z)² + λ Σ (Δᵈ z)²,
    d = ``order``. On full weights it is the filter 1 / (1 + λ (2 sin(ω/2))^2d), ω in rad per
    frame. Why order 4 and not a cubic smoothing spline (order 2): the penalty's end condition
    leaves the d-th and higher differences free of data at a record's ends; with d = 2 the
    second derivative (the acceleration that the beam's inertia needs) is pulled to zero in the
    last frames of every bout; with d = 4 only the fourth is, and the end acceleration follows
    the data (a 50 Hz sine at 2000 frames/s smoothed at the bandwidth below: end acceleration
    error 66 % with d = 2, 59 % with d = 3, 6 % with d = 4). The higher order also cuts
    sharper: at the same h a beat's harmonics keep more and the noise above keeps less."""
    from scipy.linalg import solveh_banded

    n = len(y)
    if n <= order or np.count_nonzero(w) <= order:
        return np.asarray(y, float).copy()
    # the banded upper form of W + λ DᵀD: DᵀD's diagonals from one row of D's coefficients
    c = np.array([(-1) ** (order - k) * math.comb(order, k) for k in range(order + 1)], float)
    ab = np.zeros((order + 1, n))
    rows = n - order
    for k in range(order + 1):              # diagonal offset k of DᵀD
        band = np.zeros(n - k)
        for i in range(order + 1 - k):
            # row r of D touches columns r..r+order: (r+i, r+i+k) gets c_i c_{i+k}
            band[i:i + rows] += c[i] * c[i + k]
        ab[order - k, k:] = lam * band
    ab[order] += w
    return solveh_banded(ab, np.asarray(w, float) * y)


def whittaker_lambda(h: float, order: int = ORDER) -> float:
    """λ of `whittaker` for a bandwidth of h frames: the filter passes half the amplitude at
    ω = 1/h rad per frame, as the continuous 1 / (1 + (ωh)^2d) does (near the Nyquist frequency
    the differences' (2 sin(ω/2))^2d falls below ω^2d: λ = h^2d would smooth less there)."""
    return float((2.0 * math.sin(min(0.5 / h, 0.5 * math.pi))) ** (-2 * order))


def smooth_in_time(time: np.ndarray, values: np.ndarray, weight: np.ndarray,
                   bandwidth: float | str | None = "gcv") -> np.ndarray:
    """values (N,P) over one segment smoothed in time, column by column.

    time: (N,) s. weight: (N,) or (N,P), the inverse relative variance of each frame's value (0
    where the frame is not to be trusted). ``bandwidth`` h (s): the Whittaker smoother of order
    4 (`whittaker`; frames on a uniform clock), which keeps about 1 / (1 + (ω h)⁸) of a wave of
    angular frequency ω and leaves the accelerations at a segment's ends to the data. "gcv"
    (or None): a cubic smoothing spline, Σ w_n (v_n − f(t_n))² + λ ∫ f''² dt (t in frames),
    whose λ generalised cross-validation chooses for each column (Craven & Wahba 1979: the λ
    that best predicts each left-out frame from the others); it is also the smoothing with a
    bandwidth where the frames are not uniform (λ = (h/Δt)⁴). Untrusted frames inside the
    segment are bridged as the cubic spline bridges them, then each interior gap by the best
    of three predictions (`_bridge`); before the first and after the last trusted frame the
    value is held.
    """
    from scipy.interpolate import make_smoothing_spline

    out = np.array(values, dtype=float)
    w = np.broadcast_to(np.asarray(weight, float).reshape(len(out), -1), out.shape)
    dt = float(np.median(np.diff(time))) if len(time) > 1 else 1.0
    t = (np.asarray(time, float) - time[0]) / dt  # in frames: GCV's search is then well scaled
    gcv = bandwidth in (None, "gcv")
    h = None if gcv else float(bandwidth) / dt
    uniform = not gcv and bool(np.max(np.abs(np.rint(t) - t)) <= 1e-6)
    for j in range(out.shape[1]):
        keep = (w[:, j] > 0) & np.isfinite(out[:, j])
        if keep.sum() < 5:
            continue  # too few frames to smooth: leave the fits as they are
        x, y, wk = t[keep], out[keep, j], w[keep, j]
        inside = (t >= x[0]) & (t <= x[-1])
        col = out[:, j]
        y_grid = np.where(keep, col, 0.0)          # the data, before the spline overwrites them
        if not uniform or not keep[inside].all():  # the spline smooths, or bridges lost frames
            spline = make_smoothing_spline(x, y, w=wk, lam=None if gcv else h ** 4)
            col[inside] = spline(t[inside])
        refit = None
        if uniform:
            w_grid = np.where(keep, w[:, j], 0.0)

            def refit(drop, y_grid=y_grid, w_grid=w_grid, lo=int(np.argmax(keep)),
                      hi=len(t) - int(np.argmax(keep[::-1]))):
                """The order-4 smoother's values on frames [lo, hi), frames ``drop`` unused."""
                wd = w_grid.copy()
                if drop is not None:
                    wd[drop] = 0.0
                return whittaker(y_grid[lo:hi], wd[lo:hi], whittaker_lambda(h)), lo

            z, lo = refit(None)
            trusted = keep[lo:lo + len(z)]
            col[lo:lo + len(z)][trusted] = z[trusted]   # lost frames keep the spline's bridge
        col[t < x[0]] = col[keep][0]
        col[t > x[-1]] = col[keep][-1]
        if (~keep).any():
            _bridge(col, keep, refit)
    return out


def smooth_chords(time: np.ndarray, points: np.ndarray, chords: np.ndarray,
                  bandwidth: float | str | None = "gcv") -> tuple[np.ndarray, np.ndarray]:
    """A chain of measured angles (T,K,2) smoothed in time before its midline is fitted.

    Each chord's angle relative to the first (head) chord, where both were measured
    (``chords`` (T,K), chord k from point k to k+1), is smoothed over the frames by
    `smooth_in_time` (``bandwidth``) and bridged where it was not measured; the chain is
    rebuilt from the first point and the head chord as they are, with each chord's median
    length. Angle errors are independent from frame to frame but not along a chain (each point
    carries those before it), so they are best averaged in time, where the midline fit can then
    follow the shape with little spatial penalty. Returns the points and the chords now known
    (T,K): all of a frame whose head chord was measured.
    """
    d = np.diff(points, axis=1)  # (T,K-1,2)
    angle = np.arctan2(d[..., 1], d[..., 0])
    head = chords[:, 0] & np.all(np.isfinite(points[:, :2]), axis=(1, 2))
    rel = (angle - angle[:, :1] + np.pi) % (2 * np.pi) - np.pi
    known = chords[:, :-1] & head[:, None] & np.isfinite(rel)
    known[:, 0] = head
    lengths = np.array([np.median(np.linalg.norm(d[known[:, k], k], axis=-1)) if known[:, k].any() else np.nan
                        for k in range(d.shape[1])])
    smooth = smooth_in_time(time, np.where(known, rel, 0.0), known.astype(float), bandwidth)
    smooth[:, 0] = 0.0
    steps = lengths[None, :, None] * np.stack([np.cos(angle[:, :1] + smooth), np.sin(angle[:, :1] + smooth)], -1)
    out = np.concatenate([points[:, :1], points[:, :1] + np.cumsum(steps, axis=1)], axis=1)
    ok = head & np.isfinite(out).all(axis=(1, 2))
    out[~head] = np.nan
    made = np.zeros(chords.shape, bool)
    made[:, :-1] = ok[:, None] & known.any(axis=0)[None, :]
    return out, made
