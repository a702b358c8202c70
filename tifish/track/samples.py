"""Where the model is sampled in each view: 7 points across every other inner station over
the projected half-extent plus 2.5 σ, 5 along the axis beyond the snout and the tail tip, and
how those positions move with the state (for the analytic Jacobian)."""
from __future__ import annotations

import numpy as np

from tifish.track.cameras import Camera

#: Sample offsets across a station (in units of the half-extent plus 2.5 σ) and along the
#: axis beyond the snout and the tail tip (in units of σ).
ACROSS = np.linspace(-1.0, 1.0, 7)
ALONG = np.array([-2.0, -1.0, 0.0, 1.0, 2.0])


class ModelSamples:
    """The sample positions of `Fitter` (a mixin: uses its ``model``, ``across`` (the stations
    with a row of samples across the body) and ``project_body``)."""

    def samples(self, p: np.ndarray, a: np.ndarray, b: np.ndarray, sigma: float) -> np.ndarray:
        """Sample positions (B,M,2) px: 7 across every inner station over the projected
        half-extent plus 2.5 σ, and 5 along the axis around the snout and the tail tip."""
        d = np.gradient(p, axis=1)
        u = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-9)
        v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
        r = np.hypot(np.sum(a * v, axis=2), np.sum(b * v, axis=2))
        i = self.across
        half = r[:, i] + 2.5 * sigma
        xi = ACROSS[None, None, :] * half[..., None]  # (B, n_i, 7)
        q_across = p[:, i, None, :] + xi[..., None] * v[:, i, None, :]
        xa = (ALONG * sigma)[None, :, None]
        B = p.shape[0]
        return np.concatenate([q_across.reshape(B, -1, 2), p[:, :1] - xa * u[:, :1],
                               p[:, -1:] + xa * u[:, -1:]], axis=1)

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
        A = ACROSS[None, None, :, None]
        q_across = p[:, i, None, :] + (A * half[..., None, None]) * v[:, i, None, :]
        dq_across = dp[:, i, None] + A[..., None] * (dr[:, i, None, None, :] * v[:, i, None, :, None]
                                                      + half[..., None, None, None] * dv[:, i, None])
        xa = (ALONG * sigma)[None, :, None]
        q = np.concatenate([q_across.reshape(V, -1, 2), p[:, :1] - xa * u[:, :1],
                            p[:, -1:] + xa * u[:, -1:]], axis=1)
        dq = np.concatenate([dq_across.reshape((V, -1) + dp.shape[2:]),
                             dp[:, :1] - xa[..., None] * du[:, :1],
                             dp[:, -1:] + xa[..., None] * du[:, -1:]], axis=1)
        return q, dq

    def sample_positions(self, cam: Camera, x: np.ndarray, R_ref: np.ndarray, sigma: float) -> np.ndarray:
        """Sample positions (M,2) px of one camera at state x."""
        centre, lateral, dorsal = self.model.world_batch(x[None, :], R_ref)
        p, a, b = self.project_body(cam, centre, lateral, dorsal)
        return self.samples(p, a, b, sigma)[0]
