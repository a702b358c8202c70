"""Half-beats: zero crossings of the mid-body bending moment and the exact choice among them.

SPEC.md section 7. Half-beats lie between zero crossings of ``m(t) = M(0.5 ℓ, t)``. Noise makes
the signal chatter across zero, so crossings closer than ``merge_gap`` are one crossing first.
A *choice* is a subset of the remaining crossings; the half-beats are the intervals between
neighbours in the choice. A choice is valid when

- every half-beat has amplitude (largest ``|m|`` inside it) ≥ ``min_amplitude_fraction`` × the
  sequence's peak half-beat amplitude (the largest ``|m|`` between the first and the last
  crossing, i.e. the largest amplitude any half-beat can have),
- the extremes (the signed value of largest ``|m|``) of neighbouring half-beats alternate in
  sign,
- every half-beat lasts ≥ ``min_duration``,
- it has ≥ ``min_crossings`` crossings (SPEC: "more than three").

Among valid choices take those with the most half-beats, and among them the one with the
smallest (population) standard deviation of the durations; remaining ties go to the earliest
start, then the earliest end.

Exact polynomial search. With ``n`` half-beats fixed and span ``D = t_end − t_start``,
``var = Σd²/n − (D/n)²``, so for fixed end points the best choice minimises the additive
``Σd²``. On a maximum-length path the number of steps to a node, given the sign of the edge
into it, is fixed (it equals the longest path into that node with that sign: a longer prefix
joined to the rest would beat the maximum), so a dynamic programme per start crossing over
(node, incoming sign), keeping (most steps, then least Σd²), is exact. All starts are run at
once as arrays: O(K³) work for K crossings, O(K²) memory.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SelectionCriteria:
    """Validity rules of a choice of crossings (SPEC.md section 7 defaults).

    min_amplitude_fraction: half-beat amplitude ≥ this × the sequence's peak amplitude.
    min_duration: s. min_crossings: a choice needs at least this many crossings.
    merge_gap: s; crossings closer than this are one (noise chatter).
    """

    min_amplitude_fraction: float = 0.05
    min_duration: float = 2.5e-3
    min_crossings: int = 4
    merge_gap: float = 0.5e-3


@dataclass
class HalfBeats:
    """The chosen half-beats of one sequence.

    crossings: (K,) s, all crossings after merging. chosen: (n+1,) indices into ``crossings``.
    t_start, t_end: (n,) s. sign: (n,) ±1, sign of each half-beat's extreme of m(t).
    amplitude: (n,) the extreme's magnitude (units of m, N m for M).
    """

    crossings: np.ndarray
    chosen: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    sign: np.ndarray
    amplitude: np.ndarray

    @property
    def duration(self) -> np.ndarray:
        return self.t_end - self.t_start

    def __len__(self) -> int:
        return len(self.t_start)


def raw_crossings(t: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Zero crossings (s) of a sampled signal, by linear interpolation between samples.

    t: (T,) s, increasing. m: (T,). Exact zeros are skipped over: a crossing is a sign change
    between consecutive non-zero samples, placed where the straight line between them is zero.
    """
    t = np.asarray(t, float)
    m = np.asarray(m, float)
    nz = np.flatnonzero(m != 0.0)
    if nz.size < 2:
        return np.empty(0)
    tn, mn = t[nz], m[nz]
    k = np.flatnonzero(np.signbit(mn[1:]) != np.signbit(mn[:-1]))
    return tn[k] - mn[k] * (tn[k + 1] - tn[k]) / (mn[k + 1] - mn[k])


def merge_chatter(crossings: np.ndarray, gap: float) -> np.ndarray:
    """Merge runs of crossings whose neighbours are closer than ``gap`` (s).

    A run with an odd number of crossings changes the sign once: it becomes its middle
    crossing. A run with an even number leaves the sign as it was (the signal touched zero and
    came back): it is dropped. Keeps the crossings alternating in direction.
    """
    c = np.asarray(crossings, float)
    if c.size == 0 or gap <= 0:
        return c.copy()
    breaks = np.flatnonzero(np.diff(c) >= gap) + 1
    out = [run[len(run) // 2] for run in np.split(c, breaks) if len(run) % 2 == 1]
    return np.asarray(out, float)


def interval_extremes(t: np.ndarray, m: np.ndarray, crossings: np.ndarray) -> np.ndarray:
    """Signed extreme (value of largest |m|) of the samples between consecutive crossings.

    Returns (K−1,); 0 where no sample lies strictly between two crossings.
    """
    t = np.asarray(t, float)
    m = np.asarray(m, float)
    c = np.asarray(crossings, float)
    out = np.zeros(max(c.size - 1, 0))
    lo = np.searchsorted(t, c[:-1], side="right")
    hi = np.searchsorted(t, c[1:], side="left")
    for k, (a, b) in enumerate(zip(lo, hi)):
        if b > a:
            seg = m[a:b]
            out[k] = seg[np.argmax(np.abs(seg))]
    return out


def edge_tables(crossings: np.ndarray, extremes: np.ndarray):
    """Duration, amplitude and sign of the half-beat between every pair of crossings i < j.

    crossings: (K,) s. extremes: (K−1,) signed extreme between consecutive crossings.
    Returns dur (K,K) s, amp (K,K), sgn (K,K) in {−1, 0, +1} (first largest |extreme| wins
    ties); entries with j ≤ i are 0.
    """
    c = np.asarray(crossings, float)
    e = np.asarray(extremes, float)
    K = c.size
    dur = c[None, :] - c[:, None]
    amp = np.zeros((K, K))
    sgn = np.zeros((K, K), dtype=np.int8)
    ae = np.abs(e)
    for i in range(K - 1):
        a = ae[i:]
        run = np.maximum.accumulate(a)
        new = np.r_[True, a[1:] > run[:-1]]
        arg = np.maximum.accumulate(np.where(new, np.arange(a.size), 0))
        amp[i, i + 1:] = run
        sgn[i, i + 1:] = np.sign(e[i:][arg]).astype(np.int8)
    return np.where(dur > 0, dur, 0.0), amp, sgn


def valid_edges(crossings: np.ndarray, extremes: np.ndarray,
                criteria: SelectionCriteria) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid (K,K) bool, dur (K,K) s, sgn (K,K)) for single half-beats between crossings."""
    dur, amp, sgn = edge_tables(crossings, extremes)
    ref = float(np.max(np.abs(extremes))) if len(extremes) else 0.0
    ok = np.triu(np.ones_like(dur, dtype=bool), 1)
    ok &= dur >= criteria.min_duration
    ok &= amp >= criteria.min_amplitude_fraction * ref
    ok &= sgn != 0
    return ok, dur, sgn


def select_crossings(crossings: np.ndarray, extremes: np.ndarray,
                     criteria: SelectionCriteria = SelectionCriteria()) -> np.ndarray | None:
    """The best valid choice of crossings (indices, increasing), or None if none is valid.

    crossings: (K,) s, increasing. extremes: (K−1,) signed extreme of m between neighbours.
    Exact (the module docstring gives the argument); O(K³) time.
    """
    c = np.asarray(crossings, float)
    K = c.size
    if K < max(criteria.min_crossings, 2):
        return None
    valid, dur, sgn = valid_edges(c, extremes, criteria)
    d2 = dur ** 2
    # state (start, node, σ): path from start to node whose last half-beat has sign σ
    # (index 0: +, 1: −); steps −1 = unreachable. A start state allows either next sign.
    steps = np.full((K, K, 2), -1, dtype=np.int64)
    sq = np.full((K, K, 2), np.inf)
    pred = np.full((K, K, 2), -1, dtype=np.int64)
    idx = np.arange(K)
    steps[idx, idx, :] = 0
    sq[idx, idx, :] = 0.0
    for node in range(1, K):
        for k, sign in ((0, 1), (1, -1)):
            into = valid[:node, node] & (sgn[:node, node] == sign)
            if not into.any():
                continue
            src = np.flatnonzero(into)
            prev = steps[:, src, 1 - k]                     # (K, n_src)
            cand = np.where(prev >= 0, prev + 1, -1)
            best = cand.max(axis=1)
            cost = np.where((cand == best[:, None]) & (cand > 0),
                            sq[:, src, 1 - k] + d2[src, node][None, :], np.inf)
            arg = np.argmin(cost, axis=1)
            upd = best > 0
            steps[upd, node, k] = best[upd]
            sq[upd, node, k] = cost[upd, arg[upd]]
            pred[upd, node, k] = src[arg[upd]]
    n = int(steps.max())
    if n + 1 < criteria.min_crossings or n < 1:
        return None
    st, en, kk = np.nonzero(steps == n)
    span = c[en] - c[st]
    var = sq[st, en, kk] / n - (span / n) ** 2
    # ties within rounding of the variance (which scales like a squared duration)
    best = np.flatnonzero(var <= var.min() + 1e-10 * np.max((span / n) ** 2))
    order = np.lexsort((en[best], st[best]))        # earliest start, then earliest end
    j = best[order[0]]
    start, node, k = int(st[j]), int(en[j]), int(kk[j])
    path = [node]
    while node != start:
        prev = int(pred[start, node, k])
        node, k = prev, 1 - k
        path.append(node)
    return np.asarray(path[::-1], dtype=np.int64)


def find_halfbeats(t: np.ndarray, m: np.ndarray,
                   criteria: SelectionCriteria = SelectionCriteria()) -> HalfBeats | None:
    """Half-beats of a sampled mid-body moment ``m`` (T,) at times ``t`` (T,) s.

    Returns None when no valid choice exists (fewer than ``min_crossings`` usable crossings).
    """
    c = merge_chatter(raw_crossings(t, m), criteria.merge_gap)
    if c.size < 2:
        return None
    ext = interval_extremes(t, m, c)
    chosen = select_crossings(c, ext, criteria)
    if chosen is None:
        return None
    _, amp, sgn = edge_tables(c, ext)
    a, b = chosen[:-1], chosen[1:]
    return HalfBeats(crossings=c, chosen=chosen, t_start=c[a], t_end=c[b],
                     sign=sgn[a, b].astype(float), amplitude=amp[a, b])
