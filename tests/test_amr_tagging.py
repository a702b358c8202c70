"""Tagging, buffers and nesting (tifish.amr.tagging) against brute-force enumeration."""
import itertools

import numpy as np
import pytest

from tifish.amr.hierarchy import Hierarchy
from tifish.amr.tagging import (TagRule, adapted_hierarchy, body_blocks, box_blocks,
                                vorticity_blocks)


def _brute_blocks(lo, hi, block):
    out = set()
    for a, b in zip(lo, hi):
        for c in itertools.product(*[range(a[k], b[k] + 1) for k in range(3)]):
            out.add(tuple(np.floor_divide(c, block)))
    return out


def test_box_blocks_are_the_blocks_of_every_cell_in_the_boxes():
    rng = np.random.default_rng(3)
    lo = rng.integers(-5, 40, (12, 3))
    hi = lo + rng.integers(0, 14, (12, 3))
    got = {tuple(b) for b in box_blocks(lo, hi, 8)}
    assert got == _brute_blocks(lo, hi, 8)


def test_body_blocks_hold_every_cell_within_the_pad_of_a_point():
    rng = np.random.default_rng(4)
    h, pad = 0.1, 3
    pts = rng.uniform(2.0, 4.0, (30, 3))
    got = {tuple(b) for b in body_blocks(pts, np.zeros(3), h, 8, pad, np.array([8, 8, 8]),
                                         (False,) * 3)}
    cells = np.floor(pts / h).astype(int)
    want = set()
    for c in cells:   # cells whose centre's index lies within pad of the point's cell
        for d in itertools.product(range(-pad - 1, pad + 2), repeat=3):
            g = c + np.asarray(d)
            s = pts[(cells == c).all(1)][0] / h
            if np.all(np.abs(g + 0.5 - s) <= pad + 0.5):
                want.add(tuple(g // 8))
    assert want <= got
    # and nothing farther than the pad, the binning cube (block/2) and half a block
    for b in got:
        centre = (np.asarray(b) + 0.5) * 8
        assert np.min(np.max(np.abs(pts / h - centre), axis=1)) <= pad + 4 + 4 + 1e-9


def test_a_body_at_the_wall_is_refused_and_wall_vorticity_is_dropped():
    counts = np.array([6, 6, 6])
    with pytest.raises(ValueError, match="sides"):
        body_blocks(np.array([[0.05, 2.0, 2.0]]), np.zeros(3), 0.1, 8, 2, counts,
                    (False,) * 3)
    b = vorticity_blocks(np.array([[0, 10, 10], [10, 10, 10]]), 2, 8, 2, counts,
                         (False,) * 3)
    assert len(b) and np.all(b >= 1) and np.all(b <= 4)
    # periodic axes wrap instead
    b = body_blocks(np.array([[0.05, 2.0, 2.0]]), np.zeros(3), 0.1, 8, 2, counts,
                    (True, False, False))
    assert 5 in b[:, 0] and 0 in b[:, 0]


@pytest.mark.parametrize("ratio", [2, 4])
def test_adapted_levels_nest_with_two_cells_and_cover_every_tag(ratio):
    hier = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, [((0.3,) * 3, (0.7,) * 3),
                                                          ((0.45,) * 3, (0.55,) * 3)],
                                refine_ratio=ratio, block=8, periodic=(False,) * 3)
    rng = np.random.default_rng(5)
    tags = [rng.integers(5, 11, (6, 3)), rng.integers(16 * ratio // 2 - 2,
                                                       16 * ratio // 2 + 2, (6, 3))]
    h_f = hier.levels[2].h
    pts = rng.uniform(0.45, 0.55, (10, 3))
    rule = TagRule((1.0, 1.0), body_pad=4, buffer=2, nesting=2)
    new = adapted_hierarchy(hier, tags, pts, rule)
    r = ratio
    for l in (1, 2):
        fine, crs = new.levels[l], new.levels[l - 1]
        # every tagged cell of level l-1 is refined on level l
        assert fine.covers(tags[l - 1] * r).all()
        # nesting: each fine cell's coarse cell grown by 2 lies on the coarse level
        _, G = fine.interior_cells()
        C = np.unique(G // r, axis=0)
        for d in itertools.product((-2, 0, 2), repeat=3):
            assert crs.covers(C + np.asarray(d)).all()
    s = np.floor(pts / h_f).astype(int)
    for d in itertools.product((-4, 4), repeat=3):
        assert new.levels[2].covers(s + np.asarray(d)).all()
