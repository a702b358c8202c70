"""Momentum flux matching at coarse-fine boundaries (refluxing of the MAC momentum).

The momentum right-hand side of a face of component c is a flux difference over the face's
control volume (CV, the cell-sized box centred on the face):

    H = Σ_a [F_a(upper) - F_a(lower)] / h,   F_a = -A quick(u_c) + ν ∂u_c/∂x_a,

F_a through the CV side normal to axis a, A the advecting velocity there (`edge_flux`).
Refluxing makes the flux a coarse CV sends across a coarse-fine boundary the one the fine
CVs receive, so Σ u V over the composite grid changes only through the box's sides:

- **tangential components** (c ≠ a, a the boundary's normal): a coarse CV beside the
  boundary has its a-side on the boundary plane; the fine CVs there share that plane. The
  coarse flux is replaced by the area mean of the fine fluxes on it: along c the coarse CV
  side spans [F - r/2, F + r/2] fine cells, so the fine CVs at its ends count half
  (weights ½, 1, …, 1, ½ over r), along the third axis r fine CVs tile it. Where half of
  the side borders unrefined coarse cells (beside an edge of the fine region) that half
  takes the coarse flux extrapolated to its centre, ¾ F + ¼ F_next (F_next: the next
  coarse CV's, away from the fine level); the plain coarse flux there would be an O(1)
  error in H. These sides are not exactly conservative: the fine CV of the fine face on
  the fine region's edge reaches half a fine cell beyond it.
- **the normal component** (c = a): no coarse CV side lies on the boundary. The coarse CV
  of the coarse-fine face itself straddles the boundary and is overwritten by the fine
  faces' mean; the valid coarse CV below ends at the coarse cell centre, r/2 fine cells
  away, the fine CVs of the fine faces on the boundary at ½. The fine CV of each fine face
  on the boundary is extended across the gap (length (r+1)/2 fine cells along a) and
  receives the coarse CV's flux at the coarse cell centre, so the gap belongs to the fine
  level. Its transverse fluxes are unchanged per volume. The extended CV's value sits
  (r-1)/4 fine cells off its centroid, an O(h) local error on the boundary faces only.

A row adds Σ_e w_e F_e to one H value; each entry evaluates `edge_flux` on the coarse
(``level`` 0) or the fine (1) arrays at six flat indices: u_c at the four faces along a of
the QUICK stencil (q-2, q-1, q, q+1: the flux lies between q-1 and q) and the two faces of
component a that give the advecting velocity. Rows are grouped by (c, a).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tifish.amr.face_ghosts import _wrap_periodic, face_flat
from tifish.amr.layout import LevelLayout


@dataclass
class FluxRows:
    """Rows adding Σ w F to ``H_c`` of the coarse (``on_fine`` False) or fine level.
    dst (R,), ptr (R+1,), level (E,) 0 coarse / 1 fine, idx (E, 6), weight (E,) 1/m."""

    c: int
    a: int
    on_fine: bool
    dst: np.ndarray
    ptr: np.ndarray
    level: np.ndarray
    idx: np.ndarray
    weight: np.ndarray

    @property
    def n_rows(self) -> int:
        return len(self.dst)


def _unit(a: int) -> np.ndarray:
    e = np.zeros(3, dtype=np.int64)
    e[a] = 1
    return e


def covered_cells(child: LevelLayout, parent: LevelLayout, ratio: int) -> np.ndarray:
    """Global parent cells (m, 3) that the child covers."""
    nbc = child.block // ratio
    q = np.stack(np.meshgrid(*[np.arange(nbc)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return (child.blocks[:, None, :] * nbc + q[None]).reshape(-1, 3)


def _inside(level: LevelLayout, G: np.ndarray) -> np.ndarray:
    ok = np.ones(len(G), dtype=bool)
    for a in range(3):
        if not level.periodic[a]:
            ok &= (G[:, a] >= 0) & (G[:, a] < level.cells[a])
    return ok


def _on_level(level: LevelLayout, G: np.ndarray) -> np.ndarray:
    """Whether global cells G (m, 3) (possibly beyond a periodic side) are on the level."""
    ok = _inside(level, G)
    return ok & level.covers(level.wrap(np.where(ok[:, None], G, 0)))


def _home(level: LevelLayout, cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(slot, ghosted local coordinates) of global cells (m, 3) on the level."""
    W = level.wrap(cell)
    blk = W // level.block
    slot = level.slot_of_block(blk)
    if np.any(slot < 0):
        raise ValueError("a flux stencil's cell is not on its level")
    return slot, W - blk * level.block + level.ghost


def stencil(level: LevelLayout, slot: np.ndarray, L: np.ndarray, c: int, a: int
            ) -> np.ndarray:
    """(m, 6) flat indices of `edge_flux` through the a-side between the c-faces at local
    L - e_a and L: u_c at L + (-2, -1, 0, 1) e_a, u_a at L and L - e_c."""
    ea, ec = _unit(a), _unit(c)
    cols = [face_flat(level, slot, L + k * ea, c) for k in (-2, -1, 0, 1)]
    cols += [face_flat(level, slot, L, a), face_flat(level, slot, L - ec, a)]
    return np.stack(cols, 1)


def _tangential(child, parent, r, cov, c, a, s):
    """Rows on coarse faces of component c whose CV's a-side (s: +1 upper, -1 lower) lies
    on the coarse-fine boundary."""
    ea, ec = _unit(a), _unit(c)
    b = 3 - a - c
    D = cov - s * ea
    D = D[_inside(parent, D) & ~_on_level(child, D * r)]
    F = np.concatenate([D, D + ec])
    F = np.unique(_wrap_periodic(parent, F), axis=0)
    # a valid coarse face: both its cells coarse (not a coarse-fine face), inside the box
    below = F - ec
    ok = (_inside(parent, F) & _inside(parent, below)
          & ~_on_level(child, F * r) & ~_on_level(child, below * r))
    F = F[ok]
    m = len(F)
    # 2r half-fine-cell segments along c over [r F_c - r/2, r F_c + r/2]
    j = np.arange(2 * r)
    t2 = 2 * r * F[:, c:c + 1] - r + j[None, :]           # 2 × segment start, fine units
    y = t2 // 2                                            # fine cell of the segment
    f_up = (t2 % 2) == 1                                   # the segment's face: y + 1
    q = r * (F[:, a] + (s > 0))                            # the boundary, fine a index
    a_in = np.where(s > 0, q, q - 1)
    n = np.arange(r)
    # fine cells (m, 2r, r): a = a_in, c = y, b = r F_b + n
    cell = np.zeros((m, 2 * r, r, 3), dtype=np.int64)
    cell[..., a] = a_in[:, None, None]
    cell[..., c] = y[:, :, None]
    cell[..., b] = (r * F[:, b])[:, None, None] + n[None, None, :]
    flat_cells = cell.reshape(-1, 3)
    fine = _on_level(child, flat_cells).reshape(m, 2 * r, r)
    seg_fine = fine.all(axis=2)                            # blocks are whole coarse cells
    use = seg_fine.any(axis=1)
    F, fine_seg = F[use], seg_fine[use]
    cell, f_up = cell[use], f_up[use]
    m = len(F)
    inv_H = 1.0 / parent.h
    # fine entries: one per fine segment and b row
    sel = np.broadcast_to(fine_seg[:, :, None], cell.shape[:3])
    rows_f = np.broadcast_to(np.arange(m)[:, None, None], cell.shape[:3])[sel]
    cf = cell[sel]
    slot, L = _home(child, cf)
    L = L + np.broadcast_to(f_up[:, :, None], cell.shape[:3])[sel][:, None] * ec
    L[:, a] += 1 if s < 0 else 0          # the flux between a-faces a_in and a_in + 1
    idx_f = stencil(child, slot, L, c, a)
    w_f = np.full(len(rows_f), s * inv_H / (2 * r * r))
    # coarse entries: the whole coarse flux taken out; where half of the side borders
    # unrefined cells, that half's mean (centred H/4 beyond the face, away from the fine
    # part) extrapolated from this coarse flux and the next one's: ¾ F + ¼ F_next
    crs_half = (~fine_seg).any(axis=1)
    away = np.where(fine_seg[:, 0], 1, -1)                 # fine part below: next above
    slot_c, Lc = _coarse_home(parent, F, c, a, s)
    idx_c = stencil(parent, slot_c, Lc, c, a)
    w_c = s * inv_H * np.where(crs_half, 0.5 * 0.75 - 1.0, -1.0)
    dst = face_flat(parent, slot_c, Lc - (ea if s > 0 else 0), c)
    part = np.nonzero(crs_half)[0]
    slot_n, Ln = _coarse_home(parent, F[part] + away[part, None] * ec, c, a, s)
    idx_n = stencil(parent, slot_n, Ln, c, a)
    w_n = np.full(len(part), s * inv_H * 0.5 * 0.25)
    return _csr(c, a, False, dst, [(np.arange(m), 0, idx_c, w_c), (part, 0, idx_n, w_n),
                                   (rows_f, 1, idx_f, w_f)])


def _coarse_home(parent, F, c, a, s):
    """(slot, local L) of the coarse flux through the a-side (s) of the CVs of coarse
    c-faces F (m, 3): L the c-face at the side's upper a index."""
    ec, ea = _unit(c), _unit(a)
    below = ~_on_level(parent, F)                 # stored as the upper face of the cell below
    slot, L = _home(parent, np.where(below[:, None], F - ec, F))
    L = L + below[:, None] * ec
    return slot, L + (ea if s > 0 else 0)


def _normal(child, parent, r, cov, a, s):
    """Rows on the fine faces of component a on the coarse-fine boundary normal to a
    (s: +1 the coarse cell below, fine above; -1 the other way round): extended CVs."""
    ea = _unit(a)
    D = cov - s * ea
    D = D[_inside(parent, D) & ~_on_level(child, D * r)]
    D = np.unique(D, axis=0)
    m = len(D)
    # the r² fine faces on the boundary side of coarse cell D
    q = r * (D[:, a] + (s > 0))
    tr = [np.arange(1) if d == a else np.arange(r) for d in range(3)]
    off = np.stack(np.meshgrid(*tr, indexing="ij"), -1).reshape(-1, 3)
    cell = r * D[:, None, :] + off[None]
    cell[..., a] = np.where(s > 0, q, q - 1)[:, None]
    cell = cell.reshape(-1, 3)
    row_D = np.repeat(np.arange(m), len(off))
    slot, L = _home(child, cell)
    Lq = L.copy()
    Lq[:, a] += 0 if s > 0 else 1                          # local of the boundary face
    dst = face_flat(child, slot, Lq, a)
    h, ext = child.h, 0.5 * (r + 1) * child.h
    lo_f = stencil(child, slot, Lq, a, a)                 # between faces q-1 and q
    hi_f = stencil(child, slot, Lq + ea, a, a)            # between faces q and q+1
    slot_c, Lc = _home(parent, D)
    idx_c = stencil(parent, slot_c, Lc + ea, a, a)[row_D]  # through D's centre
    k = len(dst)
    if s > 0:   # CV [q - r/2, q + 1/2]: H = (F_hi - F_crs)/ext + transverse
        terms = [(hi_f, 1.0 / ext - 1.0 / h), (lo_f, 1.0 / h), (idx_c, -1.0 / ext)]
    else:       # CV [q - 1/2, q + r/2]: H = (F_crs - F_lo)/ext + transverse
        terms = [(lo_f, 1.0 / h - 1.0 / ext), (hi_f, -1.0 / h), (idx_c, 1.0 / ext)]
    lv = [1, 1, 0]
    return _csr(a, a, True, dst, [(np.arange(k), lv[i], t, np.full(k, w))
                                  for i, (t, w) in enumerate(terms)])


def _csr(c, a, on_fine, dst, parts) -> FluxRows:
    """FluxRows from [(row (E,), level, idx (E, 6), weight (E,))]; entries of a row that
    evaluate the same flux (the two half segments of one fine CV side) are merged."""
    row = np.concatenate([p[0] for p in parts])
    lev = np.concatenate([np.full(len(p[0]), p[1]) for p in parts])
    idx = np.concatenate([p[2] for p in parts])
    w = np.concatenate([np.broadcast_to(p[3], (len(p[0]),)) for p in parts])
    key = np.column_stack([row, lev, idx])
    key, inv = np.unique(key, axis=0, return_inverse=True)      # sorted by row
    weight = np.zeros(len(key))
    np.add.at(weight, inv.reshape(-1), w)
    count = np.bincount(key[:, 0], minlength=len(dst))
    return FluxRows(c, a, on_fine, np.asarray(dst, dtype=np.int64),
                    np.concatenate([[0], np.cumsum(count)]), key[:, 1], key[:, 2:], weight)


def momentum_flux_rows(child: LevelLayout, parent: LevelLayout, ratio: int,
                       tangential: bool = True, normal: bool = True) -> list[FluxRows]:
    """Every reflux row between ``child`` and its ``parent`` (non-empty groups only)."""
    cov = covered_cells(child, parent, ratio)
    out = []
    for a in range(3):
        for s in (-1, 1):
            if normal:
                out.append(_normal(child, parent, ratio, cov, a, s))
            for c in range(3):
                if c != a and tangential:
                    out.append(_tangential(child, parent, ratio, cov, c, a, s))
    return [g for g in out if g.n_rows]
