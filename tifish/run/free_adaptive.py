"""Free swimming on an adaptive hierarchy: `simulate --free` with the `refined` and `paper`
presets (levels > 1 with vorticity thresholds).

`FreeAdaptiveFlowRun` is `tifish.run.free_loop.FreeFlowRun` (the body's rigid motion from the
fluid, ConstraintIB) on `tifish.run.adaptive_loop.AdaptiveFlowRun`'s hierarchy. The coupling
needs of the flow only interpolation and spreading, which the finest level's box
(`tifish.amr.patch.FinestPatch`) gives it as it gives a prescribed body. What changes is what
the regrids are told about the body's future, which a free body does not know:

- level 0 is the free run's box (`FreeFlowRun._box`: the prescribed motion's, stretched by
  its travel both ways);
- the finest level is tagged around the body's *forecast* points until the next regrid
  (`tifish.body.free.FreeBody.forecast`: the deformation at each time, placed by the centre
  and rotation extrapolated to second order from the trajectory), taken afresh at every regrid
  (`Adaptive`'s ``forecast``); the forecast error over the longest interval is 0.025 of a
  finest cell at ℓ/64 and ℓ/128, against the one cell of slack in `FINEST_PAD` (`tifish
  validate free-forecast`; `tifish.body.free.FORECAST_BASELINE`), and
  should the body ever leave the finest level anyway, the support check before the stress
  sampling and after each forcing (`tifish.amr.patch.FinestLevelBody`) stops the run with a
  clear message rather than interpolate from a coarser level;
- the body's box takes any heading: its extent in the plane of the rotation is twice the
  farthest point's distance from the centroid over the run (all three axes with six degrees
  of freedom), plus the travel over a planning window at twice the prescribed path's fastest
  centre-of-mass speed; a swimmer that turns stays inside it.

Checkpoints hold both parts (the hierarchy and the regrid clock, the free body's state and
trajectory), so a resume continues bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from tifish.run.adaptive_loop import MAX_INTERVAL, AdaptiveFlowRun
from tifish.run.free_loop import FreeFlowRun
from tifish.run.refined_loop import FINEST_PAD, STRESS_STENCIL

#: The free centre's speed bound over the prescribed path's fastest centre-of-mass speed.
TRAVEL_BOUND = 2.0


class FreeAdaptiveFlowRun(FreeFlowRun, AdaptiveFlowRun):
    """A free swimmer on an adaptive hierarchy (module docstring)."""

    forecast = True

    def _body_points(self, t: float) -> np.ndarray:
        return self.body.forecast(t)

    def _patch_shape(self, speed: float, h: float) -> tuple[int, int, int]:
        """Finest cells of the body's box for any heading (module docstring)."""
        from tifish.amr.adapt import LOOKAHEAD

        dt = self.cfg.dt if self.cfg.dt is not None else self.cfg.max_dt
        window = min(LOOKAHEAD * (MAX_INTERVAL + 1) * dt, self.t_end - self.t_start)
        times = np.linspace(self.t_start, self.t_end,
                            max(2, int(math.ceil((self.t_end - self.t_start) / 2.5e-4)) + 1))
        body = self.body
        radius, height = 0.0, 0.0
        for t in times:
            r, _ = body.cloud(float(t), body.orientation)
            if self.six_dof:
                radius = max(radius, float(np.max(np.linalg.norm(r, axis=1))))
            else:
                radius = max(radius, float(np.max(np.linalg.norm(r[:, :2], axis=1))))
                height = max(height, float(np.ptp(r[:, 2])))
        t = np.linspace(self.t_start, self.t_end, 200)
        com_speed = float(np.max(np.linalg.norm(self.kin.com_velocity(t), axis=-1)))
        travel = TRAVEL_BOUND * com_speed * window
        extent = np.full(3, 2.0 * radius + travel)
        if not self.six_dof:
            extent[2] = height
        pad = FINEST_PAD + STRESS_STENCIL + self.adapt.margin
        return tuple(int(math.ceil(e / h)) + 2 * pad for e in extent)
