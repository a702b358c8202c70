"""The tracker's body model: a few numbers -> the larva's centreline and cross-sections in 3D.

State (dimensionless, so one optimiser step size suits every entry):
``x = [head position / ℓ (3), rotation vector (3, rad, head axes, relative to a reference
rotation), κ ℓ at n_control control points (n)]``. The curvature along the body is zero on the
stiff head (s < ``stiff_head`` ℓ: the neurocranium does not bend, which is what the head frame
of SPEC.md rests on) and at the free tail tip (no bending moment at a free end, so no
curvature of a passive tip; ``free_tip=True`` lifts this); in between it is the natural cubic
spline through the control values at uniformly spaced arc lengths, evaluated at the model's
stations. Fixing the two ends matters: the snout and tip curvature are otherwise poorly
observed (a short, blunt head; a tail thinner than a pixel) and would be noise; between stations it is taken piecewise linear, the convention of
`tifish.body.centreline` (so a sequence written from these stations reproduces the model's
centreline exactly). θ is then exact, and the positions use 3-point Gauss-Legendre quadrature
per segment, all as fixed linear maps of the control values: one evaluation is a few small
matrix products, cheap enough for the hundreds of evaluations a video needs per second.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from tifish.body.morphology import Morphology

_XI, _WG = np.polynomial.legendre.leggauss(3)


def rotvec_to_matrix(v: np.ndarray) -> np.ndarray:
    """Rodrigues: rotation vector (3,) rad -> (3,3) matrix."""
    v = np.asarray(v, dtype=float)
    a = float(np.sqrt(v @ v))
    Kx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    if a < 1e-8:
        return np.eye(3) + Kx + 0.5 * Kx @ Kx
    return np.eye(3) + (np.sin(a) / a) * Kx + ((1.0 - np.cos(a)) / (a * a)) * Kx @ Kx


def rotvec_to_matrix_batch(v: np.ndarray) -> np.ndarray:
    """Rodrigues for a batch: rotation vectors (B,3) rad -> (B,3,3) matrices."""
    v = np.asarray(v, dtype=float)
    a = np.sqrt(np.sum(v * v, axis=1))
    Kx = np.zeros(v.shape[:1] + (3, 3))
    Kx[:, 0, 1], Kx[:, 0, 2] = -v[:, 2], v[:, 1]
    Kx[:, 1, 0], Kx[:, 1, 2] = v[:, 2], -v[:, 0]
    Kx[:, 2, 0], Kx[:, 2, 1] = -v[:, 1], v[:, 0]
    small = a < 1e-6
    a_safe = np.where(small, 1.0, a)
    s1 = np.where(small, 1.0 - a * a / 6.0, np.sin(a_safe) / a_safe)
    s2 = np.where(small, 0.5 - a * a / 24.0, (1.0 - np.cos(a_safe)) / (a_safe * a_safe))
    return np.eye(3) + s1[:, None, None] * Kx + s2[:, None, None] * (Kx @ Kx)


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """(3,3) rotation matrix -> rotation vector (3,) rad (angle in [0, π])."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(R).as_rotvec()


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions (w, x, y, z), w ≥ 0."""
    from scipy.spatial.transform import Rotation
    q = Rotation.from_matrix(np.asarray(R)).as_quat(scalar_first=True)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


class BodyModel:
    """Centreline and cross-sections of a larva of given morphology as a function of the state.

    morphology, length: the body (m). n_stations: stations from snout to tail tip where the
    centreline is evaluated (and written to seq.h5). n_control: curvature control points.
    """

    def __init__(self, morphology: Morphology, length: float, n_stations: int = 41,
                 n_control: int = 6, stiff_head: float = 0.1, free_tip: bool = False):
        self.morphology = morphology
        self.length = float(length)
        self.n_control = int(n_control)
        self.stiff_head = float(stiff_head)
        self.free_tip = bool(free_tip)
        L = self.length
        self.s = np.linspace(0.0, L, int(n_stations))
        self.width = morphology.width_at(self.s)
        self.height = morphology.height_at(self.s)
        n_knots = self.n_control + (1 if self.free_tip else 2)
        self.s_knots = np.linspace(self.stiff_head * L, L, n_knots)
        self.s_control = self.s_knots[1:1 + self.n_control]
        self.B = self.basis(self.s)  # (N, n): κ(stations) = B c
        ds = np.diff(self.s)
        self.ds = ds
        # θ at stations: trapezoidal (exact for piecewise-linear κ); θ at Gauss nodes inside
        # each segment: θ0 + κ0 u + (κ1 − κ0) u² / (2 ds).
        inc = 0.5 * (self.B[1:] + self.B[:-1]) * ds[:, None]
        self.Theta = np.vstack([np.zeros((1, self.n_control)), np.cumsum(inc, axis=0)])
        u = 0.5 * (1.0 + _XI)[None, :] * ds[:, None]  # (N-1, 3)
        B0, B1, T0 = self.B[:-1, None, :], self.B[1:, None, :], self.Theta[:-1, None, :]
        self.Theta_gauss = (T0 + B0 * u[..., None]
                            + (B1 - B0) * (u * u / (2.0 * ds[:, None]))[..., None])  # (N-1,3,n)
        self.w_gauss = 0.5 * _WG[None, :] * ds[:, None]  # (N-1, 3)
        self.n_state = 6 + self.n_control

    # ------------------------------------------------------------------ state <-> pose
    def split(self, x: np.ndarray, R_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """State -> (head position (3,) m, rotation head->world (3,3), control curvatures (n,) 1/m)."""
        L = self.length
        return x[:3] * L, R_ref @ rotvec_to_matrix(x[3:6]), x[6:] / L

    def state(self, position: np.ndarray, rotation: np.ndarray, control: np.ndarray,
              R_ref: np.ndarray) -> np.ndarray:
        """Inverse of `split` for rotation = R_ref @ exp(rotvec)."""
        L = self.length
        v = matrix_to_rotvec(R_ref.T @ rotation)
        return np.concatenate([np.asarray(position) / L, v, np.asarray(control) * L])

    def curvature(self, control: np.ndarray) -> np.ndarray:
        """κ at the stations (N,) 1/m from control values (n,) 1/m."""
        return self.B @ control

    def control_from_curvature(self, s: np.ndarray, curvature: np.ndarray) -> np.ndarray:
        """Least-squares control values (n,) 1/m whose spline best matches κ(s) (e.g. a truth)."""
        return np.linalg.lstsq(self.basis(s), curvature, rcond=None)[0]

    def basis(self, s: np.ndarray) -> np.ndarray:
        """(len(s), n) matrix mapping control values to κ at arc lengths s (m). The natural
        cubic spline is linear in its data, so its columns are the splines through unit values
        at one control point (zero at the head knot and, unless free_tip, at the tip)."""
        s = np.asarray(s, dtype=float)
        n = self.n_control
        data = np.zeros((self.s_knots.size, n))
        data[1:1 + n] = np.eye(n)
        out = CubicSpline(self.s_knots, data, bc_type="natural")(np.clip(s, self.s_knots[0], self.length))
        out[s < self.s_knots[0]] = 0.0
        return out

    def head_frame(self, control: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Head-frame centreline (N,2) m and tangent angle θ (N,) rad from control values."""
        theta = self.Theta @ control
        tg = self.Theta_gauss @ control  # (N-1, 3)
        dx = np.sum(np.cos(tg) * self.w_gauss, axis=1)
        dy = np.sum(np.sin(tg) * self.w_gauss, axis=1)
        r = np.zeros((self.s.size, 2))
        r[1:, 0] = np.cumsum(dx)
        r[1:, 1] = np.cumsum(dy)
        return r, theta

    def world_batch(self, x: np.ndarray, R_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Batched `split` + `world`: states (B, n_state) -> centrelines (B,N,3) m, lateral
        normals (B,N,3), dorsal axes (B,3)."""
        L = self.length
        R = R_ref @ rotvec_to_matrix_batch(x[:, 3:6])  # (B,3,3)
        c = x[:, 6:] / L
        theta = c @ self.Theta.T  # (B,N)
        tg = np.einsum("gjn,bn->bgj", self.Theta_gauss, c)  # (B,N-1,3)
        r = np.zeros(theta.shape + (2,))
        r[:, 1:, 0] = np.cumsum(np.sum(np.cos(tg) * self.w_gauss, axis=2), axis=1)
        r[:, 1:, 1] = np.cumsum(np.sum(np.sin(tg) * self.w_gauss, axis=2), axis=1)
        ex, ey = R[:, None, :, 0], R[:, None, :, 1]  # (B,1,3)
        centre = x[:, None, :3] * L + r[..., :1] * ex + r[..., 1:] * ey
        lateral = -np.sin(theta)[..., None] * ex + np.cos(theta)[..., None] * ey
        return centre, lateral, R[:, :, 2]

    def world_jacobian(self, x: np.ndarray, R_ref: np.ndarray, step: float = 1e-5
                       ) -> tuple[np.ndarray, ...]:
        """`world_batch` of one state x (n_state,) with derivatives per unit of each state entry:
        centreline (N,3) m, lateral normals (N,3), dorsal axis (3,), then d centreline
        (N,3,n_state) m, d lateral (N,3,n_state), d dorsal (3,n_state). Exact in the position
        and the curvature; the rotation's derivative by central differences of Rodrigues'
        formula (step rad; smooth, error ~ step²)."""
        L = self.length
        n, nc, N = x.size, self.n_control, self.s.size
        v = x[3:6]
        E = step * np.eye(3)
        Rb = R_ref @ rotvec_to_matrix_batch(np.vstack([v[None, :], v + E, v - E]))
        R = Rb[0]
        dR = np.moveaxis((Rb[1:4] - Rb[4:7]) / (2.0 * step), 0, -1)  # (3,3,3): [row, column, v_j]
        c = x[6:] / L
        theta = self.Theta @ c
        tg = self.Theta_gauss @ c  # (N-1, 3)
        cw, sw = np.cos(tg) * self.w_gauss, np.sin(tg) * self.w_gauss
        r = np.zeros((N, 2))
        r[1:, 0] = np.cumsum(cw.sum(axis=1))
        r[1:, 1] = np.cumsum(sw.sum(axis=1))
        dr = np.zeros((N, 2, nc))  # per unit of κℓ
        dr[1:, 0] = np.cumsum(np.einsum("gq,gqj->gj", -sw, self.Theta_gauss), axis=0) / L
        dr[1:, 1] = np.cumsum(np.einsum("gq,gqj->gj", cw, self.Theta_gauss), axis=0) / L
        ex, ey, ez = R[:, 0], R[:, 1], R[:, 2]
        sin, cos = np.sin(theta)[:, None], np.cos(theta)[:, None]
        centre = x[:3] * L + r[:, :1] * ex + r[:, 1:] * ey
        lateral = -sin * ex + cos * ey
        d_centre = np.zeros((N, 3, n))
        d_lateral = np.zeros((N, 3, n))
        d_dorsal = np.zeros((3, n))
        d_centre[:, :, :3] = L * np.eye(3)
        d_centre[:, :, 3:6] = r[:, 0, None, None] * dR[None, :, 0] + r[:, 1, None, None] * dR[None, :, 1]
        d_lateral[:, :, 3:6] = -sin[..., None] * dR[None, :, 0] + cos[..., None] * dR[None, :, 1]
        d_dorsal[:, 3:6] = dR[:, 2]
        d_centre[:, :, 6:] = dr[:, :1] * ex[None, :, None] + dr[:, 1:] * ey[None, :, None]
        d_lateral[:, :, 6:] = (-cos * ex - sin * ey)[:, :, None] * (self.Theta / L)[:, None, :]
        return centre, lateral, ez, d_centre, d_lateral, d_dorsal

    def world(self, position: np.ndarray, rotation: np.ndarray, control: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World centreline (N,3) m, unit lateral normals (N,3) and the dorsal axis (3,)."""
        r, theta = self.head_frame(control)
        centre = position + r @ rotation[:, :2].T
        lateral = np.outer(-np.sin(theta), rotation[:, 0]) + np.outer(np.cos(theta), rotation[:, 1])
        return centre, lateral, rotation[:, 2]
