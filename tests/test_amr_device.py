"""Device arrays of the hierarchy (tifish.amr.device): tables hold what was uploaded, zeroed
arrays are zero even in memory a freed array left behind."""
import numpy as np
import taichi as ti

import tifish
from tifish.amr import device


def test_tables_hold_their_values_and_zeros_are_zero():
    tifish.init(arch="cpu", precision="f64", quiet=True)
    rng = np.random.default_rng(0)
    idx = rng.integers(-2 ** 31, 2 ** 31 - 1, size=10_000)
    val = rng.normal(size=10_000)
    assert np.array_equal(device.index_array(idx).to_numpy(), idx.astype(np.int32))
    assert np.array_equal(device.real_array(val, ti.f64).to_numpy(), val)
    assert device.index_array(np.zeros(0)).shape == (1,)
    for _ in range(3):       # freed memory with values in it, then zeroed arrays
        junk = device.real_array(np.full(200_000, 7.5), ti.f64)
        del junk
        z = device.zeros(200_000, ti.f64).to_numpy()
        assert z.shape == (200_000,) and not np.any(z)
