"""Face images beyond the box's sides (tifish.amr.side_images) against the rules written out
by hand: odd normal component at a wall's face, clamped at an outflow, twice the side value
less the image at an inflow; tangential odd at no-slip, even at free slip."""
import numpy as np

from tifish.amr.layout import LevelLayout
from tifish.amr.side_images import FREESLIP, INFLOW, NOSLIP, OUTFLOW, side_images


def _level():
    return LevelLayout(0.1, (8, 8, 8), 8, 2, np.zeros((1, 3), dtype=np.int64),
                       (False, True, True))


def _terms(F, axis, lo, hi=NOSLIP):
    sides = [lo, hi, 0, 0, 0, 0]
    return [(f.tolist(), w.tolist()) for f, w in side_images(_level(), np.array(F), axis, sides)]


def test_normal_component_at_each_side_kind():
    # the x face at i = -2 lies two faces below the wall face i = 0: its image is i = 2
    assert _terms([[-2, 3, 3]], 0, NOSLIP) == [([[2, 3, 3]], [-1.0])]
    assert _terms([[-2, 3, 3]], 0, OUTFLOW) == [([[0, 3, 3]], [1.0])]
    inflow = _terms([[-2, 3, 3]], 0, INFLOW)
    assert ([[0, 3, 3]], [2.0]) in inflow and ([[2, 3, 3]], [-1.0]) in inflow
    # the top side: face 8 is the wall face, face 10 images onto 6
    assert _terms([[10, 3, 3]], 0, NOSLIP, NOSLIP) == [([[6, 3, 3]], [-1.0])]


def test_tangential_component_mirrors_about_the_side():
    # a y face in the cell column i = -1 mirrors onto i = 0 (the cell-centred mirror)
    assert _terms([[-1, 3, 3]], 1, NOSLIP) == [([[0, 3, 3]], [-1.0])]
    assert _terms([[-1, 3, 3]], 1, FREESLIP) == [([[0, 3, 3]], [1.0])]
    assert _terms([[-2, 3, 3]], 1, OUTFLOW) == [([[1, 3, 3]], [1.0])]
    # faces inside the box are their own value
    assert _terms([[4, 3, 3]], 1, NOSLIP) == [([[4, 3, 3]], [1.0])]
