"""Point cloud: inside the body, follows it (velocity = d/dt position), covers every grid cell."""
import numpy as np
import pytest
from scipy.spatial import cKDTree

from tifish.body.cloud import (BCC_COVERING, LATTICE, BodyCloud, bcc_voronoi_vertices,
                               ellipse_closest, world_positions)
from tifish.body.kinematics import BodyKinematics
from tifish.body.skin import body_coordinates
from tifish.synth.steady import steady_swimmer
from tifish.validate.kinematics import body_samples, covering_radius, empty_cells

# Frames of the two-beat swimmer, among them strongly bent ones (tail curvature near its peak).
TIMES = (0.0, 0.0173, 0.0213, 0.0311, 0.0364)


@pytest.fixture(scope="module")
def kin():
    return BodyKinematics(steady_swimmer(cycles=2))


@pytest.fixture(scope="module")
def cloud(kin):
    return BodyCloud(kin, 4e-5)


@pytest.fixture(scope="module")
def cloud25(kin):
    return BodyCloud(kin, 2.5e-5)


def test_points_inside_body_at_any_time(kin, cloud):
    for t in (0.0, 0.0173, 0.0311):
        b = body_coordinates(kin, t, cloud.positions(t))
        a = 0.5 * kin.morphology.width_at(np.clip(b[:, 0], 0, kin.length))
        h = 0.5 * kin.morphology.height_at(np.clip(b[:, 0], 0, kin.length))
        np.testing.assert_allclose(b[:, 0], cloud.station, atol=1e-12 * kin.length)
        assert np.all((b[:, 1] / a) ** 2 + (b[:, 2] / h) ** 2 <= 1 + 1e-8)  # skin points: rounding


def test_world_positions_inverts_body_coordinates(kin):
    rng = np.random.default_rng(3)
    s, eta, zeta = body_samples(kin, 2000, rng)
    b = body_coordinates(kin, 0.0213, world_positions(kin, 0.0213, s, eta, zeta))
    np.testing.assert_allclose(b, np.stack([s, eta, zeta], -1), atol=1e-12 * kin.length)


def test_velocity_is_time_derivative_of_position(kin, cloud):
    t, dt = 0.0211, 1e-7
    fd = (cloud.positions(t + dt) - cloud.positions(t - dt)) / (2 * dt)
    v = cloud.velocities(t)
    assert np.max(np.abs(fd - v)) / np.max(np.abs(v)) < 1e-6


def test_centreline_points_match_kinematics(kin, cloud):
    t = 0.0277
    on_axis = (cloud.lateral == 0) & (cloud.dorsal == 0)
    snout = on_axis & (cloud.station == 0)
    assert snout.any()  # lattice plane u = 0 holds the point (0, 0)
    X = kin.centreline_world(t)
    np.testing.assert_allclose(cloud.positions(t)[snout][0], X[0], atol=1e-12)
    np.testing.assert_allclose(cloud.velocities(t)[snout][0], kin.centreline_world(t, 1)[0],
                               rtol=1e-9)


def test_voronoi_vertices_are_bcc_deep_holes():
    """Brute force over the lattice: each vertex is equidistant (√(5/12) nn) from the origin
    and its nearest other lattice points, and no lattice point is closer."""
    nn = 1.0
    A = 2 * nn / np.sqrt(3)
    g = np.arange(-3, 4)
    sc = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) * A
    lattice = np.concatenate([sc, sc + A / 2])
    v = bcc_voronoi_vertices(nn)
    assert v.shape == (24, 3) and len(np.unique(np.round(v, 12), axis=0)) == 24
    d = np.linalg.norm(v[:, None, :] - lattice[None], axis=2)
    np.testing.assert_allclose(d.min(1), BCC_COVERING * nn, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), BCC_COVERING * nn, rtol=1e-12)
    assert np.all(np.sum(np.isclose(d, d.min(1, keepdims=True), rtol=1e-9), axis=1) >= 4)


def test_ellipse_closest_matches_dense_search():
    rng = np.random.default_rng(1)
    a, b = rng.uniform(0.2, 3, 60), rng.uniform(0.2, 3, 60)
    ang = rng.uniform(0, 2 * np.pi, 60)
    rad = rng.uniform(1.01, 2.5, 60)
    x, y = rad * a * np.cos(ang), rad * b * np.sin(ang)  # points outside
    px, py = ellipse_closest(x, y, a, b)
    np.testing.assert_allclose((px / a) ** 2 + (py / b) ** 2, 1.0, atol=1e-12)
    phi = np.linspace(0, 2 * np.pi, 60001)
    dense = np.min(np.hypot(x[:, None] - a[:, None] * np.cos(phi), y[:, None] - b[:, None]
                            * np.sin(phi)), axis=1)
    got = np.hypot(x - px, y - py)
    assert np.all(got <= dense * (1 + 1e-12))  # no sample of the ellipse is closer
    assert np.all(got >= dense - 1e-6)  # the dense search's own resolution (arc step ≤ 3e-4)


@pytest.mark.parametrize("which", ["cloud", "cloud25"])
def test_covering_radius_brute_force(kin, which, request):
    """Every point of the body lies within the BCC covering radius √(5/12)·1.03 d = 0.665 d of
    a cloud point (bent frames included), below the 2/3 d that puts a point in every cell of
    side d/0.75 whatever its alignment and orientation."""
    cl = request.getfixturevalue(which)
    assert cl.covering_radius == pytest.approx(BCC_COVERING * LATTICE * cl.spacing)
    assert cl.covering_radius < cl.spacing / 1.5
    rng = np.random.default_rng(7)
    worst = max(covering_radius(cl, t, n=100_000, rng=rng) for t in TIMES[1:4])
    # measured 0.658 d (40 µm), 0.661 d (25 µm); the bound itself is 0.665 d
    assert worst <= 1.002 * cl.covering_radius
    assert worst > 0.95 * cl.covering_radius  # the brute force reaches the deep holes


@pytest.mark.parametrize("t", [0.0, 0.0213, 0.0364])
def test_every_cell_holds_a_point(kin, cloud, t):
    rng = np.random.default_rng(5)
    cell = cloud.spacing / 0.75
    for _ in range(2):
        assert empty_cells(cloud, t, cell, rng.random(3) * cell) == 0


def test_interior_is_bcc_and_count(kin, cloud25):
    """Deep inside (≥ 1.5 d from the skin) the nearest neighbour is at the lattice distance
    1.03 d (to the plane spacing's rounding, < 0.5 %); the count stays near the BCC density
    1.30 / (1.03 d)³ ≈ 1.19 / d³ plus the skin layer."""
    cl = cloud25
    d = cl.spacing
    P = cl.positions(0.0)
    nn = cKDTree(P).query(P, k=2)[0][:, 1]
    a = 0.5 * kin.morphology.width_at(cl.station)
    b = 0.5 * kin.morphology.height_at(cl.station)
    depth = (1 - np.hypot(cl.lateral / a, cl.dorsal / b)) * np.minimum(a, b)
    deep = (depth > 1.5 * d) & (cl.station < 0.25 * kin.length)  # head: no bending stretch
    assert deep.sum() > 1000
    np.testing.assert_allclose(nn[deep], LATTICE * d, rtol=5e-3)
    # mean over all points: 0.907 d measured (skin layer ≈ 0.8 d, interior 1.03 d)
    assert 0.88 <= nn.mean() / d <= 0.95
    volume = kin.mass / kin.morphology.density
    assert 1.2 < len(cl) * d ** 3 / volume < 1.8


def test_paper_spacing_mean_and_cells():
    """The paper's spacing, 0.75 × 15.1 µm, one frame: mean nearest-neighbour distance within
    5 % of the request (measured 0.964) and no empty cell."""
    kin = BodyKinematics(steady_swimmer())
    cl = BodyCloud(kin, 0.75 * 15.1e-6)
    t = 0.0213
    P = cl.positions(t)
    nn = cKDTree(P).query(P, k=2)[0][:, 1]
    assert abs(nn.mean() / cl.spacing - 1) <= 0.05
    rng = np.random.default_rng(6)
    cell = cl.spacing / 0.75
    assert empty_cells(cl, t, cell, rng.random(3) * cell) == 0


@pytest.mark.slow
def test_paper_spacing_cloud_frames():
    """The paper's spacing on 13 frames, 2 grid offsets each: spacing and cells."""
    kin = BodyKinematics(steady_swimmer())
    cl = BodyCloud(kin, 0.75 * 15.1e-6)
    rng = np.random.default_rng(6)
    cell = cl.spacing / 0.75
    for t in kin.time[::10]:
        P = cl.positions(t)
        nn = cKDTree(P).query(P, k=2)[0][:, 1]
        assert abs(nn.mean() / cl.spacing - 1) <= 0.05
        for _ in range(2):
            assert empty_cells(cl, t, cell, rng.random(3) * cell) == 0
        assert covering_radius(cl, t, rng=rng) <= 1.002 * cl.covering_radius


def test_inset_cloud_lies_in_the_shrunk_body_and_keeps_velocities(kin):
    """inset d: every point at least d inside the skin (brute force: distance to the section's
    ellipse, and past the snout), velocities still d/dt of positions, same point count."""
    d = 3e-5
    full, cl = BodyCloud(kin, 4e-5), BodyCloud(kin, 4e-5, inset=d)
    assert len(cl) == len(full)
    m = kin.morphology
    a, b = 0.5 * m.width_at(cl.station), 0.5 * m.height_at(cl.station)
    assert cl.station.min() >= d - 1e-15
    inner = (a > d) & (b > d)
    ell = ((cl.lateral[inner] / (a[inner] - d)) ** 2 + (cl.dorsal[inner] / (b[inner] - d)) ** 2)
    assert ell.max() <= 1 + 1e-9
    # depth below the true skin, brute force over a dense ellipse (the ellipse of semi-axes
    # a − d, b − d is not the exact inner parallel curve: between the axes of the flat, finned
    # sections it comes closer than d: 0.74 d at the least, measured)
    phi = np.linspace(0, 2 * np.pi, 4001)
    for i in np.flatnonzero(inner)[::97]:
        gap = np.hypot(a[i] * np.cos(phi) - cl.lateral[i], b[i] * np.sin(phi) - cl.dorsal[i])
        assert gap.min() >= 0.7 * d
    thin = ~inner
    assert np.all((a[thin] > d) | (cl.lateral[thin] == 0)) and \
        np.all((b[thin] > d) | (cl.dorsal[thin] == 0))
    t, eps = 0.0213, 1e-7
    v = (cl.positions(t + eps) - cl.positions(t - eps)) / (2 * eps)
    np.testing.assert_allclose(cl.velocities(t), v, atol=1e-6 * np.abs(v).max())
