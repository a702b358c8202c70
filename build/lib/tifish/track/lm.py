"""Robust Levenberg-Marquardt for the per-frame fits (`tifish.track.fit.Fitter.fit`)."""
from __future__ import annotations

import numpy as np


def levenberg_marquardt(residuals_batch, x0: np.ndarray, max_iter: int, f_scale: float,
                        step: float = 1e-4, refresh: int = 1, rtol: float = 1e-4,
                        max_step: float = 0.5, jacobian=None
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Robust Levenberg-Marquardt: minimise Σ ρ(r_i) with the soft-L1 loss
    ρ = 2 f² (√(1 + (r/f)²) − 1), by iteratively reweighted Gauss-Newton steps on the small
    normal equations (n × n). residuals_batch maps states (B, n) to residuals (B, R).
    jacobian: x -> (residuals (R,), Jacobian (R, n)), evaluated at every trial point (an
    analytic Jacobian costs little more than the residuals, and most trials are accepted),
    except the last, where only the residuals are needed. Without it the Jacobian comes from
    forward differences, one batched call at x and x + step·e_j, recomputed every ``refresh``
    accepted steps and updated by Broyden's rank-one formula in between (one residual
    evaluation per step instead of n + 1). rtol: stop when an accepted step lowers the cost
    by less than this fraction.
    Returns (x, residuals at x). (A hand-written loop: scipy's least_squares takes an
    SVD of the tall Jacobian every iteration, which costs more than everything else here.)"""
    x = np.array(x0, dtype=float)
    n = x.size
    eye = np.eye(n)

    def cost(r):
        return float(np.sum(2.0 * f_scale ** 2 * (np.sqrt(1.0 + (r / f_scale) ** 2) - 1.0)))

    def linearise(x):
        if jacobian is not None:
            return jacobian(x)
        R = residuals_batch(np.vstack([x[None, :], x[None, :] + step * eye]))
        return R[0], ((R[1:] - R[0]) / step).T

    r, J = linearise(x)
    c = cost(r)
    lam = 1e-3
    accepted = 0
    for it in range(max_iter):
        w = 1.0 / np.sqrt(1.0 + (r / f_scale) ** 2)
        A = J.T @ (w[:, None] * J)
        g = J.T @ (w * r)
        try:
            dx = np.linalg.solve(A + lam * (np.diag(np.diag(A)) + 1e-9 * eye), -g)
        except np.linalg.LinAlgError:
            break
        # A step is at most max_step in every (dimensionless) entry: far larger than any real
        # frame-to-frame change, it only stops a degenerate system from flinging x away.
        big = np.max(np.abs(dx))
        if not np.isfinite(big):
            break
        if big > max_step:
            dx *= max_step / big
        x_new = x + dx
        with_J = jacobian is not None and it < max_iter - 1 and (accepted + 1) % refresh == 0
        if with_J:
            r_new, J_new = jacobian(x_new)
        else:
            r_new = residuals_batch(x_new[None, :])[0]
        c_new = cost(r_new)
        if np.isfinite(c_new) and c_new < c:
            gain = c - c_new
            x, c = x_new, c_new
            lam = max(lam / 3.0, 1e-7)
            accepted += 1
            if np.max(np.abs(dx)) < 1e-6 or gain < rtol * c or it == max_iter - 1:
                r = r_new
                break
            if with_J:
                r, J = r_new, J_new
            elif jacobian is None and accepted % refresh == 0:
                r, J = linearise(x)
            else:
                J = J + np.outer(r_new - r - J @ dx, dx) / float(dx @ dx)
                r = r_new
        else:
            lam *= 4.0
            if lam > 1e6:
                break
    return x, r
