"""Ghost-cell tables of a level's cell-centred arrays, built on the host at (re)grid time.

Every ghost cell of a block gets a row: its value is a weighted sum of interior cells of the
same level (a copy from the neighbouring block, a periodic image or a wall mirror) or, where
the level does not cover the ghost (a coarse-fine boundary), of the coarser level's cells:

- a *face ghost* (first layer, across one face of an interior cell) takes the two-step
  quadratic of Martin & Colella (2000) / Griffith (2009): a 3×3 tangential quadratic of the
  coarse cells in the plane of the coarse cell holding the ghost gives P̃, then a quadratic
  through P̃ (at -r/2 fine cells from the coarse-fine face), the first and second fine cells
  (+½, +3/2) is evaluated at the ghost (-½). r = 4: (8/35) P̃ + (6/5) p₁ - (3/7) p₂.
  These are the ghosts of the 7-point Laplacian and of the fine fluxes at coarse-fine faces:
  with an O(h³) ghost the composite operator's truncation error is O(h) only on the
  coarse-fine set and the solution second order;
- every other ghost (edges, corners, the second layer) a triquadratic of the 27 coarse cells
  around the coarse cell holding it (O(h³)); they serve prolongation and wide stencils.

Rows are CSR (``ptr``); an entry reads the level's own array or its parent's (``from_parent``),
so one kernel (`kernels.amr.ghost_fill`) fills them all, with the parent's part scaled (0 for a
correction with homogeneous coarse-fine conditions). No entry reads a ghost, so rows are
independent (one parallel loop). Walls are mirrors with a sign per axis (+1: zero normal
derivative, the pressure's condition; -1: zero value).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.amr.layout import LevelLayout


class NestingError(ValueError):
    """A level reaches outside its parent (proper nesting violated)."""


@dataclass
class GhostTable:
    """CSR rows: ghost flat index ``rows`` (R,), entries ``ptr`` (R+1,), ``src`` (E,) flat
    index, ``from_parent`` (E,) 0/1, ``weight`` (E,)."""

    rows: np.ndarray
    ptr: np.ndarray
    src: np.ndarray
    from_parent: np.ndarray
    weight: np.ndarray

    @property
    def n_rows(self) -> int:
        return len(self.rows)


def row_entries(ptr: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Entry indices of CSR ``rows`` (in order), without a Python loop over rows."""
    rows = np.asarray(rows, dtype=np.int64)
    start, count = ptr[rows], ptr[rows + 1] - ptr[rows]
    if not len(rows) or not count.sum():
        return np.zeros(0, dtype=np.int64)
    first = np.repeat(start - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
    return first + np.arange(count.sum())


def quadratic_weights(xi: np.ndarray) -> np.ndarray:
    """Lagrange weights (…, 3) at offsets ``xi`` of the nodes -1, 0, 1."""
    xi = np.asarray(xi, dtype=np.float64)
    return np.stack([0.5 * xi * (xi - 1.0), 1.0 - xi * xi, 0.5 * xi * (xi + 1.0)], -1)


# Nodes of the coarse-fine interpolation: tangential (coarse cells around the one holding the
# ghost) and normal (fine cells inside, from the face, in fine cells). Measured on amr-tgv's
# one-step truncation error: a quartic tangential (±2 coarse cells) and cubic normal cut the
# largest coarse-fine error by 2× and its RMS by 25 %, but need two coarse cells of nesting
# margin; kept quadratic (the Martin-Colella scheme, O(h) truncation on the coarse-fine set).
TANGENTIAL = (-1.0, 0.0, 1.0)
NORMAL = (0.5, 1.5)


def lagrange(nodes, x: np.ndarray) -> np.ndarray:
    """Weights (…, len(nodes)) of the polynomial through ``nodes`` evaluated at ``x``."""
    x = np.asarray(x, dtype=np.float64)
    out = []
    for i, xi in enumerate(nodes):
        w = np.ones_like(x)
        for j, xj in enumerate(nodes):
            if j != i:
                w = w * (x - xj) / (xi - xj)
        out.append(w)
    return np.stack(out, -1)


def normal_weights(ratio: int, normal=None) -> tuple[float, ...]:
    """Weights of (P̃, p₁, p₂, …) at the ghost: the polynomial through -r/2 (P̃) and the
    fine nodes (default `NORMAL`: +½, +3/2; fine cells from the coarse-fine face) at -½."""
    nodes = (-ratio / 2.0,) + tuple(NORMAL if normal is None else normal)
    return tuple(float(v) for v in lagrange(nodes, np.asarray(-0.5)))


def ghost_offsets(layout: LevelLayout, kind: str) -> np.ndarray:
    """Ghosted local coordinates (m, 3) of one block's ghosts: ``face`` (first layer across
    a face), ``rest`` (all the others) or ``all``."""
    n, g, B = layout.n, layout.ghost, layout.block
    loc = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    below = np.maximum(g - loc, 0)
    above = np.maximum(loc - (g + B - 1), 0)
    dist = below + above
    ghost = dist.max(1) > 0
    face = (dist.sum(1) == 1)
    sel = {"face": face, "rest": ghost & ~face, "all": ghost}[kind]
    return loc[sel]


def _locate_parent(parent: LevelLayout, C: np.ndarray, what: str) -> np.ndarray:
    flat = parent.locate(parent.wrap(C))
    if np.any(flat < 0):
        bad = C[np.nonzero(flat < 0)[0][0]] if C.ndim == 2 else C.reshape(-1, 3)[
            np.nonzero(flat.reshape(-1) < 0)[0][0]]
        raise NestingError(f"{what}: coarse cell {tuple(int(v) for v in bad)} is not on the "
                           "coarser level (levels must nest with a margin of one coarse cell)")
    return flat


def _locate_stencil(parent: LevelLayout, Cu: np.ndarray, offsets: np.ndarray, what: str
                    ) -> np.ndarray:
    """Flat indices (m, k) on ``parent`` of coarse cells Cu (m, 3) + offsets (k, 3).

    Many fine ghosts share a coarse cell (up to r³ of them), so the stencil is located once
    per distinct coarse cell and gathered back: the same indices at a fraction of the cost."""
    lo = Cu.min(0) - 1
    span = Cu.max(0) + 2 - lo
    key = ((Cu[:, 0] - lo[0]) * span[1] + (Cu[:, 1] - lo[1])) * span[2] + (Cu[:, 2] - lo[2])
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    U = Cu[first]
    C = U[:, None, :] + np.asarray(offsets, dtype=np.int64)[None, :, :]
    return _locate_parent(parent, C.reshape(-1, 3), what).reshape(len(U), -1)[inverse]


def build_ghost_table(level: LevelLayout, parent: LevelLayout | None, ratio: int,
                      kind: str = "all", wall_sign: tuple[int, int, int] = (1, 1, 1)
                      ) -> GhostTable:
    """The ghost rows of ``level`` (see the module docstring); ``parent``: the coarser level
    (None for level 0, which covers the box) at ``ratio``."""
    B, g = level.block, level.ghost
    off = ghost_offsets(level, kind)
    nb, m = level.n_blocks, len(off)
    slot = np.repeat(np.arange(nb), m)
    loc = np.tile(off, (nb, 1))
    G = level.blocks[slot] * B + loc - g
    dst = level.flat(slot, loc)
    Gw = level.wrap(G)
    mirrored = np.zeros(G.shape, dtype=bool)
    for a in range(3):
        if not level.periodic[a]:
            mirrored[:, a] = (G[:, a] < 0) | (G[:, a] >= level.cells[a])
    sign = np.prod(np.where(mirrored, np.asarray(wall_sign)[None, :], 1), axis=1).astype(float)
    same = level.locate(Gw)
    hit = same >= 0

    rows, counts, srcs, pars, ws = [], [], [], [], []

    def add(r, src, par, w):
        rows.append(r)
        counts.append(np.full(len(r), src.shape[1], dtype=np.int64))
        srcs.append(src.reshape(-1))
        pars.append(np.broadcast_to(par, src.shape).reshape(-1))
        ws.append(w.reshape(-1))

    if hit.any():
        add(dst[hit], same[hit][:, None], 0, sign[hit][:, None])
    miss = np.nonzero(~hit)[0]
    if len(miss):
        if parent is None:
            raise NestingError("level 0 must cover the box")
        r = ratio
        # face ghosts not across a wall: the two-step quadratic with the fine normal cells
        dist = np.maximum(g - loc[miss], 0) + np.maximum(loc[miss] - (g + B - 1), 0)
        is_face = (dist.sum(1) == 1) & ~mirrored[miss].any(1)
        mf = miss[is_face]
        if len(mf):
            a = np.argmax(np.maximum(g - loc[mf], 0) + np.maximum(loc[mf] - (g + B - 1), 0), 1)
            sigma = np.where(loc[mf, a] >= g + B, 1, -1)
            e = np.eye(3, dtype=np.int64)[a] * sigma[:, None]
            fine = [level.flat(slot[mf], loc[mf] - k * e) for k in range(1, 1 + len(NORMAL))]
            Gf = G[mf]
            Cu = np.floor_divide(Gf, r)
            xi = (Gf + 0.5) / r - (Cu + 0.5)
            wn = normal_weights(r)
            t1 = (a + 1) % 3
            t2 = (a + 2) % 3
            m = np.arange(len(mf))
            q1 = lagrange(TANGENTIAL, xi[m, t1])
            q2 = lagrange(TANGENTIAL, xi[m, t2])
            k = len(TANGENTIAL) ** 2
            nodes = np.asarray(TANGENTIAL, dtype=np.int64)
            located = np.empty((len(mf), k), dtype=np.int64)
            for ax in range(3):          # the ghosts across axis ax share tangential axes
                on = np.nonzero(a == ax)[0]
                if len(on):
                    offs = np.zeros((k, 3), dtype=np.int64)
                    offs[:, (ax + 1) % 3] = np.repeat(nodes, len(nodes))
                    offs[:, (ax + 2) % 3] = np.tile(nodes, len(nodes))
                    located[on] = _locate_stencil(parent, Cu[on], offs, "coarse-fine ghost")
            wts = [wn[0] * q1[:, i1] * q2[:, i2]
                   for i1 in range(len(TANGENTIAL)) for i2 in range(len(TANGENTIAL))]
            src = np.concatenate([located, np.stack(fine, 1)], 1)
            w = np.stack(wts + [np.full(len(mf), wk) for wk in wn[1:]], 1)
            par = np.r_[np.ones(k, dtype=np.int64), np.zeros(len(fine), dtype=np.int64)]
            add(dst[mf], src, par[None, :], w * sign[mf][:, None])
        mt = miss[~is_face]
        if len(mt):
            Gt = G[mt]
            Cu = np.floor_divide(Gt, r)
            xi = (Gt + 0.5) / r - (Cu + 0.5)
            q = [quadratic_weights(xi[:, a]) for a in range(3)]
            offs = np.asarray(list(np.ndindex(3, 3, 3)), dtype=np.int64)
            cells = _locate_stencil(parent, Cu, offs - 1, "coarse-fine ghost")
            wts = [q[0][:, d[0]] * q[1][:, d[1]] * q[2][:, d[2]] for d in offs]
            add(dst[mt], cells, np.ones((1, 27), dtype=np.int64),
                np.stack(wts, 1) * sign[mt][:, None])
    if not rows:
        z = np.zeros(0, dtype=np.int64)
        return GhostTable(z, np.zeros(1, dtype=np.int64), z, z, np.zeros(0))
    cnt = np.concatenate(counts)
    ptr = np.concatenate([[0], np.cumsum(cnt)])
    return GhostTable(np.concatenate(rows), ptr, np.concatenate(srcs),
                      np.concatenate(pars).astype(np.int64), np.concatenate(ws))


def concat_tables(*tables: GhostTable) -> GhostTable:
    """One table of the rows of ``tables`` (disjoint ghosts: ``face`` and ``rest`` make
    ``all``)."""
    ptr = [np.zeros(1, dtype=np.int64)]
    base = 0
    for t in tables:
        ptr.append(t.ptr[1:] + base)
        base += int(t.ptr[-1])
    return GhostTable(np.concatenate([t.rows for t in tables]), np.concatenate(ptr),
                      np.concatenate([t.src for t in tables]),
                      np.concatenate([t.from_parent for t in tables]),
                      np.concatenate([t.weight for t in tables]))


def split_by_colour(table: GhostTable, level: LevelLayout) -> tuple[GhostTable, GhostTable]:
    """The rows of ghost cells with (i+j+k) even, and odd (global indices): a red-black
    half sweep reads only the other colour's neighbours, so only those ghosts need
    refreshing before it."""
    n, g, B = level.n, level.ghost, level.block
    slot, rest = np.divmod(table.rows, n ** 3)
    loc = np.stack([rest // (n * n), (rest // n) % n, rest % n], -1)
    G = level.blocks[slot] * B + loc - g
    odd = (G.sum(1) % 2).astype(bool)
    return rows_subset(table, ~odd), rows_subset(table, odd)


def rows_subset(table: GhostTable, keep: np.ndarray) -> GhostTable:
    """The rows of ``table`` where ``keep`` (bool, per row), in order."""
    idx = np.nonzero(keep)[0]
    count = (table.ptr[1:] - table.ptr[:-1])[idx]
    ent = row_entries(table.ptr, idx)
    return GhostTable(table.rows[idx], np.concatenate([[0], np.cumsum(count)]),
                      table.src[ent], table.from_parent[ent], table.weight[ent])


@dataclass
class PackedGhosts:
    """A `GhostTable` in the form the device holds it (host arrays, int32 indices): the
    single-entry rows of the level itself as a copy table (``copy_rows``, ``copy_src``,
    ``copy_weight``) unless packed with ``split`` False, the rest as CSR (``rows``, ``ptr``,
    ``src``, ``weight``) with the parent's entries coded -1 - index
    (`kernels.amr.ghost_fill`). Built on the host's workers, so that a regrid's thread only
    uploads (`tifish.amr.device.DeviceGhosts`)."""

    copy_rows: np.ndarray
    copy_src: np.ndarray
    copy_weight: np.ndarray
    rows: np.ndarray
    ptr: np.ndarray
    src: np.ndarray
    weight: np.ndarray
    empty: bool


def int32_indices(a: np.ndarray) -> np.ndarray:
    """Indices ``a`` as contiguous int32 (flat indices fit: a level has < 2³¹ values; an
    int32 array fits by its type, others are checked)."""
    a = np.asarray(a)
    if a.dtype != np.int32 and a.size and (a.max() >= 2 ** 31 or a.min() < -2 ** 31):
        raise OverflowError("flat index beyond int32")
    return np.ascontiguousarray(a, dtype=np.int32)


def pack(t: GhostTable, split: bool = True) -> PackedGhosts:
    """``t`` in the device's form (`PackedGhosts`)."""
    count = np.diff(t.ptr)
    first = t.ptr[:-1]
    one = (count == 1) & split
    if len(t.rows):
        one &= t.from_parent[np.minimum(first, len(t.src) - 1)] == 0
    keep = np.nonzero(~one)[0]
    ent = row_entries(t.ptr, keep)
    return PackedGhosts(int32_indices(t.rows[one]), int32_indices(t.src[first[one]]),
                        np.ascontiguousarray(t.weight[first[one]]), int32_indices(t.rows[keep]),
                        int32_indices(np.concatenate([[0], np.cumsum(count[keep])])),
                        int32_indices(np.where(t.from_parent[ent] != 0, -1 - t.src[ent], t.src[ent])),
                        np.ascontiguousarray(t.weight[ent]), t.n_rows == 0)


def merge_packed(a: PackedGhosts, b: PackedGhosts) -> PackedGhosts:
    """`pack` of the concatenation of the two tables (`concat_tables`), from their packs."""
    return PackedGhosts(np.concatenate([a.copy_rows, b.copy_rows]),
                        np.concatenate([a.copy_src, b.copy_src]),
                        np.concatenate([a.copy_weight, b.copy_weight]),
                        np.concatenate([a.rows, b.rows]),
                        int32_indices(np.concatenate([a.ptr, b.ptr[1:].astype(np.int64)
                                               + int(a.ptr[-1])])),
                        np.concatenate([a.src, b.src]), np.concatenate([a.weight, b.weight]),
                        a.empty and b.empty)
