"""The adaptive hierarchy over time: when to regrid, what to tag, and the finest-level box of
the body that follows it.

Cadence rule. Between two regrids nothing may leave the region it was tagged in: the body
is tagged at every position it will take until the next regrid (its motion is prescribed,
so its speed does not enter), and vorticity moves with the flow, at most ``u_max`` (the
largest Σ_a |u_a| over the composite grid, a bound of the speed), so a vorticity tag's
buffer of ``buffer`` cells of the finest level holds it for

    N = floor(buffer · h_f / (u_max · dt))   steps (at least 1, at most ``max_interval``).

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
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from tifish.amr import device
from tifish.amr.tagging import TagRule, adapted_hierarchy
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
        w = device.level_array(lay, flow.dtype)
        KT.cell_vorticity(*lf.u, w, lf.lay, lay.n_blocks, lay.block, lay.ghost, 1.0 / lay.h)
        flat, G = lay.interior_cells()
        out.append(G[w.to_numpy()[flat] > thr])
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
    body's box; t_end: the motion's end (s)."""

    def __init__(self, rule: TagRule, points, speed: float, max_interval: int = 50,
                 margin: int = 3, t_end: float = math.inf):
        self.rule = rule
        self.points = points
        self.speed = float(speed)
        self.max_interval = int(max_interval)
        self.margin = int(margin)
        self.t_end = float(t_end)
        self.next_step = 0
        self.regrids = 0
        self.wall = 0.0
        self.timings = {"plan": 0.0, "rebuild": 0.0, "patch": 0.0}
        self.history: list[dict] = []
        #: the hierarchy planned ahead, its tables started (`prepare`); None: none
        self.ahead = None
        #: where the body's box goes on `ahead` (its look-ups started too); None: none
        self.ahead_lo = None

    def swept_points(self, t0: float, t1: float, h: float) -> np.ndarray:
        """The body's points at times from t0 to t1, at most `SAMPLE_TRAVEL` finest cells of
        travel apart (the tagging pad is grown by as much); none after ``t_end`` (the motion's
        end: the run stops there)."""
        t1 = min(t1, self.t_end)
        t0 = min(t0, t1)
        n = max(2, int(math.ceil(self.speed * (t1 - t0) / (SAMPLE_TRAVEL * h))) + 1)
        return np.concatenate([self.points(t) for t in np.linspace(t0, t1, n)])

    def due(self, flow) -> bool:
        return flow.step_count >= self.next_step

    def survey(self, flow, dt: float) -> tuple[list, int]:
        """(the vorticity-tagged cells per level, steps to the next regrid) of the flow now."""
        # the body is tagged where it will be: only the vorticity needs the buffer
        n = regrid_interval(flow.max_speed_sum(), dt, flow.hier.finest.h, self.rule.buffer,
                            self.max_interval)
        return tagged_cells(flow, self.rule.thresholds), n

    def plan(self, flow, dt: float, reach: int = 1, survey: tuple | None = None):
        """(hierarchy, the body's swept points, steps to the next regrid) for the next
        ``reach`` intervals: the body's positions that far ahead, vorticity buffers that
        many times wider. survey: `survey`'s result, if already taken of this flow."""
        h = flow.hier.finest.h
        tags, n = survey if survey is not None else self.survey(flow, dt)
        pts = self.swept_points(flow.time, flow.time + reach * (n + 1) * dt, h)
        rule = replace(self.rule, buffer=self.rule.buffer * reach,
                       body_pad=self.rule.body_pad + SAMPLE_TRAVEL)
        return adapted_hierarchy(flow.hier, tags, pts, rule), pts, n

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
        survey = self.survey(flow, dt)
        need, pts, n = self.plan(flow, dt, survey=survey)
        changed = not holds_all(flow.hier, need)
        used_ahead = changed and self.ahead is not None and holds_all(self.ahead, need)
        new = flow
        waiting = host_pool.pending() if used_ahead else 0
        if changed:
            ahead, self.ahead = self.ahead, None
            if used_ahead:
                hier = ahead
                near = pts
                pts = self.swept_points(flow.time, flow.time + LOOKAHEAD * (n + 1) * dt,
                                        flow.hier.finest.h)
            else:
                host_pool.forget_prepared()
                hier, pts, _ = self.plan(flow, dt, LOOKAHEAD, survey)
            t1 = time.perf_counter()
            self.timings["plan"] += t1 - t0
            new = regrid(flow, hier)
            host_pool.forget_prepared()     # anything prepared and not taken
            new.forcings = flow.forcings
            self.timings["rebuild"] += time.perf_counter() - t1
        else:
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
            self.ahead_lo = None
        self.timings["patch"] += time.perf_counter() - t2
        self.next_step = flow.step_count + n
        self.regrids += int(changed)
        self.wall += time.perf_counter() - t0
        self.history.append({"step": flow.step_count, "time": flow.time, "changed": changed,
                             "ahead": used_ahead, "prepared": self.ahead is not None,
                             "unfinished": waiting,
                             "interval": n, "cells": new.hier.active_cells_per_level()})
        return new

    def prepare_ahead(self, flow, dt: float, survey: tuple, patch=None) -> None:
        """When the next plan may rebuild (the flow's hierarchy does not hold what two
        intervals need), plan the rebuild now and start its tables (and the look-ups of
        ``patch``, the body's box, where it would go), unless the hierarchy planned ahead
        already holds those two intervals (module docstring)."""
        from tifish.amr import host_pool

        soon, _, _ = self.plan(flow, dt, 2, survey)
        if holds_all(flow.hier, soon) or (self.ahead is not None
                                          and holds_all(self.ahead, soon)):
            return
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
