"""Which blocks each finer level holds: tags from the vorticity and the body, a buffer, and
proper nesting (the adaptive hierarchy).

- Vorticity: a cell of level l is tagged for level l+1 when |ω| there exceeds
  ``thresholds[l]`` (1/s; the paper: 1, 25 and 250 1/s for its levels 2, 3 and 4). The fine
  cells under a tagged cell, grown by ``buffer`` cells of level l+1, are refined.
- Body: the finest level holds every cell within ``body_pad`` finest cells of any of the
  given points (the immersed boundary's points and the skin samples at every time until
  the next regrid: the prescribed motion says where the body will be).
- A block is refined when any of its cells is; then, finest level down, every level holds
  the cells of the next finer one grown by ``nesting`` of its own cells (2: the quadratic
  coarse-fine stencils and the upwind ghosts then never reach two levels down).
- Blocks may not touch a non-periodic side of the box (a refined level there is not built):
  vorticity tags there are dropped, a body there is an error.

Everything here is host-side set arithmetic on block coordinates (vectorised NumPy); the
vorticity itself is a kernel (`tifish.kernels.amr_tag`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.amr.hierarchy import Hierarchy


@dataclass(frozen=True)
class TagRule:
    """thresholds: per level l < L, the |ω| (1/s) above which level l+1 is made (inf: only
    what nesting needs); body_pad: finest cells around the body's points; buffer: cells of
    the level being made around vorticity tags; nesting: level-l cells around level l+1."""

    thresholds: tuple
    body_pad: int = 6
    buffer: int = 4
    nesting: int = 2


def unique_rows(a: np.ndarray) -> np.ndarray:
    """The distinct rows of an integer array (m, k), sorted (one 1-D sort of linear keys:
    np.unique(axis=0) sorts rows lexicographically, minutes for millions of points)."""
    a = np.asarray(a, dtype=np.int64).reshape(len(a), -1)
    if len(a) == 0:
        return a
    lo = a.min(0)
    span = a.max(0) - lo + 1
    key = np.zeros(len(a), dtype=np.int64)
    for j in range(a.shape[1]):
        key = key * span[j] + (a[:, j] - lo[j])
    _, first = np.unique(key, return_index=True)
    return a[first]


def box_blocks(lo: np.ndarray, hi: np.ndarray, block: int) -> np.ndarray:
    """Unique block coordinates (m, 3) covering the cell boxes lo..hi (inclusive, (n, 3))."""
    if len(lo) == 0:
        return np.zeros((0, 3), dtype=np.int64)
    # many boxes share their block range (points close together): one per range
    ranges = unique_rows(np.concatenate([np.floor_divide(lo, block),
                                         np.floor_divide(hi, block)], axis=1))
    lo_b, hi_b = ranges[:, :3], ranges[:, 3:]
    span = int(np.max(hi_b - lo_b)) + 1
    out = []
    for d in np.ndindex(span, span, span):
        b = lo_b + np.asarray(d)
        out.append(b[np.all(b <= hi_b, axis=1)])
    return unique_rows(np.concatenate(out))


def inside(blocks: np.ndarray, counts: np.ndarray, periodic) -> tuple[np.ndarray, np.ndarray]:
    """(blocks wrapped on periodic axes and kept off the non-periodic sides, whether each
    input block was kept)."""
    b = np.array(blocks, dtype=np.int64, copy=True).reshape(-1, 3)
    keep = np.ones(len(b), dtype=bool)
    for a in range(3):
        if periodic[a]:
            b[:, a] %= counts[a]
        else:
            keep &= (b[:, a] >= 1) & (b[:, a] <= counts[a] - 2)
    return b, keep


def _cubes(points: np.ndarray, origin: np.ndarray, h: float, block: int
           ) -> tuple[np.ndarray, int]:
    """(the distinct cubes (m, 3) of q = block/2 cells, spacing h, holding ``points``, q)."""
    s = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - origin) / h
    q = max(block // 2, 1)
    return unique_rows(np.floor_divide(np.floor(s).astype(np.int64), q)), q


def body_cubes(points: np.ndarray, origin: np.ndarray, h: float, block: int) -> np.ndarray:
    """The centres (m, 3) m of the cubes of block/2 cells (spacing h) that hold
    ``points`` (P, 3) m: `body_blocks` of them is `body_blocks` of the points."""
    cube, q = _cubes(points, origin, h, block)
    return np.asarray(origin) + (cube * q + 0.5 * q) * h


def body_blocks(points: np.ndarray, origin: np.ndarray, h: float, block: int, pad: int,
                counts: np.ndarray, periodic) -> np.ndarray:
    """Blocks of the finest level (spacing h) holding every cell within ``pad`` cells of
    ``points`` (P, 3) m (the points are first binned into cubes of block/2 cells, and each
    cube's cells grown by the pad: a superset, at a cost that does not grow with P)."""
    cube, q = _cubes(points, origin, h, block)
    lo = cube * q - pad
    hi = cube * q + q - 1 + pad
    b, keep = inside(box_blocks(lo, hi, block), counts, periodic)
    if not keep.all():
        raise ValueError("the body comes within reach of the box's sides: the finest level "
                         "cannot follow it there; enlarge the box (its margin)")
    return unique_rows(b)


def vorticity_blocks(G: np.ndarray, r: int, block: int, buffer: int, counts: np.ndarray,
                     periodic) -> np.ndarray:
    """Blocks of level l+1 over the tagged level-l cells G (m, 3), grown by ``buffer``
    cells of level l+1."""
    G = np.asarray(G, dtype=np.int64).reshape(-1, 3)
    b, keep = inside(box_blocks(G * r - buffer, G * r + r - 1 + buffer, block), counts,
                     periodic)
    return unique_rows(b[keep]) if keep.any() else np.zeros((0, 3), dtype=np.int64)


def nesting_blocks(fine_blocks: np.ndarray, fine_block: int, r: int, block: int, margin: int,
                   counts: np.ndarray, periodic) -> np.ndarray:
    """Blocks of level l holding level l+1's blocks grown by ``margin`` level-l cells."""
    nbc = fine_block // r
    lo = fine_blocks * nbc - margin
    hi = (fine_blocks + 1) * nbc - 1 + margin
    b, keep = inside(box_blocks(lo, hi, block), counts, periodic)
    if not keep.all():
        raise ValueError("a refined level's nesting margin reaches the box's sides; "
                         "enlarge the box (its margin)")
    return unique_rows(b)


def adapted_hierarchy(hier: Hierarchy, tagged_cells: list, body_points: np.ndarray,
                      rule: TagRule) -> Hierarchy:
    """The hierarchy (same level 0, same number of levels) that ``rule`` makes from the
    vorticity-tagged cells ``tagged_cells[l]`` (global cells (m, 3) of level l, l < L) and
    the body's points (m) on the finest level."""
    L = hier.n_levels - 1
    r = hier.refine_ratio
    levels = hier.levels
    blocks = [None] * (L + 1)
    for l in range(L, 0, -1):
        lay = levels[l]
        counts = lay.block_counts
        parts = [vorticity_blocks(tagged_cells[l - 1], r, lay.block, rule.buffer, counts,
                                  hier.periodic)]
        if l == L:
            parts.append(body_blocks(body_points, hier.origin, lay.h, lay.block,
                                     rule.body_pad, counts, hier.periodic))
        else:
            parts.append(nesting_blocks(blocks[l + 1], levels[l + 1].block, r, lay.block,
                                        rule.nesting, counts, hier.periodic))
        blocks[l] = unique_rows(np.concatenate(parts))
    return Hierarchy(levels[0].cells, levels[0].h, refine_ratio=r, block=levels[-1].block,
                     ghost=levels[0].ghost, periodic=hier.periodic,
                     fine_blocks=blocks[1:], origin=hier.origin)
