"""The level hierarchy: level 0 covers the box, each finer level `refine_ratio` times finer.

Level 0 is stored as blocks too (all of them present), so one set of block kernels serves
every level; its bottom solve hands the blocks to the dense uniform multigrid. Finer levels
are given as block lists (from boxes here, from tagging in the adaptive solver) and must nest
properly: every cell of level l+1, grown by one cell of level l in every direction (diagonals
included), lies on level l, except where it leaves the box through a wall.
"""
from __future__ import annotations

import numpy as np

from tifish.amr.ghosts import NestingError
from tifish.amr.layout import LevelLayout


#: Largest block of level 0 (which is dense): with two ghost layers an 8³ block carries 1.7
#: ghost values per cell, a 16³ block 0.95, a 6³ block (48 × 36 × 36 cells) 3.6.
LEVEL0_BLOCK = 16


def level0_block(cells: tuple[int, int, int], block: int) -> int:
    """The largest even block size ≤ ``block`` that divides every side of level 0."""
    for b in range(block - block % 2, 1, -2):
        if all(c % b == 0 for c in cells):
            return b
    raise ValueError(f"level-0 cells {cells} have no common even divisor")


class Hierarchy:
    """Levels 0..L of cubic cells. cells0: level-0 cell counts; h0: level-0 edge (m);
    origin: lower corner of the box (m); refine_ratio: 2 or 4; block: B of the finer levels;
    ghost: ghost layers; periodic: per axis; fine_blocks: block coordinates (nb, 3) of
    levels 1..L (in units of B cells of that level)."""

    def __init__(self, cells0: tuple[int, int, int], h0: float, refine_ratio: int = 4,
                 block: int = 8, ghost: int = 2, periodic=(True, True, True),
                 fine_blocks: list[np.ndarray] = (), origin=(0.0, 0.0, 0.0)):
        if refine_ratio not in (2, 4):
            raise ValueError(f"refine_ratio must be 2 or 4, not {refine_ratio}")
        if block % refine_ratio:
            raise ValueError(f"block size {block} must be a multiple of the ratio")
        self.refine_ratio = int(refine_ratio)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.periodic = tuple(bool(p) for p in periodic)
        cells0 = tuple(int(c) for c in cells0)
        # level 0 is dense: larger blocks where its sides allow (a smaller ghost share)
        b0 = level0_block(cells0, max(block, LEVEL0_BLOCK))
        nb0 = np.asarray(cells0) // b0
        all0 = np.stack(np.meshgrid(*[np.arange(n) for n in nb0], indexing="ij"),
                        -1).reshape(-1, 3)
        self.levels = [LevelLayout(float(h0), cells0, b0, ghost, all0, self.periodic)]
        for blocks in fine_blocks:
            prev = self.levels[-1]
            cells = tuple(c * refine_ratio for c in prev.cells)
            self.levels.append(LevelLayout(prev.h / refine_ratio, cells, block, ghost,
                                           np.asarray(blocks).reshape(-1, 3), self.periodic))
        self.check_nesting()

    @classmethod
    def from_boxes(cls, cells0, h0, boxes, **kw) -> "Hierarchy":
        """Levels 1..L covering the boxes ``[(lo, hi), ...]`` (m, relative to the origin),
        rounded outwards to whole blocks."""
        ratio = kw.get("refine_ratio", 4)
        block = kw.get("block", 8)
        blocks, h = [], float(h0)
        cells = np.asarray(cells0)
        for lo, hi in boxes:
            h /= ratio
            cells = cells * ratio
            lo_c = np.floor(np.asarray(lo) / h + 1e-9).astype(np.int64)
            hi_c = np.ceil(np.asarray(hi) / h - 1e-9).astype(np.int64)
            b_lo = np.clip(lo_c // block, 0, cells // block - 1)
            b_hi = np.clip((hi_c - 1) // block, 0, cells // block - 1)
            rng = [np.arange(b_lo[a], b_hi[a] + 1) for a in range(3)]
            blocks.append(np.stack(np.meshgrid(*rng, indexing="ij"), -1).reshape(-1, 3))
        return cls(cells0, h0, fine_blocks=blocks, **kw)

    def signature(self) -> tuple:
        """Hashable: the ratio, the box's origin and every level's `LevelLayout.signature`."""
        return (self.refine_ratio, tuple(self.origin), self.periodic,
                tuple(lay.signature() for lay in self.levels))

    @property
    def n_levels(self) -> int:
        return len(self.levels)

    @property
    def finest(self) -> LevelLayout:
        return self.levels[-1]

    def check_nesting(self) -> None:
        """Raise `NestingError` unless every level l+1 lies inside level l with a margin of
        one level-l cell (walls excepted)."""
        r = self.refine_ratio
        for l in range(1, self.n_levels):
            fine, crs = self.levels[l], self.levels[l - 1]
            if fine.n_blocks == 0:
                continue
            nbc = fine.block // r
            lo = fine.blocks * nbc - 1
            span = np.arange(nbc + 2)
            d = np.stack(np.meshgrid(span, span, span, indexing="ij"), -1).reshape(-1, 3)
            C = (lo[:, None, :] + d[None]).reshape(-1, 3)
            keep = np.ones(len(C), dtype=bool)
            for a in range(3):
                if not self.periodic[a]:
                    keep &= (C[:, a] >= 0) & (C[:, a] < crs.cells[a])
            C = crs.wrap(C[keep])
            if not crs.covers(C).all():
                raise NestingError(f"level {l} is not properly nested in level {l - 1} "
                                   "(it needs one coarser cell of margin)")

    def cells_per_level(self) -> list[int]:
        """Cells of each level (covered ones included)."""
        return [lv.n_cells for lv in self.levels]

    def active_cells_per_level(self) -> list[int]:
        """Cells of each level not covered by a finer one (the composite grid's unknowns)."""
        r3 = self.refine_ratio ** 3
        out = []
        for l, lv in enumerate(self.levels):
            covered = self.levels[l + 1].n_cells // r3 if l + 1 < self.n_levels else 0
            out.append(lv.n_cells - covered)
        return out
