"""Fast start: a C-start (stage 1 bend into a C, stage 2 counter-bend) followed by tail beats.

Curvature (head frame), σ = s/ℓ, with t₁ the stage-1 duration and f the tail-beat frequency:

    κ ℓ = C(t) g_C(σ) − a_W(t) A g(σ) sin(2π f (t − t₁) − 2π (σ − σ₀)/λ)

- stage 1, the C-bend: C(t) = C₁ [smoothstep(t/t₁) − smoothstep((t − t₁)/(1/(2f)))], a whole-body
  bend of peak C₁ (default κℓ = 5) with envelope g_C = `wave_envelope`(σ, 0.1, 0.5) (zero on the
  head and at the tip), built up over t₁ (default 6 ms) and released during the next half beat;
- stage 2 and the following beats: the travelling wave of `tifish.synth.steady` (envelope g,
  amplitude A, wave speed λ = 3.3 ℓ per beat) switched on at t₁ by a_W(t) = smoothstep((t − t₁)
  /(1/(4f))), with the sign that bends the body the other way first (the counter-bend);
  default f = 70 Hz, A = 6, 3 beats after the C-bend.

Default durations and frequency are assumptions in the range reported for zebrafish larvae
escape responses (stage 1 of a few ms, tail beats of 50 to 100 Hz after the start; e.g. Budick
& O'Malley 2000, Müller & van Leeuwen 2004); they are not fitted to the paper's data.

Head translation and yaw follow the same constraints as the steady swimmer: the angular
momentum about the centre of mass is zero (inertial recoil, sections' own rotational inertia
included), which sets the heading change of the turn; the centre of mass moves along a straight
line in the escape direction (the head's mean direction over the last tail beat), at rest until
t₁/2, then speeding up smoothly to ``speed`` (default 15 ℓ/s) by the end of stage 2.
"""
from __future__ import annotations

import numpy as np

from tifish.body.larva import default_larva
from tifish.synth.common import recoil_yaw, sample_times, smoothstep, straight_sequence
from tifish.synth.steady import wave_envelope


def fast_start_curvature(s: np.ndarray, length: float, bend_amplitude: float,
                         bend_duration: float, frequency: float, amplitude: float,
                         wave_speed: float, onset: float, peak: float):
    """The curvature field of the module docstring: callable t (N,) -> (κ, κ̇), (N,S) each."""
    s = np.asarray(s, dtype=float)
    sig = s / length
    gc = bend_amplitude / length * wave_envelope(sig, 0.1, 0.5)
    gw = amplitude / length * wave_envelope(sig, onset, peak)
    w = 2.0 * np.pi * frequency
    x = 2.0 * np.pi * (sig - onset) / wave_speed
    t1, t_rel, t_on = bend_duration, 0.5 / frequency, 0.25 / frequency

    def field(t):
        t = np.asarray(t, dtype=float)[:, None]
        C = smoothstep(t / t1) - smoothstep((t - t1) / t_rel)
        Cd = smoothstep(t / t1, 1) / t1 - smoothstep((t - t1) / t_rel, 1) / t_rel
        a = smoothstep((t - t1) / t_on)
        ad = smoothstep((t - t1) / t_on, 1) / t_on
        ph = w * (t - t1) - x[None, :]
        sn, cs = np.sin(ph), np.cos(ph)
        k = C * gc - a * gw * sn
        kd = Cd * gc - gw * (ad * sn + a * w * cs)
        return k, kd

    return field


def fast_start(age_dpf: float = 3.0, fps: float = 2000.0, bend_amplitude: float = 5.0,
               bend_duration: float = 0.006, frequency: float = 70.0, beats: float = 3.0,
               amplitude: float = 6.0, wave_speed: float = 3.3, onset: float = 0.25,
               peak: float = 0.8, speed: float = 15.0, heading: float = 0.0,
               stations: int = 101, start: tuple[float, float, float] = (0.0, 0.0, 0.0),
               sections: bool = True):
    """A synthetic C-start as a `tifish.io.sequence.Sequence` (see the module docstring).

    age_dpf: larva age (dpf), picks `default_larva`. fps: frames per second.
    bend_amplitude: peak κℓ of the stage-1 C-bend. bend_duration: stage-1 duration t₁ (s).
    frequency: tail-beat frequency after the C-bend (Hz). beats: tail beats after stage 1.
    amplitude, wave_speed, onset, peak: the travelling wave as in `steady_swimmer`.
    speed: final centre-of-mass speed (ℓ/s). heading: initial direction the snout points to
    (rad from world +x about +z). stations: uniform stations 0..ℓ. start: centre of mass at
    t = 0 (m). sections: include section rotational inertia in the recoil.
    """
    params = dict(age_dpf=age_dpf, fps=fps, bend_amplitude=bend_amplitude,
                  bend_duration=bend_duration, frequency=frequency, beats=beats,
                  amplitude=amplitude, wave_speed=wave_speed, onset=onset, peak=peak,
                  speed=speed, heading=heading, stations=stations, start=tuple(start),
                  sections=sections)
    if not (bend_duration > 0 and frequency > 0 and beats > 0 and stations >= 2):
        raise ValueError(f"invalid fast-start options: {params}")
    morph, length = default_larva(age_dpf)
    s = np.linspace(0.0, length, int(stations))
    duration = bend_duration + beats / frequency
    time = sample_times(duration, fps)
    field = fast_start_curvature(s, length, bend_amplitude, bend_duration, frequency,
                                 amplitude, wave_speed, onset, peak)
    psi, _ = recoil_yaw(s, morph, length, time, field, sections=sections)
    yaw = psi + heading + np.pi  # snout first along `heading` at t = 0
    n_period = max(1, int(round(fps / frequency)))
    escape = float(np.mean(yaw[-n_period - 1:-1])) + np.pi if yaw.size > n_period \
        else float(yaw[-1]) + np.pi
    t0, tr = 0.5 * bend_duration, 0.5 * bend_duration + 0.5 / frequency
    travelled = speed * length * tr * smoothstep((time - t0) / tr, -1)
    kappa, _ = field(time)
    return straight_sequence("fast_start", params, s, morph, length, time, kappa, yaw, start,
                             travelled, escape, age_dpf, fps)
