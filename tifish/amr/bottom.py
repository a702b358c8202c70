"""The coarsest multigrid level solved directly: by fast diagonalisation, or a sparse LU of
its 7-point Laplacian.

The chain of uniform levels below level 0 halves while every side is a multiple of 4 (a
block layout needs even blocks), so a level 0 of 48 × 36 × 36 cells stops at 24 × 18 × 18.
Gauss-Seidel there needs ~n² sweeps (error modes decay like 1 - c/n²): 2 300 sweeps over
7 776 cells, more than the rest of the V-cycle. Instead the level's operator (the same
ghost rows: wall mirrors, periodic copies) is factorised once on the host, one unknown pinned
(the problem is singular: Neumann or periodic on every side), and each
V-cycle solves it exactly: one copy of the level down and back (a few thousand values).

On a box whose sides are each a mirror (wall) or periodic, as every side is for the
projection, the operator is separable: A = Tx ⊗ I ⊗ I + I ⊗ Ty ⊗ I + I ⊗ I ⊗ Tz with 1-D
operators T of n cells. With T = Q Λ Qᵀ per axis (symmetric), A⁻¹ b is three small dense
transforms, a division by λx + λy + λz and three transforms back (fast diagonalisation,
Lynch, Rice & Thomas 1964): O(N (nx + ny + nz)) with no fill-in. The 24 × 18 × 18 bottom of
amr-sphere took 4.8 ms per solve through SuperLU (1.6-3.5 million factor entries) and
takes well under a millisecond so. The constant mode (λ = 0) gets no share: the zero-mean
solution. The 1-D operators are built from the layout's periodicity and checked against the
assembled operator (random vectors); a level they do not reproduce gets the LU.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from tifish.amr import device
from tifish.amr.ghosts import build_ghost_table, row_entries
from tifish.amr.layout import LevelLayout


class DirectBottom:
    """∇²x = rhs on ``layout`` (a uniform level: every block present), x of zero mean;
    separable: use the fast diagonalisation where it applies (False: always the LU)."""

    def __init__(self, layout: LevelLayout, separable: bool = True):
        flat, G = layout.interior_cells()
        n_unknowns = len(flat)
        pos = np.full(layout.size, -1, dtype=np.int64)
        pos[flat] = np.arange(n_unknowns)
        t = build_ghost_table(layout, None, 1, "face")
        row_of = np.full(layout.size, -1, dtype=np.int64)
        row_of[t.rows] = np.arange(t.n_rows)
        rows, cols, vals = [np.arange(n_unknowns)], [np.arange(n_unknowns)], [
            np.full(n_unknowns, -6.0)]
        n = layout.n
        for step in (n * n, n, 1):
            for sign in (1, -1):
                nb = flat + sign * step
                same = pos[nb] >= 0
                rows.append(np.nonzero(same)[0])
                cols.append(pos[nb[same]])
                vals.append(np.ones(same.sum()))
                ghost = np.nonzero(~same)[0]
                r = row_of[nb[ghost]]
                if np.any(r < 0):
                    raise ValueError("a neighbour of the bottom level is neither a cell nor "
                                     "a ghost row")
                count = t.ptr[r + 1] - t.ptr[r]
                entries = row_entries(t.ptr, r)
                rows.append(np.repeat(ghost, count))
                cols.append(pos[t.src[entries]])
                vals.append(t.weight[entries])
        A = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n_unknowns, n_unknowns)).tocsr()
        self.flat = flat
        self.h2 = layout.h ** 2
        self.n = n_unknowns
        self.separable = Separable.of(layout, G, A) if separable else None
        if self.separable is not None:
            return
        # pin the first unknown (its row becomes x₀ = 0): the singular, compatible problem
        # then has one solution; the mean is removed after the solve. (Bordering with the
        # constraint Σx = 0 adds a dense row and column, and the LU fills in: 5× slower.)
        A = A.tolil()
        A[0, :] = 0.0
        A[0, 0] = 1.0
        self.lu = splu(A.tocsc())

    def solve(self, x, rhs) -> None:
        """x (a level array, ndarray) ← the zero-mean solution for ``rhs`` (interior cells;
        x's ghosts are left as they were)."""
        b = self.h2 * device.download(rhs).reshape(-1)[self.flat].astype(np.float64)
        b -= b.mean()
        if self.separable is not None:
            sol = self.separable.solve(b)
        else:
            b[0] = 0.0
            sol = self.lu.solve(b)
        full = device.download(x).reshape(-1)
        full[self.flat] = (sol - sol.mean()).astype(full.dtype)
        device.upload(x, full)


def line_operator(n: int, periodic: bool) -> np.ndarray:
    """The 1-D second difference over n cells (unit spacing): periodic, or mirrored at both
    ends (a ghost equal to the cell inside: zero normal derivative)."""
    T = np.zeros((n, n))
    for i in range(n):
        T[i, i] -= 2.0
        for j in (i - 1, i + 1):
            if 0 <= j < n:
                T[i, j] += 1.0
            elif periodic:
                T[i, j % n] += 1.0
            else:
                T[i, i] += 1.0
    return T


#: Qᵀ b and Q b̂ over the three axes
FORWARD, BACK = "ia,jb,kc,ijk->abc", "ai,bj,ck,ijk->abc"


class Separable:
    """A⁻¹ by fast diagonalisation (module docstring) for unknowns at global cells G."""

    def __init__(self, cells, periodic, G: np.ndarray):
        self.shape = tuple(int(c) for c in cells)
        self.order = np.ravel_multi_index(tuple(np.asarray(G).T), self.shape)
        self.T = [line_operator(self.shape[a], bool(periodic[a])) for a in range(3)]
        self.Q, lam = [], []
        for T in self.T:
            w, q = np.linalg.eigh(T)
            self.Q.append(q)
            lam.append(w)
        total = lam[0][:, None, None] + lam[1][None, :, None] + lam[2][None, None, :]
        zero = np.abs(total) <= 1e-10 * np.abs(total).max()
        self.inverse = np.where(zero, 0.0, 1.0 / np.where(zero, 1.0, total))
        self._paths = [np.einsum_path(spec, *self.Q, self.inverse, optimize="optimal")[0]
                       for spec in (FORWARD, BACK)]

    @classmethod
    def of(cls, layout: LevelLayout, G: np.ndarray, A) -> "Separable | None":
        """The separable solver of ``layout`` if it reproduces the assembled operator A
        (rows in the order of G), else None."""
        if len(G) != int(np.prod(layout.cells)):
            return None
        sep = cls(layout.cells, layout.periodic, G)
        rng = np.random.default_rng(0)
        for _ in range(2):
            v = rng.standard_normal(len(G))
            if np.max(np.abs(A @ v - sep.apply(v))) > 1e-10 * np.max(np.abs(v)):
                return None
        return sep

    def _dense(self, v: np.ndarray) -> np.ndarray:
        out = np.empty(len(self.order))
        out[self.order] = v
        return out.reshape(self.shape)

    def apply(self, v: np.ndarray) -> np.ndarray:
        """A v (v in the order of G), through the 1-D operators."""
        x = self._dense(v)
        out = (np.einsum("ij,jbc->ibc", self.T[0], x) + np.einsum("ij,ajc->aic", self.T[1], x)
               + np.einsum("ij,abj->abi", self.T[2], x))
        return out.reshape(-1)[self.order]

    def solve(self, b: np.ndarray) -> np.ndarray:
        """The zero-mean x with A x = b (b in the order of G, its mean removed)."""
        Qx, Qy, Qz = self.Q
        bh = np.einsum(FORWARD, Qx, Qy, Qz, self._dense(b), optimize=self._paths[0])
        bh *= self.inverse
        x = np.einsum(BACK, Qx, Qy, Qz, bh, optimize=self._paths[1])
        return x.reshape(-1)[self.order]
