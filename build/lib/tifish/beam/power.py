"""Power along the body (SPEC.md section 6), world frame, per unit length and in total.

    P_f = −f · v          fluid power, what the fish gives the water (W/m)
    e   = ½ μ |v|²        kinetic energy per unit length (J/m)
    P_k = ∂e/∂t = μ v · a kinetic power (W/m)
    P_r = P_f + P_k       resultant power (W/m)

v and a are the world-frame velocity and acceleration of the centreline; the fluid load given
in the head frame is rotated into the world frame first (``head_to_world``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def head_to_world(force_head: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Rotate head-frame planar loads (T,S,2) into the world: (T,S,3), rotation (T,3,3)."""
    f3 = np.concatenate([force_head, np.zeros(force_head.shape[:-1] + (1,))], axis=-1)
    return np.einsum("tij,tsj->tsi", rotation, f3)


def fluid_power(force: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """P_f = −f·v (W/m), (T,S); force (T,S,d) N/m and velocity (T,S,d) m/s in one frame."""
    return -np.einsum("...k,...k->...", force, velocity)


def kinetic_energy(mu: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """e = ½ μ |v|² (J/m), (T,S); mu (S,) kg/m, velocity (T,S,d) m/s."""
    return 0.5 * np.asarray(mu) * np.einsum("...k,...k->...", velocity, velocity)


def kinetic_power(mu: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """P_k = ∂e/∂t = μ v·a (W/m), (T,S); the exact time derivative of ½ μ |v|²."""
    return np.asarray(mu) * np.einsum("...k,...k->...", velocity, acceleration)


@dataclass
class Power:
    """Per-station powers (T,S) W/m and their integrals over the body (T,) W."""

    fluid: np.ndarray
    kinetic: np.ndarray
    resultant: np.ndarray
    fluid_total: np.ndarray
    kinetic_total: np.ndarray
    resultant_total: np.ndarray


def body_power(s: np.ndarray, mu: np.ndarray, force: np.ndarray, velocity: np.ndarray,
               acceleration: np.ndarray) -> Power:
    """All powers for stations s (S,) m, mu (S,), world force/velocity/acceleration (T,S,d).

    Totals integrate over s with the trapezoidal rule.
    """
    pf = fluid_power(force, velocity)
    pk = kinetic_power(mu, velocity, acceleration)
    pr = pf + pk
    tot = lambda p: np.trapezoid(p, s, axis=-1)
    return Power(pf, pk, pr, tot(pf), tot(pk), tot(pr))
