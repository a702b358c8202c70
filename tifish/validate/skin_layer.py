"""`tifish validate skin-layer`: the load on the body by two methods, and what the offset does.

The steady swimmer's first ``duration`` from rest on a uniform grid (margin 0.5 ℓ, output every
0.25 ms), its loads sampled on one flow at stress-surface offsets of 0.67, 1.33 and 2.66
cells: the traction alone (the paper's load), the body load (traction, momentum flux and the
fluid layer's momentum rate: `tifish.forces.layer`) and the immersed boundary's own load per
station (`tifish.run.loads.IBLoad`), an independent measure of the same force with no
surface at all. Over the second half of the run: the lateral force's RMS ``Fy_rms`` (N) and
the peak |M| (N m) of the beam fitted to each load.

Metrics per grid: those figures per load and offset; ``body_vs_ib_Fy`` and ``body_vs_ib_M``
(relative differences of the body load at 1.33 cells, the simulate default, from the immersed
boundary's); ``traction_vs_ib_Fy`` likewise. quick: ℓ/60, 6 ms; full: ℓ/40, ℓ/60 and ℓ/80, 6 ms.
Passes when the body load agrees with the immersed boundary's within 5 % (F_y RMS and peak
M) on the finest grid, and is closer to it than the traction alone.
"""
from __future__ import annotations

import numpy as np

PRESETS = {"quick": {"cells": (60.0,), "duration": 6e-3},
           "full": {"cells": (40.0, 60.0, 80.0), "duration": 6e-3}}
OFFSETS = (0.67, 1.33, 2.66)     # finest cells; 1.33 is `Preset.skin_offset`
TOLERANCE = 0.05


def one_grid(cells: float, duration: float) -> dict:
    """The figures (module docstring) on one uniform grid of ℓ/cells."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.forces.traction import SkinStress
    from tifish.run.config import load_preset
    from tifish.run.loads import body_loads, ib_loads
    from tifish.run.simulate import build_run
    from tifish.synth.steady import steady_swimmer
    from tifish.validate.larva_reference import FREQUENCY, beam_under

    kin = BodyKinematics(steady_swimmer(frequency=FREQUENCY, cycles=1.0))
    cfg = load_preset("ci", cells_per_length=cells, margin=0.5, duration=duration,
                      output_interval=2.5e-4, checkpoint_every=1e9)
    run = build_run(kin, cfg)
    h = run.domain.h
    stresses = {f"{k:g}": SkinStress(run._stress_source(), run.stress_kinematics(),
                                     offset=k * h, momentum_flux=True, density=cfg.density,
                                     layer=True) for k in OFFSETS}
    frames = {k: {"force": [], "layer_momentum": [], "traction": []} for k in stresses}
    while not run.finished:
        run.advance_to_next_output()
        for k, stress in stresses.items():
            sample = stress.sample(run.time)
            frames[k]["force"].append(sample["force"])
            frames[k]["layer_momentum"].append(sample["layer_momentum"])
            frames[k]["traction"].append(sample["pressure_force"] + sample["viscous_force"])
    time = run.output_times[:len(run.frames["force"])]
    rotation = kin.head_frame(time).rotation
    late = time >= time[-1] - 0.5 * duration
    res = {"time": time}

    def figures(force: np.ndarray) -> tuple[float, float]:
        lateral = np.trapezoid(force[late, :, 1], kin.s, axis=1)
        M = beam_under(kin, res, force)["beam/M"][late]
        return float(np.sqrt(np.mean(lateral ** 2))), float(np.max(np.abs(M)))

    out: dict = {"cells_per_length": cells, "h": h, "steps": run.steps}
    for k, fr in frames.items():
        fr = {key: np.asarray(v) for key, v in fr.items()}
        for name, force in (("traction", fr["traction"]),
                            ("body", body_loads(fr, time, rotation, True))):
            out[f"{name}_{k}_Fy_rms"], out[f"{name}_{k}_peak_M"] = figures(force)
    out["ib_Fy_rms"], out["ib_peak_M"] = figures(
        ib_loads(np.asarray(run.frames["ib_load"]), time, rotation))
    ref = f"{OFFSETS[1]:g}"
    for name in ("body", "traction"):
        out[f"{name}_vs_ib_Fy"] = out[f"{name}_{ref}_Fy_rms"] / out["ib_Fy_rms"] - 1.0
        out[f"{name}_vs_ib_M"] = out[f"{name}_{ref}_peak_M"] / out["ib_peak_M"] - 1.0
    return out


def run(preset: str = "quick") -> dict:
    from tifish.run import runtime

    if preset not in PRESETS:
        raise ValueError(f"skin-layer: preset must be one of {sorted(PRESETS)}")
    if runtime.current() is None:
        runtime.init(quiet=True)
    p = PRESETS[preset]
    grids = [one_grid(c, p["duration"]) for c in p["cells"]]
    fine = grids[-1]
    passed = (abs(fine["body_vs_ib_Fy"]) <= TOLERANCE and abs(fine["body_vs_ib_M"]) <= TOLERANCE
              and abs(fine["body_vs_ib_Fy"]) < abs(fine["traction_vs_ib_Fy"])
              and abs(fine["body_vs_ib_M"]) < abs(fine["traction_vs_ib_M"]))
    return {"metrics": {"grids": grids, "body_vs_ib_Fy": fine["body_vs_ib_Fy"],
                        "body_vs_ib_M": fine["body_vs_ib_M"],
                        "traction_vs_ib_Fy": fine["traction_vs_ib_Fy"],
                        "traction_vs_ib_M": fine["traction_vs_ib_M"]},
            "reference": {"body_vs_ib_max": TOLERANCE,
                          "source": "the immersed boundary's own momentum balance "
                                    "(Uhlmann 2005), a second method on the same flow"},
            "passed": bool(passed)}
