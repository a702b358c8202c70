"""One coarse-to-fine stage of a frame's fit: the views in use, their images and silhouette
distance transforms as atlases, and the sample-segment pairs the stage evaluates (each
sample's own segments plus those that may cover it: a body folding over itself)."""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from tifish.track.cameras import Camera
from tifish.track.coverage import pair_terms
from tifish.track.images import Atlas, View, image_points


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


class StageBuilder:
    """`Fitter.prepare_stage` and the candidate pairs behind it (a mixin: uses the fitter's
    ``model``, ``st``, ``sample_station``, ``n_res_cam``, ``n_res_view``, ``project_views``
    and ``samples``)."""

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
        _, inner = pair_terms(q.reshape(1, V * M, 2), p.reshape(1, -1, 2), a.reshape(1, -1, 2),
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
