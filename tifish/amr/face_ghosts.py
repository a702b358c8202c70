"""Face-centred (MAC velocity) arrays of a level: ghost tables and the face restriction.

A velocity component ``axis`` is stored per block as (n+1) planes along the axis by n × n
across (`face_dims`): slot (s, i, j, k) holds the face on the lower ``axis`` side of ghosted
cell (i, j, k), so the upwind-biased stencil of the block's top face (two faces beyond it)
stays in the block's storage. A block's own faces are the
B+1 planes ``[g, g+B]`` along the axis (both block sides) by B² across; a face on a block
side is stored by both blocks. The *canonical* copy is the one where the face is the lower
face of a cell of the block; the other copy (the upper side of the block below) is kept equal
by a copy row of the ghost table, as are the faces outside the own set (ghosts):

- on the level (a neighbour block, a periodic image): a copy of the canonical face;
- off the level (coarse-fine), one or two layers straight across a block side: a quadratic
  (cubic) along the side's normal through the fine faces inside and a coarse value P̃ (the 3×3
  tangential quadratic of the coarse faces in the nearest coarse plane outside), as
  `tifish.amr.ghosts` does for cell values (Martin & Colella 2000) and IBAMR's
  side-centred coarse-fine interpolation does for velocities: for a tangential component the
  fine nodes are at +½, +3/2 and P̃ at -r/2 fine cells; for the normal component the fine
  nodes are the face on the side (0) and the next one (+1), P̃ the coarse face at -r;
- off the level elsewhere (edges, corners): a triquadratic interpolation of the 27 coarse
  faces of the staggered coarse lattice nearest the fine face (O(h³));
- either way with the coarse face means converted to the fine faces' (`MEAN_CONSISTENT`).

Coarse values are read from the parent's ghosted block storage (the parent's ghosts are
filled first, coarse to fine).

Fine faces are authoritative: `face_restriction_table` lists every coarse face the finer
level covers (its coarse-fine boundary faces included) with the r² fine faces on it, whose
area mean replaces it, so the coarse divergence next to the fine level sees the fine fluxes.
"""
from __future__ import annotations

import numpy as np

from tifish.amr.ghosts import GhostTable, NestingError, quadratic_weights, rows_subset
from tifish.amr.ghosts import lagrange as lagrange_weights
from tifish.amr.layout import LevelLayout
from tifish.amr.side_images import (FREESLIP, INFLOW, NOSLIP, OUTFLOW,  # noqa: F401
                                     PERIODIC, side_images)


def touches_side(level: LevelLayout) -> bool:
    """Whether a block of ``level`` has a cell on a non-periodic side of the box."""
    if not len(level.blocks):
        return False
    nb = level.block_counts
    for a in range(3):
        if not level.periodic[a] and (np.any(level.blocks[:, a] == 0)
                                      or np.any(level.blocks[:, a] == nb[a] - 1)):
            return True
    return False


def _wrap_periodic(level: LevelLayout, F: np.ndarray) -> np.ndarray:
    """Faces F (…, 3) wrapped on periodic axes only (faces on the box's sides stay put)."""
    F = np.array(F, dtype=np.int64, copy=True)
    for a in range(3):
        if level.periodic[a]:
            F[..., a] %= level.cells[a]
    return F


def face_dims(level: LevelLayout, axis: int) -> tuple[int, int, int]:
    """Ghosted extents of one block's array of component ``axis``."""
    return tuple(level.n + (1 if a == axis else 0) for a in range(3))


def face_strides(level: LevelLayout, axis: int) -> tuple[int, int, int, int]:
    """(block stride, i, j, k strides) of component ``axis``'s flat array."""
    d = face_dims(level, axis)
    return d[0] * d[1] * d[2], d[1] * d[2], d[2], 1


def face_size(level: LevelLayout, axis: int) -> int:
    return max(level.n_blocks * face_strides(level, axis)[0], 1)


def face_flat(level: LevelLayout, slot: np.ndarray, loc: np.ndarray, axis: int) -> np.ndarray:
    """Flat index of ghosted face coordinates ``loc`` (…, 3) in ``slot`` (…)."""
    bs, s0, s1, s2 = face_strides(level, axis)
    loc = np.asarray(loc, dtype=np.int64)
    return (np.asarray(slot, dtype=np.int64) * bs + loc[..., 0] * s0 + loc[..., 1] * s1
            + loc[..., 2] * s2)


def own_face_rows(table: GhostTable, level: LevelLayout, axis: int) -> GhostTable:
    """The rows of a face ghost table that write a block's own faces (B + 1 along ``axis``,
    B across): the second copies of faces two blocks share (and periodic images), which a
    kernel that reads only own faces (the divergence) needs refreshed; the rest are ghosts."""
    d = face_dims(level, axis)
    slot, rest = np.divmod(table.rows, d[0] * d[1] * d[2])
    loc = np.stack([rest // (d[1] * d[2]), (rest // d[2]) % d[1], rest % d[2]], -1)
    g, B = level.ghost, level.block
    top = g + B + (np.arange(3) == axis)
    return rows_subset(table, np.all((loc >= g) & (loc < top), axis=1))


def canonical_face(level: LevelLayout, F: np.ndarray, axis: int) -> np.ndarray:
    """Flat index of the canonical copy of global faces F (…, 3) (wrapped into the box);
    -1 where the level holds no copy."""
    e = np.zeros(3, dtype=np.int64)
    e[axis] = 1
    F = _wrap_periodic(level, F)
    s1 = level.slot_of_block(F // level.block)
    l1 = F - (F // level.block) * level.block + level.ghost
    first = np.where(s1 >= 0, face_flat(level, np.maximum(s1, 0), l1, axis), -1)
    below = _wrap_periodic(level, F - e)
    slot = level.slot_of_block(below // level.block)
    loc = below - (below // level.block) * level.block + level.ghost + e
    second = np.where(slot >= 0, face_flat(level, np.maximum(slot, 0), loc, axis), -1)
    return np.where(first >= 0, first, second)


def canonical_local(level: LevelLayout, slot: np.ndarray, loc: np.ndarray, axis: int
                    ) -> np.ndarray:
    """`canonical_face` of the faces at ghosted local coordinates ``loc`` (m, 3) of blocks
    ``slot`` (m,), found through the blocks' neighbours (`LevelLayout.neighbour_slots`)
    instead of a look-up per face: the same indices."""
    B, g = level.block, level.ghost
    loc = np.asarray(loc, dtype=np.int64)
    if g >= B:      # a face slot may lie two blocks away: look each one up
        return canonical_face(level, level.blocks[slot] * B + loc - g, axis)
    nbr = level.neighbour_slots()
    d1 = np.floor_divide(loc - g, B)
    s1 = nbr[slot, level.neighbour_column(d1)]
    first = np.where(s1 >= 0, face_flat(level, np.maximum(s1, 0), loc - d1 * B, axis), -1)
    below = loc.copy()
    below[:, axis] -= 1
    d2 = np.floor_divide(below - g, B)
    s2 = nbr[slot, level.neighbour_column(d2)]
    second = np.where(s2 >= 0, face_flat(level, np.maximum(s2, 0), loc - d2 * B, axis), -1)
    return np.where(first >= 0, first, second)


def own_mask(level: LevelLayout, axis: int) -> np.ndarray:
    """Bool over one block's ghosted face slots (face_dims order): the block's own faces."""
    g, B = level.ghost, level.block
    loc = np.stack(np.meshgrid(*[np.arange(d) for d in face_dims(level, axis)],
                               indexing="ij"), -1).reshape(-1, 3)
    own = np.ones(len(loc), dtype=bool)
    for a in range(3):
        hi = g + B if a == axis else g + B - 1
        own &= (loc[:, a] >= g) & (loc[:, a] <= hi)
    return own


def stencil_ghosts(level: LevelLayout, axis: int) -> np.ndarray:
    """Bool over one block's face slots (face_dims order): ghosts straight across one block
    side (outside the own range along exactly one axis)."""
    g, B = level.ghost, level.block
    loc = np.stack(np.meshgrid(*[np.arange(d) for d in face_dims(level, axis)],
                               indexing="ij"), -1).reshape(-1, 3)
    hi = np.where(np.arange(3) == axis, g + B, g + B - 1)
    dist = np.maximum(g - loc, 0) + np.maximum(loc - hi, 0)
    return np.count_nonzero(dist, axis=1) == 1


def parent_reads(table: GhostTable) -> np.ndarray:
    """The parent's flat slots a level's ghost table reads."""
    return np.unique(table.src[table.from_parent != 0])


def build_face_ghost_table(level: LevelLayout, parent: LevelLayout | None, ratio: int,
                           axis: int, sides=None, also: np.ndarray | None = None
                           ) -> GhostTable:
    """Copy rows for ghost faces and non-canonical own faces, interpolation rows for
    coarse-fine ghost faces (see the module docstring), image rows (`side_images`) for
    ghost faces beyond a non-periodic side; ``sides``: the six side kinds (needed when the
    box is not periodic).

    ``also``: None fills every ghost slot. An array of flat slots fills only the ghosts the
    flow kernels read (`stencil_ghosts`: straight across one block side, up to g layers)
    and these (the slots a finer level's coarse-fine rows read, `parent_reads`); the
    momentum stencil of a MAC face (QUICK along each axis, the advecting velocities of
    the other components one face across) reads no edge or corner ghost."""
    if not all(level.periodic):
        if sides is None:
            raise ValueError("a box with non-periodic sides needs their kinds")
        if parent is not None and touches_side(level):
            raise NotImplementedError("a refined level touching a wall, inflow or outflow "
                                      "side is not built yet: keep finer levels inside")
    g, B = level.ghost, level.block
    loc_all = np.stack(np.meshgrid(*[np.arange(d) for d in face_dims(level, axis)],
                                   indexing="ij"), -1).reshape(-1, 3)
    own = own_mask(level, axis)
    upper = own & (loc_all[:, axis] == g + B)
    pick = ~own | upper
    off = loc_all[pick]
    nb, m = level.n_blocks, len(off)
    slot = np.repeat(np.arange(nb), m)
    loc = np.tile(off, (nb, 1))
    F = level.blocks[slot] * B + loc - g
    dst = face_flat(level, slot, loc, axis)
    if also is not None:
        need = np.tile(stencil_ghosts(level, axis)[pick] | upper[pick], nb)
        if len(also):
            wanted = np.zeros(face_size(level, axis), dtype=bool)
            wanted[also] = True
            need |= wanted[dst]
        slot, loc, F, dst = slot[need], loc[need], F[need], dst[need]
        upper_rows = np.tile(upper[pick], nb)[need]
    else:
        upper_rows = np.tile(upper[pick], nb)
    src = canonical_local(level, slot, loc, axis)
    is_upper = upper_rows
    # an upper own face is its own canonical copy when no block lies above it
    keep = ~(is_upper & ((src < 0) | (src == dst)))
    dst, src, F, slot, is_upper = dst[keep], src[keep], F[keep], slot[keep], is_upper[keep]
    beyond = np.zeros(len(F), dtype=bool)
    for a in range(3):
        if not level.periodic[a]:
            top = level.cells[a] if a == axis else level.cells[a] - 1
            beyond |= (F[:, a] < 0) | (F[:, a] > top)
    hit = (src >= 0) & ~beyond
    rows = [dst[hit]]
    cnt = [np.ones(hit.sum(), dtype=np.int64)]
    srcs = [src[hit]]
    pars = [np.zeros(hit.sum(), dtype=np.int64)]
    ws = [np.ones(hit.sum())]
    if beyond.any():
        terms = side_images(level, F[beyond], axis, sides)
        flat = np.stack([canonical_face(level, f, axis) for f, _ in terms], 1)
        wt = np.stack([np.broadcast_to(w, (beyond.sum(),)) for _, w in terms], 1)
        used = wt != 0
        if np.any(used & (flat < 0)):
            raise NestingError("a side image lies outside level 0")
        rows.append(dst[beyond])
        cnt.append(used.sum(1).astype(np.int64))
        srcs.append(flat[used])
        pars.append(np.zeros(used.sum(), dtype=np.int64))
        ws.append(wt[used])
        src = np.where(beyond, 0, src)
        hit |= beyond
    miss = np.nonzero(~hit)[0]
    if len(miss):
        if parent is None:
            raise NestingError("level 0 must cover the box")
        lo = np.full(3, g)
        hi = np.where(np.arange(3) == axis, g + B, g + B - 1)
        lm = F[miss] - level.blocks[slot[miss]] * B + g
        dist = np.maximum(lo - lm, 0) + np.maximum(lm - hi, 0)
        straight = (np.count_nonzero(dist, axis=1) == 1)
        for part, fn in ((miss[straight], _normal_rows), (miss[~straight], _corner_rows)):
            if len(part):
                r_, c_, s_, w_ = fn(level, parent, ratio, axis, F[part], slot[part],
                                    dst[part])
                rows.append(r_)
                cnt.append(c_)
                srcs.append(s_)
                pars.append(np.ones(len(s_), dtype=np.int64) if fn is _corner_rows else
                            np.tile(np.r_[np.ones(len(TANGENTIAL) ** 2 + 2,
                                                  dtype=np.int64),
                                          0, 0, 0], len(r_)))
                ws.append(w_)
    count = np.concatenate(cnt)
    return GhostTable(np.concatenate(rows), np.concatenate([[0], np.cumsum(count)]),
                      np.concatenate(srcs), np.concatenate(pars), np.concatenate(ws))


def _parent_origin(parent: LevelLayout, Cu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(parent slot, unwrapped global index of its ghosted (0, 0, 0)) of the parent block
    holding coarse cells Cu (…, 3), given unwrapped."""
    Cw = parent.wrap(Cu)
    ps = parent.slot_of_block(Cw // parent.block)
    if np.any(ps < 0):
        raise NestingError("a coarse-fine ghost face lies outside the coarser level")
    return ps, Cu - Cw + parent.blocks[ps] * parent.block - parent.ghost


def _parent_faces(parent, axis, ps, origin, nodes):
    """Flat indices in the parent's storage of unwrapped coarse face nodes (…, 3)."""
    lc = nodes - origin
    hi = np.asarray(face_dims(parent, axis))
    if lc.min() < 0 or np.any(lc >= hi):
        raise NestingError("a coarse-fine ghost face reaches beyond the coarser level's "
                           "ghost layer")
    return face_flat(parent, ps, lc, axis)


# coarse nodes of the tangential interpolation: quadratic (O(H³)). A quartic (O(H⁵)) was
# measured on amr-tgv and changed its error by under 3 %: the error there does not come
# from this interpolation.
TANGENTIAL = (-1.0, 0.0, 1.0)
#: Convert coarse face means (over H²) to the fine faces' (over h²) in the rows: a mean is
#: the point value + h²/24 (∂pp + ∂qq) in the face's plane, so add -(1 - 1/r²)/24 H² (∂pp +
#: ∂qq) at the central coarse node. Uncorrected, the ghost is off by O(H²), a viscous flux
#: across the coarse-fine face by O(H) (amr-tgv's err_ratio_stokes 1.53 → 0.945, n0 32).
MEAN_CONSISTENT = True


def _lattice(F: np.ndarray, r: int, axis: int) -> np.ndarray:
    """Positions of fine faces F (…, 3) in the coarse face lattice's index space."""
    X = (F + 0.5) / r - 0.5
    X[..., axis] = F[..., axis] / r
    return X


def _corner_rows(level, parent, r, axis, F, slot, dst):
    """Triquadratic rows (27 coarse faces) for ghost faces off the level."""
    X = _lattice(F, r, axis)
    c = np.floor(X + 0.5).astype(np.int64)
    xi = X - c
    ps, origin = _parent_origin(parent, np.floor_divide(F, r))
    q = [quadratic_weights(xi[:, a]) for a in range(3)]
    idx, wts = [], []
    for d in np.ndindex(3, 3, 3):
        idx.append(_parent_faces(parent, axis, ps, origin, c + (np.asarray(d) - 1)[None, :]))
        wk = q[0][:, d[0]] * q[1][:, d[1]] * q[2][:, d[2]]
        off = np.asarray(d) - 1         # MEAN_CONSISTENT: second differences at node c
        if MEAN_CONSISTENT and not off[axis] and np.abs(off).sum() <= 1:
            wk = wk - (1.0 - 1.0 / r ** 2) / 24.0 * (1.0 if any(off) else -4.0)
        wts.append(wk)
    return (dst, np.full(len(dst), 27, dtype=np.int64), np.stack(idx, 1).reshape(-1),
            np.stack(wts, 1).reshape(-1))


def _normal_rows(level, parent, r, axis, F, slot, dst):
    """Rows for ghost faces straight across a block side: 9 coarse faces (P̃) and 2 fine."""
    B, g = level.block, level.ghost
    lm = F - level.blocks[slot] * B + g
    lo = np.full(3, g)
    hi = np.where(np.arange(3) == axis, g + B, g + B - 1)
    below = np.maximum(lo - lm, 0)
    above = np.maximum(lm - hi, 0)
    a = np.argmax(below + above, axis=1)
    m = np.arange(len(F))
    sigma = np.where(above[m, a] > 0, 1, -1)
    d = (below + above)[m, a]                        # ghost layer: 1 or 2
    e = np.eye(3, dtype=np.int64)[a] * sigma[:, None]
    normal = a == axis
    # the block side's plane along a, in fine cell-boundary units
    plane = level.blocks[slot][m, a] * B + np.where(sigma > 0, B, 0)
    # fine nodes (distance inside the side) and the ghost's position, fine units from the side
    # fine nodes inside the side: the first (the side face itself for the normal
    # component) and the next two
    f1 = lm - e * d[:, None]
    fine = [f1, f1 - e, f1 - 2 * e]
    x_g = np.where(normal, -d, 0.5 - d).astype(np.float64)
    w = np.where(normal[:, None], lagrange_weights((-float(r), 0.0, 1.0, 2.0), x_g),
                 lagrange_weights((-r / 2.0, 0.5, 1.5, 2.5), x_g))
    # the coarse plane outside: a coarse face (normal component) or coarse cell centres
    Cu = np.floor_divide(F, r)
    Cu[m, a] = np.where(sigma > 0, plane // r, plane // r - 1)
    ps, origin = _parent_origin(parent, Cu)
    X = _lattice(F, r, axis)
    c = np.floor(X + 0.5).astype(np.int64)
    xi = X - c
    c[m, a] = np.where(normal, plane // r + sigma, Cu[m, a])
    t1, t2 = (a + 1) % 3, (a + 2) % 3
    q1 = lagrange_weights(TANGENTIAL, xi[m, t1])
    q2 = lagrange_weights(TANGENTIAL, xi[m, t2])
    idx, wts = [], []
    # MEAN_CONSISTENT: second differences at c in the face's plane, (1, -2, 1) × cshift; along
    # a tangential axis they fall on the 3×3 nodes, along the side's normal (a plane axis
    # for a tangential component) they go one-sided into the footprint: c, c - σe, c - 2σe
    cshift = -(1.0 - 1.0 / r ** 2) / 24.0 if MEAN_CONSISTENT else 0.0
    second = {-1: 1.0, 0: -2.0, 1: 1.0}
    normal_in_plane = a != axis
    for i1, d1 in enumerate(TANGENTIAL):
        for i2, d2 in enumerate(TANGENTIAL):
            node = c.copy()
            node[m, t1] += int(d1)
            node[m, t2] += int(d2)
            idx.append(_parent_faces(parent, axis, ps, origin, node))
            shift = (np.where(t1 != axis, second.get(int(d1), 0.0) * (d2 == 0), 0.0)
                     + np.where(t2 != axis, second.get(int(d2), 0.0) * (d1 == 0), 0.0)
                     + np.where(normal_in_plane & (d1 == 0) & (d2 == 0), 1.0, 0.0))
            wts.append(w[:, 0] * (q1[:, i1] * q2[:, i2] + cshift * shift))
    e_in = np.eye(3, dtype=np.int64)[a] * sigma[:, None]       # into the fine footprint
    for k, wk in ((1, -2.0), (2, 1.0)):     # zero weight where the normal is not in the plane
        idx.append(_parent_faces(parent, axis, ps, origin, c - k * e_in))
        wts.append(np.where(normal_in_plane, w[:, 0] * cshift * wk, 0.0))
    idx += [face_flat(level, slot, f, axis) for f in fine]
    wts += [w[:, 1], w[:, 2], w[:, 3]]
    return (dst, np.full(len(dst), len(idx), dtype=np.int64), np.stack(idx, 1).reshape(-1),
            np.stack(wts, 1).reshape(-1))


def face_restriction_table(child: LevelLayout, parent: LevelLayout, ratio: int, axis: int
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(parent canonical flat (M,), child flat (M, r²)): every coarse face of the parent
    that the child covers and the fine faces on it."""
    r, B, g = ratio, child.block, child.ghost
    nbc = B // r
    span = [np.arange(nbc + 1) if a == axis else np.arange(nbc) for a in range(3)]
    qc = np.stack(np.meshgrid(*span, indexing="ij"), -1).reshape(-1, 3)
    tr = [np.arange(1) if a == axis else np.arange(r) for a in range(3)]
    qf = np.stack(np.meshgrid(*tr, indexing="ij"), -1).reshape(-1, 3)
    nb = child.n_blocks
    slot = np.repeat(np.arange(nb), len(qc))
    Fc = child.blocks[slot] * nbc + np.tile(qc, (nb, 1))
    pflat = canonical_face(parent, Fc, axis)
    if np.any(pflat < 0):
        raise NestingError("a fine block's faces lie outside the coarser level")
    local = (np.tile(qc, (nb, 1)) * r)[:, None, :] + qf[None] + g
    cflat = face_flat(child, slot[:, None], local, axis)
    # a coarse face on a side shared by two fine blocks appears twice: keep one
    _, first = np.unique(pflat, return_index=True)
    return pflat[first], cflat[first]
