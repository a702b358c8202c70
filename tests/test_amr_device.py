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


def test_host_copies_equal_taichis():
    """Uploads and downloads through the host view are Taichi's from_numpy/to_numpy, for
    each type the hierarchy uses (and on the CPU they do go through the view)."""
    tifish.init(arch="cpu", precision="f64", quiet=True)
    rng = np.random.default_rng(2)
    for dtype, values in ((ti.f64, rng.normal(size=5000)),
                          (ti.f32, rng.normal(size=5000).astype(np.float32)),
                          (ti.i32, rng.integers(-1000, 1000, size=5000).astype(np.int32))):
        a = ti.ndarray(dtype, shape=(5000,))
        assert device.host_view(a) is not None
        device.upload(a, values)
        assert np.array_equal(a.to_numpy(), values)
        b = ti.ndarray(dtype, shape=(5000,))
        b.from_numpy(values[::-1].copy())
        got = device.download(b)
        assert np.array_equal(got, values[::-1]) and got.dtype == values.dtype
        got[0] += 1        # a copy, not the array's memory
        assert b.to_numpy()[0] == values[-1]
