"""Validation `moving-sphere`: Galilean invariance of the immersed boundary.

The sphere of `sphere-re20` / `sphere-re100` towed at constant speed U through fluid at rest in
a closed box (free-slip walls), against the fixed sphere in a uniform stream, at the same
resolution, box cross-section and Reynolds number, both started impulsively at t = 0
(`tifish.validate._sphere`). In the sphere's frame the two problems are the same (free-slip
side walls exert no shear whether they slide or not); the towed points cross grid cells, the
fixed ones do not. ``cd_towed`` and ``cd_fixed`` are the drag coefficients averaged over the
same window [t_end - average, t_end] after the start-up transient; the force of the towed body
includes the internal-fluid term (zero at constant speed, the start-up impulse is outside the
window). Must show: |cd_towed / cd_fixed - 1| ≤ 2 %.
"""
from __future__ import annotations

import numpy as np

from tifish.validate import _sphere

PRESETS = {
    # The sphere ends 6 D from the wall it moves towards, the fixed one has its inflow 6 D
    # upstream: with 3 D (the first version) the two boundaries differ enough to part the drags
    # by -1.5 % (Re 20, D/h 12), with 6 D by -0.15 %.
    "quick": {"re": 20.0, "d_over_h": 12, "ahead": 6.0, "behind": 7.0, "lateral": 6.0,
              "t_end": 5.0, "average": 2.0},
    "full": {"re": 100.0, "d_over_h": 12, "ahead": 6.0, "behind": 7.0, "lateral": 8.0,
             "t_end": 8.0, "average": 3.0},
}
TOLERANCE = 0.02


def run(preset: str = "quick") -> dict:
    """Validation case `moving-sphere` (docs/interfaces.md contract)."""
    if preset not in PRESETS:
        raise ValueError(f"moving-sphere: preset must be one of {sorted(PRESETS)}")
    c = PRESETS[preset]
    fixed = _sphere.fixed_sphere(c["re"], c["d_over_h"], c["ahead"], c["behind"], c["lateral"],
                                 c["t_end"], c["average"])
    towed = _sphere.towed_sphere(c["re"], c["d_over_h"], c["ahead"], c["behind"], c["lateral"],
                                 c["t_end"], c["average"])
    cd_f, cd_t = fixed["cd"], towed["cd"]
    # Oscillation of the towed drag as points cross cells: std over the window, relative.
    t, hist = towed["time"], towed["cd_history"]
    m = t > c["t_end"] - c["average"]
    metrics = {"cd_towed": cd_t, "cd_fixed": cd_f, "relative_difference": cd_t / cd_f - 1.0,
               "towed_fluctuation": float(np.std(hist[m]) / abs(cd_t)),
               "d_over_h": float(c["d_over_h"]), "re": c["re"],
               "blockage": fixed["setup"]["blockage"],
               "max_div_towed": towed["setup"]["max_div"],
               "run_s": fixed["setup"]["wall_s"] + towed["setup"]["wall_s"]}
    reference = {"tolerance": TOLERANCE, "window": [c["t_end"] - c["average"], c["t_end"]],
                 "box_fixed_over_d": fixed["setup"]["box_over_d"],
                 "box_towed_over_d": towed["setup"]["box_over_d"]}
    return {"metrics": metrics, "reference": reference,
            "passed": bool(abs(cd_t / cd_f - 1.0) <= TOLERANCE)}
