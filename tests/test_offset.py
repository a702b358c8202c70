"""Offset stress surfaces: sizes, closure, geometry against closed forms."""
from __future__ import annotations

import numpy as np
import pytest

from tifish.body.kinematics import BodyKinematics
from tifish.forces.offset import OffsetSkin, Surface, default_offset, sphere_surface
from tifish.forces.segments import Segments


def test_default_offset():
    """20 µm at the paper's 15.1 µm cells (and finer), 1.33 h on coarser grids."""
    assert default_offset(15.1e-6) == pytest.approx(20.08e-6, rel=1e-3)
    assert default_offset(10e-6) == 20e-6
    assert default_offset(40e-6) == pytest.approx(53.2e-6)


@pytest.mark.parametrize("radius_cells", [3.0, 7.5, 20.0])
def test_sphere_surface(radius_cells):
    """Icosphere: closed (Σ n A = 0), edges within (½, 1] × resolution·h, area and volume of
    the sphere to the polyhedron's O(edge²) deficit."""
    import trimesh

    h = 1e-5
    R = radius_cells * h
    s = sphere_surface((1e-3, 2e-3, 0.0), R, h)
    closure = np.abs((s.normals * s.areas[:, None]).sum(0)).max() / s.areas.sum()
    assert closure < 1e-14
    assert np.allclose(np.linalg.norm(s.normals, axis=1), 1.0)
    n = int(round(np.log2(s.n_faces / 20) / 2))
    mesh = trimesh.creation.icosphere(subdivisions=n, radius=R)
    edge = mesh.edges_unique_length
    assert edge.max() <= 1.0 * h * 1.3 and edge.mean() >= 0.4 * h
    rel_edge = (edge.mean() / R) ** 2
    assert abs(s.areas.sum() / (4 * np.pi * R ** 2) - 1) < rel_edge
    assert abs(s.enclosed_volume() / (4 / 3 * np.pi * R ** 3) - 1) < 1.5 * rel_edge


@pytest.fixture(scope="module")
def skin():
    from conftest import make_sequence

    kin = BodyKinematics(make_sequence())
    return kin, OffsetSkin(kin, h=30e-6)


def test_offset_skin_sizes(skin):
    """Sections every ≤ h along the body, perimeter split into pieces ≤ h."""
    kin, sk = skin
    assert sk.offset == pytest.approx(1.33 * 30e-6)
    assert kin.length / (sk.n_along - 1) <= 30e-6
    m = sk.mesh(0.004)
    assert m.is_watertight
    # Quads are ≤ h a side: their diagonals ≤ √2 h (+ the taper and the bend stretching).
    assert np.median(m.edges_unique_length) <= 1.05 * 30e-6
    assert m.edges_unique_length.max() <= 2.0 * 30e-6


def test_offset_skin_area_per_length(skin):
    """Face area gathered onto the stations (per unit length) equals the perimeter of the
    offset section, P_ellipse + 2πδ (Steiner's formula for a convex curve offset by δ): a check
    of both the mesh and the station of every face."""
    kin, sk = skin
    surf = sk.surface(0.0063)
    assert np.abs((surf.normals * surf.areas[:, None]).sum(0)).max() < 1e-13 * surf.areas.sum()
    seg = Segments(sk.station, kin.s)
    per_length = seg.station_forces(surf.areas[:, None])[:, 0] / seg.weights
    m = kin.morphology
    a = 0.5 * m.width_at(kin.s)
    b = 0.5 * m.height_at(kin.s)
    # Perimeter of the curve offset by δ from an ellipse: P_ellipse + 2πδ (Steiner).
    hh = ((a - b) / (a + b)) ** 2
    perimeter = np.pi * (a + b) * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh))) + 2 * np.pi * sk.offset
    inner = slice(1, -1)
    assert np.max(np.abs(per_length[inner] / perimeter[inner] - 1)) < 0.012


def test_surface_from_mesh_orientation():
    """A unit cube: six pairs of faces with outward normals, volume 1."""
    import trimesh

    s = Surface.from_mesh(trimesh.creation.box(extents=(1.0, 2.0, 3.0)))
    assert s.enclosed_volume() == pytest.approx(6.0, rel=1e-12)
    assert s.areas.sum() == pytest.approx(2 * (2 + 3 + 6), rel=1e-12)
    outward = np.einsum("fi,fi->f", s.centres, s.normals)
    assert np.all(outward > 0)


def test_face_velocity_follows_the_body(skin):
    """Face velocities of the offset skin equal the rigid motion of their section:
    V(s) + (ω + θ̇ ẑ) × (x − X(s)) from the kinematics' analytic derivatives (world frame),
    to the O(offset·Δs) error of placing a face at its station."""
    kin, sk = skin
    t = 0.0051
    surf = sk.surface(t)
    w = sk.face_velocity(t)
    s = np.linspace(0.0, kin.length, 2001)
    from tifish.body.centreline import centreline_from_curvature

    hf = kin.head_frame(t)
    c = centreline_from_curvature(s, np.interp(s, kin.s, kin.curvature(t)),
                                  np.interp(s, kin.s, kin.curvature(t, 1)))
    R = hf.rotation
    X = np.c_[c.r, np.zeros(s.size)] @ R.T + hf.position
    r = np.c_[c.r, np.zeros(s.size)]
    rd = np.c_[c.r_dot, np.zeros(s.size)]
    V = hf.velocity + (np.cross(hf.omega, r) + rd) @ R.T
    spin = (hf.omega[None, :] + np.c_[np.zeros((s.size, 2)), c.theta_dot]) @ R.T
    j = np.clip(np.searchsorted(s, sk.station), 0, s.size - 1)
    inner = (sk.station > 0.02 * kin.length) & (sk.station < 0.98 * kin.length)
    want = V[j] + np.cross(spin[j], surf.centres - X[j])
    err = np.linalg.norm(w - want, axis=1)[inner]
    scale = np.linalg.norm(want[inner], axis=1).max()
    assert np.percentile(err, 99) < 2e-3 * scale


def test_end_caps_are_mirrored_into_the_body():
    """Faces past the snout or the tail tip (the caps, up to the offset out) take the station
    of their mirror image inside the body (s -> -s, 2l - s) rather than piling onto the end
    station: on the steady swimmer at 119 µm cells (offset 4 % of l) the face area gathered
    per length at the tail's end station falls from 4.1 to 2.2 times the offset section's
    perimeter (the caps' own area is real: about twice the section's there)."""
    from tifish.body.skin import body_coordinates
    from tifish.synth.steady import steady_swimmer

    kin = BodyKinematics(steady_swimmer(cycles=0.5))
    L = kin.length
    sk = OffsetSkin(kin, h=119e-6)
    raw = body_coordinates(kin, kin.t_start, sk.surface(kin.t_start).centres)[:, 0]
    tail, head = raw > L, raw < 0
    assert tail.sum() > 0 and head.sum() > 0
    assert np.all((sk.station >= 0) & (sk.station <= L))
    np.testing.assert_allclose(L - sk.station[tail], raw[tail] - L, rtol=0, atol=1e-12 * L)
    np.testing.assert_allclose(sk.station[head], -raw[head], rtol=0, atol=1e-12 * L)
    assert np.all(raw[tail] - L <= 1.01 * sk.offset) and np.all(-raw[head] <= 1.01 * sk.offset)
    surf = sk.surface(0.005)
    width = L / (sk.n_along - 1)
    m = kin.morphology
    a, b = 0.5 * m.width_at(L), 0.5 * m.height_at(L)
    hh = ((a - b) / (a + b)) ** 2
    perimeter = np.pi * (a + b) * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh))) + 2 * np.pi * sk.offset
    for station, most in ((sk.station, 2.5), (np.clip(raw, 0.0, L), None)):
        seg = Segments(station, kin.s, width=width)
        end = seg.station_forces(surf.areas[:, None])[-1, 0] / seg.weights[-1] / perimeter
        if most is None:
            assert end > 3.5           # clipped, as before: the caps on the end station
        else:
            assert end < most
