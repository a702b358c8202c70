"""`simulate` on a refined hierarchy that is fixed in time: the body's whole motion inside the
finest level.

`RefinedFlowRun` is `tifish.run.loop.FlowRun` with the flow on an `tifish.amr.flow.AMRFlow`:

- level 0 (cells ``refine_ratio^(levels-1)`` times the finest) covers the preset's box (the
  motion's bounding box plus ``margin`` body lengths, closed no-slip walls, as the uniform
  run); each finer level covers the box that the body sweeps over the whole run, grown by
  the immersed boundary's support, the skin offset and the stress stencil on the finest
  level (`FINEST_PAD` cells) and by two cells of its own spacing for each coarser level
  (proper nesting), rounded out to whole blocks (`motion_hierarchy`);
- the immersed boundary and the skin stress act on the finest level through a
  `tifish.amr.patch.FinestPatch` (every Lagrangian point's support is checked each step);
- checkpoints hold the hierarchy's arrays (`tifish.amr.checkpoint`).

The next step (adaptive regridding) makes the finest level follow the body instead of
covering its whole path.
"""
from __future__ import annotations

import numpy as np

from tifish.amr.face_ghosts import touches_side
from tifish.errors import InputError
from tifish.run.domain import Domain, motion_domain, swept_box
from tifish.run.loop import FlowRun

#: Finest cells between the swept body and the edge of the finest level: the immersed
#: boundary's Roma support (1.5), the skin offset (1.33), the traction's interpolation
#: stencil (2) and one cell of slack.
FINEST_PAD = 6
#: Cells of the traction's interpolation stencil checked around each skin sample (its
#: velocity gradients reach one cell beyond a trilinear stencil's two).
STRESS_STENCIL = 4


def motion_hierarchy(kin, cfg, t_start: float, t_end: float,
                     span: tuple[float, float] | None = None, level0=None):
    """(Hierarchy, level-0 Domain) for the preset ``cfg`` (levels, refine_ratio, finest cell,
    margin, block): level 0 over the body's motion from t_start to t_end (s), the finer
    levels over the box it sweeps in ``span`` (default the same times). level0: a callable
    h0 -> Domain of level 0 (cell h0, m) in place of the motion's box (a free swimmer's)."""
    from tifish.amr.hierarchy import Hierarchy

    r, n_levels, block = int(cfg.refine_ratio), int(cfg.levels), int(cfg.block)
    h_f = cfg.cell_size(kin.length)
    h0 = h_f * r ** (n_levels - 1)
    dom = (motion_domain(kin, h0, cfg.margin * kin.length, t_end) if level0 is None
           else level0(h0))
    if n_levels > 1 and any(n * r % block for n in dom.shape):
        raise InputError("config", "[simulation].block",
                         f"level 1's {tuple(n * r for n in dom.shape)} cells are not whole "
                         f"blocks of {block}: choose a block that divides them (8 always "
                         "does)")
    lo, hi = swept_box(kin, *(span or (t_start, t_end)))
    boxes, h = [], h_f
    lo, hi = lo - FINEST_PAD * h_f, hi + FINEST_PAD * h_f
    for _ in range(n_levels - 1):                 # finest first
        boxes.append((lo - dom.origin, hi - dom.origin))
        # the finer level rounds out to whole blocks; the next coarser level holds that
        # with two of its own cells around it
        lo_b = np.floor((lo - dom.origin) / (block * h)) * block * h + dom.origin
        hi_b = np.ceil((hi - dom.origin) / (block * h)) * block * h + dom.origin
        h *= r
        lo, hi = lo_b - 2 * h, hi_b + 2 * h
    hier = Hierarchy.from_boxes(dom.shape, h0, boxes[::-1], refine_ratio=r, block=block,
                                periodic=(False, False, False), origin=dom.origin)
    if any(touches_side(lay) for lay in hier.levels[1:]):
        raise InputError("config", "[simulation].margin",
                         f"{cfg.margin} body lengths leave no room between the refined levels "
                         "(whole blocks of 8 cells around the swept body) and the box walls; "
                         "increase it")
    return hier, Domain(origin=dom.origin, shape=dom.shape, h=h0)


class RefinedFlowRun(FlowRun):
    """`FlowRun` on a fixed refined hierarchy (module docstring); ``hier`` the hierarchy,
    ``patch`` the finest level's box, ``solver`` an `AMRFlow`, ``body`` the ImmersedBody
    (``forcing`` the hook that puts it on the finest level)."""

    def _domain(self, kin, h: float):
        self.hier, dom = motion_hierarchy(kin, self.cfg, self.t_start, self.t_end,
                                          level0=lambda h0: self._box(kin, h0))
        return dom

    def finest_cell(self) -> float:
        # the body lives on the finest level: its CFL limit is on those cells, not level 0's
        return float(self.hier.finest.h)

    def _make_solver(self, h: float):
        from tifish.amr.patch import FinestPatch

        flow = self._amr_flow()
        self.patch = FinestPatch(flow)
        return flow

    def _amr_flow(self, hier=None, reuse=None):
        """An `AMRFlow` on ``hier`` (default the run's hierarchy) in the closed box."""
        from tifish.amr.flow import AMRFlow
        from tifish.flow.boundary import Boundary
        from tifish.flow.grid import real_type

        # the uniform run's criterion rms(h ∇·u) ≤ tol · rms|u| with the body's speed as the
        # velocity scale (most of the box is at rest)
        return AMRFlow(hier or self.hier, real_type(), self.cfg.density, self.cfg.viscosity,
                       tolerance=self.cfg.pressure_tolerance,
                       velocity_scale=max(self.body_speed, 1e-6),
                       boundary=Boundary.closed_box(), reuse=reuse)

    def _forcing(self, body):
        from tifish.amr.patch import FinestLevelBody

        self.forcing = FinestLevelBody(body, self.patch)
        return self.forcing

    def _stress_source(self):
        return self.forcing.view(self.solver)

    # --- the flow's hooks --------------------------------------------------------------
    def _sample(self, t: float) -> None:
        from tifish.amr.patch import SupportError

        centres = self.stress.skin.surface(t).centres
        bad = self.patch.violations(centres, STRESS_STENCIL)
        if bad:
            raise SupportError(f"{bad} of {len(centres)} skin stress samples at t = "
                               f"{t * 1e3:.3f} ms reach outside the finest level")
        self.patch.gather()
        super()._sample(t)

    def _capture_solver(self) -> dict[str, np.ndarray]:
        from tifish.amr import checkpoint

        return checkpoint.capture(self.solver)

    def _restore_solver(self, arrays: dict[str, np.ndarray]) -> None:
        self._restore_into(self.solver, arrays)

    @staticmethod
    def _restore_into(flow, arrays: dict[str, np.ndarray]) -> None:
        from tifish.amr import checkpoint

        checkpoint.restore(flow, {k: v for k, v in arrays.items()
                                  if not k.startswith("amr:")})

    def _fluid_datasets(self, n: int) -> dict[str, np.ndarray]:
        data = super()._fluid_datasets(n)
        active = self.hier.active_cells_per_level()
        data["grid/cells"] = np.tile(np.asarray(active, dtype=np.int64), (n, 1))
        return data

    def level_boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        out = []
        for lay in self.hier.levels:
            lo = self.hier.origin + lay.blocks * lay.block * lay.h
            out.append((lo, lo + lay.block * lay.h))
        return out

    def _vorticity_grid(self):
        self.patch.gather()
        return self.patch.grid
