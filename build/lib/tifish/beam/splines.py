"""Quintic splines for the internal loads N, Q, M of the inverse beam model (SPEC.md section 5).

Each load is a quintic interpolating spline through its values at 12 uniformly spaced control
points on [0, ℓ] (scipy's not-a-knot interpolation). The end values are fixed at zero (free
ends), which leaves 10 free values per load. A spline is linear in its control values, so its
value and slope at any station are fixed matrices times the 10 free values; those matrices are
built once per station set and reused for every frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

N_CONTROL = 12
DEGREE = 5


def control_points(length: float, n_control: int = N_CONTROL) -> np.ndarray:
    """Arc lengths (m) of the uniformly spaced control points, (n_control,)."""
    return np.linspace(0.0, float(length), n_control)


@dataclass(frozen=True)
class SplineBasis:
    """Value and slope of the zero-ended quintic spline at fixed stations.

    value: (S, n_free) matrix, spline value at the stations per free control value.
    slope: (S, n_free) matrix, ∂/∂s (1/m) per free control value.
    """

    s: np.ndarray
    length: float
    value: np.ndarray
    slope: np.ndarray

    @property
    def n_free(self) -> int:
        return self.value.shape[1]


def _basis_spline(length: float, n_control: int):
    # One vector-valued spline whose k-th component interpolates the k-th unit vector:
    # evaluating it gives every control point's cardinal function at once.
    return make_interp_spline(control_points(length, n_control), np.eye(n_control), k=DEGREE)


def spline_basis(s: np.ndarray, length: float, n_control: int = N_CONTROL) -> SplineBasis:
    """Cardinal-function matrices of the zero-ended spline at stations ``s`` (S,) m."""
    s = np.asarray(s, dtype=float)
    spl = _basis_spline(length, n_control)
    value = spl(s)[:, 1:-1]
    slope = spl.derivative(1)(s)[:, 1:-1]
    return SplineBasis(s=s, length=float(length), value=value, slope=slope)


def evaluate(free: np.ndarray, s: np.ndarray, length: float, deriv: int = 0,
             n_control: int = N_CONTROL) -> np.ndarray:
    """Spline with free control values ``free`` (..., n_control-2) at stations ``s`` (S,).

    Returns (..., S); ``deriv`` selects the s-derivative (units per m^deriv).
    """
    spl = _basis_spline(length, n_control)
    if deriv:
        spl = spl.derivative(deriv)
    mat = spl(np.asarray(s, dtype=float))[:, 1:-1]
    return np.asarray(free) @ mat.T
