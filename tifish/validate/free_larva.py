"""Validation `free-larva`: the 3 dpf steady wave swimming freely from rest, then the swum motion
prescribed.

1. A free run (`tifish.run.free_loop.FreeFlowRun`, what `simulate --free` runs; planar, density
   ratio 1) of the steady swimmer's curvature wave
   (`tifish.synth.steady`, 50 Hz, ramped over the first beat) for ``cycles`` beats, from rest in
   water at rest. Over the last beat: ``speed`` (centre-of-mass displacement / beat time, ℓ/s),
   ``yaw_amplitude`` (half the peak-to-peak head yaw, rad), ``lateral_recoil`` (half the
   peak-to-peak centre-of-mass excursion across the mean path, ℓ), ``momentum_error``
   (max |∫ f ds − m dV_c/dt| / max |m dV_c/dt|, world x-y, the skin-stress force against the
   swum centre-of-mass acceleration) and ``torque_error`` (the torque about the centre of mass
   against dL/dt, same normalisation).
2. The swum seq.h5 through the prescribed `simulate` on the same grid: ``m_rel_diff`` (peak |M|
   prescribed vs free, relative to free), ``beam_residual_rms`` of that run, the M/κ wave-speed
   ratio, the beat-mean fluid and kinetic powers (``fluid_power``, ``kinetic_power``, W); the
   residual, peak M and balance errors of the traction alone (``*_traction``) and of the
   immersed boundary's load per station (``*_ib``) on the same run.

Presets: ``quick`` (16 cells/ℓ, 3 beats) and ``full`` (28, 6 beats) on one uniform grid;
``fine`` (ℓ/64, 6 beats) and, from Python only, ``fine-32``, ``fine-48``, ``fine-64`` and
``fine-80`` (3 beats) on the adaptive hierarchy (`tifish.run.free_adaptive`: two levels
refined by 4, the finest around the forecast body and where |ω| > 25 1/s; margin 1 ℓ), the
prescribed rerun on the same level 0 with its finer levels adapting to the prescribed body.

Measured on the adaptive hierarchy (3 beats, stress surface caps mirrored, this 2-core CPU):
beam_residual_rms 0.076 / 0.061 / 0.0501 / 0.0493 at ℓ/32 / 48 / 64 / 80 (the free run's own
0.053 / 0.052 / 0.046 / 0.048), m_rel_diff 0.0043 / 0.0140 / 0.0139 / 0.0147, speed 5.9 / 7.1
/ 7.7 / 8.3 ℓ/s, momentum_error 0.49 / 0.28 / 0.18 / 0.13 (342 / 665 / 1151 / 3053 s);
``fine`` (ℓ/64, 6 beats, 4221 s beside other runs): beam_residual_rms 0.0497 (the free run's
0.0455), m_rel_diff 0.0095, speed 8.54 ℓ/s, momentum_error 0.18: passes. The
residual's excess over the free run's own is the rerun's net surge force (README, "Free
swimming").

Published speeds to compare with: about 8 ℓ/s for a 3 dpf cyclic swimmer (Müller & van Leeuwen
2004, J Exp Biol 207), 7–21 ℓ/s in self-propelled CFD of 3 and 5 dpf larvae (Li et al. 2012,
J Exp Biol 215). Must show: the free run stays finite to the end, m_rel_diff ≤ 0.02,
beam_residual_rms ≤ 0.05.

Measured (passes that hold the sampled momentum, `tifish.body.free`), before the load on the
body lost the stress layer's inertia: quick speed 4.37 ℓ/s, m_rel_diff 0.017,
beam_residual_rms 0.143, momentum_error 1.98, torque_error 5.6 (117 s); full (28 cells/ℓ, 6
beats, 903 s) speed 7.1 ℓ/s, yaw_amplitude 0.53 rad, lateral_recoil 0.010 ℓ, m_rel_diff
0.0033, beam_residual_rms 0.134, momentum_error 1.50, torque_error 1.34. With the body load
(`tifish.forces.layer`, quick): m_rel_diff 0.012, beam_residual_rms 0.122 (the traction alone
0.143, the immersed boundary's load per station 0.45), momentum_error 1.78 (traction 2.23, IB
2.18), torque_error 13.2 (traction 5.5, IB 10.9). At 16 cells per length the stress surface
lies 1.33 h = 0.32 mm out, thicker than the body; and since even the immersed boundary's own
load, the force that moves the free body's fluid, misses m dV_c/dt by as much, the free
coupling (which sets the body's velocity from the fluid it holds, not from that force) is
the next suspect for the residual, not the stress sampling alone.
"""
from __future__ import annotations

import numpy as np

from tifish.validate.larva_reference import FREQUENCY, beam_under, reference_metrics

PRESETS = {
    "quick": {"cycles": 3.0, "cells_per_length": 16.0, "margin": 0.4},
    "full": {"cycles": 6.0, "cells_per_length": 28.0, "margin": 0.6},
    # on the adaptive hierarchy (`simulate --free --preset refined`'s loop): two levels
    # refined by 4, the finest around the forecast body and where |ω| > 25 1/s
    "fine": {"cycles": 6.0, "cells_per_length": 64.0, "margin": 1.0, "levels": 2},
    "fine-32": {"cycles": 3.0, "cells_per_length": 32.0, "margin": 1.0, "levels": 2},
    "fine-64": {"cycles": 3.0, "cells_per_length": 64.0, "margin": 1.0, "levels": 2},
    "fine-48": {"cycles": 3.0, "cells_per_length": 48.0, "margin": 1.0, "levels": 2},
    "fine-80": {"cycles": 3.0, "cells_per_length": 80.0, "margin": 1.0, "levels": 2},
}
#: Vorticity thresholds (1/s) of the refined presets' levels (those of `larva-refined`).
THRESHOLDS = (25.0, 250.0)


def last_beat(time: np.ndarray, frequency: float = FREQUENCY) -> np.ndarray:
    return time >= time[-1] - 1.0 / frequency - 1e-12


def swim_metrics(kin, frequency: float = FREQUENCY) -> dict:
    """Speed, yaw amplitude and lateral recoil over the last beat of the swum kinematics."""
    t = np.linspace(kin.t_end - 1.0 / frequency, kin.t_end, 201)
    com = kin.com_position(t)[:, :2]
    travel = com[-1] - com[0]
    along = travel / max(np.linalg.norm(travel), 1e-300)
    across = np.array([-along[1], along[0]])
    yaw = np.unwrap(np.arctan2(*kin.head_frame(t).rotation[:, 1::-1, 0].T))
    lateral = (com - com[0]) @ across
    return {"speed": float(np.linalg.norm(travel) * frequency / kin.length),
            "yaw_amplitude": float(0.5 * np.ptp(yaw)),
            "lateral_recoil": float(0.5 * np.ptp(lateral) / kin.length)}


def balance_errors(res, kin, frequency: float = FREQUENCY) -> dict:
    """Total skin force and torque against the swum body's momentum changes (last beat)."""
    time = res["time"]
    sel = last_beat(time, frequency)
    t = time[sel]
    m_a = kin.mass * kin.com_acceleration(t)[:, :2]
    force = res["fluid/total_force"][sel][:, :2]
    eps = 1e-6 / frequency
    dldt = (kin.angular_momentum(np.clip(t + eps, kin.t_start, kin.t_end))
            - kin.angular_momentum(np.clip(t - eps, kin.t_start, kin.t_end))) / (2 * eps)
    torque = res["fluid/total_torque"][sel][:, 2]
    return {"momentum_error": float(np.max(np.linalg.norm(force - m_a, axis=1))
                                    / np.max(np.linalg.norm(m_a, axis=1))),
            "torque_error": float(np.max(np.abs(torque - dldt[:, 2])) / np.max(np.abs(dldt[:, 2])))}


def residual_by_tenth(kin, res, frequency: float = FREQUENCY) -> list[float]:
    """RMS of the beam fit's normalised residuals (all three equations) over the last beat,
    per tenth of the body from the snout: where the fit misses."""
    from tifish.beam.dynamics import beam_frames
    from tifish.beam.inverse import station_residuals

    sel = last_beat(res["time"], frequency)
    force = res["fluid/force"][sel]
    r = station_residuals(beam_frames(kin, res["time"][sel], force,
                                      np.zeros(force.shape[:2])))
    tenth = np.minimum((10 * kin.s / kin.length).astype(int), 9)
    return [float(np.sqrt(np.mean(r[:, :, tenth == k] ** 2))) for k in range(10)]


def run_to_end(run) -> dict:
    """Step a FlowRun (or FreeFlowRun) through all its output times; its results datasets."""
    while not run.finished:
        run.advance_to_next_output()
    return run.results()


def same_grid(free):
    """The prescribed run's class on the free run's grid ("the same grid"): its box, or on a
    hierarchy its level 0 (the finer levels adapt to the prescribed body as they did to the
    free one)."""
    from tifish.run.adaptive_loop import AdaptiveFlowRun
    from tifish.run.loop import FlowRun

    class SameGrid(FlowRun if free.cfg.levels == 1 else AdaptiveFlowRun):
        def _box(self, kin, h):
            return free.domain

    return SameGrid


def run(preset: str = "quick") -> dict:
    """Validation case `free-larva` (docs/interfaces.md contract)."""
    import time

    from tifish.run import runtime
    from tifish.body.kinematics import BodyKinematics
    from tifish.run.config import load_preset
    from tifish.run.free_loop import FreeFlowRun
    from tifish.synth.steady import steady_swimmer

    if preset not in PRESETS:
        raise ValueError(f"free-larva: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        runtime.init(quiet=True)
    p = PRESETS[preset]
    levels = p.get("levels", 1)
    refined = {} if levels == 1 else {"levels": levels, "refine_ratio": 4,
                                      "vorticity_thresholds": THRESHOLDS[:levels - 1]}
    cfg = load_preset("ci", cells_per_length=p["cells_per_length"], margin=p["margin"],
                      output_interval=2.5e-4, checkpoint_every=1e9, energy_budget=True,
                      **refined)
    start = time.perf_counter()
    swimmer = BodyKinematics(steady_swimmer(frequency=FREQUENCY, cycles=p["cycles"]))
    if levels == 1:
        free = FreeFlowRun(swimmer, cfg)
    else:
        from tifish.run.free_adaptive import FreeAdaptiveFlowRun

        free = FreeAdaptiveFlowRun(swimmer, cfg)
    res_free = run_to_end(free)
    wall_free = time.perf_counter() - start
    kin = BodyKinematics(free.swum_sequence("tifish validate free-larva"))
    again = same_grid(free)(kin, cfg)
    res_again = run_to_end(again)
    metrics = swim_metrics(kin)
    metrics.update(balance_errors(res_free, kin))
    ref_free, ref_again = reference_metrics(res_free), reference_metrics(res_again)
    metrics["m_rel_diff"] = abs(ref_again["M_peak"] / ref_free["M_peak"] - 1.0)
    metrics["M_peak_free"], metrics["M_peak_prescribed"] = ref_free["M_peak"], ref_again["M_peak"]
    metrics["beam_residual_rms"] = ref_again["residual_rms"]
    metrics["beam_residual_by_tenth"] = residual_by_tenth(kin, res_again)
    metrics["beam_residual_rms_free_run"] = ref_free["residual_rms"]
    # the same figures for the traction alone and for the immersed boundary's own load
    for name, force in (("traction", res_again["fluid/pressure_force"]
                         + res_again["fluid/viscous_force"]),
                        ("ib", res_again["fluid/ib_force"])):
        other = dict(res_again) | beam_under(kin, res_again, force)
        metrics[f"beam_residual_rms_{name}"] = reference_metrics(other)["residual_rms"]
        metrics[f"M_peak_{name}"] = reference_metrics(other)["M_peak"]
        for key, value in balance_errors(other, kin).items():
            metrics[f"{key}_{name}"] = value
    from tifish.flow.energy import balance_metrics

    for name, res in (("", res_again), ("_free_run", res_free)):
        b = balance_metrics(res)
        metrics[f"power_balance_err{name}"] = b.get("power_balance_err")
        metrics[f"scheme_share{name}"] = b.get("scheme_share")
    metrics["M_wave_speed_over_curvature_wave_speed"] = \
        ref_again["M_wave_speed_over_curvature_wave_speed"]
    sel = last_beat(res_again["time"])
    t = res_again["time"][sel]
    for name in ("fluid", "kinetic"):
        total = np.trapezoid(res_again[f"power/{name}"][sel], res_again["s"], axis=1)
        metrics[f"{name}_power"] = float(np.trapezoid(total, t) / (t[-1] - t[0]))
    if levels > 1:
        metrics["active_cells_free"] = [int(c) for c in np.max(res_free["grid/cells"], axis=0)]
        metrics["regrids_free"] = free.adapt.regrids
    metrics.update({"steps_free": free.steps, "cells": int(np.prod(free.domain.shape)),
                    "wall_s_free": wall_free, "wall_s_total": time.perf_counter() - start,
                    "cycles": p["cycles"], "cells_per_length": p["cells_per_length"]})
    stable = bool(np.all(np.isfinite(res_free["beam/M"])))
    passed = stable and metrics["m_rel_diff"] <= 0.02 and metrics["beam_residual_rms"] <= 0.05
    reference = {"speed_published": {"Muller_vanLeeuwen_2004": 8.0, "Li_et_al_2012": [7.0, 21.0]},
                 "m_rel_diff_max": 0.02, "beam_residual_rms_max": 0.05,
                 "paper_M_wave_speed_ratio": 2.15}
    return {"metrics": metrics, "reference": reference, "passed": passed}
