"""Steady swimming: the paper's reference motion, a travelling curvature wave behind a stiff head.

Curvature (head frame, 1/m), with σ = s/ℓ and φ = 2π (f t − (σ − σ₀)/λ):

    κ(s, t) = a(t) (A/ℓ) g(σ) sin φ,     a(t) = smoothstep(f t / n_ramp)

- envelope g: 0 on the stiff head σ < σ₀ (default 0.25: the paper's waves "originate from
  around 0.25 ℓ"), sin² rising to 1 at the peak σ_p (default 0.8), cos falling to 0 at the tip;
  peak amplitude A = κℓ (default 6, paper Fig 2B: the highest curvatures near 0.8 ℓ);
- wave speed λ = 3.3 ℓ per tail beat (paper: "approximately constant speed (3.3 ℓ per tail
  beat)"), i.e. wavelength 3.3 ℓ, travelling towards the tail;
- a(t): C² ramp from rest over the first ``ramp_cycles`` tail beats.

Head translation and yaw follow from the constraints (not free): the centre of mass moves along
a straight line in the world direction ``heading`` with speed U(t) = U smoothstep(f t / n_ramp)
(default U = 8 ℓ/s), and the angular momentum about the centre of mass is zero, including the
sections' own rotational inertia ρI (see `tifish.synth.common`). The initial yaw is chosen so the
head's mean direction over the last tail beat points along ``heading``.

This prescribed straight path is not free swimming: the fluid forces it produces need not
balance the body's momentum change. `tifish.synth.free_steady.free_steady_swimmer`
(``tifish synth steady --free``) lets the same curvature wave swim freely in a flow simulation
instead.
"""
from __future__ import annotations

import numpy as np

from tifish.body.larva import default_larva
from tifish.synth.common import recoil_yaw, sample_times, smoothstep, straight_sequence


def wave_envelope(sigma: np.ndarray, onset: float = 0.25, peak: float = 0.8) -> np.ndarray:
    """Curvature amplitude envelope g(σ) in [0, 1] of normalised arc length σ = s/ℓ (see module)."""
    sigma = np.asarray(sigma, dtype=float)
    if not (0.0 <= onset < peak < 1.0):
        raise ValueError(f"need 0 <= onset < peak < 1, got onset={onset}, peak={peak}")
    rise = np.sin(0.5 * np.pi * np.clip((sigma - onset) / (peak - onset), 0.0, 1.0)) ** 2
    fall = np.cos(0.5 * np.pi * np.clip((sigma - peak) / (1.0 - peak), 0.0, 1.0))
    return np.where(sigma < peak, rise, fall)


def travelling_wave(s: np.ndarray, length: float, frequency: float, amplitude: float,
                    wave_speed: float, onset: float, peak: float, ramp_cycles: float):
    """The curvature field of the module docstring as a callable t (N,) -> (κ, κ̇, κ̈), (N,S) each.

    s: (S,) m. frequency: Hz. amplitude: peak κℓ. wave_speed: ℓ per tail beat.
    ramp_cycles: tail beats of the amplitude ramp (0: no ramp).
    """
    s = np.asarray(s, dtype=float)
    env = amplitude / length * wave_envelope(s / length, onset, peak)
    w = 2.0 * np.pi * frequency
    k_space = 2.0 * np.pi * (s / length - onset) / wave_speed

    def field(t, second: bool = False):
        t = np.asarray(t, dtype=float)[:, None]
        if ramp_cycles > 0:
            x = frequency * t / ramp_cycles
            a, a1, a2 = (smoothstep(x, d) * (frequency / ramp_cycles) ** d for d in (0, 1, 2))
        else:
            a, a1, a2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
        phase = w * t - k_space[None, :]
        sn, cs = np.sin(phase), np.cos(phase)
        k = a * env * sn
        kd = env * (a1 * sn + a * w * cs)
        if not second:
            return k, kd
        kdd = env * (a2 * sn + 2 * a1 * w * cs - a * w * w * sn)
        return k, kd, kdd

    return field


def steady_swimmer(age_dpf: float = 3.0, frequency: float = 50.0, cycles: float = 3.0,
                   fps: float = 2000.0, amplitude: float = 6.0, wave_speed: float = 3.3,
                   onset: float = 0.25, peak: float = 0.8, speed: float = 8.0,
                   ramp_cycles: float = 1.0, heading: float = 0.0, stations: int = 101,
                   start: tuple[float, float, float] = (0.0, 0.0, 0.0), sections: bool = True):
    """A synthetic steady swimmer as a `tifish.io.sequence.Sequence` (see the module docstring).

    age_dpf: larva age (days post fertilisation), picks `default_larva` (3 dpf: ℓ = 3.8 mm).
    frequency: tail-beat frequency (Hz). cycles: duration in tail beats. fps: frames per second.
    amplitude: peak curvature κℓ (dimensionless) near ``peak``. wave_speed: curvature wave speed
    (ℓ per tail beat). onset, peak: s/ℓ where the wave starts and where its amplitude peaks.
    speed: final centre-of-mass speed (ℓ/s). ramp_cycles: tail beats over which amplitude and
    speed ramp up from rest. heading: world direction of travel (rad from +x about +z).
    stations: number of uniform arc-length stations 0..ℓ. start: centre of mass at t = 0 (m).
    sections: include the sections' rotational inertia in the zero-angular-momentum constraint.
    """
    params = dict(age_dpf=age_dpf, frequency=frequency, cycles=cycles, fps=fps,
                  amplitude=amplitude, wave_speed=wave_speed, onset=onset, peak=peak,
                  speed=speed, ramp_cycles=ramp_cycles, heading=heading, stations=stations,
                  start=tuple(start), sections=sections)
    if not (frequency > 0 and cycles > 0 and wave_speed > 0 and stations >= 2 and ramp_cycles >= 0):
        raise ValueError(f"invalid steady-swimmer options: {params}")
    morph, length = default_larva(age_dpf)
    s = np.linspace(0.0, length, int(stations))
    time = sample_times(cycles / frequency, fps)
    field = travelling_wave(s, length, frequency, amplitude, wave_speed, onset, peak, ramp_cycles)
    psi, _ = recoil_yaw(s, morph, length, time, field, sections=sections)
    # Mean head direction over the last tail beat (uniform samples spanning one period).
    n_period = max(1, int(round(fps / frequency)))
    psi_mean = float(np.mean(psi[-n_period - 1:-1])) if psi.size > n_period else float(psi.mean())
    # The fish swims snout first, i.e. along −(head x axis): direction ψ + π.
    yaw = psi + (heading + np.pi - psi_mean)
    U = speed * length
    if ramp_cycles > 0:
        travelled = U * (ramp_cycles / frequency) * smoothstep(frequency * time / ramp_cycles, -1)
    else:
        travelled = U * time
    kappa, _ = field(time)
    return straight_sequence("steady_swimmer", params, s, morph, length, time, kappa, yaw, start,
                             travelled, heading, age_dpf, fps)
