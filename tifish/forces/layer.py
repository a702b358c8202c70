"""The fluid between the skin and the stress surface, and what its momentum does to the force.

The stress surface lies a distance d outside the skin (`tifish.forces.offset`), so the
traction on it is the force on the body *and* on a layer of fluid d thick. Newton's second law
for the volume inside the surface, which moves with the body (velocity w), gives the force on
the body alone:

    F_body = ∮ σ·n dA  −  ∮ ρ u ((u − w)·n) dA  −  d/dt ∫_layer ρ u dV

The flux term is `tifish.forces.sampling.SurfaceTraction.flux`; this module gives the last one.
It matters most where the body is flat: the fluid next to a plate of height H moving
broadside goes with it, so the layer's mass per length, about 2ρdH, is 8d/(πH) of the plate's
added mass ρπH²/4. With d a fixed number of cells (1.33 h, as the paper's 20 µm at 15.1 µm
cells) that is an error of first order in h with a large constant (about 0.3 at the larva's
tail fin for h = ℓ/64), so the traction alone cannot converge to the force on the body as the
grid is refined; with the layer term it does, and the result no longer depends on d.

The layer's momentum is sampled on the surface halfway through it (offset d/2): by Steiner's
formula the layer's cross-section of a convex section of perimeter P is d P + π d², which is
d times the perimeter P + π d of the halfway curve exactly, so ρ d Σ_f A_f u_f over the
halfway surface's faces is the midpoint rule across the layer on the exact volume (the
in-plane offset neglects the taper's tilt, `tifish.body.skin`). The velocity is interpolated
from the grid, as the traction's is: the same discrete flow whose stress is integrated.
"""
from __future__ import annotations

import numpy as np


class LayerMomentum:
    """The momentum of the fluid between the skin of ``kinematics`` and its offset surface.

    h: finest cell (m, sizes the halfway surface's triangles as the stress surface's);
    offset: the stress surface's distance d (m); stations: (S,) m; density kg/m³.
    ``sample(grids, t, centre)`` reads the current velocity (grids finest first, as
    `tifish.forces.traction`) and returns (momentum per length (S,3) kg/s, world frame, and
    the angular momentum (3,) kg m²/s about ``centre`` (3,) m).
    """

    def __init__(self, kinematics, h: float, offset: float, stations: np.ndarray,
                 density: float, dtype=None, resolution: float = 1.0):
        from tifish.forces.offset import OffsetSkin
        from tifish.forces.segments import Segments
        from tifish.forces.sampling import SurfaceTraction

        self.offset = float(offset)
        self.density = float(density)
        self.skin = OffsetSkin(kinematics, h, offset=0.5 * self.offset, resolution=resolution)
        self.segments = Segments(self.skin.station, stations, "hat",
                                 width=kinematics.length / max(self.skin.n_along - 1, 1))
        self.sampler = SurfaceTraction(self.skin.station.shape[0], dtype)

    def face_momentum(self, grids, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(face centres (F,3) m, momentum (F,3) kg m/s of the layer under each face)."""
        from tifish.forces.sampling import assign_levels

        surface = self.skin.surface(t)
        self.sampler.load(surface, assign_levels(surface.centres, grids))
        self.sampler.sample(grids)
        volume = self.offset * np.asarray(surface.areas, float)
        return surface.centres, self.density * volume[:, None] * self.sampler.vel.astype(float)

    def sample(self, grids, t: float, centre) -> tuple[np.ndarray, np.ndarray]:
        centres, pf = self.face_momentum(grids, t)
        per_length = self.segments.station_forces(pf) / self.segments.weights[:, None]
        arm = centres - np.asarray(centre, float)
        return per_length, np.cross(arm, pf).sum(axis=0)


def rate(time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """d/dt of samples (T, ...) at times (T,) s: second-order differences (one-sided second
    order at the ends; zero for a single sample)."""
    time = np.asarray(time, float)
    values = np.asarray(values, float)
    if time.size < 2:
        return np.zeros_like(values)
    return np.gradient(values, time, axis=0, edge_order=2 if time.size >= 3 else 1)


def layer_force(time: np.ndarray, momentum: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """−d/dt of the layer's momentum per length, in the head frame (T,S,2) N/m.

    time (T,) s; momentum (T,S,3) kg/s per length (world frame); rotation (T,3,3) head → world
    (head components are Rᵀ F). Differentiated in the world frame, then rotated: the head
    frame turns, and its own derivative is not the force."""
    return -to_head(rate(time, momentum), rotation)


def to_head(world: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Head-frame x, y (T,S,2) of world vectors (T,S,3) under rotations (T,3,3) head→world."""
    return np.einsum("tsi,tij->tsj", world, np.asarray(rotation, float))[..., :2]


def layer_total(time: np.ndarray, momentum: np.ndarray, angular: np.ndarray,
                centre_velocity: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(force (T,3) N, torque (T,3) N m) of the layer on the body, world frame.

    momentum (T,3): the layer's total momentum; angular (T,3): its angular momentum about the
    body's centre of mass c (moving at centre_velocity (T,3) m/s). The torque about c of the
    layer's momentum rates is Σ (x − c) × dP_f/dt = dL/dt + ċ × P (the faces move with the
    fluid they hold, to the order kept here)."""
    force = -rate(time, momentum)
    torque = -(rate(time, angular) + np.cross(np.asarray(centre_velocity, float),
                                              np.asarray(momentum, float)))
    return force, torque
