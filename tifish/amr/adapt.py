"""The adaptive hierarchy over time: when to regrid, what to tag, and the finest-level box of
the body that follows it.

Cadence rule. Between two regrids nothing may leave the region it was tagged in: the body
is tagged at every position it will take until the next regrid (its motion is prescribed,
so its speed does not enter), and vorticity moves with the flow, at most ``u_max`` (the
largest Σ_a |u_a| over the composite grid, a bound of the speed), so a vorticity tag's
buffer of ``buffer`` cells of the finest level holds it for

    N = floor(buffer · h_f / (u_max · dt))   steps (at least 1, at most ``max_interval``).

u_max is at least the body's largest point speed over the run: the fluid at the body moves
with it, and a flow at rest (u_max = 0, the start of a run) would otherwise wait
``max_interval`` steps while the body sets it going and its vorticity spreads.

At a CFL number C (u dt ≤ C h_f) that is about buffer / C steps (13 at 4 cells and 0.3).

A regrid (`Adaptive.regrid`): the vorticity of every level but the finest (a kernel), the
body's points from now to the next regrid (sampled so it moves at most half a finest cell
between samples), `tifish.amr.tagging.adapted_hierarchy`, then `tifish.amr.regrid.regrid`
when the blocks changed; the finest box of the body (`tifish.amr.patch.FinestPatch`) keeps
its shape and moves with the body, so the body's kernels are not compiled again.

Planning ahead. A rebuild's host tables take a few seconds at ℓ/128, while the caller's
thread steps on one CPU thread. So a plan that keeps the blocks also asks whether the next
one may change them (the current hierarchy does not hold what two intervals need); if so it
plans now the hierarchy a rebuild now would get (``LOOKAHEAD`` intervals: `ahead`) and
starts its tables on the worker threads (`tifish.amr.regrid.prepare`). Later plans keep
`ahead` while it holds what two intervals need, and a rebuild takes it when it holds what
the next interval needs: the test a kept hierarchy passes. Otherwise the prepared tables are
dropped. Checkpoints store `ahead`, so a resumed run rebuilds onto the same blocks.

Deferring. The worker needs about an interval's steps for a hierarchy's tables at ℓ/128,
so a rebuild one interval after the plan that started them often waited for them. A plan
whose interval the blocks do not hold, but whose first half they do (the body swept half
an interval, the vorticity with its whole buffer), keeps the blocks for that half and
starts the next hierarchy's tables unless the one planned ahead holds the interval: the
rebuild comes when the blocks run out. Every choice reads the flow and the plans, never
the worker's progress, so a run and its resumed copy regrid at the same steps.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from tifish.amr import device
from tifish.amr.tagging import TagRule, adapted_hierarchy, body_cubes
from tifish.kernels import amr_tag as KT


def tagged_cells(flow, thresholds) -> list[np.ndarray]:
    """Per level l < L: global cells (m, 3) of level l where |ω| > thresholds[l]."""
    flow.ensure_synchronised()
    out = []
    for l in range(flow.hier.n_levels - 1):
        lay, lf = flow.hier.levels[l], flow.levels[l]
        thr = float(thresholds[l])
        if not math.isfinite(thr):
            out.append(np.zeros((0, 3), dtype=np.int64))
            continue
        w = device.scratch(lay.size, flow.dtype)        # the kernel writes every interior cell
        KT.cell_vorticity(*lf.u, w, lf.lay, lay.n_blocks, lay.block, lay.ghost, 1.0 / lay.h)
        B, g, n = lay.block, lay.ghost, lay.n
        inner = device.download(w)[:lay.size].reshape(-1, n, n, n)[
            :, g:g + B, g:g + B, g:g + B]
        slot, *loc = np.nonzero(inner > thr)        # slot, then i, j, k order
        out.append(lay.blocks[slot].astype(np.int64) * B + np.stack(loc, -1))
    return out


def regrid_interval(u_max: float, dt: float, h_finest: float, buffer: int,
                    max_interval: int) -> int:
    """Steps between regrids (module docstring)."""
    if u_max <= 0.0:
        return max_interval
    return int(min(max(math.floor(buffer * h_finest / (u_max * dt)), 1), max_interval))


class Adaptive:
    """Regrids a flow as the body moves and the vorticity spreads. rule: `TagRule`;
    points(t): the body's points (P, 3) m at time t (its immersed boundary and skin
    samples); speed: the body's largest point speed (m/s) over the run; max_interval: steps
    between regrids at most; margin: finest cells between the points and the edge of the
    body's box; t_end: the motion's end (s). forecast: ``points`` predicts from the body's
    state now (a free swimmer, `tifish.body.free.FreeBody.forecast`): its samples are taken
    afresh at every regrid instead of kept for the next ones."""

    def __init__(self, rule: TagRule, points, speed: float, max_interval: int = 50,
                 margin: int = 3, t_end: float = math.inf, forecast: bool = False):
        self.rule = rule
        self.points = points
        self.speed = float(speed)
        self.max_interval = int(max_interval)
        self.margin = int(margin)
        self.t_end = float(t_end)
        self.forecast = bool(forecast)
        self.next_step = 0
        self.regrids = 0
        self.wall = 0.0
        self.timings = {"plan": 0.0, "rebuild": 0.0, "patch": 0.0}
        self.history: list[dict] = []
        #: the hierarchy planned ahead, its tables started (`prepare`); None: none
        self.ahead = None
        #: where the body's box goes on `ahead` (its look-ups started too); None: none
        self.ahead_lo = None
        self._reduced: dict[float, tuple] = {}
        self._reduced_key = None

    def sample_times(self, t0: float, t1: float, h: float) -> list[float]:
        """t0, the times between on a fixed lattice at most `SAMPLE_TRAVEL` finest cells
        (spacing h) of the body's travel apart, and t1: fixed, so the plans of one regrid
        (one, two and `LOOKAHEAD` intervals) and the next regrids share them."""
        times = [t0]
        if self.speed > 0.0:
            every = SAMPLE_TRAVEL * h / self.speed
            k = math.floor(t0 / every) + 1
            while k * every < t1:
                times.append(k * every)
                k += 1
        times.append(t1)
        return times

    def swept(self, hier, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The body's points from t0 to t1 (at `sample_times`; none after ``t_end``, the
        motion's end: the run stops there), reduced to what the plans read: (each sample's
        bounding-box corners (2 per sample, 3), all that the body's box tests read
        (`patch_lo`, `FinestPatch.holds`: the same answers, since the rounding of
        (x - origin) / h keeps the order of x; the centres of the cubes holding the points
        (`tifish.amr.tagging.body_cubes` on ``hier``'s finest level), all that the tagging
        reads). Each sample's are kept for the next plans: the tagging of every plan read
        every point, 20-30 samples of the whole body at ℓ/128, 1.3 s of bench regrid's."""
        lay = hier.finest
        key = (lay.h, lay.block, tuple(np.asarray(hier.origin, dtype=float)))
        if key != self._reduced_key:
            self._reduced, self._reduced_key = {}, key
        t1 = min(t1, self.t_end)
        t0 = min(t0, t1)
        corners, cubes = [], []
        for t in self.sample_times(t0, t1, lay.h):
            if t not in self._reduced:
                p = self.points(t)
                self._reduced[t] = (np.stack([p.min(0), p.max(0)]),
                                    body_cubes(p, hier.origin, lay.h, lay.block))
            corners.append(self._reduced[t][0])
            cubes.append(self._reduced[t][1])
        self._reduced = {t: v for t, v in self._reduced.items() if t >= t0}
        return np.concatenate(corners), np.concatenate(cubes)

    def due(self, flow) -> bool:
        return flow.step_count >= self.next_step

    def survey(self, flow, dt: float) -> tuple[list, int]:
        """(the vorticity-tagged cells per level, steps to the next regrid) of the flow now."""
        # the body is tagged where it will be: only the vorticity needs the buffer
        n = regrid_interval(max(flow.max_speed_sum(), self.speed), dt, flow.hier.finest.h,
                            self.rule.buffer, self.max_interval)
        return tagged_cells(flow, self.rule.thresholds), n

    def plan(self, flow, dt: float, reach: int = 1, survey: tuple | None = None,
             steps: int | None = None):
        """(hierarchy, the body's swept points (each sample's bounding-box corners: `swept`),
        steps to the next regrid) for the next ``reach`` intervals: the body's positions
        that far ahead, vorticity buffers that many times wider. survey: `survey`'s result,
        if already taken of this flow. steps: the body's positions only that many steps
        ahead (fewer than an interval: the vorticity buffer of one interval holds them)."""
        tags, n = survey if survey is not None else self.survey(flow, dt)
        ahead = reach * (n + 1) if steps is None else steps + 1
        corners, cubes = self.swept(flow.hier, flow.time, flow.time + ahead * dt)
        rule = replace(self.rule, buffer=self.rule.buffer * reach,
                       body_pad=self.rule.body_pad + SAMPLE_TRAVEL)
        return adapted_hierarchy(flow.hier, tags, cubes, rule), corners, n

    def patch_lo(self, flow, pts: np.ndarray, shape) -> np.ndarray:
        """Lower finest cell of the body's box: centred on the swept points."""
        lay = flow.hier.finest
        s = (pts - flow.hier.origin) / lay.h
        mid = 0.5 * (s.min(0) + s.max(0))
        return np.floor(mid - 0.5 * np.asarray(shape) + 0.5).astype(np.int64)

    def regrid(self, flow, dt: float, patch=None):
        """The flow on the adapted hierarchy, or the same flow while its hierarchy still
        holds every block the next interval needs (a rebuild then plans ``LOOKAHEAD``
        intervals ahead, so it is not needed again at once, or takes `ahead`); moves
        ``patch`` with the body when the body's swept points come near its edge."""
        from tifish.amr import host_pool
        from tifish.amr.regrid import regrid

        t0 = time.perf_counter()
        if self.forecast:
            self._reduced = {}
        survey = self.survey(flow, dt)
        need, pts, n = self.plan(flow, dt, survey=survey)
        changed = not holds_all(flow.hier, need)
        deferred = False
        if changed and n >= 2:
            short, short_pts, _ = self.plan(flow, dt, survey=survey, steps=n // 2)
            if holds_all(flow.hier, short):
                # the blocks still hold half an interval: step on that far while the next
                # hierarchy's tables are built (started now, if the one planned ahead
                # does not hold the interval)
                changed, deferred, pts, n = False, True, short_pts, n // 2
                if self.ahead is None or not holds_all(self.ahead, need):
                    self.start_ahead(flow, dt, survey, patch)
        used_ahead = changed and self.ahead is not None and holds_all(self.ahead, need)
        new = flow
        waiting = host_pool.pending() if used_ahead else 0
        if changed:
            ahead, self.ahead = self.ahead, None
            if used_ahead:
                hier = ahead
                near = pts
                pts = self.swept(flow.hier, flow.time, flow.time + LOOKAHEAD * (n + 1) * dt)[0]
            else:
                host_pool.forget_prepared()
                hier, pts, _ = self.plan(flow, dt, LOOKAHEAD, survey)
            t1 = time.perf_counter()
            self.timings["plan"] += t1 - t0
            new = regrid(flow, hier)
            new.forcings = flow.forcings
            self.timings["rebuild"] += time.perf_counter() - t1
        else:
            if not deferred:
                self.prepare_ahead(flow, dt, survey, patch)
            self.timings["plan"] += time.perf_counter() - t0
        t2 = time.perf_counter()
        if patch is not None and (changed or not patch.holds(pts, self.margin)):
            lo = self.patch_lo(new, pts, patch.grid.shape)
            if used_ahead and self.ahead_lo is not None and patch.holds(near, self.margin,
                                                                        self.ahead_lo):
                lo = self.ahead_lo          # where its look-ups were prepared
            patch.bind(new, lo)
        if changed:
            # anything prepared and not taken (after the box's bind: its look-ups are
            # among the prepared jobs)
            host_pool.forget_prepared()
            self.ahead_lo = None
        self.timings["patch"] += time.perf_counter() - t2
        self.next_step = flow.step_count + n
        self.regrids += int(changed)
        self.wall += time.perf_counter() - t0
        self.history.append({"step": flow.step_count, "time": flow.time, "changed": changed,
                             "deferred": deferred, "ahead": used_ahead,
                             "prepared": self.ahead is not None, "unfinished": waiting,
                             "interval": n, "cells": new.hier.active_cells_per_level()})
        return new

    def prepare_ahead(self, flow, dt: float, survey: tuple, patch=None) -> None:
        """When the next plan may rebuild (the flow's hierarchy does not hold what two
        intervals need), plan the rebuild now and start its tables (and the look-ups of
        ``patch``, the body's box, where it would go), unless the hierarchy planned ahead
        already holds those two intervals (module docstring)."""
        from tifish.amr import host_pool

        soon, _, _ = self.plan(flow, dt, PREPARE_REACH, survey)
        if holds_all(flow.hier, soon):
            return
        if self.ahead is not None and holds_all(self.ahead, soon):
            return
        self.start_ahead(flow, dt, survey, patch)

    def start_ahead(self, flow, dt: float, survey: tuple, patch=None) -> None:
        """Plan the hierarchy a rebuild now would get (`LOOKAHEAD` intervals) and start its
        tables and the body's box look-ups there, in place of any planned before."""
        from tifish.amr import host_pool

        host_pool.forget_prepared()
        hier, pts, _ = self.plan(flow, dt, LOOKAHEAD, survey)
        lo = self.patch_lo(flow, pts, patch.grid.shape) if patch is not None else None
        self.resume_ahead(flow, hier, lo, patch)

    def resume_ahead(self, flow, hierarchy, lo=None, patch=None) -> None:
        """Take ``hierarchy`` as `ahead` of ``flow`` and start its tables, and with ``lo``
        the look-ups of ``patch`` there (also a checkpoint's)."""
        from tifish.amr import host_pool
        from tifish.amr.patch import slot_jobs
        from tifish.amr.regrid import prepare

        self.ahead = hierarchy
        self.ahead_lo = None if lo is None else np.asarray(lo, dtype=np.int64)
        prepare(flow, hierarchy)
        if lo is not None and patch is not None:
            for fn, args in slot_jobs(hierarchy.finest, lo, patch.grid):
                host_pool.prepare(fn, *args)


#: Intervals a rebuilt hierarchy plans for.
LOOKAHEAD = 3
#: A plan that keeps the blocks starts the next hierarchy's tables when the blocks do not
#: hold this many intervals, and keeps the hierarchy planned ahead while it holds them
#: (3 here started them earlier, but on a plan that went stale: more waiting, not less).
PREPARE_REACH = 2
#: Finest cells a body point moves between two of the times it is tagged at.
SAMPLE_TRAVEL = 2


def holds_all(have, need) -> bool:
    """Whether hierarchy ``have`` holds every block of every level of ``need``."""
    return all(holds(a, b) for a, b in zip(have.levels, need.levels))


def holds(have, need) -> bool:
    """Whether level layout ``have`` holds every block of ``need``."""
    if need.n_blocks == 0:
        return True
    return bool(np.all(have.slot_of_block(need.blocks) >= 0))
