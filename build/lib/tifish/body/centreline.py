"""Centreline from curvature (SPEC.md section 2) and head <-> world frame transforms.

The centreline in the head frame follows from the curvature κ(s):
θ(s) = ∫₀ˢ κ ds', x(s) = ∫₀ˢ cos θ ds', y(s) = ∫₀ˢ sin θ ds' (inextensible, snout at the
origin, θ(0) = 0 along the head's x axis).

Discretisation: κ is taken piecewise linear between the stations, so θ is piecewise quadratic
and the trapezoidal rule gives it exactly. cos θ and sin θ are integrated over each segment by
Gauss-Legendre quadrature on sub-intervals small enough that θ changes by at most 0.25 rad in
each; the quadrature error is then below 1e-15 ℓ, so a constant curvature reproduces the exact
circular arc to rounding. Time derivatives follow by differentiating under the integral:
θ̇ = ∫ κ̇, ṙ = ∫ θ̇ (−sin θ, cos θ), r̈ = ∫ θ̈ (−sin θ, cos θ) − θ̇² (cos θ, sin θ); the same
quadrature is used, so derivatives are consistent with the positions.

Quaternions are (w, x, y, z), unit, and rotate head-frame vectors into the world frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_GAUSS_N = 6
_XI, _WG = np.polynomial.legendre.leggauss(_GAUSS_N)
_MAX_DTHETA = 0.25  # rad per quadrature sub-interval


@dataclass
class Centreline:
    """Head-frame centreline at the stations and its time derivatives (None if not asked).

    theta: (..., S) rad. r: (..., S, 2) m. theta_dot, theta_ddot: (..., S) rad/s, rad/s².
    r_dot, r_ddot: (..., S, 2) m/s, m/s² (derivatives taken in the head frame).
    """

    theta: np.ndarray
    r: np.ndarray
    theta_dot: np.ndarray | None = None
    r_dot: np.ndarray | None = None
    theta_ddot: np.ndarray | None = None
    r_ddot: np.ndarray | None = None


def theta_from_curvature(s: np.ndarray, curvature: np.ndarray) -> np.ndarray:
    """Tangent angle θ(s) = ∫₀ˢ κ (rad), exact for κ piecewise linear in s.

    s: (S,) m, increasing, s[0] is where θ = 0 (the snout). curvature: (..., S) 1/m.
    """
    s = np.asarray(s, dtype=float)
    k = np.asarray(curvature, dtype=float)
    ds = np.diff(s)
    inc = 0.5 * (k[..., 1:] + k[..., :-1]) * ds
    out = np.zeros(k.shape)
    out[..., 1:] = np.cumsum(inc, axis=-1)
    return out


def _segment_theta(k0, k1, th0, ds, u):
    """θ at offsets u (..., n, G) into segments with end curvatures k0, k1 (..., n, 1)."""
    return th0 + k0 * u + (k1 - k0) * u * u / (2.0 * ds)


def centreline_from_curvature(s: np.ndarray, curvature: np.ndarray,
                              curvature_dot: np.ndarray | None = None,
                              curvature_ddot: np.ndarray | None = None) -> Centreline:
    """Head-frame centreline from curvature, with time derivatives if κ̇ (and κ̈) are given.

    s: (S,) stations (m), s[0] at the snout. curvature, curvature_dot, curvature_ddot:
    (..., S) κ (1/m), ∂κ/∂t (1/(m s)), ∂²κ/∂t² (1/(m s²)). Leading axes (e.g. time) broadcast.
    Returns a `Centreline`; positions are relative to the point s[0] (the snout when s[0] = 0).
    """
    s = np.asarray(s, dtype=float)
    k = np.asarray(curvature, dtype=float)
    want1 = curvature_dot is not None
    want2 = curvature_ddot is not None
    if want2 and not want1:
        raise ValueError("curvature_ddot needs curvature_dot")
    S = s.shape[0]
    lead = k.shape[:-1]
    theta = theta_from_curvature(s, k)
    out = Centreline(theta=theta, r=np.zeros(lead + (S, 2)))
    kd = np.asarray(curvature_dot, dtype=float) if want1 else None
    kdd = np.asarray(curvature_ddot, dtype=float) if want2 else None
    if want1:
        kd = np.broadcast_to(kd, k.shape)
        out.theta_dot = theta_from_curvature(s, kd)
        out.r_dot = np.zeros(lead + (S, 2))
    if want2:
        kdd = np.broadcast_to(kdd, k.shape)
        out.theta_ddot = theta_from_curvature(s, kdd)
        out.r_ddot = np.zeros(lead + (S, 2))
    if S < 2:
        return out
    ds = np.diff(s)
    # Sub-intervals per segment: enough that θ moves ≤ 0.25 rad in each (one count for all).
    dth = np.max(np.maximum(np.abs(k[..., 1:]), np.abs(k[..., :-1])) * ds, initial=0.0)
    nsub = max(1, int(np.ceil(dth / _MAX_DTHETA)))
    # Quadrature nodes (S-1, Q) as offsets u from each segment start, and weights.
    a = (np.arange(nsub)[:, None] + 0.5 * (1.0 + _XI[None, :])) / nsub  # (nsub, G) in [0,1]
    frac = a.reshape(-1)
    wq = np.tile(_WG / (2.0 * nsub), nsub)
    u = ds[:, None] * frac[None, :]
    w = ds[:, None] * wq[None, :]

    def seg(field, integral):
        return (field[..., :-1, None], field[..., 1:, None], integral[..., :-1, None])

    k0, k1, t0 = seg(k, theta)
    th = _segment_theta(k0, k1, t0, ds[:, None], u)
    c, sn = np.cos(th), np.sin(th)

    def accumulate(fx, fy, target):
        target[..., 1:, 0] = np.cumsum(np.sum(fx * w, axis=-1), axis=-1)
        target[..., 1:, 1] = np.cumsum(np.sum(fy * w, axis=-1), axis=-1)

    accumulate(c, sn, out.r)
    if want1:
        d0, d1, dt0 = seg(kd, out.theta_dot)
        thd = _segment_theta(d0, d1, dt0, ds[:, None], u)
        accumulate(-thd * sn, thd * c, out.r_dot)
    if want2:
        e0, e1, et0 = seg(kdd, out.theta_ddot)
        thdd = _segment_theta(e0, e1, et0, ds[:, None], u)
        accumulate(-thdd * sn - thd * thd * c, thdd * c - thd * thd * sn, out.r_ddot)
    return out


# ---------------------------------------------------------------- quaternions and frames

def quat_normalise(q: np.ndarray) -> np.ndarray:
    """q / |q| for (..., 4) quaternions."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p ⊗ q of (..., 4) quaternions (w, x, y, z)."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    pw, pv = p[..., :1], p[..., 1:]
    qw, qv = q[..., :1], q[..., 1:]
    w = pw * qw - np.sum(pv * qv, axis=-1, keepdims=True)
    v = pw * qv + qw * pv + np.cross(pv, qv)
    return np.concatenate([w, v], axis=-1)


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (w, −x, −y, −z); the inverse of a unit quaternion."""
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices (head -> world)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = np.moveaxis(q, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quat_from_yaw(yaw: np.ndarray | float) -> np.ndarray:
    """Rotation by ``yaw`` (rad) about +z: (..., 4) quaternions (cos ψ/2, 0, 0, sin ψ/2)."""
    yaw = np.asarray(yaw, dtype=float)
    q = np.zeros(yaw.shape + (4,))
    q[..., 0] = np.cos(yaw / 2)
    q[..., 3] = np.sin(yaw / 2)
    return q


def yaw_from_quat(q: np.ndarray) -> np.ndarray:
    """Heading angle (rad, in (−π, π]) of the head x axis projected on the world x-y plane."""
    R = quat_to_matrix(q)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def quat_continuous(q: np.ndarray) -> np.ndarray:
    """(T, 4) quaternions with signs flipped so neighbours have q_i · q_(i+1) ≥ 0 (same rotations)."""
    q = np.array(q, dtype=float)
    if q.shape[0] > 1:
        flips = np.concatenate([[1.0], np.sign(np.sum(q[1:] * q[:-1], axis=-1))])
        flips[flips == 0] = 1.0
        q *= np.cumprod(flips)[:, None]
    return q


def head_to_world(points: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """World coordinates of head-frame points.

    points: (..., N, 3) or (..., N, 2) (z = 0) head-frame, m. position: (..., 3) snout in the
    world (m). rotation: (..., 4) quaternion head -> world. Returns (..., N, 3) m.
    """
    p = np.asarray(points, dtype=float)
    if p.shape[-1] == 2:
        p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
    R = quat_to_matrix(rotation)
    return np.einsum("...ij,...nj->...ni", R, p) + np.asarray(position, dtype=float)[..., None, :]


def world_to_head(points: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Head-frame coordinates (..., N, 3) of world points (..., N, 3); inverse of `head_to_world`."""
    p = np.asarray(points, dtype=float) - np.asarray(position, dtype=float)[..., None, :]
    R = quat_to_matrix(rotation)
    return np.einsum("...ji,...nj->...ni", R, p)
