"""The fluid's load on the body from what a run sampled at its output times.

`tifish.run.loop.FlowRun` samples at every output time the skin stress (traction, momentum
flux, the momentum of the fluid layer inside the stress surface: `tifish.forces.traction`,
`tifish.forces.layer`) and the immersed boundary's forcing per station (`IBLoad`). From these
frames this module forms, over all output times at once (the layer's and the held fluid's
momentum rates are time derivatives):

- `body_loads`: f(s, t) on the body, the load the beam is fitted to: traction and flux, less
  the layer's momentum rate (``layer_correction``);
- `ib_loads`: the immersed boundary's own f(s, t), a second measure free of the offset;
- `load_datasets`: the results.h5 datasets of both and of the world totals.
"""
from __future__ import annotations

import numpy as np

from tifish.forces.layer import layer_force, layer_total, to_head


class IBLoad:
    """The forcing's load per station of an `tifish.flow.ib.ImmersedBody`.

    station: (P,) arc length of each point (m); s: (S,) stations (m); density kg/m³. Per
    output interval `add_step` sums the steps' forcing impulses; `sample` returns (2,S,3)
    per length, world frame: the impulse on the body −ρ Σ ∫F dt ΔV of the interval just
    ended (N s/m) and the momentum ρ Σ U_b ΔV (kg/s) of the fluid the forcing holds to the
    body now (Uhlmann 2005's two terms, `tifish.flow.ib`, per station). Interval means, not
    one step's force: the forcing jitters from step to step as points cross cells.
    """

    def __init__(self, station: np.ndarray, s: np.ndarray, density: float):
        from tifish.forces.segments import Segments

        self.segments = Segments(np.asarray(station, float), s, "hat")
        self.density = float(density)
        self._impulse = None          # device field (P,) vec3, the interval's ∫F dt

    def add_step(self, body, dt: float) -> None:
        """Add this step's forcing impulse ∫F dt (per unit mass, m/s) of every point, summed on
        the device (one host copy per output, in `sample`)."""
        import taichi as ti

        from tifish.kernels import ib as kib

        if self._impulse is None or self._impulse.shape != body.Ftot.shape:
            self._impulse = ti.Vector.field(3, body.Ftot.dtype, shape=body.Ftot.shape)
        kib.accumulate(self._impulse, body.Ftot, dt)

    def sample(self, body, t: float) -> np.ndarray:
        seg = self.segments
        dv = np.asarray(body.volume_np, float)[:, None]
        if self._impulse is None:
            impulse = np.zeros(dv.shape[:1] + (3,))
        else:
            impulse = np.asarray(self._impulse.to_numpy(), float)
            self._impulse.fill(0)
        held = self.density * np.asarray(body.state(t)[1], float) * dv
        return np.stack([seg.station_forces(-self.density * impulse * dv),
                         seg.station_forces(held)]) / seg.weights[None, :, None]


def ib_loads(ib_frames: np.ndarray, time: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """The immersed boundary's load per length (T,S,2) N/m, head frame, at the output times
    (T,) s from `IBLoad.sample` frames (T,2,S,3): each interval's mean load (impulse plus the
    held momentum's change, over the interval) averaged over the two intervals beside each
    time (second order), the end times taking their one interval."""
    load = np.asarray(ib_frames, float)
    if len(time) < 2:
        return np.zeros((len(time), load.shape[2], 2))
    span = np.diff(time)[:, None, None]
    mean = (load[1:, 0] + np.diff(load[:, 1], axis=0)) / span
    world = np.concatenate([mean[:1], 0.5 * (mean[1:] + mean[:-1]), mean[-1:]])
    return to_head(world, rotation)


def body_loads(frames: dict, time: np.ndarray, rotation: np.ndarray,
               layer_correction: bool) -> np.ndarray:
    """f (T,S,2) N/m, head frame, on the body: the sampled ``force`` frames (traction and
    momentum flux) less the layer's momentum rate when ``layer_correction``."""
    force = np.asarray(frames["force"], float)
    if layer_correction and len(time):
        force = force + layer_force(time, np.asarray(frames["layer_momentum"], float), rotation)
    return force


def load_datasets(frames: dict, time: np.ndarray, kin, weights: np.ndarray,
                  layer_correction: bool) -> dict[str, np.ndarray]:
    """results.h5 datasets of the loads at the output times (T,) s for the motion ``kin``;
    weights: (S,) the stations' trapezoid weights (per-length values to totals)."""
    data = {"fluid/pressure_force": np.asarray(frames["pressure_force"], float),
            "fluid/viscous_force": np.asarray(frames["viscous_force"], float),
            "fluid/ib_total_force": np.asarray(frames["ib_force"], float),
            "fluid/ib_total_torque": np.asarray(frames["ib_torque"], float)}
    total = np.asarray(frames["total_force"], float)
    torque = np.asarray(frames["total_torque"], float)
    if len(time):
        sampled = np.asarray(frames["force"], float)
        rotation = kin.head_frame(time).rotation
        data["fluid/flux_force"] = (sampled - data["fluid/pressure_force"]
                                    - data["fluid/viscous_force"])
        data["fluid/layer_force"] = body_loads(frames, time, rotation, layer_correction) - sampled
        data["fluid/ib_force"] = ib_loads(frames["ib_load"], time, rotation)
        if layer_correction:
            momentum = np.einsum("s,tsi->ti", weights, np.asarray(frames["layer_momentum"]))
            layer_f, layer_t = layer_total(time, momentum,
                                           np.asarray(frames["layer_angular_momentum"], float),
                                           kin.com_velocity(time))
            total, torque = total + layer_f, torque + layer_t
    data["fluid/skin_total_force"] = total
    data["fluid/skin_total_torque"] = torque
    return data
