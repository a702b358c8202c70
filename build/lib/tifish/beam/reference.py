"""Head-frame description of a forward solution, for feeding the inverse model.

The forward integrator works in the world (inertial) frame. The head frame has its origin at the
snout node and its x axis along the snout tangent, angle φ (the segment angles extrapolated to
s = 0), Ω = φ̇, α = Ω̇ taken from the integrator's own rates. Head-frame kinematics follow
exactly from the world ones (x = x₀ + R r):

    r  = Rᵀ (x − x₀)
    ṙ  = Rᵀ (v − v₀) − Ω ẑ×r
    r̈  = Rᵀ (a − a₀) − 2 Ω ẑ×ṙ − α ẑ×r + Ω² r

with the backward-Euler accelerations a = (v − v_prev)/dt that the integrator's balances used,
so the inverse sees exactly the motion whose loads the integrator computed; what remains is the
difference between the integrator's finite differences in s and the inverse's splines.
"""
from __future__ import annotations

import numpy as np

from tifish.beam.equations import BeamFrames, cross_z
from tifish.beam.forward import ForwardSolution, node_angle, node_curvature


def head_frames(sol: ForwardSolution, steps: slice | np.ndarray = slice(None),
                stretch: bool = False) -> tuple[BeamFrames, dict]:
    """BeamFrames (stations = the integrator's nodes) for the saved steps ``steps``.

    stretch: pass the integrator's stretch λ (else λ = 1, as a measured, inextensible
    centreline would give). Returns the frames and a dict with the head angle ``phi`` (T,) rad,
    origin ``x0`` (T,2) m and the world velocities ``v`` (T,S,2) m/s.
    """
    b = sol.beam
    th_seg = sol.theta[steps]
    x, v, a = sol.x[steps], sol.v[steps], sol.a[steps]
    th = node_angle(th_seg)
    phi = th[:, 0]
    Om = node_angle(sol.omega[steps])[:, 0]
    al = node_angle(sol.alpha[steps])[:, 0]
    c, s = np.cos(phi), np.sin(phi)
    Rt = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], -2)   # (T,2,2) = Rᵀ
    rot = lambda w: np.einsum("tij,tsj->tsi", Rt, w)
    r = rot(x - x[:, :1])
    rdot = rot(v - v[:, :1]) - Om[:, None, None] * cross_z(r)
    rddot = (rot(a - a[:, :1]) - 2 * Om[:, None, None] * cross_z(rdot)
             - al[:, None, None] * cross_z(r) + Om[:, None, None] ** 2 * r)
    theta = th - phi[:, None]
    thetaddot = node_angle(sol.alpha[steps]) - al[:, None]
    a0 = np.einsum("tij,tj->ti", Rt, a[:, 0])
    lam = None
    if stretch:
        seg = np.linalg.norm(np.diff(x, axis=1), axis=-1) / b.h
        lam = node_angle(seg)
    fr = BeamFrames(s=sol.s_node, length=b.length, mu=b.mu(sol.s_node), j=b.j(sol.s_node),
                    r=r, rdot=rdot, rddot=rddot, theta=theta, thetaddot=thetaddot, a0=a0,
                    omega=Om, alpha=al, force=rot(sol.fluid[steps]),
                    moment=np.zeros(theta.shape), kappa=node_curvature(b, th_seg), stretch=lam)
    return fr, {"phi": phi, "x0": x[:, 0], "v": v}
