"""Incompressible flow on a uniform staggered grid (Taichi).

- `grid.Grid`: the MAC layout and fields (u, v, w, p).
- `boundary.Boundary`: side kinds (periodic, noslip, freeslip, inflow, outflow).
- `solver.FlowSolver`: the projection time step with the forcing hook (immersed boundary).
- `multigrid.Multigrid`: the pressure Poisson solver. `cfl.stable_dt`: the time-step limit.

Import the submodules after `tifish.init(...)`; this package itself imports nothing heavy.
"""
