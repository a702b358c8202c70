"""Validation `poisson`: the pressure multigrid's convergence factor and cost scaling.

- ``mg_factor``: mean residual reduction per V-cycle (geometric mean over the cycles until the
  residual drops 1e-5 (float32) / 1e-9 (float64) below the start, at most 12), from x = 0 with a
  random zero-mean right-hand side, on the closed box (Neumann) and the periodic box; the
  larger of the two.
- ``cost_scaling``: time per cell of one V-cycle at the large size over the small one (full:
  128³ over 32³; quick: 64³ over 16³), median of repeated cycles after warm-up. A value near
  or below 1 means the cost per cell stays flat as the grid grows.
"""
from __future__ import annotations

import math
import time

import numpy as np

PRESETS = {"quick": {"factor_n": 32, "sizes": (16, 64), "repeats": 5},
           "full": {"factor_n": 64, "sizes": (32, 128), "repeats": 7}}


def _multigrid(n: int, periodic: bool):
    from tifish.flow.grid import real_type
    from tifish.flow.multigrid import Multigrid

    return Multigrid((n, n, n), real_type(), (periodic,) * 3)


def _random_rhs(mg, seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    b = rng.standard_normal(mg.shapes[0])
    b -= b.mean()
    mg.b[0].from_numpy(b.astype(mg.b[0].to_numpy().dtype))
    mg.x[0].fill(0)


def convergence_factor(n: int, periodic: bool, floor: float, max_cycles: int = 12) -> dict:
    """Geometric-mean residual reduction per V-cycle on an n³ grid."""
    mg = _multigrid(n, periodic)
    _random_rhs(mg)
    res = [mg.residual_norm()]
    while len(res) <= max_cycles and res[-1] > floor * res[0]:
        mg.vcycle(0)
        res.append(mg.residual_norm())
    cycles = len(res) - 1
    return {"factor": (res[-1] / res[0]) ** (1.0 / cycles), "cycles": cycles,
            "history": [r / res[0] for r in res]}


def cycle_time(n: int, repeats: int) -> float:
    """Median wall time (s) of one V-cycle on the n³ closed box, after two warm-up cycles."""
    import taichi as ti

    mg = _multigrid(n, False)
    _random_rhs(mg)
    times = []
    for i in range(repeats + 2):
        ti.sync()
        t = time.perf_counter()
        mg.vcycle(0)
        ti.sync()
        if i >= 2:
            times.append(time.perf_counter() - t)
    return float(np.median(times))


def run(preset: str = "quick") -> dict:
    """Validation case `poisson` (docs/interfaces.md contract)."""
    import tifish
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"poisson: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        tifish.init()
    cfg = PRESETS[preset]
    floor = 1e-5 if runtime.current()["precision"] == "f32" else 1e-9
    closed = convergence_factor(cfg["factor_n"], False, floor)
    periodic = convergence_factor(cfg["factor_n"], True, floor)
    small, large = cfg["sizes"]
    t_small = cycle_time(small, cfg["repeats"]) / small ** 3
    t_large = cycle_time(large, cfg["repeats"]) / large ** 3
    metrics = {
        "mg_factor": max(closed["factor"], periodic["factor"]),
        "mg_factor_neumann": closed["factor"],
        "mg_factor_periodic": periodic["factor"],
        "cost_scaling": t_large / t_small,
        "ns_per_cell_vcycle": {str(small): t_small * 1e9, str(large): t_large * 1e9},
        "factor_grid": cfg["factor_n"],
        "cost_sizes": [small, large],
        "precision": runtime.current()["precision"],
    }
    reference = {"mg_factor_max": 0.15, "cost_scaling_max": 1.5}
    passed = metrics["mg_factor"] <= 0.15 and metrics["cost_scaling"] <= 1.5
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
