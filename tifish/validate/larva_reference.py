"""`tifish validate larva-reference`: the paper's reference case, 3 dpf larva, 50 Hz wave from rest.

Runs `simulate` on `synth steady` (3.8 mm, 50 Hz, travelling curvature wave from rest) at three
grid resolutions and measures, over the last full tail beat of the finest run:

- `peak_M_s_over_L`: where along the body |M| peaks (the paper: about 0.4);
- `M_wave_speed_over_curvature_wave_speed`: the speed of the bending-moment wave over that of
  the curvature wave, both from the slope of the phase of the first Fourier harmonic (tail-beat
  frequency) along 0.2-0.8 ℓ (paper: 7.1 / 3.3 ℓ per beat = 2.15);
- `fluid_power_peak_s_over_L`: where the beat-averaged fluid power per length peaks (paper:
  near the tail tip);
- `residual_rms`: mean normalised residual of the beam fit;
- `convergence_ratio`: max |M_fine - M_mid| over max |M_mid - M_coarse| on the common output
  times and stations (< 1 when the solution converges with the grid).

quick: ℓ/12, ℓ/16, ℓ/22 cells, 2 beats (minutes on 2 cores); full: ℓ/20, ℓ/28, ℓ/40, 3 beats.

The kinematics are those of a free swimmer (`reference_swimmer`: the steady wave swum freely
from rest, as `make demo`'s sequence and the paper's reference case, SI §5–6), so the loads
the fluid gives balance the body's own momentum change; before, the centre of mass followed a
prescribed straight path at 8 ℓ/s, and the beam had to absorb the difference.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

PRESETS = {
    "quick": {"cells": (12.0, 16.0, 22.0), "cycles": 2.0, "margin": 0.4},
    "full": {"cells": (20.0, 28.0, 40.0), "cycles": 3.0, "margin": 0.6},
}
FREQUENCY = 50.0


def harmonic_phase(signal: np.ndarray, time: np.ndarray, frequency: float) -> np.ndarray:
    """Phase (rad) of the first harmonic of ``signal`` (T,S) at ``frequency`` along S."""
    w = 2 * np.pi * frequency
    c = np.trapezoid(signal * np.cos(w * time)[:, None], time, axis=0)
    s = np.trapezoid(signal * np.sin(w * time)[:, None], time, axis=0)
    return np.unwrap(np.arctan2(s, c))


def wave_speed(signal: np.ndarray, time: np.ndarray, s_norm: np.ndarray, frequency: float,
               band: tuple[float, float] = (0.2, 0.8)) -> float:
    """Speed of a travelling wave in body lengths per cycle, from the phase slope over ``band``.

    A wave A(s) cos(ω t - k s) has phase k s; its speed is ω / k, in ℓ per cycle 2π / (k ℓ).
    """
    phase = harmonic_phase(signal, time, frequency)
    sel = (s_norm >= band[0]) & (s_norm <= band[1])
    slope = np.polyfit(s_norm[sel], phase[sel], 1)[0]          # rad per body length
    return float(2 * np.pi / abs(slope)) if slope != 0 else float("inf")


def beam_under(kin, res, force: np.ndarray) -> dict:
    """The results datasets of the beam of ``kin`` under another head-frame load ``force``
    (T,S,2) N/m at the results' times (the loads of `tifish.run.loop.FlowRun` side by side:
    ``fluid/force``, the traction alone, ``fluid/ib_force``)."""
    from tifish.beam.dynamics import compute

    data, _ = compute(kin, res["time"], force, np.zeros(force.shape[:2]))
    return data


def reference_metrics(res, frequency: float = FREQUENCY) -> dict:
    """Metrics of one results file over its last full tail beat."""
    time = res["time"]
    s_norm = res["s"] / res["s"][-1]
    last = time >= time[-1] - 1.0 / frequency - 1e-12
    t = time[last]
    M = res["beam/M"][last]
    kappa = res["kinematics/curvature"][last]
    power = res["power/fluid"][last]
    peak_M = float(s_norm[np.argmax(np.max(np.abs(M), axis=0))])
    ratio = wave_speed(M, t, s_norm, frequency) / wave_speed(kappa, t, s_norm, frequency)
    p_mean = np.trapezoid(power, t, axis=0) / (t[-1] - t[0])
    return {"peak_M_s_over_L": peak_M, "M_wave_speed_over_curvature_wave_speed": float(ratio),
            "fluid_power_peak_s_over_L": float(s_norm[np.argmax(p_mean)]),
            "residual_rms": float(np.sqrt(np.mean(res["beam/residual"][last] ** 2))),
            "M_peak": float(np.max(np.abs(M)))}


def reference_swimmer(cycles: float):
    """The reference case's kinematics: the 3 dpf steady wave at `FREQUENCY` for ``cycles``
    beats swum freely from rest (`tifish.synth.free_steady.free_steady_swimmer`, the `ci`
    preset, as `make demo`'s sequence: the motion is an input here, fixed for every grid the
    case then runs it on), as a Sequence."""
    from tifish.synth.free_steady import free_steady_swimmer

    return free_steady_swimmer(preset="ci", arch="auto", quiet=True, frequency=FREQUENCY,
                               cycles=cycles)


def run(preset: str = "quick") -> dict:
    from tifish.io.results import read_results
    from tifish.io.sequence import write_sequence
    from tifish.run.simulate import simulate

    p = PRESETS[preset]
    with tempfile.TemporaryDirectory() as tmp:
        seq_path = os.path.join(tmp, "steady.h5")
        write_sequence(seq_path, reference_swimmer(p["cycles"]))
        runs = []
        for cells in p["cells"]:
            out = os.path.join(tmp, f"r{cells:g}.h5")
            simulate(seq_path, out, preset="ci", arch="auto", quiet=True,
                     overrides={"cells_per_length": cells, "margin": p["margin"],
                                "output_interval": 2.5e-4, "checkpoint_every": 1e9,
                                "energy_budget": True})
            runs.append(read_results(out))
    coarse, mid, fine = (r["beam/M"] for r in runs)
    metrics = reference_metrics(runs[-1])
    metrics["convergence_ratio"] = float(np.max(np.abs(fine - mid)) / max(np.max(np.abs(mid - coarse)), 1e-300))
    metrics["cells_per_length"] = list(p["cells"])
    metrics["cells_finest"] = int(runs[-1]["grid/cells"][0].sum())
    metrics["M_peak_per_run"] = [reference_metrics(r)["M_peak"] for r in runs]
    from tifish.flow.energy import balance_metrics

    balance = [balance_metrics(r) for r in runs]
    metrics["power_balance_err_per_run"] = [b.get("power_balance_err") for b in balance]
    metrics["scheme_share_per_run"] = [b.get("scheme_share") for b in balance]
    reference = {"peak_M_s_over_L": [0.3, 0.55], "M_wave_speed_over_curvature_wave_speed": ">= 1.5 (paper 2.15)",
                 "fluid_power_peak_s_over_L": "near 1 (tail tip)", "convergence_ratio": "< 1"}
    passed = (0.3 <= metrics["peak_M_s_over_L"] <= 0.55
              and metrics["M_wave_speed_over_curvature_wave_speed"] >= 1.5
              and metrics["convergence_ratio"] < 1.0)
    return {"metrics": metrics, "reference": reference, "passed": bool(passed)}
