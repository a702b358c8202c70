"""Per-half-beat quantities, swimming effort and vigour, the vigour coefficient (SPEC.md §7).

- ``interval_mean``: time mean over [a, b] of a sampled signal, integrating its straight-line
  interpolant exactly (ends interpolated), so a half-beat whose ends fall between samples
  is averaged over exactly its own duration.
- Peak bending moment: the ``q``-th percentile (default 95) of ``|M|`` over every station and
  every sample time inside the half-beat (NumPy's linear percentile).
- Effort ``E``: ``M_peak / T`` (W) by default; ``EFFORT_FORMULAS`` lists the options.
- Vigour ``V = m (c v² + a)`` (N). ``c`` (1/m) minimises the sum of squared orthogonal
  distances of the total-least-squares line of ``V`` against ``E``, both in SI units (the fit is
  not scale free: SI is the documented choice). For each ``c`` that sum is the smallest
  eigenvalue of the 2×2 scatter matrix of (E, V), which is quadratic in ``c`` entry by entry, so
  a fine grid over ``c_bounds`` followed by a bounded Brent refinement finds the global
  minimum cheaply.
- Drag coefficient ``C_d = 2 c m / (ρ_water S)``, with ``m / S`` averaged over the half-beats
  used (each fish brings its own mass and wetted area).
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar

#: Effort formulas: name -> f(peak_moment N m, duration s). "M/T" is SPEC.md's default (W).
EFFORT_FORMULAS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "M/T": lambda peak, duration: peak / duration,
    "M/T^2": lambda peak, duration: peak / duration ** 2,
}

#: Units of each effort formula, for labels.
EFFORT_UNITS = {"M/T": "W", "M/T^2": "N m/s²"}


def interval_mean(t: np.ndarray, y: np.ndarray, a: float, b: float) -> np.ndarray:
    """Mean over [a, b] (s) of the piecewise-linear interpolant of ``y`` (T, ...) at ``t`` (T,).

    Returns y's trailing shape. a < b, both inside [t[0], t[-1]].
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    inside = np.flatnonzero((t > a) & (t < b))
    tt = np.concatenate([[a], t[inside], [b]])
    flat = y.reshape(y.shape[0], -1)
    ya = np.array([np.interp(a, t, col) for col in flat.T])
    yb = np.array([np.interp(b, t, col) for col in flat.T])
    yy = np.concatenate([ya[None, :], flat[inside], yb[None, :]], axis=0)
    integral = np.sum(0.5 * (yy[1:] + yy[:-1]) * np.diff(tt)[:, None], axis=0)
    return (integral / (b - a)).reshape(y.shape[1:])


def peak_moment(t: np.ndarray, M: np.ndarray, a: float, b: float, q: float = 95.0) -> float:
    """``q``-th percentile of |M| (N m) over all stations and samples with a ≤ t ≤ b.

    t: (T,) s. M: (T, S) N m.
    """
    sel = (np.asarray(t) >= a) & (np.asarray(t) <= b)
    if not sel.any():
        return float("nan")
    return float(np.percentile(np.abs(np.asarray(M)[sel]), q))


def effort(peak: np.ndarray, duration: np.ndarray, formula: str | Callable = "M/T") -> np.ndarray:
    """Swimming effort of each half-beat from its peak moment (N m) and duration (s)."""
    f = EFFORT_FORMULAS[formula] if isinstance(formula, str) else formula
    return np.asarray(f(np.asarray(peak, float), np.asarray(duration, float)), float)


def accelerations(speed: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """a_i = (v_{i+1} − v_i) / ((T_i + T_{i+1}) / 2) (m/s²) within one sequence; NaN for the last."""
    v = np.asarray(speed, float)
    T = np.asarray(duration, float)
    out = np.full(v.shape, np.nan)
    out[:-1] = (v[1:] - v[:-1]) / (0.5 * (T[1:] + T[:-1]))
    return out


def vigour(mass: np.ndarray, speed: np.ndarray, acceleration: np.ndarray, c: float) -> np.ndarray:
    """V = m (c v² + a) (N). mass kg, speed m/s, acceleration m/s², c 1/m."""
    return np.asarray(mass) * (c * np.asarray(speed) ** 2 + np.asarray(acceleration))


def tls_line(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Total-least-squares line y = slope x + intercept.

    Returns (slope, intercept, sum of squared orthogonal distances), from the eigenvectors of
    the 2×2 scatter matrix of the centred data.
    """
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    dx, dy = x - x.mean(), y - y.mean()
    sxx, syy, sxy = dx @ dx, dy @ dy, dx @ dy
    w, vec = np.linalg.eigh(np.array([[sxx, sxy], [sxy, syy]]))
    nx, ny = vec[:, 0]                       # normal of the line: smallest eigenvalue
    slope = -nx / ny if ny != 0 else np.inf
    return float(slope), float(y.mean() - slope * x.mean()), float(max(w[0], 0.0))


def _tls_cost(c: np.ndarray, E, X, Y) -> np.ndarray:
    """Smallest eigenvalue of the scatter of (E, c X + Y) for every c in the array."""
    dE, dX, dY = E - E.mean(), X - X.mean(), Y - Y.mean()
    see = dE @ dE
    sev = c * (dE @ dX) + dE @ dY
    svv = c ** 2 * (dX @ dX) + 2 * c * (dX @ dY) + dY @ dY
    return 0.5 * (see + svv - np.sqrt((see - svv) ** 2 + 4 * sev ** 2))


def fit_vigour_coefficient(effort_: np.ndarray, mass: np.ndarray, speed: np.ndarray,
                           acceleration: np.ndarray, c_bounds: tuple[float, float] = (0.0, 5000.0),
                           n_grid: int = 2001) -> float:
    """c (1/m) minimising the TLS misfit of V = m (c v² + a) against effort (SI units).

    effort_, mass, speed, acceleration: (n,) per half-beat (W or chosen effort units, kg, m/s,
    m/s²). Global search: grid of ``n_grid`` values over ``c_bounds``, then Brent's method in
    the bracket around the best grid point.
    """
    E = np.asarray(effort_, float)
    X = np.asarray(mass, float) * np.asarray(speed, float) ** 2
    Y = np.asarray(mass, float) * np.asarray(acceleration, float)
    grid = np.linspace(c_bounds[0], c_bounds[1], n_grid)
    cost = _tls_cost(grid, E, X, Y)
    k = int(np.argmin(cost))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, n_grid - 1)]
    res = minimize_scalar(lambda c: float(_tls_cost(np.asarray(c), E, X, Y)), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-10 * max(abs(hi), 1.0)})
    return float(res.x if res.fun <= cost[k] else grid[k])


def bootstrap_vigour_coefficient(effort_, mass, speed, acceleration, n_boot: int = 1000,
                                 level: float = 0.95, seed: int = 0,
                                 c_bounds: tuple[float, float] = (0.0, 5000.0)) -> tuple[float, float]:
    """Percentile bootstrap interval (1/m) of c, resampling half-beats with replacement."""
    rng = np.random.default_rng(seed)
    arrays = [np.asarray(a, float) for a in (effort_, mass, speed, acceleration)]
    n = arrays[0].size
    cs = np.empty(n_boot)
    for b in range(n_boot):
        pick = rng.integers(0, n, n)
        cs[b] = fit_vigour_coefficient(*(a[pick] for a in arrays), c_bounds=c_bounds, n_grid=401)
    alpha = (1.0 - level) / 2.0
    return float(np.quantile(cs, alpha)), float(np.quantile(cs, 1.0 - alpha))


def drag_coefficient(c: float, mass: np.ndarray, wetted_area: np.ndarray,
                     water_density: float = 1000.0) -> float:
    """C_d = 2 c m / (ρ_water S), with m/S (kg/m²) averaged over the given half-beats."""
    ratio = np.mean(np.asarray(mass, float) / np.asarray(wetted_area, float))
    return float(2.0 * c * ratio / water_density)
