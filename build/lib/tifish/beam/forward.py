"""Forward dynamics of a planar Hookean beam: reference data for the inverse model.

Staggered grid on the reference arc length, K segments of length h = ℓ/K:
- nodes i = 0..K: position x, velocity v, bending moment M;
- segment midpoints i+½: tangent angle θ, angular velocity ω, normal force N, shear force Q.

Equations at the new time level (backward Euler), per node:
    x − x_old = dt v                                         (temporal)
    m_i (v − v_old)/dt = F_{i+½} − F_{i−½} + w_i f_i + P_i   (force balance, F = N t + Q n)
    M = Y I κ + M_muscle + η Y I (κ − κ_old)/dt              (constitutive; 0 at a free end)
and per segment:
    θ − θ_old = dt ω                                         (temporal)
    J (ω − ω_old)/dt = M_{i+1} − M_i + h λ Q                 (moment balance)
    (x_{i+1} − x_i)/h · n = 0,  N = Y A (λ − 1), λ = (x_{i+1} − x_i)/h · t   (constitutive)
with w_i = h (h/2 at the ends) the node's share of length, m_i = μ w_i, J = j h, κ at interior
nodes (θ_{i+½} − θ_{i−½})/h, P a point force at the tail. A clamped head replaces the node-0
temporal and balance equations by x = x_clamp, v = 0 and uses κ = (θ_½ − θ_clamp)/(h/2).

Unknowns and equations are scaled (x by ℓ, v by ℓ/dt, ω by 1/dt, forces by F_c, moments by
F_c ℓ) so that Newton-Raphson works on O(1) numbers. The Jacobian is a finite-difference
Jacobian with the known sparsity pattern, evaluated column-group-wise (columns grouped by
scipy's ``group_columns``): 19 residual evaluations instead of one per unknown. ``jacobian="dense"`` keeps the plain one-sided dense finite-difference Jacobian of the
paper as a baseline.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.optimize._numdiff import approx_derivative, group_columns
from scipy.sparse.linalg import splu

from tifish.beam.loads import ResistiveForce

NV = 9  # unknowns per (node, segment) block: x, y, vx, vy, M | θ, ω, N, Q


@dataclass
class HookeanBeam:
    """A planar Hookean beam and its loads.

    length m; n_segments K; mu, j, YA, YI: callables of s (m) giving kg/m, kg m, N, N m².
    clamped: clamp the head (s = 0) at position (0, 0) with angle clamp_angle (rad).
    muscle: M_muscle(s, t) -> (len(s),) N m, or None.  damping: Kelvin-Voigt time η (s) on
    bending.  distributed: f(t, s) -> (len(s), 2) N/m.  tip: P(t) -> (2,) N at s = ℓ.
    fluid: resistive-force load on the node velocities.  force_scale: F_c (N) for scaling;
    default max Y I / ℓ².
    """

    length: float
    n_segments: int
    mu: Callable
    j: Callable
    YA: Callable
    YI: Callable
    clamped: bool = False
    clamp_angle: float = 0.0
    muscle: Callable | None = None
    damping: float = 0.0
    distributed: Callable | None = None
    tip: Callable | None = None
    fluid: ResistiveForce | None = None
    force_scale: float | None = None

    def __post_init__(self) -> None:
        K = self.n_segments
        self.h = self.length / K
        self.s_node = np.linspace(0.0, self.length, K + 1)
        self.s_seg = (np.arange(K) + 0.5) * self.h
        w = np.full(K + 1, self.h)
        w[0] = w[-1] = 0.5 * self.h
        self.w = w
        self.m_node = np.asarray(self.mu(self.s_node)) * w
        self.J_seg = np.asarray(self.j(self.s_seg)) * self.h
        self.YA_seg = np.asarray(self.YA(self.s_seg))
        self.YI_node = np.asarray(self.YI(self.s_node))
        if self.force_scale is None:
            self.force_scale = float(np.max(self.YI_node)) / self.length**2


@dataclass
class BeamState:
    """Beam state at one time: x (K+1,2) m, v (K+1,2) m/s, M (K+1,) N m, theta, omega (K,)
    rad, rad/s, N, Q (K,) N."""

    x: np.ndarray
    v: np.ndarray
    M: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    N: np.ndarray
    Q: np.ndarray

    @classmethod
    def straight(cls, beam: HookeanBeam, angle: float = 0.0) -> "BeamState":
        K = beam.n_segments
        d = np.array([np.cos(angle), np.sin(angle)])
        return cls(x=beam.s_node[:, None] * d[None, :], v=np.zeros((K + 1, 2)),
                   M=np.zeros(K + 1), theta=np.full(K, angle), omega=np.zeros(K),
                   N=np.zeros(K), Q=np.zeros(K))


def node_angle(theta_seg: np.ndarray) -> np.ndarray:
    """Tangent angle at the nodes (..., K+1) from segment angles (..., K): neighbour mean
    inside, linear extrapolation at the ends."""
    mid = 0.5 * (theta_seg[..., 1:] + theta_seg[..., :-1])
    first = 1.5 * theta_seg[..., :1] - 0.5 * theta_seg[..., 1:2]
    last = 1.5 * theta_seg[..., -1:] - 0.5 * theta_seg[..., -2:-1]
    return np.concatenate([first, mid, last], axis=-1)


def node_curvature(beam: HookeanBeam, theta_seg: np.ndarray) -> np.ndarray:
    """κ at the nodes (..., K+1): central differences inside; at a clamped head the one-sided
    value against the clamp angle; at free ends linear extrapolation."""
    h = beam.h
    inner = np.diff(theta_seg, axis=-1) / h
    if beam.clamped:
        first = (theta_seg[..., :1] - beam.clamp_angle) / (0.5 * h)
    else:
        first = 1.5 * inner[..., :1] - 0.5 * inner[..., 1:2]
    last = 1.5 * inner[..., -1:] - 0.5 * inner[..., -2:-1]
    return np.concatenate([first, inner, last], axis=-1)


class _Stepper:
    """Scaled residual of one backward-Euler step and its Newton solve."""

    def __init__(self, beam: HookeanBeam, dt: float, jacobian: str = "sparse"):
        self.b = beam
        self.dt = dt
        self.jacobian = jacobian
        K = beam.n_segments
        self.n = NV * K + 5
        self.scales = self._scales()
        if jacobian == "sparse":
            self.pattern = self._pattern()
            self.groups = group_columns(self.pattern)
            coo = self.pattern.tocoo()
            self._rows, self._cols = coo.row, coo.col
            self._n_groups = int(self.groups.max()) + 1

    # --- packing -------------------------------------------------------------------------
    def _scales(self) -> np.ndarray:
        b, dt = self.b, self.dt
        L, F = b.length, b.force_scale
        blk = np.array([L, L, L / dt, L / dt, F * L, 1.0, 1.0 / dt, F, F])
        return np.concatenate([np.tile(blk, b.n_segments), blk[:5]])

    def pack(self, st: BeamState) -> np.ndarray:
        K = self.b.n_segments
        z = np.empty(self.n)
        blocks = z[:NV * K].reshape(K, NV)
        blocks[:, 0:2] = st.x[:K]
        blocks[:, 2:4] = st.v[:K]
        blocks[:, 4] = st.M[:K]
        blocks[:, 5] = st.theta
        blocks[:, 6] = st.omega
        blocks[:, 7] = st.N
        blocks[:, 8] = st.Q
        z[NV * K:] = np.concatenate([st.x[K], st.v[K], [st.M[K]]])
        return z / self.scales

    def unpack(self, z: np.ndarray) -> BeamState:
        K = self.b.n_segments
        z = z * self.scales
        blocks = z[:NV * K].reshape(K, NV)
        tail = z[NV * K:]
        node = np.vstack([blocks[:, :5], tail[None, :]])
        return BeamState(x=node[:, 0:2].copy(), v=node[:, 2:4].copy(), M=node[:, 4].copy(),
                         theta=blocks[:, 5].copy(), omega=blocks[:, 6].copy(),
                         N=blocks[:, 7].copy(), Q=blocks[:, 8].copy())

    def _pattern(self) -> sp.csr_matrix:
        # Equations of a node touch the node and its two segments; equations of a segment
        # touch the segment and its two nodes; the end nodes' extrapolated tangent also
        # touches the second segment from the end.
        K = self.b.n_segments
        nb = 2 * K + 1                        # block 2i: node i, block 2i+1: segment i+½
        size = np.array([5 if k % 2 == 0 else 4 for k in range(nb)])
        start = np.concatenate([[0], np.cumsum(size)])
        A = np.zeros((nb, nb), dtype=bool)
        for k in range(nb):
            A[k, max(0, k - 1):min(nb, k + 2)] = True
        A[0, min(3, nb - 1)] = True
        A[nb - 1, max(nb - 4, 0)] = True
        rows, cols = [], []
        for r_, c_ in zip(*np.nonzero(A)):
            rr, cc = np.meshgrid(np.arange(start[r_], start[r_ + 1]),
                                 np.arange(start[c_], start[c_ + 1]), indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        return sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(self.n, self.n))

    # --- residual ------------------------------------------------------------------------
    def residual(self, z: np.ndarray, old: BeamState, t: float) -> np.ndarray:
        b, dt, h = self.b, self.dt, self.b.h
        K = b.n_segments
        st = self.unpack(z)
        F_c, L = b.force_scale, b.length
        th = st.theta
        c, s = np.cos(th), np.sin(th)
        tv = np.stack([c, s], -1)
        nv = np.stack([-s, c], -1)
        F = st.N[:, None] * tv + st.Q[:, None] * nv                      # (K,2)
        Fpad = np.vstack([np.zeros((1, 2)), F, np.zeros((1, 2))])
        load = np.zeros((K + 1, 2))
        if b.distributed is not None:
            load += b.w[:, None] * b.distributed(t, b.s_node)
        if b.fluid is not None:
            load += b.w[:, None] * b.fluid(st.v, node_angle(th))
        if b.tip is not None:
            load[K] += b.tip(t)
        r_x = (st.x - old.x - dt * st.v) / L
        r_v = (b.m_node[:, None] * (st.v - old.v) / dt - (Fpad[1:] - Fpad[:-1]) - load) / F_c
        if b.clamped:
            r_x[0] = st.x[0] / L
            r_v[0] = st.v[0] * dt / L
        kap = node_curvature(b, th)
        kap_old = node_curvature(b, old.theta)
        Mc = b.YI_node * (kap + b.damping * (kap - kap_old) / dt)
        if b.muscle is not None:
            Mc = Mc + b.muscle(b.s_node, t)
        r_M = (st.M - Mc) / (F_c * L)
        if not b.clamped:
            r_M[0] = st.M[0] / (F_c * L)
        r_M[K] = st.M[K] / (F_c * L)
        dx = np.diff(st.x, axis=0) / h
        lam = np.einsum("ik,ik->i", dx, tv)
        r_th = (th - old.theta - dt * st.omega)
        r_om = (b.J_seg * (st.omega - old.omega) / dt - np.diff(st.M) - h * lam * st.Q) / (F_c * L)
        r_sh = np.einsum("ik,ik->i", dx, nv)
        r_N = (st.N - b.YA_seg * (lam - 1.0)) / F_c
        out = np.empty(self.n)
        blocks = out[:NV * K].reshape(K, NV)
        blocks[:, 0:2] = r_x[:K]
        blocks[:, 2:4] = r_v[:K]
        blocks[:, 4] = r_M[:K]
        blocks[:, 5] = r_th
        blocks[:, 6] = r_om
        blocks[:, 7] = r_sh
        blocks[:, 8] = r_N
        out[NV * K:] = np.concatenate([r_x[K], r_v[K], [r_M[K]]])
        return out

    def sparse_jacobian(self, fun, z: np.ndarray, f0: np.ndarray) -> sp.csc_matrix:
        """One-sided finite differences, one residual evaluation per column group: every
        column of a group is perturbed at once (no two share a row, so their effects
        separate), then each pattern entry is read from its column's group."""
        h = np.sqrt(np.finfo(float).eps) * np.maximum(1.0, np.abs(z))
        D = np.empty((self._n_groups, self.n))
        for g in range(self._n_groups):
            dz = np.where(self.groups == g, h, 0.0)
            D[g] = fun(z + dz) - f0
        data = D[self.groups[self._cols], self._rows] / h[self._cols]
        return sp.csc_matrix((data, (self._rows, self._cols)), shape=(self.n, self.n))

    def step(self, old: BeamState, t: float, tol: float = 1e-9, max_iter: int = 25
             ) -> tuple[BeamState, int]:
        """Solve one step to time t from ``old``; returns the new state and Newton iterations."""
        z = self.pack(old)
        fun = lambda z_: self.residual(z_, old, t)
        r = fun(z)
        for it in range(1, max_iter + 1):
            if self.jacobian == "sparse":
                dz = splu(self.sparse_jacobian(fun, z, r)).solve(-r)
            else:
                J = approx_derivative(fun, z, method="2-point", f0=r)
                dz = np.linalg.solve(J, -r)
            z = z + dz
            r = fun(z)
            if np.max(np.abs(r)) < tol or np.max(np.abs(dz)) < 1e-12:
                return self.unpack(z), it
        raise RuntimeError(f"Newton did not converge at t = {t:.6g} s "
                           f"(max scaled residual {np.max(np.abs(r)):.3g})")


@dataclass
class ForwardSolution:
    """Saved steps of a forward run. time (T,) s; s_node (K+1,), s_seg (K,) m; x, v (T,K+1,2)
    world positions and velocities; a (T,K+1,2) backward-Euler accelerations (v − v_prev)/dt;
    theta, omega, alpha (T,K) segment angle, its rate and backward-Euler acceleration; N, Q
    (T,K) N at segments; M (T,K+1) N m at nodes; fluid (T,K+1,2) N/m fluid load at nodes;
    iterations (T,) Newton iterations of each saved step."""

    beam: HookeanBeam
    dt: float
    time: np.ndarray
    s_node: np.ndarray
    s_seg: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    N: np.ndarray
    Q: np.ndarray
    M: np.ndarray
    fluid: np.ndarray
    iterations: np.ndarray = field(default_factory=lambda: np.zeros(0))


def integrate(beam: HookeanBeam, t_end: float, dt: float, save_every: int = 1,
              initial: BeamState | None = None, jacobian: str = "sparse",
              tol: float = 1e-9, save_from: float = 0.0) -> ForwardSolution:
    """Backward-Euler integration of ``beam`` from t = 0 to ``t_end`` (s) with step ``dt`` (s).

    Saves every ``save_every``-th step at times ≥ ``save_from``. jacobian: "sparse" (grouped
    finite differences on the sparsity pattern) or "dense" (the one-sided dense baseline).
    """
    stepper = _Stepper(beam, dt, jacobian)
    st = initial or BeamState.straight(beam)
    n_steps = int(round(t_end / dt))
    keep: dict[str, list] = {k: [] for k in
                             ("time", "x", "v", "a", "theta", "omega", "alpha", "N", "Q", "M",
                              "fluid", "it")}
    for n in range(1, n_steps + 1):
        t = n * dt
        new, it = stepper.step(st, t, tol=tol)
        if n % save_every == 0 and t >= save_from - 1e-12:
            keep["time"].append(t)
            keep["x"].append(new.x)
            keep["v"].append(new.v)
            keep["a"].append((new.v - st.v) / dt)
            keep["theta"].append(new.theta)
            keep["omega"].append(new.omega)
            keep["alpha"].append((new.omega - st.omega) / dt)
            keep["N"].append(new.N)
            keep["Q"].append(new.Q)
            keep["M"].append(new.M)
            keep["fluid"].append(beam.fluid(new.v, node_angle(new.theta)) if beam.fluid
                                 else np.zeros_like(new.v))
            keep["it"].append(it)
        st = new
    arr = {k: np.array(v) for k, v in keep.items()}
    return ForwardSolution(beam=beam, dt=dt, time=arr["time"], s_node=beam.s_node,
                           s_seg=beam.s_seg, x=arr["x"], v=arr["v"], a=arr["a"],
                           theta=arr["theta"], omega=arr["omega"], alpha=arr["alpha"],
                           N=arr["N"], Q=arr["Q"], M=arr["M"], fluid=arr["fluid"],
                           iterations=arr["it"])


def final_state(sol: ForwardSolution) -> BeamState:
    """The last saved state (to continue a run)."""
    return BeamState(x=sol.x[-1], v=sol.v[-1], M=sol.M[-1], theta=sol.theta[-1],
                     omega=sol.omega[-1], N=sol.N[-1], Q=sol.Q[-1])
