"""The composite Poisson solver's host tables (tifish.amr.poisson_tables) against a count of
the hierarchy's cells by hand."""
import numpy as np

from tifish.amr.hierarchy import Hierarchy
from tifish.amr.poisson_tables import composite_tables


def test_valid_cells_are_the_uncovered_ones():
    hier = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, [((0.25,) * 3, (0.75,) * 3)],
                                refine_ratio=2, block=8)
    t = composite_tables(hier)
    coarse, fine = hier.levels
    # level 1 covers the middle 8³ coarse cells; every fine cell is valid
    assert t["masks"][0].sum() == 16 ** 3 - 8 ** 3
    assert t["masks"][1].sum() == fine.n_blocks * fine.block ** 3 == 16 ** 3
    pflat, cflat = t["covered"][1]
    assert len(pflat) == 8 ** 3 and cflat.shape == (8 ** 3, 8)
    assert len(np.unique(cflat)) == 16 ** 3
    # the coarse-fine boundary: 6 sides of 8² coarse faces
    assert t["reflux"][1].n_faces == 6 * 8 * 8
