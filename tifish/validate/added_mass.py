"""Validation `added-mass`: a sphere oscillating in fluid at rest, against the exact unsteady
Stokes solution (Stokes 1851; Landau & Lifshitz, Fluid Mechanics, §24 problem 5).

A sphere of radius R moves as x(t) = A (1 − cos ωt) (velocity U = A ω sin ωt, from rest) in a
closed box of fluid at rest (free-slip walls 3 D from its centre). At small amplitude the
force on it is, once the start has faded,

    F = −C_v U − C_a dU/dt,   C_v = 6πµR (1 + R/δ),   C_a = ½ ρ V (1 + 9δ/(2R)),

δ = √(2ν/ω) the Stokes layer: C_a is the added mass ½ρV and the Basset history's in-phase
part. The immersed boundary's force (the direct forcing's impulse and the momentum of the
fluid it holds, `tifish.flow.ib.ImmersedBody`) is fitted to that form over the last two
periods; ``ca_rel_err`` and ``cv_rel_err`` per grid, and ``radius_shift_over_h``: the radius
R_eff that gives the fitted C_a, as (R_eff − R)/h, the regularised body's effective extra
size in cells (the retraction `tifish.flow.ib.RETRACTION` was calibrated on Stokes drag
only; a fish's fin load is mostly added mass, so this is the figure that sets how fast its
bending moments converge).

Set-up (non-dimensional): D = 1, ρ = 1, ω = 2π, δ/R = 0.2 (ν = δ²ω/2), A = 0.05 D (Keulegan-
Carpenter number 2πA/D = 0.31, oscillatory Reynolds number AωD/ν = 10).
"""
from __future__ import annotations

import math
import time

import numpy as np

PRESETS = {
    "quick": {"sizes": (8, 12), "periods": 3},
    "full": {"sizes": (8, 12, 16), "periods": 4},
}
D = 1.0
R = 0.5 * D
RHO = 1.0
OMEGA = 2.0 * math.pi
DELTA = 0.2 * R
NU = 0.5 * DELTA ** 2 * OMEGA
AMPLITUDE = 0.05 * D
BOX = 6.0 * D
TOLERANCE = 0.05


def exact_coefficients(radius: float = R, nu: float = NU, omega: float = OMEGA,
                       rho: float = RHO) -> tuple[float, float]:
    """(C_v N s/m, C_a kg) of the unsteady Stokes force on a sphere (module docstring)."""
    delta = math.sqrt(2.0 * nu / omega)
    volume = 4.0 / 3.0 * math.pi * radius ** 3
    return (6.0 * math.pi * rho * nu * radius * (1.0 + radius / delta),
            0.5 * rho * volume * (1.0 + 4.5 * delta / radius))


def effective_radius(c_a: float) -> float:
    """The radius whose exact C_a is ``c_a`` (C_a grows monotonically with R)."""
    from scipy.optimize import brentq

    return float(brentq(lambda r: exact_coefficients(r)[1] - c_a, 1e-3 * R, 3.0 * R))


def fit_coefficients(t: np.ndarray, force: np.ndarray, window: float) -> tuple[float, float]:
    """Least-squares (C_v, C_a) of F = −C_v U − C_a dU/dt over the last ``window`` seconds."""
    m = t > t[-1] - window
    U = AMPLITUDE * OMEGA * np.sin(OMEGA * t[m])
    dU = AMPLITUDE * OMEGA ** 2 * np.cos(OMEGA * t[m])
    A = np.stack([-U, -dU], axis=1)
    (cv, ca), *_ = np.linalg.lstsq(A, force[m], rcond=None)
    return float(cv), float(ca)


def oscillating_sphere(d_over_h: int, periods: int, retraction: float | None = None) -> dict:
    """One run at D/h = d_over_h over ``periods`` periods: the fitted coefficients and figures.
    retraction: the cloud's, in cells (default `tifish.flow.ib.RETRACTION`)."""
    import tifish
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import RETRACTION, ImmersedBody
    from tifish.flow.solver import FlowSolver
    from tifish.run import runtime

    if runtime.current() is None:
        tifish.init()
    h = D / d_over_h
    n = 8 * int(math.ceil(BOX / h / 8))
    grid = Grid((n, n, n), h, (-0.5 * n * h,) * 3)
    solver = FlowSolver(grid, RHO, RHO * NU, Boundary.closed_box(slip=True), tolerance=1e-4)
    pos0, vol = sphere_cloud(R, 0.75 * h, retraction=(RETRACTION if retraction is None
                                                      else retraction) * h)

    def motion(t: float):
        x = AMPLITUDE * (1.0 - math.cos(OMEGA * t))
        u = AMPLITUDE * OMEGA * math.sin(OMEGA * t)
        return pos0 + np.array([x, 0.0, 0.0]), np.tile([u, 0.0, 0.0], (len(pos0), 1))

    body = ImmersedBody(pos0, vol, motion=motion)
    solver.forcings.append(body)
    speed = AMPLITUDE * OMEGA
    period = 2.0 * math.pi / OMEGA
    dt_max = min(0.3 * h / speed, 0.05 * h * h / NU)
    per = int(math.ceil(period / dt_max))
    dt = period / per
    start = time.perf_counter()
    for _ in range(per * periods):
        solver.step(dt)
    wall = time.perf_counter() - start
    t, force, _ = body.force_history()
    cv, ca = fit_coefficients(t, force[:, 0], 2.0 * period)
    cv_ex, ca_ex = exact_coefficients()
    r_eff = effective_radius(ca)
    return {"d_over_h": d_over_h, "cv": cv, "ca": ca, "cv_rel_err": cv / cv_ex - 1.0,
            "ca_rel_err": ca / ca_ex - 1.0, "radius_shift_over_h": (r_eff - R) / h,
            "steps": per * periods, "cells": n ** 3, "wall_s": wall,
            "max_div": float(solver.max_divergence())}


def run(preset: str = "quick") -> dict:
    """Validation case `added-mass` (docs/interfaces.md contract)."""
    if preset not in PRESETS:
        raise ValueError(f"added-mass: preset must be one of {sorted(PRESETS)}")
    p = PRESETS[preset]
    runs = [oscillating_sphere(n, p["periods"]) for n in p["sizes"]]
    errs = [abs(r["ca_rel_err"]) for r in runs]
    metrics = {"runs": runs, "ca_rel_err": runs[-1]["ca_rel_err"],
               "cv_rel_err": runs[-1]["cv_rel_err"],
               "radius_shift_over_h": runs[-1]["radius_shift_over_h"],
               "ca_order": (math.log(errs[-2] / errs[-1]) / math.log(runs[-1]["d_over_h"]
                                                                     / runs[-2]["d_over_h"]))
               if errs[-1] > 0 else float("nan")}
    cv_ex, ca_ex = exact_coefficients()
    reference = {"cv_exact": cv_ex, "ca_exact": ca_ex, "added_mass": 0.5 * RHO * math.pi / 6,
                 "delta_over_R": DELTA / R, "source": "Stokes 1851; Landau & Lifshitz §24",
                 "tolerance": TOLERANCE}
    return {"metrics": metrics, "reference": reference,
            "passed": bool(abs(metrics["ca_rel_err"]) <= TOLERANCE)}
