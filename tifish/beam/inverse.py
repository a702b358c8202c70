"""Inverse dynamics: N, Q, M from motion and load (SPEC.md section 5).

Per frame the 30 unknowns are the free control values of three zero-ended quintic splines
(tifish.beam.splines). The residuals of the three equations at every station
(tifish.beam.equations) are linear in them, A x − b, so the fit is either a direct linear
least-squares solve (QR, batched over frames: the fast path) or Levenberg-Marquardt
(scipy.optimize.least_squares, method "lm", the paper's method); both minimise the same sum.

Normalisation (per frame): with the load scale q = RMS over stations of |f| + |f_fict| + |μ r̈|
(N/m; raised to RMS(|m| + |j (θ̈+α)|)/ℓ if that is larger; 1 if both vanish), the two force
residuals are divided by q and the moment residual by q ℓ. The unknowns are solved for in units
of q ℓ (N, Q) and q ℓ² (M), so all entries of A are O(1). The reported residual is the RMS of the
3S normalised residuals.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from tifish.beam.equations import BeamFrames, known_loads
from tifish.beam.splines import SplineBasis, evaluate, spline_basis


@dataclass
class InverseResult:
    """N, Q (N) and M (N m) at the stations (T,S); control (T,3,n_free) their free control
    values (N, N, N m); residual (T,) normalised RMS residual; scale (T,) load scale q (N/m)."""

    s: np.ndarray
    length: float
    N: np.ndarray
    Q: np.ndarray
    M: np.ndarray
    control: np.ndarray
    residual: np.ndarray
    scale: np.ndarray

    def at(self, s: np.ndarray, deriv: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """N, Q, M (T, len(s)) from the fitted splines at other stations ``s`` (m)."""
        return tuple(evaluate(self.control[:, k], s, self.length, deriv) for k in range(3))


def linear_system(fr: BeamFrames, basis: SplineBasis | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Normalised system A (T,3S,3n) and b (T,3S) with residual A x − b, and the scale q (T,)."""
    basis = basis or spline_basis(fr.s, fr.length)
    B, D = basis.value, basis.slope
    L = fr.length
    g_t, g_n, g_m, mag = known_loads(fr)
    T, S = g_t.shape
    q = np.sqrt(np.mean(mag**2, axis=1))
    qm = np.sqrt(np.mean((np.abs(fr.moment) + np.abs(fr.j * (fr.thetaddot + fr.alpha[:, None])))**2,
                         axis=1)) / L
    q = np.maximum(q, qm)
    q = np.where(q > 0, q, 1.0)
    nf = basis.n_free
    A = np.zeros((T, 3 * S, 3 * nf))
    k = (L * fr.kappa)[:, :, None]
    # rows 0..S-1: along t; S..2S-1: along n; 2S..3S-1: moment
    A[:, :S, :nf] = L * D
    A[:, :S, nf:2 * nf] = -k * B
    A[:, S:2 * S, :nf] = k * B
    A[:, S:2 * S, nf:2 * nf] = L * D
    A[:, 2 * S:, nf:2 * nf] = fr.stretch[:, :, None] * B
    A[:, 2 * S:, 2 * nf:] = L * D
    b = -np.concatenate([g_t / q[:, None], g_n / q[:, None], g_m / (q[:, None] * L)], axis=1)
    return A, b, q


def _solve_qr(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    Qm, R = np.linalg.qr(A)
    return np.linalg.solve(R, np.einsum("tij,ti->tj", Qm, b)[..., None])[..., 0]


def _solve_lm(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    x = np.zeros((A.shape[0], A.shape[2]))
    for i in range(A.shape[0]):
        Ai, bi = A[i], b[i]
        sol = least_squares(lambda x: Ai @ x - bi, np.zeros(Ai.shape[1]), jac=lambda x: Ai,
                            method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15)
        x[i] = sol.x
    return x


def solve(fr: BeamFrames, method: str = "linear", chunk: int = 256) -> InverseResult:
    """Fit N, Q, M for every frame of ``fr``.

    method: "linear" (batched QR least squares) or "lm" (Levenberg-Marquardt per frame).
    chunk: frames per batch (bounds memory at chunk × 3S × 30 floats).
    """
    if method not in ("linear", "lm"):
        raise ValueError(f"method must be 'linear' or 'lm', not {method!r}")
    basis = spline_basis(fr.s, fr.length)
    nf = basis.n_free
    T = fr.n_frames
    L = fr.length
    xs, res, qs = [], [], []
    for start in range(0, T, chunk):
        sub = _subset(fr, slice(start, start + chunk))
        A, b, q = linear_system(sub, basis)
        x = _solve_qr(A, b) if method == "linear" else _solve_lm(A, b)
        r = np.einsum("tij,tj->ti", A, x) - b
        xs.append(x)
        res.append(np.sqrt(np.mean(r**2, axis=1)))
        qs.append(q)
    x = np.concatenate(xs)
    q = np.concatenate(qs)
    units = np.array([L, L, L * L])[None, :, None] * q[:, None, None]
    control = x.reshape(T, 3, nf) * units
    N, Q, M = (control[:, k] @ basis.value.T for k in range(3))
    return InverseResult(s=fr.s, length=L, N=N, Q=Q, M=M, control=control,
                         residual=np.concatenate(res), scale=q)


def station_residuals(fr: BeamFrames) -> np.ndarray:
    """The fit's normalised residuals (T, 3, S) per equation (force along t, along n, moment)
    and station: where along the body the fit misses (`solve` reports their RMS per frame)."""
    A, b, _ = linear_system(fr)
    r = np.einsum("tij,tj->ti", A, _solve_qr(A, b)) - b
    return r.reshape(fr.n_frames, 3, fr.s.size)


def _subset(fr: BeamFrames, sl: slice) -> BeamFrames:
    return BeamFrames(
        s=fr.s, length=fr.length, mu=fr.mu, j=fr.j, r=fr.r[sl], rdot=fr.rdot[sl],
        rddot=fr.rddot[sl], theta=fr.theta[sl], thetaddot=fr.thetaddot[sl], a0=fr.a0[sl],
        omega=fr.omega[sl], alpha=fr.alpha[sl], force=fr.force[sl], moment=fr.moment[sl],
        kappa=fr.kappa[sl], stretch=fr.stretch[sl])
