"""Sampling the flow on a surface: per-face pressure, velocity and velocity gradient.

`SurfaceTraction` holds the per-face buffers of one surface and runs the kernels of
`tifish.kernels.stress`: sample p, u and ∇u at each face centre from the level chosen for it,
then form −p n A and µ(∇u + ∇uᵀ)·n A per face, and the momentum flux. The stress surface
(`tifish.forces.traction`) and the fluid layer inside it (`tifish.forces.layer`) both read
the flow through it.

Levels: ``grids`` is a sequence of objects with the `tifish.flow.grid.Grid` layout (``p, u,
v, w, origin, h, shape``). Each face is sampled from the finest grid whose box contains it at
least `MARGIN` cells from its sides (the trilinear stencil and its compact differences then
stay inside that grid). A uniform grid is the one-element list.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from tifish.forces.offset import Surface

#: Cells between a sampled point and the side of the grid it is sampled from.
MARGIN = 2.0


def as_grids(grid_or_solver):
    """(grids finest first, viscosity or None) from a Grid, a FlowSolver or a list of grids."""
    if hasattr(grid_or_solver, "grid") and hasattr(grid_or_solver, "viscosity"):
        return [grid_or_solver.grid], float(grid_or_solver.viscosity)
    if isinstance(grid_or_solver, (list, tuple)):
        grids = list(grid_or_solver)
    else:
        grids = [grid_or_solver]
    return sorted(grids, key=lambda g: g.h), None


def assign_levels(points: np.ndarray, grids, margin: float = MARGIN) -> np.ndarray:
    """Index (P,) into ``grids`` (finest first) of the finest grid covering each point (P,3).

    Raises ValueError if a point lies within ``margin`` cells of the sides of every grid.
    """
    points = np.asarray(points, dtype=np.float64)
    level = np.full(points.shape[0], -1, dtype=np.int32)
    for index in range(len(grids) - 1, -1, -1):     # coarse to fine: finer ones overwrite
        g = grids[index]
        lo = np.asarray(g.origin, dtype=np.float64) + margin * g.h
        hi = np.asarray(g.origin, dtype=np.float64) + (np.asarray(g.shape) - margin) * g.h
        inside = np.all((points >= lo) & (points <= hi), axis=1)
        level[inside] = index
    if np.any(level < 0):
        bad = points[level < 0][0]
        raise ValueError(f"stress point {bad} m is not inside any grid (margin {margin} cells)")
    return level


class SurfaceTraction:
    """Per-face buffers for ``n_faces`` faces and the two kernels over them.

    Create after `tifish.init`; dtype: the grids' Taichi float type (default the runtime
    precision). `forces(grids, surface, mu)` returns the per-face pressure and viscous forces
    (F,3) N as float64 arrays.
    """

    def __init__(self, n_faces: int, dtype=None):
        import taichi as ti

        from tifish.flow.grid import real_type

        self.n_faces = F = int(n_faces)
        dtype = dtype or real_type()
        self._np = np.float32 if dtype == ti.f32 else np.float64
        z = self._np
        self.points = np.zeros((F, 3), z)
        self.normals = np.zeros((F, 3), z)
        self.areas = np.zeros(F, z)
        self.level = np.zeros(F, np.int32)
        self.p = np.zeros(F, z)
        self.grad = np.zeros((F, 3, 3), z)
        self.vel = np.zeros((F, 3), z)
        self.pressure_force = np.zeros((F, 3), z)
        self.viscous_force = np.zeros((F, 3), z)
        self.surface_velocity = np.zeros((F, 3), z)
        self.flux_force = np.zeros((F, 3), z)

    def load(self, surface: Surface, level: np.ndarray) -> None:
        """Copy face centres, normals, areas and level indices into the buffers."""
        if surface.n_faces != self.n_faces:
            raise ValueError(f"surface has {surface.n_faces} faces, buffers hold {self.n_faces}")
        self.points[:] = surface.centres
        self.normals[:] = surface.normals
        self.areas[:] = surface.areas
        self.level[:] = level

    def sample(self, grids) -> None:
        """Run `sample_stress` once per level (p and ∇u at every face from its level)."""
        from tifish.kernels import stress

        for index, g in enumerate(grids):
            stress.sample_stress(g.p, g.u, g.v, g.w, self.points, self.level, index,
                                 np.asarray(g.origin, dtype=np.float64), float(g.h),
                                 self.p, self.grad, self.vel)

    def forces(self, grids, surface: Surface, mu: float) -> tuple[np.ndarray, np.ndarray]:
        """(pressure (F,3), viscous (F,3)) face forces, N, of the fields of ``grids``."""
        from tifish.kernels import stress

        self.load(surface, assign_levels(surface.centres, grids))
        self.sample(grids)
        stress.traction_forces(self.p, self.grad, self.normals, self.areas, float(mu),
                               self.pressure_force, self.viscous_force)
        return (self.pressure_force.astype(np.float64), self.viscous_force.astype(np.float64))

    def flux(self, density: float, surface_velocity: np.ndarray | None = None) -> np.ndarray:
        """Momentum-flux face forces −ρ u ((u − w_s)·n) A (F,3) N of the last `forces` call.

        surface_velocity: (F,3) m/s of the faces (default 0: a fixed surface).
        """
        from tifish.kernels import stress

        self.surface_velocity[:] = 0.0 if surface_velocity is None else surface_velocity
        # ∮ c ((u − w)·n) dA = 0 for any constant c when u is divergence free and w moves the
        # surface without changing its volume, so the flux is the same with u − c in the first
        # factor; c = the area-mean velocity removes the large, nearly cancelling inflow and
        # outflow of the mean stream, whose sampling errors would otherwise dominate.
        mean = (self.vel.astype(np.float64) * self.areas[:, None]).sum(0) / self.areas.sum()
        stress.momentum_flux(self.vel, self.surface_velocity, self.normals, self.areas,
                             float(density), self.flux_force)
        through = np.einsum("fi,fi->f", self.vel - self.surface_velocity, self.normals)
        correction = density * (through * self.areas)[:, None] * mean[None, :]
        return self.flux_force.astype(np.float64) + correction


