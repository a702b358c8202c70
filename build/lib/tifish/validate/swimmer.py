"""Validation case `swimmer`: N, Q, M of a simulated swimmer recovered by the inverse model.

A free Hookean beam with fish-larva proportions (ℓ = 3.8 mm, ρ = 1000 kg/m³, elliptic
sections, a rounded snout widening to 0.40 × 0.55 mm at 0.08 ℓ, tapering to 0.06 × 0.25 mm at
the tail), driven by
a travelling-wave muscle moment M_muscle = M₀ sin(πs/ℓ) sin(2π(f t − s/ℓ)) (f = 50 Hz, one
wavelength per body length, switched on over the first cycle), in a resistive-force fluid load
f = −c_n (v·n) n − c_t (v·t) t. Y = 1 MPa (soft larval tissue) and M₀ = 0.05 µN m give
curvature amplitudes of about 1.2/mm and a tail-beat amplitude of ~6.5 % of ℓ, as in
slowly swimming larvae. c_n, c_t are a linearised drag, c_n = 0.03 N s/m² (fluid loads
comparable to body inertia, as at the larval Reynolds number of a few hundred), c_t = c_n/5.

The forward integrator runs until the motion is periodic (the paper: 11 cycles), then one cycle
is passed through the head-frame description (tifish.beam.reference.head_frames, an exact
transformation from the integrator's world-frame state) to the inverse model, which sees only
motion, mass distribution and fluid load. Metrics: max |error| over the cycle / max |reference|
for M (at the nodes), Q and N (at the segment midpoints, where the integrator holds them).
Also reported, not judged: the same errors when the motion goes through a Sequence and
tifish.body.kinematics.BodyKinematics (``*_via_body_kinematics``); they are dominated by the
backward-Euler time error of the reference (see errors_via_body_kinematics).
"""
from __future__ import annotations

import numpy as np

from tifish.beam.forward import HookeanBeam, integrate
from tifish.beam.inverse import solve
from tifish.beam.loads import ResistiveForce
from tifish.beam.reference import head_frames
from tifish.body.morphology import Morphology

LENGTH = 3.8e-3
DENSITY = 1000.0
YOUNG = 1.0e6
FREQUENCY = 50.0
MUSCLE = 5e-8
C_N = 0.03
C_T = C_N / 5

PRESETS = {
    # cycles integrated, segments, steps per cycle
    "quick": (3, 80, 60),
    "full": (11, 120, 100),
}


def larva_morphology() -> Morphology:
    """Width and height tables (m) of the reference swimmer."""
    sig = np.linspace(0.0, 1.0, 41)
    width = 1e-3 * (0.40 * np.sqrt(np.clip(sig / 0.08, 0, 1)) * (1 - 0.85 * sig**1.2) + 0.0)
    width = np.maximum(width, 0.06e-3)
    height = 1e-3 * (0.55 - 0.30 * sig)
    return Morphology(s=sig * LENGTH, width=width, height=height, density=DENSITY)


def swimmer_beam(n_segments: int, young: float = YOUNG, muscle: float = MUSCLE,
                 frequency: float = FREQUENCY) -> HookeanBeam:
    """The free swimmer as a HookeanBeam."""
    morph = larva_morphology()
    period = 1.0 / frequency

    def m_muscle(s, t):
        on = 0.5 * (1 - np.cos(np.pi * min(t / period, 1.0)))
        return (on * muscle * np.sin(np.pi * s / LENGTH)
                * np.sin(2 * np.pi * (frequency * t - s / LENGTH)))

    return HookeanBeam(length=LENGTH, n_segments=n_segments, mu=morph.mass_per_length,
                       j=morph.rotational_inertia, YA=lambda s: young * morph.area(s),
                       YI=lambda s: young * morph.second_moment(s), muscle=m_muscle,
                       fluid=ResistiveForce(C_N, C_T))


def simulate(preset: str = "quick"):
    """Forward run of the preset; returns (solution of the last two cycles, periodicity, beam).

    periodicity: max |κ(last cycle) − κ(cycle before)| / max |κ| over the segments' curvature.
    """
    cycles, K, per_cycle = PRESETS[preset]
    beam = swimmer_beam(K)
    period = 1.0 / FREQUENCY
    dt = period / per_cycle
    sol = integrate(beam, cycles * period, dt, save_from=(cycles - 2) * period + 0.5 * dt)
    kap = np.diff(sol.theta, axis=1)
    periodicity = float(np.max(np.abs(kap[per_cycle:] - kap[:per_cycle])) / np.max(np.abs(kap)))
    return sol, periodicity, beam


def _last_steps(sol, n):
    from dataclasses import replace
    fields = ("time", "x", "v", "a", "theta", "omega", "alpha", "N", "Q", "M", "fluid",
              "iterations")
    return replace(sol, **{f: getattr(sol, f)[-n:] for f in fields})


def errors(sol) -> dict:
    """Inverse reconstruction errors of a forward solution (normalised max abs errors)."""
    fr, _ = head_frames(sol)
    res = solve(fr)
    N, Q, _ = res.at(sol.s_seg)
    err = lambda est, ref: float(np.max(np.abs(est - ref)) / np.max(np.abs(ref)))
    return {"err_M": err(res.M, sol.M), "err_Q": err(Q, sol.Q), "err_N": err(N, sol.N),
            "residual_median": float(np.median(res.residual)),
            "residual_max": float(np.max(res.residual))}


def errors_via_body_kinematics(sol, per_cycle: int) -> dict:
    """The same reconstruction through the pipeline's own description of the motion: a
    Sequence (snout position, head yaw, curvature at the nodes) interpolated by
    tifish.body.kinematics.BodyKinematics (quintic splines in time), evaluated over the cycle
    centred in the two saved cycles. Its accelerations are those of the continuous motion,
    while the integrator's balances used backward-Euler accelerations (lagging by one step), so
    this measures the integrator's time-discretisation error as much as the inverse model."""
    from tifish.beam.dynamics import beam_frames
    from tifish.beam.forward import node_curvature
    from tifish.body.centreline import quat_from_yaw
    from tifish.body.kinematics import BodyKinematics
    from tifish.io.sequence import Sequence

    fr, extra = head_frames(sol)
    T = sol.time.size
    pos = np.concatenate([extra["x0"], np.zeros((T, 1))], axis=1)
    seq = Sequence(time=sol.time, head_position=pos, head_rotation=quat_from_yaw(extra["phi"]),
                   s=sol.s_node, curvature=node_curvature(sol.beam, sol.theta), length=LENGTH,
                   morphology=larva_morphology())
    kin = BodyKinematics(seq)
    mid = slice(per_cycle // 2, per_cycle // 2 + per_cycle)
    res = solve(beam_frames(kin, sol.time[mid], fr.force[mid], fr.moment[mid]))
    N, Q, _ = res.at(sol.s_seg)
    err = lambda est, ref: float(np.max(np.abs(est - ref)) / np.max(np.abs(ref)))
    return {"err_M_via_body_kinematics": err(res.M, sol.M[mid]),
            "err_Q_via_body_kinematics": err(Q, sol.Q[mid]),
            "err_N_via_body_kinematics": err(N, sol.N[mid])}


def run(preset: str = "quick") -> dict:
    both, periodicity, beam = simulate(preset)
    cycles, K, per_cycle = PRESETS[preset]
    sol = _last_steps(both, per_cycle)
    metrics = errors(sol)
    metrics.update(errors_via_body_kinematics(both, per_cycle))
    metrics["periodicity"] = periodicity
    kap = np.diff(sol.theta, axis=1) / beam.h
    metrics.update({
        "curvature_amplitude_per_m": float(np.max(np.abs(kap))),
        "peak_M": float(np.max(np.abs(sol.M))),
        "tail_amplitude_over_length": float(np.ptp(sol.x[:, -1, 1] - sol.x[:, 0, 1]) / 2 / LENGTH),
        "cycles": cycles, "segments": K, "steps_per_cycle": per_cycle,
    })
    passed = (metrics["err_M"] <= 0.005 and metrics["err_Q"] <= 0.05 and metrics["err_N"] <= 0.05
              and periodicity <= 0.01)
    return {"metrics": metrics,
            "reference": {"periodicity_max": 0.01, "err_M_max": 0.005, "err_Q_max": 0.05, "err_N_max": 0.05,
                          "paper": {"err_M": 0.009, "err_Q": 0.097, "err_N": 0.070}},
            "passed": bool(passed)}
