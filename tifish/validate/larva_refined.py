"""`tifish validate larva-refined`: the demo's steady swimmer (the kinematics of
`larva-reference`: swum freely from rest, `reference_swimmer`) on the adaptive hierarchy at three finest cells, for grid convergence of
the bending moments.

Each run is `simulate --preset refined` (adaptive: the finest level follows the body, the
coarser ones its vorticity; margin 2 ℓ) with the finest cell set: ``quick`` ℓ/32, ℓ/64 and
ℓ/128 over one tail beat, ``full`` ℓ/64, ℓ/128 and ℓ/256 over two. Levels refine by 4 from a
level 0 of ℓ/8 or ℓ/16 (ℓ/32 and ℓ/64: two levels, threshold 25 1/s; ℓ/128: three, 25 and
250 1/s; ℓ/256: three from ℓ/16).

Metrics per run (over its last tail beat, as `larva-reference`): ``peak_M``,
``peak_M_s_over_L``, ``wave_speed_ratio`` (M over κ), ``fluid_power_mean`` (beat mean of
∫ P_fluid ds, W), ``kinetic_power_rms``, ``beam_residual_rms``, ``tail_power_share`` (share
of the beat-mean fluid power from the last 5 % of the body), active cells per level, wall
time, regrids and ``regrid_share`` (tagging, planning and rebuilding over the run's wall
time); across runs ``convergence_ratio`` = |M₂ − M₃| / |M₁ − M₂| on peak |M| (first
order gives 0.5, second 0.25), ``finest_rel_diff`` = |M₂ − M₃| / M₃ and ``field_rel_diff``
(the L2 difference of M(s, t) between the two finest runs over the last beat, relative to
the finest's norm). The loads are the force on the body (`Preset.layer_correction`: the
skin traction less the momentum flux and the fluid layer's momentum rate,
`tifish.forces.layer`); beside them each run reports ``peak_M_traction`` (the traction alone,
as the paper) and ``peak_M_ib`` (the immersed boundary's own load per station,
``fluid/ib_force``), and the convergence figures of both (``traction``, ``ib``), so the
offset's share of the refinement trend is measured.

Measured (quick, 2676 s here): body load 1.141e-8 / 8.05e-9 / 6.88e-9 N m, convergence_ratio
0.35, finest_rel_diff 0.170, field_rel_diff 0.210; traction alone 8.44 / 7.29 / 6.38e-9
(0.79, 0.142); immersed boundary 10.31 / 8.13 / 6.61e-9 (0.69, 0.229). The two measures of
the force on the body agree to 11 / 1 / 4 %, and both fall by 20–30 % per halving of the
cell: the flow's force itself is not yet converged at ℓ/128 (about order 0.5 here). ``TIFISH_KEEP_RESULTS`` = a folder keeps
each run's results.h5 there.
Again on b7138d8 (the free steady swimmer, mirrored end caps, mean-consistent velocity
ghosts; quick, 691 s): body load 14.55 / 10.52 / 9.18 nN m (0.33, 0.146, field 0.162);
traction alone 9.18 / 8.32 / 8.19 (0.15, 0.016); immersed boundary 13.48 / 10.76 / 9.12
(0.60, 0.180); power_balance_err 0.39 / 0.27 / 0.164. The traction alone is converged to
2 % at ℓ/64 → ℓ/128; the body load and the boundary's own load agree at ℓ/128 (0.6 %) and
still fall toward it. ℓ/256 over the same single beat (3140fc0, 2860 s, 2.30M active
cells): body load 8.83 nN m, so ℓ/64 / ℓ/128 / ℓ/256 give convergence_ratio 0.26,
finest_rel_diff 0.039 and an M-field difference of 0.040 (the full preset's cells; it asks
two beats); traction alone 8.33 (within 1.7 % of ℓ/64's and ℓ/128's); immersed boundary
8.80; power_balance_err 0.096.

``power_balance_err`` per run (`tifish.flow.energy.balance_metrics`: the body's work against
the fluid's kinetic energy change and dissipation outside the body; the pass needs ≤ 0.05 at
the finest) with the runs' energy split (``forcing_work``, ``scheme_dissipated``,
``scheme_share``: `Preset.energy_budget` is on). Measured (quick, 2800 s): 0.49 / 0.30 / 0.18;
the fluid's budget 19.6 / 19.5 / 19.5 nJ while the body's work falls to it at first order
(38.5 / 28.0 / 23.8 nJ).
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time

import numpy as np

from tifish.flow.energy import balance_metrics
from tifish.validate.larva_reference import FREQUENCY, beam_under, reference_metrics

PRESETS = {
    "quick": {"cells": (32.0, 64.0, 128.0), "cycles": 1.0},
    "full": {"cells": (64.0, 128.0, 256.0), "cycles": 2.0},
}
#: (levels, vorticity thresholds 1/s) per finest cells per body length
LEVELS = {32.0: (2, (25.0,)), 64.0: (2, (25.0,)), 128.0: (3, (25.0, 250.0)),
          256.0: (3, (25.0, 250.0))}


def peak_moment(kin, res, force: np.ndarray) -> float:
    """Peak |M| over the last beat of the beam under the head-frame load ``force`` (T,S,2)."""
    time = res["time"]
    last = time >= time[-1] - 1.0 / FREQUENCY - 1e-12
    return float(np.max(np.abs(beam_under(kin, res, force)["beam/M"][last])))


def convergence(M1: float, M2: float, M3: float) -> dict:
    """convergence_ratio and finest_rel_diff of three peak moments, coarse to fine."""
    return {"convergence_ratio": abs(M2 - M3) / max(abs(M1 - M2), 1e-300),
            "finest_rel_diff": abs(M2 - M3) / abs(M3)}


def beat_metrics(res, kin=None) -> dict:
    """Per-run metrics over the last tail beat (module docstring); with the kinematics
    ``kin`` also the peak moments of the traction alone and of the immersed boundary's load."""
    time_ = res["time"]
    s = res["s"]
    last = time_ >= time_[-1] - 1.0 / FREQUENCY - 1e-12
    t = time_[last]
    span = t[-1] - t[0]
    fluid = np.trapezoid(res["power/fluid"][last], s, axis=1)       # W, per frame
    kinetic = np.trapezoid(res["power/kinetic"][last], s, axis=1)
    per_length = np.trapezoid(res["power/fluid"][last], t, axis=0) / span
    tail = s >= 0.95 * s[-1]
    total = np.trapezoid(per_length, s)
    base = reference_metrics(res)
    return {"peak_M": base["M_peak"], "peak_M_s_over_L": base["peak_M_s_over_L"],
            "wave_speed_ratio": base["M_wave_speed_over_curvature_wave_speed"],
            "fluid_power_mean": float(np.trapezoid(fluid, t) / span),
            "kinetic_power_rms": float(np.sqrt(np.trapezoid(kinetic ** 2, t) / span)),
            "beam_residual_rms": base["residual_rms"],
            "tail_power_share": float(np.trapezoid(per_length[tail], s[tail]) / total)
            if total != 0 else float("nan"),
            "cells_per_level": [int(c) for c in res["grid/cells"][-1]],
            **balance_metrics(res)} | (
        {} if kin is None else {
            "peak_M_traction": peak_moment(
                kin, res, res["fluid/pressure_force"] + res["fluid/viscous_force"]),
            "peak_M_ib": peak_moment(kin, res, res["fluid/ib_force"])})


def run(preset: str = "quick") -> dict:
    from tifish.body.kinematics import BodyKinematics
    from tifish.io.results import read_results
    from tifish.io.sequence import write_sequence
    from tifish.run.simulate import simulate
    from tifish.validate.larva_reference import reference_swimmer

    if preset not in PRESETS:
        raise ValueError(f"larva-refined: preset must be one of {sorted(PRESETS)}")
    p = PRESETS[preset]
    runs, per_run = [], []
    with tempfile.TemporaryDirectory() as tmp:
        seq_path = os.path.join(tmp, "steady.h5")
        seq = reference_swimmer(p["cycles"])
        write_sequence(seq_path, seq)
        kin = BodyKinematics(seq)
        keep = os.environ.get("TIFISH_KEEP_RESULTS", "").strip()
        for cells in p["cells"]:
            levels, thresholds = LEVELS[cells]
            out = os.path.join(tmp, f"r{cells:g}.h5")
            t0 = time.perf_counter()
            done = simulate(seq_path, out, preset="refined", arch="auto", quiet=True,
                            overrides={"cells_per_length": cells, "levels": levels,
                                       "vorticity_thresholds": list(thresholds),
                                       "checkpoint_every": 1e9, "energy_budget": True})
            res = read_results(out)
            if keep:
                os.makedirs(keep, exist_ok=True)
                shutil.copyfile(out, os.path.join(keep, f"larva_refined_{cells:g}.h5"))
            m = beat_metrics(res, kin)
            m.update({"cells_per_length": cells, "levels": levels,
                      "wall_s": time.perf_counter() - t0, "regrids": done.get("regrids"),
                      "regrid_share": done.get("regrid_s", 0.0) / max(done["wall_s"], 1e-9)})
            runs.append(res)
            per_run.append(m)
    M1, M2, M3 = (m["peak_M"] for m in per_run)
    last = runs[-1]["time"] >= runs[-1]["time"][-1] - 1.0 / FREQUENCY - 1e-12
    fine, mid = runs[-1]["beam/M"][last], runs[-2]["beam/M"][last]
    metrics = {"runs": per_run, **convergence(M1, M2, M3),
               "field_rel_diff": float(np.linalg.norm(fine - mid) / np.linalg.norm(fine)),
               "wave_speed_ratio": per_run[-1]["wave_speed_ratio"],
               "power_balance_err": per_run[-1].get("power_balance_err", float("nan")),
               "traction": convergence(*(m["peak_M_traction"] for m in per_run)),
               "ib": convergence(*(m["peak_M_ib"] for m in per_run))}
    reference = {"convergence_ratio_max": 0.5, "finest_rel_diff_max": 0.05,
                 "field_rel_diff_max": 0.05, "power_balance_err_max": 0.05, "wave_speed_ratio_paper": 2.15,
                 "source": "Voesenek et al. 2020 (fluid power dominates the resultant)"}
    passed = (metrics["convergence_ratio"] <= 0.5 and metrics["finest_rel_diff"] <= 0.05
              and metrics["field_rel_diff"] <= 0.05
              and abs(metrics["power_balance_err"]) <= 0.05)
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
