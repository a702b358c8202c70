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

