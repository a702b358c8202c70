"""Inverse beam dynamics: rigid motion gives zero loads, statics, LM equals linear solve."""
from __future__ import annotations

import numpy as np
import pytest

from tifish.beam.equations import BeamFrames
from tifish.beam.inverse import solve

L = 3.8e-3
S = 60


def _fd(fun, t, h):
    # 8th-order central differences: first and second derivative of an analytic function
    c1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
    c2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
    vals = np.array([fun(t + k * h) for k in range(-4, 5)])
    return (np.tensordot(c1, vals, 1) / h, np.tensordot(c2, vals, 1) / h**2)


def _rot(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def test_rigid_accelerating_rotating_body_has_no_internal_load():
    """A curved rigid body moves and spins in the world; it is described in a frame that moves
    and spins differently, so r, ṙ, r̈ and θ̈ are all non-zero. The applied load is exactly the
    world-frame inertial load (from finite differences of world positions): N, Q, M must vanish."""
    s = np.linspace(0, L, S)
    mu = 1e-4 * (1 + np.sin(np.pi * s / L))
    j = 1e-12 * (1 + s / L)
    kappa0 = 300.0 * np.cos(2 * s / L)            # fixed body shape, body axes
    th0 = np.concatenate([[0], np.cumsum(0.5 * (kappa0[1:] + kappa0[:-1]) * np.diff(s))])
    # body shape by the exact integral of cos/sin on a fine grid, then sampled
    sf = np.linspace(0, L, 20001)
    thf = np.interp(sf, s, th0)
    xf = np.concatenate([[0], np.cumsum(np.cos(0.5 * (thf[1:] + thf[:-1])) * np.diff(sf))])
    yf = np.concatenate([[0], np.cumsum(np.sin(0.5 * (thf[1:] + thf[:-1])) * np.diff(sf))])
    rho0 = np.stack([np.interp(s, sf, xf), np.interp(s, sf, yf)], axis=-1)

    def phi_b(t): return 0.3 * np.sin(40 * t) + 5 * t**2
    def X_b(t): return np.array([0.02 * t + 0.01 * t**2, 0.003 * np.sin(30 * t)])
    def phi_f(t): return -0.2 * np.cos(25 * t) + 2 * t
    def X_f(t): return np.array([0.004 * np.cos(20 * t), 0.01 * t**3])

    def world(t): return X_b(t) + rho0 @ _rot(phi_b(t)).T
    def head(t): return (world(t) - X_f(t)) @ _rot(phi_f(t))   # R_fᵀ applied to each row
    def theta_h(t): return th0 + phi_b(t) - phi_f(t)

    t0, h = 0.037, 2e-3
    r = head(t0)
    rdot, rddot = _fd(head, t0, h)
    _, thdd = _fd(theta_h, t0, h)
    _, a_world = _fd(world, t0, h)
    _, a_frame = _fd(X_f, t0, h)
    om, al = _fd(phi_f, t0, h)
    _, alb = _fd(phi_b, t0, h)
    R = _rot(phi_f(t0))
    force = mu[:, None] * (a_world @ R)             # head components of μ a_world
    moment = j * alb
    fr = BeamFrames(s=s, length=L, mu=mu, j=j, r=r, rdot=rdot, rddot=rddot, theta=theta_h(t0),
                    thetaddot=thdd, a0=a_frame @ R, omega=om, alpha=al, force=force,
                    moment=moment, kappa=kappa0)
    res = solve(fr)
    scale = np.max(mu) * np.max(np.abs(a_world)) * L**2
    assert np.max(np.abs(res.M)) < 1e-9 * scale
    assert np.max(np.abs(res.Q)) < 1e-9 * scale / L
    assert np.max(np.abs(res.N)) < 1e-9 * scale / L
    # and the check is not vacuous: the fictitious load is what balances the applied load
    assert np.max(np.abs(force)) > 1e-3 * np.max(mu) * np.max(np.abs(a_world))
    res_nofict = solve(BeamFrames(s=s, length=L, mu=mu, j=j, r=r, rdot=rdot, rddot=rddot,
                                  theta=theta_h(t0), thetaddot=thdd, a0=[0, 0], omega=0,
                                  alpha=0, force=force, moment=moment, kappa=kappa0))
    assert np.max(np.abs(res_nofict.M)) > 1e-3 * scale


def test_static_free_free_beam_polynomial_load():
    """Straight beam at rest, self-equilibrated polynomial load. Statics (Q' + f_y = 0,
    M' + Q = 0, N' + f_x = 0, zero at both ends) give M = c s²(ℓ−s)², Q = −M', f_y = M'',
    N = c₂ s(ℓ−s), f_x = −N': all exactly representable by the quintic splines."""
    s = np.linspace(0, L, S)
    c, c2 = 2e-2 / L**4 * 1e-6, 1e-6 / L**2
    M = c * s**2 * (L - s)**2
    Q = -c * (2 * s * (L - s)**2 - 2 * s**2 * (L - s))
    fy = c * (2 * (L - s)**2 - 8 * s * (L - s) + 2 * s**2)
    N = c2 * s * (L - s)
    fx = -c2 * (L - 2 * s)
    z = np.zeros((S, 2))
    fr = BeamFrames(s=s, length=L, mu=1e-4, j=1e-12, r=np.stack([s, 0 * s], -1), rdot=z,
                    rddot=z, theta=0 * s, thetaddot=0 * s, a0=[0, 0], omega=0, alpha=0,
                    force=np.stack([fx, fy], -1), moment=0 * s)
    res = solve(fr)
    assert np.max(np.abs(res.M[0] - M)) < 1e-10 * np.max(np.abs(M))
    assert np.max(np.abs(res.Q[0] - Q)) < 1e-10 * np.max(np.abs(Q))
    assert np.max(np.abs(res.N[0] - N)) < 1e-10 * np.max(np.abs(N))
    assert res.residual[0] < 1e-12


def _random_frames(T, seed=1):
    rng = np.random.default_rng(seed)
    s = np.linspace(0, L, S)
    sig = s / L
    th = np.stack([rng.normal() * np.sin(np.pi * sig * rng.uniform(1, 3)) for _ in range(T)])
    r = np.stack([np.stack([s, 0.2 * L * np.sin(3 * sig + k)], -1) for k in range(T)])
    def field(): return rng.normal(size=(T, 1, 1)) * np.sin(np.pi * sig[None, :, None] * np.arange(1, 3))
    return BeamFrames(s=s, length=L, mu=1e-4 * (1 - 0.5 * sig), j=1e-12, r=r,
                      rdot=field() * 0.1, rddot=field() * 10, theta=th,
                      thetaddot=rng.normal(size=(T, S)) * 100, a0=rng.normal(size=(T, 2)),
                      omega=rng.normal(size=T) * 30, alpha=rng.normal(size=T) * 1000,
                      force=field() * 1e-3, moment=rng.normal(size=(T, S)) * 1e-9)


def test_lm_equals_linear_least_squares():
    fr = _random_frames(4)
    lin = solve(fr, "linear")
    lm = solve(fr, "lm")
    for a, b in ((lin.N, lm.N), (lin.Q, lm.Q), (lin.M, lm.M)):
        assert np.max(np.abs(a - b)) <= 1e-8 * np.max(np.abs(a))
    assert np.allclose(lin.residual, lm.residual, rtol=1e-8)
    assert np.all(lin.residual > 1e-3)    # an inconsistent load really is fitted, not matched


def test_linear_solve_is_the_least_squares_minimum():
    """Second method: numpy.linalg.lstsq on the same (unnormalised-in-frames) system."""
    from tifish.beam.inverse import linear_system
    fr = _random_frames(3, seed=7)
    res = solve(fr)
    A, b, q = linear_system(fr)
    for i in range(3):
        x = np.linalg.lstsq(A[i], b[i], rcond=None)[0]
        assert np.isclose(np.sqrt(np.mean((A[i] @ x - b[i])**2)), res.residual[i], rtol=1e-10)


def test_station_residuals_are_the_fits_rows():
    """Their RMS per frame is `solve`'s residual (Levenberg-Marquardt: a second solver); a
    point load on a free end (one station's force, which zero-ended N and Q cannot carry)
    shows where it sits: the largest residual at that end."""
    from tifish.beam.inverse import station_residuals

    fr = _random_frames(3, seed=5)
    r = station_residuals(fr)
    assert r.shape == (3, 3, S)
    np.testing.assert_allclose(np.sqrt(np.mean(r.reshape(3, -1) ** 2, axis=1)),
                               solve(fr, "lm").residual, rtol=1e-8)
    s = np.linspace(0, L, S)
    z = np.zeros((S, 2))
    force = np.zeros((S, 2))
    force[-1, 1] = 1e-3
    tip = BeamFrames(s=s, length=L, mu=1e-4, j=1e-12, r=np.stack([s, 0 * s], -1), rdot=z,
                     rddot=z, theta=0 * s, thetaddot=0 * s, a0=[0, 0], omega=0, alpha=0,
                     force=force, moment=0 * s)
    per_station = np.sqrt(np.mean(station_residuals(tip)[0] ** 2, axis=0))
    assert np.argmax(per_station) >= S - 2
