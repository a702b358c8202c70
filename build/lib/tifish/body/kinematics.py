"""Body kinematics at any time inside a sequence: quintic splines of the sampled data.

`BodyKinematics(seq)` fits quintic interpolating splines (not-a-knot ends) in time to the
sampled curvature of every station, to the snout position and to the head quaternion
components; every derived quantity comes from those splines analytically:

- head frame: position p, rotation R (the spline quaternion, normalised), its angular velocity
  ω = 2 vec(q̂* ⊗ dq̂/dt) and acceleration α = 2 vec(q̂* ⊗ d²q̂/dt²) in head axes, and the origin
  acceleration a₀ = Rᵀ p̈ in head axes;
- head-frame centreline θ, r and their head-frame time derivatives from κ, κ̇, κ̈ through
  `centreline_from_curvature` (inextensible at every time, not only at the samples);
- world centreline X = p + R r, V = ṗ + R(ω×r + ṙ), A = p̈ + R(α×r + ω×(ω×r) + 2ω×ṙ + r̈);
- centre of mass and angular momentum from lumped station masses (`station_weights`).

Quintic spline interpolation errors scale as Δt⁶ for values, Δt⁵ for velocities and Δt⁴ for
accelerations (validated by `tifish validate kinematics`). All methods accept a float time
(shapes as documented) or an array (T,) (a leading T axis is added).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

from tifish.body.centreline import (centreline_from_curvature, quat_conjugate,
                                    quat_continuous, quat_multiply, quat_to_matrix)
from tifish.body.morphology import Morphology

_GAUSS_XI, _GAUSS_W = np.polynomial.legendre.leggauss(4)


def station_weights(s: np.ndarray, density_per_length, length: float,
                    breakpoints: np.ndarray | None = None) -> np.ndarray:
    """Lumped per-station integrals W_i = ∫₀^ℓ q(s) φ_i(s) ds of a per-length quantity q.

    φ_i are the piecewise-linear hat functions of the stations (constant beyond the end
    stations, so the whole body [0, ℓ] is counted), hence Σ_i W_i f_i = ∫ q f ds exactly for
    any f linear between stations. q is a callable of s (m), e.g. `Morphology.mass_per_length`;
    it is integrated by 4-point Gauss on every interval between the stations and
    ``breakpoints`` (the stations of its table: exact for the piecewise-quadratic ρπwh/4 of
    linear width/height tables). s: (S,) stations (m). Returns (S,), units of q times m.
    """
    s = np.asarray(s, dtype=float)
    brk = [s, [0.0, length]]
    if breakpoints is not None:
        brk.append(np.asarray(breakpoints, dtype=float))
    b = np.unique(np.clip(np.concatenate(brk), 0.0, length))
    a, c = b[:-1], b[1:]
    nodes = (0.5 * (a + c))[:, None] + (0.5 * (c - a))[:, None] * _GAUSS_XI[None, :]
    wq = (0.5 * (c - a))[:, None] * _GAUSS_W[None, :]
    nodes, wq = nodes.ravel(), wq.ravel()
    val = np.asarray(density_per_length(nodes), dtype=float) * wq
    W = np.zeros(s.shape[0])
    if s.shape[0] == 1:
        W[0] = val.sum()
        return W
    k = np.clip(np.searchsorted(s, nodes, side="right") - 1, 0, s.shape[0] - 2)
    lam = np.clip((nodes - s[k]) / (s[k + 1] - s[k]), 0.0, 1.0)
    np.add.at(W, k, val * (1.0 - lam))
    np.add.at(W, k + 1, val * lam)
    return W


@dataclass
class HeadFrame:
    """Head frame at one time (shapes shown) or at T times (a leading T axis).

    position (3,) m world; rotation (3,3) head -> world; velocity (3,) m/s and acceleration
    (3,) m/s² of the origin in world axes; a0 (3,) origin acceleration in head axes; omega
    (3,) rad/s and alpha (3,) rad/s² angular velocity/acceleration in head axes (z is the
    planar Ω, α of SPEC.md section 5); quaternion (4,) head -> world.
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    a0: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    quaternion: np.ndarray


def _quat_derivatives(q, dq, ddq):
    """Normalised quaternion q̂ = q/|q| and its first two time derivatives."""
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    qd = np.sum(q * dq, axis=-1, keepdims=True)
    n1 = qd / n
    n2 = (np.sum(dq * dq, axis=-1, keepdims=True) + np.sum(q * ddq, axis=-1, keepdims=True)) / n \
        - qd * qd / n ** 3
    qh = q / n
    qh1 = dq / n - q * n1 / n ** 2
    qh2 = ddq / n - 2 * dq * n1 / n ** 2 - q * n2 / n ** 2 + 2 * q * n1 * n1 / n ** 3
    return qh, qh1, qh2


class BodyKinematics:
    """Positions, velocities and accelerations of the body of a `Sequence` at any time.

    seq: a `tifish.io.sequence.Sequence` (or any object with its fields). Times must lie in
    [seq.time[0], seq.time[-1]] (a ValueError otherwise); at least 6 frames are needed for
    quintic splines.
    """

    def __init__(self, seq):
        self.seq = seq
        self.time = np.asarray(seq.time, dtype=float)
        if self.time.shape[0] < 6:
            raise ValueError(f"quintic splines need at least 6 frames, got {self.time.shape[0]}")
        self.s = np.asarray(seq.s, dtype=float)
        self.length = float(seq.length)
        self.morphology: Morphology = seq.morphology
        self.t_start, self.t_end = float(self.time[0]), float(self.time[-1])
        self._kappa = make_interp_spline(self.time, np.asarray(seq.curvature, dtype=float), k=5)
        self._pos = make_interp_spline(self.time, np.asarray(seq.head_position, dtype=float), k=5)
        self._quat = make_interp_spline(self.time, quat_continuous(seq.head_rotation), k=5)
        #: (S,) lumped station masses (kg) and rotational inertias ∫ρI φ_i ds (kg m²).
        self.mass_weights = station_weights(self.s, self.morphology.mass_per_length, self.length,
                                            self.morphology.s)
        self.inertia_weights = station_weights(self.s, self.morphology.rotational_inertia,
                                               self.length, self.morphology.s)
        self.mass = float(self.mass_weights.sum())

    # ------------------------------------------------------------------ helpers
    def _times(self, t):
        ta = np.asarray(t, dtype=float)
        span = self.t_end - self.t_start
        tol = 1e-9 * span
        if np.any(ta < self.t_start - tol) or np.any(ta > self.t_end + tol):
            raise ValueError(f"time outside the sequence [{self.t_start:g}, {self.t_end:g}] s")
        return np.clip(ta, self.t_start, self.t_end)

    def curvature(self, t, deriv: int = 0) -> np.ndarray:
        """κ (1/m) or its deriv-th time derivative at the stations: (S,) or (T,S)."""
        return self._kappa(self._times(t), nu=deriv)

    def _centreline(self, t, order: int):
        ta = self._times(t)
        k = [self._kappa(ta, nu=d) for d in range(order + 1)]
        return centreline_from_curvature(self.s, *k)

    def theta(self, t, deriv: int = 0) -> np.ndarray:
        """Tangent angle θ (rad) in the head frame, or its time derivative: (S,) or (T,S)."""
        _check_deriv(deriv)
        c = self._centreline(t, deriv)
        return (c.theta, c.theta_dot, c.theta_ddot)[deriv]

    def centreline_head(self, t, deriv: int = 0) -> np.ndarray:
        """Head-frame centreline r (m), or ṙ, r̈ taken in the head frame: (S,2) or (T,S,2)."""
        _check_deriv(deriv)
        c = self._centreline(t, deriv)
        return (c.r, c.r_dot, c.r_ddot)[deriv]

    def head_frame(self, t) -> HeadFrame:
        """The head frame's pose and motion at t (see `HeadFrame`)."""
        ta = self._times(t)
        p = self._pos(ta)
        v = self._pos(ta, nu=1)
        a = self._pos(ta, nu=2)
        qh, qh1, qh2 = _quat_derivatives(self._quat(ta), self._quat(ta, nu=1), self._quat(ta, nu=2))
        conj = quat_conjugate(qh)
        omega = 2.0 * quat_multiply(conj, qh1)[..., 1:]
        alpha = 2.0 * quat_multiply(conj, qh2)[..., 1:]
        R = quat_to_matrix(qh)
        a0 = np.einsum("...ji,...j->...i", R, a)
        return HeadFrame(position=p, rotation=R, velocity=v, acceleration=a, a0=a0,
                         omega=omega, alpha=alpha, quaternion=qh)

    def centreline_world(self, t, deriv: int = 0) -> np.ndarray:
        """World-frame centreline position, velocity or acceleration: (S,3) or (T,S,3)."""
        _check_deriv(deriv)
        X, V, A = self._world(t, deriv)
        return (X, V, A)[deriv]

    def _world(self, t, order: int):
        """World position and (up to ``order``) velocity and acceleration of the stations."""
        c = self._centreline(t, order)
        hf = self.head_frame(t)
        r = _pad3(c.r)
        R = hf.rotation
        X = hf.position[..., None, :] + _rot(R, r)
        V = A = None
        if order >= 1:
            w = np.broadcast_to(hf.omega[..., None, :], r.shape)
            rd = _pad3(c.r_dot)
            V = hf.velocity[..., None, :] + _rot(R, np.cross(w, r) + rd)
        if order >= 2:
            al = np.broadcast_to(hf.alpha[..., None, :], r.shape)
            rdd = _pad3(c.r_ddot)
            rel = np.cross(al, r) + np.cross(w, np.cross(w, r)) + 2 * np.cross(w, rd) + rdd
            A = hf.acceleration[..., None, :] + _rot(R, rel)
        return X, V, A

    def com_position(self, t) -> np.ndarray:
        """World centre of mass (m): (3,) or (T,3)."""
        X, _, _ = self._world(t, 0)
        return np.einsum("s,...si->...i", self.mass_weights, X) / self.mass

    def com_velocity(self, t) -> np.ndarray:
        """World centre-of-mass velocity (m/s): (3,) or (T,3)."""
        _, V, _ = self._world(t, 1)
        return np.einsum("s,...si->...i", self.mass_weights, V) / self.mass

    def com_acceleration(self, t) -> np.ndarray:
        """World centre-of-mass acceleration (m/s²): (3,) or (T,3)."""
        _, _, A = self._world(t, 2)
        return np.einsum("s,...si->...i", self.mass_weights, A) / self.mass

    def angular_momentum(self, t, sections: bool = True) -> np.ndarray:
        """World angular momentum about the centre of mass (kg m²/s): (3,) or (T,3).

        Σ_i m_i (X_i − X_c) × (V_i − V_c) over the lumped station masses, plus (sections=True)
        each section's own spin about the head z axis, Σ_i J_i (Ω + θ̇_i) ẑ (world), with
        J_i = ∫ρI φ_i ds.
        """
        X, V, _ = self._world(t, 1)
        m = self.mass_weights
        Xc = np.einsum("s,...si->...i", m, X) / self.mass
        Vc = np.einsum("s,...si->...i", m, V) / self.mass
        L = np.einsum("s,...si->...i", m,
                      np.cross(X - Xc[..., None, :], V - Vc[..., None, :]))
        if sections:
            # Section spin about its dorsoventral axis (the head z axis: planar bending), J_i the
            # lumped ∫ρI φ_i ds; spin about the other section axes is not modelled.
            hf = self.head_frame(t)
            J = self.inertia_weights
            spin_z = hf.omega[..., 2] * J.sum() + np.einsum("s,...s->...", J, self.theta(t, 1))
            L = L + hf.rotation[..., :, 2] * spin_z[..., None]
        return L


def _check_deriv(deriv: int) -> None:
    if deriv not in (0, 1, 2):
        raise ValueError(f"deriv must be 0, 1 or 2, got {deriv!r}")


def _pad3(r2: np.ndarray) -> np.ndarray:
    return np.concatenate([r2, np.zeros(r2.shape[:-1] + (1,))], axis=-1)


def _rot(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., S, 3) vectors by (..., 3, 3) matrices."""
    return np.einsum("...ij,...sj->...si", R, v)
