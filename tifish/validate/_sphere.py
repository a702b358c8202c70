"""Shared sphere runs of the immersed-boundary validation cases (sphere-re20, sphere-re100,
moving-sphere): a fixed sphere in a uniform stream, and a sphere towed through fluid at rest.

Non-dimensional set-up: D = 1 m, U = 1 m/s, ρ = 1 kg/m³, µ = 1/Re Pa s, so times are in D/U
and C_d = F_x / (½ ρ U² π D²/4). The stream runs along +x; the four lateral sides are free-slip
walls in both set-ups, so in the sphere's frame the towed case sees the same side walls as the
fixed one (a free-slip wall exerts no shear whether or not it slides) and the two differ only
in where the end walls are and in the frame the grid moves with: Galilean invariance of the
immersed boundary is what their difference measures.
"""
from __future__ import annotations

import time

import numpy as np

import tifish

D = 1.0
U = 1.0
RHO = 1.0


def _area() -> float:
    return 0.25 * np.pi * D * D


def _setup(re: float, d_over_h: float, lengths, origin, boundary):
    from tifish.run import runtime
    if runtime.current() is None:
        tifish.init()
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver
    h = D / d_over_h
    shape = [int(round(L / h)) for L in lengths]
    # Cells along x rounded up to a multiple of 8 (the box grows downstream / behind the
    # sphere) so the multigrid can halve three times.
    shape[0] = 8 * int(np.ceil(shape[0] / 8))
    shape = tuple(shape)
    grid = Grid(shape, h, origin)
    solver = FlowSolver(grid, RHO, RHO * U * D / re, boundary, tolerance=1e-3)
    return grid, solver, h


def _run(solver, body, t_end: float, cfl: float, h: float, log_every: int = 0):
    """Run to t_end with one fixed step dt = cfl h / (1.5 U) (the fluid near the sphere
    reaches about 1.5 U), or the viscous limit ν dt/h² = 0.05 if smaller. Fixed, because direct forcing divides the slip left by the previous
    step by dt: a changing (or a short last) step shows up as a jump of the force."""
    t0 = time.perf_counter()
    # Viscous limit: AB2 on the 7-point Laplacian is stable up to ν dt/h² = 1/12; the run at
    # 0.080 (Re 20, D/h 8) blew up, so keep to 0.05 (solver.cfl_dt allows cfl/3 = 0.1).
    dt_visc = 0.05 * h * h / solver.nu
    steps = int(np.ceil(t_end / min(cfl * h / (1.5 * U), solver.cfl_dt(cfl), dt_visc)))
    dt = t_end / steps
    for n in range(1, steps + 1):
        solver.step(dt)
        if log_every and n % log_every == 0:
            cd = body.force[0] / (0.5 * RHO * U * U * _area())
            print(f"t={solver.time:.3f} step={n} cd={cd:.4f} slip={body.slip:.3g} "
                  f"cycles={solver.last_cycles} wall={time.perf_counter() - t0:.0f}s", flush=True)
    return steps, time.perf_counter() - t0


def window_cd(body, t_from: float, t_to: float, sign: float = 1.0) -> float:
    """Time-weighted mean drag coefficient over [t_from, t_to] (in D/U) from the history."""
    t, force, _ = body.force_history()
    m = (t > t_from) & (t <= t_to)
    if m.sum() < 2:
        raise ValueError("averaging window holds fewer than two steps")
    dt = np.diff(np.concatenate([[t[m][0] - (t[m][1] - t[m][0])], t[m]]))
    return float(sign * (force[m, 0] * dt).sum() / dt.sum() / (0.5 * RHO * U * U * _area()))


def fixed_sphere_setup(re: float, d_over_h: float, upstream: float, downstream: float,
                       lateral: float, iterations: int = 2, kernel: str = "roma3",
                       shift: float = 0.0):
    """(grid, solver, body, h) of `fixed_sphere` at t = 0, before any step."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.ib import RETRACTION, ImmersedBody
    grid, solver, h = _setup(re, d_over_h, (upstream + downstream, lateral, lateral),
                             (-upstream, -0.5 * lateral, -0.5 * lateral),
                             Boundary.channel(U, lateral="freeslip"))
    pos, vol = sphere_cloud(0.5 * D, 0.75 * h, centre=(shift * h, 0.0, 0.0),
                            retraction=RETRACTION * h)
    body = ImmersedBody(pos, vol, iterations=iterations, kernel=kernel)
    solver.forcings.append(body)
    u, v, w = grid.velocity_numpy()
    grid.set_velocity(u + U, v, w)
    return grid, solver, body, h


def fixed_sphere(re: float, d_over_h: float, upstream: float, downstream: float,
                 lateral: float, t_end: float, average: float, cfl: float = 0.3,
                 iterations: int = 2, kernel: str = "roma3", shift: float = 0.0,
                 log_every: int = 0) -> dict:
    """Fixed sphere at the origin in a uniform stream: inflow at x = -upstream (D), convective
    outflow at x = downstream, free-slip walls at ±lateral/2 in y and z. Runs to t_end (D/U)
    from an impulsive start (uniform U everywhere) and returns the mean C_d over the last
    ``average`` D/U, its history and the set-up figures. ``shift``: the sphere centre moved
    along x by this fraction of a cell (the grid is otherwise aligned with a node at the
    centre), to sample the sub-cell positions a towed sphere passes through."""
    grid, solver, body, h = fixed_sphere_setup(re, d_over_h, upstream, downstream, lateral,
                                               iterations, kernel, shift)
    pos = body._positions_np
    steps, wall = _run(solver, body, t_end, cfl, h, log_every)
    t, force, _ = body.force_history()
    return {
        "cd": window_cd(body, t_end - average, t_end),
        "time": t, "cd_history": force[:, 0] / (0.5 * RHO * U * U * _area()),
        "body": body, "solver": solver,
        "setup": {"re": re, "d_over_h": d_over_h, "shape": list(grid.shape),
                  "cells": grid.n_cells, "points": len(pos), "box_over_d":
                  [upstream + downstream, lateral, lateral], "blockage": _area() / lateral**2,
                  "steps": steps, "wall_s": wall, "max_div": solver.max_divergence(),
                  "slip": body.slip},
    }


def towed_sphere(re: float, d_over_h: float, ahead: float, behind: float, lateral: float,
                 t_end: float, average: float, cfl: float = 0.3,
                 iterations: int = 2, kernel: str = "roma3", log_every: int = 0) -> dict:
    """Sphere towed at U along -x through fluid at rest in a closed box with free-slip walls,
    started impulsively at t = 0; its drag (+x, against the motion) is averaged over the last
    ``average`` D/U. The box spans x in [-(ahead + U t_end), behind] (D), so the sphere ends
    ``ahead`` diameters from the wall it moves towards and starts ``behind`` diameters from the
    one it leaves: the same distances as upstream/downstream of the fixed case."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.ib import RETRACTION, ImmersedBody
    travel = U * t_end
    length = ahead + travel + behind
    grid, solver, h = _setup(re, d_over_h, (length, lateral, lateral),
                             (-(ahead + travel), -0.5 * lateral, -0.5 * lateral),
                             Boundary.closed_box(slip=True))
    pos0, vol = sphere_cloud(0.5 * D, 0.75 * h, retraction=RETRACTION * h)
    vel = np.tile([-U, 0.0, 0.0], (len(pos0), 1))

    def motion(t: float):
        return pos0 + np.array([-U * t, 0.0, 0.0]), vel

    # The body moves from t = 0+; the fluid momentum inside it jumps from 0 to -ρVU in the first
    # step (the start-up impulse), which is outside every averaging window.
    body = ImmersedBody(pos0, vol, motion=motion, iterations=iterations, kernel=kernel)
    solver.forcings.append(body)
    steps, wall = _run(solver, body, t_end, cfl, h, log_every)
    t, force, _ = body.force_history()
    return {
        "cd": window_cd(body, t_end - average, t_end),
        "time": t, "cd_history": force[:, 0] / (0.5 * RHO * U * U * _area()),
        "body": body, "solver": solver,
        "setup": {"re": re, "d_over_h": d_over_h, "shape": list(grid.shape),
                  "cells": grid.n_cells, "points": len(pos0), "box_over_d":
                  [length, lateral, lateral], "blockage": _area() / lateral**2,
                  "steps": steps, "wall_s": wall, "max_div": solver.max_divergence(),
                  "slip": body.slip},
    }


def richardson(h: list[float], cd: list[float]) -> tuple[float, float | None]:
    """Extrapolate C_d to h -> 0 from a grid study, finest last: (C_d at h = 0, order).

    Three grids give the observed order p from (C₁ - C₂)/(C₂ - C₃) = (h₁^p - h₂^p)/(h₂^p - h₃^p)
    (solved by bisection); when that has no root in [0.5, 3] or only two grids are given, the
    immersed boundary's formal first order is used (order None in the result)."""
    h = [float(x) for x in h]
    c = [float(x) for x in cd]
    p = None
    if len(h) >= 3:
        (h1, h2, h3), (c1, c2, c3) = h[-3:], c[-3:]
        target = (c1 - c2) / (c2 - c3) if c2 != c3 else np.inf

        def g(q):
            return (h1**q - h2**q) / (h2**q - h3**q) - target

        lo, hi = 0.5, 3.0
        if np.isfinite(target) and g(lo) * g(hi) < 0:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if g(lo) * g(mid) > 0 else (lo, mid)
            p = 0.5 * (lo + hi)
    q = 1.0 if p is None else p
    ha, hb, ca, cb = h[-2], h[-1], c[-2], c[-1]
    return cb + (cb - ca) * hb**q / (ha**q - hb**q), p


def fixed_case(re: float, cd_reference: float, source: str, presets: dict,
               preset: str) -> dict:
    """The body of the `sphere-re20` / `sphere-re100` cases: run the preset, compare C_d.

    A preset with one ``d_over_h`` compares that grid's C_d; with a list (coarse to fine) it
    runs the grid study, compares the finest grid's C_d and reports the Richardson
    extrapolation (`richardson`) beside it."""
    if preset not in presets:
        raise ValueError(f"preset must be one of {sorted(presets)}, not {preset!r}")
    cfg = dict(presets[preset])
    tol = cfg.pop("tolerance")
    wider = cfg.pop("wider", None)
    res = cfg["d_over_h"]
    res = list(res) if isinstance(res, (list, tuple)) else [res]
    runs = [fixed_sphere(re, r, cfg["upstream"], cfg["downstream"], cfg["lateral"],
                         cfg["t_end"], cfg["average"]) for r in res]
    cds = [r["cd"] for r in runs]
    st = runs[-1]["setup"]
    metrics = {"cd_finest": cds[-1], "d_over_h": float(res[-1]), "blockage": st["blockage"],
               "box_over_d": st["box_over_d"], "cells": st["cells"], "points": st["points"],
               "steps": st["steps"], "run_s": sum(r["setup"]["wall_s"] for r in runs),
               "max_div": st["max_div"]}
    cd = cds[-1]
    if len(res) > 1:
        cd_0, order = richardson([1.0 / r for r in res], cds)
        metrics.update({"cd_by_d_over_h": {str(r): c for r, c in zip(res, cds)},
                        "cd_extrapolated": cd_0, "observed_order": order,
                        "extrapolated_relative_error": cd_0 / cd_reference - 1.0})
    metrics["cd"] = cd
    metrics["relative_error"] = cd / cd_reference - 1.0
    if wider:
        w = fixed_sphere(re, res[-1], cfg["upstream"], cfg["downstream"], wider,
                         cfg["t_end"], cfg["average"])
        metrics["cd_wider_box"] = w["cd"]
        metrics["wider_lateral_over_d"] = float(wider)
    reference = {"cd": cd_reference, "source": source, "re": re, "tolerance": tol,
                 "t_end": cfg["t_end"], "average_over": cfg["average"],
                 "blockage_correction": "none: box sized (side walls 8 D -> 12 D apart, "
                                        "D/h 8: -0.4 % C_d at Re 20, -0.6 % at Re 100)",
                 "cd_is": "the finest grid's (cd_extrapolated: Richardson, first order "
                          "with two grids)" if len(res) > 1 else "single grid"}
    return {"metrics": metrics, "reference": reference,
            "passed": bool(abs(cd / cd_reference - 1.0) <= tol)}
