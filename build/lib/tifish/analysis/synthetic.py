"""Synthetic study: results files with planted half-beats, vigour coefficient and power law.

For testing the analysis and for a newcomer to try it without running any flow
(``tifish synth study -o DIR``). Each sequence is a run of half-beats ``i = 1..n`` of chosen
durations ``T_i`` and amplitudes, with a partial half-beat before and after so that every
planted boundary is a zero crossing of ``M(0.5 ℓ, t)``:

- ``M(s, t) = A(t) g(s) sin(π Φ(t) − k (s/ℓ − 1/2))``, ``Φ`` rising by 1 over each half-beat
  (monotone, C¹), ``A`` a smooth curve through the planted amplitudes at the half-beat centres,
  ``g(s) = sin(π s/ℓ)^1.5`` (zero at the free ends), plus white noise of ``noise`` × the
  largest amplitude;
- effort ``E_i = M_peak,i / T_i`` with ``M_peak`` the 95th percentile of the noise-free ``|M|``
  (SPEC.md §7), then vigour ``V_i = k_V E_i (1 + ε_i)`` and speeds from the planted ``c``:
  ``v_{i+1} = v_i + (V_i/m − c v_i²)(T_i + T_{i+1})/2``; the centre of mass travels along a
  monotone (PCHIP) distance curve through the half-beat boundaries, so its mean speed over
  half-beat i is exactly ``v_i``;
- resultant power ``P_i = P₀ (E_i/E₀)^b`` × gamma noise (mean 1), spread as
  ``2 sin²(π φ) h(s)`` (mean over a half-beat = ``P_i``, ``∫h ds = 1``); kinetic power
  ``0.5 P_i sin(2π φ) h(s)`` (zero mean), fluid = resultant − kinetic;
- curvature a travelling wave with the same phase ``Φ``.

The "periodic" sequences have equal durations and amplitudes (for the phase averages).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator

from tifish.body.larva import default_larva


@dataclass
class Planted:
    """Truth of one synthetic sequence: boundaries (n+1,) s and per-half-beat values."""

    path: str
    boundaries: np.ndarray
    effort: np.ndarray
    speed: np.ndarray
    power: np.ndarray
    mass: float
    length: float
    periodic: bool = False
    extra: dict = field(default_factory=dict)


def _moment(t, s, length, edges, amps, wave):
    """Noise-free M (T, S), and the lobe index and linear phase of every time.

    The phase Φ (monotone PCHIP through Φ(edge_k) = k) and the amplitude (PCHIP through the
    lobe amplitudes at the lobe centres) are both C¹, so M(0.5 ℓ, t) = A sin(π Φ) has no kink
    at a crossing and sampled crossings land on the planted edges to O(dt²).
    """
    k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(amps) - 1)
    phi = (t - edges[k]) / (edges[k + 1] - edges[k])
    Phi = PchipInterpolator(edges, np.arange(edges.size, dtype=float))(t)
    centres = 0.5 * (edges[1:] + edges[:-1])
    A = np.clip(PchipInterpolator(centres, amps, extrapolate=True)(t), 0.2 * np.min(amps), None)
    g = np.clip(np.sin(np.pi * s / length), 0.0, None) ** 1.5
    M = A[:, None] * g[None, :] * np.sin(np.pi * Phi[:, None] - wave * (s[None, :] / length - 0.5))
    return M, k, phi


def synth_sequence(path: str, durations: np.ndarray, amplitudes: np.ndarray, rng: np.random.Generator,
                   age_dpf: float = 5.0, c: float = 517.7, vigour_gain: float = 0.02,
                   vigour_scatter: float = 0.01, power_scale: float = 3e-7,
                   exponent: float = 1.06, power_shape: float = 400.0, noise: float = 0.02,
                   speed0: float = 0.01, dt: float = 0.25e-3, n_s: int = 41,
                   periodic: bool = False) -> Planted:
    """Write one synthetic results file at ``path`` and return its planted truth.

    durations, amplitudes: (n,) s and N m of the planted half-beats (n ≥ 2).
    c: 1/m. vigour_gain: s/m (V = gain × E). power_scale: W at E = 1e-6 W. power_shape: gamma
    shape of the power scatter (CV = 1/√shape). noise: white noise on M, × largest amplitude.
    """
    from tifish.io.results import write_results

    morph, length = default_larva(age_dpf)
    mass = morph.mass(length)
    T = np.asarray(durations, float)
    A = np.asarray(amplitudes, float)
    n = T.size
    lob_T = np.r_[T.mean(), T, T.mean()]
    lob_A = np.r_[A.mean(), A, A.mean()]
    edges = np.r_[0.0, np.cumsum(lob_T)]
    t0 = edges[0] + 0.5 * lob_T[0]
    t = np.arange(t0, edges[-1] - 0.5 * lob_T[-1], dt)
    s = np.linspace(0.0, length, n_s)
    clean, lobe, phi = _moment(t, s, length, edges, lob_A, wave=1.0)
    bounds = edges[1:n + 2]
    peak = np.array([np.percentile(np.abs(clean[(t >= bounds[i]) & (t <= bounds[i + 1])]), 95.0)
                     for i in range(n)])
    E = peak / T
    V = vigour_gain * E * (1.0 + vigour_scatter * rng.standard_normal(n))
    v = np.empty(n)
    v[0] = speed0
    for i in range(n - 1):
        v[i + 1] = v[i] + (V[i] / mass - c * v[i] ** 2) * 0.5 * (T[i] + T[i + 1])
    if np.any(v <= 0):
        raise ValueError("planted speeds must stay positive: lower the vigour scatter")
    lob_v = np.r_[v[0], v, v[-1]]
    X = np.r_[0.0, np.cumsum(lob_v * lob_T)]
    speed = PchipInterpolator(edges, X).derivative()(t)
    heading = rng.uniform(0, 2 * np.pi)
    com = np.stack([speed * np.cos(heading), speed * np.sin(heading), np.zeros_like(t)], axis=1)
    P = power_scale * (E / 1e-6) ** exponent * rng.gamma(power_shape, 1.0 / power_shape, n)
    lob_P = np.r_[P.mean(), P, P.mean()]
    h = np.sin(np.pi * s / length) ** 2
    h /= np.trapezoid(h, s)
    Pt = lob_P[lobe]
    resultant = (Pt * 2 * np.sin(np.pi * phi) ** 2)[:, None] * h[None, :]
    kinetic = (Pt * 0.5 * np.sin(2 * np.pi * phi))[:, None] * h[None, :]
    Phi = lobe + phi
    curvature = 400.0 * np.sin(np.pi * Phi[:, None] - 0.5 - 2.0 * s[None, :] / length)
    M = clean + noise * lob_A.max() * rng.standard_normal(clean.shape)
    datasets = {"time": t, "s": s, "beam/M": M, "kinematics/com_velocity": com,
                "kinematics/curvature": curvature, "power/resultant": resultant,
                "power/kinetic": kinetic, "power/fluid": resultant - kinetic}
    attrs = {"preset": "synthetic", "length": length, "age_dpf": age_dpf,
             "source": "tifish.analysis.synthetic",
             "config": {"c": c, "exponent": exponent, "noise": noise,
                        "boundaries": bounds.tolist(), "periodic": periodic}}
    write_results(path, datasets, attrs, morph)
    return Planted(path=os.fspath(path), boundaries=bounds, effort=E, speed=v, power=P,
                   mass=mass, length=length, periodic=periodic)


def synth_study(out_dir: str, n_sequences: int = 40, seed: int = 0, noise: float = 0.02,
                c: float = 517.7, exponent: float = 1.06, n_periodic: int = 2,
                halfbeats: tuple[int, int] = (3, 9)) -> list[Planted]:
    """Write ``n_sequences`` synthetic results files ``DIR/synth_NNN.h5``; return their truth.

    Ages 3 to 12 dpf, half-beats per sequence uniform in ``halfbeats`` (inclusive), durations
    4 to 9 ms, efforts spread over about a decade. The first ``n_periodic`` sequences are
    periodic (8 equal half-beats of 10 ms).
    """
    rng = np.random.default_rng(seed)
    os.makedirs(out_dir, exist_ok=True)
    out = []
    for k in range(n_sequences):
        age = float(rng.uniform(3.0, 12.0))
        periodic = k < n_periodic
        if periodic:
            n = 8
            T = np.full(n, 10e-3)
            A = np.full(n, 3e-8)
        else:
            n = int(rng.integers(halfbeats[0], halfbeats[1] + 1))
            T = rng.uniform(4e-3, 9e-3, n)
            A = np.exp(rng.uniform(np.log(1e-8), np.log(6e-8), n)) * (age / 5.0)
        out.append(synth_sequence(os.path.join(out_dir, f"synth_{k:03d}.h5"), T, A, rng,
                                  age_dpf=age, c=c, exponent=exponent, noise=noise,
                                  speed0=float(rng.uniform(0.003, 0.03)), periodic=periodic))
    return out
