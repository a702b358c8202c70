"""Multigrid levels of the composite Poisson solver (`tifish.amr.poisson`): one level's arrays
and links, and the uniform chain that continues below level 0."""
from __future__ import annotations

import numpy as np

from tifish.amr import device
from tifish.amr.hierarchy import level0_block
from tifish.amr.layout import LevelLayout
from tifish.kernels import amr as K


class MGLevel:
    """One multigrid level: a layout, its correction ``e``, right-hand side ``rhs`` and
    scratch ``res``, its block kernels (`tifish.kernels.amr.for_layout`), and its tables to
    the ghost parent and the next coarser MG level."""

    def __init__(self, layout: LevelLayout, dtype, amr_level: int, kind: str = "amr"):
        self.layout = layout
        self.amr_level = amr_level       # the refinement level this one serves
        self.kind = kind                 # "amr", "half" (ratio-4 intermediate), "uniform"
        self.e = device.level_array(layout, dtype)
        self.rhs = device.level_array(layout, dtype)
        self.res = device.level_array(layout, dtype)
        self.kernels = K.for_layout(layout)     # compiled for this layout if its blocks are large
        self.ghost_parent: MGLevel | None = None
        self.coarse: MGLevel | None = None
        self.ghosts_face = self.ghosts_all = None
        self.reflux = None

    def args(self):
        lv = self.layout
        return lv.n_blocks, lv.block, lv.n, lv.ghost


def coarse_chain(lay0: LevelLayout, dtype) -> list:
    """Uniform levels below level 0 (all blocks present), each coarser by 2, while
    every side stays even: the uniform multigrid continues on the same block kernels."""
    out, lay = [], lay0
    while all(c % 4 == 0 for c in lay.cells) and min(lay.cells) >= 4:
        cells = tuple(c // 2 for c in lay.cells)
        # the largest even block that divides the coarser sides (they are even)
        B = level0_block(cells, max(lay.block // 2, 2))
        nb = np.asarray(cells) // B
        blocks = np.stack(np.meshgrid(*[np.arange(k) for k in nb], indexing="ij"),
                          -1).reshape(-1, 3)
        lay = LevelLayout(2 * lay.h, cells, B, 1, blocks, lay.periodic)
        out.append(MGLevel(lay, dtype, 0, "uniform"))
    return out
