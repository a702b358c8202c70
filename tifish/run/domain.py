"""The flow's box: a uniform grid of cubic cells around the whole motion of the body.

Its own module so that both `simulate` (which records it in results.h5) and the time loop
(which builds the grid on it) use it without importing each other.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Domain:
    """A box of ``shape`` cubic cells of size ``h`` (m), lower corner ``origin`` (3,) m."""

    origin: np.ndarray
    shape: tuple[int, int, int]
    h: float

    @property
    def upper(self) -> np.ndarray:
        return self.origin + np.asarray(self.shape) * self.h


def round_cells(n: float) -> int:
    """Cells along an axis: rounded up so that multigrid coarsens several times."""
    n = max(int(np.ceil(n)), 8)
    step = 8 if n <= 64 else 16
    return int(step * np.ceil(n / step))


def swept_box(kin, t_start: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (lo, hi) (m) of the body over [t_start, t_end]: the centreline's box
    grown by half the largest width or height."""
    times = np.linspace(t_start, t_end, max(2, int(np.ceil((t_end - t_start) / 2.5e-4)) + 1))
    centre = kin.centreline_world(times).reshape(-1, 3)
    half = 0.5 * max(float(np.max(kin.morphology.width)), float(np.max(kin.morphology.height)))
    return centre.min(axis=0) - half, centre.max(axis=0) + half


def motion_domain(kin, h: float, margin: float, t_end: float | None = None) -> Domain:
    """Bounding box of the body over the whole motion plus ``margin`` (m) on every side."""
    t0 = float(kin.seq.time[0])
    t1 = float(kin.seq.time[-1] if t_end is None else t_end)
    lo, hi = swept_box(kin, t0, t1)
    lo, hi = lo - margin, hi + margin
    shape = tuple(round_cells((hi[a] - lo[a]) / h) for a in range(3))
    extent = np.asarray(shape) * h
    origin = 0.5 * (lo + hi) - 0.5 * extent
    return Domain(origin=origin, shape=shape, h=h)
