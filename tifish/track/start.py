"""Starting poses of the tracker: the first frame's straight-body candidates and the
constant-velocity prediction that warm-starts every later frame."""
from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from tifish.track.cameras import triangulate
from tifish.track.images import sample
from tifish.track.model import rotvec_to_matrix

if TYPE_CHECKING:
    from tifish.track.fit import Fitter

#: Weight of the last curvature change in the prediction of the next frame's curvature.
CURVATURE_EXTRAPOLATION = 1.0


def fibonacci_directions(n: int) -> np.ndarray:
    """n near-uniform unit vectors (n,3) on the sphere."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5 ** 0.5) * k
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])


def frame_from_heading(d: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Head->world rotation (3,3) whose x axis is d and whose z axis is as close to ``up`` as
    possible (a larva upright in the water)."""
    x = d / np.linalg.norm(d)
    z = np.asarray(up, dtype=float) - np.dot(up, x) * x
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def initial_candidates(fitter: Fitter, coarse: list[np.ndarray | None], n_dir: int = 600,
                       keep: int = 3) -> list[tuple[np.ndarray, np.ndarray]]:
    """Straight-body starting poses for the first frame: (head position (3,), rotation (3,3)).

    coarse: per camera, the full-image coverage blurred by a few px (None: camera unused). The
    larva's centre is triangulated from the blob centroids; its axis is the direction (of
    n_dir on the sphere, away from vertical) whose straight centreline collects the most
    coverage in all cameras. Both head/tail orientations of the ``keep`` best axes are returned.
    """
    cams = fitter.cameras
    L = fitter.model.length
    cents = []
    for cov in coarse:
        if cov is None:
            cents.append(None)
            continue
        mask = (cov > 0.3).astype(np.uint8)
        n, lab, stats, cent = cv2.connectedComponentsWithStats(mask)
        if n < 2:
            cents.append(None)
            continue
        big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        cents.append(cent[big])
    if sum(c is not None for c in cents) < 2:
        raise ValueError("the larva is visible in fewer than two cameras in the first frame")
    X0 = triangulate(cams, cents)
    dirs = fibonacci_directions(n_dir)
    dirs = dirs[np.abs(dirs[:, 2]) < 0.9]
    t = (fitter.model.s / L - 0.5) * L
    pts = X0[None, None, :] + t[None, :, None] * dirs[:, None, :]  # (D, N, 3)
    score = np.zeros(len(dirs))
    for cam, cov in zip(cams, coarse):
        if cov is None:
            continue
        q = cam.project(pts.reshape(-1, 3)).reshape(len(dirs), -1, 2)
        val, inside = sample(cov, q)
        score += np.mean(val * inside, axis=1)
    out = []
    order = np.argsort(-score)
    chosen: list[np.ndarray] = []
    for j in order:
        d = dirs[j]
        if any(abs(d @ c) > 0.9 for c in chosen):
            continue
        chosen.append(d)
        for sgn in (1.0, -1.0):
            dd = sgn * d
            out.append((X0 - 0.5 * L * dd, frame_from_heading(dd)))
        if len(chosen) == keep:
            break
    return out


def predict(history: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Prediction (position, rotation, control) from the last two frames: constant velocity for
    the pose, half the last change for the curvature (an error in one frame then does not
    throw the next one off by twice as much)."""
    p1, R1, c1 = history[-1]
    if len(history) < 2:
        return p1.copy(), R1.copy(), c1.copy()
    p0, R0, c0 = history[-2]
    # Re-orthonormalise (polar factor): repeated products would otherwise amplify rounding.
    u, _, vt = np.linalg.svd(R1 @ (R0.T @ R1))
    return 2 * p1 - p0, u @ vt, c1 + CURVATURE_EXTRAPOLATION * (c1 - c0)
