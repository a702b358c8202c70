"""Validation study ``offset-study``: force amplitude against the stress-surface offset.

The moving body is a sphere (D = 1 m, ρ = 1 kg/m³) oscillating along x with velocity
U₀ sin ωt (ω = 2π 1/s, amplitude U₀/ω = 0.05 D, so the convective terms are small) in a closed
box with free-slip walls, on the immersed boundary. Every step the traction is integrated over
spheres that move with the body at offsets 0.5 h .. 3 h outside it; over the last period each
series is fitted with a first harmonic, and its amplitude is compared with the same fit of the
immersed-boundary momentum balance (``amplitude_over_ib``, the force on the body at the same
resolution) and with Stokes' oscillating-sphere force (Landau & Lifshitz §24)

    F = −6πµa(1 + a/δ) U − 3πa²ρδ(1 + 2a/(9δ)) dU/dt,    δ = √(2ν/ω)

(``amplitude_over_stokes``; the box and the finite amplitude make this approximate).

What the study shows: the traction on a surface moving with the body is the force on the body
plus the rate of change of the momentum of the fluid shell between them. For an accelerating
body that shell term grows with the offset and opposes the body's inertial (added-mass) force,
so the traction amplitude falls with the offset; close to the body the samples fall inside the
smeared forcing, which lowers it too, so an interior offset does best. The table also gives the
traction minus ρ V_shell dU/dt (the shell moving rigidly with the body: right for a thin shell,
an over-correction far out). ``best_offset_over_h`` is the offset whose traction amplitude is
closest to the immersed-boundary force; the paper chose 20 µm at 15.1 µm cells (1.33 h). A table
(CSV) and a plot (PNG) go to ``output``.
"""
from __future__ import annotations

import os

import numpy as np

D = 1.0
RHO = 1.0
OMEGA = 2 * np.pi
STROKE = 0.05            # displacement amplitude / D
DELTA = 0.25             # Stokes layer thickness δ / D
OFFSETS = (0.5, 0.75, 1.0, 1.33, 1.5, 2.0, 2.5, 3.0)

PRESETS = {
    "quick": {"d_over_h": 8, "box": (5.0, 4.0, 4.0), "periods": 2.0},
    "full": {"d_over_h": 16, "box": (5.0, 4.0, 4.0), "periods": 3.0},
}


def stokes_oscillating_force(t, radius: float, U0: float, omega: float, nu: float,
                             rho: float) -> np.ndarray:
    """Fluid force (N) along x on a sphere moving at U₀ sin ωt, Stokes (1851), at times t."""
    delta = np.sqrt(2 * nu / omega)
    mu = rho * nu
    U = U0 * np.sin(omega * t)
    dU = U0 * omega * np.cos(omega * t)
    return (-6 * np.pi * mu * radius * (1 + radius / delta) * U
            - 3 * np.pi * radius ** 2 * rho * delta * (1 + 2 * radius / (9 * delta)) * dU)


def harmonic(t: np.ndarray, f: np.ndarray, omega: float) -> tuple[float, float]:
    """Least-squares fit f ≈ c + a sin ωt + b cos ωt; returns (amplitude, phase rad)."""
    A = np.stack([np.ones_like(t), np.sin(omega * t), np.cos(omega * t)], -1)
    c, a, b = np.linalg.lstsq(A, f, rcond=None)[0]
    return float(np.hypot(a, b)), float(np.arctan2(b, a))


def simulate(preset: str = "quick") -> dict:
    """Run the oscillating sphere; returns times, IB force and traction series per offset."""
    import tifish
    from tifish.run import runtime
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import RETRACTION, ImmersedBody
    from tifish.flow.solver import FlowSolver
    from tifish.forces.offset import sphere_surface
    from tifish.forces.traction import SurfaceTraction

    cfg = PRESETS[preset]
    if runtime.current() is None:
        tifish.init(quiet=True)
    h = D / cfg["d_over_h"]
    shape = tuple(int(round(L / h)) for L in cfg["box"])
    grid = Grid(shape, h, origin=tuple(-0.5 * L for L in cfg["box"]))
    nu = 0.5 * OMEGA * (DELTA * D) ** 2
    solver = FlowSolver(grid, RHO, RHO * nu, Boundary.closed_box(slip=True), tolerance=1e-3)
    U0 = STROKE * D * OMEGA
    pos0, vol = sphere_cloud(0.5 * D, 0.75 * h, retraction=RETRACTION * h)

    def centre(t: float) -> np.ndarray:
        return np.array([-STROKE * D * np.cos(OMEGA * t) + STROKE * D, 0.0, 0.0])

    def motion(t: float):
        vel = np.zeros_like(pos0)
        vel[:, 0] = U0 * np.sin(OMEGA * t)
        return pos0 + centre(t), vel

    body = ImmersedBody(pos0, vol, motion=motion)
    solver.forcings.append(body)
    base = [sphere_surface(np.zeros(3), 0.5 * D + o * h, h) for o in OFFSETS]
    samplers = [SurfaceTraction(s.n_faces, grid.dtype) for s in base]
    dt = min(solver.cfl_dt(0.25), 0.3 * h / U0)
    steps = int(np.ceil(cfg["periods"] * 2 * np.pi / OMEGA / dt))
    dt = cfg["periods"] * 2 * np.pi / OMEGA / steps
    times, traction = [], []
    for _ in range(steps):
        solver.step(dt)
        c = centre(solver.time)
        row = []
        for s, st in zip(base, samplers):
            moved = type(s)(centres=s.centres + c, normals=s.normals, areas=s.areas)
            fp, fv = st.forces([grid], moved, solver.viscosity)
            row.append(float((fp + fv)[:, 0].sum()))
        times.append(solver.time)
        traction.append(row)
    t_ib, f_ib, _ = body.force_history()
    shell = np.array([b.enclosed_volume() for b in base]) - np.pi / 6 * D ** 3
    return {"time": np.array(times), "traction": np.array(traction), "ib": f_ib[:, 0],
            "shell_volume": shell,
            "ib_time": t_ib, "h": h, "nu": nu, "U0": U0, "steps": steps, "cells": grid.n_cells,
            "period": 2 * np.pi / OMEGA}


def run(preset: str = "quick", output: str | None = "offset-study") -> dict:
    """Validation study ``offset-study``; writes ``output``/offset_study.{csv,png} when given.

    Metrics: ``best_offset_over_h``, ``best_amplitude_over_ib``, the same for the
    shell-corrected traction, ``table`` (one row per offset: offset_over_h, amplitude_over_ib,
    amplitude_over_stokes, shell_corrected_over_ib, phase_lag_deg against the IB force),
    ``ib_over_stokes``. A study, not a tolerance check: it passes when the best offset is an
    interior optimum of the scan (closer and farther offsets both do worse), the paper's
    finding; the amplitudes say how good that optimum is.
    """
    m = simulate(preset)
    last = m["time"] > m["time"][-1] - m["period"] * (1 + 1e-9)
    amp_ib, ph_ib = harmonic(m["ib_time"][last], m["ib"][last], OMEGA)
    t_last = m["time"][last]
    amp_st, ph_st = harmonic(t_last, stokes_oscillating_force(t_last, 0.5 * D, m["U0"], OMEGA,
                                                              m["nu"], RHO), OMEGA)
    rows = []
    accel = m["U0"] * OMEGA * np.cos(OMEGA * t_last)
    for k, o in enumerate(OFFSETS):
        amp, ph = harmonic(t_last, m["traction"][last, k], OMEGA)
        # What the traction also pays for: the fluid shell between body and surface, here
        # taken as moving with the body (ρ V_shell dU/dt; exact for a thin shell, no slip).
        corrected = m["traction"][last, k] - RHO * m["shell_volume"][k] * accel
        amp_c, _ = harmonic(t_last, corrected, OMEGA)
        rows.append({"offset_over_h": o, "amplitude_over_ib": amp / amp_ib,
                     "amplitude_over_stokes": amp / amp_st,
                     "shell_corrected_over_ib": amp_c / amp_ib,
                     "phase_lag_deg": float(np.degrees(np.angle(np.exp(1j * (ph - ph_ib)))))})
    err = [abs(r["amplitude_over_ib"] - 1) for r in rows]
    k_best = int(np.argmin(err))
    best = rows[k_best]
    best_c = rows[int(np.argmin([abs(r["shell_corrected_over_ib"] - 1) for r in rows]))]
    files = []
    if output:
        files = _write(output, rows)
    metrics = {"best_offset_over_h": best["offset_over_h"],
               "best_amplitude_over_ib": best["amplitude_over_ib"],
               "best_shell_corrected_offset_over_h": best_c["offset_over_h"],
               "best_shell_corrected_over_ib": best_c["shell_corrected_over_ib"],
               "ib_over_stokes": amp_ib / amp_st, "table": rows,
               "d_over_h": float(PRESETS[preset]["d_over_h"]), "steps": m["steps"],
               "cells": m["cells"]}
    return {"metrics": metrics,
            "reference": {"paper_offset_over_h": 20.0 / 15.1, "stokes_amplitude": amp_st,
                          "ib_amplitude": amp_ib, "files": files},
            "passed": bool(0 < k_best < len(OFFSETS) - 1)}


def _write(output: str, rows: list[dict]) -> list[str]:
    """offset_study.csv and offset_study.png in the folder ``output``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(output, exist_ok=True)
    csv = os.path.join(output, "offset_study.csv")
    keys = list(rows[0])
    with open(csv, "w") as fh:
        fh.write(",".join(keys) + "\n")
        for r in rows:
            fh.write(",".join(f"{r[k]:.6g}" for k in keys) + "\n")
    fig, ax = plt.subplots(figsize=(5, 3.5))
    o = [r["offset_over_h"] for r in rows]
    ax.plot(o, [r["amplitude_over_ib"] for r in rows], "o-", label="traction / IB force")
    ax.plot(o, [r["amplitude_over_stokes"] for r in rows], "s--", label="traction / Stokes")
    ax.plot(o, [r["shell_corrected_over_ib"] for r in rows], "^-.",
            label="(traction − ρV_shell dU/dt) / IB")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.axvline(20.0 / 15.1, color="grey", ls=":", label="paper (20 µm / 15.1 µm)")
    ax.set_xlabel("offset / h")
    ax.set_ylabel("force amplitude ratio")
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = os.path.join(output, "offset_study.png")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return [csv, png]
