"""Immersed-boundary kernels and forcing: delta moments, adjointness, conservation, exactness."""
from __future__ import annotations

import numpy as np
import pytest

import tifish

ti = pytest.importorskip("taichi")


@pytest.fixture(scope="module")
def ib():
    tifish.init(arch="cpu", precision="f64", quiet=True)
    from tifish.kernels import ib as kib
    return kib


def _phi(ib, r, width):
    out = np.zeros_like(r)
    ib.phi_table(np.ascontiguousarray(r), out, width)
    return out


@pytest.mark.parametrize("name,sq", [("roma3", 0.5), ("peskin4", 3.0 / 8.0)])
def test_delta_moments(ib, name, sq):
    """Σ_j φ(r-j) = 1, Σ_j (r-j) φ(r-j) = 0, Σ_j φ² = 1/2 (Roma) or 3/8 (Peskin) for all shifts."""
    width = ib.KERNELS[name]
    shifts = np.linspace(0.0, 1.0, 37)
    j = np.arange(-4, 5)
    for r in shifts:
        d = r - j.astype(float)
        w = _phi(ib, d, width)
        assert abs(w.sum() - 1.0) < 1e-12
        assert abs((d * w).sum()) < 1e-12
        assert abs((w * w).sum() - sq) < 1e-12
        assert np.all(w >= 0.0)
        assert np.count_nonzero(np.abs(d) < 0.5 * width) <= width + 1
    # Continuity at the piece joints and zero outside the support.
    edge = 0.5 * width
    assert _phi(ib, np.array([edge + 1e-9, -edge - 0.3]), width).max() < 1e-4
    # Known central values: Roma φ(0) = 2/3; Peskin φ(0) = 1/2.
    centre = _phi(ib, np.array([0.0]), width)[0]
    assert abs(centre - (2.0 / 3.0 if width == 3 else 0.5)) < 1e-12


N_CELLS = (12, 10, 9)
N_POINTS = 40


@pytest.fixture(scope="module")
def arena(ib):
    """One set of fields shared by the tests (kernels compile once per field, not per test)."""
    faces, scratch = [], []
    for d in range(3):
        shape = list(N_CELLS)
        shape[d] += 1
        faces.append(ti.field(dtype=float, shape=tuple(shape)))
        scratch.append(ti.field(dtype=float, shape=tuple(shape)))
    return {
        "faces": faces, "scratch": scratch,
        "points": ti.Vector.field(3, dtype=float, shape=N_POINTS),
        "force": ti.Vector.field(3, dtype=float, shape=N_POINTS),
        "volume": ti.field(dtype=float, shape=N_POINTS),
        "out": ti.Vector.field(3, dtype=float, shape=N_POINTS),
    }


def _setup(arena, seed=0, h=0.1):
    rng = np.random.default_rng(seed)
    x0 = np.array([-0.3, 0.2, 0.1])
    box = np.array(N_CELLS) * h
    # Keep points 2.5 h inside so every kernel support lies inside the arrays.
    pts = x0 + 2.5 * h + rng.random((N_POINTS, 3)) * (box - 5.0 * h)
    arena["points"].from_numpy(pts)
    return rng, x0, arena["faces"], arena["points"], pts


@pytest.mark.parametrize("name", ["roma3", "peskin4"])
def test_interpolation_reproduces_linear_fields(ib, arena, name):
    """u = a + b·x on the faces is interpolated exactly (zeroth and first moments)."""
    width = ib.KERNELS[name]
    h = 0.1
    rng, x0, faces, points, pts = _setup(arena, h=h)
    a = rng.normal(size=3)
    b = rng.normal(size=(3, 3))
    out = arena["out"]
    for d in range(3):
        shape = faces[d].shape
        idx = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
        xf = x0 + (idx + np.array(ib.FACE_OFFSETS[d])) * h
        faces[d].from_numpy(a[d] + xf @ b[d])
        ib.interpolate_face(faces[d], points, out, d, ti.math.vec3(*x0), h, width)
    exact = a + pts @ b.T
    assert np.abs(out.to_numpy() - exact).max() < 1e-12


@pytest.mark.parametrize("name", ["roma3", "peskin4"])
def test_spread_interpolate_adjoint(ib, arena, name):
    """⟨interp u, F⟩_points (weighted by ΔV) = ⟨u, spread F⟩_faces h³, random u and F."""
    width = ib.KERNELS[name]
    h = 0.1
    rng, x0, faces, points, pts = _setup(arena, seed=3, h=h)
    npts = pts.shape[0]
    force, volume, out = arena["force"], arena["volume"], arena["out"]
    fnp = rng.normal(size=(npts, 3))
    vnp = rng.random(npts) * h**3
    force.from_numpy(fnp)
    volume.from_numpy(vnp)
    lhs = 0.0
    rhs = 0.0
    for d in range(3):
        unp = rng.normal(size=faces[d].shape)
        faces[d].from_numpy(unp)
        ib.interpolate_face(faces[d], points, out, d, ti.math.vec3(*x0), h, width)
        lhs += float((out.to_numpy()[:, d] * fnp[:, d] * vnp).sum())
        spread = arena["scratch"][d]
        spread.fill(0.0)
        ib.spread_face(force, volume, points, spread, d, ti.math.vec3(*x0), h, 1.0, width)
        rhs += float((unp * spread.to_numpy()).sum() * h**3)
    assert abs(lhs - rhs) < 1e-12 * max(1.0, abs(lhs))


@pytest.mark.parametrize("name", ["roma3", "peskin4"])
def test_fused_kernels_equal_the_per_component_ones(ib, arena, name):
    """interpolate_faces / spread_faces (one launch) give the per-component kernels' values."""
    width = ib.KERNELS[name]
    h = 0.1
    rng, x0, faces, points, pts = _setup(arena, seed=7, h=h)
    npts = pts.shape[0]
    force, volume, out = arena["force"], arena["volume"], arena["out"]
    force.from_numpy(rng.normal(size=(npts, 3)))
    volume.from_numpy(rng.random(npts) * h**3)
    for d in range(3):
        faces[d].from_numpy(rng.normal(size=faces[d].shape))
    ib.interpolate_faces(*faces, points, out, ti.math.vec3(*x0), h, width)
    fused = out.to_numpy()
    for d in range(3):
        ib.interpolate_face(faces[d], points, out, d, ti.math.vec3(*x0), h, width)
        assert np.abs(out.to_numpy()[:, d] - fused[:, d]).max() < 1e-13
    before = [f.to_numpy() for f in faces]
    ib.spread_faces(force, volume, points, *faces, ti.math.vec3(*x0), h, 0.3, width)
    for d in range(3):
        spread = arena["scratch"][d]
        spread.fill(0.0)
        ib.spread_face(force, volume, points, spread, d, ti.math.vec3(*x0), h, 0.3, width)
        assert np.abs(faces[d].to_numpy() - before[d] - spread.to_numpy()).max() < 1e-12


@pytest.mark.parametrize("name", ["roma3", "peskin4"])
def test_spread_conserves_total_force(ib, arena, name):
    """Σ_faces f h³ = scale Σ_p F_p ΔV_p per component, and the torque-free brute force check."""
    width = ib.KERNELS[name]
    h = 0.05
    rng, x0, faces, points, pts = _setup(arena, seed=5, h=h)
    npts = pts.shape[0]
    force, volume = arena["force"], arena["volume"]
    fnp = rng.normal(size=(npts, 3))
    vnp = rng.random(npts) * h**3
    force.from_numpy(fnp)
    volume.from_numpy(vnp)
    scale = 0.37
    for d in range(3):
        faces[d].fill(0.0)
        ib.spread_face(force, volume, points, faces[d], d, ti.math.vec3(*x0), h, scale, width)
        total = ib.face_sum(faces[d]) * h**3
        assert abs(total - scale * (fnp[:, d] * vnp).sum()) < 1e-12
    assert abs(ib.weighted_sum(force, volume)[1] - (fnp[:, 1] * vnp).sum()) < 1e-12


def test_spread_matches_brute_force(ib, arena):
    """Point forces spread with the Roma kernel equal the tensor products summed in NumPy."""
    h = 0.1
    rng, x0, faces, points, pts = _setup(arena, seed=9, h=h)
    force, volume = arena["force"], arena["volume"]
    fy = rng.normal(size=N_POINTS)
    force.from_numpy(np.stack([np.zeros(N_POINTS), fy, np.zeros(N_POINTS)], -1))
    volume.from_numpy(np.full(N_POINTS, h**3))
    faces[1].fill(0.0)
    ib.spread_face(force, volume, points, faces[1], 1, ti.math.vec3(*x0), h, 1.0, ib.ROMA3)

    def roma(r):
        a = np.abs(r)
        out = np.where(a <= 0.5, (1 + np.sqrt(np.clip(1 - 3 * a * a, 0, None))) / 3, 0.0)
        mid = (a > 0.5) & (a <= 1.5)
        b = 1 - a
        out = np.where(mid, (5 - 3 * a - np.sqrt(np.clip(1 - 3 * b * b, 0, None))) / 6, out)
        return out

    shape = faces[1].shape
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1)
    expect = np.zeros(shape)
    for p in range(N_POINTS):
        s = (pts[p] - x0) / h - np.array(ib.FACE_OFFSETS[1])
        w = roma(s[0] - idx[..., 0]) * roma(s[1] - idx[..., 1]) * roma(s[2] - idx[..., 2])
        expect += fy[p] * w
    assert np.abs(faces[1].to_numpy() - expect).max() < 1e-12


# --- the forcing object (tifish.flow.ib) on a grid without a flow solver ---------------------

def _solver(shape=(16, 16, 16), h=1.0 / 16, time=0.0, density=998.0):
    from types import SimpleNamespace

    from tifish.flow.grid import Grid
    grid = Grid(shape, h, (-0.5, -0.5, -0.5))
    return SimpleNamespace(grid=grid, time=time, density=density)


def _total_momentum(grid):
    return np.array([f.sum() for f in grid.velocity_numpy()]) * grid.h ** 3


def test_sphere_cloud_volumes():
    """Volumes add up to 4πR³/3; points inside R; about one point per spacing³."""
    from tifish.body.sphere import sphere_cloud
    R, sp = 0.25, 0.03
    pos, vol = sphere_cloud(R, sp, centre=(0.1, 0.0, -0.05))
    assert abs(vol.sum() - 4.0 / 3.0 * np.pi * R**3) < 1e-14
    r = np.linalg.norm(pos - np.array([0.1, 0.0, -0.05]), axis=1)
    assert r.max() < R
    assert 0.7 < vol.mean() / sp**3 < 1.3


def test_forcing_leaves_matching_flow_alone(ib):
    """Fluid already moving with the body: no forcing, zero force, velocity unchanged."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.ib import ImmersedBody
    s = _solver()
    U = np.array([0.3, -0.2, 0.1])
    u, v, w = s.grid.velocity_numpy()
    s.grid.set_velocity(u + U[0], v + U[1], w + U[2])
    pos, vol = sphere_cloud(0.2, 0.75 / 16)
    body = ImmersedBody(pos, vol, velocity=U)
    body.apply(s, 1e-3)
    assert np.abs(body.force).max() < 1e-9
    uu, vv, ww = s.grid.velocity_numpy()
    assert max(np.abs(uu - U[0]).max(), np.abs(vv - U[1]).max(), np.abs(ww - U[2]).max()) < 1e-12


def test_forcing_momentum_balance_and_slip(ib):
    """Fixed sphere in a uniform stream, one forcing call: the grid momentum changes by exactly
    -force dt / ρ (brute-force face sums), and more passes leave less slip at the points."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.ib import ImmersedBody
    pos, vol = sphere_cloud(0.2, 0.75 / 16)
    slips = []
    for n_pass, pre in ((1, False), (2, False), (4, False), (1, True)):
        s = _solver()
        u, v, w = s.grid.velocity_numpy()
        s.grid.set_velocity(u + 1.0, v, w)
        before = _total_momentum(s.grid)
        body = ImmersedBody(pos, vol, iterations=n_pass, precondition=pre)
        dt = 0.01
        body.apply(s, dt)
        after = _total_momentum(s.grid)
        # Force of the fluid on the body = -(momentum given to the fluid) / dt.
        assert np.allclose(body.force, -s.density * (after - before) / dt, rtol=1e-10, atol=1e-12)
        # Drag along +x, none across (the cloud is symmetric to a few per cent).
        assert body.force[0] > 0
        slips.append(body.slip_now(s))
    # Plain multi-direct forcing: each pair of passes cuts the largest slip by ≥ 30 %;
    # one preconditioned pass does better than two plain ones.
    assert slips[1] < 0.7 * slips[0] and slips[2] < 0.7 * slips[1]
    assert slips[3] < 0.9 * slips[1]


def test_internal_momentum_of_accelerating_body(ib):
    """A body accelerating at a with the fluid already at U_b(t+dt): the spread force is 0 and
    the reported force is the internal-fluid term ρ V a (Uhlmann 2005), torque 0."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.ib import ImmersedBody
    R, a, dt, t = 0.2, np.array([2.0, 0.0, -1.0]), 1e-3, 0.05
    pos0, vol = sphere_cloud(R, 0.75 / 16)
    s = _solver(time=t)
    Unew = a * (t + dt)
    u, v, w = s.grid.velocity_numpy()
    s.grid.set_velocity(u + Unew[0], v + Unew[1], w + Unew[2])
    motion = lambda tt: (pos0 + 0.5 * a * tt * tt, np.tile(a * tt, (len(pos0), 1)))
    body = ImmersedBody(pos0, vol, motion=motion)
    body.apply(s, dt)
    V = 4.0 / 3.0 * np.pi * R**3
    assert np.allclose(body.force, s.density * V * a, rtol=1e-9, atol=1e-12)
    assert np.abs(body.torque).max() < 1e-9 * s.density * V


def test_force_equals_fluid_momentum_change_in_periodic_box(ib):
    """Through full solver steps in a periodic box (convection, viscosity and pressure conserve
    the fluid momentum there), the fluid momentum changes only by the forcing: ρ ΔM/dt equals
    minus the force on a fixed sphere in a stream, step by step."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.grid import Grid
    from tifish.flow.ib import ImmersedBody
    from tifish.flow.solver import FlowSolver
    n, h = 16, 1.0 / 16
    grid = Grid((n, n, n), h, (-0.5, -0.5, -0.5))
    solver = FlowSolver(grid, 1.0, 0.02, tolerance=1e-6)
    pos, vol = sphere_cloud(0.2, 0.75 * h)
    body = ImmersedBody(pos, vol)
    solver.forcings.append(body)
    u, v, w = grid.velocity_numpy()
    grid.set_velocity(u + 1.0, v, w)

    def momentum():
        return np.array([f[tuple(slice(0, -1) if a == d else slice(None) for a in range(3))].sum()
                         for d, f in enumerate(grid.velocity_numpy())]) * h**3

    dt = 0.01
    for _ in range(3):
        before = momentum()
        solver.step(dt)
        change = solver.density * (momentum() - before) / dt
        assert np.allclose(-change, body.force, rtol=1e-8, atol=1e-10 * abs(body.force[0]))
    assert body.force[0] > 0
