"""`tifish simulate --dry-run`: what a run would take, without running it.

Builds the run's grid or hierarchy for the sequence and preset (level 0 and every refined
level, the body and its skin), times a few steps from fluid at rest and reports the cells per
level, the memory of the flow arrays, the number of steps the sequence needs and the
estimated wall time on this machine. Nothing is written.
"""
from __future__ import annotations

import os
import time

import numpy as np


def flow_bytes(solver) -> int:
    """Bytes of the Taichi arrays (fields, ndarrays) a solver holds, tables included."""
    import taichi as ti

    seen, total = set(), 0

    def walk(obj, depth):
        nonlocal total
        if depth > 12 or id(obj) in seen:      # the level tables nest deep (graphs, ghosts)
            return
        seen.add(id(obj))
        if isinstance(obj, (ti.Ndarray, ti.Field)) and hasattr(obj, "shape"):
            size = 4 if obj.dtype in (ti.f32, ti.i32) else 8
            total += int(np.prod(obj.shape)) * size * int(getattr(obj, "n", 1) or 1)
            return
        if isinstance(obj, (list, tuple)):
            for x in obj:
                walk(x, depth + 1)
        elif isinstance(obj, dict):
            for x in obj.values():
                walk(x, depth + 1)
        elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("tifish"):
            for x in vars(obj).values():
                walk(x, depth + 1)

    walk(solver, 0)
    return total


def dry_run(sequence_path: str | os.PathLike, preset: str = "ci", arch: str = "auto",
            config_path: str | os.PathLike | None = None, overrides: dict | None = None,
            steps: int = 3, quiet: bool = True, free: bool = False) -> dict:
    """Cells per level, memory (bytes), the step (s), the steps of the sequence, the median
    wall time of ``steps`` timed steps after one warm-up step (s), and the estimated wall
    time of the whole run (s). free: the run of ``simulate --free`` (its box is stretched by
    the path's travel, and a refined one's body box takes any heading)."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.runtime import init
    from tifish.run.simulate import build_run, prepare

    seq, cfg, _ = prepare(sequence_path, None, preset, config_path, overrides)
    info = init(arch=arch, precision=cfg.precision, quiet=quiet)
    t0 = time.perf_counter()
    run = build_run(BodyKinematics(seq), cfg, free=free)
    build_s = time.perf_counter() - t0
    dt = float(run.time_step())
    times = []
    for i in range(steps + 1):
        import taichi as ti

        ti.sync()
        t = time.perf_counter()
        run._step(dt)
        ti.sync()
        if i:
            times.append(time.perf_counter() - t)
    step_s = float(np.median(times))
    n_steps = int(np.ceil((run.t_end - run.t_start) / dt))
    # an adaptive run has regridded before its first step: its first frame's hierarchy
    if cfg.levels > 1:
        cells = [int(c) for c in run.hier.active_cells_per_level()]
        h = [float(lay.h) for lay in run.hier.levels]
    else:
        cells = [int(np.prod(run.domain.shape))]
        h = [float(run.domain.h)]
    regrid = {}
    adapt = getattr(run, "adapt", None)
    if adapt is not None:
        regrid = regrid_cost(run, dt)
    return {"preset": cfg.name, "free": bool(free), "levels": int(cfg.levels),
            "cells_per_level": cells,
            "cell_size_per_level": h, "active_cells": int(sum(cells)),
            "memory_bytes": flow_bytes(run.solver), "dt": dt, "steps": n_steps,
            "step_s": step_s, "build_s": build_s,
            "estimated_wall_s": (step_s + regrid.get("regrid_per_step_s", 0.0)) * n_steps,
            **regrid,
            "arch": f"{info['arch']} ({info['backend']}, {info['precision']})",
            "fixed_dt": cfg.dt is not None}


def regrid_cost(run, dt: float) -> dict:
    """An adaptive run's regrid cost, timed once more after its first (compiled) regrid: a
    plan (tagging) every interval of the cadence rule, a rebuild (plan ahead, tables, the
    transfer) every `tifish.amr.adapt.LOOKAHEAD` intervals at most."""
    from tifish.amr.adapt import LOOKAHEAD, regrid_interval
    from tifish.amr.regrid import regrid

    adapt = run.adapt
    t0 = time.perf_counter()
    adapt.plan(run.solver, dt)
    t1 = time.perf_counter()
    # from rest the flow is slow: once it moves, the fluid by the body goes about as fast as
    # the body's fastest point, which sets the interval
    every = regrid_interval(adapt.speed, dt, run.hier.finest.h, adapt.rule.buffer,
                            adapt.max_interval)
    hier, _, _ = adapt.plan(run.solver, dt, LOOKAHEAD)
    regrid(run.solver, hier)
    t2 = time.perf_counter()
    per_step = ((t1 - t0) + (t2 - t1) / LOOKAHEAD) / max(every, 1)
    return {"plan_s": t1 - t0, "rebuild_s": t2 - t1, "regrid_every": int(every),
            "regrid_per_step_s": per_step}
