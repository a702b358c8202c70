"""Validation `free-forecast`: how far the free body's forecast, which a refined free run tags
the finest level around until its next regrid (`tifish.body.free.FreeBody.forecast`), misses
where the body then is.

The steady swimmer swims freely from rest on one grid (ci preset, 20 cells/ℓ; ``quick`` 2
beats, ``full`` 3). From the trajectory up to each of many steps in the last beat the forecast
is made ``ahead`` seconds on and compared with the points' positions there (the deformation
at that time placed by the trajectory's own pose). Metrics: ``error_<ms>ms`` (the largest
point error, m, over the starting steps) for 0.5, 1.0, 1.25 and 2.5 ms ahead, the same
without accelerations (``linear_error_<ms>ms``, what a constant-velocity forecast would give),
and ``interval_l64`` / ``interval_l128``: the cadence rule's regrid interval (s) at ℓ/64 and
ℓ/128 for the body's fastest point (`tifish.amr.adapt.regrid_interval` at the CFL step), with
the forecast error over it in finest cells (``error_cells_l64``, ``error_cells_l128``).

Pass: the error over one interval is under half a finest cell at both: the tagging pad
(`tifish.run.refined_loop.FINEST_PAD`) keeps one cell of slack beyond the support, the skin
offset and the stress stencil, and the body's box is re-placed at every regrid.

Measured (quick, 33 s): 1.8 / 13 / 23 / 148 µm at 0.5 / 1 / 1.25 / 2.5 ms (linear: 11 / 45 /
71 / 292 µm); intervals 0.42 and 0.21 ms, 0.025 finest cells at both.
"""
from __future__ import annotations

import numpy as np

PRESETS = {"quick": {"cycles": 2.0}, "full": {"cycles": 3.0}}
AHEAD = (5e-4, 1e-3, 1.25e-3, 2.5e-3)


def forecast_errors(body, ahead, starts) -> tuple[np.ndarray, np.ndarray]:
    """(largest point error of the forecast, the same without accelerations) (len(ahead),)
    m, over the trajectory indices ``starts`` of a finished `FreeBody` run."""
    traj = list(body.trajectory)
    t = np.array([row[0] for row in traj])
    err = np.zeros((2, len(ahead)))
    try:
        for n in starts:
            for k, tau in enumerate(ahead):
                j = int(np.searchsorted(t, t[n] + tau - 1e-12))
                if j >= len(traj):
                    continue
                _, c, q, _, _ = traj[j]
                r, _ = body.cloud(t[j], q)
                there = c + r
                for m, past in enumerate((traj[:n + 1], traj[n:n + 1])):
                    body.trajectory = past
                    miss = np.linalg.norm(body.forecast(t[j]) - there, axis=1).max()
                    err[m, k] = max(err[m, k], miss)
    finally:
        body.trajectory = traj
    return err[0], err[1]


def run(preset: str = "quick") -> dict:
    from tifish.amr.adapt import regrid_interval
    from tifish.body.kinematics import BodyKinematics
    from tifish.run import runtime
    from tifish.run.adaptive_loop import BUFFER, MAX_INTERVAL
    from tifish.run.config import load_preset
    from tifish.run.free_loop import FreeFlowRun
    from tifish.synth.steady import steady_swimmer
    from tifish.validate.free_larva import FREQUENCY

    if preset not in PRESETS:
        raise ValueError(f"free-forecast: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        runtime.init(quiet=True)
    kin = BodyKinematics(steady_swimmer(frequency=FREQUENCY, cycles=PRESETS[preset]["cycles"]))
    run = FreeFlowRun(kin, load_preset("ci", checkpoint_every=1e9))
    while not run.finished:
        run.advance_to_next_output()
    t = np.array([row[0] for row in run.body.trajectory])
    last = np.nonzero(t >= t[-1] - 1.0 / FREQUENCY - max(AHEAD))[0]
    starts = last[(last < len(t) - 1)][::5]
    err, linear = forecast_errors(run.body, AHEAD, starts)
    metrics = {}
    for tau, e, lin in zip(AHEAD, err, linear):
        metrics[f"error_{tau * 1e3:g}ms"] = float(e)
        metrics[f"linear_error_{tau * 1e3:g}ms"] = float(lin)
    speed = run.body_speed
    passed = True
    for cells in (64, 128):
        h = kin.length / cells
        dt = min(load_preset("refined").cfl * h / speed, load_preset("refined").max_dt)
        interval = regrid_interval(speed, dt, h, BUFFER, MAX_INTERVAL) * dt
        e = float(np.interp(interval, (0.0,) + AHEAD, (0.0,) + tuple(err)))
        metrics[f"interval_l{cells}"] = float(interval)
        metrics[f"error_cells_l{cells}"] = e / h
        passed &= e < 0.5 * h
    metrics["steps"] = int(run.steps)
    return {"metrics": metrics, "reference": {"error_cells_max": 0.5}, "passed": bool(passed)}
