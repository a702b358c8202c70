"""Block pool layout and index (tifish.amr.layout), checked against brute force."""
import numpy as np
import pytest

from tifish.amr.layout import LevelLayout


def _layout(periodic=(True, False, True)):
    blocks = np.array([[0, 0, 0], [1, 0, 0], [2, 1, 1], [0, 2, 1]])
    return LevelLayout(0.1, (24, 24, 16), 8, 2, blocks, periodic)


def test_locate_matches_brute_force():
    lay = _layout()
    rng = np.random.default_rng(1)
    G = rng.integers(0, [24, 24, 16], size=(500, 3))
    got = lay.locate(G)
    for g, f in zip(G, got):
        b = g // 8
        slots = [s for s, bb in enumerate(lay.blocks) if np.all(bb == b)]
        if not slots:
            assert f == -1
        else:
            loc = g - b * 8 + 2
            assert f == ((slots[0] * 12 + loc[0]) * 12 + loc[1]) * 12 + loc[2]


def test_wrap_periodic_and_mirror():
    lay = _layout((True, False, True))
    G = np.array([[-1, -1, 16], [24, 24, -2]])
    assert lay.wrap(G).tolist() == [[23, 0, 0], [0, 23, 14]]


def test_index_memory_is_per_active_block():
    lay = _layout()
    assert lay.index_bytes() == 8 * lay.n_blocks


def test_bad_blocks_rejected():
    with pytest.raises(ValueError):
        LevelLayout(0.1, (16, 16, 16), 8, 2, np.array([[0, 0, 0], [0, 0, 0]]), (True,) * 3)
    with pytest.raises(ValueError):
        LevelLayout(0.1, (16, 16, 16), 8, 2, np.array([[2, 0, 0]]), (True,) * 3)
