"""Validation `amr-tgv`: the Taylor-Green vortex (2-D, extruded in z, periodic) on a
two-level hierarchy whose refined region (ratio 4) covers part of one vortex.

    u = U sin(kx) cos(ky) F(t),  v = -U cos(kx) sin(ky) F(t),  w = 0,  F = exp(-2νk²t)

Box [0, 2π)² × [0, π/2) with n0 × n0 × n0/4 level-0 cells; level 1 covers x/2π ∈
[0.125, 0.5], y/2π ∈ [0.25, 0.625] and all of z, so its coarse-fine boundary cuts across the
vortex where the velocity and its gradients are large. dt = 0.25 h_fine / (2U) (the fine
cells set the step), capped by `tifish.flow.cfl.stable_dt`'s viscous limit ν dt / h² ≤ 0.05
(at n0 = 64 the advective step alone gives 0.10: 12 ν dt / h² = 1.22 is beyond AB2's
stability bound of 1 and the run diverges near t = 0.3), Re = U/(kν) = 50, to t = T.

Velocities are finite-volume face means (`AMRFlow.set_velocity`): initialised with the exact
face means, so the composite field starts discretely divergence free, and compared with
them. (Point values would start the composite grid with an O(h) divergence on its
coarse-fine cells, whose projection costs more than all the time stepping.)

Metrics: ``order`` (L2 velocity error over the composite grid, level 0 and level 1 refined
together, the two finest runs), ``err_ratio`` (composite error over the error of the level-0 grid
alone, same dt and T; ``err_uniform_solver``: the uniform `FlowSolver` on that grid,
point-value error, as a cross-check), ``max_div`` (max |∇·u| h / U over the composite grid
after the last projection), the errors, iterations.

What ``err_ratio`` measures, and a second measure beside it. On level 0 alone the vortex is
a special case: a single Taylor-Green mode's nonlinear term is a
gradient, and so, to high order, is its discrete MAC form, so the uniform grid's truncation
error goes into the pressure and its velocity error converges faster than second order
(``uniform_order``, n0 16 → 32 at T = 0.1: 3.1). The composite grid mixes two discretisations
of that gradient and keeps an ordinary O(h0²) error beside the coarse-fine boundary, so the
ratio grows about as h0⁻¹ (2.75, 4.95, 11.7 at n0 = 16, 32, 64).
``err_ratio_two_mode`` asks the question on a flow with less of that cancellation, two modes
ψ = sin x sin y + 0.6 sin(2x + 0.4) sin(y + 1.1) (u = ∂ψ/∂y, v = −∂ψ/∂x, face means exact
from ψ), which has no closed-form solution: the composite and the level-0 errors against a
uniform reference run at the finest spacing everywhere, same dt, restricted to each face by
area means (checked on the vortex itself, where it reproduces the exact errors to 0.1 %).
There the uniform error is of second order (order 2.2) and refinement may be judged:
measured 0.957 (n0 16, T 0.1: quick), 1.029 (n0 32, T 0.1), 0.947 and 0.960 (n0 16 and 32,
T 1: full). Where it is not below 1: the coarse faces within two coarse cells of the fine
level carry 1.6 × the uniform grid's error there (n0 32, T 0.1), which the tangential
refluxing adds (the coarse CV beside the boundary takes the fine fluxes, an O(h0) truncation
error on those CVs, the price of conserving momentum across levels; without it the band is at
the uniform grid's error and the ratio 0.95); the refined patch's own error is 0.6 × the
uniform's there, not 1/16, because the pressure carries the coarse error into it.
A vortex carried by a uniform stream (0.5, 0.25) U across the coarse-fine boundary stays a
single mode (level-0 order 2.4): ratio 1.78 and 2.20 at n0 16 and 32 (T 0.1), 1.58 and 1.76
without the tangential refluxing; so flow through the boundary costs more than the two-mode
flow shows, and ``passed`` keeps the issue's target on the vortex's ``err_ratio``.

Where the vortex's composite error comes from (n0 32, T 0.1, measured with the case's
functions and ν changed). It is convective: at Re 5000 the composite error is 1.42e-4, at
Re 50 1.36e-4 (ratios 3.72 and 4.91). It grows linearly from the first step (8.8e-6 after
one, 1.74e-4 after 20, 3.52e-4 after 40), and it is largest inside the refined patch, a
smooth flow across it closed by a return flow outside: the projected image of a jump on the
coarse-fine boundary. A projection alone shows the jump. Take the vortex plus
0.01 ∇(cos 2x + cos 2y) (face means): level 0 alone removes the gradient to 2.8e-16, because
a one-dimensional mode is a discrete gradient exactly, but the composite grid leaves 1.43e-4
and 3.57e-5 (n0 16, 32). Each level's convective term of the single mode is a discrete
gradient ∇p_h plus an O(h²) truncation that is nearly a gradient too, so the two levels'
potentials differ by O(h₀²) across the boundary. That jump is no composite gradient, so it
stays in the velocity: second order (order 2.3 here) against level 0's superconvergent 3.1.
A quartic tangential interpolation and a cubic normal one in the cell ghosts change the ratio
by under 3 % (4.91 → 4.83). Converting the coarse cell means to the fine convention in the
pressure's ghosts cuts the projection test's error 3.6× (3.57e-5 → 9.9e-6) but raises the
vortex's ratio (3.72 → 5.42 at Re 5000), so it was not kept.

``err_ratio_stokes`` tests the viscous coarse-fine fluxes with the same exact solution
at amplitude `STOKES_SPEED` (Re 0.005; level 0's error is then the ordinary O(h²) of its
decay rate). It is the composite error over level 0's alone, with the same dt, and
``stokes_order`` is the composite error's order. The fine faces' ghosts convert the coarse
face means to the fine faces' convention (`tifish.amr.face_ghosts.MEAN_CONSISTENT`), which
gives 0.935 and 0.945 at n0 16 and 32 (T 0.25, order 1.97). Without the conversion it was
1.05 and 1.53 (order 1.45): there the error sat in a band of tangential velocity on both sides
of the boundary.
"""
from __future__ import annotations

import math

import numpy as np

from tifish.validate.tgv import DENSITY, NU, SPEED, WAVENUMBER

PRESETS = {"quick": {"n0": (16, 32), "time": 0.1, "two_mode_n0": 16, "stokes_time": 0.25},
           "full": {"n0": (16, 32, 64), "time": 1.0, "two_mode_n0": 32, "stokes_time": 1.0}}
#: The Stokes vortex's amplitude (m/s): Re = U/(kν) = 0.005, so the convective term is
#: 10⁻⁴ of the viscous one and the same exact solution tests the viscous coarse-fine fluxes
STOKES_SPEED = 1e-4
TWO_MODE = (0.6, 0.4, 1.1)    # ψ = sin x sin y + B sin(2x + φ) sin(y + χ): (B, φ, χ)
BOX = ((0.125, 0.25, 0.0), (0.5, 0.625, 1.0))      # fractions of the box
COURANT = 0.25


def exact(t: float, nu: float = NU, speed: float = SPEED):
    """The exact face-mean velocity ``fn(points (m, 3), c, h)`` at time t (s) of the vortex
    of amplitude ``speed`` (m/s): the mean over the h × h face centred at each point (the
    finite-volume unknown; a face mean of sin(ky) over [y - h/2, y + h/2] is
    sin(ky) · sin(kh/2) / (kh/2))."""
    F = math.exp(-2.0 * nu * WAVENUMBER ** 2 * t)
    k, U = WAVENUMBER, speed

    def fn(X, c, h):
        mean = math.sin(k * h / 2) / (k * h / 2)
        if c == 0:
            return U * F * mean * np.sin(k * X[:, 0]) * np.cos(k * X[:, 1])
        if c == 1:
            return -U * F * mean * np.cos(k * X[:, 0]) * np.sin(k * X[:, 1])
        return np.zeros(len(X))
    return fn


def two_mode(X: np.ndarray, c: int, h: float) -> np.ndarray:
    """Face means (m/s) of the two-mode flow of ``err_ratio_two_mode`` at t = 0 (``fn`` of
    `AMRFlow.set_velocity`): differences of the stream function across each face."""
    B, phi, chi = TWO_MODE

    def psi(x, y):
        return np.sin(x) * np.sin(y) + B * np.sin(2 * x + phi) * np.sin(y + chi)

    x, y = X[:, 0], X[:, 1]
    if c == 0:
        return SPEED * (psi(x, y + h / 2) - psi(x, y - h / 2)) / h
    if c == 1:
        return -SPEED * (psi(x + h / 2, y) - psi(x - h / 2, y)) / h
    return np.zeros(len(X))


def reference_faces(flow):
    """``fn(points (m, 3), c, h)`` of a one-level, periodic `AMRFlow`: the area mean of its
    faces over the face of edge h centred at each point (a multiple of its spacing)."""
    lay = flow.hier.levels[0]
    g = lay.h
    planes = []
    for c in range(3):
        flat, pos = flow.own_faces(0, c)
        idx = np.rint(pos / g - 0.5).astype(np.int64)
        idx[:, c] = np.rint(pos[:, c] / g).astype(np.int64)
        arr = np.zeros(idx.max(axis=0) + 1)
        arr[tuple(idx.T)] = flow.levels[0].u[c].to_numpy().astype(np.float64)[flat]
        planes.append(arr)

    def fn(X, c, h):
        m = int(round(h / g))
        arr = planes[c]
        base = np.rint((X - h / 2) / g).astype(np.int64)
        base[:, c] = np.rint(X[:, c] / g).astype(np.int64)
        a1, a2 = [a for a in range(3) if a != c]
        out = np.zeros(len(X))
        for d1 in range(m):
            for d2 in range(m):
                I = base.copy()
                I[:, a1] += d1
                I[:, a2] += d2
                out += arr[tuple((I % np.asarray(arr.shape)).T)]
        return out / m ** 2
    return fn


def _flow(n0: int, refined: bool, fine_everywhere: bool = False, ratio: int = 4):
    """The vortex box's AMRFlow: n0 level-0 cells per 2π, level 1 over ``BOX`` when refined;
    ``fine_everywhere``: one level at the refined spacing over the whole box."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.flow.grid import real_type
    import taichi as ti

    L = 2.0 * math.pi / WAVENUMBER
    m = ratio if fine_everywhere else 1
    cells0 = (n0 * m, n0 * m, n0 * m // 4)
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in BOX)
    hier = Hierarchy.from_boxes(cells0, L / (n0 * m), [(lo, hi)] if refined else [],
                                refine_ratio=ratio)
    dtype = real_type()
    tol = 1e-5 if dtype == ti.f32 else 1e-10       # relative residual: f32 reaches ~1e-6
    return AMRFlow(hier, dtype, DENSITY, NU * DENSITY, tolerance=tol)


def two_mode_ratio(n0: int, t_end: float, ratio: int = 4) -> dict:
    """``err_ratio_two_mode`` (module docstring): the two-mode flow on the composite grid and
    on level 0 alone against the uniform run at the finest spacing, same dt, to ``t_end``."""
    from tifish.flow.cfl import stable_dt

    L = 2.0 * math.pi / WAVENUMBER
    dt = stable_dt(2.0 * SPEED, L / (n0 * ratio), NU, COURANT)
    steps = int(math.ceil(t_end / dt - 1e-9))
    dt = t_end / steps
    flows = {"reference": _flow(n0, False, fine_everywhere=True, ratio=ratio),
             "refined": _flow(n0, True, ratio=ratio), "uniform": _flow(n0, False, ratio=ratio)}
    for flow in flows.values():
        flow.set_velocity(two_mode)
        flow.project(None)
        for _ in range(steps):
            flow.step(dt)
    truth = reference_faces(flows["reference"])
    err = {k: flows[k].velocity_error(truth) for k in ("refined", "uniform")}
    e_ref, e_uni = (err[k][0] / err[k][1] for k in ("refined", "uniform"))
    return {"err_ratio_two_mode": e_ref / e_uni, "err_two_mode": e_ref,
            "err_two_mode_uniform": e_uni, "two_mode_n0": n0, "two_mode_steps": steps}


def stokes_ratios(n0s, t_end: float) -> dict:
    """``err_ratio_stokes`` (module docstring): the Stokes vortex on the composite grid over
    level 0 alone (same dt, the viscous limit of the fine cells), per n0, and the composite
    error's order over the two finest."""
    ratios, errors = [], []
    for n0 in n0s:
        r = simulate(n0, t_end, speed=STOKES_SPEED)
        u = simulate(n0, t_end, refined=False, dt=r["dt"], speed=STOKES_SPEED)
        ratios.append(r["error"] / u["error"])
        errors.append(r["error"])
    order = math.log(errors[-2] / errors[-1]) / math.log(n0s[-1] / n0s[-2])
    return {"err_ratio_stokes": ratios[-1], "err_ratio_stokes_per_n0": ratios,
            "stokes_order": order}


def simulate(n0: int, t_end: float, ratio: int = 4, refined: bool = True,
             dt: float | None = None, speed: float = SPEED) -> dict:
    """Run the vortex (amplitude ``speed``, m/s; `STOKES_SPEED`: the Stokes vortex) on the
    hierarchy with n0 level-0 cells per 2π (``refined`` False: level 0 alone, the uniform
    grid) to ``t_end``; error and counts. dt: default from the finest cells."""
    from tifish.flow.cfl import stable_dt

    flow = _flow(n0, refined, ratio=ratio)
    hier = flow.hier
    flow.set_velocity(exact(0.0, speed=speed))
    flow.project(None)
    h_f = hier.finest.h
    if dt is None:      # the advective step of the finest cells within AB2's viscous limit
        dt = stable_dt(2.0 * speed, h_f, NU, COURANT)
    steps = int(math.ceil(t_end / dt - 1e-9))
    dt = t_end / steps
    its = 0
    for _ in range(steps):
        flow.step(dt)
        its += flow.last_iterations
    num, den = flow.velocity_error(exact(t_end, speed=speed))
    return {"n0": n0, "steps": steps, "error": num / den, "dt": dt,
            "max_div": flow.max_divergence() * h_f / speed,
            "iterations_per_step": its / steps, "cells": hier.active_cells_per_level()}


def run(preset: str = "quick") -> dict:
    """Validation case `amr-tgv` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime
    from tifish.validate import tgv

    if preset not in PRESETS:
        raise ValueError(f"amr-tgv: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    runs = [simulate(n, cfg["time"]) for n in cfg["n0"]]
    a, b = runs[-2], runs[-1]
    order = math.log(a["error"] / b["error"]) / math.log(b["n0"] / a["n0"])
    # the uniform grid at the level-0 spacing: the same solver without level 1, same dt
    uniform = simulate(b["n0"], cfg["time"], refined=False, dt=b["dt"])
    uniform_a = simulate(a["n0"], cfg["time"], refined=False, dt=b["dt"])
    reference_uniform = tgv.simulate(b["n0"], cfg["time"])
    two = two_mode_ratio(cfg["two_mode_n0"], cfg["time"])
    stokes = stokes_ratios(cfg["n0"], cfg["stokes_time"])
    f64 = runtime.current()["precision"] == "f64"
    metrics = {
        "order": order,
        "err_ratio": b["error"] / uniform["error"],
        "max_div": max(r["max_div"] for r in runs),
        "errors": {str(r["n0"]): r["error"] for r in runs},
        "err_uniform": uniform["error"],
        "uniform_order": math.log(uniform_a["error"] / uniform["error"]) / math.log(b["n0"] / a["n0"]),
        **two,
        **stokes,
        "err_uniform_solver": reference_uniform["error"],
        "iterations_per_step": [r["iterations_per_step"] for r in runs],
        "cells_per_level": [r["cells"] for r in runs],
        "steps": [r["steps"] for r in runs],
        "precision": runtime.current()["precision"],
    }
    div_max = 1e-8 if f64 else 1e-4
    # the target stays the vortex's err_ratio; err_ratio_two_mode (a flow whose level-0
    # error is not superconvergent, module docstring) is reported beside it
    reference = {"order_min": 1.8, "err_ratio_max": 1.0, "max_div_max": div_max,
                 "err_ratio_two_mode_max": 1.0, "err_ratio_stokes_max": 1.0}
    passed = order >= 1.8 and metrics["err_ratio"] <= 1.0 and metrics["max_div"] <= div_max
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
