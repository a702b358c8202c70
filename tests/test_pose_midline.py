"""Midline fit of one frame's keypoints (tifish.pose.midline)."""
import numpy as np
from scipy.interpolate import BSpline

from tifish.body.centreline import centreline_from_curvature
from tifish.pose.midline import centreline, fit_frames, make_basis

L = 4e-3


def _frames(basis, coef, psi, snout, K=14):
    """Keypoints (T,K,2) of curves with curvature Σ c_j B_j / ℓ, built by tifish.body.centreline."""
    s = np.linspace(0.0, L, 4001)
    kappa = basis.curvature(coef, s / L, L)
    r = centreline_from_curvature(s, kappa).r  # head frame, θ(0) = 0
    idx = np.linspace(0, len(s) - 1, K).astype(int)
    c, sn = np.cos(psi)[:, None], np.sin(psi)[:, None]
    x, y = r[:, idx, 0], r[:, idx, 1]
    return np.stack([snout[:, None, 0] + c * x - sn * y, snout[:, None, 1] + sn * x + c * y], -1), s[idx] / L


def test_basis_vanishes_at_the_head_and_tip_and_integrates():
    b = make_basis(0.2, 4)
    assert np.allclose(b.B[b.grid <= 0.2], 0) and np.allclose(b.B[-1], 0, atol=1e-12)
    for j in range(b.size):
        coef = np.zeros(len(b.knots) - 4)
        coef[j + 1] = 1.0
        spl = BSpline(b.knots, coef, 3)
        on = b.grid >= 0.2
        np.testing.assert_allclose(b.Phi[on, j], spl.antiderivative()(b.grid[on]) - spl.antiderivative()(0.2),
                                   atol=1e-4)


def test_noise_free_frames_are_recovered():
    basis = make_basis(0.1, 4)
    rng = np.random.default_rng(1)
    coef = rng.uniform(-4, 4, (5, basis.size))
    psi = rng.uniform(-3, 3, 5)
    snout = rng.uniform(-0.01, 0.01, (5, 2))
    pts, sigma = _frames(basis, coef, psi, snout)
    good = np.ones(pts.shape[:2], bool)
    # Without the smoothness penalty the fit is exact up to the two integrations' grids.
    fit = fit_frames(pts, good, sigma, L, basis, penalty=0.0)
    np.testing.assert_allclose(fit.coef, coef, atol=5e-3)
    np.testing.assert_allclose(np.angle(np.exp(1j * (fit.psi - psi))), 0, atol=1e-4)
    np.testing.assert_allclose(fit.snout, snout, atol=1e-5 * L)
    assert fit.rejected == 0 and fit.fitted.all() and fit.rms.max() < 1e-5 * L
    # The default penalty trades wiggles the points hardly see for noise: the curve stays.
    fit = fit_frames(pts, good, sigma, L, basis)
    assert fit.rms.max() < 2e-3 * L


def test_chord_fit_of_an_angle_chain():
    basis = make_basis(0.1, 4)
    coef = np.array([[1.0, 3.0, -2.0, 1.5, 0.5], [-2.0, 0.0, 2.0, 4.0, -1.0]])
    psi = np.array([0.3, -2.5])
    pts, sigma = _frames(basis, coef, psi, np.zeros((2, 2)))
    fit = fit_frames(pts, np.ones(pts.shape[:2], bool), sigma, L, basis, chords_only=True, chord_penalty=0.0)
    s = np.linspace(0, 1, 41)
    k_fit, k_true = basis.curvature(fit.coef, s, L), basis.curvature(coef, s, L)
    # The chord model (chord angle = mean tangent angle) is third order in the bend per chord.
    assert np.sqrt(np.mean((k_fit - k_true) ** 2) / np.mean(k_true ** 2)) < 0.05
    np.testing.assert_allclose(fit.snout, 0.0, atol=1e-12)  # the head point itself
    np.testing.assert_allclose(fit.psi, psi, atol=0.02)


def test_a_gross_outlier_near_the_tail_is_the_point_dropped():
    basis = make_basis(0.1, 4)
    coef = np.array([[1.0, 3.0, -2.0, 1.5, 0.5]] * 3)
    psi = np.array([0.3, 0.4, 0.5])
    snout = np.zeros((3, 2))
    pts, sigma = _frames(basis, coef, psi, snout)
    pts[1, 12] += [0.08 * L, 0.05 * L]  # second-to-last point, 0.09 ℓ off
    fit = fit_frames(pts, np.ones(pts.shape[:2], bool), sigma, L, basis)
    assert fit.rejected == 1 and not fit.good[1, 12] and fit.good.sum() == 3 * 14 - 1
    # Same answer as leaving the point out by hand; the clean frames fit as if alone.
    good = np.ones(pts.shape[:2], bool)
    good[1, 12] = False
    by_hand = fit_frames(pts, good, sigma, L, basis, passes=0)
    np.testing.assert_allclose(fit.coef, by_hand.coef, atol=1e-9)
    alone = fit_frames(pts[:1], good[:1], sigma, L, basis)
    np.testing.assert_allclose(fit.coef[0], alone.coef[0], atol=1e-9)


def test_centreline_matches_the_body_module():
    basis = make_basis(0.1, 4)
    coef = np.array([[2.0, -1.0, 3.0, 0.0, 1.0]])
    sig = np.linspace(0, 1, 9)
    mine = centreline(sig, L, basis, np.zeros(1), coef)[0]
    s = np.linspace(0, L, 4001)
    ref = centreline_from_curvature(s, basis.curvature(coef, s / L, L)).r[0]
    np.testing.assert_allclose(mine, ref[np.linspace(0, 4000, 9).astype(int)], atol=1e-5 * L)


def test_a_wild_angle_in_a_chain_is_the_chord_dropped():
    basis = make_basis(0.1, 4)
    coef = np.array([[1.0, 3.0, -2.0, 1.5, 0.5]] * 4)
    psi = np.array([0.3, 0.4, 0.5, 0.6])
    pts, sigma = _frames(basis, coef, psi, np.zeros((4, 2)))
    rng = np.random.default_rng(2)
    pts = pts + rng.normal(0.0, 2e-3 * L, pts.shape)  # a little noise, so the angle noise is not 0
    # Frame 1: chord 8's angle 0.6 rad off, as a tail-angle tracker's error is: the points
    # behind it move with its end, the other chords keep their angles.
    c, s = np.cos(0.6), np.sin(0.6)
    d = pts[1, 9] - pts[1, 8]
    pts[1, 9:] += np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]]) - d
    fit = fit_frames(pts, np.ones(pts.shape[:2], bool), sigma, L, basis, chords_only=True)
    assert fit.rejected == 1 and not fit.chords[1, 8] and fit.chords[1, :8].all() and fit.chords[1, 9:13].all()
    # Same answer as leaving the chord out by hand.
    chords = np.ones(pts.shape[:2], bool)
    chords[1, 8] = False
    by_hand = fit_frames(pts, np.ones(pts.shape[:2], bool), sigma, L, basis, chords_only=True, chords=chords,
                         passes=-1)
    np.testing.assert_allclose(fit.coef, by_hand.coef, atol=1e-12)
