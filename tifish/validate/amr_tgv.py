"""Validation `amr-tgv`: the Taylor-Green vortex (2-D, extruded in z, periodic) on a
two-level hierarchy whose refined region (ratio 4) covers part of one vortex.

    u = U sin(kx) cos(ky) F(t),  v = -U cos(kx) sin(ky) F(t),  w = 0,  F = exp(-2νk²t)

Box [0, 2π)² × [0, π/2) with n0 × n0 × n0/4 level-0 cells; level 1 covers x/2π ∈
[0.125, 0.5], y/2π ∈ [0.25, 0.625] and all of z, so its coarse-fine boundary cuts across the
vortex where the velocity and its gradients are large. dt = 0.25 h_fine / (2U) (the fine
cells set the step), capped by `tifish.flow.cfl.stable_dt`'s viscous limit ν dt / h² ≤ 0.05
(at n0 = 64 the advective step alone gives 0.10: 12 ν dt / h² = 1.22 is beyond AB2's
stability bound of 1 and the run diverges near t = 0.3), Re = U/(kν) = 50, to t = T.

Velocities are finite-volume face means (`AMRFlow.set_velocity`): initialised with the exact
face means, so the composite field starts discretely divergence free, and compared with
them. (Point values would start the composite grid with an O(h) divergence on its
coarse-fine cells, whose projection costs more than all the time stepping.)

Metrics: ``order`` (L2 velocity error over the composite grid, level 0 and level 1 refined
together, the two finest runs), ``err_ratio`` (composite error over the error of the level-0 grid
alone, same dt and T; refinement must not make it worse; ``err_uniform_solver``: the uniform
`FlowSolver` on that grid, point-value error, as a cross-check), ``max_div``
(max |∇·u| h / U over the composite grid after the last projection), the errors, iterations.
"""
from __future__ import annotations

import math

import numpy as np

from tifish.validate.tgv import DENSITY, NU, SPEED, WAVENUMBER

PRESETS = {"quick": {"n0": (16, 32), "time": 0.1},
           "full": {"n0": (16, 32, 64), "time": 1.0}}
BOX = ((0.125, 0.25, 0.0), (0.5, 0.625, 1.0))      # fractions of the box
COURANT = 0.25


def exact(t: float, nu: float = NU):
    """The exact face-mean velocity ``fn(points (m, 3), c, h)`` at time t (s): the mean over
    the h × h face centred at each point (the finite-volume unknown; a face mean of
    sin(ky) over [y - h/2, y + h/2] is sin(ky) · sin(kh/2) / (kh/2))."""
    F = math.exp(-2.0 * nu * WAVENUMBER ** 2 * t)
    k, U = WAVENUMBER, SPEED

    def fn(X, c, h):
        mean = math.sin(k * h / 2) / (k * h / 2)
        if c == 0:
            return U * F * mean * np.sin(k * X[:, 0]) * np.cos(k * X[:, 1])
        if c == 1:
            return -U * F * mean * np.cos(k * X[:, 0]) * np.sin(k * X[:, 1])
        return np.zeros(len(X))
    return fn


def simulate(n0: int, t_end: float, ratio: int = 4, refined: bool = True,
             dt: float | None = None) -> dict:
    """Run the vortex on the hierarchy with n0 level-0 cells per 2π (``refined`` False:
    level 0 alone, the uniform grid) to ``t_end``; error and counts. dt: default from the
    finest cells."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.flow.cfl import stable_dt
    from tifish.flow.grid import real_type

    L = 2.0 * math.pi / WAVENUMBER
    cells0 = (n0, n0, n0 // 4)
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in BOX)
    boxes = [(lo, hi)] if refined else []
    hier = Hierarchy.from_boxes(cells0, L / n0, boxes, refine_ratio=ratio)
    dtype = real_type()
    import taichi as ti

    tol = 1e-5 if dtype == ti.f32 else 1e-10       # relative residual: f32 reaches ~1e-6
    flow = AMRFlow(hier, dtype, DENSITY, NU * DENSITY, tolerance=tol)
    flow.set_velocity(exact(0.0))
    flow.project(None)
    h_f = hier.finest.h
    if dt is None:      # the advective step of the finest cells within AB2's viscous limit
        dt = stable_dt(2.0 * SPEED, h_f, NU, COURANT)
    steps = int(math.ceil(t_end / dt - 1e-9))
    dt = t_end / steps
    its = 0
    for _ in range(steps):
        flow.step(dt)
        its += flow.last_iterations
    num, den = flow.velocity_error(exact(t_end))
    return {"n0": n0, "steps": steps, "error": num / den, "dt": dt,
            "max_div": flow.max_divergence() * h_f / SPEED,
            "iterations_per_step": its / steps, "cells": hier.active_cells_per_level()}


def run(preset: str = "quick") -> dict:
    """Validation case `amr-tgv` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime
    from tifish.validate import tgv

    if preset not in PRESETS:
        raise ValueError(f"amr-tgv: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    runs = [simulate(n, cfg["time"]) for n in cfg["n0"]]
    a, b = runs[-2], runs[-1]
    order = math.log(a["error"] / b["error"]) / math.log(b["n0"] / a["n0"])
    # the uniform grid at the level-0 spacing: the same solver without level 1, same dt
    uniform = simulate(b["n0"], cfg["time"], refined=False, dt=b["dt"])
    reference_uniform = tgv.simulate(b["n0"], cfg["time"])
    f64 = runtime.current()["precision"] == "f64"
    metrics = {
        "order": order,
        "err_ratio": b["error"] / uniform["error"],
        "max_div": max(r["max_div"] for r in runs),
        "errors": {str(r["n0"]): r["error"] for r in runs},
        "err_uniform": uniform["error"],
        "err_uniform_solver": reference_uniform["error"],
        "iterations_per_step": [r["iterations_per_step"] for r in runs],
        "cells_per_level": [r["cells"] for r in runs],
        "steps": [r["steps"] for r in runs],
        "precision": runtime.current()["precision"],
    }
    div_max = 1e-8 if f64 else 1e-4
    reference = {"order_min": 1.8, "err_ratio_max": 1.0, "max_div_max": div_max}
    passed = order >= 1.8 and metrics["err_ratio"] <= 1.0 and metrics["max_div"] <= div_max
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
