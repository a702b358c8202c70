"""MAC stencils against independent NumPy versions: ghost rules, momentum RHS, divergence,
gradient correction (random fields, every boundary kind)."""
from __future__ import annotations

import numpy as np
import pytest

import tifish

ti = pytest.importorskip("taichi")

SHAPE = (8, 7, 9)
H = 0.1
NU = 0.03
UIN = (0.7, -0.2, 0.3)


@pytest.fixture(scope="module")
def mods():
    tifish.init(arch="cpu", precision="f64", quiet=True)
    from tifish.flow import boundary
    from tifish.flow.grid import Grid
    from tifish.kernels import advection, stencil
    return boundary, Grid, advection, stencil


def _pad(f, c, axis, kinds, ub):
    """Two ghost layers along ``axis`` by the boundary rules, written out by hand."""
    lo, hi = kinds
    if lo == "periodic":
        core = np.take(f, range(f.shape[axis] - 1), axis) if axis == c else f
        return np.concatenate([np.take(core, [-2, -1], axis), f,
                               np.take(core, [1, 2] if axis == c else [0, 1], axis)], axis)
    n = f.shape[axis]
    t = lambda idx: np.take(f, idx, axis)  # noqa: E731
    if axis == c:   # normal component, boundary faces at 0 and n-1
        low = {"outflow": t([0, 0])}.get(lo, -t([2, 1]))
        if lo == "inflow":
            low = 2 * ub - t([2, 1])
        high = {"outflow": t([n - 1, n - 1])}.get(hi, -t([n - 2, n - 3]))
        if hi == "inflow":
            high = 2 * ub - t([n - 2, n - 3])
    else:           # tangential: mirror about the side
        sgn = {"noslip": -1.0, "freeslip": 1.0, "outflow": 1.0, "inflow": -1.0}
        low = sgn[lo] * t([1, 0]) + (2 * ub if lo == "inflow" else 0.0)
        high = sgn[hi] * t([n - 1, n - 2]) + (2 * ub if hi == "inflow" else 0.0)
    return np.concatenate([low, f, high], axis)


def _quick(qm, q0, q1, q2, a):
    return 0.5 * (q0 + q1) - 0.125 * np.where(a > 0, qm - 2 * q0 + q1, q0 - 2 * q1 + q2)


def reference_rhs(vel, c, sides, uin):
    """H of component c on every face of its array (NumPy, separate padding per axis)."""
    f = vel[c]
    out = np.zeros_like(f)
    shape = f.shape
    idx = np.indices(shape)
    conv = np.zeros(shape)
    lap = np.zeros(shape)

    def at(arr, comp, axis, offs_axis, extra=None):
        """arr[I + offs e_axis (+ extra)] via a 2-padded copy along axis."""
        P = _pad(arr, comp, axis, sides[axis], uin[comp])
        J = [idx[d].copy() for d in range(3)]
        if extra is not None:
            for d, o in extra.items():
                J[d] = J[d] + o
        J[axis] = J[axis] + offs_axis + 2
        ok = [(J[d] >= 0) & (J[d] < P.shape[d]) for d in range(3)]
        mask = ok[0] & ok[1] & ok[2]
        Jc = [np.clip(J[d], 0, P.shape[d] - 1) for d in range(3)]
        return np.where(mask, P[tuple(Jc)], np.nan)

    fc = f
    for a in range(3):
        fm2, fm1, fp1, fp2 = (at(f, c, a, o) for o in (-2, -1, 1, 2))
        if a == c:
            al, au = 0.5 * (fm1 + fc), 0.5 * (fc + fp1)
        else:
            g = vel[a]
            # g at I - e_c (may be out along c) and at I, I + e_a (inside)
            gl = at(g, a, c, -1)
            ga = g[tuple(np.clip(idx[d], 0, g.shape[d] - 1) for d in range(3))]
            gup = at(g, a, c, -1, {a: 1})
            gI_a = g[tuple(np.clip(idx[d] + (1 if d == a else 0), 0, g.shape[d] - 1)
                           for d in range(3))]
            al = 0.5 * (gl + ga)
            au = 0.5 * (gup + gI_a)
        conv += au * _quick(fm1, fc, fp1, fp2, au) - al * _quick(fm2, fm1, fc, fp1, al)
        lap += fp1 + fm1 - 2 * fc
    out = (NU / H * lap - conv) / H
    return out


CASES = {
    "periodic": (("periodic",) * 2,) * 3,
    "box": (("noslip", "noslip"), ("freeslip", "noslip"), ("noslip", "freeslip")),
    "channel": (("inflow", "outflow"), ("freeslip", "noslip"), ("periodic", "periodic")),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_momentum_rhs_matches_numpy(mods, case):
    boundary, Grid, advection, stencil = mods
    sides = CASES[case]
    bnd = boundary.Boundary(x=sides[0], y=sides[1], z=sides[2], inflow_velocity=UIN)
    g = Grid(SHAPE, H)
    rng = np.random.default_rng(3)
    vel = [rng.standard_normal(g.face_shape(a)) for a in range(3)]
    g.set_velocity(*vel)
    stencil.fill_boundary(g.u, g.v, g.w, bnd.code(), *UIN)
    vel = list(g.velocity_numpy())
    Hs = [ti.field(ti.f64, shape=(2,) + g.face_shape(a)) for a in range(3)]
    advection.momentum_rhs(g.u, g.v, g.w, *Hs, 1, 1.0 / H, NU, bnd.code(), *UIN)
    for c in range(3):
        got = Hs[c].to_numpy()[1]
        want = reference_rhs(vel, c, sides, UIN)
        lo = 0 if sides[c][0] == "periodic" else 1
        sl = [slice(None)] * 3
        sl[c] = slice(lo, g.shape[c])
        sl = tuple(sl)
        assert np.all(np.isfinite(want[sl]))
        np.testing.assert_allclose(got[sl], want[sl], rtol=1e-12, atol=1e-9)


def test_divergence_and_correction_exact_for_polynomials(mods):
    """div of a linear field is its trace; the correction subtracts the exact difference
    gradient of a quadratic ψ (second-order differences are exact for quadratics)."""
    boundary, Grid, advection, stencil = mods
    g = Grid(SHAPE, H, origin=(0.2, -0.1, 0.05))
    bnd = boundary.Boundary.closed_box()
    A = np.array([[0.3, 1.0, -2.0], [0.5, -1.1, 0.7], [0.2, 0.4, 2.5]])
    vel = [g.face_points(a) @ A[a] for a in range(3)]
    g.set_velocity(*vel)
    b = ti.field(ti.f64, shape=SHAPE)
    stats = ti.field(ti.f64, shape=3)
    stencil.divergence(g.u, g.v, g.w, b, H, stats)
    np.testing.assert_allclose(b.to_numpy() / H ** 2, np.trace(A), rtol=1e-12)
    assert abs(stats.to_numpy()[0] - np.trace(A) * H ** 2 * np.prod(SHAPE)) < 1e-9
    X = g.cell_points()
    psi_np = 0.5 * X[..., 0] ** 2 - X[..., 1] * X[..., 2] + 3 * X[..., 2]
    psi = ti.field(ti.f64, shape=SHAPE)
    psi.from_numpy(psi_np)
    g.p.fill(0)
    stencil.correct(g.u, g.v, g.w, g.p, psi, 1.0 / H, 2.0, bnd.code())
    u, v, w = g.velocity_numpy()
    grad = [lambda P: P[..., 0], lambda P: -P[..., 2], lambda P: -P[..., 1] + 3.0]
    for a, got in enumerate((u, v, w)):
        sl = [slice(None)] * 3
        sl[a] = slice(1, -1)
        sl = tuple(sl)
        want = vel[a] - grad[a](g.face_points(a))
        np.testing.assert_allclose(got[sl], want[sl], rtol=1e-10, atol=1e-12)
        # boundary faces untouched
        edge = [slice(None)] * 3
        edge[a] = 0
        np.testing.assert_allclose(got[tuple(edge)], vel[a][tuple(edge)], atol=0)
    np.testing.assert_allclose(g.pressure_numpy(), 2.0 * psi_np, rtol=1e-12)


def test_fill_boundary_and_outflow_balance(mods):
    """Walls get 0, inflow faces the inflow velocity, periodic last faces the first; the
    outflow shift makes the net flux through the box zero."""
    boundary, Grid, advection, stencil = mods
    sides = CASES["channel"]
    bnd = boundary.Boundary(x=sides[0], y=sides[1], z=sides[2], inflow_velocity=UIN)
    g = Grid(SHAPE, H)
    rng = np.random.default_rng(5)
    g.set_velocity(*[rng.standard_normal(g.face_shape(a)) for a in range(3)])
    stencil.fill_boundary(g.u, g.v, g.w, bnd.code(), *UIN)
    stencil.balance_outflow(g.u, g.v, g.w, bnd.code())
    u, v, w = g.velocity_numpy()
    np.testing.assert_allclose(u[0], UIN[0])
    np.testing.assert_allclose(v[:, [0, -1]], 0.0)
    np.testing.assert_allclose(w[:, :, -1], w[:, :, 0])
    net = (u[-1].sum() - u[0].sum()) + (v[:, -1].sum() - v[:, 0].sum())
    assert abs(net) < 1e-12
