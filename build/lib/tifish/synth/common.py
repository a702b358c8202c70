"""Shared pieces of the synthetic swimmers: smooth ramps, inertial recoil, sequence assembly.

Inertial recoil. A free body in still water (no fluid impulse assumed) cannot change its
angular momentum about its centre of mass. For a planar body with head yaw ψ, head-frame
centreline r(s, t), lumped station masses m_i and section rotational inertias J_i (`station_weights`
of ρA and ρI), the angular momentum about the centre of mass is

    L = ψ̇ [Σ m_i |r_i − r_c|² + Σ J_i] + Σ m_i (r_i − r_c) × ṙ_i + Σ J_i θ̇_i,

(r_c = Σ m_i r_i / m; the cross product is the planar x ẏ − y ẋ). L = 0 gives ψ̇ as a function of
the shape alone, so ψ(t) = ψ₀ + ∫ ψ̇ dt is a quadrature: Gauss-Legendre with 8 nodes on every
sample interval (error far below rounding for smooth wave kinematics). The sections' own spin
J_i (ψ̇ + θ̇_i) is included unless ``sections=False``. The snout then follows from the prescribed
centre of mass X_c(t): p = X_c − R(ψ) r_c. The same lumped weights are used by
`BodyKinematics`, so the recomputed L is zero up to the spline interpolation of the samples.
"""
from __future__ import annotations

import json

import numpy as np

from tifish.body.centreline import centreline_from_curvature, quat_from_yaw
from tifish.body.kinematics import station_weights
from tifish.body.morphology import Morphology

_XI, _WG = np.polynomial.legendre.leggauss(8)


def smoothstep(x: np.ndarray | float, deriv: int = 0) -> np.ndarray:
    """C² ramp 10x³ − 15x⁴ + 6x⁵ from 0 (x ≤ 0) to 1 (x ≥ 1), or its x-derivatives (deriv 1, 2),
    or (deriv = −1) its integral from 0 to x (x for large x minus 1/2)."""
    x = np.asarray(x, dtype=float)
    xc = np.clip(x, 0.0, 1.0)
    if deriv == 0:
        return xc ** 3 * (10 - 15 * xc + 6 * xc * xc)
    if deriv == 1:
        return np.where((x > 0) & (x < 1), 30 * xc ** 2 * (1 - xc) ** 2, 0.0)
    if deriv == 2:
        return np.where((x > 0) & (x < 1), 60 * xc * (1 - xc) * (1 - 2 * xc), 0.0)
    if deriv == -1:
        inner = xc ** 4 * (2.5 - 3 * xc + xc * xc)
        return inner + np.maximum(x - 1.0, 0.0)
    raise ValueError(f"deriv must be -1, 0, 1 or 2, got {deriv}")


def recoil_yaw(s: np.ndarray, morphology: Morphology, length: float, time: np.ndarray,
               kappa, sections: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Head yaw ψ(t) − ψ(t₀) (rad) and ψ̇ (rad/s) at ``time`` (T,) from zero angular momentum.

    kappa: callable t (N,) -> (κ, κ̇) each (N, S) in 1/m and 1/(m s) at the stations s (S,) m.
    sections: include the sections' rotational inertia ρI (see the module docstring).
    """
    time = np.asarray(time, dtype=float)
    m = station_weights(s, morphology.mass_per_length, length, morphology.s)
    J = station_weights(s, morphology.rotational_inertia, length, morphology.s) if sections \
        else np.zeros_like(m)
    h = np.diff(time)
    nodes = (time[:-1, None] + 0.5 * h[:, None] * (1.0 + _XI[None, :])).ravel()
    rate_nodes = yaw_rate(s, m, J, nodes, kappa)
    inc = np.sum(rate_nodes.reshape(-1, _XI.size) * (0.5 * h[:, None] * _WG[None, :]), axis=1)
    psi = np.concatenate([[0.0], np.cumsum(inc)])
    return psi, yaw_rate(s, m, J, time, kappa)


def yaw_rate(s: np.ndarray, m: np.ndarray, J: np.ndarray, t: np.ndarray, kappa) -> np.ndarray:
    """ψ̇ (rad/s) at times t (N,) that makes the angular momentum about the centre of mass zero.

    m, J: (S,) lumped station masses (kg) and section inertias (kg m²). kappa: as `recoil_yaw`.
    """
    k, kd = kappa(np.asarray(t, dtype=float))
    c = centreline_from_curvature(s, k, kd)
    M = m.sum()
    rc = np.einsum("s,nsi->ni", m, c.r) / M
    d = c.r - rc[:, None, :]
    inertia = np.einsum("s,ns->n", m, np.sum(d * d, axis=-1)) + J.sum()
    h = np.einsum("s,ns->n", m, d[..., 0] * c.r_dot[..., 1] - d[..., 1] * c.r_dot[..., 0]) \
        + np.einsum("s,ns->n", J, c.theta_dot)
    return -h / inertia


def head_pose_from_com(s: np.ndarray, morphology: Morphology, length: float, curvature: np.ndarray,
                       yaw: np.ndarray, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Snout positions (T,3) m and head quaternions (T,4) placing the centre of mass at ``com``.

    curvature: (T,S) 1/m at the stations s. yaw: (T,) rad. com: (T,3) world centre of mass, m.
    """
    m = station_weights(s, morphology.mass_per_length, length, morphology.s)
    r = centreline_from_curvature(s, curvature).r
    rc = np.einsum("s,tsi->ti", m, r) / m.sum()
    c, sn = np.cos(yaw), np.sin(yaw)
    rc_world = np.stack([c * rc[:, 0] - sn * rc[:, 1], sn * rc[:, 0] + c * rc[:, 1],
                         np.zeros_like(yaw)], axis=-1)
    return np.asarray(com, dtype=float) - rc_world, quat_from_yaw(yaw)


def straight_sequence(name: str, params: dict, s: np.ndarray, morphology: Morphology,
                      length: float, time: np.ndarray, curvature: np.ndarray, yaw: np.ndarray,
                      start, travelled: np.ndarray, heading: float, age_dpf: float, fps: float):
    """The Sequence of a synthetic swimmer whose centre of mass moves straight from ``start``
    (3,) m by ``travelled`` (T,) m along ``heading`` (rad), with curvature (T,S) and yaw (T,)."""
    from tifish.io.sequence import Sequence

    direction = np.array([np.cos(heading), np.sin(heading), 0.0])
    com = np.asarray(start, dtype=float)[None, :] + travelled[:, None] * direction[None, :]
    position, rotation = head_pose_from_com(s, morphology, length, curvature, yaw, com)
    return Sequence(time=time, head_position=position, head_rotation=rotation, s=s,
                    curvature=curvature, length=length, morphology=morphology,
                    age_dpf=float(age_dpf), fps=float(fps), source=source_string(name, params))


def sample_times(duration: float, fps: float) -> np.ndarray:
    """Frame times 0, 1/fps, ... covering ``duration`` (s), both ends included (s)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be positive, got {fps!r}")
    if not (np.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be positive, got {duration!r}")
    n = int(round(duration * fps))
    return np.arange(n + 1) / float(fps)


def source_string(name: str, params: dict) -> str:
    """The `source` attribute of a synthetic sequence: generator name and its options (JSON)."""
    clean = {k: (list(v) if isinstance(v, tuple) else v) for k, v in params.items()}
    return f"tifish.synth.{name} " + json.dumps(clean, sort_keys=True)
