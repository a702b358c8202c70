"""One refinement level's blocks: the block pool layout and its index.

A level covers part of the box with cubic blocks of ``block`` (B) cells per side at spacing
``h``; every block is stored in a pool slot with ``ghost`` (g) layers around it, so a cell
array of the level is one flat array of ``n_slots · n³`` values, n = B + 2g:

    flat(slot, i, j, k) = ((slot · n + i) · n + j) · n + k,   i, j, k ∈ [0, n) ghosted

Interior cells have ghosted coordinates in [g, g + B). Block ``b`` (integer block
coordinates, shape (3,)) holds the level's global cells ``b · B + [0, B)³``. Global cell
indices run over the whole box at this level's spacing: ``cells = (Nx, Ny, Nz)``.

The index from block coordinates to slots is a sorted array of linear block keys (8 bytes per
active block, looked up with a binary search, vectorised): small at any resolution, where a
dense index would hold one entry per block of the whole box (see `index_bytes`). The host
builds ghost and transfer tables with millions of look-ups per regrid, so where the box has
at most `DENSE_LOOKUP_MAX` blocks a dense int32 copy of the index (4 bytes per block of the
box: 1.6 MB at ℓ/128 over the `refined` box, 12 MB at the paper's 15.1 µm) is built on the
first look-up and answers them 8 times faster (`lookup_bytes`); `neighbour_slots` holds each
block's 26 neighbours, so tables whose rows follow the block structure (the copies between
neighbouring blocks) need one look-up per block, not per cell. Kernels never
search: every neighbour relation they need is resolved into flat indices on the host when the
level is built (ghost tables, transfers), so the inner loops stay dense.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


#: Blocks of the box up to which `LevelLayout` keeps a dense look-up table (64 MB of int32).
DENSE_LOOKUP_MAX = 1 << 24


@dataclass
class LevelLayout:
    """Blocks of one level. h: cell edge, m. cells: (3,) global cell counts over the box.
    block: B (even). ghost: g. blocks: (nb, 3) int block coordinates. periodic: per axis."""

    h: float
    cells: tuple[int, int, int]
    block: int
    ghost: int
    blocks: np.ndarray
    periodic: tuple[bool, bool, bool]
    keys: np.ndarray = field(init=False, repr=False)
    _dense: np.ndarray | None = field(init=False, repr=False, compare=False, default=None)
    _neighbours: np.ndarray | None = field(init=False, repr=False, compare=False, default=None)
    _signature: tuple | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self):
        if self.block % 2 or self.block < 2:
            raise ValueError(f"block size must be even and ≥ 2, got {self.block}")
        if any(c % self.block for c in self.cells):
            raise ValueError(f"level cells {self.cells} are not a multiple of the block "
                             f"size {self.block}")
        b = np.asarray(self.blocks, dtype=np.int64).reshape(-1, 3)
        if len(b) and (b.min() < 0 or np.any(b >= self.block_counts)):
            raise ValueError("block outside the box")
        keys = self._key(b)
        order = np.argsort(keys, kind="stable")
        if len(keys) and np.any(np.diff(keys[order]) == 0):
            raise ValueError("duplicate blocks")
        self.blocks = b[order]
        self.keys = keys[order]

    # --- sizes ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Ghosted block edge, B + 2g."""
        return self.block + 2 * self.ghost

    @property
    def n_blocks(self) -> int:
        return len(self.blocks)

    @property
    def block_counts(self) -> np.ndarray:
        return np.asarray(self.cells, dtype=np.int64) // self.block

    @property
    def n_cells(self) -> int:
        """Cells of the level (covered ones included)."""
        return self.n_blocks * self.block ** 3

    @property
    def size(self) -> int:
        """Length of a flat cell array of the level (ghosts included)."""
        return self.n_blocks * self.n ** 3

    def __getstate__(self) -> dict:
        # a layout sent to the worker process (`tifish.amr.host_pool.prepare`) goes without
        # its look-up caches (the dense one is up to 64 MB): they are rebuilt on use
        state = dict(self.__dict__)
        for cache in ("_dense", "_neighbours", "_signature"):
            state.pop(cache, None)
        return state

    def signature(self) -> tuple:
        """What a level's tables depend on, hashable: two layouts with the same signature
        have the same tables (`tifish.amr.host_pool.job_key`)."""
        if self._signature is None:
            self._signature = (self.h, tuple(self.cells), self.block, self.ghost,
                               tuple(self.periodic), self.keys.tobytes())
        return self._signature

    def index_bytes(self) -> int:
        """Memory of the block index: one int64 key per active block."""
        return int(self.keys.nbytes)

    # --- index ---------------------------------------------------------------------------
    def _key(self, b: np.ndarray) -> np.ndarray:
        nb = self.block_counts
        return (b[..., 0] * nb[1] + b[..., 1]) * nb[2] + b[..., 2]

    def slot_of_block(self, b: np.ndarray) -> np.ndarray:
        """Slots of block coordinates (…, 3); -1 where the block is not on this level."""
        b = np.asarray(b, dtype=np.int64)
        nb = self.block_counts
        x, y, z = b[..., 0], b[..., 1], b[..., 2]
        # one unsigned compare per axis: negative coordinates wrap to huge values
        inside = ((x.astype(np.uint64) < nb[0]) & (y.astype(np.uint64) < nb[1])
                  & (z.astype(np.uint64) < nb[2]))
        if not len(self.keys):
            return np.full(inside.shape, -1, dtype=np.int64)
        key = np.where(inside, (x * nb[1] + y) * nb[2] + z, 0)
        dense = self._lookup()
        if dense is not None:
            return np.where(inside, dense[key], -1).astype(np.int64)
        pos = np.searchsorted(self.keys, key)
        np.minimum(pos, len(self.keys) - 1, out=pos)
        return np.where(inside & (self.keys[pos] == key), pos, -1)

    def _lookup(self) -> np.ndarray | None:
        """The dense slot table over the box's blocks, or None where it would be too big."""
        if self._dense is None:
            total = int(np.prod(self.block_counts))
            if total > DENSE_LOOKUP_MAX:
                return None
            dense = np.full(total, -1, dtype=np.int32)
            dense[self.keys] = np.arange(len(self.keys), dtype=np.int32)
            self._dense = dense
        return self._dense

    def lookup_bytes(self) -> int:
        """Memory of the dense look-up copy of the index (0 where the box is too big for it)."""
        total = int(np.prod(self.block_counts))
        return 4 * total if total <= DENSE_LOOKUP_MAX else 0

    def neighbour_slots(self) -> np.ndarray:
        """(nb, 27) slots of each block's neighbours at offsets d ∈ {-1, 0, 1}³ (column
        9 (d₀+1) + 3 (d₁+1) + (d₂+1); wrapped on periodic axes); -1 where the neighbour is
        not on this level or lies outside the box. Built once per layout."""
        if self._neighbours is None:
            d = np.asarray(list(np.ndindex(3, 3, 3)), dtype=np.int64) - 1
            b = self.blocks[:, None, :] + d[None]
            nb = self.block_counts
            for a in range(3):
                if self.periodic[a]:
                    b[..., a] %= nb[a]
            self._neighbours = self.slot_of_block(b)
        return self._neighbours

    @staticmethod
    def neighbour_column(d: np.ndarray) -> np.ndarray:
        """Column of `neighbour_slots` for block offsets d (…, 3) in {-1, 0, 1}."""
        d = np.asarray(d, dtype=np.int64) + 1
        return (d[..., 0] * 3 + d[..., 1]) * 3 + d[..., 2]

    def wrap(self, G: np.ndarray) -> np.ndarray:
        """Global cell indices (…, 3) mapped into the box: wrapped on periodic axes, mirrored
        (i → -1-i, i → 2N-1-i) on the others."""
        G = np.array(G, dtype=np.int64, copy=True)
        for a in range(3):
            N = self.cells[a]
            if self.periodic[a]:
                G[..., a] %= N
            else:
                g = G[..., a]
                G[..., a] = np.where(g < 0, -1 - g, np.where(g >= N, 2 * N - 1 - g, g))
        return G

    def locate(self, G: np.ndarray) -> np.ndarray:
        """Flat interior index of global cells (…, 3) already inside the box; -1 where the
        cell is not on this level."""
        G = np.asarray(G, dtype=np.int64)
        slot = self.slot_of_block(G // self.block)
        loc = G - (G // self.block) * self.block + self.ghost
        flat = self.flat(np.maximum(slot, 0), loc)
        return np.where(slot >= 0, flat, -1)

    def flat(self, slot: np.ndarray, loc: np.ndarray) -> np.ndarray:
        """Flat index of ghosted local coordinates ``loc`` (…, 3) in ``slot`` (…)."""
        n = self.n
        slot = np.asarray(slot, dtype=np.int64)
        loc = np.asarray(loc, dtype=np.int64)
        return ((slot * n + loc[..., 0]) * n + loc[..., 1]) * n + loc[..., 2]

    def interior_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """(flat indices (nb·B³,), global cells (nb·B³, 3)) of every interior cell, in slot
        then i, j, k order (the order kernels iterate in)."""
        B, g = self.block, self.ghost
        loc = np.stack(np.meshgrid(*[np.arange(B)] * 3, indexing="ij"), -1).reshape(-1, 3)
        G = self.blocks[:, None, :] * B + loc[None]
        slot = np.repeat(np.arange(self.n_blocks), len(loc))
        flat = self.flat(slot, (loc + g)[None].repeat(self.n_blocks, 0).reshape(-1, 3))
        return flat, G.reshape(-1, 3)

    def cell_centres(self, G: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """Positions (m) of global cells (…, 3)."""
        return np.asarray(origin) + (np.asarray(G) + 0.5) * self.h

    def covers(self, G: np.ndarray) -> np.ndarray:
        """Whether global cells (…, 3) (inside the box) are on this level."""
        return self.slot_of_block(np.asarray(G) // self.block) >= 0
