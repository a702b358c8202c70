"""Validation case ``sphere-re100-stress``: drag from the skin stress against the IB drag.

The `sphere-re100` set-up (`tifish.validate._sphere.fixed_sphere`: D = U = ρ = 1, µ = 1/100,
inflow 3 D upstream, convective outflow, free-slip side walls, impulsive start). Over the
last ``average`` D/U the traction on a sphere 1.33 h outside the body is sampled ``samples``
times and compared, at the same resolution, with the immersed-boundary momentum balance over
the same window (`cd_ib`).

``cd_stress`` is the traction alone at the default offset: what the skin pipeline
(`SkinStress`) integrates, as the paper did; the case passes on it. Reported beside it:
``cd_stress_flux``, the traction plus the momentum flux −∮ρu(u·n)dA through the surface (the
control-volume force on what the surface encloses in a steady stream), and ``by_offset``, both
estimates at 2 h and 3 h: the traction alone grows with the offset, the flux-corrected one
should not.
"""
from __future__ import annotations

import numpy as np

RE = 100.0
OFFSET_CELLS = 1.33
#: Further offsets (cells) reported as a diagnostic: with the momentum flux the estimate
#: should not depend on where the surface is; the traction alone should.
DIAGNOSTIC_OFFSETS = (2.0, 3.0)

PRESETS = {
    "quick": {"d_over_h": 8, "upstream": 3.0, "downstream": 7.0, "lateral": 8.0,
              "t_end": 12.0, "average": 2.0, "samples": 8, "tolerance": 0.03},
    "full": {"d_over_h": 20, "upstream": 3.0, "downstream": 8.0, "lateral": 8.0,
             "t_end": 15.0, "average": 3.0, "samples": 12, "tolerance": 0.03},
}


def run(preset: str = "quick") -> dict:
    """Validation case ``sphere-re100-stress`` (docs/interfaces.md contract)."""
    from tifish.forces.offset import sphere_surface
    from tifish.forces.traction import surface_force
    from tifish.validate import _sphere

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, not {preset!r}")
    cfg = PRESETS[preset]
    t_start = cfg["t_end"] - cfg["average"]
    out = _sphere.fixed_sphere(RE, cfg["d_over_h"], cfg["upstream"], cfg["downstream"],
                               cfg["lateral"], t_start, min(cfg["average"], 0.5 * t_start))
    solver, body = out["solver"], out["body"]
    h = solver.grid.h
    surf = sphere_surface(np.zeros(3), 0.5 * _sphere.D + OFFSET_CELLS * h, h)
    extra = [sphere_surface(np.zeros(3), 0.5 * _sphere.D + o * h, h) for o in DIAGNOSTIC_OFFSETS]
    q = 0.5 * _sphere.RHO * _sphere.U ** 2 * _sphere._area()
    traction, flux, pressure = [], [], []
    diag = np.zeros((len(extra), 2))
    for k in range(cfg["samples"]):
        t_k = t_start + (k + 1) * cfg["average"] / cfg["samples"]
        _sphere._run(solver, body, t_k, 0.3, h)
        st = surface_force(solver, surf)
        traction.append(st["force"][0] / q)
        pressure.append(st["pressure_force"][0] / q)
        flux.append(st["flux_force"][0] / q)
        for j, e in enumerate(extra):
            d = surface_force(solver, e)
            diag[j] += np.array([d["force"][0], d["flux_force"][0]]) / q / cfg["samples"]
    cd_ib = _sphere.window_cd(body, t_start, cfg["t_end"])
    cd_stress = float(np.mean(traction))
    cd_flux = float(np.mean(np.add(traction, flux)))
    ratio = cd_stress / cd_ib
    metrics = {"cd_stress": cd_stress, "cd_ib": cd_ib, "stress_over_ib": ratio,
               "cd_stress_flux": cd_flux, "stress_flux_over_ib": cd_flux / cd_ib,
               "pressure_fraction": float(np.mean(pressure)) / cd_stress,
               "cd_stress_spread": float(np.ptp(traction)),
               "d_over_h": float(cfg["d_over_h"]), "offset_over_h": OFFSET_CELLS,
               "faces": surf.n_faces, "steps": int(solver.step_count),
               "by_offset": [{"offset_over_h": o, "cd_stress": float(d[0]),
                              "cd_stress_flux": float(d[0] + d[1])}
                             for o, d in zip(DIAGNOSTIC_OFFSETS, diag)]}
    return {"metrics": metrics,
            "reference": {"cd_ib": cd_ib, "tolerance": cfg["tolerance"],
                          "window": [t_start, cfg["t_end"]]},
            "passed": bool(abs(ratio - 1.0) <= cfg["tolerance"])}
