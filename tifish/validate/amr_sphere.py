"""Validation `amr-sphere`: the Re 100 sphere of `sphere-re100` on a refined hierarchy, against
the uniform grid at the same finest spacing in the same run.

Set-up as `tifish.validate._sphere.fixed_sphere` (D = U = ρ = 1, µ = 1/Re, inflow upstream,
convective outflow downstream, free-slip side walls, impulsive start, one fixed step from
the finest cells, C_d from the immersed boundary's momentum balance averaged over the end of
the run). The hierarchy refines by 2 per level from level 0 (D/h = d_over_h / 2^L) around the
sphere and its near wake: each finer level covers the box ``boxes`` (in D, about the sphere's
centre), the finest one holds every Lagrangian point's support (`tifish.amr.patch`). The body
acts on the finest level; the coarse levels see it through the composite projection.

Metrics: ``cd_amr``, ``cd_uniform``, ``cd_rel_diff``; ``cell_ratio`` (uniform cells over the
composite grid's active cells); ``time_ratio`` (uniform wall time per step over refined, the two
stepped alternately in one process with the same dt and pressure tolerance, so the shared
machine's load falls on both alike; all steps: the first step's kernel loads count;
``time_ratio_median``: the same from the median step after the first, with
``first_step_amr_s`` and ``step_median_amr_s`` beside); ``max_div`` (max |∇·u| h_f / U over the composite grid
after a projection to the precision's floor at the end; ``max_div_step``: what the run's own
steps, at their tolerance, leave); ``cd_stress`` (the traction on a sphere 1.33 h_f outside
the body, sampled on the finest level over the averaging window, as `sphere-re100-stress`
does on a uniform grid) and ``cd_stress_rel`` (its difference from ``cd_amr``).
``fine`` (finest D/h 24, side walls 16 D apart, no uniform run): ``cd_amr`` against Johnson &
Patel's 1.087.
"""
from __future__ import annotations

import math
import time

import numpy as np

RE = 100.0
CD_REFERENCE = 1.087
OFFSET_CELLS = 1.33

# boxes: per finer level, (lo, hi) in D about the sphere's centre, coarsest first
PRESETS = {
    "quick": {"d_over_h": 8, "levels": 1, "upstream": 4.0, "downstream": 8.0, "lateral": 8.0,
              "t_end": 8.0, "average": 2.0, "samples": 4,
              "boxes": [((-1.25, -1.25, -1.25), (3.5, 1.25, 1.25))],
              "uniform": True, "tolerance": 0.02},
    # the box and boundaries of sphere-re100's full preset, run to 12 D/U (sphere-re100's
    # own runs: C_d changes by -0.1 % from 15 to 30 D/U, so 12 is within ~0.2 % of steady;
    # both grids are compared over the same window)
    "full": {"d_over_h": 12, "levels": 2, "upstream": 6.0, "downstream": 10.0,
             "lateral": 12.0, "t_end": 12.0, "average": 2.0, "samples": 6,
             "boxes": [((-2.0, -2.0, -2.0), (6.0, 2.0, 2.0)),
                       ((-1.0, -1.0, -1.0), (2.5, 1.0, 1.0))],
             "uniform": True, "tolerance": 0.01},
    "fine": {"d_over_h": 24, "levels": 3, "upstream": 6.0, "downstream": 10.0,
             "lateral": 16.0, "t_end": 20.0, "average": 3.0, "samples": 6,
             # level 1 to 7 D downstream: at 9 D its blocks (2.7 D at level 0) reached the
             # outflow side, which a refined level may not touch yet
             "boxes": [((-3.0, -3.0, -3.0), (7.0, 3.0, 3.0)),
                       ((-1.5, -1.5, -1.5), (4.5, 1.5, 1.5)),
                       ((-0.8, -0.8, -0.8), (2.5, 0.8, 0.8))],
             "uniform": False, "tolerance": 0.01},
}


def _level0(cfg):
    h0 = 1.0 / (cfg["d_over_h"] / 2 ** cfg["levels"])
    lengths = np.array([cfg["upstream"] + cfg["downstream"], cfg["lateral"], cfg["lateral"]])
    # level-0 cells: multiples of 4 so the level-0 blocks and the multigrid below fit
    cells = tuple(int(4 * math.ceil(L / h0 / 4 - 1e-9)) for L in lengths)
    origin = np.array([-cfg["upstream"], -0.5 * cells[1] * h0, -0.5 * cells[2] * h0])
    return cells, h0, origin


def steps_of(cfg: dict) -> int:
    """Steps of the run as `tifish.validate._sphere._run` takes them at the finest spacing:
    dt = min(0.3 h / (1.5 U), its CFL step, the viscous limit), where the CFL step of its
    start sees 2U (its impulsive start adds U to the inflow faces the solver has already
    set to U, for the first step only)."""
    from tifish.validate import _sphere

    h = 1.0 / cfg["d_over_h"]
    nu = _sphere.U * _sphere.D / RE
    dt = min(0.3 * h / (1.5 * _sphere.U), 0.3 * h / (2.0 * _sphere.U), 0.05 * h * h / nu)
    return int(math.ceil(cfg["t_end"] / dt))


def refined_sphere(cfg: dict, steps: int | None = None, log_every: int = 0,
                   beside=None) -> dict:
    """The sphere on the hierarchy of ``cfg`` (a `PRESETS` entry) in ``steps`` equal steps
    (default: the uniform set-up's rule, `steps_of`); C_d, stress, counts. ``beside``: a
    function of dt run after every step (the uniform run in lockstep, so both see the
    shared machine's load alike), timed apart (``beside_wall_s``)."""
    import taichi as ti

    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.patch import FinestLevelBody, FinestPatch
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import real_type
    from tifish.flow.ib import RETRACTION, ImmersedBody
    from tifish.forces.offset import sphere_surface
    from tifish.forces.traction import surface_force
    from tifish.validate import _sphere

    cells, h0, origin = _level0(cfg)
    boxes = [(np.asarray(lo) - origin, np.asarray(hi) - origin) for lo, hi in cfg["boxes"]]
    hier = Hierarchy.from_boxes(cells, h0, boxes, refine_ratio=2, block=8,
                                periodic=(False, False, False), origin=origin)
    dtype = real_type()
    flow = AMRFlow(hier, dtype, _sphere.RHO, _sphere.RHO * _sphere.U * _sphere.D / RE,
                   tolerance=1e-3, velocity_scale=_sphere.U,
                   boundary=Boundary.channel(_sphere.U, lateral="freeslip"))
    h = hier.finest.h
    pos, vol = sphere_cloud(0.5 * _sphere.D, 0.75 * h, retraction=RETRACTION * h)
    # the forcing's box: the sphere, the stress surface 1.33 h outside it and the support
    # of both (a box over the whole finest level copied 4.6 times the faces in and out)
    half = int(math.ceil(0.5 * _sphere.D / h + OFFSET_CELLS)) + 3
    centre = np.floor(-hier.origin / h).astype(np.int64)
    body = FinestLevelBody(ImmersedBody(pos, vol, iterations=2, kernel="roma3"),
                           FinestPatch(flow, centre - half, centre + half))
    flow.forcings.append(body)
    flow.set_velocity(lambda X, c, _h: np.full(len(X), _sphere.U if c == 0 else 0.0))
    t_end, average = cfg["t_end"], cfg["average"]
    steps = steps or steps_of(cfg)
    dt = t_end / steps
    t_start = t_end - average
    q = 0.5 * _sphere.RHO * _sphere.U ** 2 * _sphere._area()
    surf = sphere_surface(np.zeros(3), 0.5 * _sphere.D + OFFSET_CELLS * h, h)
    sample_at = {int(round((t_start + (k + 1) * average / cfg["samples"]) / dt))
                 for k in range(cfg["samples"])}
    traction, its = [], 0
    step_walls, beside_walls = [], []
    for n in range(1, steps + 1):
        ti.sync()
        t0 = time.perf_counter()
        flow.step(dt)
        ti.sync()
        step_walls.append(time.perf_counter() - t0)
        if beside is not None:
            t0 = time.perf_counter()
            beside(dt)
            ti.sync()
            beside_walls.append(time.perf_counter() - t0)
        its += flow.last_iterations
        if n in sample_at:
            body.patch.gather()
            traction.append(surface_force(body.view(flow), surf)["force"][0] / q)
        if log_every and n % log_every == 0:
            print(f"t={flow.time:.3f} step={n}/{steps} cd={body.force[0] / q:.4f} "
                  f"its={flow.last_iterations} wall={sum(step_walls):.0f}s+"
                  f"{sum(beside_walls):.0f}s",
                  flush=True)
    max_div_step = flow.max_divergence() * h / _sphere.U
    flow.velocity_scale = None
    flow.tolerance = 1e-6 if dtype == ti.f32 else 1e-12
    flow.project(None)
    return {"cd": _sphere.window_cd(body, t_start, t_end),
            "cd_stress": float(np.mean(traction)), "steps": steps, "wall_s": sum(step_walls),
            "step_walls": step_walls, "beside_walls": beside_walls,
            "max_div": flow.max_divergence() * h / _sphere.U, "max_div_step": max_div_step,
            "active_cells": int(sum(hier.active_cells_per_level())),
            "cells_per_level": hier.active_cells_per_level(), "iterations_per_step":
            its / steps, "slip": float(body.slip), "points": len(pos),
            "beside_wall_s": sum(beside_walls)}


def run(preset: str = "quick") -> dict:
    """Validation case `amr-sphere` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"amr-sphere: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    if not cfg["uniform"]:
        return evaluate(cfg, refined_sphere(cfg), None)
    return evaluate(cfg, *lockstep(cfg))


def lockstep(cfg: dict, log_every: int = 0) -> tuple[dict, dict]:
    """The refined run and the uniform one at the finest spacing
    (`tifish.validate._sphere.fixed_sphere_setup`), stepped alternately with the same dt so
    that the time ratio compares them under the same load; (refined, uniform) results."""
    from tifish.validate import _sphere

    grid, solver, body, _ = _sphere.fixed_sphere_setup(RE, cfg["d_over_h"], cfg["upstream"],
                                                       cfg["downstream"], cfg["lateral"])
    amr = refined_sphere(cfg, log_every=log_every, beside=solver.step)
    t_end = cfg["t_end"]
    uni = {"cd": _sphere.window_cd(body, t_end - cfg["average"], t_end),
           "cells": grid.n_cells, "wall_s": amr["beside_wall_s"], "steps": amr["steps"],
           "step_walls": amr["beside_walls"]}
    return amr, uni


def evaluate(cfg: dict, amr: dict, uni: dict | None) -> dict:
    """The case's metrics and verdict from the refined run and the uniform one (or None)."""
    from tifish.run import runtime

    m = {"cd_amr": amr["cd"], "cd_stress": amr["cd_stress"],
         "cd_stress_rel": abs(amr["cd_stress"] - amr["cd"]) / amr["cd"],
         "max_div": amr["max_div"], "max_div_step": amr["max_div_step"],
         "active_cells": amr["active_cells"], "cells_per_level": amr["cells_per_level"],
         "iterations_per_step": amr["iterations_per_step"], "steps": amr["steps"],
         "wall_amr_s": amr["wall_s"], "d_over_h": cfg["d_over_h"],
         "precision": runtime.current()["precision"]}
    reference = {"cd_reference": CD_REFERENCE, "source": "Johnson & Patel 1999"}
    div_max = 1e-6 if m["precision"] == "f64" else 1e-4
    passed = m["cd_stress_rel"] <= 0.03 and m["max_div"] <= div_max
    if uni is not None:
        m.update({"cd_uniform": uni["cd"],
                  "cd_rel_diff": abs(amr["cd"] - uni["cd"]) / uni["cd"],
                  "cell_ratio": uni["cells"] / amr["active_cells"],
                  "time_ratio": (uni["wall_s"] / uni["steps"]) / (amr["wall_s"] / amr["steps"]),
                  "wall_uniform_s": uni["wall_s"], "steps_uniform": uni["steps"]})
        # the same runs per step: medians over the steps after the first (whose kernel
        # loads, 5-7 s for the refined run here, are in time_ratio), so that the shared
        # machine's spikes weigh as little as they can; reported beside time_ratio, which
        # stays the verdict's
        a, u = (float(np.median(r["step_walls"][1:])) for r in (amr, uni))
        m.update({"step_median_amr_s": a, "step_median_uniform_s": u,
                  "time_ratio_median": u / a, "first_step_amr_s": amr["step_walls"][0],
                  "first_step_uniform_s": uni["step_walls"][0]})
        reference.update({"cd_rel_diff_max": cfg["tolerance"], "cell_ratio_min": 8,
                          "time_ratio_min": 4, "max_div_max": div_max,
                          "cd_stress_rel_max": 0.03})
        passed = (passed and m["cd_rel_diff"] <= cfg["tolerance"] and m["cell_ratio"] >= 8
                  and m["time_ratio"] >= 4)
    else:
        m["cd_rel_err"] = abs(amr["cd"] - CD_REFERENCE) / CD_REFERENCE
        reference["cd_rel_err_max"] = cfg["tolerance"]
        passed = passed and m["cd_rel_err"] <= cfg["tolerance"]
    return {"metrics": m, "reference": reference, "passed": bool(passed)}
