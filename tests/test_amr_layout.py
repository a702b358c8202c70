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


def test_dense_lookup_and_binary_search_agree(monkeypatch):
    """The dense look-up copy answers as the sorted keys do (in, out of the level, outside
    the box on every side), and a box too big for it falls back to the search."""
    import numpy as np

    from tifish.amr import layout as L

    rng = np.random.default_rng(1)
    cells = (64, 48, 40)
    nb = np.array(cells) // 8
    blocks = np.unique(rng.integers(0, nb, size=(60, 3)), axis=0)
    q = rng.integers(-2, nb.max() + 2, size=(5000, 3))
    fast = L.LevelLayout(0.1, cells, 8, 2, blocks, (False,) * 3)
    assert fast.lookup_bytes() == 4 * int(np.prod(nb))
    monkeypatch.setattr(L, "DENSE_LOOKUP_MAX", 10)
    slow = L.LevelLayout(0.1, cells, 8, 2, blocks, (False,) * 3)
    assert slow.lookup_bytes() == 0 and slow._lookup() is None
    got, want = fast.slot_of_block(q), slow.slot_of_block(q)
    # brute force: a dictionary of the blocks
    table = {tuple(b): s for s, b in enumerate(slow.blocks)}
    brute = np.array([table.get(tuple(b), -1) for b in q])
    np.testing.assert_array_equal(got, brute)
    np.testing.assert_array_equal(want, brute)


@pytest.mark.parametrize("periodic", [(True, False, True), (False, False, False)])
def test_neighbour_slots_match_brute_force(periodic):
    """Every block's 27 neighbour slots against a search of the block list (wrapped on the
    periodic axes, -1 outside the box or off the level)."""
    lay = _layout(periodic)
    nbr = lay.neighbour_slots()
    nb = lay.block_counts
    for s, b in enumerate(lay.blocks):
        for col, d in enumerate(np.ndindex(3, 3, 3)):
            c = b + np.asarray(d) - 1
            inside = True
            for a in range(3):
                if periodic[a]:
                    c[a] %= nb[a]
                elif not 0 <= c[a] < nb[a]:
                    inside = False
            want = -1
            if inside:
                hit = [t for t, bb in enumerate(lay.blocks) if np.all(bb == c)]
                want = hit[0] if hit else -1
            assert nbr[s, col] == want
            assert lay.neighbour_column(np.asarray(d) - 1) == col
