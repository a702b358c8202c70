"""Beam equations of motion in the non-inertial head frame (SPEC.md section 5).

    μ r̈       = ∂F/∂s + f + f_fict,        F = N t + Q n
    j (θ̈ + α) = ∂M/∂s + λ Q + m
    f_fict    = −μ [a₀ + α ẑ×r + 2 Ω ẑ×ṙ − Ω² r]

With t = (cos θ, sin θ), n = (−sin θ, cos θ) and κ = ∂θ/∂s, ∂t/∂s = κ n and ∂n/∂s = −κ t, so
the force balance split along t and n reads

    N' − κ Q + (f + f_fict − μ r̈)·t = 0
    Q' + κ N + (f + f_fict − μ r̈)·n = 0

which is linear in (N, Q, M). Rotating a station's two force residuals into (t, n) keeps their
length, so least squares on these components is least squares on the x-y components.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def cross_z(v: np.ndarray) -> np.ndarray:
    """ẑ × v for planar vectors v (..., 2)."""
    return np.stack([-v[..., 1], v[..., 0]], axis=-1)


@dataclass
class BeamFrames:
    """Everything the inverse model needs, for T frames at S stations (head frame, SI).

    s (S,) m; length m; mu (S,) kg/m; j (S,) kg m; r, rdot, rddot (T,S,2) head-frame position
    and its head-frame time derivatives; theta, thetaddot (T,S) rad, rad/s²; a0 (T,2) m/s²
    origin acceleration in head axes; omega, alpha (T,) rad/s, rad/s²; force (T,S,2) N/m and
    moment (T,S) N m/m fluid load in the head frame. Optional: kappa (T,S) 1/m (default: the
    s-derivative of a quintic spline through theta), stretch (T,S) λ (default 1).
    Single frames (no leading T axis) are promoted.
    """

    s: np.ndarray
    length: float
    mu: np.ndarray
    j: np.ndarray
    r: np.ndarray
    rdot: np.ndarray
    rddot: np.ndarray
    theta: np.ndarray
    thetaddot: np.ndarray
    a0: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    force: np.ndarray
    moment: np.ndarray
    kappa: np.ndarray | None = None
    stretch: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.s = np.asarray(self.s, dtype=float)
        S = self.s.size
        self.length = float(self.length)
        self.mu = np.broadcast_to(np.asarray(self.mu, dtype=float), (S,))
        self.j = np.broadcast_to(np.asarray(self.j, dtype=float), (S,))
        self.theta = np.atleast_2d(np.asarray(self.theta, dtype=float))
        T = self.theta.shape[0]
        for name in ("r", "rdot", "rddot", "force"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float).reshape(T, S, 2))
        for name in ("thetaddot", "moment"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float).reshape(T, S))
        self.a0 = np.asarray(self.a0, dtype=float).reshape(T, 2)
        self.omega = np.asarray(self.omega, dtype=float).reshape(T)
        self.alpha = np.asarray(self.alpha, dtype=float).reshape(T)
        if self.kappa is None:
            from scipy.interpolate import make_interp_spline
            self.kappa = make_interp_spline(self.s, self.theta, k=5, axis=1).derivative(1)(self.s)
        self.kappa = np.asarray(self.kappa, dtype=float).reshape(T, S)
        self.stretch = (np.ones((T, S)) if self.stretch is None
                        else np.broadcast_to(np.asarray(self.stretch, dtype=float), (T, S)))

    @property
    def n_frames(self) -> int:
        return self.theta.shape[0]


def fictitious_force(mu: np.ndarray, r: np.ndarray, rdot: np.ndarray, a0: np.ndarray,
                     omega: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """f_fict = −μ [a₀ + α ẑ×r + 2 Ω ẑ×ṙ − Ω² r] (N/m), (T,S,2).

    mu (S,); r, rdot (T,S,2); a0 (T,2); omega, alpha (T,).
    """
    om = np.asarray(omega)[:, None, None]
    al = np.asarray(alpha)[:, None, None]
    acc = np.asarray(a0)[:, None, :] + al * cross_z(r) + 2.0 * om * cross_z(rdot) - om**2 * r
    return -np.asarray(mu)[None, :, None] * acc


def tangent_normal(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent t = (cos θ, sin θ) and normal n = (−sin θ, cos θ), (..., 2) each."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


def known_loads(fr: BeamFrames) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Terms of the equations that do not involve N, Q, M.

    Returns (g_t, g_n, g_m, magnitude): g = f + f_fict − μ r̈ along t and n (T,S) N/m,
    g_m = m − j (θ̈ + α) (T,S) N, and the station-wise sum of the absolute force terms
    |f| + |f_fict| + |μ r̈| (T,S) N/m used for normalisation.
    """
    ff = fictitious_force(fr.mu, fr.r, fr.rdot, fr.a0, fr.omega, fr.alpha)
    inertia = fr.mu[None, :, None] * fr.rddot
    g = fr.force + ff - inertia
    t, n = tangent_normal(fr.theta)
    g_t = np.einsum("tsk,tsk->ts", g, t)
    g_n = np.einsum("tsk,tsk->ts", g, n)
    g_m = fr.moment - fr.j[None, :] * (fr.thetaddot + fr.alpha[:, None])
    mag = (np.linalg.norm(fr.force, axis=-1) + np.linalg.norm(ff, axis=-1)
           + np.linalg.norm(inertia, axis=-1))
    return g_t, g_n, g_m, mag


def residuals(fr: BeamFrames, N: np.ndarray, Q: np.ndarray, M: np.ndarray,
              dN: np.ndarray, dQ: np.ndarray, dM: np.ndarray) -> np.ndarray:
    """Residuals of the three equations, (T,S,3): force along t, along n (N/m), moment (N).

    N, Q, M (T,S) and their s-derivatives dN, dQ, dM (T,S) at the stations.
    """
    g_t, g_n, g_m, _ = known_loads(fr)
    k = fr.kappa
    return np.stack([dN - k * Q + g_t, dQ + k * N + g_n, dM + fr.stretch * Q + g_m], axis=-1)
