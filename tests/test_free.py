"""Tests of tifish.body.free: the ConstraintIB free-body coupling."""
import numpy as np
import pytest

import tifish
from tifish.body.free import ALL_SIX, FreeBody, inertia_tensor, rigid_shape, rotation_quaternion
from tifish.body.sphere import sphere_cloud


def test_inertia_of_a_sphere_cloud_is_two_fifths_v_r_squared():
    pos, vol = sphere_cloud(0.5, 0.05)
    inertia = inertia_tensor(pos, vol)
    exact = 0.4 * (4.0 / 3.0 * np.pi * 0.5 ** 3) * 0.25    # (2/5) V R², volume-weighted
    assert np.allclose(np.diag(inertia), exact, rtol=0.01)
    assert np.max(np.abs(inertia - np.diag(np.diag(inertia)))) < 1e-3 * exact


def test_rotation_quaternion_turns_x_into_y_by_a_quarter_turn_about_z():
    from tifish.body.centreline import quat_to_matrix

    R = quat_to_matrix(rotation_quaternion([0.0, 0.0, 0.5 * np.pi]))
    assert np.allclose(R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-12)


def _sphere_in_a_box(ratio: float, gravity=(0.0, 0.0, -1.0), centre=(0.0, 0.0, 0.0)):
    """A free sphere (D = 1 m, D/h = 6; gravity m/s²) at ``centre`` in a closed box of 40 x 40
    x 64 cells (6.7 D x 6.7 D x 10.7 D: the grid of the settling-sphere quick case, so the two
    share their compiled kernels) of nearly inviscid fluid at rest (ρf = 1): (solver, body)."""
    tifish.init(arch="cpu", quiet=True)
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import RETRACTION
    from tifish.flow.solver import FlowSolver

    h = 1.0 / 6.0
    shape = (40, 40, 64)
    origin = tuple(-0.5 * n * h for n in shape)
    solver = FlowSolver(Grid(shape, h, origin), 1.0, 1e-3, Boundary.closed_box(), tolerance=1e-6)
    pos, vol = sphere_cloud(0.5, 0.75 * h, retraction=RETRACTION * h)
    body = FreeBody(rigid_shape(pos), vol, 0.0, centre, (1.0, 0.0, 0.0, 0.0), ratio,
                    gravity=gravity, translation=ALL_SIX[0], rotation=ALL_SIX[1])
    solver.forcings.append(body)
    return solver, body


def _released_sphere(ratio: float, steps: int, dt: float = 0.01):
    """A sphere of `_sphere_in_a_box` released from rest: (times, vertical velocities, body)."""
    solver, body = _sphere_in_a_box(ratio)
    t, w = [], []
    for _ in range(steps):
        solver.step(dt)
        t.append(solver.time)
        w.append(body.velocity[2])
    return np.array(t), np.array(w), body


@pytest.mark.xfail(strict=True, reason="known shortfall: the mean start-up acceleration is 0.318 "
                   "at D/h 6 (0.343 at D/h 9) against 0.400: an effective added-mass coefficient "
                   "of 1.14 (0.92) instead of 0.5, the excess falling about as h: the diffuse "
                   "interface (a prescribed sphere accelerated on these grids: 1.32, 1.02)")
def test_a_heavy_sphere_starts_with_the_added_mass_acceleration():
    """Potential flow: a sphere released from rest accelerates at (ρ − 1)/(ρ + ½) g (added
    mass ½ ρf V). Over the first 0.1 s at ν = 1e-3 the steady drag is negligible, the Basset
    history force takes about 4 % (6 R² √(πρµ) 2a√t against (ρ + ½) V a), and the walls 3.3 D
    away raise the added mass by about a per cent: the mean acceleration may lie up to 8 %
    below; without the added mass it would be (ρ − 1)/ρ, 25 % above."""
    ratio = 2.0
    t, w, body = _released_sphere(ratio, 10)
    accel = -w[-1] / t[-1]
    expected = (ratio - 1.0) / (ratio + 0.5)
    assert accel == pytest.approx(expected, rel=0.08)
    assert np.max(np.abs(body.angular_velocity)) < 1e-3 * abs(w[-1])
    assert np.abs(body.velocity[:2]).max() < 1e-3 * abs(w[-1])


def test_a_neutrally_buoyant_sphere_stays_at_rest_under_gravity():
    t, w, body = _released_sphere(1.0, 3)
    assert np.max(np.abs(w)) < 1e-9
    assert np.allclose(body.position, 0.0, atol=1e-12)


def test_at_density_ratio_one_the_forcing_leaves_the_sampled_fluid_momentum_at_the_bodys():
    """ConstraintIB at ratio 1: the body's momentum is the fluid momentum its points sample,
    Σ_p I[u]_p ΔV_p. The forcing must keep that identity while it reshapes a non-uniform
    flow inside the body (here a jet narrower than the sphere, fast at the centre, slow at the
    skin, where the row sums g of interpolate-spread are small): measured after the forcing
    hook, before the projection, it holds to rounding (a uniform correction of the passes,
    which keeps only the grid's momentum Σ F ΔV, left 20 % here)."""
    from tifish.kernels import ib as kib

    solver, body = _sphere_in_a_box(1.0, gravity=(0.0, 0.0, 0.0), centre=(0.03, -0.02, 0.01))
    g = solver.grid
    for comp, f in enumerate((g.u, g.v, g.w)):
        off = np.full(3, 0.5)
        off[comp] = 0.0
        x, y, z = np.meshgrid(*[g.origin[a] + (np.arange(n) + off[a]) * g.h
                                for a, n in enumerate(g.face_shape(comp))], indexing="ij")
        bump = np.exp(-(x * x + y * y + z * z) / 0.3 ** 2)
        f.from_numpy(((1.0, 0.5, 0.0)[comp] * bump).astype(f.to_numpy().dtype))
    solver.make_divergence_free()
    solver.predict(0.01)
    body.apply(solver, 0.01)
    body.slip_now(solver)
    sampled = np.asarray(kib.weighted_sum(body.Ui, body.dV), dtype=float)
    momentum = body.volume * body.velocity
    assert np.linalg.norm(momentum) > 1e-3 * body.volume   # the flow does move the body
    assert np.allclose(sampled, momentum, rtol=0, atol=1e-9 * np.linalg.norm(momentum))
