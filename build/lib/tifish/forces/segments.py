"""Face forces into force per unit length f(s) along the centreline, and total force/torque.

Every face of the stress surface has an arc-length station s_f (its projection on the
centreline). Its force F_f is shared among the stations s_i by one of two rules:

- ``"hat"`` (default): the piecewise-linear hat functions φ_i of the stations, F_i = Σ_f
  φ_i(s_f) F_f (a face between two stations is split linearly; beyond the end stations it goes
  to the end station). f_i = F_i / w_i with w_i = ∫ φ_i ds is the lumped L² projection of the
  surface force onto piecewise-linear f(s).
- ``"nearest"``: the whole face force to the nearest station (the section bins of the paper's
  post-processing), f_i = F_i / w_i with w_i the length of the bin, which for stations spanning
  [0, ℓ] equals the same trapezoid weight.

With both, w_i are the trapezoid weights of the stations, so the trapezoid integral of f is
exactly the summed face forces: Σ_i w_i f_i = Σ_f F_f (to rounding: the reduction runs in
float64 whatever the Taichi precision). f is returned in the head frame (x, y: the plane of
bending, SPEC.md section 1); the dorsoventral z part is dropped from f but kept in the totals.
"""
from __future__ import annotations

import numpy as np

METHODS = ("hat", "nearest")


def trapezoid_weights(s: np.ndarray) -> np.ndarray:
    """Trapezoid weights w (S,) (m) of increasing stations s (S,) m: Σ w g = ∫ g ds (linear g)."""
    s = np.asarray(s, dtype=np.float64)
    if s.ndim != 1 or s.size < 2 or np.any(np.diff(s) <= 0):
        raise ValueError("stations must be a strictly increasing 1-D array of at least 2")
    d = np.diff(s)
    w = np.zeros_like(s)
    w[:-1] += 0.5 * d
    w[1:] += 0.5 * d
    return w


def assignment(face_s: np.ndarray, s: np.ndarray, method: str = "hat", width: float | None = None):
    """Which stations each face feeds and with what weight.

    face_s: (F,) face stations, m; s: (S,) stations, m. width: with "hat", the half-width (m)
    of the triangle each face's force is spread with when it is wider than the station
    spacing (faces sparser than stations: a coarse stress surface on finely sampled
    kinematics). Without it a face feeds only its two neighbouring stations and f(s) becomes a
    comb with the period of the faces. Returns (rows (K,), cols (K,), weights (K,)) with face
    rows[k] giving weights[k] of its force to station cols[k]; the weights of every face sum
    to 1 (so the integral of f is unchanged).
    """
    face_s = np.asarray(face_s, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    F = face_s.shape[0]
    faces = np.arange(F)
    if method == "hat" and width is not None and width > np.max(np.diff(s)):
        reach = int(np.ceil(width / np.min(np.diff(s)))) + 1
        centre = np.searchsorted(s, face_s)
        cols = np.clip(centre[:, None] + np.arange(-reach, reach + 1)[None, :], 0, s.size - 1)
        tri = np.maximum(0.0, 1.0 - np.abs(s[cols] - face_s[:, None]) / width)
        # Clipped columns repeat the end station: count each station once.
        dup = np.zeros_like(tri, dtype=bool)
        dup[:, 1:] = cols[:, 1:] == cols[:, :-1]
        tri[dup] = 0.0
        tri /= tri.sum(axis=1, keepdims=True)
        keep = tri > 0
        return (np.broadcast_to(faces[:, None], cols.shape)[keep], cols[keep], tri[keep])
    if method == "hat":
        k = np.clip(np.searchsorted(s, face_s, side="right") - 1, 0, s.size - 2)
        lam = np.clip((face_s - s[k]) / (s[k + 1] - s[k]), 0.0, 1.0)
        return (np.concatenate([faces, faces]), np.concatenate([k, k + 1]),
                np.concatenate([1.0 - lam, lam]))
    if method == "nearest":
        mid = 0.5 * (s[1:] + s[:-1])
        return faces, np.searchsorted(mid, face_s), np.ones(F)
    raise ValueError(f"method must be one of {METHODS}, not {method!r}")


class Segments:
    """Distribution of face forces onto stations s (S,) m, for faces at face_s (F,) m."""

    def __init__(self, face_s: np.ndarray, s: np.ndarray, method: str = "hat",
                 width: float | None = None):
        self.s = np.asarray(s, dtype=np.float64)
        self.weights = trapezoid_weights(self.s)
        self.method = method
        self.rows, self.cols, self.share = assignment(face_s, self.s, method, width)
        self.n_faces = int(np.asarray(face_s).shape[0])

    def station_forces(self, face_force: np.ndarray) -> np.ndarray:
        """F_i (S,k): Σ_f share × face_force (F,k) per station (N)."""
        face_force = np.asarray(face_force, dtype=np.float64)
        if face_force.shape[0] != self.n_faces:
            raise ValueError(f"{face_force.shape[0]} face forces for {self.n_faces} faces")
        out = np.empty((self.s.size, face_force.shape[1]))
        for c in range(face_force.shape[1]):
            out[:, c] = np.bincount(self.cols, self.share * face_force[self.rows, c],
                                    minlength=self.s.size)
        return out

    def per_length(self, face_force: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """f (S,2) N/m in the head frame from world face forces (F,3) N.

        rotation: (3,3) head -> world; head components are Rᵀ F.
        """
        head = np.asarray(face_force, dtype=np.float64) @ np.asarray(rotation)
        return self.station_forces(head[:, :2]) / self.weights[:, None]

    def integrate(self, f: np.ndarray) -> np.ndarray:
        """Trapezoid integral ∫ f ds (k,) of per-length values f (S,k): the inverse of
        `per_length` up to the rotation."""
        return self.weights @ np.asarray(f, dtype=np.float64)


def total_force_torque(centres: np.ndarray, face_force: np.ndarray,
                       centre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Σ F_f (3,) N and Σ (x_f − centre) × F_f (3,) N m of face forces (F,3) at centres (F,3)."""
    face_force = np.asarray(face_force, dtype=np.float64)
    arm = np.asarray(centres, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    return face_force.sum(axis=0), np.cross(arm, face_force).sum(axis=0)
