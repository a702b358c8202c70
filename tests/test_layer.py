import numpy as np
import pytest
from scipy.integrate import quad

from tifish.forces.layer import (ellipse_perimeter, face_momentum, layer_force, layer_total,
                                 rate, volume_factor)


@pytest.mark.parametrize("a,b,rel", [(1.0, 1.0, 1e-12), (2e-4, 3e-4, 1e-9), (1.0, 0.2, 1e-6),
                                     (1.0, 0.05, 6e-5), (1.0, 0.0, 4.1e-4)])
def test_ellipse_perimeter_against_quadrature(a, b, rel):
    exact = 4 * quad(lambda t: np.hypot(a * np.sin(t), b * np.cos(t)), 0, np.pi / 2,
                     epsabs=0, epsrel=1e-13, limit=200)[0]
    assert ellipse_perimeter(a, b) == pytest.approx(exact, rel=rel)


def test_volume_factor_against_an_offset_polygon():
    """λ against the offset curve of a finely sampled ellipse: its area (shoelace) less the
    ellipse's, over d times its perimeter."""
    class Shape:
        def width_at(self, s):
            return np.full(np.shape(s), 4e-4)

        def height_at(self, s):
            return np.full(np.shape(s), 1e-4)

    a, b, d = 2e-4, 5e-5, 4e-5
    t = np.linspace(0, 2 * np.pi, 200001)[:-1]
    x, y = a * np.cos(t), b * np.sin(t)
    n = np.stack([b * np.cos(t), a * np.sin(t)])
    n /= np.linalg.norm(n, axis=0)
    X, Y = x + d * n[0], y + d * n[1]
    area = 0.5 * abs(np.sum(X * np.roll(Y, -1) - np.roll(X, -1) * Y))
    perimeter = np.sum(np.hypot(np.roll(X, -1) - X, np.roll(Y, -1) - Y))
    brute = (area - np.pi * a * b) / (d * perimeter)
    assert volume_factor(Shape(), np.array([0.0]), d)[0] == pytest.approx(brute, rel=1e-6)


def test_layer_volume_matches_the_mesh_volumes(sequence):
    """Σ d A λ over the offset skin's faces = the volume between the offset skin and the skin
    (divergence theorem on both meshes), to the taper's tilt that the offset neglects."""
    from tifish.body.kinematics import BodyKinematics
    from tifish.body.skin import skin_mesh
    from tifish.forces.offset import OffsetSkin

    kin = BodyKinematics(sequence)
    h, d = 2e-5, 3e-5
    skin = OffsetSkin(kin, h, offset=d)
    t = float(kin.t_start) + 2e-3
    surface = skin.surface(t)
    lam = volume_factor(kin.morphology, skin.station, d)
    u = np.tile([0.1, -0.2, 0.05], (surface.n_faces, 1))
    total = face_momentum(surface.areas, lam, u, u, d, 1000.0).sum(0)
    body = skin_mesh(kin, t, n_around=skin.n_around, n_along=skin.n_along).volume
    layer = surface.enclosed_volume() - body
    np.testing.assert_allclose(total, 1000.0 * layer * u[0], rtol=0.02)
    # and without λ (the offset surface's area times d) it would be visibly larger
    assert np.sum(d * surface.areas) > 1.05 * layer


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
