"""Validation `free-momentum`: a freely swimming larva in a closed box of fluid at rest.

The 3 dpf steady wave (`tifish.synth.steady`, 50 Hz, ramped from rest over one beat) deforms
the body; the coupling (`tifish.body.free`, ConstraintIB) moves it. Body and fluid start at
rest in a closed no-slip box, so the momentum of the box's contents stays zero: whatever the
body gains, the fluid outside it must carry the other way.

    P_body  = ρp V U                             (the deformation carries no momentum)
    P_fluid = ρf (Σ_faces u h³ − Σ_p I[u]_p ΔV_p)   the fluid outside the body: all the grid's
                                                  fluid minus the fluid the points cover

after every step (after the projection). ``momentum_drift`` = max_t |P_fluid + P_body| / max_t
|P_body|. What it measures: whether the rigid velocity the coupling gives the body is the
momentum the flow actually holds inside the body after the step (slip left by the direct
forcing and the projection, the pressure solve's tolerance). ``box_momentum`` (max |ρ Σ u h³|
over the same scale) is the discrete form of the identity ∫ u dV = ∮ x (u·n) dS = 0 of a
divergence-free field in a closed box. Must show: momentum_drift ≤ 1e-3.

Measured (quick, 16 cells/ℓ, 3 beats, dt 2.5e-5 s, pressure tolerance 1e-6): drift 4.0e-4,
box_momentum 1.1e-4. Where the drift was (one beat, per step): the forcing's reshaping passes
changed the sampled momentum by up to 0.019 of the peak before they were made to keep it
(`tifish.body.free`); what is left is the projection's change to it, 1.0e-3 at dt 5e-5 s and
2.6e-4 at 2.5e-5 s (second order: the pressure increment of the step, which the body's velocity,
set before the projection, sees a step late); the pressure tolerance 1e-3 of the other cases
adds a box momentum of 5e-3.
"""
from __future__ import annotations

import numpy as np

PRESETS = {
    # beats of the wave, cells per body length, margin (ℓ), time step (s); quick is
    # free-larva quick's grid. The step: the drift left is the pressure solve's increment
    # within the step, which the body's velocity (set before the projection) sees one step
    # late, second order in dt: one beat at 16 cells/ℓ gives 1.02e-3 at 5e-5 s (the ci
    # preset's step), 2.6e-4 at 2.5e-5 s.
    "quick": {"cycles": 3.0, "cells_per_length": 16.0, "margin": 0.4, "dt": 2.5e-5},
    "full": {"cycles": 3.0, "cells_per_length": 28.0, "margin": 0.6, "dt": 2.5e-5},
}
#: relative divergence left by the pressure solve (SPEC: rms(h ∇·u) / rms|u|). The fluid's
#: momentum in the box is the first moment of that divergence, so the 1e-3 of the flow cases
#: leaves box_momentum ≈ 5e-3 of the body's: tighter here, the case measures the coupling.
PRESSURE_TOLERANCE = 1e-6
TOLERANCE = 1e-3


def grid_momentum(solver) -> np.ndarray:
    """ρ Σ_faces u h³ (3,), kg m/s: the momentum of all the fluid on the grid."""
    from tifish.kernels import ib as kib

    g = solver.grid
    return solver.density * g.h ** 3 * np.array([kib.face_sum(f) for f in (g.u, g.v, g.w)])


def inside_momentum(solver, body) -> np.ndarray:
    """ρ Σ_p I[u]_p ΔV_p (3,), kg m/s: the fluid momentum the body's points cover."""
    from tifish.kernels import ib as kib

    body.slip_now(solver)  # interpolates the current velocity into body.Ui
    return solver.density * np.asarray(kib.weighted_sum(body.Ui, body.dV), dtype=float)


def free_larva_run(cycles: float, cells_per_length: float, margin: float = 0.5,
                   pressure_tolerance: float = 1e-3, on_step=None, dt: float | None = None):
    """A FreeFlowRun of the 3 dpf steady wave for ``cycles`` beats; ``on_step(run)`` after
    every flow step; dt (s) caps the preset's step. Returns the run (stepped to the end,
    stress not sampled)."""
    from dataclasses import replace

    from tifish.run import runtime
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.free_loop import FreeFlowRun
    from tifish.synth.steady import steady_swimmer

    if runtime.current() is None:
        runtime.init(quiet=True)
    seq = steady_swimmer(cycles=cycles)
    cfg = load_preset("ci", cells_per_length=cells_per_length, margin=margin,
                      pressure_tolerance=pressure_tolerance)
    if dt is not None:
        cfg = replace(cfg, max_dt=min(cfg.max_dt, float(dt)))
    run = FreeFlowRun(BodyKinematics(seq), cfg)
    n = int(np.ceil((run.t_end - run.t_start) / run.time_step()))
    dt = (run.t_end - run.t_start) / n
    for _ in range(n):
        run.solver.step(dt)
        run.steps += 1
        if on_step is not None:
            on_step(run)
    run.time = run.solver.time
    return run


def run(preset: str = "quick") -> dict:
    """Validation case `free-momentum` (docs/interfaces.md contract)."""
    if preset not in PRESETS:
        raise ValueError(f"free-momentum: preset must be one of {sorted(PRESETS)}")
    c = PRESETS[preset]
    rows = []

    def record(r):
        grid = grid_momentum(r.solver)
        inside = inside_momentum(r.solver, r.body)
        rows.append(np.concatenate([grid, inside, r.body.momentum()]))

    fr = free_larva_run(c["cycles"], c["cells_per_length"], c["margin"],
                        pressure_tolerance=PRESSURE_TOLERANCE, on_step=record, dt=c["dt"])
    a = np.array(rows)
    grid, inside, body = a[:, 0:3], a[:, 3:6], a[:, 6:9]
    scale = float(np.max(np.linalg.norm(body, axis=1)))
    fluid = grid - inside
    drift = float(np.max(np.linalg.norm(fluid + body, axis=1)) / scale)
    ell = fr.kin.length
    traj = fr.body.trajectory_arrays()
    metrics = {"momentum_drift": drift,
               "box_momentum": float(np.max(np.linalg.norm(grid, axis=1)) / scale),
               "body_peak_momentum": scale,
               "travel_over_length": float(np.linalg.norm(traj["centre"][-1] - traj["centre"][0])
                                           / ell),
               "max_slip": float(fr.body.slip), "steps": int(fr.steps),
               "cells": int(np.prod(fr.domain.shape)), "points": int(fr.body.n),
               "cycles": c["cycles"], "cells_per_length": c["cells_per_length"],
               "dt": float((fr.t_end - fr.t_start) / fr.steps)}
    return {"metrics": metrics, "reference": {"momentum_drift_max": TOLERANCE,
                                              "expected": "zero (closed box at rest)"},
            "passed": bool(drift <= TOLERANCE)}
