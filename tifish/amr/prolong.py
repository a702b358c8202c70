"""Filling a rebuilt level from the old one and its (new) coarser level: the regrid transfers.

Faces and cells that the old level held keep their values (fine data are authoritative).
Faces of new fine blocks come from the coarser level by a divergence-preserving
prolongation, built for any ratio in three steps per new coarse cell C (its r³ children):

1. every fine face gets a triquadratic interpolation of the 27 nearest coarse faces of its
   component, conservative across the face (the velocities are face means: the quadratic
   whose means over the coarse faces are theirs, averaged over the fine face) and through
   the three nearest coarse planes along it: third order, and the r² fine faces on a
   coarse face average to it;
2. the r² fine faces on each face of C are shifted by one constant so that their mean is
   the coarse face's value (zero but for rounding after step 1; kept so the coarse flux is
   kept whatever step 1 does: mass is conserved, and the coarse
   cells next to C see the same flux as before); faces that the old level held keep their
   values (their mean already is the coarse value: covered coarse faces are the
   restriction of the fine ones);
3. the faces inside C are corrected by the gradient of a local potential, the solution of
   a Neumann problem on the r³ children, so that every child's divergence equals C's
   (a local discrete projection, as Basilisk's `refine_face_solenoidal` does at r = 2;
   Tóth & Roe 2002 reach the same property with explicit formulas at r = 2).

So the composite divergence of the rebuilt hierarchy equals the old one cell for cell: a
divergence-free field stays divergence free, to rounding. The step-2 shift and the step-3
correction are of the size of the interpolation's divergence error, O(h²) relative, so the
prolongation keeps step 1's accuracy in smooth flow.

Cell values (pressure, ψ) of new blocks are the triquadratic interpolation of the coarser
level's cells. Everything here runs once per regrid on the host (vectorised NumPy over the
new cells' faces).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from tifish.amr.face_ghosts import canonical_face, face_flat, face_size, own_mask, face_dims
from tifish.amr.ghosts import NestingError, quadratic_weights
from tifish.amr.layout import LevelLayout


def own_faces(level: LevelLayout, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(flat (m,), global faces (m, 3)) of every own face of ``level`` (component
    ``axis``; faces on a side shared by two blocks appear once per block)."""
    g, B = level.ghost, level.block
    loc = np.stack(np.meshgrid(*[np.arange(d) for d in face_dims(level, axis)],
                               indexing="ij"), -1).reshape(-1, 3)[own_mask(level, axis)]
    nb = level.n_blocks
    slot = np.repeat(np.arange(nb), len(loc))
    loc = np.tile(loc, (nb, 1))
    return face_flat(level, slot, loc, axis), level.blocks[slot] * B + loc - g


def _held(old: LevelLayout | None, F: np.ndarray, axis: int) -> np.ndarray:
    if old is None or old.n_blocks == 0:
        return np.full(F.shape[:-1], -1, dtype=np.int64)
    return canonical_face(old, F, axis)


def mean_weights(xi: np.ndarray, width: float) -> np.ndarray:
    """Weights (…, 3) on the means over three unit intervals centred at -1, 0, 1 giving the
    mean over the interval of ``width`` centred at ``xi`` of the quadratic with those means
    (the averages of the sub-intervals average to the middle interval's mean)."""
    xi = np.asarray(xi, dtype=np.float64)[..., None]
    curv = xi[..., 0] ** 2 + (width ** 2 - 1.0) / 12.0
    return (np.array([0.0, 1.0, 0.0]) + xi * np.array([-0.5, 0.0, 0.5])
            + curv[..., None] * np.array([0.5, -1.0, 0.5]))


def face_stencil(parent: LevelLayout, F: np.ndarray, r: int, axis: int
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(parent canonical faces (…, 27), weights (…, 27)) giving the fine face means of
    component ``axis`` at fine faces F (…, 3) from the parent's face means: across the faces
    the quadratic with the coarse faces' means (`mean_weights`: the r² fine faces on a
    coarse face average to it), along the normal the quadratic through the three nearest
    planes."""
    X = (F + 0.5) / r - 0.5
    X[..., axis] = F[..., axis] / r
    c = np.floor(X + 0.5).astype(np.int64)
    q = [quadratic_weights(X[..., a] - c[..., a]) if a == axis
         else mean_weights(X[..., a] - c[..., a], 1.0 / r) for a in range(3)]
    return _stencil_nodes(c, lambda N: canonical_face(parent, N, axis)), _tensor(q)


def interpolate_faces(parent: LevelLayout, values: np.ndarray, F: np.ndarray, r: int,
                      axis: int) -> np.ndarray:
    """Fine face means (…,) at faces F from the parent's canonical faces ``values`` (its
    flat array), by `face_stencil`."""
    nodes, w = face_stencil(parent, F, r, axis)
    return np.sum(values[nodes] * w, axis=-1)


def _stencil_nodes(c: np.ndarray, lookup) -> np.ndarray:
    """Flat indices (…, 27) of the 3³ nodes around base nodes c (…, 3), looked up once per
    distinct base (r³ fine values share one)."""
    flat = c.reshape(-1, 3)
    if len(flat) == 0:
        return np.zeros(c.shape[:-1] + (27,), dtype=np.int64)
    lo = flat.min(0)
    span = flat.max(0) - lo + 1
    key = ((flat[:, 0] - lo[0]) * span[1] + flat[:, 1] - lo[1]) * span[2] + flat[:, 2] - lo[2]
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    base = flat[first]
    offsets = np.asarray(list(np.ndindex(3, 3, 3))) - 1
    idx = lookup(base[:, None, :] + offsets[None])
    if np.any(idx < 0):
        raise NestingError("a new fine value's interpolation reaches beyond the coarser "
                           "level")
    return idx[inverse.ravel()].reshape(c.shape[:-1] + (27,))


def _tensor(q: list) -> np.ndarray:
    """Weights (…, 27) of the 3³ nodes from per-axis weights [(…, 3)] × 3."""
    w = (q[0][..., :, None, None] * q[1][..., None, :, None] * q[2][..., None, None, :])
    return w.reshape(w.shape[:-3] + (27,))


def cell_stencil(parent: LevelLayout, G: np.ndarray, r: int) -> tuple[np.ndarray, np.ndarray]:
    """(parent flat cells (…, 27), weights (…, 27)) of the triquadratic interpolation of a
    cell array at fine cells G (…, 3)."""
    X = (G + 0.5) / r - 0.5
    c = np.floor(X + 0.5).astype(np.int64)
    q = [quadratic_weights(X[..., a] - c[..., a]) for a in range(3)]
    return _stencil_nodes(c, lambda N: parent.locate(parent.wrap(N))), _tensor(q)


def new_parent_cells(level: LevelLayout, old: LevelLayout | None, r: int) -> np.ndarray:
    """Coarse cells (M, 3) under ``level``'s blocks whose children ``old`` did not hold."""
    nbc = level.block // r
    q = np.stack(np.meshgrid(*[np.arange(nbc)] * 3, indexing="ij"), -1).reshape(-1, 3)
    P = (level.blocks[:, None, :] * nbc + q[None]).reshape(-1, 3)
    if old is not None and old.n_blocks:
        P = P[~old.covers(P * r)]
    return P


@lru_cache(maxsize=4)
def _local_laplacian_pinv(r: int) -> np.ndarray:
    """Pseudo-inverse (r³, r³) of the Neumann graph Laplacian of an r³ block of cells."""
    n = r ** 3
    idx = np.arange(n).reshape(r, r, r)
    A = np.zeros((n, n))
    for a in range(3):
        lo = np.take(idx, np.arange(r - 1), axis=a).ravel()
        hi = np.take(idx, np.arange(1, r), axis=a).ravel()
        A[lo, hi] += 1
        A[hi, lo] += 1
        A[lo, lo] -= 1
        A[hi, hi] -= 1
    return np.linalg.pinv(A)


def _local_faces(P: np.ndarray, r: int, axis: int) -> np.ndarray:
    """Global fine faces (M, r+1, r, r, 3) of component ``axis`` around coarse cells P, with
    the axis's face index first (0 and r: on the coarse faces)."""
    span = [np.arange(r)] * 3
    span[axis] = np.arange(r + 1)
    L = np.stack(np.meshgrid(*span, indexing="ij"), -1)          # (…, 3) in xyz order
    L = np.moveaxis(L, axis, 0)                                 # face index first
    return P[:, None, None, None, :] * r + L[None]


def _to_xyz(a: np.ndarray, axis: int) -> np.ndarray:
    """(M, k, r, r) with the axis's index first → the same in x, y, z order."""
    return np.moveaxis(a, 1, axis + 1)


class LevelTransfer:
    """What a rebuilt level takes from the old level and its (already rebuilt) parent, as
    index tables built once and applied to every quantity of the level (the velocity, both
    momentum histories, p and ψ): the faces and cells the old level held, the stencils of
    the new ones, and the new coarse cells' faces of the local projection."""

    def __init__(self, parent: LevelLayout, level: LevelLayout, old: LevelLayout | None,
                 r: int):
        self.parent, self.level, self.r = parent, level, r
        self.faces = []                    # per component: held (dst, src), new (dst, stencil)
        for c in range(3):
            dst, F = own_faces(level, c)
            src = _held(old, F, c)
            held = src >= 0
            self.faces.append((dst[held], src[held], dst[~held],
                               face_stencil(parent, F[~held], r, c)))
        flat, G = level.interior_cells()
        src = old.locate(G) if old is not None and old.n_blocks else np.full(len(G), -1)
        held = src >= 0
        self.cells = (flat[held], src[held], flat[~held], cell_stencil(parent, G[~held], r))
        # the new coarse cells C: per component their children's faces (M, r+1, r, r), the
        # coarse faces on C's two sides, and which of those sides the old level did not hold
        P = new_parent_cells(level, old, r)
        self.n_new = len(P)
        unit = np.eye(3, dtype=np.int64)
        self.local = []
        for c in range(3):
            F = _local_faces(P, r, c)
            sides = [(canonical_face(parent, P + (side // r) * unit[c], c),
                      np.all(_held(old, F[:, side], c) < 0, axis=(1, 2)))
                     for side in (0, r)]
            self.local.append((canonical_face(level, F, c), sides))

    def velocity(self, parent_u: list, old_u: list | None,
                 solenoidal: bool = True) -> list[np.ndarray]:
        """New flat face arrays [3] of the level (module docstring; ``solenoidal`` False:
        step 1 alone, for quantities without a divergence constraint such as the momentum
        history)."""
        out = []
        for c, (dst_h, src_h, dst_n, (nodes, w)) in enumerate(self.faces):
            arr = np.zeros(face_size(self.level, c))
            if len(dst_h):
                arr[dst_h] = old_u[c][src_h]
            arr[dst_n] = np.sum(parent_u[c][nodes] * w, axis=-1)
            out.append(arr)
        if solenoidal and self.n_new:
            self._project(parent_u, out)
        return out

    def _project(self, parent_u: list, out: list) -> None:
        """Steps 2 and 3 of the module docstring on the new coarse cells' faces in ``out``."""
        r = self.r
        local = []
        for c, (flat, sides) in enumerate(self.local):
            u = out[c][flat]
            # step 2: the fine faces on C's two c-faces carry the coarse face's flux
            for side, (coarse, fresh) in zip((0, r), sides):
                shift = parent_u[c][coarse] - u[:, side].mean(axis=(1, 2))
                u[fresh, side] += shift[fresh, None, None]
            local.append(u)
        # step 3: a local projection onto children whose divergence is C's
        div = sum(_to_xyz(u[:, 1:] - u[:, :-1], c) for c, u in enumerate(local))
        target = div.mean(axis=(1, 2, 3))
        rhs = (div - target[:, None, None, None]).reshape(self.n_new, -1)
        phi = (rhs @ _local_laplacian_pinv(r).T).reshape(self.n_new, r, r, r)
        for c, (u, (flat, sides)) in enumerate(zip(local, self.local)):
            ph = np.moveaxis(phi, c + 1, 1)
            u[:, 1:-1] -= ph[:, 1:] - ph[:, :-1]
            out[c][flat[:, 1:-1].ravel()] = u[:, 1:-1].ravel()
            for side, (_, fresh) in zip((0, r), sides):
                out[c][flat[fresh, side].ravel()] = u[fresh, side].ravel()

    def cell_values(self, parent_x: np.ndarray, old_x: np.ndarray | None) -> np.ndarray:
        """New flat cell array of the level: cells the old level held copied, the rest
        interpolated from the parent (`cell_stencil`)."""
        dst_h, src_h, dst_n, (nodes, w) = self.cells
        arr = np.zeros(max(self.level.size, 1))
        if len(dst_h):
            arr[dst_h] = old_x[src_h]
        arr[dst_n] = np.sum(parent_x[nodes] * w, axis=-1)
        return arr


def prolong_velocity(parent: LevelLayout, parent_u: list, level: LevelLayout,
                     old: LevelLayout | None, old_u: list | None, r: int,
                     solenoidal: bool = True) -> list[np.ndarray]:
    """`LevelTransfer.velocity` for one quantity."""
    return LevelTransfer(parent, level, old, r).velocity(parent_u, old_u, solenoidal)


def prolong_cells(parent: LevelLayout, parent_x: np.ndarray, level: LevelLayout,
                  old: LevelLayout | None, old_x: np.ndarray | None, r: int) -> np.ndarray:
    """`LevelTransfer.cell_values` for one quantity."""
    return LevelTransfer(parent, level, old, r).cell_values(parent_x, old_x)
