import numpy as np
import pytest
from tifish.forces.layer import layer_force, layer_total, rate


def test_layer_momentum_is_the_fluid_between_the_skin_and_the_surface(sequence):
    """A uniform stream U on the grid: the layer's momentum is ρ U times the volume between
    the offset skin and the skin (both meshes' own volumes, divergence theorem), to the
    taper's tilt that the in-plane offset neglects; its angular momentum about a point c is
    ρ (x̄_layer − c) × U V; the per-length values integrate back to the total."""
    import tifish
    from tifish.body.kinematics import BodyKinematics
    from tifish.body.skin import skin_mesh
    from tifish.flow.grid import Grid
    from tifish.forces.layer import LayerMomentum
    from tifish.forces.segments import trapezoid_weights

    tifish.init(arch="cpu", precision="f64", quiet=True)
    kin = BodyKinematics(sequence)
    h, d, rho = 4e-5, 6e-5, 1000.0
    t = float(kin.t_start) + 2e-3
    body = skin_mesh(kin, t, n_around=64, n_along=200)
    lo, hi = body.bounds[0] - 6 * h, body.bounds[1] + 6 * h
    shape = tuple(int(n) for n in np.ceil((hi - lo) / h))
    grid = Grid(shape, h, tuple(lo))
    U = np.array([0.1, -0.2, 0.05])
    grid.set_velocity(*[np.full(np.shape(grid.face_points(a))[:-1], U[a]) for a in range(3)])
    layer = LayerMomentum(kin, h, d, kin.s, rho, grid.dtype)
    per_length, angular = layer.sample([grid], t, np.zeros(3))
    outer = skin_mesh(kin, t, n_around=64, n_along=200, offset=d)
    volume = outer.volume - body.volume
    total = trapezoid_weights(kin.s) @ per_length
    np.testing.assert_allclose(total, rho * volume * U, rtol=0.01)
    centroid = (outer.center_mass * outer.volume - body.center_mass * body.volume) / volume
    np.testing.assert_allclose(angular, rho * volume * np.cross(centroid, U),
                               rtol=0.02, atol=1e-3 * np.abs(angular).max())


def test_rate_is_exact_for_quadratics_on_uneven_times():
    t = np.array([0.0, 0.1, 0.25, 0.3, 0.5])
    values = np.stack([3 * t ** 2 - t, -t ** 2 + 2], axis=1)
    expect = np.stack([6 * t - 1, -2 * t], axis=1)
    np.testing.assert_allclose(rate(t, values), expect, atol=1e-12)
    assert np.all(rate(t[:1], values[:1]) == 0)


def test_layer_force_differentiates_in_the_world_then_rotates():
    """Momentum (t², 0, 0) in the world with a head frame turning by θ = t: the head-frame
    load is −Rᵀ (2t, 0, 0), not the derivative of the head-frame components."""
    t = np.linspace(0.0, 1.0, 401)
    P = np.zeros((t.size, 1, 3))
    P[:, 0, 0] = t ** 2
    c, s = np.cos(t), np.sin(t)
    R = np.zeros((t.size, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    f = layer_force(t, P, R)
    np.testing.assert_allclose(f[:, 0, 0], -2 * t * c, atol=1e-9)
    np.testing.assert_allclose(f[:, 0, 1], 2 * t * s, atol=1e-9)


def test_layer_torque_is_the_moment_of_the_momentum_rates():
    """Point masses carried along x_i(t) (velocity ẋ_i): −Σ (x_i − c) × m_i ẍ_i about a moving
    c against `layer_total` from sampled P and L."""
    t = np.linspace(0.0, 0.2, 2001)
    m = np.array([1.0, 2.0, 0.5])
    x = np.stack([np.stack([np.cos(5 * t + k), np.sin(3 * t) * k, 0.1 * t * k], 1)
                  for k in range(3)], 1)                           # (T,3,3)
    v = np.gradient(x, t, axis=0, edge_order=2)
    a = np.stack([np.stack([-25 * np.cos(5 * t + k), -9 * np.sin(3 * t) * k, 0 * t], 1)
                  for k in range(3)], 1)
    c = np.stack([0.3 * t, 0.1 * np.sin(t), 0 * t], 1)
    cdot = np.stack([0.3 + 0 * t, 0.1 * np.cos(t), 0 * t], 1)
    P = (m[None, :, None] * v).sum(1)
    L = np.cross(x - c[:, None], m[None, :, None] * v).sum(1)
    force, torque = layer_total(t, P, L, cdot)
    inner = slice(5, -5)
    np.testing.assert_allclose(force[inner], -(m[None, :, None] * a).sum(1)[inner], atol=2e-3)
    expect = -np.cross(x - c[:, None], m[None, :, None] * a).sum(1)
    np.testing.assert_allclose(torque[inner], expect[inner], atol=2e-3)
