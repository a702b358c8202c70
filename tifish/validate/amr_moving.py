"""Validation `amr-moving`: a sphere towed across the box at Re 100 on an adaptive hierarchy
that follows it (regrids as it crosses block and level boundaries), against the fixed sphere
in a stream on the same hierarchy settings (also adaptive: its wake grows through regrids).

Set-ups as `tifish.validate._sphere` (D = U = ρ = 1, µ = 1/Re, free-slip side walls;
towed: a closed box, the sphere moving along -x from rest; fixed: inflow upstream,
convective outflow downstream; both impulsive, so in the sphere's frame they start from the
same field), with refinement by 2 from level 0 to the finest D/h. Tagging
(`tifish.amr.tagging`): the finest level holds the sphere's points (every position until the
next regrid) with ``body_pad`` cells; level l+1 covers level l's cells where |ω| D/U exceeds
``thresholds[l]``; regrids follow `tifish.amr.adapt`'s cadence rule.

Metrics: ``cd_towed``, ``cd_fixed`` (mean over the last ``average`` D/U), ``cd_rel_diff``;
``body_outside_finest`` (steps at which a Lagrangian point's support left the finest level:
the body checks every point before it forces, and the run stops at the first); ``regrid_jump`` (the largest change of the drag across a
regrid, after the start-up's first D/U, relative to the mean drag) beside ``step_jump`` (the
same over the steps without a regrid); ``regrids``; ``max_div`` (after the last step, at the
run's tolerance, max |∇·u| h_f/U) and ``regrid_div`` (the largest max |∇·u| h_f/U straight
after a regrid, before the next projection: the prolongation keeps it); cells per level,
regrid time share.
"""
from __future__ import annotations

import math
import time

import numpy as np

RE = 100.0

PRESETS = {
    "quick": {"d_over_h": 8, "levels": 1, "ahead": 4.0, "behind": 6.0, "lateral": 6.0,
              "t_end": 3.0, "average": 1.0, "thresholds": (1.0,), "tolerance": 0.02},
    "full": {"d_over_h": 12, "levels": 2, "ahead": 5.0, "behind": 8.0, "lateral": 8.0,
             "t_end": 8.0, "average": 2.0, "thresholds": (0.5, 2.0), "tolerance": 0.02},
}


def _level0(cfg: dict, length: float, x_lo: float):
    h0 = 1.0 / (cfg["d_over_h"] / 2 ** cfg["levels"])
    lengths = np.array([length, cfg["lateral"], cfg["lateral"]])
    cells = tuple(int(8 * math.ceil(L / h0 / 8 - 1e-9)) for L in lengths)
    origin = np.array([x_lo, -0.5 * cells[1] * h0, -0.5 * cells[2] * h0])
    return cells, h0, origin


def sphere_run(cfg: dict, towed: bool, log_every: int = 0) -> dict:
    """The towed (``towed``) or fixed sphere of ``cfg`` on the adaptive hierarchy."""
    import taichi as ti

    from tifish.amr.adapt import LOOKAHEAD, Adaptive
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.patch import FinestLevelBody, FinestPatch, SupportError
    from tifish.amr.tagging import TagRule
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import real_type
    from tifish.flow.ib import RETRACTION, ImmersedBody
    from tifish.validate import _sphere

    U, D = _sphere.U, _sphere.D
    t_end = cfg["t_end"]
    travel = U * t_end if towed else 0.0
    length = cfg["ahead"] + travel + cfg["behind"]
    cells, h0, origin = _level0(cfg, length, -(cfg["ahead"] + travel))
    h = h0 / 2 ** cfg["levels"]
    # the first hierarchy: the sphere's box on every level (nesting), then adapted
    L = cfg["levels"]
    boxes = [(np.full(3, -(L - i) * D) - origin, np.full(3, (L - i) * D) - origin)
             for i in range(L)]
    hier = Hierarchy.from_boxes(cells, h0, boxes, refine_ratio=2, block=8,
                                periodic=(False, False, False), origin=origin)
    boundary = (Boundary.closed_box(slip=True) if towed
                else Boundary.channel(U, lateral="freeslip"))
    flow = AMRFlow(hier, real_type(), _sphere.RHO, _sphere.RHO * U * D / RE,
                   tolerance=1e-3, velocity_scale=U, boundary=boundary)
    pos0, vol = sphere_cloud(0.5 * D, 0.75 * h, retraction=RETRACTION * h)
    step = np.array([-U, 0.0, 0.0]) if towed else np.zeros(3)
    vel = np.tile(step, (len(pos0), 1))

    def points(t: float) -> np.ndarray:
        return pos0 + step * t

    motion = (lambda t: (points(t), vel)) if towed else None
    body = ImmersedBody(pos0, vol, motion=motion, iterations=2, kernel="roma3")
    dt = min(0.3 * h / (1.5 * U), 0.3 * h / (2.0 * U), 0.05 * h * h / flow.nu)
    steps = int(math.ceil(t_end / dt))
    dt = t_end / steps
    adapt = Adaptive(TagRule(tuple(cfg["thresholds"]), body_pad=6, buffer=4, nesting=2),
                     points, U if towed else 0.0, max_interval=40, t_end=t_end)
    # the body's box: the sphere, its travel over a rebuilt hierarchy's plan and the support
    margin = body.width // 2 + adapt.margin
    travel = (U if towed else 0.0) * dt * LOOKAHEAD * (adapt.max_interval + 1)
    shape = tuple(int(math.ceil((D + (travel if a == 0 else 0.0)) / h)) + 2 * margin
                  for a in range(3))
    patch = FinestPatch(flow, lo=np.zeros(3, dtype=np.int64), hi=np.asarray(shape))
    forcing = FinestLevelBody(body, patch)
    flow.forcings.append(forcing)
    if not towed:
        flow.set_velocity(lambda X, c, _h: np.full(len(X), U if c == 0 else 0.0))
    flow = adapt.regrid(flow, dt, patch)
    q = 0.5 * _sphere.RHO * U * U * _sphere._area()
    outside, regrid_div, regrid_steps = 0, 0.0, []
    wall = 0.0
    for n in range(1, steps + 1):
        ti.sync()
        t0 = time.perf_counter()
        if adapt.due(flow):
            before = flow.hier
            flow = adapt.regrid(flow, dt, patch)
            if flow.hier is not before:     # a diagnostic, not timed
                ti.sync()
                wall += time.perf_counter() - t0
                regrid_steps.append(n)
                regrid_div = max(regrid_div, flow.max_divergence() * h / U)
                t0 = time.perf_counter()
        try:     # the body checks every point's support before it forces (moving body)
            flow.step(dt)
        except SupportError:
            outside += 1
            break
        ti.sync()
        wall += time.perf_counter() - t0
        if log_every and n % log_every == 0:
            print(f"t={flow.time:.3f} step={n}/{steps} cd={body.force[0] / q:.4f} "
                  f"cells={flow.hier.active_cells_per_level()} regrids={adapt.regrids} "
                  f"wall={wall:.0f}s", flush=True)
    t, force, _ = body.force_history()
    cd = force[:, 0] / q
    window = (t > t_end - cfg["average"]) & (t <= t_end)
    cd_mean = float(np.mean(cd[window]))
    jumps = np.abs(np.diff(cd))           # jumps[k]: step k+1 → k+2 (1-based steps)
    late = t[1:] > 1.0
    at_regrid = np.zeros(len(jumps), dtype=bool)
    for s in regrid_steps:               # the step taken right after the regrid is step s
        if 2 <= s <= len(cd):
            at_regrid[s - 2] = True
    regrid_jump = float(np.max(jumps[at_regrid & late], initial=0.0)) / abs(cd_mean)
    step_jump = float(np.max(jumps[~at_regrid & late], initial=0.0)) / abs(cd_mean)
    return {"cd": cd_mean, "steps": steps, "wall_s": wall, "regrids": adapt.regrids,
            "regrid_wall_s": adapt.wall, "regrid_timings": dict(adapt.timings),
            "body_outside_finest": outside,
            "regrid_jump": regrid_jump, "step_jump": step_jump, "regrid_div": regrid_div,
            "max_div": flow.max_divergence() * h / U,
            "cells_per_level": flow.hier.active_cells_per_level(),
            "time": t, "cd_history": cd}


def run(preset: str = "quick") -> dict:
    """Validation case `amr-moving` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"amr-moving: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    towed = sphere_run(cfg, towed=True)
    fixed = sphere_run(cfg, towed=False)
    rel = abs(towed["cd"] - fixed["cd"]) / abs(fixed["cd"])
    m = {"cd_towed": towed["cd"], "cd_fixed": fixed["cd"], "cd_rel_diff": rel,
         "body_outside_finest": towed["body_outside_finest"] + fixed["body_outside_finest"],
         "regrid_jump": max(towed["regrid_jump"], fixed["regrid_jump"]),
         "step_jump": max(towed["step_jump"], fixed["step_jump"]),
         "regrids": [towed["regrids"], fixed["regrids"]],
         "max_div": max(towed["max_div"], fixed["max_div"]),
         "regrid_div": max(towed["regrid_div"], fixed["regrid_div"]),
         "regrid_share": (towed["regrid_wall_s"] + fixed["regrid_wall_s"])
         / (towed["wall_s"] + fixed["wall_s"]),
         "cells_per_level": [towed["cells_per_level"], fixed["cells_per_level"]],
         "steps": towed["steps"], "wall_s": [towed["wall_s"], fixed["wall_s"]],
         "precision": runtime.current()["precision"]}
    reference = {"cd_rel_diff_max": cfg["tolerance"], "regrid_jump_max": 0.02,
                 "body_outside_finest": 0}
    passed = (m["body_outside_finest"] == 0 and m["regrid_jump"] <= 0.02
              and rel <= cfg["tolerance"])
    return {"metrics": m, "reference": reference, "passed": bool(passed)}
