"""The factorised coarsest multigrid level (tifish.amr.bottom) against a dense NumPy stencil."""
import pytest
import taichi as ti

import tifish


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


@pytest.mark.parametrize("separable", [True, False])
@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
def test_direct_bottom_solves_the_level_as_a_dense_stencil_says(periodic, separable):
    """The coarsest level solved directly (`tifish.amr.bottom`: fast diagonalisation and
    the sparse LU) against the 7-point Laplacian applied by NumPy to the dense array
    (mirror images at walls, wraps on periodic axes)."""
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
    bottom = DirectBottom(lay, separable=separable)
    assert (bottom.separable is not None) == separable
    bottom.solve(x, device.real_array(rhs, ti.f64))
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
