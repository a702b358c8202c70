"""Composite Poisson (tifish.amr.poisson): the composite divergence theorem, the solver against
a manufactured solution, the preconditioner's factor."""
import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.poisson import CompositePoisson
from tifish.validate import amr_poisson


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def test_operator_sums_to_zero_over_composite_grid():
    """With refluxing, Σ (L x) h³ over the valid cells is the boundary flux: zero on a
    periodic box, for any x (without it, the coarse-fine faces would leave a remainder)."""
    hier = Hierarchy.from_boxes((8, 8, 8), 1 / 8, amr_poisson.BOXES)
    P = CompositePoisson(hier, ti.f64)
    rng = np.random.default_rng(3)
    x, out = P.new_vector(), P.new_vector()
    for l, lay in enumerate(hier.levels):
        x[l].from_numpy(rng.standard_normal(lay.size))
    P.apply(x, out)
    total = P.integral(out)
    scale = np.sqrt(P.dot(out, out) * P.volume)
    assert abs(total) < 1e-13 * scale


def test_manufactured_solution_second_order_and_fast():
    a = amr_poisson.solve_case(8)
    b = amr_poisson.solve_case(16)
    order = np.log2(a["err_max"] / b["err_max"])
    assert order > 1.8
    assert b["mg_factor"] < 0.2
    # the errors beside coarse-fine faces are no worse than elsewhere
    assert b["err_cf"] <= 1.5 * b["err_rest"]
    assert amr_poisson.fac_factor(b, cycles=4) < 0.3


def test_uniform_chain_alone_solves_level0():
    """No refinement: the block multigrid is a uniform one; compare with a dense FFT solve."""
    n = 16
    hier = Hierarchy((n, n, n), 1 / n)
    P = CompositePoisson(hier, ti.f64)
    rng = np.random.default_rng(0)
    b_dense = rng.standard_normal((n, n, n))
    b_dense -= b_dense.mean()
    lay = hier.levels[0]
    flat, G = lay.interior_cells()
    arr = np.zeros(lay.size)
    arr[flat] = b_dense[G[:, 0], G[:, 1], G[:, 2]]
    b, x = P.new_vector(), P.new_vector()
    b[0].from_numpy(arr)
    P.solve(b, x, rtol=1e-12)
    k = np.fft.fftfreq(n) * 2 * np.pi
    lam = sum(np.meshgrid(*[(2 * np.cos(k) - 2) * n * n] * 3, indexing="ij"))
    lam[0, 0, 0] = 1.0
    want = np.real(np.fft.ifftn(np.fft.fftn(b_dense) / lam))
    want -= want.mean()
    got = x[0].to_numpy()[flat]
    assert np.max(np.abs(got - want[G[:, 0], G[:, 1], G[:, 2]])) < 1e-9 * np.max(np.abs(want))


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
def test_direct_bottom_solves_the_level_as_a_dense_stencil_says(periodic):
    """The factorised coarsest level (`tifish.amr.bottom`) against the 7-point Laplacian
    applied by NumPy to the dense array (mirror images at walls, wraps on periodic axes)."""
    import numpy as np

    from tifish.amr import device
    from tifish.amr.bottom import DirectBottom
    from tifish.amr.layout import LevelLayout

    cells, B, h = (12, 6, 10), 2, 0.1
    nb = np.asarray(cells) // B
    blocks = np.stack(np.meshgrid(*[np.arange(k) for k in nb], indexing="ij"), -1).reshape(-1, 3)
    lay = LevelLayout(h, cells, B, 1, blocks, periodic)
    flat, G = lay.interior_cells()
    rng = np.random.default_rng(4)
    rhs = np.zeros(lay.size)
    rhs[flat] = rng.standard_normal(len(flat))
    rhs[flat] -= rhs[flat].mean()
    x = device.real_array(np.zeros(lay.size), ti.f64)
    DirectBottom(lay).solve(x, device.real_array(rhs, ti.f64))
    dense = np.zeros(cells)
    dense[tuple(G.T)] = x.to_numpy()[flat]
    padded = np.pad(dense, 1, mode="edge")
    for a in range(3):
        if periodic[a]:
            sl = [slice(None)] * 3
            lo, hi = list(sl), list(sl)
            lo[a], hi[a] = 0, -1
            src_lo, src_hi = list(sl), list(sl)
            src_lo[a], src_hi[a] = -2, 1
            padded[tuple(lo)] = padded[tuple(src_lo)]
            padded[tuple(hi)] = padded[tuple(src_hi)]
    c = padded[1:-1, 1:-1, 1:-1]
    lap = (padded[2:, 1:-1, 1:-1] + padded[:-2, 1:-1, 1:-1] + padded[1:-1, 2:, 1:-1]
           + padded[1:-1, :-2, 1:-1] + padded[1:-1, 1:-1, 2:] + padded[1:-1, 1:-1, :-2]
           - 6 * c) / h ** 2
    want = np.zeros(cells)
    want[tuple(G.T)] = rhs[flat]
    assert np.abs(lap - want).max() < 1e-9 * np.abs(want).max()
    assert abs(dense.mean()) < 1e-12
