"""Immersed boundary for prescribed motion: multi-direct forcing on a volume-filling point cloud.

Method (one call of ``apply`` inside ``FlowSolver.step``, after the prediction u*):

    X, U_b   = motion(t + dt)                      positions and body velocity of the points
    repeat N times (multi-direct forcing, Luo et al. 2007; Breugem 2012):
        U*   = I[u*](X)                            interpolate the faces to the points
        F    = (U_b - U*) / dt                     direct forcing (Uhlmann 2005), m/s²
        u*  += dt S[F]                             spread back: S[F] = Σ_p F_p ΔV_p δ_h(x - X_p)
        F_total += F

``I`` and ``S`` use the same regularised delta (Roma 3-point by default, Peskin 4-point as an
option) and are adjoint (tifish/kernels/ib.py), so the force given to the fluid on the grid
equals ρ Σ_p F_total,p ΔV_p exactly, away from the box edges.

Why multi-direct forcing: the points fill the body at ~0.75 h spacing (DESIGN.md), so kernel
supports overlap and one forcing pass neither lands U_b on the points (the spread of a point
is partly interpolated by its neighbours, the operator I S is not the identity) nor reaches the
right value near the skin, where only the inside half of a support is covered by points. Each
further pass removes part of the remaining slip (about 40 % per pass on a sphere at rest in a
stream, one call); over time steps the forcing keeps correcting from the previous state, so a
few passes per step suffice (the validation cases use N = 2). Each pass is scaled by the row
sums of I S (``precondition``, see ``_gains``). The slip before the last pass is recorded
(``slip``) so the choice of N is measurable. One-shot Uhlmann forcing is N = 1 unscaled.

Force on the body (momentum balance of the fluid, Uhlmann 2005 eq. 24): the fluid outside the
body pushes on it with

    F_body = -ρ Σ_p F_total,p ΔV_p + d/dt ∫_body ρ u dV

The second term is the momentum of the fluid the forcing drags along inside the body; the
points cover the body and force that fluid to U_b, so ∫_body u dV = Σ_p U_b,p ΔV_p (exact for
rigid translation: V_body times the acceleration). It matters for accelerating or deforming
bodies (start-up of the towed sphere, the swimmer) and vanishes for a fixed or steadily moving
body. Torque likewise about ``centre``.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import taichi as ti

from tifish.kernels import ib as kib
from tifish.kernels import pool

Motion = Callable[[float], tuple[np.ndarray, np.ndarray]]

#: Where the no-slip surface of a volume-filled cloud sits, in grid cells h, outside the shell
#: half a point spacing below its outermost points: the Roma forcing reaches past the points,
#: so a cloud filling the true body acts as a slightly fatter one. Measured on Stokes flow
#: through a periodic array of spheres (`tifish validate stokes-sphere`, momentum-balance drag
#: against Hasimoto / Sangani-Acrivos): with the points filling the true sphere (outer shell
#: R - Δ/2) the drag is 3.5 % (D/h 8) and 2.8 % (D/h 12) high; filling R - 0.1 h it is
#: +0.01 % and +0.4 %. Cloud builders retract the points by RETRACTION·h.
RETRACTION = 0.1


@ti.data_oriented
class ImmersedBody:
    """Prescribed-motion body as a forcing of `tifish.flow.solver.FlowSolver`.

    positions: (P,3) m, initial point positions (world); volumes: (P,) m³ or one float each.
    motion: callable t -> (positions (P,3) m, velocities (P,3) m/s) at time t (s); None for a
        body fixed at ``positions`` with ``velocity`` (default at rest).
    kernel: "roma3" or "peskin4". iterations: direct-forcing passes per step (≥ 1).
    precondition: divide each pass by the row sums of the interpolate-spread operator
        (see ``_gains``); False gives the plain multi-direct forcing of Breugem 2012.
    centre: point (3,) m or callable t -> (3,) about which the torque is taken (default the
        point-volume centroid at each step).

    After each step: ``force`` (3,) N and ``torque`` (3,) N m on the body, ``slip`` (m/s, the
    largest |U_b - I[u]| at the points before the last pass, i.e. what that pass corrected),
    ``history`` list of (t, force, torque).
    """

    #: Whether its points at the next step are known only inside `apply` (a free body,
    #: `tifish.body.free.FreeBody`): a refined run then checks their support after the
    #: forcing (`tifish.amr.patch.FinestLevelBody`).
    moves_freely = False

    def __init__(self, positions: np.ndarray, volumes, motion: Motion | None = None,
                 velocity=(0.0, 0.0, 0.0), kernel: str = "roma3", iterations: int = 3,
                 centre=None, precondition: bool = True):
        pos = np.asarray(positions, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3 or len(pos) == 0:
            raise ValueError(f"positions must be (P,3), got {pos.shape}")
        if kernel not in kib.KERNELS:
            raise ValueError(f"kernel must be one of {sorted(kib.KERNELS)}, not {kernel!r}")
        if iterations < 1:
            raise ValueError("iterations must be at least 1")
        self.n = len(pos)
        self.width = kib.KERNELS[kernel]
        self.iterations = int(iterations)
        self.motion = motion
        vol = np.broadcast_to(np.asarray(volumes, dtype=np.float64), (self.n,)).copy()
        self.volume_np = vol
        self.centre = centre
        self._fixed_velocity = np.broadcast_to(np.asarray(velocity, float), (self.n, 3)).copy()
        self._positions_np = pos
        self._velocities_np = self._fixed_velocity
        self._fields_made = False
        self.precondition = bool(precondition)
        self._gains_done = False
        self._scratch = None
        self._scratch_grid = None
        self._momentum_prev: tuple[float, np.ndarray, np.ndarray] | None = None
        self.force = np.zeros(3)
        self.torque = np.zeros(3)
        self.slip = 0.0
        self.history: list[tuple[float, np.ndarray, np.ndarray]] = []

    @classmethod
    def from_cloud(cls, cloud, volume: float, **kw) -> "ImmersedBody":
        """A body that follows a `tifish.body.cloud.BodyCloud` (``positions(t)``,
        ``velocities(t)``); ``volume`` is the body volume (m³), shared equally by the points.
        The initial positions are those at the sequence's first time (which need not be 0)."""
        pos = cloud.positions(cloud.kin.t_start)
        return cls(pos, volume / len(pos),
                   motion=lambda t: (cloud.positions(t), cloud.velocities(t)), **kw)

    # --- fields --------------------------------------------------------------------------
    def _make_fields(self, dtype) -> None:
        self.dtype = dtype
        self.np_type = np.float32 if dtype == ti.f32 else np.float64
        n = self.n
        # from the pool (`tifish.kernels.pool`): a body of as many points as an earlier one
        # reuses its compiled kernels
        # X: point positions, m; Ub: body velocity, m/s; Ui: interpolated fluid velocity,
        # m/s; F: forcing of this pass, m/s²; gain: row sums of I S (see _gains); Ftot:
        # forcing of the step, m/s²; dV: point volumes, m³
        vec = pool.spec(dtype, n, 3)
        (self.X, self.Ub, self.Ui, self.F, self.gain, self.Ftot,
         self.dV) = pool.fields(self, [vec] * 6 + [pool.spec(dtype, n)])
        self.dV.from_numpy(self.volume_np.astype(self.np_type))
        self._fields_made = True

    def _gains(self, grid, x0) -> None:
        """gain_p = I[S[1]](X_p) per component: the row sums of the interpolate-spread
        operator (≈ 1 deep inside a uniformly filled body, smaller near the skin, where the
        support is partly empty). Dividing the forcing by it is a Jacobi-like scaling whose
        eigenvalues lie in (0, 1]; measured (sphere, one call, tests/test_ib.py): one scaled
        pass leaves 0.20 U of slip, two plain passes 0.24 U, one plain pass 0.41 U."""
        if self._scratch is None or self._scratch_grid is not grid:
            self._scratch = pool.fields(self, [pool.spec(self.dtype, grid.face_shape(d))
                                               for d in range(3)])
            self._scratch_grid = grid
        if not self.precondition:
            self.gain.fill(1.0)
            return
        self.F.fill(1.0)
        for d in range(3):
            self._scratch[d].fill(0.0)
        # the three components at once, with the kernels the forcing passes launch anyway
        # (component d spreads only onto scratch d and reads only it back: the same sums as
        # one component at a time), so a new body compiles no kernels of its own for this
        kib.spread_faces(self.F, self.dV, self.X, *self._scratch, x0, grid.h, 1.0, self.width)
        kib.interpolate_faces(*self._scratch, self.X, self.gain, x0, grid.h, self.width)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Point positions (P,3) m and velocities (P,3) m/s at time t."""
        if self.motion is None:
            return self._positions_np, self._fixed_velocity
        pos, vel = self.motion(t)
        pos = np.asarray(pos, dtype=np.float64)
        vel = np.asarray(vel, dtype=np.float64)
        if pos.shape != (self.n, 3) or vel.shape != (self.n, 3):
            raise ValueError(f"motion({t}) gave {pos.shape}, {vel.shape}; expected ({self.n}, 3)")
        return pos, vel

    def _upload(self, pos: np.ndarray, vel: np.ndarray) -> None:
        self.X.from_numpy(np.ascontiguousarray(pos, dtype=self.np_type))
        self.Ub.from_numpy(np.ascontiguousarray(vel, dtype=self.np_type))
        self._positions_np, self._velocities_np = pos, vel

    def _centre(self, t: float, pos: np.ndarray) -> np.ndarray:
        if self.centre is None:
            return (pos * self.volume_np[:, None]).sum(0) / self.volume_np.sum()
        c = self.centre(t) if callable(self.centre) else self.centre
        return np.asarray(c, dtype=np.float64)

    def internal_momentum(self, pos: np.ndarray, vel: np.ndarray, centre: np.ndarray):
        """(∫ u dV, ∫ (x - centre) × u dV) over the body with u = U_b: m⁴/s, m⁵/s."""
        dv = self.volume_np[:, None]
        return (vel * dv).sum(0), (np.cross(pos - centre, vel) * dv).sum(0)

    # --- the forcing hook ----------------------------------------------------------------
    def apply(self, solver, dt: float) -> None:
        """Force the predicted face velocities of ``solver.grid`` towards the body velocity."""
        g = solver.grid
        if not self._fields_made:
            self._make_fields(g.dtype)
        t_new = solver.time + dt
        pos, vel = self.state(t_new)
        if self.motion is not None or not self._gains_done:
            self._upload(pos, vel)    # a fixed body's points stay on the device
        x0 = ti.math.vec3(*[float(c) for c in g.origin])
        faces = (g.u, g.v, g.w)
        if self.motion is not None or not self._gains_done:
            self._gains(g, x0)
            self._gains_done = True
        for it in range(self.iterations):
            kib.interpolate_faces(*faces, self.X, self.Ui, x0, g.h, self.width)
            kib.direct_forcing(self.Ub, self.Ui, self.gain, self.F, self.Ftot, 1.0 / dt,
                               int(it == 0))
            if it == self.iterations - 1:
                self.slip = float(kib.max_abs_diff(self.Ub, self.Ui))
            self._adjust_pass(it, dt)
            kib.spread_faces(self.F, self.dV, self.X, *faces, x0, g.h, dt, self.width)
        self._record(solver, t_new, dt, pos, vel)

    def _adjust_pass(self, it: int, dt: float) -> None:
        """Hook between a pass's forcing F and its spreading (a free body fixes the momentum
        that F carries, `tifish.body.free`); nothing for a prescribed body."""

    def _record(self, solver, t_new: float, dt: float, pos, vel) -> None:
        rho = solver.density
        centre = self._centre(t_new, pos)
        spread = np.asarray(kib.weighted_sum(self.Ftot, self.dV), dtype=np.float64)
        spread_moment = np.asarray(kib.weighted_moment(self.Ftot, self.dV, self.X,
                                                       ti.math.vec3(*centre)), dtype=np.float64)
        mom, ang = self.internal_momentum(pos, vel, centre)
        if self._momentum_prev is None:
            # First step: the body's state before it (fluid started at rest around a body
            # given its velocity at t = 0 would be an impulse; take the state at t^n).
            p0, v0 = self.state(solver.time)
            self._momentum_prev = self.internal_momentum(p0, v0, centre)
        dmom = (mom - self._momentum_prev[0]) / dt
        dang = (ang - self._momentum_prev[1]) / dt
        self._momentum_prev = (mom, ang)
        self.force = -rho * spread + rho * dmom
        self.torque = -rho * spread_moment + rho * dang
        self.history.append((t_new, self.force.copy(), self.torque.copy()))

    # --- results -------------------------------------------------------------------------
    def force_history(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Times (T,) s, forces (T,3) N and torques (T,3) N m on the body, one per step."""
        if not self.history:
            return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
        t = np.array([h[0] for h in self.history])
        return t, np.array([h[1] for h in self.history]), np.array([h[2] for h in self.history])

    def slip_now(self, solver) -> float:
        """Largest |U_b - I[u]| (m/s) at the points for the solver's current velocity."""
        g = solver.grid
        if not self._fields_made:
            self._make_fields(g.dtype)
            self._upload(*self.state(solver.time))
        x0 = ti.math.vec3(*[float(c) for c in g.origin])
        kib.interpolate_faces(g.u, g.v, g.w, self.X, self.Ui, x0, g.h, self.width)
        return float(kib.max_abs_diff(self.Ub, self.Ui))
