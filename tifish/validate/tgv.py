"""Validation `tgv`: the 2-D Taylor-Green vortex extruded in z, an exact Navier-Stokes solution.

    u =  U sin(kx) cos(ky) F(t),  v = -U cos(kx) sin(ky) F(t),  w = 0,  F = exp(-2 ν k² t)

on the periodic box [0, 2π/k)² × [0, Lz), run to time T at three resolutions with the time
step proportional to h (fixed Courant number), so the observed order measures space and time
together. Error: RMS over all velocity faces of (u - u_exact), relative to the RMS of
u_exact(T). ``order`` is log2 of the error ratio of the two finest grids (each doubles n).
"""
from __future__ import annotations

import math
import time

import numpy as np

PRESETS = {
    # n cells per 2π side; nz = n / 4 (the flow is z-invariant; a thin slab suffices)
    "quick": {"sizes": (16, 32, 64), "time": 1.0},
    "full": {"sizes": (32, 64, 128), "time": 1.0},
}
SPEED = 1.0          # U, m/s
WAVENUMBER = 1.0     # k, 1/m
NU = 0.02            # m²/s: Re = U/(k ν) = 50
DENSITY = 1000.0     # kg/m³
COURANT = 0.25       # dt = COURANT h / (2 U)
TOLERANCE = 1e-5     # pressure solve: rms(h div u) / rms|u|


def exact_velocity(grid, t: float, nu: float = NU):
    """Exact face velocities (u, v, w) at time t (s) on ``grid``, float64 arrays."""
    k, U = WAVENUMBER, SPEED
    F = math.exp(-2.0 * nu * k * k * t)
    xu, yu, zu = grid.face_axes(0)
    xv, yv, zv = grid.face_axes(1)
    u = U * F * (np.sin(k * xu)[:, None, None] * np.cos(k * yu)[None, :, None]
                 * np.ones(len(zu))[None, None, :])
    v = -U * F * (np.cos(k * xv)[:, None, None] * np.sin(k * yv)[None, :, None]
                  * np.ones(len(zv))[None, None, :])
    return u, v, np.zeros(grid.face_shape(2))


def relative_error(grid, t: float, nu: float = NU) -> float:
    """RMS velocity error over the distinct faces, relative to the exact field's RMS."""
    got = grid.velocity_numpy()
    want = exact_velocity(grid, t, nu)
    num = den = 0.0
    for a, (g, e) in enumerate(zip(got, want)):
        sl = [slice(None)] * 3
        sl[a] = slice(0, -1)        # periodic: the last face repeats the first
        num += float(np.sum((g[tuple(sl)] - e[tuple(sl)]) ** 2))
        den += float(np.sum(e[tuple(sl)] ** 2))
    return math.sqrt(num / den)


def simulate(n: int, t_end: float, tolerance: float = TOLERANCE) -> dict:
    """Run the vortex on an n × n × n/4 grid to ``t_end`` (s); returns error and counts."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    L = 2.0 * math.pi / WAVENUMBER
    h = L / n
    grid = Grid((n, n, max(2, n // 4)), h)
    solver = FlowSolver(grid, DENSITY, NU * DENSITY, Boundary.periodic(), tolerance=tolerance)
    grid.set_velocity(*exact_velocity(grid, 0.0))
    steps = int(math.ceil(t_end / (COURANT * h / (2.0 * SPEED))))
    dt = t_end / steps
    cycles = 0
    for _ in range(steps):
        solver.step(dt)
        cycles += solver.last_cycles
    return {"n": n, "steps": steps, "error": relative_error(grid, t_end),
            "max_div": solver.max_divergence(), "cycles_per_step": cycles / steps}


def run(preset: str = "quick") -> dict:
    """Validation case `tgv` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"tgv: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    t0 = time.perf_counter()
    runs = [simulate(n, cfg["time"]) for n in cfg["sizes"]]
    errs = [r["error"] for r in runs]
    order = math.log2(errs[-2] / errs[-1])
    order_coarse = math.log2(errs[0] / errs[1])
    need = 1.8 if preset == "quick" else 1.9
    metrics = {
        "order": order,
        "order_coarse": order_coarse,
        "err_finest": errs[-1],
        "errors": {str(r["n"]): r["error"] for r in runs},
        "max_div_finest": runs[-1]["max_div"],
        "cycles_per_step_finest": runs[-1]["cycles_per_step"],
        "precision": runtime.current()["precision"],
        "run_s": time.perf_counter() - t0,
    }
    reference = {"order_min": need, "order_expected": 2.0,
                 "re": SPEED / (WAVENUMBER * NU), "t_end": cfg["time"],
                 "sizes": list(cfg["sizes"])}
    return {"metrics": metrics, "reference": reference, "passed": bool(order >= need)}
