"""Fitting the body model to the coverage images of all cameras, one frame at a time.

Objective (generative, cheap, sub-pixel). For every camera the model's centreline stations,
and a point half a width to the side and half a height up from each, are projected (41 × 3
points through OpenCV); their differences give the projected cross-section's half-extent r
perpendicular to the projected centreline. Across the body at each station, the coverage the
camera should see is that of a strip of half-width r blurred by a Gaussian point-spread
function of width σ: ``c(ξ) = Φ((ξ + r)/σ) − Φ((ξ − r)/σ)`` (exact for a straight strip; the
body bends slowly on the scale of its width). Residuals are observed minus predicted coverage
at 7 points across every station, plus 5 points along the axis beyond the snout and the tail
tip (``c = W Φ(−ξ/σ)``, W the strip's peak coverage). The observed coverage is sampled
bilinearly. A thin tail (narrower than a pixel) is handled correctly: its predicted coverage is
faint too, where a binary silhouette would lose it.

Capture range comes from coarse-to-fine stages: the observed images are blurred by an extra
Gaussian σ_e and the model uses σ = (σ_psf² + σ_e²)^½, first wide (several pixels), then 0.
A Levenberg-Marquardt loop (soft-L1 loss against occlusions, e.g. the tail crossing
the head in a C-bend) runs a few iterations per stage, warm-started from a constant-velocity
prediction of the previous frames. A weak prior towards that prediction fixes directions the
cameras cannot see (the roll of a straight body). Cameras in which the larva is mostly outside
the image are left out of that frame; samples outside an image have weight 0.

Cost. All cameras are evaluated in one pass of array operations (their samples and segments
laid end to end). The Jacobian is analytic: the body's world geometry is differentiated
exactly (`BodyModel.world_jacobian`), the projection by central differences of OpenCV's lens
model at each point, and everything after it, the sample positions, the bilinear sampling
and each sample's winning segment, by the chain rule in reverse mode over the pairs: about
the cost of two residual evaluations, where forward differences took n_state + 1 = 13.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.special import ndtr

from tifish.track.cameras import Camera
from tifish.track.lm import levenberg_marquardt
from tifish.track.model import BodyModel


@dataclass
class FitSettings:
    """psf_sigma: the optics' Gaussian blur plus pixel area, px. first_stages / stages: extra
    blur (px) of each coarse-to-fine stage for the first frame / the following ones. max_nfev:
    function evaluations per stage (first_max_nfev in the first frame, refit_max_nfev in
    refits: a frame whose RMS residual exceeds refit_ratio times the median of the last 20
    frames is refitted through refit_stages; frames above repair_ratio times the 30th
    percentile of all are tracked again from their neighbours). jacobian_refresh: see
    `levenberg_marquardt` (1: the exact Jacobian at every step). lm_rtol: a stage stops when
    a step gains less than this fraction of the cost (search_lm_rtol in the first frame's
    search, whose coarse stages gain slowly at first).
    screen_max_nfev, screen_keep, restart_stages: the first frame's search (see
    `tifish.track.pipeline`): iterations of the coarsest stage for every starting pose, the
    residual ratio to the best within which a pose goes on, the stages of the restart from
    the best fit (empty: none). f_scale: soft-L1 scale (coverage units). prior: weight of
    the pull of the pose towards the predicted pose (per unit of the dimensionless state).
    curvature_prior: pull of each control value κℓ towards 0. curvature_bound,
    curvature_bound_weight: penalty per unit of |κℓ| beyond the bound at a control point. end_weight:
    weight of the axial samples at snout and tail relative to the across-body ones.
    station_stride: samples across the body at every this many stations. n_image_points,
    image_threshold: per camera and stage, up to this many pixels whose coverage exceeds the
    threshold, spread evenly over them (`image_points`), are residual points too (the model
    must explain them). capture, capture_px,
    capture_threshold: weight per capture_px of the distance terms (stations outside the
    silhouette, taken as coverage > capture_threshold; covered pixels outside the model)."""

    psf_sigma: float = 1.05
    first_stages: tuple[float, ...] = (6.0, 3.0, 1.5, 0.0)
    stages: tuple[float, ...] = (2.0, 0.0)
    refit_stages: tuple[float, ...] = (6.0, 2.0, 0.0)
    max_nfev: int = 6
    first_max_nfev: int = 20
    refit_max_nfev: int = 20
    screen_max_nfev: int = 8
    screen_keep: float = 1.5
    restart_stages: tuple[float, ...] = (3.0, 0.0)
    refit_ratio: float = 1.6
    repair_ratio: float = 1.3
    jacobian_refresh: int = 1
    lm_rtol: float = 1e-3
    search_lm_rtol: float = 1e-4
    f_scale: float = 0.3
    prior: float = 0.01
    end_weight: float = 1.0
    station_stride: int = 2
    n_image_points: int = 250
    image_threshold: float = 0.15
    capture: float = 0.2
    curvature_prior: float = 0.03
    curvature_bound: float = 14.0
    curvature_bound_weight: float = 1.0
    capture_px: float = 5.0
    capture_threshold: float = 0.12


_ACROSS = np.linspace(-1.0, 1.0, 7)
_ALONG = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])


@dataclass
class View:
    """One camera in one frame: coverage images per stage (ROI crops) and the ROI origin (px)."""

    cam: Camera
    images: list[np.ndarray]
    origin: np.ndarray


@dataclass
class Atlas:
    """Images of several views laid end to end, so that one gather samples them all: the
    pixels (flat), and per view the index of its first pixel, its width and height (px) and
    the origin (px) of its region of interest in the full image."""

    flat: np.ndarray
    offset: np.ndarray
    width: np.ndarray
    height: np.ndarray
    origin: np.ndarray

    @classmethod
    def of(cls, images: list[np.ndarray], origins: np.ndarray | None = None) -> "Atlas":
        sizes = np.array([img.size for img in images])
        return cls(flat=np.concatenate([img.ravel() for img in images]),
                   offset=np.concatenate([[0], np.cumsum(sizes)[:-1]]),
                   width=np.array([img.shape[1] for img in images]),
                   height=np.array([img.shape[0] for img in images]),
                   origin=np.zeros((len(images), 2)) if origins is None else np.asarray(origins, float))


def sample(img: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear samples of img (H,W) at pixel positions q (..., 2) and a mask of those inside."""
    val, inside, _ = sample_views(Atlas.of([img]), q, 0, gradient=False)
    return val, inside


def sample_views(atlas: Atlas, q: np.ndarray, view: np.ndarray | int, gradient: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Bilinear samples at full-image pixel positions q (..., P, 2) of the atlas' image of
    each point's view (P,) (or one view for all), the mask of those inside it, and
    (gradient=True) the interpolant's gradient (..., P, 2) per px with respect to q (that of
    the pixel cell each sample falls in)."""
    w, h, org = atlas.width[view], atlas.height[view], atlas.origin[view]
    x, y = q[..., 0] - org[..., 0], q[..., 1] - org[..., 1]
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    x = np.clip(x, 0, w - 1.000001)
    y = np.clip(y, 0, h - 1.000001)
    x0 = x.astype(np.intp)
    y0 = y.astype(np.intp)
    fx, fy = x - x0, y - y0
    i = atlas.offset[view] + y0 * w + x0
    img = atlas.flat
    v00, v01 = img[i], img[i + 1]
    v10, v11 = img[i + w], img[i + w + 1]
    top = v00 + (v01 - v00) * fx
    bot = v10 + (v11 - v10) * fx
    if not gradient:
        return top + (bot - top) * fy, inside, None
    gx = (v01 - v00) + ((v11 - v10) - (v01 - v00)) * fy
    return top + (bot - top) * fy, inside, np.stack([gx, bot - top], axis=-1)


def image_points(img: np.ndarray, threshold: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of at most n pixels of img whose value exceeds threshold, spread
    evenly over them: those on the coarsest square lattice of spacing g px that keeps at
    least n of them, then every k-th of those (a row-major subsample of all of them would
    alias with the rows of a body lying across the image)."""
    mask = img > threshold
    count = int(np.count_nonzero(mask))
    g = max(1, int(np.sqrt(count / max(n, 1))))
    while g > 1 and np.count_nonzero(mask[::g, ::g]) < n:
        g -= 1
    ys, xs = np.nonzero(mask[::g, ::g])
    if ys.size > n:
        pick = np.linspace(0, ys.size - 1, n).round().astype(int)
        ys, xs = ys[pick], xs[pick]
    return ys * g, xs * g


def _winners(values: np.ndarray, si: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Index of the largest value in every run of equal, ascending ``si`` (0, 1, ...; runs
    start at ``starts``): the pair whose term `np.maximum.reduceat` picks."""
    best = np.maximum.reduceat(values, starts)
    hit = np.flatnonzero(values >= best[si])
    return hit[np.searchsorted(si[hit], np.arange(starts.size))]


@dataclass
class Stage:
    """What one coarse-to-fine stage of a frame's fit holds fixed: the views in use (``views``:
    their indices among the frame's views; their cameras, their images of this stage and the
    distance transforms of their silhouettes, as atlases), the model's blur σ (px), and the
    sample-segment pairs of all views merged into one set: the samples are the model samples
    of view 0, view 1, ... (M each) followed by the fixed image points (``q_img`` (Mi,2) px,
    their coverage ``obs_img`` (Mi,); those of view k are ``img_start[k]:img_start[k+1]``),
    and segment j of view k is stations k N + j, k N + j + 1 of the views' stations laid end
    to end. ``n_model_pairs``: the pairs of the model samples come first. ``rows_*``: where
    the model-sample residuals (V M), capture terms (V N), image-point coverage and depth
    terms (Mi each) go among the residuals (see `Fitter.residuals_batch`)."""

    views: list[int]
    n_views: int
    cams: list[Camera]
    observed: Atlas
    distance: Atlas
    sigma: float
    si: np.ndarray
    seg: np.ndarray
    starts: np.ndarray
    n_model_pairs: int
    q_img: np.ndarray
    obs_img: np.ndarray
    img_start: np.ndarray
    rows_model: np.ndarray
    rows_capture: np.ndarray
    rows_img: np.ndarray
    rows_depth: np.ndarray


class Fitter:
    """Per-frame model fit. model: the `BodyModel`. cameras: calibrated cameras, in the order
    of the views given to `fit`. settings: `FitSettings`.

    Residuals are batched over states (B, n_state) and, within a state, over all views at
    once (one pass of array operations evaluates every camera); the Jacobian is analytic
    (`residuals_jacobian`).
    """

    def __init__(self, model: BodyModel, cameras: list[Camera], settings: FitSettings | None = None):
        self.model = model
        self.cameras = cameras
        self.st = settings or FitSettings()
        m = model
        self.half_w = 0.5 * m.width[None, :, None]
        self.half_h = 0.5 * m.height[None, :, None]
        # Every other station away from the end caps carries a row of samples across the body.
        self.across = np.arange(1, m.s.size - 1, self.st.station_stride)
        self.n_res_cam = self.across.size * _ACROSS.size + 2 * _ALONG.size
        self.sample_station = np.concatenate([np.repeat(self.across, _ACROSS.size),
                                              np.zeros(_ALONG.size, int),
                                              np.full(_ALONG.size, m.s.size - 1)])
        self.n_res_view = self.n_res_cam + m.s.size + 2 * self.st.n_image_points
        self.w_res = np.ones(self.n_res_cam)
        self.w_res[-2 * _ALONG.size:] = self.st.end_weight

    # ------------------------------------------------------------------ projection
    def project_body(self, cam: Camera, centre, lateral, dorsal):
        """Projected stations p (B,N,2) and projected half-width / half-height vectors a, b
        (B,N,2), px, for batched world centrelines (B,N,3), lateral normals (B,N,3), dorsal (B,3)."""
        N = centre.shape[1]
        P = np.concatenate([centre, centre + self.half_w * lateral,
                            centre + self.half_h * dorsal[:, None, :]], axis=1)
        px = cam.project_fast(P)
        p = px[:, :N]
        return p, px[:, N:2 * N] - p, px[:, 2 * N:] - p

    def project_views(self, X: np.ndarray, R_ref: np.ndarray, cams: list[Camera]
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`project_body` of states X (B, n_state) into every camera of cams: p, a, b (B,V,N,2) px."""
        centre, lateral, dorsal = self.model.world_batch(X, R_ref)
        geo = [self.project_body(cam, centre, lateral, dorsal) for cam in cams]
        return tuple(np.stack([g[i] for g in geo], axis=1) for i in range(3))

    def samples(self, p: np.ndarray, a: np.ndarray, b: np.ndarray, sigma: float) -> np.ndarray:
        """Sample positions (B,M,2) px: 7 across every inner station over the projected
        half-extent plus 2.5 σ, and 5 along the axis around the snout and the tail tip."""
        d = np.gradient(p, axis=1)
        u = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-9)
        v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        r = np.hypot(np.sum(a * v, axis=2), np.sum(b * v, axis=2))
        i = self.across
        half = r[:, i] + 2.5 * sigma
        xi = _ACROSS[None, None, :] * half[..., None]  # (B, n_i, 7)
        q_across = p[:, i, None, :] + xi[..., None] * v[:, i, None, :]
        xa = (_ALONG * sigma)[None, :, None]
        B = p.shape[0]
        return np.concatenate([q_across.reshape(B, -1, 2), p[:, :1] - xa * u[:, :1],
                               p[:, -1:] + xa * u[:, -1:]], axis=1)

    def neighbours(self, q: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray,
                   sigma: float, image_points: bool = False, valid: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample-segment pairs to evaluate, in V views at once: samples q (V,M,2) px,
        projected stations p and half-axis vectors a, b (V,N,2). Each model sample always gets
        the two segments next to its own station; segments further along the body join when
        they may cover it (distance minus half-extent towards it below 3 σ + 2 px): the body
        folding over itself (C-bends, views along the body). Fixed image points
        (image_points=True; valid (V,M): which are real) get their nearest segment and every
        segment that may cover them. Returns (view (P,), sample (P,), segment (P,)) indices,
        sorted by view and sample."""
        V, M = q.shape[:2]
        nseg = p.shape[1] - 1
        ex, ey = (p[:, 1:, c] - p[:, :-1, c] for c in (0, 1))  # (V, nseg)
        inv_ee = 1.0 / np.maximum(ex * ex + ey * ey, 1e-12)
        ex, ey, inv_ee = ex[:, None], ey[:, None], inv_ee[:, None]
        wx = q[:, :, 0, None] - p[:, None, :-1, 0]  # (V, M, nseg)
        wy = q[:, :, 1, None] - p[:, None, :-1, 1]
        t = np.clip((wx * ex + wy * ey) * inv_ee, 0.0, 1.0)
        wx -= t * ex
        wy -= t * ey
        d = np.sqrt(wx * wx + wy * wy)
        # The half-extent towards any direction is at most hypot(|a|, |b|) (the half-axis
        # vectors need not be orthogonal), so this is a lower bound of the distance minus
        # half-extent; the exact value (as in `pair_terms`) is computed where it may pass.
        na, nb = np.linalg.norm(a, axis=2), np.linalg.norm(b, axis=2)
        reach = 3.0 * sigma + 2.0
        bound = d - np.hypot(np.maximum(na[:, :-1], na[:, 1:]), np.maximum(nb[:, :-1], nb[:, 1:]))[:, None]
        cand = bound < reach
        cand[~cand.any(axis=2)] = True  # a point beyond reach of all: its nearest segment still counts
        cv, cm, cj = np.nonzero(cand)
        score = np.full((V, M, nseg), np.inf)
        _, inner = self.pair_terms(q.reshape(1, V * M, 2), p.reshape(1, -1, 2), a.reshape(1, -1, 2),
                                   b.reshape(1, -1, 2), cv * M + cm, cv * (nseg + 1) + cj, sigma)
        score[cv, cm, cj] = -inner[0]
        close = score < reach
        j = np.arange(nseg)
        if image_points:
            # In a view along the body the projected segments are short, and the state moving
            # by a pixel during a stage changes which segment covers a point.
            keep = close | (j == np.argmin(score, axis=2)[..., None])
            if valid is not None:
                keep &= valid[..., None]
        else:
            own = self.sample_station[:, None]
            near = (j >= own - 1) & (j <= own)
            far = (j < own - 3) | (j > own + 2)
            keep = near | (far & close)
        return np.nonzero(keep)

    # ------------------------------------------------------------------ predicted coverage
    @staticmethod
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

    @staticmethod
    def predicted(q: np.ndarray, p: np.ndarray, a: np.ndarray, b: np.ndarray, pairs,
                  sigma: float, depth: bool = False):
        """Predicted coverage (B,M) at samples q (B,M,2): the projected body as a chain of
        segments whose cross-section is the projected ellipse (half-axis vectors a, b, linear
        along each segment); each sample takes the largest blurred coverage over its candidate
        segments (``pairs`` from `neighbours`), that of a strip as wide as the ellipse's
        half-extent towards the sample. With depth=True also returns (B,M) the largest
        half-extent minus distance (px): > 0 inside the projected body."""
        si, seg, starts = pairs
        cov, inner = Fitter.pair_terms(q, p, a, b, si, seg, sigma)
        if depth:
            return np.maximum.reduceat(cov, starts, axis=1), np.maximum.reduceat(inner, starts, axis=1)
        return np.maximum.reduceat(cov, starts, axis=1)

    @staticmethod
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

    # ------------------------------------------------------------------ objective
    @property
    def n_prior(self) -> int:
        """Prior residuals after the views': pose (6), curvature (n), curvature bound (n)."""
        return 6 + 2 * self.model.n_control

    def residuals_batch(self, X: np.ndarray, R_ref: np.ndarray, stage: Stage,
                        x_prior: np.ndarray) -> np.ndarray:
        """Residuals (B, R) of states X (B, n_state). Per camera (n_res_view rows; zero for a
        camera not used): observed minus predicted coverage at the model's samples; the
        capture terms of its stations; at the fixed image points that look covered, observed
        minus predicted coverage and their capture terms (so image regions the model leaves
        unexplained, e.g. a tail the model lost, cost). Then the priors."""
        B = X.shape[0]
        V, N, M = len(stage.views), self.model.s.size, self.n_res_cam
        c = self.st.capture / self.st.capture_px
        p, a, b = self.project_views(X, R_ref, stage.cams)
        q = self.samples(*(g.reshape(B * V, N, 2) for g in (p, a, b)), stage.sigma).reshape(B, V * M, 2)
        Mi = stage.q_img.shape[0]
        if Mi:
            q = np.concatenate([q, np.broadcast_to(stage.q_img, (B, Mi, 2))], axis=1)
        cov, inner = self.pair_terms(q, *(g.reshape(B, V * N, 2) for g in (p, a, b)),
                                     stage.si, stage.seg, stage.sigma)
        pred = np.maximum.reduceat(cov, stage.starts, axis=1)
        out = np.zeros((B, stage.n_views * self.n_res_view + self.n_prior))
        views_m, views_n = np.repeat(np.arange(V), M), np.repeat(np.arange(V), N)
        obs, inside, _ = sample_views(stage.observed, q[:, :V * M], views_m, gradient=False)
        out[:, stage.rows_model] = (obs - pred[:, :V * M]) * np.tile(self.w_res, V) * inside
        # Capture terms, zero at a good fit: the model's stations should lie on covered
        # pixels (distance transform of the observed silhouette), and covered pixels should
        # lie inside the model; both pull from any distance, where coverage differences have
        # no gradient.
        dt, dt_in, _ = sample_views(stage.distance, p.reshape(B, V * N, 2), views_n, gradient=False)
        out[:, stage.rows_capture] = c * dt * dt_in
        if Mi:
            k0 = stage.n_model_pairs
            depth = np.maximum.reduceat(inner[:, k0:], stage.starts[V * M:] - k0, axis=1)
            out[:, stage.rows_img] = stage.obs_img - pred[:, V * M:]
            out[:, stage.rows_depth] = c * np.maximum(-depth, 0.0)
        out[:, -self.n_prior:] = self.prior_residuals(X, x_prior)
        return out

    def prior_residuals(self, X: np.ndarray, x_prior: np.ndarray) -> np.ndarray:
        """Prior residuals (B, n_prior) of states X (B, n_state). Weak priors: the pose towards
        the prediction (fixes what no camera sees, e.g. the roll of a straight body); curvature
        towards zero, which stops a poorly seen thin tail from curling up into a loop where no
        residual notices it. Beyond |κℓ| = curvature_bound a stiff penalty: a larva's body
        does not curl tighter (the C-bend of an escape peaks near κℓ ≈ 10), but a lost tail
        would."""
        st = self.st
        excess = np.maximum(np.abs(X[:, 6:]) - st.curvature_bound, 0.0)
        return np.concatenate([st.prior * (X[:, :6] - x_prior[:6]), st.curvature_prior * X[:, 6:],
                               st.curvature_bound_weight * excess], axis=1)

    def prior_jacobian(self, x: np.ndarray) -> np.ndarray:
        """Derivative (n_prior, n_state) of `prior_residuals` at one state x."""
        st = self.st
        n, nc = x.size, self.model.n_control
        beyond = np.abs(x[6:]) > st.curvature_bound
        return np.vstack([st.prior * np.eye(6, n), st.curvature_prior * np.eye(nc, n, 6),
                          (st.curvature_bound_weight * np.sign(x[6:]) * beyond)[:, None] * np.eye(nc, n, 6)])

    # ------------------------------------------------------------------ Jacobian
    def geometry_jacobian(self, x: np.ndarray, R_ref: np.ndarray, cams: list[Camera],
                          step: float = 1e-7) -> tuple[np.ndarray, ...]:
        """The projected stations p and half-axis vectors a, b (V,N,2) px of state x in every
        camera of cams, and their derivatives dp, da, db (V,N,2,n) px per unit of each state
        entry: the body's world geometry and its derivatives (`BodyModel.world_jacobian`)
        chained through each camera's projection, whose 2x3 derivative at every point comes
        from central differences (step m) of the projection (smooth; OpenCV's lens model)."""
        centre, lateral, dorsal, dc, dl, dd = self.model.world_jacobian(x, R_ref)
        hw, hh = self.half_w[0], self.half_h[0]  # (N,1)
        P = np.concatenate([centre, centre + hw * lateral, centre + hh * dorsal])  # (3N,3)
        dP = np.concatenate([dc, dc + hw[..., None] * dl, dc + hh[..., None] * dd])  # (3N,3,n)
        E = step * np.eye(3)[:, None, :]
        pts = np.concatenate([P[None], P + E, P - E])  # (7, 3N, 3)
        N = centre.shape[0]
        out = []
        for cam in cams:
            px = cam.project_fast(pts)
            jac = np.moveaxis((px[1:4] - px[4:7]) / (2.0 * step), 0, -1)  # (3N, 2, 3)
            dpx = np.einsum("pck,pkj->pcj", jac, dP)
            p, dp = px[0, :N], dpx[:N]
            out.append((p, px[0, N:2 * N] - p, px[0, 2 * N:] - p, dp, dpx[N:2 * N] - dp, dpx[2 * N:] - dp))
        return tuple(np.stack([o[i] for o in out]) for i in range(6))

    def samples_jacobian(self, p: np.ndarray, a: np.ndarray, b: np.ndarray, dp: np.ndarray,
                         da: np.ndarray, db: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
        """`samples` of one state in V views, (V,M,2) px, and their derivatives (V,M,2,n) from
        the projected stations and half-axis vectors p, a, b (V,N,2) and dp, da, db (V,N,2,n)."""
        V = p.shape[0]
        d = np.gradient(p, axis=1)
        dd = np.gradient(dp, axis=1)
        nd = np.maximum(np.linalg.norm(d, axis=2), 1e-9)[..., None]
        u = d / nd
        du = (dd - u[..., None] * np.einsum("...c,...cj->...j", u, dd)[..., None, :]) / nd[..., None]
        v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        dv = np.stack([-du[..., 1, :], du[..., 0, :]], axis=-2)
        av, bv = np.sum(a * v, axis=-1), np.sum(b * v, axis=-1)
        dav = np.einsum("...cj,...c->...j", da, v) + np.einsum("...c,...cj->...j", a, dv)
        dbv = np.einsum("...cj,...c->...j", db, v) + np.einsum("...c,...cj->...j", b, dv)
        r = np.hypot(av, bv)
        dr = (av[..., None] * dav + bv[..., None] * dbv) / np.maximum(r, 1e-12)[..., None]
        i = self.across
        half = r[:, i] + 2.5 * sigma  # (V, n_i)
        A = _ACROSS[None, None, :, None]
        q_across = p[:, i, None, :] + (A * half[..., None, None]) * v[:, i, None, :]
        dq_across = dp[:, i, None] + A[..., None] * (dr[:, i, None, None, :] * v[:, i, None, :, None]
                                                      + half[..., None, None, None] * dv[:, i, None])
        xa = (_ALONG * sigma)[None, :, None]
        q = np.concatenate([q_across.reshape(V, -1, 2), p[:, :1] - xa * u[:, :1],
                            p[:, -1:] + xa * u[:, -1:]], axis=1)
        dq = np.concatenate([dq_across.reshape((V, -1) + dp.shape[2:]),
                             dp[:, :1] - xa[..., None] * du[:, :1],
                             dp[:, -1:] + xa[..., None] * du[:, -1:]], axis=1)
        return q, dq

    def residuals_jacobian(self, x: np.ndarray, R_ref: np.ndarray, stage: Stage,
                           x_prior: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (R,) of `residuals_batch` at one state x (n,) and their Jacobian (R, n),
        by the chain rule from the projection's derivatives (`geometry_jacobian`) through the
        sample positions, the bilinear sampling of the images and the predicted coverage of
        the segment that attains each sample's maximum. Costs a few residual evaluations
        instead of the n + 1 of finite differences."""
        n = x.size
        V, N, M = len(stage.views), self.model.s.size, self.n_res_cam
        p, a, b, dp, da, db = self.geometry_jacobian(x, R_ref, stage.cams)
        q, dq = self.samples_jacobian(p, a, b, dp, da, db, stage.sigma)
        q, dq = q.reshape(V * M, 2), dq.reshape(V * M, 2, n)
        flat = [g.reshape((V * N,) + g.shape[2:]) for g in (p, a, b, dp, da, db)]
        Mi = stage.q_img.shape[0]
        k0 = stage.n_model_pairs
        q_all = np.concatenate([q, stage.q_img])
        cov, inner = self.pair_terms(q_all[None], *(g[None] for g in flat[:3]), stage.si, stage.seg, stage.sigma)
        win = [_winners(cov[0], stage.si, stage.starts)]
        outside = np.zeros(0, int)
        if Mi:
            # The image points' depth term takes its own maximum; it and its slope are zero
            # for points inside the model, so only those outside are differentiated.
            win_depth = k0 + _winners(inner[0, k0:], stage.si[k0:] - V * M, stage.starts[V * M:] - k0)
            depth_img = inner[0, win_depth]
            outside = np.flatnonzero(depth_img < 0.0)
            win.append(win_depth[outside])
        seg = stage.seg[np.concatenate(win)]
        q_pair = np.concatenate([q_all, stage.q_img[outside]])
        depth = np.arange(seg.size) >= V * M + Mi
        cov, _, g_q, g_geo = self.pair_jacobian(q_pair, *flat[:3], seg, stage.sigma, depth)
        # Chain rule to the state: through the geometry of the two stations of each pair's
        # segment, and through the model samples' own positions.
        dgeo = np.concatenate(flat[3:], axis=1)  # (V N, 6, n)
        dval = np.einsum("ksc,kscj->kj", g_geo, dgeo[np.stack([seg, seg + 1], axis=1)])
        dval[:V * M] += np.einsum("kc,kcj->kj", g_q[:V * M], dq)
        dcov, dinner = dval, dval[V * M + Mi:]
        c = self.st.capture / self.st.capture_px
        r = np.zeros(stage.n_views * self.n_res_view + self.n_prior)
        J = np.zeros((r.size, n))
        obs, inside, g_obs = sample_views(stage.observed, q, np.repeat(np.arange(V), M))
        w = np.tile(self.w_res, V) * inside
        r[stage.rows_model] = (obs - cov[:V * M]) * w
        J[stage.rows_model] = (np.einsum("mc,mcj->mj", g_obs, dq) - dcov[:V * M]) * w[:, None]
        dt, dt_in, g_dt = sample_views(stage.distance, flat[0], np.repeat(np.arange(V), N))
        r[stage.rows_capture] = c * dt * dt_in
        J[stage.rows_capture] = (c * dt_in)[:, None] * np.einsum("nc,ncj->nj", g_dt, flat[3])
        if Mi:
            img = slice(V * M, V * M + Mi)
            r[stage.rows_img] = stage.obs_img - cov[img]
            J[stage.rows_img] = -dcov[img]
            r[stage.rows_depth] = c * np.maximum(-depth_img, 0.0)
            J[stage.rows_depth[outside]] = -c * dinner
        r[-self.n_prior:] = self.prior_residuals(x[None], x_prior)[0]
        J[-self.n_prior:] = self.prior_jacobian(x)
        return r, J

    # ------------------------------------------------------------------ fit
    def fit(self, x0: np.ndarray, R_ref: np.ndarray, views: list[View | None],
            extra_blur: tuple[float, ...], max_nfev: int | None = None,
            rtol: float | None = None) -> tuple[np.ndarray, float]:
        """Fit from x0 through the stages (views[i].images[k] blurred by extra_blur[k]), at
        most max_nfev evaluations per stage and stopping a stage when a step gains less than
        rtol of the cost (settings' max_nfev, lm_rtol if None). Returns the state and the
        final RMS coverage residual."""
        x = np.array(x0, dtype=float)
        if all(v is None for v in views):
            return x, float("inf")  # the larva is out of every camera: keep the prediction
        prior = x.copy()
        res = None
        for k, eb in enumerate(extra_blur):
            sigma = float(np.hypot(self.st.psf_sigma, eb))
            stage = self.prepare_stage(x, R_ref, views, sigma, k)
            x, res = levenberg_marquardt(lambda X, s=stage: self.residuals_batch(X, R_ref, s, prior), x,
                                         max_nfev or self.st.max_nfev, self.st.f_scale,
                                         refresh=self.st.jacobian_refresh, rtol=rtol or self.st.lm_rtol,
                                         jacobian=lambda x, s=stage: self.residuals_jacobian(x, R_ref, s, prior))
        m = sum(v is not None for v in views) * self.n_res_view
        rms = float(np.sqrt(np.sum(res[:len(views) * self.n_res_view] ** 2) / max(m, 1)))
        return x, rms

    def prepare_stage(self, x: np.ndarray, R_ref: np.ndarray, views: list[View | None],
                      sigma: float, stage: int) -> Stage:
        """The `Stage` of views[...].images[stage] at model blur sigma (px): candidate
        covering segments of every model sample at state x, and the fixed image points (px)
        with their coverage and candidate segments, merged over the views."""
        used = [i for i, v in enumerate(views) if v is not None]
        cams = [views[i].cam for i in used]
        V, N, M = len(used), self.model.s.size, self.n_res_cam
        p, a, b = (g[0] for g in self.project_views(x[None, :], R_ref, cams))
        q = self.samples(p, a, b, sigma)
        pv, pm, pj = self.neighbours(q, p, a, b, sigma)
        q_img, obs_img, counts, dist = [], [], [], []
        for i in used:
            view = views[i]
            img = view.images[stage]
            ys, xs = image_points(img, self.st.image_threshold, self.st.n_image_points)
            q_img.append(np.column_stack([xs, ys]).astype(float) + view.origin)
            obs_img.append(img[ys, xs].astype(float))
            counts.append(ys.size)
            outside = (img <= self.st.capture_threshold).astype(np.uint8)
            dist.append(cv2.distanceTransform(outside, cv2.DIST_L2, 5))
        img_start = np.concatenate([[0], np.cumsum(counts)]).astype(int)
        si_all, seg_all = [pv * M + pm], [pv * N + pj]
        if img_start[-1]:
            m = max(counts)
            padded = np.zeros((V, m, 2))
            valid = np.arange(m)[None, :] < np.array(counts)[:, None]
            padded[valid] = np.concatenate(q_img)
            iv, im, ij = self.neighbours(padded, p, a, b, sigma, image_points=True, valid=valid)
            si_all.append(V * M + img_start[iv] + im)
            seg_all.append(iv * N + ij)
        Mi = sum(counts)
        base = np.array(used) * self.n_res_view
        img_view = np.repeat(np.arange(V), counts)
        rows_img = base[img_view] + M + N + (np.arange(Mi) - img_start[img_view])
        si_all, seg_all = np.concatenate(si_all), np.concatenate(seg_all)
        return Stage(views=used, n_views=len(views), cams=cams,
                     observed=Atlas.of([views[i].images[stage] for i in used],
                                       [views[i].origin for i in used]),
                     distance=Atlas.of(dist, [views[i].origin for i in used]),
                     sigma=sigma, si=si_all, seg=seg_all,
                     starts=np.searchsorted(si_all, np.arange(V * M + Mi)),
                     n_model_pairs=int(pv.size),
                     q_img=np.concatenate(q_img).reshape(-1, 2), obs_img=np.concatenate(obs_img),
                     img_start=img_start,
                     rows_model=(base[:, None] + np.arange(M)).ravel(),
                     rows_capture=(base[:, None] + M + np.arange(N)).ravel(),
                     rows_img=rows_img, rows_depth=rows_img + np.array(counts, int)[img_view])

    def sample_positions(self, cam: Camera, x: np.ndarray, R_ref: np.ndarray, sigma: float) -> np.ndarray:
        """Sample positions (M,2) px of one camera at state x."""
        centre, lateral, dorsal = self.model.world_batch(x[None, :], R_ref)
        p, a, b = self.project_body(cam, centre, lateral, dorsal)
        return self.samples(p, a, b, sigma)[0]

    # ------------------------------------------------------------------ views
    def make_views(self, frames: list[np.ndarray], coverage_fn, x: np.ndarray, R_ref: np.ndarray,
                   extra_blur: tuple[float, ...], margin: float) -> list[View | None]:
        """Crop each camera's coverage around the model at state x (margin px beyond its
        projection) and blur it for every stage. Cameras where under 30 % of the model's
        samples fall inside the image are left out (None). coverage_fn(ci, frame, roi) ->
        coverage crop (float32)."""
        views = []
        sigma = float(np.hypot(self.st.psf_sigma, max(extra_blur)))
        for ci, (cam, frame) in enumerate(zip(self.cameras, frames)):
            q = self.sample_positions(cam, x, R_ref, sigma)
            w, h = cam.image_size
            inside = (q[:, 0] >= 0) & (q[:, 0] <= w - 1) & (q[:, 1] >= 0) & (q[:, 1] <= h - 1)
            if inside.mean() < 0.3:
                views.append(None)
                continue
            pad = margin + 4 * sigma
            lo = np.maximum(np.floor(q.min(axis=0) - pad), 0).astype(int)
            hi = np.minimum(np.ceil(q.max(axis=0) + pad) + 1, [w, h]).astype(int)
            cov = coverage_fn(ci, frame, (lo[0], lo[1], hi[0], hi[1]))
            imgs = [cov if eb <= 0 else cv2.GaussianBlur(cov, (0, 0), eb) for eb in extra_blur]
            views.append(View(cam=cam, images=imgs, origin=lo.astype(float)))
        return views
