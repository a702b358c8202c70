"""The midline of one frame from its keypoints: a stiff head and a smooth curvature behind it.

Model (σ = s/ℓ). The tangent angle is θ(σ) = ψ on the stiff head σ < σ_h (SPEC.md's head
frame: the head does not bend) and ψ + Σ_j c_j Φ_j(σ) behind it, Φ_j(σ) = ∫_{σ_h}^σ B_j, with
B_j cubic B-splines on [σ_h, 1] that vanish at σ_h (curvature continuous, zero on the head)
and at the tail tip (a free end carries no bending moment, so the tip does not stay bent).
The curvature is κ(s) = Σ_j c_j B_j(σ) / ℓ and ψ is the world angle of the head's x axis
(snout towards tail). The centreline is r(σ) = p + ℓ ∫₀^σ (cos θ, sin θ).

Fit. The chord between two tracked keypoints at σ_a < σ_b points along the mean of θ over
[σ_a, σ_b] (exactly so for a circular arc; the error is third order in the angle change along
the chord), which is linear in (ψ, c): each chord gives one equation, weighted by its length
(the angle noise of a chord is the point noise over its length), and the snout p follows by
least squares from the points and the fitted shape. This starts Gauss-Newton on the point
positions themselves (independent point errors, the efficient estimator for DeepLabCut and
SLEAP points); tail-angle tables keep the chord fit (their chained points' errors are not
independent), fitting only the chords whose angle was measured and dropping, frame by frame,
the angle with the largest leave-one-out residual while it is far above the recording's
angle noise (`_fit_chains`). A frame with a point far from its curve, or bending more than a
larva can, loses the point with the largest leave-one-out residual and is refitted. Every frame is fitted at
once (batched normal equations; a small second-difference penalty on c keeps frames with few
points well posed, and the variances of (p, ψ, c) say which parameters the points leave loose).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_GRID = 801  # points of the σ grid the basis integrals are tabulated on


@dataclass
class MidlineBasis:
    """Curvature basis of the module docstring.

    head: σ_h, the stiff head's end (fraction of ℓ). knots: B-spline knot vector on [σ_h, 1].
    grid: (G,) σ; B, Phi, Psi: (G,J) the basis, its integral Φ and Φ's integral Ψ on the grid.
    """

    head: float
    knots: np.ndarray
    grid: np.ndarray
    B: np.ndarray
    Phi: np.ndarray
    Psi: np.ndarray

    @property
    def size(self) -> int:
        return self.B.shape[1]

    def curvature(self, coef: np.ndarray, sigma: np.ndarray, length: float) -> np.ndarray:
        """κ (1/m) at σ (S,) from coefficients (..., J); zero on the head."""
        return np.einsum("...j,sj->...s", coef, _interp_columns(sigma, self.grid, self.B)) / length

    def theta(self, coef: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """θ − ψ (rad) at σ (S,) from coefficients (..., J)."""
        return np.einsum("...j,sj->...s", coef, _interp_columns(sigma, self.grid, self.Phi))


def make_basis(head: float = 0.1, intervals: int = 4) -> MidlineBasis:
    """Cubic B-splines on [head, 1] with ``intervals`` uniform knot intervals, the ones that are
    non-zero at σ_h and at 1 dropped (κ = 0 there). Integrals tabulated by the trapezoidal rule."""
    from scipy.interpolate import BSpline

    if not (0.0 <= head < 0.9 and intervals >= 1):
        raise ValueError(f"need 0 <= head < 0.9 and intervals >= 1, got {head}, {intervals}")
    inner = np.linspace(head, 1.0, intervals + 1)
    knots = np.concatenate([[head] * 3, inner, [1.0] * 3])
    n = len(knots) - 4
    grid = np.linspace(0.0, 1.0, _GRID)
    on_body = (grid >= head)
    B = np.zeros((_GRID, n))
    for j in range(n):
        coef = np.zeros(n)
        coef[j] = 1.0
        B[on_body, j] = BSpline(knots, coef, 3, extrapolate=False)(grid[on_body])
    B = np.nan_to_num(B)[:, 1:-1]
    Phi = _cumtrapz(B, grid)
    Psi = _cumtrapz(Phi, grid)
    return MidlineBasis(head=head, knots=knots, grid=grid, B=B, Phi=Phi, Psi=Psi)


def _cumtrapz(f: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.zeros_like(f)
    out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(x)[:, None], axis=0)
    return out


def _interp_columns(x: np.ndarray, grid: np.ndarray, table: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(x, grid, table[:, j]) for j in range(table.shape[1])], axis=-1)


@dataclass
class FrameFit:
    """Per-frame midline fits. psi: (T,) rad. coef: (T,J). snout: (T,2) m. rms: (T,) m, the
    RMS distance of the kept points to the curve. good: (T,K) points kept. fitted: (T,) frames
    with enough points to fit. rejected: points dropped as far from the curve. variance: (T,3+J)
    diagonal of the inverse normal matrix for (snout x, snout y, ψ, c) (m² per unit residual²;
    large where the kept points do not determine that parameter, e.g. the tail's coefficient
    when the tail points are lost). chords: (T,K) the chords fitted (chord fits of chains only)."""

    psi: np.ndarray
    coef: np.ndarray
    snout: np.ndarray
    rms: np.ndarray
    good: np.ndarray
    fitted: np.ndarray
    rejected: int
    variance: np.ndarray
    chords: np.ndarray | None = None


def fit_frames(points: np.ndarray, good: np.ndarray, sigma: np.ndarray, length: float,
               basis: MidlineBasis, penalty: float = 3e-7, outlier: float = 0.03,
               passes: int = 2, iterations: int = 3, max_curvature: float = 20.0,
               chords_only: bool = False, chord_penalty: float = 1e-4,
               chords: np.ndarray | None = None) -> FrameFit:
    """Fit every frame's midline (module docstring).

    points: (T,K,2) m, world x-y. good: (T,K) bool, points to use. sigma: (K,) keypoint
    positions s/ℓ, increasing, sigma[0] = 0. length: ℓ (m). penalty: weight of the
    second-difference penalty on c. outlier: points farther than this × ℓ from the fitted curve
    are dropped and the frame refitted, ``passes`` times at most; so is the worst point of a
    frame whose |κ| ℓ exceeds ``max_curvature`` somewhere. iterations: Gauss-Newton steps on
    the point positions after the chord fit. chords_only: the chord fit alone (penalty
    ``chord_penalty``) and the snout at the first point, for chains of measured angles
    (tail-angle tables) whose point errors are not independent, with up to ``passes`` + 1
    outlying angles dropped per frame (a displaced point spoils two); chords: (T,K) the
    measured chords of such chains (from each point to the next), default all whose points
    are kept.
    """
    good = good.copy()
    rejected = 0
    if chords_only:
        psi, coef, fitted, var, use, rejected = _fit_chains(points, good, sigma, basis, chord_penalty, passes + 1,
                                                            chords)
        # The chain's first point is the measured head point; the others carry its error and
        # the sum of the angle errors before them.
        snout = np.where(good[:, :1], points[:, 0], np.nan)
        snout, dist = _place(points, good, sigma, length, basis, psi, coef, snout)
        variance = np.concatenate([np.ones((len(psi), 2)), var], axis=1)
        rms = np.sqrt(np.sum(np.where(good, dist, 0.0) ** 2, 1) / np.maximum(good.sum(1), 1))
        return FrameFit(psi=psi, coef=coef, snout=snout, rms=rms, good=good, fitted=fitted & good[:, 0],
                        rejected=rejected, variance=variance, chords=use)
    for _ in range(passes + 1):
        # The chord fit only starts Gauss-Newton: a firm penalty keeps it tame where points are lost.
        psi, coef, fitted, _, _ = _fit_angles(points, good, sigma, basis, 1e-3)
        snout, dist = _place(points, good, sigma, length, basis, psi, coef)
        variance = np.full((len(psi), basis.size + 3), np.inf)
        loo = dist
        for _ in range(iterations):
            psi, coef, snout, variance, loo = _gauss_newton(points, good, sigma, length, basis, penalty,
                                                            psi, coef, snout)
        snout, dist = _place(points, good, sigma, length, basis, psi, coef, snout)
        # A frame is suspect when a point lies far from its curve or the curve bends more than a
        # larva can (the fit hooks towards an outlier near the free tail). In a suspect frame
        # the point with the largest leave-one-out residual goes: one outlier bends the fit
        # near it, so judging by plain residuals could drop its neighbour instead.
        bent = np.nanmax(np.abs(coef @ basis.B.T), axis=1, initial=0.0) > max_curvature
        suspect = (good & (dist > outlier * length)).any(axis=1) | bent
        worst = np.argmax(np.where(good, loo, -1.0), axis=1)
        drop = np.zeros_like(good)
        rows = np.nonzero(suspect)[0]
        drop[rows, worst[rows]] = True
        if not drop.any():
            break
        rejected += int(drop.sum())
        good &= ~drop
    rms = np.sqrt(np.sum(np.where(good, dist, 0.0) ** 2, 1) / np.maximum(good.sum(1), 1))
    return FrameFit(psi=psi, coef=coef, snout=snout, rms=rms, good=good, fitted=fitted, rejected=rejected,
                    variance=variance)


def _chords(points: np.ndarray, good: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each keypoint a (T,K): the next kept keypoint b > a, the chord's unwrapped angle and
    its weight (0 where a is not kept or has no kept successor)."""
    T, K, _ = points.shape
    b = _successor(good)
    valid = good & (b > np.arange(K)[None, :])
    d = np.take_along_axis(points, b[..., None], axis=1) - points
    raw = np.arctan2(d[..., 1], d[..., 0])
    angle = np.zeros((T, K))
    prev = np.full(T, np.nan)
    for k in range(K):
        step = np.where(np.isnan(prev), raw[:, k], prev + _wrap(raw[:, k] - prev))
        angle[:, k] = step
        prev = np.where(valid[:, k], step, prev)
    weight = np.where(valid, np.hypot(d[..., 0], d[..., 1]), 0.0)
    angle = np.where(valid, angle, 0.0)  # lost points are NaN: keep them out of the sums
    return b, angle, weight


def _successor(good: np.ndarray) -> np.ndarray:
    """(T,K) the next kept keypoint after each keypoint (itself where there is none or it is not kept)."""
    T, K = good.shape
    nxt = np.tile(np.arange(K), (T, 1))
    following = np.full(T, -1)
    for k in range(K - 1, -1, -1):
        nxt[:, k] = np.where(good[:, k] & (following >= 0), following, k)
        following = np.where(good[:, k], k, following)
    return nxt


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _chord_design(good, sigma, basis: MidlineBasis) -> tuple[np.ndarray, np.ndarray]:
    """Successor index b (T,K) of each chord and the rows (T,K,J+1) giving its mean θ from (ψ, c)."""
    T, K = good.shape
    b = _successor(good)
    psi_k = _interp_columns(sigma, basis.grid, basis.Psi)  # (K,J)
    sa = sigma[None, :]
    sb = sigma[b]
    span = np.where(sb > sa, sb - sa, 1.0)
    rows = (psi_k[b] - psi_k[None, :, :]) / span[..., None]  # (T,K,J): mean of Φ over the chord
    return b, np.concatenate([np.ones((T, K, 1)), rows], axis=-1)


def _fit_angles(points, good, sigma, basis: MidlineBasis, penalty: float, use=None):
    """Chord fit of every frame: (ψ, c, fitted, variance of (ψ, c)) and each chord's
    leave-one-out angle residual (T,K) rad (0 where the chord is not used). use: (T,K) chords
    (from each keypoint to its successor) to fit, default all."""
    T, K, _ = points.shape
    J = basis.size
    b, angle, weight = _chords(points, good)
    if use is not None:
        weight = np.where(use, weight, 0.0)
    _, A = _chord_design(good, sigma, basis)
    w = weight / max(np.max(weight), 1e-300)
    AtA = np.einsum("tk,tki,tkj->tij", w * w, A, A)
    Atb = np.einsum("tk,tki,tk->ti", w * w, A, angle)
    D = np.diff(np.eye(J), 2, axis=0) if J > 2 else np.zeros((0, J))
    reg = np.zeros((J + 1, J + 1))
    reg[1:, 1:] = penalty * (D.T @ D)
    reg += 1e-9 * np.eye(J + 1)  # frames with no chord stay solvable (and are marked unfitted)
    n_chords = (weight > 0).sum(1)
    fitted = n_chords >= max(3, (J + 1) // 2 + 1)
    normal = AtA + reg[None]
    sol = np.linalg.solve(normal, Atb[..., None])[..., 0]
    inverse = np.linalg.inv(normal)
    # Leave-one-out residuals r_k / (1 − h_kk): an outlying chord bends the fit towards itself,
    # so its plain residual understates it and its neighbours' overstate them.
    hat = w * w * np.einsum("tki,tij,tkj->tk", A, inverse, A)
    residual = angle - np.einsum("tki,ti->tk", A, sol)
    loo = np.where(weight > 0, residual / np.maximum(1.0 - hat, 1e-6), 0.0)
    sol[~fitted] = np.nan
    var = np.diagonal(inverse, axis1=1, axis2=2)
    return sol[:, 0], sol[:, 1:], fitted, var, loo


def _fit_chains(points, good, sigma, basis: MidlineBasis, penalty: float, passes: int,
                chords: np.ndarray | None = None, limit: float = 4.0):
    """Chord fit of chains of measured angles with outlying angles dropped.

    A tail-angle tracker's error is in its angles, so a bad angle is a bad chord (its points
    are all shifted behind it, the other chords keep their angles): in each frame whose largest
    leave-one-out chord residual exceeds ``limit`` times the recording's robust angle noise
    (1.4826 × the median absolute residual, so the threshold follows the data), that chord is
    dropped and the frame refitted, ``passes`` times at most. Returns `_fit_angles`' first
    four results, the chords kept (T,K) and the number dropped.
    """
    use = good.copy() if chords is None else good & chords
    rejected = 0
    for n in range(passes + 1):
        psi, coef, fitted, var, loo = _fit_angles(points, good, sigma, basis, penalty, use)
        size = np.abs(np.where(fitted[:, None], loo, 0.0))
        size[:, 0] = 0.0  # the head chord is the measured heading, which every other angle is from
        used = size[size > 0]
        if n == passes or used.size == 0:
            break
        noise = 1.4826 * np.median(used)
        worst = np.argmax(size, axis=1)
        rows = np.nonzero(size[np.arange(len(size)), worst] > limit * noise)[0]
        if rows.size == 0:
            break
        use[rows, worst[rows]] = False
        rejected += int(rows.size)
    return psi, coef, fitted, var, use, rejected


def centreline(sigma: np.ndarray, length: float, basis: MidlineBasis, psi: np.ndarray,
               coef: np.ndarray) -> np.ndarray:
    """World-frame shape r(σ) − p (m), (T,S,2), at σ (S,) for angles ψ (T,) and coef (T,J)."""
    grid = basis.grid
    theta = psi[:, None] + np.einsum("tj,gj->tg", coef, basis.Phi)
    u = np.stack([np.cos(theta), np.sin(theta)], -1)
    r = np.zeros_like(u)
    r[:, 1:] = np.cumsum(0.5 * (u[:, 1:] + u[:, :-1]) * np.diff(grid)[None, :, None], axis=1)
    # The grid is uniform: linear interpolation by index, for all frames at once.
    x = np.clip(np.asarray(sigma, float), 0.0, 1.0) * (grid.size - 1)
    i = np.minimum(x.astype(int), grid.size - 2)
    f = (x - i)[None, :, None]
    return length * ((1.0 - f) * r[:, i] + f * r[:, i + 1])


def _place(points, good, sigma, length, basis, psi, coef, snout=None):
    """The snout position (T,2) that best fits the kept points (or the one given), and every
    point's distance (T,K) to the curve."""
    ok = np.isfinite(psi)
    shape = np.full(points.shape, np.nan)
    if ok.any():
        shape[ok] = centreline(sigma, length, basis, psi[ok], coef[ok])
    if snout is None:
        offset = points - shape
        n = np.maximum(good.sum(1), 1)
        snout = np.sum(np.where(good[..., None], np.nan_to_num(offset), 0.0), 1) / n[:, None]
        snout[~ok] = np.nan
    dist = np.linalg.norm(points - snout[:, None, :] - shape, axis=-1)
    return snout, np.where(np.isfinite(dist), dist, np.inf)


def _gauss_newton(points, good, sigma, length, basis, penalty, psi, coef, snout, chunk: int = 256):
    """One Gauss-Newton step on Σ_k |p + r(σ_k) − P_k|² over (p, ψ, c), frames in chunks.

    ∂r(σ)/∂ψ = ℓ ∫₀^σ n and ∂r(σ)/∂c_j = ℓ ∫₀^σ Φ_j n, n = (−sin θ, cos θ) the normal.
    The penalty is the chord fit's, scaled to the position residuals (ℓ² per unit angle²).
    """
    psi, coef, snout = psi.copy(), coef.copy(), snout.copy()
    J = basis.size
    variance = np.full((len(psi), J + 3), np.inf)
    loo = np.full(good.shape, np.inf)
    grid = basis.grid
    x = np.clip(sigma, 0.0, 1.0) * (grid.size - 1)
    i = np.minimum(x.astype(int), grid.size - 2)
    f = (x - i)[None, :, None, None]
    D = np.diff(np.eye(J), 2, axis=0) if J > 2 else np.zeros((0, J))
    reg = np.zeros((J + 3, J + 3))
    reg[3:, 3:] = penalty * (D.T @ D)
    reg += 1e-9 * np.eye(J + 3)
    for a in range(0, len(psi), chunk):
        sl = slice(a, a + chunk)
        ok = np.isfinite(psi[sl])
        if not ok.any():
            continue
        idx = np.arange(a, min(a + chunk, len(psi)))[ok]
        theta = psi[idx, None] + coef[idx] @ basis.Phi.T  # (n,G)
        u = np.stack([np.cos(theta), np.sin(theta)], -1)
        nrm = np.stack([-u[..., 1], u[..., 0]], -1)
        fields = np.concatenate([u[:, :, None, :], nrm[:, :, None, :],
                                 basis.Phi[None, :, :, None] * nrm[:, :, None, :]], axis=2)  # (n,G,2+J,2)
        cum = np.zeros_like(fields)
        cum[:, 1:] = np.cumsum(0.5 * (fields[:, 1:] + fields[:, :-1]) * np.diff(grid)[None, :, None, None], 1)
        at = length * ((1.0 - f) * cum[:, i] + f * cum[:, i + 1])  # (n,K,2+J,2)
        res = snout[idx, None, :] + at[:, :, 0, :] - points[idx]  # (n,K,2)
        jac = np.concatenate([np.broadcast_to(np.eye(2)[None, None], at.shape[:2] + (2, 2)),
                              at[:, :, 1:, :]], axis=2)  # (n,K,3+J,2)
        w = good[idx].astype(float)
        res = np.where(w[..., None] > 0, res, 0.0)
        JtJ = np.einsum("nk,nkad,nkbd->nab", w, jac, jac)
        Jtr = np.einsum("nk,nkad,nkd->na", w, jac, res)
        scale = length ** 2
        c = np.concatenate([np.zeros((len(idx), 3)), coef[idx]], 1)
        normal = JtJ + scale * reg[None]
        step = np.linalg.solve(normal, (Jtr + scale * c @ reg)[..., None])[..., 0]
        inverse = np.linalg.inv(normal)
        variance[idx] = np.diagonal(inverse, axis1=1, axis2=2)
        # Leave-one-out residuals (I − H_kk)⁻¹ r_k, H_kk = J_k N⁻¹ J_kᵀ (2×2 per kept point).
        after = res - np.einsum("nkad,na->nkd", jac, step)
        hat = np.einsum("nkad,nab,nkbe->nkde", jac, inverse, jac) * w[..., None, None]
        loo[idx] = np.linalg.norm(np.linalg.solve(np.eye(2) - hat, after[..., None])[..., 0], axis=-1)
        lost = w == 0
        loo[idx] = np.where(lost, np.inf, loo[idx])
        snout[idx] -= step[:, :2]
        psi[idx] -= step[:, 2]
        coef[idx] -= step[:, 3:]
    return psi, coef, snout, variance, loo
