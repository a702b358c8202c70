"""Validation `amr-poisson`: a manufactured solution on a 3-level composite grid.

φ = sin(2πx + 0.3) sin(2πy + 1.1) sin(2πz + 0.7) + exp(-|x - c|² / σ²) on the periodic unit
box (the bump, σ = 0.08, sits across the finest level's boundary; its periodic images are
below 1e-10), b = ∇²φ exactly at the cell centres. Level 1 covers [0.25, 0.75] × [0.5, 1] ×
[0.25, 0.5] (off-centre, against the periodic seam in y), level 2 [0.375, 0.5] ×
[0.625, 0.8125] × [0.3125, 0.4375], ratio 4 (or 2), three resolutions with the same geometry.

Metrics: ``order`` (max-norm error over the composite grid, the two finest resolutions),
``mg_factor`` (mean reduction of the composite residual per V-cycle application: BiCGStab
applies two per iteration), ``fac_factor`` (FAC alone, as a stationary iteration),
``err_cf_ratio`` (max error in cells beside a coarse-fine face over the max error elsewhere),
``cost_scaling`` (V-cycle time per active cell at the finest resolution over the coarsest:
flat cost is ≲ 1), the errors, cells per level and iterations.
"""
from __future__ import annotations

import math

import numpy as np

PRESETS = {"quick": {"n0": (8, 16), "ratio": 4},
           "full": {"n0": (8, 16, 32), "ratio": 4}}
BOXES = [((0.25, 0.5, 0.25), (0.75, 1.0, 0.5)),
         ((0.375, 0.625, 0.3125), (0.5, 0.8125, 0.4375))]
CENTRE = np.array([0.44, 0.70, 0.36])
SIGMA = 0.08


def exact(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(φ, ∇²φ) at points X (…, 3)."""
    k = 2 * math.pi
    s = [np.sin(k * X[..., 0] + 0.3), np.sin(k * X[..., 1] + 1.1), np.sin(k * X[..., 2] + 0.7)]
    phi = s[0] * s[1] * s[2]
    lap = -3 * k * k * phi
    d2 = np.sum((X - CENTRE) ** 2, axis=-1)
    g = np.exp(-d2 / SIGMA ** 2)
    return phi + g, lap + g * (4 * d2 / SIGMA ** 4 - 6 / SIGMA ** 2)


def cf_cells(hier) -> list[np.ndarray]:
    """Per level, a boolean over interior cells (interior_cells order): beside a coarse-fine
    face (a fine cell whose face neighbour is coarser, or a coarse cell beside a finer one)."""
    out = []
    for l, lay in enumerate(hier.levels):
        _, G = lay.interior_cells()
        near = np.zeros(len(G), dtype=bool)
        for a in range(3):
            for side in (-1, 1):
                Gn = G.copy()
                Gn[:, a] += side
                Gw = lay.wrap(Gn)
                if l > 0:
                    near |= ~lay.covers(Gw)
                if l + 1 < hier.n_levels:
                    fine = hier.levels[l + 1]
                    r = hier.refine_ratio
                    me = fine.covers(G * r)
                    near |= ~me & fine.covers(Gw * r)
        out.append(near)
    return out


def solve_case(n0: int, ratio: int = 4, block: int = 8) -> dict:
    """Solve on the hierarchy with level-0 cells n0³; errors, convergence, sizes."""
    import taichi as ti

    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.poisson import CompositePoisson
    from tifish.flow.grid import real_type

    hier = Hierarchy.from_boxes((n0,) * 3, 1.0 / n0, BOXES, refine_ratio=ratio, block=block)
    dtype = real_type()
    solver = CompositePoisson(hier, dtype)
    b, x = solver.new_vector(), solver.new_vector()
    for l, lay in enumerate(hier.levels):
        flat, G = lay.interior_cells()
        arr = np.zeros(max(lay.size, 1))
        arr[flat] = exact(lay.cell_centres(G, hier.origin))[1]
        b[l].from_numpy(arr.astype(np.float32 if dtype == ti.f32 else np.float64))
    tol = 1e-5 if dtype == ti.f32 else 1e-10
    res = solver.solve(b, x, rtol=tol, max_iterations=40)
    hist = solver.last_history
    vcyc = max(solver.last_vcycles, 1)
    mg_factor = (hist[-1] / hist[0]) ** (1.0 / vcyc)
    # the error, mean-matched over the composite grid (φ is defined up to a constant)
    near = cf_cells(hier)
    errs, vols, near_all = [], [], []
    for l, lay in enumerate(hier.levels):
        flat, G = lay.interior_cells()
        valid = np.ones(len(flat), dtype=bool)
        if l + 1 < hier.n_levels:
            valid = ~hier.levels[l + 1].covers(G * ratio)
        num = x[l].to_numpy().astype(np.float64)[flat]
        ex = exact(lay.cell_centres(G, hier.origin))[0]
        errs.append((num - ex)[valid])
        vols.append(np.full(valid.sum(), lay.h ** 3))
        near_all.append(near[l][valid])
    e = np.concatenate(errs)
    w = np.concatenate(vols)
    e -= np.sum(e * w) / np.sum(w)
    nr = np.concatenate(near_all)
    err_max = float(np.max(np.abs(e)))
    return {"n0": n0, "err_max": err_max, "err_l2": float(math.sqrt(np.sum(e * e * w))),
            "err_cf": float(np.max(np.abs(e[nr]))), "err_rest": float(np.max(np.abs(e[~nr]))),
            "mg_factor": float(mg_factor), "iterations": solver.last_iterations,
            "vcycles": solver.last_vcycles, "residual": float(res / hist[0]),
            "cells": hier.active_cells_per_level(), "solver": solver, "b": b}


def vcycle_ns_per_cell(case: dict, repeats: int = 5) -> float:
    """Median wall time of one V-cycle per active cell (ns), after a warm-up cycle."""
    import time

    import taichi as ti

    solver = case["solver"]
    z = solver.new_vector()
    times = []
    for i in range(repeats + 1):
        ti.sync()
        t = time.perf_counter()
        solver.vcycle(case["b"], z)
        ti.sync()
        if i:
            times.append(time.perf_counter() - t)
    return float(np.median(times)) / sum(case["cells"]) * 1e9


def fac_factor(case: dict, cycles: int = 6) -> float:
    """Mean residual reduction per cycle of FAC alone, from zero."""
    solver = case["solver"]
    x = solver.new_vector()
    hist = solver.fac_solve(case["b"], x, cycles)
    return float((hist[-1] / hist[0]) ** (1.0 / cycles))


def run(preset: str = "quick") -> dict:
    """Validation case `amr-poisson` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"amr-poisson: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    cases = [solve_case(n, cfg["ratio"]) for n in cfg["n0"]]
    a, b = cases[-2], cases[-1]
    order = math.log(a["err_max"] / b["err_max"]) / math.log(b["n0"] / a["n0"])
    order_l2 = math.log(a["err_l2"] / b["err_l2"]) / math.log(b["n0"] / a["n0"])
    fine = cases[-1]
    ns = [vcycle_ns_per_cell(c) for c in cases]
    metrics = {
        "ns_per_cell_vcycle": {str(c["n0"]): v for c, v in zip(cases, ns)},
        "cost_scaling": ns[-1] / ns[0],
        "order": order, "order_l2": order_l2,
        "mg_factor": max(c["mg_factor"] for c in cases),
        "fac_factor": fac_factor(fine),
        "err_cf_ratio": fine["err_cf"] / fine["err_rest"],
        "err_max": [c["err_max"] for c in cases],
        "iterations": [c["iterations"] for c in cases],
        "cells_per_level": [c["cells"] for c in cases],
        "n0": list(cfg["n0"]), "refine_ratio": cfg["ratio"],
        "precision": runtime.current()["precision"],
    }
    reference = {"order_min": 1.8, "mg_factor_max": 0.2}
    passed = order >= 1.8 and metrics["mg_factor"] <= 0.2
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
