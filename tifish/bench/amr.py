"""Benchmark `amr`: the time step over a refined hierarchy against the uniform solver.

Case: the `amr-tgv` vortex (periodic box, level 1 at ratio 4 over part of a vortex; n0 = 32,
quick 16), with blocks of 8³ (the default) and, for the choice of B, of 16³ (``block_16``:
the same region, so the same cells; the cost per active cell and the bytes). Figures: active cells per level, ns per active cell per step for the whole step
(median of single steps after warm-up), the shares of ghost filling, the composite solve
and the immersed boundary (none in this case: 0), bytes per active cell (the level arrays,
ghosts included, and the tables), and the uniform `FlowSolver`'s ns per cell per step in the
same run on a periodic box of the finest spacing with about as many cells as the hierarchy
has active cells (``uniform_ns_per_cell_step``, ``ratio``); ``moving``: the towed sphere of
`amr-moving` on its adaptive hierarchy, with the shares of tagging and regridding.
"""
from __future__ import annotations

import math
import time

import numpy as np


def _median_steps(steps: list, repeats: int) -> list[float]:
    """Median wall time (s) of each callable in ``steps``, run in turn (one step of each per
    round, two rounds of warm-up), so that a shared machine's load falls on all alike."""
    import taichi as ti

    times = [[] for _ in steps]
    for i in range(repeats + 2):
        for k, step in enumerate(steps):
            ti.sync()
            t = time.perf_counter()
            step()
            ti.sync()
            if i >= 2:
                times[k].append(time.perf_counter() - t)
    return [float(np.median(t)) for t in times]


def _array_bytes(obj) -> int:
    import taichi as ti

    total = 0
    for v in vars(obj).values():
        items = v if isinstance(v, (list, tuple)) else [v]
        for it in items:
            if isinstance(it, ti.Ndarray):
                total += int(np.prod(it.shape)) * (8 if it.dtype == ti.f64 else 4)
            elif isinstance(it, (list, tuple)):
                total += sum(int(np.prod(x.shape)) * 8 for x in it if isinstance(x, ti.Ndarray))
    return total


def _refined(n0: int, block: int, repeats: int) -> dict:
    """The step (a callable), phase shares and sizes of the amr-tgv hierarchy with blocks of
    B³."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.flow.grid import real_type
    from tifish.validate import amr_tgv

    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in amr_tgv.BOX)
    hier = Hierarchy.from_boxes((n0, n0, n0 // 4), L / n0, [(lo, hi)], block=block)
    # the uniform solver's criterion and tolerance: rms(h ∇·u) ≤ 1e-5 U
    flow = AMRFlow(hier, real_type(), amr_tgv.DENSITY, amr_tgv.NU * amr_tgv.DENSITY,
                   tolerance=1e-5, velocity_scale=amr_tgv.SPEED)
    flow.set_velocity(amr_tgv.exact(0.0))
    flow.project(None)
    dt = 0.25 * hier.finest.h / 2
    step = (lambda: flow.step(dt))      # timed in `run`, in turn with the others
    for _ in range(2):                  # compiles the kernels and the step's graphs
        step()
    flow.profile = True
    flow.timings.clear()
    for _ in range(repeats):
        flow.step(dt)
    tot = sum(flow.timings.values())
    shares = {k: v / tot for k, v in flow.timings.items()}
    n_act = sum(hier.active_cells_per_level())
    nbytes = sum(_array_bytes(lf) for lf in flow.levels) + sum(
        _array_bytes(m) for m in flow.poisson.mg)
    flow.profile = False
    return {"hier": hier, "dt": dt, "n_active": n_act, "step": step,
            "active_cells_per_level": hier.active_cells_per_level(),
            "shares": {"ghosts": shares.get("ghosts", 0.0), "solve": shares.get("solve", 0.0),
                       "immersed_boundary": shares.get("forcing", 0.0),
                       "momentum": shares.get("momentum", 0.0),
                       "divergence": shares.get("divergence", 0.0)},
            "solve_iterations": flow.last_iterations, "bytes_per_active_cell": nbytes / n_act}


def run(quick: bool = False) -> dict:
    import tifish
    from tifish.run import runtime
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver
    from tifish.validate import amr_tgv

    if runtime.current() is None:
        tifish.init()
    n0 = 16 if quick else 32
    repeats = 3 if quick else 7
    main = _refined(n0, 8, repeats)
    other = _refined(n0, 16, repeats)
    hier, dt, n_act = main["hier"], main["dt"], main["n_active"]
    # the uniform solver at the finest spacing, about as many cells
    side = max(16, 2 * round((n_act / 0.25) ** (1 / 3) / 2 / 8) * 8)
    grid = Grid((side, side, max(8, side // 4)), hier.finest.h)
    uni = FlowSolver(grid, amr_tgv.DENSITY, amr_tgv.NU * amr_tgv.DENSITY,
                     Boundary.periodic(), tolerance=1e-5)
    grid.set_velocity(*amr_tgv_uniform_field(grid))
    # the three steps in turn, so that the ratios see the same load
    main["t_step"], other["t_step"], t_uni = _median_steps(
        [main["step"], other["step"], lambda: uni.step(dt)], repeats)
    main["ns_per_active_cell_step"] = main["t_step"] / n_act * 1e9
    other["ns_per_active_cell_step"] = other["t_step"] / other["n_active"] * 1e9
    ns_uni = t_uni / grid.n_cells * 1e9
    out = {k: v for k, v in main.items()
           if k not in ("hier", "dt", "t_step", "n_active", "step")}
    out.update({"n0": n0, "block": 8, "uniform_cells": grid.n_cells,
                "uniform_ns_per_cell_step": ns_uni,
                "ratio": main["ns_per_active_cell_step"] / ns_uni,
                "block_16": {"ns_per_active_cell_step": other["ns_per_active_cell_step"],
                             "active_cells_per_level": other["active_cells_per_level"],
                             "bytes_per_active_cell": other["bytes_per_active_cell"],
                             "ratio_to_block_8": other["t_step"] / other["n_active"]
                             / (main["t_step"] / n_act)},
                "precision": runtime.current()["precision"],
                "moving": moving(quick)})
    return out


def moving(quick: bool = False) -> dict:
    """The towed sphere of `amr-moving` (quick preset, 1 D/U; quick: 0.5 D/U) on its
    adaptive hierarchy: the shares of the run's wall time spent planning (vorticity,
    tagging), rebuilding (tables, the regrid transfer) and moving the body's box; regrids,
    active cells per level, ns per active cell per step."""
    from tifish.validate import amr_moving

    cfg = dict(amr_moving.PRESETS["quick"], t_end=0.5 if quick else 1.0, average=0.25)
    r = amr_moving.sphere_run(cfg, towed=True)
    wall = r["wall_s"]
    cells = int(sum(r["cells_per_level"]))
    return {"regrid_share": r["regrid_wall_s"] / wall,
            "shares": {k: v / wall for k, v in r["regrid_timings"].items()},
            "regrids": r["regrids"], "steps": r["steps"],
            "active_cells_per_level": r["cells_per_level"],
            "ns_per_active_cell_step": (wall - r["regrid_wall_s"]) / r["steps"] / cells * 1e9}


def amr_tgv_uniform_field(grid):
    """A swirl for the uniform peer: the Taylor-Green field sampled on its faces."""
    from tifish.validate import tgv

    return tgv.exact_velocity(grid, 0.0)
