"""tifish.amr.replay: launches recorded once and replayed from a compiled graph give the
numbers the same launches give from Python."""
import numpy as np
import pytest
import taichi as ti

import tifish


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _sequence(launch, x, y, out):
    from tifish.kernels import amr as K

    n = x.shape[0]
    launch(K.axpby, x, y, out, 2.0, -0.5)        # out = 2x - y/2
    launch(K.axpby, out, out, y, 1.0, 1.0)       # y = 2 out (one array as two arguments)
    launch(K.axpby, y, x, out, 0.25, 3.0)        # out = y/4 + 3x
    assert n == out.shape[0]


def test_replay_is_bitwise_the_direct_launches_with_new_inputs():
    from tifish.amr.replay import Launches, direct

    rng = np.random.default_rng(3)
    vals = [rng.standard_normal(50) for _ in range(4)]
    arrays = [ti.ndarray(ti.f64, shape=(50,)) for _ in range(6)]
    x0, y0, out0, x1, y1, out1 = arrays
    rec = Launches({"x": x0, "y": y0, "out": out0})
    _sequence(rec, x0, y0, out0)
    rec.compile()
    for x, y, out in ((x0, y0, out0), (x1, y1, out1)):
        x.from_numpy(vals[0])
        y.from_numpy(vals[1])
    _sequence(direct, x0, y0, out0)
    rec.run(x=x1, y=y1, out=out1)                  # the recorded sequence on other arrays
    np.testing.assert_array_equal(out1.to_numpy(), out0.to_numpy())
    np.testing.assert_array_equal(y1.to_numpy(), y0.to_numpy())
    # and against NumPy
    want_out = 2 * vals[0] - vals[1] / 2
    want = (2 * want_out) / 4 + 3 * vals[0]
    np.testing.assert_allclose(out1.to_numpy(), want, rtol=1e-15)


def test_recording_launches_nothing_and_compiled_sequences_are_closed():
    from tifish.amr.replay import Launches

    x, y, out = (ti.ndarray(ti.f64, shape=(8,)) for _ in range(3))
    x.from_numpy(np.arange(8.0))
    rec = Launches()
    _sequence(rec, x, y, out)
    assert len(rec.calls) == 3
    np.testing.assert_array_equal(out.to_numpy(), 0.0)        # nothing ran yet
    rec.compile()
    with pytest.raises(RuntimeError, match="replayed"):
        rec(None)
    rec.run()
    np.testing.assert_allclose(out.to_numpy(), 4.0 * np.arange(8.0))   # 2x, 4x, x + 3x


def test_a_graph_of_the_same_structure_is_compiled_once_and_runs_on_its_own_arrays():
    """Two recordings of the same launches on other arrays (and scalars) share one compiled
    graph, and each replay gives what direct launches of its own arguments give."""
    from tifish.amr.replay import Launches, Scalar
    from tifish.kernels import amr as K

    def record(x, y, out, a):
        rec = Launches({"x": x})
        rec(K.axpby, x, y, out, Scalar("a"), a)
        return rec.compile()

    arrays = [[ti.ndarray(ti.f64, shape=(6,)) for _ in range(3)] for _ in range(2)]
    for k, (x, y, out) in enumerate(arrays):
        x.from_numpy(np.arange(6.0) + k)
        y.from_numpy(np.full(6, 10.0 * (k + 1)))
    first = record(*arrays[0], 0.5)
    second = record(*arrays[1], 0.25)
    assert second.graph is first.graph
    first.run(x=arrays[0][0], a=2.0)
    second.run(x=arrays[1][0], a=3.0)
    np.testing.assert_array_equal(arrays[0][2].to_numpy(), 2.0 * np.arange(6.0) + 0.5 * 10.0)
    np.testing.assert_array_equal(arrays[1][2].to_numpy(),
                                  3.0 * (np.arange(6.0) + 1) + 0.25 * 20.0)
