"""The composite-grid Poisson problem ∇²φ = b on a `Hierarchy`, solved by BiCGStab with an
FAC multigrid V-cycle as the preconditioner.

Composite operator. The unknowns are the cells of every level not covered by a finer one;
a covered cell holds the mean of its r³ children. The 7-point Laplacian acts on each level
with ghosts from `tifish.amr.ghosts` (the quadratic coarse-fine ghosts); at a coarse-fine
face the coarse cell's flux is replaced by the mean of the r² fine fluxes (refluxing). The
sum of the operator over the composite grid (volume weighted) is then exactly the boundary
flux (zero on periodic and wall boundaries), so the singular problem is compatible once b's
volume-weighted mean is removed. The operator is consistent but not symmetric: hence
BiCGStab, not CG.

Preconditioner (FAC V-cycle, correction scheme; McCormick 1989, as IBAMR and AMReX's MLMG
do). Multigrid levels run from the finest down: each refinement level, then (at ratio 4) an
intermediate level of the same blocks at twice the spacing (so that every coarsening in the
cycle is by 2, like the uniform multigrid's), then the next coarser refinement level, down to
level 0, whose correction comes from the dense uniform `Multigrid`. Down: zero correction,
ν₁ red-black Gauss-Seidel sweeps with homogeneous coarse-fine ghosts, residual, restriction
onto the covered cells of the next level and the fine flux of the correction into the coarse
cells beside the coarse-fine faces. Up: trilinear prolongation of the coarse correction, ν₂
sweeps with the coarse correction in the ghosts.
"""
from __future__ import annotations

import math
from functools import partial

import numpy as np
import taichi as ti

from tifish.amr import device, host_pool
from tifish.amr.bottom import DirectBottom
from tifish.amr.ghosts import build_ghost_table, merge_packed
from tifish.amr.poisson_tables import composite_tables, fresh_levels, level_jobs
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.mg_level import MGLevel as _MGLevel, coarse_chain
from tifish.amr import sequences as S
from tifish.amr.replay import direct, replayed
from tifish.kernels import amr as K


#: Above this many cell updates per bottom solve (sweeps × cells) the coarsest level is
#: factorised instead (a 6×4×4 bottom takes 15 000, an 8×8×2 one 34 000 (1.4 ms per V-cycle
#: here, serial; its direct solve with host copies about 0.1 ms), a 24×18×18 one 18 million;
#: on a GPU the sweeps run on one thread).
BOTTOM_SWEEP_CELLS = 4_000


class CompositePoisson:
    """∇²φ = b on the composite grid of ``hierarchy`` (walls: zero normal derivative).

    dtype: ti.f32/ti.f64. pre, post: Gauss-Seidel sweeps of the V-cycle per level. reuse: the
    solver of a hierarchy with the same level 0 (a regrid): its level-0 tables, the uniform
    chain below and the bottom solver (its factorisation) are taken over, not rebuilt."""

    def __init__(self, hierarchy: Hierarchy, dtype, pre: int = 2, post: int = 2,
                 reuse: "CompositePoisson | None" = None):
        self.hier = hierarchy
        self.dtype = dtype
        self.pre, self.post = int(pre), int(post)
        lv = hierarchy.levels
        self.mg: list[_MGLevel] = []
        amr_mg: dict[int, _MGLevel] = {}
        if reuse is not None and (reuse.dtype != dtype or reuse.hier.levels[0].keys.tobytes()
                                  != lv[0].keys.tobytes() or reuse.hier.levels[0].h != lv[0].h):
            raise ValueError("a reused solver must have the same level 0 and precision")
        for lay, l, kind in fresh_levels(hierarchy, reuse is not None):
            m = _MGLevel(lay, dtype, l, kind)
            if kind == "amr":
                amr_mg[l] = m
            self.mg.append(m)
        fresh = len(self.mg)
        if reuse is None:
            self.mg.extend(coarse_chain(lv[0], dtype))
        else:           # level 0 and the chain below it do not depend on the finer levels
            amr_mg[0] = reuse.levels[0]
            self.mg.extend(reuse.mg[reuse.mg.index(reuse.levels[0]):])
        for i, m in enumerate(self.mg):
            m.coarse = self.mg[i + 1] if i + 1 < len(self.mg) else None
            if i < fresh and m.kind != "uniform" and m.amr_level > 0:
                m.ghost_parent = amr_mg[m.amr_level - 1]
        build = self.mg[:fresh] if reuse is not None else self.mg
        # the host tables of every level and of the composite operator on worker threads
        composite = host_pool.submit(composite_tables, hierarchy)
        jobs = [level_jobs(m.layout, m.ghost_parent.layout if m.ghost_parent else None,
                           m.coarse.layout if m.coarse else None) for m in build]
        futures = [{k: host_pool.submit(job) for k, job in j.items()} for j in jobs]
        for m, f in zip(build, futures):
            self._device_tables(m, {k: v.result() for k, v in f.items()})
        self._build_composite(amr_mg, composite.result())
        self.bottom_sweeps = 4 * max(self.mg[-1].layout.cells) ** 2 + 8
        # a large coarsest level is solved directly (`tifish.amr.bottom`): Gauss-Seidel would
        # cost bottom_sweeps passes over it
        bottom = self.mg[-1].layout
        if reuse is not None:
            self.direct_bottom, self.bottom_ghosts = reuse.direct_bottom, reuse.bottom_ghosts
        else:
            self.direct_bottom = (DirectBottom(bottom) if self.bottom_sweeps * bottom.n_cells
                                  > BOTTOM_SWEEP_CELLS else None)
            self.bottom_ghosts = device.DeviceGhosts(build_ghost_table(bottom, None, 1,
                                                                       "face"),
                                                     dtype, split=False)
        # reductions (the solver's sums, the flow's maxima): every level's per-block values
        # in one array, level l's from `sums_base(l)`, so one download reads them all
        self._sums_base = np.concatenate([[0], np.cumsum([x.n_blocks for x in lv])])
        self._sums = ti.ndarray(ti.f64, shape=(max(int(self._sums_base[-1]), 1),))
        self.last_iterations = 0
        self.last_vcycles = 0
        self.last_history: list[float] = []

    # --- construction ------------------------------------------------------------------
    def _device_tables(self, m: _MGLevel, t: dict) -> None:
        m.ghosts_face = device.DeviceGhosts(t["face"]["face"], self.dtype)
        m.ghosts_colour = [device.DeviceGhosts(c, self.dtype) for c in t["face"]["colours"]]
        m.ghosts_all = device.DeviceGhosts(merge_packed(t["face"]["face"], t["rest"]),
                                           self.dtype)
        if m.coarse is None:
            return
        pflat, cflat = t["restrict"]
        m.restrict = (device.index_array(pflat), device.index_array(cflat))
        cf, pidx, w = t["prolong"]
        m.prolong = (device.index_array(cf), device.index_array(pidx),
                     device.real_array(w, self.dtype))
        m.reflux = None
        if "reflux" in t and t["reflux"].n_faces:
            m.reflux = device.DeviceReflux(t["reflux"])

    def _build_composite(self, amr_mg: dict, t: dict) -> None:
        """Per refinement level: valid-cell mask and the tables to the next coarser one."""
        hier = self.hier
        self.levels = [amr_mg[l] for l in range(hier.n_levels)]
        self.covered_by = [None] * hier.n_levels   # (parent flat, child flat) ratio r
        self.reflux_r = [None] * hier.n_levels
        for l in range(1, hier.n_levels):
            pflat, cflat = t["covered"][l]
            self.covered_by[l] = (device.index_array(pflat), device.index_array(cflat))
            rt = t["reflux"][l]
            self.reflux_r[l] = device.DeviceReflux(rt) if rt.n_faces else None
        self.masks = [device.real_array(mk, self.dtype) for mk in t["masks"]]
        self.volume = sum(float(np.sum(mk)) * lay.h ** 3 for mk, lay in zip(t["masks"],
                                                                           hier.levels))

    # --- vectors -------------------------------------------------------------------------
    def new_vector(self) -> list:
        """Zeroed arrays, one per refinement level."""
        return [device.level_array(lay, self.dtype) for lay in self.hier.levels]

    def sums_base(self, l: int) -> int:
        """Level l's first entry in the per-block reduction array ``_sums``."""
        return int(self._sums_base[l])

    def sums_max(self) -> float:
        """The largest per-block value a reduction left in ``_sums`` (values ≥ 0)."""
        return float(np.max(device.download(self._sums)[:self._sums_base[-1]], initial=0.0))

    def _partial_sum(self) -> float:
        """Σ over the levels of the per-block sums a sequence left in ``_sums``, × h³."""
        sums, base = device.download(self._sums), self._sums_base
        return sum(float(np.sum(sums[base[l]:base[l + 1]])) * lay.h ** 3
                   for l, lay in enumerate(self.hier.levels))

    def dot(self, x: list, y: list) -> float:
        """Σ over the composite grid of x y h³ (valid cells only)."""
        self._run("dot", S.dot, x=x, y=y)
        return self._partial_sum()

    def integral(self, x: list) -> float:
        """Σ over the composite grid of x h³."""
        self._run("integral", S.integral, x=x)
        return self._partial_sum()

    def remove_mean(self, x: list) -> float:
        """Subtract the volume-weighted mean over the composite grid; return it."""
        mean = self.integral(x) / self.volume
        self._run("add", S.add, {"c": -mean}, x=x)
        return mean

    def axpby(self, x: list, y: list, out: list, a: float, b: float) -> None:
        """out = a x + b y on every level's interior cells (ghosts: after a fill)."""
        self._run("axpby", S.axpby, {"a": a, "b": b}, x=x, y=y, out=out)

    # --- the composite operator (launch sequences: `tifish.amr.sequences`) --------------
    #: replay the solver's launch sequences from compiled graphs (`tifish.amr.replay`): a
    #: V-cycle is about 100 launches, each ~10 µs that way against 50-150 µs from Python;
    #: the same kernels in the same order, so the same numbers
    replay = True

    def _run(self, key: str, body, scalars: dict | None = None, **vectors) -> None:
        """``body(self, launch, **scalars, **vectors)`` (a `tifish.amr.sequences` function;
        vectors: name → list of level arrays; scalars: name → number), replayed from a graph
        recorded once per ``key`` with both as its inputs."""
        scalars = scalars or {}
        if not self.replay:
            body(self, direct, **scalars, **vectors)
            return
        replayed(self.__dict__.setdefault("_graphs", {}), key, body, self, scalars, vectors,
                 self.new_vector)

    def synchronise(self, x: list, kind: str = "face") -> None:
        """Covered cells ← mean of their children (finest first), then ghosts (coarsest
        first), so every level's stencil sees the composite field."""
        self._run(f"synchronise {kind}", partial(S.synchronise, kind=kind), x=x)

    def apply(self, x: list, out: list) -> None:
        """out = L x on the composite grid (covered cells of ``x`` are overwritten)."""
        self._run("apply", S.apply, x=x, out=out)

    def residual_norm(self, x: list, b: list, r: list) -> float:
        """r = b - L x; returns √(Σ r² h³) over the composite grid."""
        self._run("residual", S.residual, x=x, b=b, r=r)
        return math.sqrt(max(self._partial_sum(), 0.0))

    # --- the preconditioner --------------------------------------------------------------
    def vcycle(self, r: list, z: list, add: bool = False) -> None:
        """z ≈ L⁻¹ r (one FAC V-cycle from zero; ``add``: z += that): down to the bottom, the
        bottom (on the host if factorised, between the two sequences), up."""
        self._run("down", S.down, r=r)
        if self.direct_bottom is not None:
            self.direct_bottom.solve(self.mg[-1].e, self.mg[-1].rhs)
        self._run("up add" if add else "up", partial(S.up, add=add), z=z)

    # --- the solve -----------------------------------------------------------------------
    def solve(self, b: list, x: list, rtol: float = 1e-10, max_iterations: int = 50,
              atol: float = 0.0) -> float:
        """BiCGStab (right-preconditioned by `vcycle`) for L x = b - mean(b), from x.

        Stops when ‖r‖ ≤ max(rtol ‖b‖, atol) (‖·‖: √Σ (·)² h³ over the composite grid).
        Returns ‖r‖; ``last_iterations``, ``last_vcycles`` and ``last_history`` (‖r‖ after
        each half iteration) tell how it went. x's mean is removed at the end."""
        self.remove_mean(b)
        if not hasattr(self, "_krylov"):
            self._krylov = {k: self.new_vector()
                            for k in ("r", "r0", "p", "v", "ph", "s", "sh", "t")}
        vec = self._krylov
        for k in ("p", "v"):
            for a in vec[k]:
                a.fill(0)
        r, r0, p, v, ph, s, sh, t = (vec[k] for k in ("r", "r0", "p", "v", "ph", "s", "sh",
                                                      "t"))
        bnorm = math.sqrt(self.dot(b, b))
        target = max(rtol * bnorm, atol)
        res = self.residual_norm(x, b, r)
        self.last_history = [res]
        self.axpby(r, r, r0, 1.0, 0.0)
        rho = alpha = omega = 1.0
        it = vcycles = 0
        while res > target and it < max_iterations:
            rho_new = self.dot(r0, r)
            if rho_new == 0.0:
                break
            beta = (rho_new / rho) * (alpha / omega)
            self.axpby(p, v, p, 1.0, -omega)        # p - ω v
            self.axpby(r, p, p, 1.0, beta)          # r + β (p - ω v)
            self.vcycle(p, ph)
            self.apply(ph, v)
            alpha = rho_new / self.dot(r0, v)
            self.axpby(r, v, s, 1.0, -alpha)
            vcycles += 1
            it += 1
            s_norm = math.sqrt(max(self.dot(s, s), 0.0))
            self.last_history.append(s_norm)
            if s_norm <= target:
                self.axpby(x, ph, x, 1.0, alpha)
                res = s_norm
                break
            self.vcycle(s, sh)
            vcycles += 1
            self.apply(sh, t)
            tt = self.dot(t, t)
            omega = self.dot(t, s) / tt if tt > 0 else 0.0
            self.axpby(x, ph, x, 1.0, alpha)
            self.axpby(x, sh, x, 1.0, omega)
            self.axpby(s, t, r, 1.0, -omega)
            rho = rho_new
            res = math.sqrt(max(self.dot(r, r), 0.0))
            self.last_history.append(res)
        self.remove_mean(x)
        self.synchronise(x)
        self.last_iterations, self.last_vcycles = it, vcycles
        return res

    def solve_fac(self, b: list, x: list, rtol: float = 1e-10, atol: float = 0.0,
                  max_cycles: int = 20, min_cycles: int = 0) -> float:
        """FAC cycles x += V(b - L x) from x until ‖r‖ ≤ max(rtol ‖b‖, atol); falls back to
        `solve` (BiCGStab) if a cycle reduces the residual by less than half. One V-cycle and
        one operator per cycle, where a BiCGStab iteration takes two of each: the projection
        of a time step, warm-started, usually needs one or two cycles (at least
        ``min_cycles``)."""
        self.remove_mean(b)
        r = self._scratch()
        # the time step gives an absolute tolerance (rtol 0): no norm of b to take
        target = max(rtol * math.sqrt(self.dot(b, b)), atol) if rtol > 0 else atol
        res = self.residual_norm(x, b, r)
        if target < 1e-4 * res:
            # a deep solve: BiCGStab's two V-cycles per iteration reduce the residual more per
            # V-cycle than FAC alone (measured on amr-tgv: 8.8 against 12 per step at 1e-10)
            return self.solve(b, x, rtol=rtol, atol=atol)
        self.last_history = [res]
        cycles = 0
        while (res > target or cycles < min_cycles) and cycles < max_cycles:
            self.vcycle(r, x, add=True)
            cycles += 1
            new = self.residual_norm(x, b, r)
            self.last_history.append(new)
            if new > 0.5 * res:
                self.last_vcycles = cycles
                return self.solve(b, x, rtol=rtol, atol=atol)
            res = new
        self.remove_mean(x)
        self.synchronise(x)
        self.last_iterations = self.last_vcycles = cycles
        return res

    def _scratch(self):
        if not hasattr(self, "_residual"):
            self._residual = self.new_vector()
        return self._residual

    def fac_solve(self, b: list, x: list, cycles: int) -> list[float]:
        """FAC alone as a stationary iteration, x += V(b - L x); returns ‖r‖ per cycle."""
        self.remove_mean(b)
        r = self.new_vector()
        hist = [self.residual_norm(x, b, r)]
        for _ in range(cycles):
            self.vcycle(r, x, add=True)
            hist.append(self.residual_norm(x, b, r))
        return hist
