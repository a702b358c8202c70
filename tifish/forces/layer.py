"""The fluid between the skin and the stress surface, and what its momentum does to the force.

The stress surface lies a distance d outside the skin (`tifish.forces.offset`), so the
traction on it is the force on the body *and* on a layer of fluid d thick. Newton's second law
for the volume inside the surface, which moves with the body (velocity w), gives the force on
the body alone:

    F_body = ∮ σ·n dA  −  ∮ ρ u ((u − w)·n) dA  −  d/dt ∫_layer ρ u dV

The flux term is `tifish.forces.traction.SurfaceTraction.flux`; this module gives the last one.
It matters most where the body is flat: the fluid next to a plate of height H moving
broadside goes with it, so the layer's mass per length, about 2ρdH, is 8d/(πH) of the plate's
added mass ρπH²/4. With d a fixed number of cells (1.33 h, as the paper's 20 µm at 15.1 µm
cells) that is an error of first order in h with a large constant (about 0.3 at the larva's
tail fin for h = ℓ/64), so the traction alone cannot converge to the force on the body as the
grid is refined; with the layer term it does, and the result no longer depends on d.

Layer volume per face: ``d A_f λ(s_f)`` with, for an elliptical section of perimeter P, the
exact (Steiner) ratio of the layer's cross-section d P + π d² to d times the offset
perimeter P + 2π d: λ = (P + π d) / (P + 2π d). The velocity across the layer is taken
linear from the skin's (no slip: the surface's own w) to the fluid's u at the surface.
"""
from __future__ import annotations

import numpy as np


def ellipse_perimeter(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Ramanujan's (second) perimeter (m) of ellipses of semi-axes a, b (m): relative error
    1e-6 at b/a = 0.2, 5e-5 at 0.05 and 4e-4 for a flat one (b = 0), always low."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    total = np.maximum(a + b, 1e-300)
    hh = ((a - b) / total) ** 2
    return np.pi * total * (1 + 3 * hh / (10 + np.sqrt(4 - 3 * hh)))


def volume_factor(morphology, s: np.ndarray, offset: float) -> np.ndarray:
    """λ(s) (S,): the layer's volume at stations s (m) over offset × the offset surface's area."""
    perimeter = ellipse_perimeter(0.5 * morphology.width_at(s), 0.5 * morphology.height_at(s))
    d = float(offset)
    return (perimeter + np.pi * d) / (perimeter + 2 * np.pi * d)


def face_momentum(areas: np.ndarray, factor: np.ndarray, velocity: np.ndarray,
                  surface_velocity: np.ndarray, offset: float, density: float) -> np.ndarray:
    """Momentum (F,3) kg m/s of the layer under each face: ρ d A λ (u + w) / 2.

    areas (F,) m², factor (F,) λ of each face's station, velocity (F,3) fluid at the face,
    surface_velocity (F,3) the face's own (m/s), offset d (m), density kg/m³."""
    volume = float(density) * float(offset) * np.asarray(areas, float) * np.asarray(factor, float)
    mean = 0.5 * (np.asarray(velocity, float) + np.asarray(surface_velocity, float))
    return volume[:, None] * mean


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
    dP = rate(time, momentum)
    return -np.einsum("tsi,tij->tsj", dP, np.asarray(rotation, float))[..., :2]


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
