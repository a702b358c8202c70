"""Validation `larva-uniform`: the synthetic steady swimmer on a coarse uniform grid.

The deforming body of `tifish.synth.steady.steady_swimmer` (3 dpf, 50 Hz, amplitude ramped up
over the first tail beat) is carried by its Lagrangian point cloud (`tifish.body.cloud.
BodyCloud`, spacing 0.75 h) through water at rest in a closed box (free-slip walls) that holds
the whole motion plus a margin; the immersed boundary (tifish/flow/ib.py) forces the fluid
to the body velocity every step, for two tail beats. Metrics:

- ``max_div``: largest |∇·u| (1/s) after any step's projection, and ``max_div_h_over_u``, the
  same times h / U_tail (dimensionless); ``max_residual``: largest value over the steps of
  the solver's stopping measure rms(h ∇·u) / rms|u| (``FlowSolver.last_divergence``), which
  must stay at its tolerance (``tolerance``); ``max_residual_over_div_u_star`` the same
  residual relative to the divergence of u* (large only while the motion ramps up from rest
  and ∇·u* itself is tiny);
- ``force_smoothness``: largest step-to-step jump of the total force |F_{n+1} - F_n| over the
  amplitude of the force, max_n |F_n - mean F| (vectors, after the first step);
- ``peak_force`` (N), ``steps``, ``cells``, ``points``.
Passes when the run stays finite, the residual stays within its tolerance and the force
history has no jump larger than 10 % of its amplitude.
"""
from __future__ import annotations

import time

import numpy as np

PRESETS = {
    # cells per body length, margin around the motion (body lengths), tail beats, Courant
    "quick": {"cells_per_length": 32, "margin": 0.25, "beats": 2.0, "cfl": 0.3},
    "full": {"cells_per_length": 64, "margin": 0.4, "beats": 2.0, "cfl": 0.3},
}
DENSITY = 1000.0
VISCOSITY = 0.8301e-3   # Pa s (SPEC.md section 8)
SMOOTHNESS_LIMIT = 0.1


def body_volume(morph, length: float, n: int = 4001) -> float:
    """∫₀ˡ A(s) ds, m³ (elliptical sections, SPEC.md section 2)."""
    s = np.linspace(0.0, length, n)
    return float(np.trapezoid(morph.area(s), s))


def force_smoothness(force: np.ndarray) -> float:
    """max_n |F_{n+1} - F_n| / max_n |F_n - mean F| for a history (T,3) (T ≥ 3)."""
    jump = np.linalg.norm(np.diff(force, axis=0), axis=1).max()
    amp = np.linalg.norm(force - force.mean(0), axis=1).max()
    return float(jump / max(amp, 1e-300))


def run(preset: str = "quick") -> dict:
    """Validation case `larva-uniform` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"larva-uniform: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    from tifish.body.cloud import BodyCloud, ib_inset
    from tifish.body.kinematics import BodyKinematics
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import ImmersedBody
    from tifish.flow.solver import FlowSolver
    from tifish.synth.steady import steady_swimmer

    c = PRESETS[preset]
    frequency = 50.0
    t_end = c["beats"] / frequency
    seq = steady_swimmer(frequency=frequency, cycles=c["beats"] + 0.2)
    kin = BodyKinematics(seq)
    length = kin.length
    h = length / c["cells_per_length"]
    cloud = BodyCloud(kin, 0.75 * h, inset=ib_inset(0.75 * h, h))
    # Box: the bounding box of the points over the run plus the margin on every side.
    samples = np.linspace(0.0, t_end, 41)
    pts = np.concatenate([cloud.positions(t) for t in samples])
    lo = pts.min(0) - c["margin"] * length
    hi = pts.max(0) + c["margin"] * length
    # Sides rounded up to multiples of 8 cells (centred) so the multigrid halves three times.
    shape = tuple(8 * int(np.ceil((b - a) / h / 8)) for a, b in zip(lo, hi))
    lo = 0.5 * (lo + hi) - 0.5 * h * np.asarray(shape)
    grid = Grid(shape, h, tuple(lo))
    solver = FlowSolver(grid, DENSITY, VISCOSITY, Boundary.closed_box(slip=True),
                        tolerance=1e-3)
    body = ImmersedBody.from_cloud(cloud, body_volume(kin.morphology, length))
    solver.forcings.append(body)
    # Speed scale for the time step: the largest point speed over the run.
    u_tail = max(np.linalg.norm(cloud.velocities(t), axis=1).max() for t in samples)
    t0 = time.perf_counter()
    max_div = 0.0
    max_res = 0.0
    steps = 0
    finite = True
    # One fixed step (direct forcing divides the slip by dt: a changing step jolts the force).
    dt_visc = 0.05 * h * h / solver.nu      # AB2 diffusion limit is 1/12; keep a margin
    n_steps = int(np.ceil(t_end / min(c["cfl"] * h / u_tail, solver.cfl_dt(c["cfl"]), dt_visc)))
    dt = t_end / n_steps
    residuals, rel_residuals, cycles = [], [], []
    for _ in range(n_steps):
        solver.step(dt)
        steps += 1
        max_div = max(max_div, solver.max_divergence())
        # The solver's stopping test: rms(h ∇·u) ≤ tolerance · rms|u| (FlowSolver docs).
        residuals.append(solver.last_divergence)
        rel_residuals.append(solver.last_residual)
        cycles.append(solver.last_cycles)
        if not np.all(np.isfinite(body.force)):
            finite = False
            break
    wall = time.perf_counter() - t0
    max_res = float(max(residuals))
    _, force, _ = body.force_history()
    smooth = force_smoothness(force[1:]) if finite and len(force) > 3 else float("inf")
    metrics = {"max_div": max_div, "max_div_h_over_u": max_div * h / u_tail,
               "max_residual": max_res, "max_residual_over_div_u_star": float(max(rel_residuals)),
               "max_cycles": int(max(cycles)),
               "force_smoothness": smooth,
               "peak_force": float(np.linalg.norm(force, axis=1).max()) if finite else None,
               "steps": steps, "cells": grid.n_cells, "points": len(cloud),
               "h": h, "tail_speed": u_tail, "run_s": wall, "slip_last": body.slip}
    reference = {"tolerance": solver.tolerance, "smoothness_limit": SMOOTHNESS_LIMIT,
                 "beats": c["beats"], "frequency": frequency,
                 "shape": list(shape), "cells_per_length": c["cells_per_length"]}
    passed = finite and max_res <= 1.01 * solver.tolerance and smooth <= SMOOTHNESS_LIMIT
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
