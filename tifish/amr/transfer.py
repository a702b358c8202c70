"""Transfers between a level and its coarser parent, as flat-index tables built on the host.

- `restriction_table`: every parent cell covered by the child and its r³ children (the
  volume average: covered coarse cells hold the restriction of the fine solution).
- `prolongation_table`: every child cell and the 8 parent cells of the trilinear
  (cell-centred) interpolation around it, read in the ghosted block of the parent cell that
  holds the child, so a parent ghost layer filled beforehand serves the child's edge.
- `reflux_table`: every coarse-fine face seen from the coarse side: the valid coarse cell,
  the covered coarse cell across the face, and the r² fine cells with their face ghosts,
  grouped by direction so a pass over one direction writes each coarse cell once. The coarse
  flux across such a face is replaced by the mean of the r² fine fluxes (fine faces are
  authoritative), which makes the composite divergence theorem exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.amr.ghosts import NestingError
from tifish.amr.layout import LevelLayout


def restriction_table(child: LevelLayout, parent: LevelLayout, ratio: int
                      ) -> tuple[np.ndarray, np.ndarray]:
    """(parent flat (M,), child flat (M, r³)) of the parent cells the child covers."""
    r, B = ratio, child.block
    if B % r:
        raise ValueError(f"block size {B} is not a multiple of the ratio {r}")
    q = np.stack(np.meshgrid(*[np.arange(B // r)] * 3, indexing="ij"), -1).reshape(-1, 3)
    c = np.stack(np.meshgrid(*[np.arange(r)] * 3, indexing="ij"), -1).reshape(-1, 3)
    nb = child.n_blocks
    slot = np.repeat(np.arange(nb), len(q))
    P = child.blocks[slot] * (B // r) + np.tile(q, (nb, 1))
    pflat = parent.locate(P)
    if np.any(pflat < 0):
        raise NestingError("a fine block lies outside the coarser level")
    local = np.tile(q, (nb, 1))[:, None, :] * r + c[None] + child.ghost
    cflat = child.flat(slot[:, None], local)
    return pflat, cflat


def prolongation_table(child: LevelLayout, parent: LevelLayout, ratio: int
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(child flat (M,), parent flat (M, 8), weights (M, 8)) of trilinear interpolation."""
    r = ratio
    cflat, G = child.interior_cells()
    X = (G + 0.5) / r - 0.5
    base = np.floor(X).astype(np.int64)
    f = X - base
    Cu = G // r
    pslot = parent.slot_of_block(Cu // parent.block)
    if np.any(pslot < 0):
        raise NestingError("a fine cell lies outside the coarser level")
    origin = parent.blocks[pslot] * parent.block - parent.ghost
    idx, wts = [], []
    for d in np.ndindex(2, 2, 2):
        d = np.asarray(d)
        loc = base + d[None, :] - origin
        if loc.min() < 0 or loc.max() >= parent.n:
            raise ValueError("prolongation reaches beyond the parent's ghost layer")
        idx.append(parent.flat(pslot, loc))
        wts.append(np.prod(np.where(d[None, :] == 1, f, 1.0 - f), axis=1))
    return cflat, np.stack(idx, 1), np.stack(wts, 1)


@dataclass
class RefluxTable:
    """Coarse-fine faces by direction d = 2·axis + (side > 0): rows ``start[d]:start[d+1]``.
    coarse, covered: (F,) parent flat; fine, ghost: (F, r²) child flat."""

    coarse: np.ndarray
    covered: np.ndarray
    fine: np.ndarray
    ghost: np.ndarray
    start: np.ndarray

    @property
    def n_faces(self) -> int:
        return len(self.coarse)


def reflux_table(child: LevelLayout, parent: LevelLayout, ratio: int) -> RefluxTable:
    """The coarse-fine faces of ``child`` inside ``parent`` (walls excluded)."""
    r, B, g = ratio, child.block, child.ghost
    cflat, G = child.interior_cells()
    slot = np.repeat(np.arange(child.n_blocks), B ** 3)
    loc = G - child.blocks[slot] * B + g
    out = {k: [] for k in ("coarse", "covered", "fine", "ghost")}
    start = [0]
    for a in range(3):
        for side in (-1, 1):
            edge = loc[:, a] == (g if side < 0 else g + B - 1)
            e = np.zeros(3, dtype=np.int64)
            e[a] = side
            Gn = G[edge] + e
            wall = np.zeros(len(Gn), dtype=bool)
            if not child.periodic[a]:
                wall = (Gn[:, a] < 0) | (Gn[:, a] >= child.cells[a])
            fine_nb = child.locate(child.wrap(Gn)) >= 0
            cf = ~wall & ~fine_nb
            f_flat = cflat[edge][cf]
            gh_flat = child.flat(slot[edge][cf], loc[edge][cf] + e)
            cov_cell = G[edge][cf] // r
            crs_cell = Gn[cf] // r
            covered = parent.locate(parent.wrap(cov_cell))
            coarse = parent.locate(parent.wrap(crs_cell))
            if np.any(coarse < 0) or np.any(covered < 0):
                raise NestingError("a coarse-fine face has no coarse cell behind it")
            order = np.lexsort((f_flat, coarse))
            if len(order) % (r * r):
                raise ValueError("coarse-fine faces do not group into r² fine faces")
            out["coarse"].append(coarse[order][::r * r])
            out["covered"].append(covered[order][::r * r])
            out["fine"].append(f_flat[order].reshape(-1, r * r))
            out["ghost"].append(gh_flat[order].reshape(-1, r * r))
            start.append(start[-1] + len(order) // (r * r))
    return RefluxTable(np.concatenate(out["coarse"]), np.concatenate(out["covered"]),
                       np.concatenate(out["fine"]).reshape(-1, r * r),
                       np.concatenate(out["ghost"]).reshape(-1, r * r), np.asarray(start))
