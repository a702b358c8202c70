"""The uniform staggered (MAC) grid: geometry and the flow fields it holds.

Layout (fixed; the immersed boundary and every kernel rely on it)
------------------------------------------------------------------
Cubic cells of edge ``h`` (m); ``shape = (nx, ny, nz)`` cells; ``origin = x0`` (3,) m, the
lower corner of cell (0, 0, 0). Taichi fields, dense, last index (z) fastest in memory:

    p[i, j, k]  at x0 + (i+½, j+½, k+½) h   shape (nx,   ny,   nz)     pressure, Pa
    u[i, j, k]  at x0 + (i,   j+½, k+½) h   shape (nx+1, ny,   nz)     x velocity, m/s
    v[i, j, k]  at x0 + (i+½, j,   k+½) h   shape (nx,   ny+1, nz)     y velocity, m/s
    w[i, j, k]  at x0 + (i+½, j+½, k  ) h   shape (nx,   ny,   nz+1)   z velocity, m/s

Face ``i`` of ``u`` is the face between cells ``i-1`` and ``i``. In a periodic direction the
last face is the same face as the first (``u[nx] == u[0]``; the solver keeps them equal). On a
wall/inflow/outflow side the first and last faces are boundary faces whose values the boundary
conditions set. Fields have the runtime precision (``ti.f32`` or ``ti.f64``, chosen by
``tifish.init``); create a Grid only after ``tifish.init``.
"""
from __future__ import annotations

import numpy as np
import taichi as ti

from tifish.kernels import pool
from tifish.run import runtime


def real_type():
    """The Taichi float type of the current runtime precision (ti.f32 or ti.f64)."""
    info = runtime.current()
    if info is None:
        raise RuntimeError("call tifish.init(...) before creating flow fields")
    return ti.f32 if info["precision"] == "f32" else ti.f64


@ti.data_oriented
class Grid:
    """Uniform MAC grid: ``shape`` (nx, ny, nz) cells of edge ``h`` (m), lower corner ``origin``.

    Attributes: ``shape``, ``h``, ``origin`` (np.ndarray (3,)), ``dtype`` (ti.f32/ti.f64),
    ``u``, ``v``, ``w``, ``p`` (Taichi fields, layout in the module docstring).
    """

    def __init__(self, shape: tuple[int, int, int], h: float,
                 origin: tuple[float, float, float] = (0.0, 0.0, 0.0)):
        nx, ny, nz = (int(n) for n in shape)
        if min(nx, ny, nz) < 1 or h <= 0:
            raise ValueError(f"bad grid: shape {shape}, h {h}")
        self.shape = (nx, ny, nz)
        self.h = float(h)
        self.origin = np.asarray(origin, dtype=np.float64).reshape(3)
        self.dtype = real_type()
        # from the pool: a grid of a shape seen before reuses that grid's compiled kernels
        self.u, self.v, self.w, self.p = pool.fields(self, [
            pool.spec(self.dtype, s) for s in ((nx + 1, ny, nz), (nx, ny + 1, nz),
                                               (nx, ny, nz + 1), (nx, ny, nz))])

    # --- geometry (NumPy, float64) -------------------------------------------------------
    @property
    def n_cells(self) -> int:
        return self.shape[0] * self.shape[1] * self.shape[2]

    @property
    def lengths(self) -> np.ndarray:
        """Box edge lengths (3,), m."""
        return np.asarray(self.shape, dtype=np.float64) * self.h

    @property
    def cell_volume(self) -> float:
        return self.h ** 3

    def velocity(self, axis: int):
        """The face-velocity field of component ``axis`` (0: u, 1: v, 2: w)."""
        return (self.u, self.v, self.w)[axis]

    def face_shape(self, axis: int) -> tuple[int, int, int]:
        s = list(self.shape)
        s[axis] += 1
        return tuple(s)

    def cell_axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """1-D coordinates (m) of the cell centres along x, y, z: shapes (nx,), (ny,), (nz,)."""
        return tuple(self.origin[a] + (np.arange(self.shape[a]) + 0.5) * self.h
                     for a in range(3))

    def face_axes(self, axis: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """1-D coordinates (m) of the ``axis``-velocity points along x, y, z.

        Along ``axis`` they are the n+1 face positions x0 + i h; along the others, centres.
        """
        out = []
        for a in range(3):
            n = self.shape[a]
            idx = np.arange(n + 1) if a == axis else np.arange(n) + 0.5
            out.append(self.origin[a] + idx * self.h)
        return tuple(out)

    def face_points(self, axis: int) -> np.ndarray:
        """Positions (m) of every ``axis``-velocity point, shape face_shape(axis) + (3,)."""
        return np.stack(np.meshgrid(*self.face_axes(axis), indexing="ij"), axis=-1)

    def cell_points(self) -> np.ndarray:
        """Positions (m) of every cell centre, shape (nx, ny, nz, 3)."""
        return np.stack(np.meshgrid(*self.cell_axes(), indexing="ij"), axis=-1)

    # --- NumPy access (tests, output) ----------------------------------------------------
    def velocity_numpy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of (u, v, w) as float64 arrays of the face shapes, m/s."""
        return tuple(f.to_numpy().astype(np.float64) for f in (self.u, self.v, self.w))

    def set_velocity(self, u: np.ndarray, v: np.ndarray, w: np.ndarray) -> None:
        """Load face velocities (m/s) from arrays of the face shapes."""
        np_type = np.float32 if self.dtype == ti.f32 else np.float64
        for f, a in ((self.u, u), (self.v, v), (self.w, w)):
            a = np.asarray(a, dtype=np_type)
            if a.shape != tuple(f.shape):
                raise ValueError(f"velocity shape {a.shape}, expected {tuple(f.shape)}")
            f.from_numpy(np.ascontiguousarray(a))

    def pressure_numpy(self) -> np.ndarray:
        """Copy of p (Pa) as a float64 array (nx, ny, nz)."""
        return self.p.to_numpy().astype(np.float64)
