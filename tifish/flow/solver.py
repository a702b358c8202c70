"""Incompressible Navier-Stokes on one uniform MAC grid: the projection time step.

    ∂u/∂t + ∇·(u u) = -∇p/ρ + ν ∇²u + f,   ∇·u = 0

One step of ``FlowSolver.step(dt)`` (t^n -> t^n + dt):

1. predict   u* = u^n + dt [ (1 + r/2) H^n - (r/2) H^{n-1} ] - dt ∇p^n / ρ,  r = dt / dt_prev
             H = -∇·(u u) + ν ∇²u: conservative QUICK convection (upwind-biased, third-order
             face values, second order overall) and the central viscous term; Adams-Bashforth 2
             (forward Euler on the first step). Boundary faces are set (walls, inflow, the
             convective outflow, then the outflow rescaled so the box conserves mass).
2. force     ``for f in self.forcings: f.apply(self, dt)`` -- the hook (below).
3. project   solve ∇²ψ = ∇·u* (ψ = dt φ / ρ) by multigrid to the tolerance (warm-started
             from the previous ψ),
4. correct   u^{n+1} = u* - ∇ψ,  p^{n+1} = p^n + ρ ψ / dt.

Why AB2 and incremental pressure: AB2 needs one convection evaluation and one pressure solve
per step (a second-order Runge-Kutta needs two of each), and with every term explicit the
projection of the AB2 update is exact, so the scheme is second order in time for the velocity.
Carrying -∇p^n in the prediction makes u* close to the final velocity, which is what direct-
forcing immersed boundaries need (the forcing then also accounts for the pressure), and makes
ψ small and smooth in time, so the warm-started multigrid needs one or two V-cycles.

Cost (bench `flow`, sphere in a box, 128³ float32, one thread of the 2-core CPU, about 88 ms
per step): the momentum evaluation 22 %, the V(1,2)-cycle (with its red-cells-only residual
check, `Multigrid`) 27 %, the AB2 update 13 %, the two immersed-boundary passes 16 %, the fused
correction 8 %, the divergence with its sums 2 %. The sums the tolerance needs come back in one
small read (`readback.read3`), which matters on small grids, where launches and read-backs count.

Forcing hook (the immersed boundary and other body forces)
-----------------------------------------------------------
``solver.forcings`` is a list of objects with ``apply(solver, dt) -> None``. When called:

- ``solver.grid.u, .v, .w`` hold the predicted velocity u* (m/s) of step 1, pressure gradient
  of p^n included, boundary faces already set, periodic last faces equal to the first;
- ``solver.time`` is t^n (s), the step ends at ``solver.time + dt``;
- ``solver.grid.p`` is p^n (Pa); ``solver.density`` (kg/m³), ``solver.nu`` (m²/s).

The forcing modifies u, v, w in place (direct forcing: u* += dt f on the faces near the body)
and may record its force (momentum balance: the force of the fluid on the body is
-ρ Σ f h³ over the forced faces, plus the rate of change of the fluid momentum inside the
body for moving bodies). It need not touch boundary faces: after all forcings ran, the solver
re-applies the boundary conditions (and copies periodic first faces onto the last) before the
projection. Forcings run in list order.
"""
from __future__ import annotations

import math

import numpy as np
import taichi as ti

from tifish.flow.boundary import OUTFLOW, Boundary
from tifish.flow.cfl import stable_dt
from tifish.flow.grid import Grid
from tifish.flow.multigrid import Multigrid
from tifish.kernels import advection, pool, readback, reduce, stencil


class FlowSolver:
    """Projection solver for incompressible flow on ``grid`` (a `Grid`).

    density: ρ, kg/m³. viscosity: dynamic viscosity µ, Pa s (ν = µ/ρ).
    boundary: a `Boundary` (default all periodic).
    tolerance: the pressure solve stops when the divergence left in u^{n+1}, as a velocity
    jump per cell, is small against the velocity: rms(h ∇·u^{n+1}) ≤ tolerance · rms|u*|
    (mean-free part), or ≤ abs_tolerance (m/s). After a step, ``last_cycles`` (V-cycles),
    ``last_divergence`` (the achieved ratio) and ``last_residual`` (‖r‖/‖b‖) tell how it went.
    max_cycles: V-cycle cap per step. forcings: initial list for the hook.
    """

    def __init__(self, grid: Grid, density: float, viscosity: float,
                 boundary: Boundary | None = None, *, tolerance: float = 1e-5,
                 abs_tolerance: float = 0.0, max_cycles: int = 30, forcings=()):
        self.grid = grid
        self.density = float(density)
        self.viscosity = float(viscosity)
        self.nu = self.viscosity / self.density
        self.boundary = boundary or Boundary.periodic()
        self.tolerance = float(tolerance)
        self.abs_tolerance = float(abs_tolerance)
        self.max_cycles = int(max_cycles)
        self.forcings = list(forcings)
        self.monitor = None     # a tifish.flow.energy.StepEnergy, or whatever watches the steps
        self.time = 0.0
        self.step_count = 0
        self.dt_prev: float | None = None
        self.bc = self.boundary.code()
        self.uin = tuple(float(c) for c in self.boundary.inflow_velocity)
        self.conv_speed = self._convective_speed()
        dt_ = grid.dtype
        # Convection-diffusion H at the new and previous level, per component (face shapes).
        # slot self.slot holds H^n after predict, the other slot H^{n-1}
        self.H = pool.fields(self, [pool.spec(dt_, (2,) + grid.face_shape(a)) for a in range(3)])
        self.slot = 0
        self.mg = Multigrid(grid.shape, dt_, self.boundary.periodic_axes())
        self.psi = self.mg.x[0]          # ψ = dt φ / ρ, m²/s; kept for the warm start
        self.last_cycles = 0
        self.last_residual = 0.0
        self.last_divergence = 0.0
        self.apply_boundary()

    # --- the time step ---------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance the flow by ``dt`` seconds: predict, force, project, correct."""
        if self.monitor is not None:
            self.monitor.before(self)
        self.predict(dt)
        if self.monitor is not None:
            self.monitor.after_predict(self)
        for forcing in self.forcings:
            forcing.apply(self, dt)
        self.apply_boundary()
        if self.monitor is not None:
            self.monitor.after_forcing(self)
        self.project(dt)
        if self.monitor is not None:
            self.monitor.after(self)
        self.time += dt
        self.step_count += 1
        self.dt_prev = dt

    def predict(self, dt: float) -> None:
        """u <- u* (step 1): AB2 convection-diffusion and the lagged pressure gradient."""
        g = self.grid
        first = self.dt_prev is None
        r = 0.0 if first else dt / self.dt_prev
        new = 1 - self.slot
        advection.momentum_rhs(g.u, g.v, g.w, *self.H, new, 1.0 / g.h, self.nu, self.bc,
                               *self.uin)
        if self.boundary.has("outflow"):
            stencil.convective_outflow(g.u, g.v, g.w, self.conv_speed * dt / g.h, self.bc)
        advection.ab2_update(g.u, g.v, g.w, *self.H, new, g.p, dt * (1.0 + 0.5 * r),
                             dt * 0.5 * r, dt / (self.density * g.h), self.bc)
        self.slot = new

    def apply_boundary(self) -> None:
        """Set boundary faces (walls, inflow), copy periodic first faces onto the last, and
        rescale an outflow so the net volume flux through the box is zero."""
        g = self.grid
        stencil.fill_boundary(g.u, g.v, g.w, self.bc, *self.uin)
        if self.boundary.has("outflow"):
            stencil.balance_outflow(g.u, g.v, g.w, self.bc)

    def project(self, dt: float) -> None:
        """Make u divergence free (steps 3 and 4) and update p (Pa)."""
        g = self.grid
        self._solve_pressure(self.tolerance, self.max_cycles)
        stencil.correct(g.u, g.v, g.w, g.p, self.psi, 1.0 / g.h,
                        self.density / dt, self.bc)

    def make_divergence_free(self, tolerance: float | None = None) -> None:
        """Project the current velocity (initial conditions) without touching p."""
        g = self.grid
        self.apply_boundary()
        self.psi.fill(0)
        tol = tolerance if tolerance is not None else (1e-6 if g.dtype == ti.f32 else 1e-9)
        self._solve_pressure(tol, 60)
        stencil.correct(g.u, g.v, g.w, g.p, self.psi, 1.0 / g.h, 0.0, self.bc)
        self.psi.fill(0)

    def _solve_pressure(self, tolerance: float, max_cycles: int) -> None:
        """ψ: A ψ = h² ∇·u, warm-started from the current ψ, to
        rms(h ∇·u_new) ≤ tolerance · rms|u| (or ≤ abs_tolerance, m/s)."""
        g = self.grid
        stencil.divergence(g.u, g.v, g.w, self.mg.b[0], g.h, self.mg.stats)
        # one read-back of the three sums (each field-element read is its own launch + sync)
        b_sum, b_sq, speed_sq = readback.read3(self.mg.stats)
        b_norm = math.sqrt(max(b_sq - b_sum * b_sum / g.n_cells, 0.0))
        # ‖r‖₂ = h·‖h ∇·u_new‖₂ = h·√N·rms(h ∇·u_new); rms|u| = √(speed_sq / N)
        target = g.h * max(tolerance * math.sqrt(speed_sq),
                           self.abs_tolerance * math.sqrt(g.n_cells))
        mean = b_sum / g.n_cells
        cycles, res = self.mg.solve(target, max_cycles, min_cycles=1, mean=mean)
        self.last_cycles = cycles
        self.last_residual = res / max(b_norm, 1e-300)
        self.last_divergence = res / (g.h * math.sqrt(max(speed_sq, 1e-300)))

    # --- diagnostics -------------------------------------------------------------------
    def max_divergence(self) -> float:
        """max over cells of |∇·u|, 1/s."""
        g = self.grid
        stencil.divergence(g.u, g.v, g.w, self.mg.r, g.h, self.mg.stats)
        return reduce.max_abs(self.mg.r) / g.h ** 2

    def max_speed_sum(self) -> float:
        """max over cells of |u|+|v|+|w| (cell-centred averages of the faces), m/s."""
        g = self.grid
        return reduce.max_speed_sum(g.u, g.v, g.w)

    def cfl_dt(self, cfl: float = 0.3) -> float:
        """Largest stable step (s) at Courant number ``cfl`` (see `tifish.flow.cfl`)."""
        return stable_dt(self.max_speed_sum(), self.grid.h, self.nu, cfl)

    def kinetic_energy(self) -> float:
        """½ ρ Σ u² h³ over the distinct faces, J."""
        g = self.grid
        return 0.5 * self.density * g.h ** 3 * reduce.face_energy(g.u, g.v, g.w, self.bc)

    def velocity_numpy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.grid.velocity_numpy()

    def pressure_numpy(self) -> np.ndarray:
        return self.grid.pressure_numpy()

    # --- helpers -----------------------------------------------------------------------
    def _convective_speed(self) -> float:
        if self.boundary.convective_speed is not None:
            return float(self.boundary.convective_speed)
        codes = self.boundary.codes()
        for a in range(3):
            if OUTFLOW in codes[2 * a:2 * a + 2]:
                return abs(self.boundary.inflow_velocity[a]) or 1.0
        return 1.0
