"""Geometric multigrid for the pressure Poisson problem on the uniform grid.

Levels halve every axis while all are even and at least 4 (cell-centred coarsening: a coarse
cell is 8 fine cells); the coarsest level is solved by serial Gauss-Seidel in one launch.
V(1,2) cycles with red-black Gauss-Seidel smoothing, residual restriction fused with the
8-child average, trilinear prolongation. (V(1,2), not V(2,2): the factor per cycle is about
0.085 instead of 0.055 on 64³, still far below the 0.15 required, for 3/4 of the smoothing
work; the warm-started time step still needs one cycle. V(1,1), about 0.15-0.16, fails it.)
The convergence test inside `solve` measures the residual on the red cells only: after the
closing black half sweep the black cells' residual is zero up to rounding (see
`poisson.residual_stats_color`), so this is the full residual at half the cost. The conditions (periodic or Neumann per axis) make
the problem singular: the right-hand side's mean is removed on the coarsest level and the
convergence test measures the residual with its mean removed (the part a solution can reach).
Cost per cell is flat with size: each level costs a fixed number of sweeps over its cells.
"""
from __future__ import annotations

import math
import warnings

import taichi as ti

from tifish.kernels import poisson, pool, readback
from tifish.kernels.threads import LIGHT, one_thread


class Multigrid:
    """A x = b on ``shape`` cells (A = h² ∇², 7-point), x = ``self.x[0]``, b = ``self.b[0]``.

    dtype: ti.f32/ti.f64. periodic: per-axis flags (else homogeneous Neumann).
    pre, post: Gauss-Seidel sweeps (each a red and a black half sweep) per level.
    """

    def __init__(self, shape, dtype, periodic=(True, True, True), pre: int = 1,
                 post: int = 2):
        self.per = sum(1 << a for a in range(3) if periodic[a])
        self.pre, self.post = int(pre), int(post)
        shapes = [tuple(int(n) for n in shape)]
        while all(n % 2 == 0 and n >= 4 for n in shapes[-1]):
            shapes.append(tuple(n // 2 for n in shapes[-1]))
        self.shapes = shapes
        # one set from the pool (`tifish.kernels.pool`): x, b per level, r (scratch for
        # diagnostics) and the float64 sums
        got = pool.fields(self, [pool.spec(dtype, s) for s in shapes + shapes + shapes[:1]]
                          + [pool.spec(ti.f64, 3)])
        n = len(shapes)
        self.x, self.b, self.r, self._stats = got[:n], got[n:2 * n], got[2 * n], got[2 * n + 1]
        if math.prod(shapes[-1]) > 4096:
            warnings.warn(f"multigrid: coarsest level {shapes[-1]} is large (grid {shapes[0]} "
                          "halves only while every side is even and ≥ 4); the serial coarse "
                          "solve will dominate: choose sides with more factors of 2",
                          stacklevel=3)
        nmax = max(shapes[-1])
        # Gauss-Seidel on the coarsest grid: error modes decay like 1 - c/n², so sweeps ∝ n².
        self.coarse_sweeps = int(min(2000, max(20, 4 * nmax * nmax)))
        self.cycles_total = 0
        # levels from here down run on one thread (`threads.one_thread`, a smoothing half
        # sweep being the test): two launches each, `poisson.descend` and `poisson.ascend`
        self.serial_from = next((l for l, s in enumerate(shapes)
                                 if one_thread(math.prod(s) // 2, LIGHT)), len(shapes) - 1)
        # red-only residual after a cycle: valid when the last half sweep was black and no
        # periodic axis has odd length (there a wrapped neighbour would share the colour)
        self._colour_residual = self.post > 0 and all(
            n % 2 == 0 or not periodic[a] for a, n in enumerate(shapes[0]))

    # --- norms -------------------------------------------------------------------------
    def norm(self, f) -> float:
        """‖f - mean(f)‖₂ of a cell field."""
        poisson.field_stats(f, self._stats)
        return self.stats_norm(f)

    def stats_norm(self, f) -> float:
        """‖f - mean(f)‖₂ from the sums a kernel left in ``self.stats`` (Σ f, Σ f²)."""
        s, s2, _ = readback.read3(self._stats)
        n = f.shape[0] * f.shape[1] * f.shape[2]
        return math.sqrt(max(s2 - s * s / n, 0.0))

    @property
    def stats(self):
        """float64 field (3,) that fused kernels fill with Σ and Σ² of a cell field (and [2]:
        a kernel-specific third sum)."""
        return self._stats

    def residual_norm(self) -> float:
        """‖r - mean(r)‖₂, r = b - A x on the finest level."""
        poisson.residual_stats(self.x[0], self.b[0], self.per, self._stats)
        s, s2, _ = readback.read3(self._stats)
        n = math.prod(self.shapes[0])
        return math.sqrt(max(s2 - s * s / n, 0.0))

    def _residual_after_cycle(self, shift: float) -> float:
        """`residual_norm` right after `vcycle(0, shift)`: the red cells are summed, each
        black cell adds r = shift exactly (it solved A x = b - shift)."""
        if not self._colour_residual:
            return self.residual_norm()
        poisson.residual_stats_color(self.x[0], self.b[0], 0, self.per, self._stats)
        s, s2, _ = readback.read3(self._stats)
        n = math.prod(self.shapes[0])
        n_black = (n - math.prod(m % 2 for m in self.shapes[0])) // 2
        s += n_black * shift
        s2 += n_black * shift * shift
        return math.sqrt(max(s2 - s * s / n, 0.0))

    # --- cycles ------------------------------------------------------------------------
    def vcycle(self, level: int = 0, shift: float = 0.0) -> None:
        """One V-cycle on ``level``; shift: subtracted from b (the finest rhs's mean)."""
        x, b = self.x[level], self.b[level]
        if level == len(self.shapes) - 1:
            poisson.coarse_solve(x, b, self.per, self.coarse_sweeps, 1, *self.shapes[level])
            return
        if level >= self.serial_from:
            poisson.descend(x, b, self.b[level + 1], self.x[level + 1], self.per, shift,
                            2 * self.pre)
            self.vcycle(level + 1)
            poisson.ascend(self.x[level + 1], x, b, self.per, shift, 2 * self.post)
            return
        for _ in range(self.pre):
            poisson.smooth(x, b, 0, self.per, shift)
            poisson.smooth(x, b, 1, self.per, shift)
        poisson.restrict_residual(x, b, self.b[level + 1], self.x[level + 1], self.per, shift)
        self.vcycle(level + 1)
        poisson.prolong_add(self.x[level + 1], x, self.per)
        for _ in range(self.post):
            poisson.smooth(x, b, 0, self.per, shift)
            poisson.smooth(x, b, 1, self.per, shift)

    def solve(self, target: float, max_cycles: int, min_cycles: int = 0,
              mean: float | None = None) -> tuple[int, float]:
        """V-cycles from the current x until ‖r‖ ≤ target (at least ``min_cycles``; with
        min_cycles ≥ 1 the initial residual is not measured). ``mean``: the mean of b if
        known (else measured); it is removed, as the singular problem requires.
        Returns (cycles, ‖r‖)."""
        if mean is None:
            poisson.field_stats(self.b[0], self._stats)
            mean = float(self._stats[0]) / math.prod(self.shapes[0])
        res = math.inf if min_cycles > 0 else self.residual_norm()
        cycles = 0
        while cycles < max_cycles and (res > target or cycles < min_cycles):
            self.vcycle(0, mean)
            cycles += 1
            res = self._residual_after_cycle(mean)
        self.cycles_total += cycles
        return cycles, res
