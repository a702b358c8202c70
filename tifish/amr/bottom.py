"""The coarsest multigrid level solved directly: a sparse LU of its 7-point Laplacian.

The chain of uniform levels below level 0 halves while every side is a multiple of 4 (a
block layout needs even blocks), so a level 0 of 48 × 36 × 36 cells stops at 24 × 18 × 18.
Gauss-Seidel there needs ~n² sweeps (error modes decay like 1 - c/n²): 2 300 sweeps over
7 776 cells, more than the rest of the V-cycle. Instead the level's operator (the same
ghost rows: wall mirrors, periodic copies) is factorised once on the host, one unknown pinned
(the problem is singular: Neumann or periodic on every side), and each
V-cycle solves it exactly: one copy of the level down and back (a few thousand values).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from tifish.amr import device
from tifish.amr.ghosts import build_ghost_table, row_entries
from tifish.amr.layout import LevelLayout


class DirectBottom:
    """∇²x = rhs on ``layout`` (a uniform level: every block present), x of zero mean."""

    def __init__(self, layout: LevelLayout):
        flat, _ = layout.interior_cells()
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
        # pin the first unknown (its row becomes x₀ = 0): the singular, compatible problem
        # then has one solution; the mean is removed after the solve. (Bordering with the
        # constraint Σx = 0 adds a dense row and column, and the LU fills in: 5× slower.)
        A = A.tolil()
        A[0, :] = 0.0
        A[0, 0] = 1.0
        self.lu = splu(A.tocsc())
        self.flat = flat
        self.h2 = layout.h ** 2
        self.n = n_unknowns

    def solve(self, x, rhs) -> None:
        """x (a level array, ndarray) ← the zero-mean solution for ``rhs`` (interior cells;
        x's ghosts are left as they were)."""
        b = self.h2 * device.download(rhs).reshape(-1)[self.flat].astype(np.float64)
        b -= b.mean()
        b[0] = 0.0
        sol = self.lu.solve(b)
        full = device.download(x).reshape(-1)
        full[self.flat] = (sol - sol.mean()).astype(full.dtype)
        device.upload(x, full)
