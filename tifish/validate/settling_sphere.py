"""Validation `settling-sphere`: ten Cate et al. 2002 (Phys. Fluids 14, 4012), a sphere settling
in a closed box of silicone oil, moved by the free-body coupling (`tifish.body.free`).

Sphere d = 15 mm, ρp = 1120 kg/m³, released from rest with its centre 127.5 mm above the bottom
(a 120 mm gap) and 50 mm from the four side walls of a closed no-slip box 100 × 100 × 160 mm;
gravity 9.81 m/s² down. Oils (ρf kg/m³, µf Pa s) and the maximum settling speed measured in
the box (their Table 2; Table 1's u∞ are unbounded-fluid estimates):

    E1 (970, 0.373) 0.035986    E2 (965, 0.212) 0.05718
    E3 (962, 0.113) 0.087269    E4 (960, 0.058) 0.12224   m/s

ρp/ρf = 1.155–1.167, below the ≈ 1.2 where explicit Uhlmann coupling fails, so the run also tests
that the coupling is stable there. All six degrees of freedom are free (the sphere should not
turn: ``max_spin`` reports it). The grid is uniform, the box 5k × 5k × 8k cells; the step is
fixed, dt = min(0.3 h / u_ref, 0.05 h² / ν) with u_ref = 1.25 × the measured u_max (only
to size the step), since direct forcing prefers an unchanging step (`tifish.validate._sphere`).
The run stops when the gap below the sphere is a quarter diameter, or at ``t_max``.

Metrics per oil (prefix e1_ … e4_): ``u_max`` (m/s), ``u_max_rel_err`` against Table 2, the time
of the maximum, ``u_at_gap_1d_over_u_max`` (the slowdown one diameter above the bottom: the wall
approach), ``max_spin`` (rad/s). Must show: |u_max_rel_err| ≤ 5 % for every oil run (quick: E4
only, the cheapest; full: all four; both at D/h = 6, the grid of the measurements so far).
Measured (D/h 6, two forcing passes that keep both the grid's and the sampled momentum,
`tifish validate settling-sphere --preset full`, 444 s): u_max_rel_err E1 −2.9 %, E2 +1.1 %,
E3 +0.8 %, E4 +2.2 %; max_spin 0.0015–0.019 rad/s (with the grid's momentum alone: −2.7 %,
+1.2 %, +0.5 %, −0.4 %). Not compared yet: the velocity histories (their figures are not
digitised here); ``u_at_gap_1d_over_u_max`` is reported without a reference.
"""
from __future__ import annotations

import time

import numpy as np

DIAMETER = 15e-3
SPHERE_DENSITY = 1120.0
BOX = (0.100, 0.100, 0.160)
START_GAP = 0.120
GRAVITY = 9.81
OILS = {
    "e1": (970.0, 0.373, 0.035986),
    "e2": (965.0, 0.212, 0.05718),
    "e3": (962.0, 0.113, 0.087269),
    "e4": (960.0, 0.058, 0.12224),
}
PRESETS = {
    # oils, k (the box is 5k x 5k x 8k cells: k = 12 is D/h = 9), t_max s
    # quick shares its 40 x 40 x 64 grid with tests/test_free.py (compiled kernels are cached
    # per grid)
    "quick": {"oils": ("e4",), "k": 8, "t_max": 2.0},
    "full": {"oils": ("e1", "e2", "e3", "e4"), "k": 8, "t_max": 5.0},
}
TOLERANCE = 0.05


def settle(density: float, viscosity: float, u_ref: float, k: int, t_max: float,
           log_every: int = 0) -> dict:
    """One settling run in the oil (density kg/m³, viscosity Pa s); u_ref m/s sizes the step.
    Returns the history (time s, height of the centre m, vertical velocity m/s, spin rad/s)
    and set-up figures."""
    from tifish.run import runtime
    from tifish.body.free import ALL_SIX, FreeBody, rigid_shape
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import RETRACTION
    from tifish.flow.solver import FlowSolver

    if runtime.current() is None:
        runtime.init(quiet=True)
    shape = (5 * k, 5 * k, 8 * k)
    h = BOX[0] / shape[0]
    grid = Grid(shape, h, (-0.5 * BOX[0], -0.5 * BOX[1], 0.0))
    solver = FlowSolver(grid, density, viscosity, Boundary.closed_box(), tolerance=1e-3)
    pos, vol = sphere_cloud(0.5 * DIAMETER, 0.75 * h, retraction=RETRACTION * h)
    z0 = START_GAP + 0.5 * DIAMETER
    body = FreeBody(rigid_shape(pos), vol, 0.0, (0.0, 0.0, z0), (1.0, 0.0, 0.0, 0.0),
                    SPHERE_DENSITY, gravity=(0.0, 0.0, -GRAVITY), translation=ALL_SIX[0],
                    rotation=ALL_SIX[1])
    solver.forcings.append(body)
    nu = viscosity / density
    dt = min(0.3 * h / u_ref, 0.05 * h * h / nu)
    rows = [(0.0, z0, 0.0, 0.0)]
    start = time.perf_counter()
    while solver.time < t_max and body.position[2] - 0.5 * DIAMETER > 0.25 * DIAMETER:
        solver.step(dt)
        rows.append((solver.time, body.position[2], body.velocity[2],
                     float(np.linalg.norm(body.angular_velocity))))
        if not np.all(np.isfinite(body.velocity)):
            break
        if log_every and len(rows) % log_every == 0:
            print(f"t={solver.time:.3f} z={body.position[2] * 1e3:.2f} mm "
                  f"u={body.velocity[2]:.5f} slip={body.slip:.2g} "
                  f"wall={time.perf_counter() - start:.0f}s", flush=True)
    a = np.array(rows)
    return {"time": a[:, 0], "height": a[:, 1], "velocity": a[:, 2], "spin": a[:, 3],
            "dt": dt, "h": h, "steps": len(rows) - 1, "points": len(pos),
            "cells": grid.n_cells, "wall_s": time.perf_counter() - start}


def oil_metrics(run: dict, u_measured: float) -> dict:
    """u_max and the comparison figures of one oil's run (see the module docstring)."""
    speed = -run["velocity"]
    i = int(np.argmax(speed))
    u_max = float(speed[i])
    gap = run["height"] - 0.5 * DIAMETER
    after = np.arange(speed.size) > i
    near = after & (gap <= DIAMETER)
    slow = float(speed[near][0] / u_max) if near.any() else None
    return {"u_max": u_max, "u_max_rel_err": u_max / u_measured - 1.0,
            "t_u_max": float(run["time"][i]), "u_at_gap_1d_over_u_max": slow,
            "final_gap_over_d": float(gap[-1] / DIAMETER), "max_spin": float(run["spin"].max()),
            "steps": run["steps"], "dt": run["dt"], "wall_s": run["wall_s"],
            "stable": bool(np.all(np.isfinite(run["velocity"])))}


def run(preset: str = "quick") -> dict:
    """Validation case `settling-sphere` (docs/interfaces.md contract)."""
    if preset not in PRESETS:
        raise ValueError(f"settling-sphere: preset must be one of {sorted(PRESETS)}")
    c = PRESETS[preset]
    metrics: dict = {}
    passed = True
    for name in c["oils"]:
        rho, mu, u_meas = OILS[name]
        r = settle(rho, mu, 1.25 * u_meas, c["k"], c["t_max"])
        m = oil_metrics(r, u_meas)
        metrics.update({f"{name}_{key}": v for key, v in m.items()})
        metrics["d_over_h"] = DIAMETER / r["h"]
        metrics["cells"], metrics["points"] = r["cells"], r["points"]
        passed &= m["stable"] and abs(m["u_max_rel_err"]) <= TOLERANCE
    reference = {"source": "ten Cate et al. 2002, Phys. Fluids 14, 4012, Table 2 (u_max in the box)",
                 "u_max": {k: v[2] for k, v in OILS.items()}, "tolerance": TOLERANCE,
                 "oils": list(c["oils"])}
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
