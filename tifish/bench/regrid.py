"""`tifish bench regrid`: the share of the larva's refined run spent regridding, in mid-swim.

The bundled demo sequence (`demos/steady_3dpf.h5`, or the steady swimmer made afresh) cut to
start at 20 ms, when the body swims at full amplitude (the first 10 ms are a ramp, where the
body is slow and regrids are rare), then ``duration`` of `simulate --preset refined` from
fluid at rest on the adaptive hierarchy (ℓ/128, three levels; quick: ℓ/64, two levels, 2 ms).
Figures: ``regrid_share`` (tagging, planning, rebuilding and moving the body's box over the
loop's wall time), the three parts' shares, rebuilds, plans, steps, seconds per step and the
mean active cells per level. Issue 15 asks regrid_share ≤ 0.1. Measured here (full): 0.123 and
0.148 (2–3 processes on the two cores) before the dense block look-up, 0.101 after it under
load and 0.115 on a quiet machine (6.5 s per rebuild, 1.04 s per step); after the rebuild's
host tables were made cheaper and built on worker threads, with uploads through the CPU
backend's memory (`tifish.amr.device.host_view`): 0.072 (3.6 s per rebuild, 0.95 s per
step), and with the finest box's support check no longer recompiling its kernels every output
frame (the whole window 10 % faster, so the share rises): **0.082** (rebuild 0.066 including
the refluxing rows, plans 0.009, the body's box 0.007; 3.7 s per rebuild, 0.86 s per step; 5
rebuilds, 29 plans in 325 steps, 280 s). The steps then became twice as fast (replayed
graphs), and the same rebuilds read 0.132 (0.435 s per step). With the next hierarchy planned
ahead and its tables built in a worker process while the old one steps
(`tifish.amr.adapt`, `tifish.amr.table_worker`): **0.089** (rebuild 0.058, plans 0.018,
the body's box 0.013; 0.0941 and 0.0939 on two commits before; 6 rebuilds, 5 of them onto a
hierarchy planned ahead at 1.2-1.6 s each, the first cold at 3-4 s; 0.42-0.44 s per step,
136-143 s).
The steps then got 12-20 % cheaper and the same rebuilds read 0.108 (0.103-0.106 in runs
alternated with the next figures). With the worker's tables mapped from its files instead of
unpickled, the plans reading each sample's bounding-box corners and cube centres instead of
every swept point, the body's box taking the look-ups prepared with the hierarchy ahead
(they had been dropped before the box was bound) and rebuilds deferred by half an interval
where the blocks allow: **0.0928 and 0.0924** (plans 0.019, rebuild 0.069, the body's box
0.005; 6 rebuilds in 35 plans, 0.33-0.35 s per step).
The quick variant checks the plumbing (ℓ/64 rebuilds rarely in 2 ms: 0 rebuilds, 4 plans,
share 0.004, 130 s).
"""
from __future__ import annotations

import dataclasses
import os
import time

import numpy as np

START = 0.02        # s into the sequence


def _sequence():
    from tifish.io.sequence import read_sequence
    from tifish.synth.steady import steady_swimmer

    demo = os.path.join(os.path.dirname(__file__), "..", "..", "demos", "steady_3dpf.h5")
    seq = read_sequence(demo) if os.path.exists(demo) else steady_swimmer(cycles=3.0)
    keep = seq.time >= START - 1e-9
    return dataclasses.replace(seq, time=seq.time[keep], head_position=seq.head_position[keep],
                               head_rotation=seq.head_rotation[keep],
                               curvature=seq.curvature[keep])


def run(quick: bool = False, block: int | None = None) -> dict:
    """The figures of the module docstring; ``block``: the hierarchy's block size (the
    preset's 8 by default; `tifish.run.config.Preset.block`)."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.run import runtime
    from tifish.run.adaptive_loop import AdaptiveFlowRun
    from tifish.run.config import load_preset

    if runtime.current() is None:
        runtime.init(quiet=True)
    over = (dict(cells_per_length=64.0, levels=2, vorticity_thresholds=(25.0,), duration=0.002)
            if quick else dict(duration=0.004))
    if block is not None:
        over["block"] = int(block)
    run_ = AdaptiveFlowRun(BodyKinematics(_sequence()), load_preset("refined", **over))
    run_.advance_to_next_output()            # the first hierarchy, built before any step
    adapt = run_.adapt
    for k in adapt.timings:
        adapt.timings[k] = 0.0
    wall0, rebuilds0, plans0, steps0 = adapt.wall, adapt.regrids, len(adapt.history), run_.steps
    cells = []
    start = time.perf_counter()
    while not run_.finished:
        run_.advance_to_next_output()
        cells.append(run_.hier.active_cells_per_level())
    wall = time.perf_counter() - start
    steps = run_.steps - steps0
    return {"regrid_share": (adapt.wall - wall0) / wall,
            "shares": {k: v / wall for k, v in adapt.timings.items()},
            "rebuilds": adapt.regrids - rebuilds0, "plans": len(adapt.history) - plans0,
            "steps": steps, "s_per_step": wall / max(steps, 1), "wall_s": wall,
            "mean_cells_per_level": np.mean(cells, axis=0).round().astype(int).tolist(),
            "cells_per_length": run_.cfg.cells_per_length, "levels": run_.cfg.levels,
            "block": run_.cfg.block}
