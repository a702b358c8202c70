"""The analytic Jacobian of a frame's residuals (`Fitter.residuals_jacobian`): the body's
world geometry differentiated exactly, each camera's projection by central differences of
OpenCV's lens model, and the sample positions, bilinear sampling and each sample's winning
segment by the chain rule in reverse mode over the pairs (about two residual evaluations,
where forward differences took n_state + 1 = 13)."""
from __future__ import annotations

import numpy as np

from tifish.track.cameras import Camera
from tifish.track.coverage import pair_jacobian, pair_terms, winners
from tifish.track.images import sample_views
from tifish.track.stage import Stage


class AnalyticJacobian:
    """A mixin of `Fitter`: uses its ``model``, ``st``, ``half_w``, ``half_h``, ``n_res_cam``,
    ``n_res_view``, ``w_res``, ``n_prior``, ``samples_jacobian``, ``prior_residuals`` and
    ``prior_jacobian``."""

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
        cov, inner = pair_terms(q_all[None], *(g[None] for g in flat[:3]), stage.si, stage.seg, stage.sigma)
        win = [winners(cov[0], stage.si, stage.starts)]
        outside = np.zeros(0, int)
        if Mi:
            # The image points' depth term takes its own maximum; it and its slope are zero
            # for points inside the model, so only those outside are differentiated.
            win_depth = k0 + winners(inner[0, k0:], stage.si[k0:] - V * M, stage.starts[V * M:] - k0)
            depth_img = inner[0, win_depth]
            outside = np.flatnonzero(depth_img < 0.0)
            win.append(win_depth[outside])
        seg = stage.seg[np.concatenate(win)]
        q_pair = np.concatenate([q_all, stage.q_img[outside]])
        depth = np.arange(seg.size) >= V * M + Mi
        cov, _, g_q, g_geo = pair_jacobian(q_pair, *flat[:3], seg, stage.sigma, depth)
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
