"""The coverage a camera should see of the model: the projected body as a chain of segments
whose cross-section is the projected ellipse, blurred by a Gaussian (see `tifish.track.fit`),
evaluated on sample-segment pairs; each sample takes the largest over its pairs (`winners`).
`pair_jacobian` differentiates one pair's term in reverse mode for the analytic Jacobian."""
from __future__ import annotations

import numpy as np
from scipy.special import ndtr


def pair_terms(q: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray, si: np.ndarray,
               seg: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Blurred coverage and half-extent minus distance (px), both (B,P), of the
    sample-segment pairs (sample si (P,), segment seg (P,) from station seg to seg + 1)
    for samples q (B,M,2) and stations p, half-axis vectors a, b (B,N,2); see `predicted`."""
    G = np.concatenate([p, a, b], axis=2)  # (B,N,6): station, half-width, half-height vectors
    G0 = G[:, seg]
    G1 = G[:, seg + 1]
    ex, ey = G1[..., 0] - G0[..., 0], G1[..., 1] - G0[..., 1]  # (B,P)
    qs = q[:, si]
    wx, wy = qs[..., 0] - G0[..., 0], qs[..., 1] - G0[..., 1]
    t = np.clip((wx * ex + wy * ey) / np.maximum(ex * ex + ey * ey, 1e-12), 0.0, 1.0)
    dx, dy = wx - t * ex, wy - t * ey
    d = np.sqrt(dx * dx + dy * dy)
    # On the centreline itself the direction is undefined: take the segment's normal.
    on = d < 1e-6
    if on.any():
        dx = np.where(on, -ey, dx)
        dy = np.where(on, ex, dy)
        inv = 1.0 / np.maximum(np.sqrt(dx * dx + dy * dy), 1e-12)
    else:
        inv = 1.0 / np.maximum(d, 1e-12)
    nx, ny = dx * inv, dy * inv
    g = G0[..., 2:] + t[..., None] * (G1[..., 2:] - G0[..., 2:])
    h = np.hypot(g[..., 0] * nx + g[..., 1] * ny, g[..., 2] * nx + g[..., 3] * ny)
    z = ndtr(np.stack([h - d, -h - d]) / sigma)
    return z[0] - z[1], h - d

def predicted(q: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray, pairs,
              sigma: float, depth: bool = False):
    """Predicted coverage (B,M) at samples q (B,M,2): the projected body as a chain of
    segments whose cross-section is the projected ellipse (half-axis vectors a, b, linear
    along each segment); each sample takes the largest blurred coverage over its candidate
    segments (``pairs`` from `neighbours`), that of a strip as wide as the ellipse's
    half-extent towards the sample. With depth=True also returns (B,M) the largest
    half-extent minus distance (px): > 0 inside the projected body."""
    si, seg, starts = pairs
    cov, inner = pair_terms(q, p, a, b, si, seg, sigma)
    if depth:
        return np.maximum.reduceat(cov, starts, axis=1), np.maximum.reduceat(inner, starts, axis=1)
    return np.maximum.reduceat(cov, starts, axis=1)

def pair_jacobian(q: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray, seg: np.ndarray,
                  sigma: float, depth: np.ndarray) -> tuple[np.ndarray, ...]:
    """`pair_terms` of K pairs at one state and the gradient of one of them per pair with
    respect to the pair's own inputs (reverse mode, on (K,) arrays): samples q (K,2) px,
    stations p and half-axis vectors a, b (N,2), segment of each pair seg (K,), depth (K,)
    bool: the half-extent minus distance is differentiated there, the coverage elsewhere.
    Returns coverage (K,), half-extent minus distance (K,) px, and the gradients with
    respect to q (K,2) and to the geometry of the segment's two stations (K,2,6):
    station 0 or 1, then (p, a, b) x (x, y)."""
    p0, a0, b0 = p[seg], a[seg], b[seg]
    e, da, db = p[seg + 1] - p0, a[seg + 1] - a0, b[seg + 1] - b0
    w = q - p0
    ee = np.maximum(np.sum(e * e, axis=1), 1e-12)
    t_raw = np.sum(w * e, axis=1) / ee
    inner = (t_raw > 0.0) & (t_raw < 1.0)
    t = np.clip(t_raw, 0.0, 1.0)
    dvec = w - t[:, None] * e
    dist = np.sqrt(np.sum(dvec * dvec, axis=1))
    on = dist < 1e-6
    inv = np.where(on, 0.0, 1.0 / np.maximum(dist, 1e-12))
    nvec = dvec * inv[:, None]
    if on.any():
        nvec[on] = np.stack([-e[on, 1], e[on, 0]], axis=1) / np.sqrt(ee[on])[:, None]
    ga, gb = a0 + t[:, None] * da, b0 + t[:, None] * db
    ha, hb = np.sum(ga * nvec, axis=1), np.sum(gb * nvec, axis=1)
    h = np.hypot(ha, hb)
    z1, z2 = (h - dist) / sigma, (-h - dist) / sigma
    phi1 = np.exp(-0.5 * z1 * z1) * (1.0 / (sigma * np.sqrt(2.0 * np.pi)))
    phi2 = np.exp(-0.5 * z2 * z2) * (1.0 / (sigma * np.sqrt(2.0 * np.pi)))
    cov = ndtr(z1) - ndtr(z2)
    # Slopes of the differentiated term in h and in dist, then back through the geometry.
    h_bar = np.where(depth, 1.0, phi1 + phi2)
    dist_bar = np.where(depth, -1.0, phi2 - phi1)
    hh = np.maximum(h, 1e-12)
    ha_bar, hb_bar = h_bar * ha / hh, h_bar * hb / hh
    ga_bar, gb_bar = ha_bar[:, None] * nvec, hb_bar[:, None] * nvec
    n_bar = ha_bar[:, None] * ga + hb_bar[:, None] * gb
    t_bar = np.sum(ga_bar * da + gb_bar * db, axis=1)
    # dist = |dvec|, n = dvec / |dvec|; on the centreline (the middle samples across every
    # station and along the ends lie there exactly) n is the segment's normal perp(e) / |e|.
    n_dot = np.sum(nvec * n_bar, axis=1)[:, None]
    dvec_bar = dist_bar[:, None] * nvec + (n_bar - nvec * n_dot) * inv[:, None]
    e_bar = -t[:, None] * dvec_bar
    if on.any():
        le = np.sqrt(ee[on])[:, None]
        e_bar[on] += np.stack([n_bar[on, 1], -n_bar[on, 0]], axis=1) / le - e[on] * n_dot[on] / le ** 2
    # t = clip(w·e / e·e) moves only inside the segment.
    t_bar = np.where(inner, t_bar - np.sum(dvec_bar * e, axis=1), 0.0) / ee
    w_bar = dvec_bar + t_bar[:, None] * e
    e_bar += t_bar[:, None] * (w - 2.0 * t_raw[:, None] * e)
    geo = np.empty(seg.shape + (2, 6))
    geo[:, 0, 0:2] = -w_bar - e_bar
    geo[:, 1, 0:2] = e_bar
    geo[:, 0, 2:4] = (1.0 - t)[:, None] * ga_bar
    geo[:, 1, 2:4] = t[:, None] * ga_bar
    geo[:, 0, 4:6] = (1.0 - t)[:, None] * gb_bar
    geo[:, 1, 4:6] = t[:, None] * gb_bar
    return cov, h - dist, w_bar, geo


def winners(values: np.ndarray, si: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Index of the largest value in every run of equal, ascending ``si`` (0, 1, ...; runs
    start at ``starts``): the pair whose term `np.maximum.reduceat` picks."""
    best = np.maximum.reduceat(values, starts)
    hit = np.flatnonzero(values >= best[si])
    return hit[np.searchsorted(si[hit], np.arange(starts.size))]
