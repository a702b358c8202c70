"""`simulate` on an adaptive hierarchy: the finer levels follow the swimming body and its
vorticity (presets with `vorticity_thresholds`: `refined`, `paper`).

`AdaptiveFlowRun` is `tifish.run.refined_loop.RefinedFlowRun` whose hierarchy is rebuilt as
the run goes (`tifish.amr.adapt.Adaptive`):

- level 0 covers the motion's box plus the preset's margin, as before; the first hierarchy
  covers the body at the first frame and is adapted before the first step;
- before a step that is due, the finest level is tagged around the body's immersed-boundary
  points at every time until the next regrid (the motion is prescribed),
  with `FINEST_PAD` cells, and level l+1 wherever level l's |ω| exceeds the preset's
  threshold for it (1/s); buffers, nesting and the cadence rule are those of
  `tifish.amr.tagging` and `tifish.amr.adapt`;
- the flow moves onto the new hierarchy by the divergence-preserving regrid
  (`tifish.amr.regrid`), and the body's finest box (`tifish.amr.patch.FinestPatch`), of a
  shape that holds the body over any planning window, moves with it;
- checkpoints hold the hierarchy's blocks, the box's place and the regrid clock, so a resume
  rebuilds the hierarchy it left and continues bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from tifish.run.domain import swept_box
from tifish.run.refined_loop import FINEST_PAD, STRESS_STENCIL, RefinedFlowRun, motion_hierarchy

#: Steps between regrids at most (the cadence rule gives fewer at a CFL-limited step).
MAX_INTERVAL = 50
#: Finest cells of vorticity buffer around a tag (the cadence rule keeps the flow inside it).
BUFFER = 4


class AdaptiveFlowRun(RefinedFlowRun):
    """`RefinedFlowRun` with regrids (module docstring); ``adapt`` the `Adaptive` driver."""

    def _domain(self, kin, h: float):
        self.hier, dom = motion_hierarchy(kin, self.cfg, self.t_start, self.t_end,
                                          span=(self.t_start, self.t_start),
                                          level0=lambda h0: self._box(kin, h0))
        return dom

    def _make_solver(self, h: float):
        from tifish.amr.adapt import Adaptive
        from tifish.amr.tagging import TagRule

        thresholds = tuple(float(v) for v in self.cfg.vorticity_thresholds)
        if len(thresholds) != self.cfg.levels - 1:
            from tifish.errors import InputError
            raise InputError("config", "[simulation].vorticity_thresholds",
                             f"{len(thresholds)} thresholds for {self.cfg.levels} levels: "
                             f"give one per refined level ({self.cfg.levels - 1})")
        flow = self._amr_flow()
        self.adapt = Adaptive(TagRule(thresholds, body_pad=FINEST_PAD, buffer=BUFFER),
                              self._body_points, self.body_speed, max_interval=MAX_INTERVAL,
                              t_end=self.t_end, forecast=self.forecast)
        self._cells: list = []
        self._adapted = False
        return flow

    #: Whether `_body_points` forecasts from the state now (a free body) rather than reads a
    #: prescribed motion (`tifish.amr.adapt.Adaptive`'s ``forecast``).
    forecast = False

    def _forcing(self, body):
        from tifish.amr.patch import FinestPatch

        # made here, once the body exists: a free body's box is sized from its point cloud
        shape = self._patch_shape(self.adapt.speed, self.solver.hier.finest.h)
        self.patch = FinestPatch(self.solver, lo=np.zeros(3, dtype=np.int64),
                                 hi=np.asarray(shape))
        return super()._forcing(body)

    def _patch_shape(self, speed: float, h: float) -> tuple[int, int, int]:
        """Finest cells of the body's box: the largest box the body sweeps in a planning
        window (`tifish.amr.adapt.LOOKAHEAD` intervals of the longest step), plus the
        support of its points and the stress stencil."""
        from tifish.amr.adapt import LOOKAHEAD

        dt = self.cfg.dt if self.cfg.dt is not None else self.cfg.max_dt
        window = min(LOOKAHEAD * (MAX_INTERVAL + 1) * dt, self.t_end - self.t_start)
        starts = np.linspace(self.t_start, max(self.t_end - window, self.t_start),
                             max(2, int(math.ceil((self.t_end - self.t_start)
                                                  / max(window, 1e-12))) * 2 + 1))
        extent = np.zeros(3)
        for t0 in starts:
            lo, hi = swept_box(self.kin, t0, t0 + window)
            extent = np.maximum(extent, hi - lo)
        pad = FINEST_PAD + STRESS_STENCIL + self.adapt.margin
        return tuple(int(math.ceil(e / h)) + 2 * pad for e in extent)

    def _body_points(self, t: float) -> np.ndarray:
        """The immersed boundary's points at t, (P, 3) m (the skin stress samples lie within
        the skin offset of the outer ones, well inside the tagging pad)."""
        return self.cloud.positions(t)

    # --- the loop's hooks --------------------------------------------------------------
    def _step(self, dt: float) -> None:
        if self.adapt.due(self.solver):
            self._regrid(dt)
        self.solver.step(dt)

    def _regrid(self, dt: float) -> None:
        self._use(self.adapt.regrid(self.solver, dt, self.patch))
        self._adapted = True

    def _use(self, flow) -> None:
        # the energy monitor follows the flow (a regrid hands it on; a restore builds anew)
        flow.monitor = getattr(self, "step_energy", None)
        self.solver = flow
        self.hier = flow.hier

    def _sample(self, t: float) -> None:
        if not self._adapted:      # the first frame, sampled before any step
            self._regrid(self.time_step())
        super()._sample(t)
        self._cells.append(self.hier.active_cells_per_level())

    def _capture_solver(self) -> dict[str, np.ndarray]:
        out = super()._capture_solver()
        out["amr:patch_lo"] = np.asarray(self.patch.lo)
        out["amr:next_step"] = np.asarray(self.adapt.next_step)
        out["amr:regrids"] = np.asarray(self.adapt.regrids)
        if self.adapt.ahead is not None:
            for l, lay in enumerate(self.adapt.ahead.levels[1:], 1):
                out[f"amr:ahead:{l}"] = lay.blocks
            if self.adapt.ahead_lo is not None:
                out["amr:ahead_lo"] = np.asarray(self.adapt.ahead_lo)
        out["amr:cells"] = np.asarray(self._cells, dtype=np.int64).reshape(-1, self.cfg.levels)
        return out

    def _restore_solver(self, arrays: dict[str, np.ndarray]) -> None:
        from tifish.amr.hierarchy import Hierarchy
        from tifish.amr.regrid import same_level0
        from tifish.run.snapshot import SnapshotMismatch

        levels = sorted(int(k.split(":")[1]) for k in arrays if k.startswith("blocks:"))
        if levels != list(range(self.hier.n_levels)) or "amr:patch_lo" not in arrays:
            raise SnapshotMismatch("checkpoint is not of an adaptive run with "
                                   f"{self.hier.n_levels} levels")
        lv = self.hier.levels

        def hierarchy(fine_blocks):
            return Hierarchy(lv[0].cells, lv[0].h, refine_ratio=self.hier.refine_ratio,
                             block=lv[-1].block, ghost=lv[0].ghost,
                             periodic=self.hier.periodic, fine_blocks=fine_blocks,
                             origin=self.hier.origin)

        hier = hierarchy([arrays[f"blocks:{l}"] for l in levels[1:]])
        if not same_level0(hier, self.hier) or not np.array_equal(arrays["blocks:0"],
                                                                   lv[0].blocks):
            raise SnapshotMismatch("checkpoint's level 0 differs from this run's")
        flow = self._amr_flow(hier, reuse=self.solver)
        flow.forcings = self.solver.forcings
        super()._restore_into(flow, arrays)
        self._use(flow)
        self.patch.bind(flow, arrays["amr:patch_lo"])
        self.adapt.next_step = int(arrays["amr:next_step"])
        self._adapted = True
        self.adapt.regrids = int(arrays["amr:regrids"])
        self.adapt.ahead = self.adapt.ahead_lo = None
        if "amr:ahead:1" in arrays:     # a hierarchy planned ahead, its tables started again
            self.adapt.resume_ahead(flow, hierarchy([arrays[f"amr:ahead:{l}"]
                                                     for l in levels[1:]]),
                                    arrays.get("amr:ahead_lo"), self.patch)
        self._cells = [list(map(int, c)) for c in arrays["amr:cells"]]

    def _fluid_datasets(self, n: int) -> dict[str, np.ndarray]:
        data = super()._fluid_datasets(n)
        data["grid/cells"] = np.asarray(self._cells[:n], dtype=np.int64).reshape(
            -1, self.cfg.levels)
        return data
