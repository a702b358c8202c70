"""Validation case ``stokes-sphere``: drag and its pressure share on a sphere at Re ≤ 0.1.

The exact Stokes flow past a sphere (`stokes_flow`) is the independent answer of the stress
tests; the validation run drives the flow solver with the immersed-boundary sphere.
"""
from __future__ import annotations

import numpy as np


def stokes_flow(x, centre, radius: float, U, viscosity: float):
    """Stokes flow past a fixed sphere in a uniform stream (Lamb; e.g. Batchelor §4.9).

    x: (..., 3) m; centre (3,) m; radius a, m; U: (3,) far-field velocity, m/s; viscosity µ,
    Pa s. Returns velocity (..., 3) m/s, pressure (...) Pa (0 far away) and the velocity
    gradient (..., 3, 3) 1/s with [..., a, b] = ∂u_a/∂x_b:

        u = U − (3a/4)(U/r + (U·x)x/r³) − (a³/4)(U/r³ − 3(U·x)x/r⁵),  p = −(3/2)µa (U·x)/r³

    (x from the centre). The drag is 6πµaU, one third from pressure, on the sphere and on
    every closed surface around it (p ~ 1/r² and the viscous stress ~ 1/r² balance r² dA).
    """
    r_vec = np.asarray(x, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    U = np.asarray(U, dtype=np.float64)
    r = np.linalg.norm(r_vec, axis=-1)[..., None]
    A, B = 0.75 * radius, 0.25 * radius ** 3
    Ux = np.einsum("...i,i->...", r_vec, U)[..., None]
    vel = U - A * (U / r + Ux * r_vec / r ** 3) - B * (U / r ** 3 - 3 * Ux * r_vec / r ** 5)
    p = -1.5 * viscosity * radius * Ux[..., 0] / r[..., 0] ** 3
    r3, Ux3 = r[..., None], Ux[..., None]
    Ui_xj = U[:, None] * r_vec[..., None, :]
    xi_Uj = r_vec[..., :, None] * U[None, :]
    xx = r_vec[..., :, None] * r_vec[..., None, :]
    eye = np.eye(3)
    grad = (-A * ((xi_Uj - Ui_xj + Ux3 * eye) / r3 ** 3 - 3 * Ux3 * xx / r3 ** 5)
            - B * (-3 * (Ui_xj + xi_Uj + Ux3 * eye) / r3 ** 5 + 15 * Ux3 * xx / r3 ** 7))
    return vel, p, grad


#: Presets: sphere diameter in cells, box edge in diameters, run length in box diffusion times.
PRESETS = {
    "quick": {"cells_per_diameter": 8, "box_diameters": 4, "diffusion_times": 3.0,
              "force_tol": 0.10, "fraction_tol": 0.05},
    "full": {"cells_per_diameter": 12, "box_diameters": 4, "diffusion_times": 3.0,
             "force_tol": 0.03, "fraction_tol": 0.02},
}
DIAMETER = 100e-6          # m
DENSITY = 1000.0           # kg/m³
VISCOSITY = 1e-3           # Pa s
REYNOLDS = 0.01
OFFSET_CELLS = 1.33


def periodic_array_factor(c: float) -> float:
    """Drag of a simple cubic array of spheres over the single-sphere Stokes drag, K(c).

    c: volume fraction (4/3)πa³/L³. Hasimoto (1959, J. Fluid Mech. 5, 317) to c², extended by
    Sangani & Acrivos (1982, Int. J. Multiphase Flow 8, 343):
    1/K = 1 − 1.7601 c^⅓ + c − 1.5593 c² + 3.9799 c^(8/3) − 3.0734 c^(10/3); the velocity is
    the mean over the periodic cell (the superficial velocity past the fixed spheres).
    """
    return 1.0 / (1.0 - 1.7601 * c ** (1 / 3) + c - 1.5593 * c ** 2 + 3.9799 * c ** (8 / 3)
                  - 3.0734 * c ** (10 / 3))


class MeanFlowHold:
    """Forcing (after the immersed body) that returns, as a uniform body force, the momentum the
    body took out of the fluid in this step, so a periodic box keeps its mean velocity."""

    def __init__(self, body, box_volume: float):
        self.body = body
        self.box_volume = float(box_volume)

    def apply(self, solver, dt: float) -> None:
        from tifish.kernels.stress import add_uniform

        # body.force = −ρ Σ F ΔV for a fixed body: the fluid lost dt Σ F ΔV (m⁴/s) per step.
        gain = dt * self.body.force / (solver.density * self.box_volume)
        for comp, face in enumerate((solver.grid.u, solver.grid.v, solver.grid.w)):
            add_uniform(face, float(gain[comp]))


def _initial_velocity(grid, centre, radius, U, L):
    """The unbounded Stokes field near the sphere, blended to the uniform stream U towards the
    box sides (a cosine window from r = L/4 to L/2) so it is periodic; zero inside."""
    out = []
    for a in range(3):
        x = grid.face_points(a)
        vel = stokes_flow(x, centre, radius, U, VISCOSITY)[0][..., a]
        r = np.linalg.norm(x - centre, axis=-1)
        win = np.clip((L / 2 - r) / (L / 4), 0.0, 1.0)
        win = 0.5 - 0.5 * np.cos(np.pi * win)
        vel = U[a] + win * (vel - U[a])
        out.append(np.where(r < radius, 0.0, vel))
    return out


def simulate(preset: str = "quick") -> dict:
    """Run the periodic box to steady state; returns the measured figures (SI)."""
    import tifish
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.grid import Grid
    from tifish.flow.ib import RETRACTION, ImmersedBody
    from tifish.flow.solver import FlowSolver
    from tifish.forces.offset import sphere_surface
    from tifish.forces.traction import surface_force

    cfg = PRESETS[preset]
    if tifish.runtime.current() is None:
        tifish.init(arch="auto", quiet=True)
    h = DIAMETER / cfg["cells_per_diameter"]
    n = cfg["cells_per_diameter"] * cfg["box_diameters"]
    L = n * h
    a = 0.5 * DIAMETER
    nu = VISCOSITY / DENSITY
    U_target = np.array([REYNOLDS * nu / DIAMETER, 0.0, 0.0])
    grid = Grid((n, n, n), h)
    centre = np.full(3, 0.5 * L)
    solver = FlowSolver(grid, DENSITY, VISCOSITY, tolerance=1e-4)
    pos, vol = sphere_cloud(a, 0.75 * h, centre, retraction=RETRACTION * h)
    body = ImmersedBody(pos, vol)
    solver.forcings += [body, MeanFlowHold(body, L ** 3)]
    grid.set_velocity(*_initial_velocity(grid, centre, a, U_target, L))
    solver.make_divergence_free()
    dt = solver.cfl_dt(0.25)
    steps = int(np.ceil(cfg["diffusion_times"] * L ** 2 / (4 * np.pi ** 2 * nu) / dt))
    for _ in range(steps):
        solver.step(dt)
    u = grid.velocity_numpy()
    U_mean = np.array([u[0][:-1].mean(), u[1][:, :-1].mean(), u[2][:, :, :-1].mean()])
    _, f_ib, _ = body.force_history()
    tail = f_ib[-max(2, steps // 10):, 0]
    surf = sphere_surface(centre, a + OFFSET_CELLS * h, h)
    stress = surface_force(solver, surf, centre=centre)
    return {"h": h, "box": L, "steps": steps, "dt": dt, "U": U_mean, "force_ib": f_ib[-1],
            "drift": float(abs(tail[-1] - tail[0]) / abs(tail[-1])), "stress": stress,
            "volume_fraction": np.pi / 6 * DIAMETER ** 3 / L ** 3, "faces": surf.n_faces}


def run(preset: str = "quick") -> dict:
    """Validation case ``stokes-sphere`` (docs/interfaces.md contract).

    A fixed sphere (immersed boundary) in a periodic box at Re = 0.01, the mean flow held by a
    uniform body force; the traction integrated over a sphere 1.33 h outside the body is
    compared with 3πµDU(1 + 3Re/16) times the periodic-array factor K(c) of Hasimoto /
    Sangani-Acrivos (`periodic_array_factor`). Metrics: ``force_ratio``, ``pressure_fraction``
    (Stokes: 1/3), ``force_ratio_ib`` (the immersed-boundary momentum balance, same
    reference), ``drift`` (relative change of the IB drag over the last tenth of the run).
    """
    cfg = PRESETS[preset]
    m = simulate(preset)
    U = float(m["U"][0])
    Re = U * DIAMETER * DENSITY / VISCOSITY
    K = periodic_array_factor(m["volume_fraction"])
    ref = 3 * np.pi * VISCOSITY * DIAMETER * U * (1 + 3 * Re / 16) * K
    st = m["stress"]
    force_ratio = float(st["force"][0] / ref)
    fraction = float(st["pressure_force"][0] / st["force"][0])
    passed = bool(abs(force_ratio - 1) <= cfg["force_tol"]
                  and abs(fraction - 1 / 3) <= cfg["fraction_tol"])
    return {"metrics": {"force_ratio": force_ratio, "pressure_fraction": fraction,
                        "force_ratio_ib": float(m["force_ib"][0] / ref), "drift": m["drift"],
                        "reynolds": Re, "volume_fraction": float(m["volume_fraction"]),
                        "array_factor": K, "cells_per_diameter": cfg["cells_per_diameter"],
                        "box_cells": int(round(m["box"] / m["h"])), "steps": m["steps"],
                        "faces": m["faces"], "lateral_force_ratio":
                            float(np.abs(st["force"][1:]).max() / ref)},
            "reference": {"force_ratio": 1.0, "force_tol": cfg["force_tol"],
                          "pressure_fraction": 1 / 3, "fraction_tol": cfg["fraction_tol"],
                          "box_correction": "Hasimoto (1959) / Sangani & Acrivos (1982) "
                                            "simple cubic array factor"},
            "passed": passed}
