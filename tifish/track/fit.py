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

Here: the settings, the projection, the residuals and priors, the stage loop and the crops.
The parts, one idea each: `tifish.track.images` (views, atlases, bilinear sampling),
`tifish.track.samples` (where the model is sampled), `tifish.track.coverage` (the predicted
coverage of sample-segment pairs), `tifish.track.stage` (which pairs a stage evaluates) and
`tifish.track.fit_jacobian` (the analytic Jacobian).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tifish.track.cameras import Camera
from tifish.track.coverage import pair_terms
from tifish.track.fit_jacobian import AnalyticJacobian
from tifish.track.images import View, sample_views
from tifish.track.lm import levenberg_marquardt
from tifish.track.model import BodyModel
from tifish.track.samples import ACROSS, ALONG, ModelSamples
from tifish.track.stage import Stage, StageBuilder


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


class Fitter(StageBuilder, ModelSamples, AnalyticJacobian):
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
        self.n_res_cam = self.across.size * ACROSS.size + 2 * ALONG.size
        self.sample_station = np.concatenate([np.repeat(self.across, ACROSS.size),
                                              np.zeros(ALONG.size, int),
                                              np.full(ALONG.size, m.s.size - 1)])
        self.n_res_view = self.n_res_cam + m.s.size + 2 * self.st.n_image_points
        self.w_res = np.ones(self.n_res_cam)
        self.w_res[-2 * ALONG.size:] = self.st.end_weight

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
        cov, inner = pair_terms(q, *(g.reshape(B, V * N, 2) for g in (p, a, b)),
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
