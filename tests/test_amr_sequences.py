"""tifish.amr.sequences: the composite solver's launch sequences give the same numbers
launched from Python or replayed from graphs, and record without launching."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _solver():
    from tifish.amr.hierarchy import Hierarchy
    from tifish.amr.poisson import CompositePoisson

    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    hier = Hierarchy.from_boxes((16, 16, 4), L / 16, [(0.3 * size, 0.7 * size)])
    return CompositePoisson(hier, ti.f64)


def _random(P, seed):
    rng = np.random.default_rng(seed)
    v = P.new_vector()
    for a in v:
        a.from_numpy(rng.standard_normal(a.shape[0]))
    return v


def _interior(P, v):
    return [a.to_numpy()[lay.interior_cells()[0]] for a, lay in zip(v, P.hier.levels)]


def test_v_cycle_and_residual_replayed_equal_the_direct_launches():
    P = _solver()
    r = _random(P, 1)
    out = {}
    for replay in (False, True):
        P.replay = replay
        z = P.new_vector()
        P.vcycle(r, z)
        x = _random(P, 2)
        res = P.new_vector()
        norm = P.residual_norm(x, r, res)
        out[replay] = (_interior(P, z), _interior(P, res), norm)
    for a, b in zip(out[False][0] + out[False][1], out[True][0] + out[True][1]):
        np.testing.assert_array_equal(a, b)
    assert out[False][2] == out[True][2] > 0


def test_sequences_record_without_launching():
    from tifish.amr import sequences as S
    from tifish.amr.replay import Launches

    P = _solver()
    r, z = _random(P, 3), P.new_vector()
    rng = np.random.default_rng(4)
    for m in P.mg:                      # a fill launched now would change these
        m.e.from_numpy(rng.standard_normal(m.e.shape[0]))
    before = [m.e.to_numpy().copy() for m in P.mg] + [a.to_numpy().copy() for a in z]
    down, up = Launches(), Launches()
    S.down(P, down, r)
    S.up(P, up, z)            # a fresh record that begins with a ghost fill
    after = [m.e.to_numpy() for m in P.mg] + [a.to_numpy() for a in z]
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
    first_up = up.calls[0][0]._primal.func.__name__
    assert first_up in ("fill_ghosts", "ghost_copy", "ghost_fill")
    names = [k._primal.func.__name__ for k, _ in down.calls + up.calls]
    assert names[0] == "axpby_interior"
    assert names.count("prolong_add") == len(P.mg) - 1
