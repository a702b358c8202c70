"""Validation case `cantilever`: the Beléndez et al. (2003) steel ruler under tip load and
self weight, by the forward beam integrator, against an independent elastica solve.

Ruler: L = 0.300 m, Y = 200 GPa, section 30.4 mm × 0.78 mm, tip load 3.92 N, self weight
1.85 N/m (its mass per length is taken as 1.85/g), clamped horizontally at s = 0. Loads are
ramped smoothly from zero over 5 s and held 5 s; backward Euler (plus light Kelvin-Voigt
damping) lets the vibration die out, so the final state is the static one.

Reference: the static elastica as a boundary-value problem (scipy solve_bvp), with no forward
code in common: θ(0) = 0, θ'(L) = 0, EI θ'' = (P + q (L − s)) cos θ, x' = cos θ, y' = sin θ.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_bvp

from tifish.beam.forward import HookeanBeam, integrate
from tifish.beam.loads import distributed, smooth_ramp, tip_load

LENGTH = 0.300
YOUNG = 200e9
WIDTH = 30.4e-3
THICKNESS = 0.78e-3
TIP_LOAD = 3.92
WEIGHT = 1.85
G = 9.81


def elastica(length: float, EI: float, tip: float, weight: float = 0.0, n: int = 201
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Static elastica of a cantilever clamped horizontally at s = 0 under a downward tip force
    ``tip`` (N) and downward distributed weight ``weight`` (N/m). Returns s (n,), x, y (n,) m."""
    s = np.linspace(0.0, length, n)

    def rhs(s_, y):
        th, k = y[0], y[1]
        return np.vstack([k, (tip + weight * (length - s_)) * np.cos(th) / EI,
                          np.cos(th), np.sin(th)])

    def bc(ya, yb):
        return np.array([ya[0], yb[1], ya[2], ya[3]])

    # continuation in load: the small-deflection answer seeds the next
    guess = np.zeros((4, n))
    guess[2] = s
    sol = None
    for frac in np.linspace(0.2, 1.0, 5):
        def rhs_f(s_, y, frac=frac):
            out = rhs(s_, y)
            out[1] *= frac
            return out
        sol = solve_bvp(rhs_f, bc, s, guess, tol=1e-10, max_nodes=100000)
        if not sol.success:
            raise RuntimeError(f"elastica BVP failed: {sol.message}")
        guess = sol.sol(s)
    y = sol.sol(s)
    return s, y[2], y[3]


def ruler_beam(n_segments: int = 40, damping: float = 0.01, ramp_time: float = 5.0) -> HookeanBeam:
    """The steel ruler as a clamped Hookean beam with ramped tip load and self weight."""
    A = WIDTH * THICKNESS
    I = WIDTH * THICKNESS**3 / 12.0
    mu = WEIGHT / G
    ramp = smooth_ramp(ramp_time)
    const = lambda v: (lambda s: np.full(np.size(s), v))
    return HookeanBeam(length=LENGTH, n_segments=n_segments, mu=const(mu), j=const(mu / A * I),
                       YA=const(YOUNG * A), YI=const(YOUNG * I), clamped=True, damping=damping,
                       distributed=distributed([0.0, -WEIGHT], ramp),
                       tip=tip_load([0.0, -TIP_LOAD], ramp))


def run(preset: str = "quick") -> dict:
    """Run the case. preset "quick": 40 segments, dt 0.05 s; "full": 80 segments, dt 0.01 s."""
    K, dt = (40, 0.05) if preset == "quick" else (80, 0.01)
    beam = ruler_beam(K)
    sol = integrate(beam, 10.0, dt, save_every=int(round(1.0 / dt)))
    tip = sol.x[-1, -1]
    dx, dy = float(tip[0] - LENGTH), float(tip[1])
    EI = YOUNG * WIDTH * THICKNESS**3 / 12.0
    _, xe, ye = elastica(LENGTH, EI, TIP_LOAD, WEIGHT)
    err = float(np.hypot(tip[0] - xe[-1], tip[1] - ye[-1]) / LENGTH)
    # still moving at the end? (the static answer needs the vibration to have died out)
    drift = float(np.linalg.norm(sol.x[-1, -1] - sol.x[-2, -1]) / LENGTH)
    return {
        "metrics": {"tip_dx_m": dx, "tip_dy_m": dy, "err_vs_elastica": err,
                    "tip_drift_last_s": drift},
        "reference": {"tip_dx_m": float(xe[-1] - LENGTH), "tip_dy_m": float(ye[-1]),
                      "err_vs_elastica_max": 0.005, "source": "elastica BVP (scipy solve_bvp)"},
        "passed": bool(err <= 0.005 and drift < 1e-4),
    }
