"""Free rigid-body motion of an immersed body whose deformation is prescribed in its own frame.

Coupling: ConstraintIB (Bhalla, Bale, Griffith & Patankar 2013, JCP 250; IBAMR's
ConstraintIBMethod), i.e. the fictitious-domain projection of Sharma & Patankar 2005 (JCP 205)
on which it is built. The fluid solver runs over the whole box at the fluid density, the body
region included; the body's rigid velocity is then the momentum of the fluid inside it.

Why this scheme and not Kempe & Fröhlich 2012: the larva is neutrally buoyant, where any scheme
that integrates ρp V dU/dt = F_fluid explicitly divides by (ρp − ρf) or needs sub-iterations
(Uhlmann 2005 fails below ρp/ρf ≈ 1.2). ConstraintIB is exact at ratio 1 (nothing to divide,
no iteration: the rigid velocity is a projection, not an integration), and with the excess
mass of Sharma & Patankar it covers a heavier body (the settling sphere, 1.16) with the same
step. It needs of the flow solver only: interpolate the velocity at points, spread a force, so
it runs on any solver with those (uniform or refined).

One step t^n -> t^{n+1} (``FreeBody.apply``, between the prediction u* and the projection):

    X̃ = X^n + dt U^n, R̃ = exp(dt Ω^n) R^n              predicted pose
    x_p, ẋ_p = shape(t^{n+1})                            deformation, body frame
    r_p = R̃ (x_p − x̄), u_def,p = R̃ (ẋ_p − ẋ̄)          about the point-volume centroid x̄
    P = Σ I[u*]_p ΔV_p,   L = Σ r_p × I[u*]_p ΔV_p        fluid momentum inside the body
    ρ V U^{n+1} = P + (ρ − 1) V (U^n + g dt)              ρ = ρp/ρf (excess mass, gravity)
    ρ (I Ω^{n+1} + L_def) = L + (ρ − 1) H^n               I = Σ ΔV (|r|² 1 − r rᵀ), rebuilt
                                                          each step; L_def = Σ r × u_def ΔV
    U_b,p = U^{n+1} + Ω^{n+1} × r_p + u_def,p             target of the direct forcing
    X^{n+1} = X^n + ½ dt (U^n + U^{n+1}),  R^{n+1} = exp(½ dt (Ω^n + Ω^{n+1})) R^n

(H^n = I Ω^n + L_def at t^n, per unit density.) At ρ = 1 this is ConstraintIB: U is the mean
fluid velocity inside minus the deformation's own mean (zero here, since r is taken about the
centroid), Ω = I⁻¹ (Σ r × u − L_def). Degrees of freedom that are not free (``translation``,
``rotation`` masks) stay at rest: planar (x, y, yaw) by default. The direct forcing towards U_b
is `tifish.flow.ib.ImmersedBody`'s (multi-direct, preconditioned), with one change
(``_adjust_pass``): each pass's forcing F is corrected in the free directions so that the
momentum it carries is the balance's twice over: into the grid, Σ F ΔV (ρf Σ (U_b − I[u*]) ΔV
in the first pass, nothing in the later ones, which only reshape the velocity inside), and into
the velocity the points sample back, Σ g F ΔV with g the row sums of I S (g1/V of the first
pass's momentum, g1 = Σ g ΔV, as a uniform forcing gives; nothing in the later passes). Without
the first, the gains (< 1 near the skin) make the forcing spread more than the balance assumed
(a settling sphere in E4 oil fell 39 % too fast with two passes); without the second, the
reshaping moves the fluid momentum the body covers away from the body's own momentum
(free-momentum drift 0.026; 4e-4 with it). Point volumes ΔV are the mass distribution: the
body's density is uniform.

Measured: `tifish validate free-momentum` (quick) drift 4.0e-4; settling-sphere (D/h 6) E4 u_max
+2.2 % (see that module for all four oils). Known shortfall, the added mass: a sphere of ratio 2
released from rest (tests/test_free.py, strict xfail) averages 0.318 g over its first 0.1 s at
D/h 6 and 0.343 g at D/h 9, against the potential-flow (ρ − 1)/(ρ + ½) g = 0.40 g: effective
added-mass coefficients 1.14 and 0.92 instead of 0.5, the excess (0.64, 0.42) falling about as
h. It is the diffuse interface: the forcing reaches about a cell past the points (only g1/V ≈
0.8 of a uniform forcing's momentum stays in the samples at D/h 6; the rest moves fluid outside
them), and the pressure sees a body about a cell thicker. The prescribed-motion forcing has the
same error, larger: a sphere driven at a constant 0.4 m/s² on the same grids, force from
`ImmersedBody`'s momentum balance, gives added-mass coefficients 1.32 (D/h 6) and 1.02 (D/h 9).
So the coupling does not add it; a finer grid (or a sharper forcing) removes it.

Known cost of holding the sampled momentum: on the thin larva at 16 cells/ℓ the row sums g vary
little, so the a + b g correction takes away much of each pass, and the slip before the last
pass roughly doubles (0.027 -> 0.059 m/s over 1.5 beats at dt 5e-5 s); the swum path converges
more slowly in dt: centre displacement after 1.5 beats (x, y) µm, dt 5e-5 / 2.5e-5 / 1.25e-5 s:
(118, 88) / (57, 69) / (−43, 90) here, against (−7, 76) / (−32, 90) with the grid's momentum
alone. Other shapes (g^m (a + b g), m = −1, 1, 3) and 3 or 4 passes did not bring it back.

The force of the fluid on the body follows from Newton: F = ρp V (U^{n+1} − U^n)/dt −
(ρp − ρf) V g (``fluid_force``), the torque from the angular momentum change; the immersed
boundary's own momentum balance (``force``, ``torque`` of ImmersedBody) is kept beside it.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import taichi as ti

from tifish.body.centreline import quat_multiply, quat_normalise, quat_to_matrix
from tifish.flow.ib import ImmersedBody
from tifish.kernels import ib as kib

Shape = Callable[[float], tuple[np.ndarray, np.ndarray]]

PLANAR = ((True, True, False), (False, False, True))
#: Seconds back over which `FreeBody.forecast` takes the accelerations. Measured on the free
#: steady swimmer (ci, 20 cells/ℓ, step 50 µs, second beat), the largest point error of the
#: forecast 0.5 / 1.25 / 2.5 ms ahead: 1.9 / 22 / 150 µm over one step back (50 µs), 3.2 / 31 /
#: 170 µm over 8 steps, 11 / 71 / 290 µm without accelerations. A regrid interval (four finest
#: cells of the fastest point's travel, at most) is 0.42 ms at ℓ/64 and 0.21 ms at ℓ/128:
#: 0.025 finest cells at both, well inside `FINEST_PAD`'s cell of slack (`tifish validate
#: free-forecast`).
FORECAST_BASELINE = 5e-5
ALL_SIX = ((True, True, True), (True, True, True))


def rotation_quaternion(angle: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) (w, x, y, z) of the rotation by the vector ``angle`` (3,) rad."""
    a = np.asarray(angle, dtype=float)
    phi = float(np.linalg.norm(a))
    if phi < 1e-300:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(0.5 * phi)], np.sin(0.5 * phi) * a / phi])


def rigid_shape(points: np.ndarray) -> Shape:
    """A shape that does not deform: body-frame points (P,3) m, at rest in the body frame."""
    pts = np.asarray(points, dtype=float)
    rest = np.zeros_like(pts)
    return lambda t: (pts, rest)


def inertia_tensor(r: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Σ ΔV (|r|² 1 − r rᵀ) (3,3), m⁵, of points r (P,3) m with volumes dv (P,) m³."""
    w = dv[:, None] * r
    return np.eye(3) * float(np.sum(w * r)) - r.T @ w


class FreeBody(ImmersedBody):
    """A body that moves freely under the fluid forces (see the module docstring).

    shape: t -> (x (P,3) m, ẋ (P,3) m/s), the points and their deformation rate in the body
        frame (e.g. `tifish.body.cloud.BodyCloud.head_motion`, or `rigid_shape`).
    volumes: (P,) m³ or one float each. t_start: s, the time of the initial state.
    centre: (3,) m, the initial point-volume centroid (world). orientation: (4,) quaternion
        body -> world at t_start. density: body density ρp, kg/m³.
    gravity: (3,) m/s² (the fluid solver carries no hydrostatic pressure: the buoyant weight
        (ρp − ρf) V g acts on the body alone). velocity, angular_velocity: (3,) initial, world.
    translation, rotation: which world components are free (three bools each); PLANAR default.
    Other keywords go to `ImmersedBody` (kernel, iterations, precondition).

    State after each step: ``centre``, ``orientation``, ``velocity``, ``angular_velocity``,
    ``fluid_force`` (3,) N, ``fluid_torque`` (3,) N m; ``trajectory`` lists (t, centre,
    orientation, velocity, angular_velocity) from t_start on.
    """

    moves_freely = True     # `ImmersedBody.moves_freely`

    def __init__(self, shape: Shape, volumes, t_start: float, centre, orientation,
                 density: float, gravity=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0), translation=PLANAR[0], rotation=PLANAR[1],
                 **kw):
        self.shape = shape
        x0, _ = shape(t_start)
        kw.setdefault("iterations", 2)
        super().__init__(x0, volumes, motion=lambda t: (self._pos_now, self._vel_now), **kw)
        self.density = float(density)
        self.gravity = np.asarray(gravity, dtype=float)
        self.free_translation = np.asarray(translation, dtype=bool)
        self.free_rotation = np.asarray(rotation, dtype=bool)
        self.position = np.asarray(centre, dtype=float).copy()
        self.orientation = quat_normalise(np.asarray(orientation, dtype=float))
        self.velocity = np.asarray(velocity, dtype=float) * self.free_translation
        self.angular_velocity = np.asarray(angular_velocity, dtype=float) * self.free_rotation
        self.volume = float(self.volume_np.sum())
        self.fluid_force = np.zeros(3)
        self.fluid_torque = np.zeros(3)
        r, u_def = self.cloud(t_start, self.orientation)
        self._pos_now = self.position + r
        self._vel_now = self.velocity + np.cross(self.angular_velocity, r) + u_def
        # H^n per unit density: I Ω + L_def (the body's angular momentum / ρp), m⁵/s.
        self._spin = inertia_tensor(r, self.volume_np) @ self.angular_velocity \
            + self._moment(r, u_def)
        self.trajectory = [self._snapshot(t_start)]

    # --- geometry ------------------------------------------------------------------------
    def cloud(self, t: float, orientation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World offsets r (P,3) m from the centroid and deformation velocities u_def (P,3)
        m/s of the points at t (s) for the body orientation (4,)."""
        x, xd = self.shape(t)
        dv = self.volume_np[:, None]
        xc = (x * dv).sum(0) / self.volume
        xdc = (xd * dv).sum(0) / self.volume
        R = quat_to_matrix(orientation)
        return (x - xc) @ R.T, (xd - xdc) @ R.T

    def body_centroid(self, t: float) -> np.ndarray:
        """x̄ (3,) m: the point-volume centroid in the body frame at t (s)."""
        x, _ = self.shape(t)
        return (x * self.volume_np[:, None]).sum(0) / self.volume

    def forecast(self, t: float, baseline: float = FORECAST_BASELINE) -> np.ndarray:
        """World positions (P,3) m of the points at t (s) ≥ the body's time, if the centre and
        the rotation kept their accelerations (second-order extrapolation of the trajectory,
        accelerations over the last ``baseline`` s; the deformation at t is the shape's own).
        What a refined run tags the finest level around until its next regrid: a free body's
        future is not known (measured error: `FORECAST_BASELINE`)."""
        t_now, centre, q, U, W = self.trajectory[-1]
        tau = float(t) - t_now
        A, alpha = np.zeros(3), np.zeros(3)
        k = len(self.trajectory) - 2
        while k > 0 and self.trajectory[k][0] > t_now - baseline * (1.0 - 1e-9):
            k -= 1
        if k >= 0:
            t_b, _, _, U_b, W_b = self.trajectory[k]
            A, alpha = (U - U_b) / (t_now - t_b), (W - W_b) / (t_now - t_b)
        r, _ = self.cloud(float(t), self._turn(q, W * tau + 0.5 * alpha * tau * tau))
        return centre + U * tau + 0.5 * A * tau * tau + r

    def _moment(self, r: np.ndarray, u: np.ndarray) -> np.ndarray:
        return (np.cross(r, u) * self.volume_np[:, None]).sum(0)

    @staticmethod
    def _turn(q: np.ndarray, angle: np.ndarray) -> np.ndarray:
        return quat_normalise(quat_multiply(rotation_quaternion(angle), q))

    # --- the coupling --------------------------------------------------------------------
    def apply(self, solver, dt: float) -> None:
        """Rigid velocity from the fluid momentum inside the body, then force the fluid to it."""
        g = solver.grid
        if not self._fields_made:
            self._make_fields(g.dtype)
        t_new = solver.time + dt
        ratio = self.density / solver.density
        U0, W0 = self.velocity, self.angular_velocity
        centre = self.position + dt * U0
        q_pred = self._turn(self.orientation, dt * W0)
        r, u_def = self.cloud(t_new, q_pred)
        pos = centre + r
        self.X.from_numpy(np.ascontiguousarray(pos, dtype=self.np_type))
        x0 = np.asarray(g.origin, dtype=float)
        kib.interpolate_faces(g.u, g.v, g.w, self.X, self.Ui, ti.math.vec3(*x0), g.h, self.width)
        P = np.asarray(kib.weighted_sum(self.Ui, self.dV), dtype=float)
        L = np.asarray(kib.weighted_moment(self.Ui, self.dV, self.X, ti.math.vec3(*centre)),
                       dtype=float)
        V = self.volume
        U1 = (P + (ratio - 1.0) * V * (U0 + dt * self.gravity)) / (ratio * V)
        U1 = np.where(self.free_translation, U1, 0.0)
        inertia = inertia_tensor(r, self.volume_np)
        l_def = self._moment(r, u_def)
        rhs = (L + (ratio - 1.0) * self._spin) / ratio - l_def
        W1 = np.zeros(3)
        f = self.free_rotation
        if f.any():
            W1[f] = np.linalg.solve(inertia[np.ix_(f, f)], rhs[f])
        self._pos_now = pos
        self._vel_now = U1 + np.cross(W1, r) + u_def
        # momentum (m⁴/s²) and angular momentum (m⁵/s²) rates the first pass must spread
        self._target = ((V * U1 - P) / dt, (inertia @ W1 + l_def - L) / dt)
        self._pass_frame = (centre, inertia)
        super().apply(solver, dt)
        spin1 = inertia @ W1 + l_def
        rho_p = self.density
        self.fluid_force = rho_p * V * (U1 - U0) / dt - (rho_p - solver.density) * V * self.gravity
        self.fluid_torque = rho_p * (spin1 - self._spin) / dt
        self._spin = spin1
        self.position = self.position + 0.5 * dt * (U0 + U1)
        self.orientation = self._turn(self.orientation, 0.5 * dt * (W0 + W1))
        self.velocity, self.angular_velocity = U1, W1
        self.trajectory.append(self._snapshot(t_new))

    def _make_fields(self, dtype) -> None:
        super()._make_fields(dtype)
        # row sums of I S whether or not the passes are scaled by them (see _adjust_pass)
        self.rowsum = ti.Vector.field(3, dtype, shape=self.n)

    def _gains(self, grid, x0) -> None:
        scaled = self.precondition
        self.precondition = True
        super()._gains(grid, x0)
        self.precondition = scaled
        self.rowsum.copy_from(self.gain)
        if not scaled:
            self.gain.fill(1.0)
        # Σ g ΔV, Σ g² ΔV (3,) m³ per component: the 2 x 2 systems of _adjust_pass
        self._rowsum_moments = (np.asarray(kib.weighted_sum(self.rowsum, self.dV), dtype=float),
                                np.asarray(kib.weighted_product_sum(self.rowsum, self.rowsum,
                                                                    self.dV), dtype=float))

    def _adjust_pass(self, it: int, dt: float) -> None:
        """Correct this pass's forcing F in the free directions so that the momentum it carries
        is the balance's, both into the grid, Σ F ΔV, and into the velocity sampled back at the
        points, Σ g F ΔV (g: the row sums of I S, since Σ_q ΔV_q I[S[F]]_q = Σ_p g_p F_p ΔV_p):
        the first pass carries the balance's momentum M into the grid and, as a uniform
        forcing would, g1 M / V into the samples (g1 = Σ g ΔV); the later passes only reshape
        the velocity inside and carry nothing. Translation takes off a + b g per component
        (two unknowns, two sums); rotation its rigid part on the grid's angular momentum. Why
        the second sum: without it the forcing that reshapes the velocity inside changes the
        fluid momentum the body covers by Σ (g − 1) F ΔV, and the body's velocity and that
        momentum part (free-momentum drift 0.026 before). Why not all of M into the samples
        too (b ≈ 9 a in the first pass): a settling sphere then fell 5 % too fast, spinning.
        Two rounds (rotation, translation), since each perturbs the other's sums slightly."""
        centre, inertia = self._pass_frame
        c = ti.math.vec3(*centre)
        for _ in range(2):
            self._remove_spin(it, c, inertia)
            self._remove_translation(it)

    def _remove_spin(self, it: int, c, inertia: np.ndarray) -> None:
        f = self.free_rotation
        if not f.any():
            return
        moment = np.asarray(kib.weighted_moment(self.F, self.dV, self.X, c), dtype=float)
        if it == 0:
            moment = moment - self._target[1]
        spin = np.zeros(3)
        spin[f] = np.linalg.solve(inertia[np.ix_(f, f)], moment[f])
        kib.remove_rigid(self.F, self.Ftot, self.X, c, ti.math.vec3(0.0, 0.0, 0.0),
                         ti.math.vec3(*spin))

    def _remove_translation(self, it: int) -> None:
        net = np.asarray(kib.weighted_sum(self.F, self.dV), dtype=float)
        sampled = np.asarray(kib.weighted_product_sum(self.F, self.rowsum, self.dV),
                             dtype=float)
        g1, g2 = self._rowsum_moments
        V = self.volume
        if it == 0:
            # the balance's momentum as a uniform forcing: its sampled part is g1 / V of it
            net, sampled = net - self._target[0], sampled - self._target[0] * g1 / V
        det = V * g2 - g1 * g1
        ok = self.free_translation & (det > 1e-9 * V * g2)
        scale = np.where(ok, (V * sampled - g1 * net) / np.where(ok, det, 1.0), 0.0)
        shift = np.where(self.free_translation, (net - scale * g1) / V, 0.0)
        kib.remove_profile(self.F, self.Ftot, self.rowsum, ti.math.vec3(*shift),
                           ti.math.vec3(*scale))

    def _snapshot(self, t: float):
        return (float(t), self.position.copy(), self.orientation.copy(), self.velocity.copy(),
                self.angular_velocity.copy())

    # --- results -------------------------------------------------------------------------
    def momentum(self) -> np.ndarray:
        """The body's linear momentum ρp V U (3,) kg m/s (the deformation carries none)."""
        return self.density * self.volume * self.velocity

    def trajectory_arrays(self) -> dict[str, np.ndarray]:
        """The trajectory as arrays: time (N,) s, centre (N,3) m, orientation (N,4),
        velocity (N,3) m/s, angular_velocity (N,3) rad/s."""
        cols = list(zip(*self.trajectory))
        names = ("time", "centre", "orientation", "velocity", "angular_velocity")
        return {k: np.array(c) for k, c in zip(names, cols)}
