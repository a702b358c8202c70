"""`tifish bench larva`: the larva pipeline's cost at the coarse and medium presets.

A fixed number of flow steps (after warm-up steps that compile the kernels) of the synthetic
steady swimmer, then the stress sampling and the beam inverse of one output frame, each timed
with medians. Reports ns per cell per step, cells, the time one output frame costs at the
preset's output interval, and the shares of flow, stress and beam in it.
"""
from __future__ import annotations

import os
import statistics
import tempfile
import time

import numpy as np


def _one(preset: str, steps: int, warmup: int) -> dict:
    from tifish.body.kinematics import BodyKinematics
    from tifish.config import load_preset
    from tifish.io.sequence import read_sequence, write_sequence
    from tifish.run_loop import FlowRun
    from tifish.synth.steady import steady_swimmer

    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "steady.h5")
        write_sequence(path, steady_swimmer(cycles=1.0))
        kin = BodyKinematics(read_sequence(path))
    cfg = load_preset(preset)
    run = FlowRun(kin, cfg)
    t_mid = run.t_start + 0.5 * (run.t_end - run.t_start)
    run.solver.time = run.time = t_mid - (steps + warmup) * cfg.max_dt
    dt = cfg.max_dt
    import taichi as ti

    step_times = []
    for i in range(steps + warmup):
        start = time.perf_counter()
        run.solver.step(dt)
        ti.sync()
        if i >= warmup:
            step_times.append(time.perf_counter() - start)
    stress_times, beam_times = [], []
    from tifish.beam.dynamics import compute

    for _ in range(3):
        start = time.perf_counter()
        sample = run.stress.sample(run.solver.time)
        stress_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        compute(kin, np.array([run.solver.time]), sample["force"][None], np.zeros((1, len(kin.s))))
        beam_times.append(time.perf_counter() - start)
    cells = int(np.prod(run.domain.shape))
    step = statistics.median(step_times)
    stress = statistics.median(stress_times)
    beam = statistics.median(beam_times)
    steps_per_frame = cfg.output_interval / dt
    frame = steps_per_frame * step + stress + beam
    return {"cells": cells, "shape": list(run.domain.shape), "cell_size": run.domain.h,
            "ns_per_cell_step": step / cells * 1e9, "step_s": step, "steps_per_frame": steps_per_frame,
            "frame_s": frame, "share_flow": steps_per_frame * step / frame, "share_stress": stress / frame,
            "share_beam": beam / frame, "points": len(run.cloud), "skin_faces": run.stress.n_faces}


def run(quick: bool = False) -> dict:
    """Figures per preset (quick: `ci` and `coarse` with fewer steps)."""
    from tifish.runtime import current, init

    info = current() or init("auto", quiet=True)
    presets = ("ci", "coarse") if quick else ("coarse", "medium")
    steps = 3 if quick else 5
    out = {"arch": info, "steps_timed": steps}
    for name in presets:
        out[name] = _one(name, steps, warmup=2)
    return out
