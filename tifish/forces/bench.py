"""Cost of the skin stress (sampling and integration) against one flow time step.

`stress_bench` is called by the flow bench (`tifish bench flow`); it stands alone too. Case:
the default 3 dpf steady swimmer mid-stroke in a closed box of cells h around it (at least
0.6 mm of water on every side, sides multiples of 16 cells); the offset skin at the default offset and resolution; one
`SkinStress.sample` (offset mesh, level assignment, both kernels, segment integration) is
timed after a warm-up, and so is one `FlowSolver.step` on the same grid with a smooth,
divergence-free velocity (so the multigrid does real work).
"""
from __future__ import annotations

import statistics
import time

import numpy as np


def _timed(fn, repeats: int) -> float:
    """Median wall time (s) of ``repeats`` calls after one warm-up call."""
    import taichi as ti

    fn()
    ti.sync()
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ti.sync()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def stress_bench(h: float = 30e-6, repeats: int = 3, quick: bool = False) -> dict:
    """Figures of the stress cost on a grid of cell h (m) around a swimming larva.

    Returns (JSON-ready): ``faces``, ``cells``, ``sample_s`` (one full `SkinStress.sample`),
    ``kernels_s`` (the two kernels and their transfers), ``mesh_s`` (offset skin and face
    geometry), ``ns_per_face`` (sample_s per face), ``flow_step_s`` (one flow step on the same
    grid) and ``stress_over_step`` (sample_s / flow_step_s; the issue asks for ≤ 1).
    quick: h doubled, three repeats.
    """
    import tifish
    from tifish.run import runtime
    from tifish.body.kinematics import BodyKinematics
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver
    from tifish.forces.traction import SkinStress, assign_levels
    from tifish.synth.steady import steady_swimmer

    if quick:
        h, repeats = 2 * h, 3
    if runtime.current() is None:
        tifish.init(quiet=True)
    kin = BodyKinematics(steady_swimmer(cycles=1.0))
    t = 0.5 * (kin.t_start + kin.t_end)
    X = kin.centreline_world(t)
    lo = X.min(0) - 0.6e-3
    hi = X.max(0) + 0.6e-3
    # Sides rounded up to multiples of 16 so the multigrid coarsens as it does in practice.
    grid = Grid(tuple(int(16 * np.ceil(n / 16)) for n in (hi - lo) / h), h, origin=lo)
    solver = FlowSolver(grid, 1000.0, 1e-3, Boundary.closed_box())
    P = [grid.face_points(a) - 0.5 * (lo + hi) for a in range(3)]
    k = 2 * np.pi / 1e-3
    grid.set_velocity(0.01 * np.sin(k * P[0][..., 1]), 0.01 * np.sin(k * P[1][..., 2]),
                      0.01 * np.sin(k * P[2][..., 0]))
    solver.make_divergence_free()
    stress = SkinStress(solver, kin)
    surface = stress.skin.surface(t)

    def kernels():
        stress.traction.forces([grid], surface, solver.viscosity)

    sample_s = _timed(lambda: stress.sample(t), repeats)
    kernels_s = _timed(kernels, repeats)
    mesh_s = _timed(lambda: assign_levels(stress.skin.surface(t).centres, [grid]), repeats)
    dt = solver.cfl_dt(0.3)
    step_s = _timed(lambda: solver.step(dt), repeats)
    F = stress.n_faces
    return {"h": h, "faces": F, "cells": grid.n_cells, "sample_s": sample_s,
            "kernels_s": kernels_s, "mesh_s": mesh_s, "ns_per_face": 1e9 * sample_s / F,
            "kernel_ns_per_face": 1e9 * kernels_s / F, "flow_step_s": step_s,
            "stress_over_step": sample_s / step_s, "arch": runtime.current()["arch"]}


if __name__ == "__main__":   # pragma: no cover - manual run
    import json
    print(json.dumps(stress_bench(quick=True)))
