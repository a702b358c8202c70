"""Pressure multigrid: solves a manufactured problem (operator applied by NumPy), converges
at the required factor, and handles the singular periodic/Neumann problem."""
from __future__ import annotations

import numpy as np
import pytest

import tifish

ti = pytest.importorskip("taichi")


@pytest.fixture(scope="module")
def mg_mod():
    tifish.init(arch="cpu", precision="f64", quiet=True)
    from tifish.flow.multigrid import Multigrid
    return Multigrid


def numpy_laplacian(x, periodic):
    """h² ∇² x with the 7-point stencil; Neumann sides drop the missing neighbour."""
    out = np.zeros_like(x)
    for a in range(3):
        if periodic[a]:
            out += np.roll(x, 1, a) + np.roll(x, -1, a) - 2 * x
        else:
            d = np.diff(x, axis=a)
            pad = [(0, 0)] * 3
            pad[a] = (1, 0)
            lo = np.pad(d, pad)            # x[i] - x[i-1], 0 at the first cell
            pad[a] = (0, 1)
            hi = np.pad(d, pad)            # x[i+1] - x[i], 0 at the last cell
            out += hi - lo
    return out


@pytest.mark.parametrize("periodic", [(True, True, True), (False, False, False),
                                      (True, False, True)])
def test_multigrid_solves_manufactured_problem(mg_mod, periodic):
    shape = (16, 8, 32)
    rng = np.random.default_rng(1)
    x_true = rng.standard_normal(shape)
    x_true -= x_true.mean()
    b = numpy_laplacian(x_true, periodic)
    mg = mg_mod(shape, ti.f64, periodic)
    mg.b[0].from_numpy(b)
    mg.x[0].fill(0)
    cycles, res = mg.solve(1e-10 * np.linalg.norm(b), 40)
    assert cycles <= 14
    x = mg.x[0].to_numpy()
    x -= x.mean()
    np.testing.assert_allclose(x, x_true, atol=1e-7 * np.abs(x_true).max())


def test_mg_factor_and_inconsistent_rhs(mg_mod):
    """Factor per V(1,2)-cycle ≤ 0.15 on 32³; a right-hand side with a nonzero mean (an
    inconsistent singular problem) still converges in the mean-free residual."""
    from tifish.validate import poisson

    for per in (True, False):
        out = poisson.convergence_factor(32, per, 1e-9)
        assert out["factor"] <= 0.15, out
    mg = mg_mod((16, 16, 16), ti.f64, (False,) * 3)
    rng = np.random.default_rng(2)
    mg.b[0].from_numpy(rng.standard_normal((16, 16, 16)) + 0.3)
    mg.x[0].fill(0)
    r0 = mg.residual_norm()
    cycles, res = mg.solve(1e-8 * r0, 30)
    assert res <= 1e-8 * r0 and cycles < 30


@pytest.mark.parametrize("per", [7, 0, 5])
def test_prolongation_is_cell_centred_trilinear(per):
    """`prolong_add` against a direct NumPy evaluation of the ¾-¼ weights per axis (periodic
    axes wrap, Neumann axes clamp), on an anisotropic grid."""
    import taichi as ti

    from tifish.kernels import poisson

    tifish.init(arch="cpu", precision="f64", quiet=True)
    shape_c = (3, 4, 5)
    rng = np.random.default_rng(per)
    c = rng.standard_normal(shape_c)
    x0 = rng.standard_normal(tuple(2 * n for n in shape_c))
    xc = ti.field(ti.f64, shape=shape_c)
    x = ti.field(ti.f64, shape=x0.shape)
    xc.from_numpy(c)
    x.from_numpy(x0)
    poisson.prolong_add(xc, x, per)

    def taps(n_c, periodic):
        i = np.arange(2 * n_c)
        near = i // 2
        far = near + np.where(i % 2 == 1, 1, -1)
        far = far % n_c if periodic else np.clip(far, 0, n_c - 1)
        return near, far

    want = x0.copy()
    (ax0, ax1), (ay0, ay1), (az0, az1) = (taps(n, (per >> a) & 1) for a, n in enumerate(shape_c))
    for I, wi in ((ax0, 0.75), (ax1, 0.25)):
        for J, wj in ((ay0, 0.75), (ay1, 0.25)):
            for K, wk in ((az0, 0.75), (az1, 0.25)):
                want += wi * wj * wk * c[np.ix_(I, J, K)]
    np.testing.assert_allclose(x.to_numpy(), want, rtol=1e-13, atol=1e-13)


def test_two_launch_levels_match_the_eight_launch_cycle(mg_mod):
    """`descend` / `ascend` (two launches per one-thread level) do the same sweeps and
    transfers in the same order as the separate `smooth` / `restrict_residual` /
    `prolong_add` launches: the V-cycles agree to rounding."""
    shape = (16, 8, 12)
    rng = np.random.default_rng(7)
    b = rng.standard_normal(shape)
    b -= b.mean()
    out = []
    for fused in (True, False):
        mg = mg_mod(shape, ti.f64, (True, False, True))
        assert mg.serial_from == 0          # every level of this small grid is one-thread
        if not fused:
            mg.serial_from = len(mg.shapes) - 1
        mg.b[0].from_numpy(b)
        for _ in range(3):
            mg.vcycle(0, 0.0)
        out.append(mg.x[0].to_numpy())
    np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-12 * np.abs(out[1]).max())
