"""External loads for the forward beam integrator: ramps, gravity, tip load, resistive fluid force.

Every load is a function of time (and of the state, for the fluid force) returning SI values;
the integrator evaluates them at the new time level (implicitly, inside the Newton iteration).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


def smooth_ramp(duration: float) -> Callable[[float], float]:
    """Ramp from 0 to 1 over ``duration`` (s): ½(1 − cos(π t/duration)), then 1.

    Its slope is zero at both ends, so a load switched on by it excites little vibration.
    """
    def ramp(t: float) -> float:
        if t <= 0.0:
            return 0.0
        if t >= duration:
            return 1.0
        return 0.5 * (1.0 - np.cos(np.pi * t / duration))
    return ramp


def distributed(force: np.ndarray, ramp: Callable[[float], float] | None = None
                ) -> Callable[[float, np.ndarray], np.ndarray]:
    """Distributed force per unit length, constant in s: ``force`` (2,) N/m times ramp(t).

    Returns f(t, s) -> (len(s), 2) N/m. Gravity on a beam of mass per length μ is
    ``distributed(μ * g)`` with g = (0, −9.81) m/s² in the beam's plane.
    """
    force = np.asarray(force, dtype=float)
    ramp = ramp or (lambda t: 1.0)
    return lambda t, s: np.broadcast_to(ramp(t) * force, (np.size(s), 2))


def gravity(mu: np.ndarray, g: np.ndarray = (0.0, -9.81),
            ramp: Callable[[float], float] | None = None
            ) -> Callable[[float, np.ndarray], np.ndarray]:
    """Weight per unit length μ(s) g (N/m); ``mu`` is a function of s (kg/m)."""
    g = np.asarray(g, dtype=float)
    ramp = ramp or (lambda t: 1.0)
    return lambda t, s: ramp(t) * np.asarray(mu(s))[:, None] * g[None, :]


def tip_load(force: np.ndarray, ramp: Callable[[float], float] | None = None
             ) -> Callable[[float], np.ndarray]:
    """Point force (2,) N at the tail end (s = ℓ) times ramp(t)."""
    force = np.asarray(force, dtype=float)
    ramp = ramp or (lambda t: 1.0)
    return lambda t: ramp(t) * force


@dataclass(frozen=True)
class ResistiveForce:
    """Resistive-force fluid load f = −c_n (v·n) n − c_t (v·t) t (N/m).

    c_n, c_t: normal and tangential drag coefficients per unit length (N s/m²).
    """

    c_n: float
    c_t: float

    def __call__(self, v: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Load (..., 2) N/m for velocity v (..., 2) m/s and tangent angle theta (...) rad."""
        c, s = np.cos(theta), np.sin(theta)
        vt = v[..., 0] * c + v[..., 1] * s
        vn = -v[..., 0] * s + v[..., 1] * c
        ft = -self.c_t * vt
        fn = -self.c_n * vn
        return np.stack([ft * c - fn * s, ft * s + fn * c], axis=-1)
