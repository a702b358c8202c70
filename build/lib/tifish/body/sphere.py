"""A point cloud filling a sphere, for the immersed-boundary validation cases.

Points lie on concentric shells at radii r_k = R - (k + ½) Δ (Δ ≈ spacing, the last shell
reaching the centre), each shell covered evenly by a Fibonacci (golden-angle) spiral of
⌈4π r_k² / Δ²⌉ points. Each point carries the volume of its shell, 4π/3 (r_out³ - r_in³),
shared equally, so the volumes add up to 4π R³/3 exactly. The outer shell sits Δ/2 inside the
surface: every point stands for the fluid of the shell it covers, the same half-spacing inset
as a lattice filling the body (and close to the 0.3 h retraction Breugem 2012 found for
surface points with a three-point kernel).

``retraction`` moves every point further in: the points fill the sphere of radius
R − retraction (the volumes still add up to the true 4π R³/3). The forcing of a volume-filled
cloud reaches past its outer shell, so the no-slip surface the fluid sees lies outside the
points; `tifish.flow.ib.RETRACTION` is that distance, measured on Stokes flow.
"""
from __future__ import annotations

import numpy as np


def fibonacci_sphere(n: int) -> np.ndarray:
    """n unit vectors (n,3) spread evenly over the sphere (golden-angle spiral)."""
    if n == 1:
        return np.zeros((1, 3))
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    a = np.pi * (3.0 - np.sqrt(5.0)) * k
    return np.stack([r * np.cos(a), r * np.sin(a), z], -1)


def sphere_cloud(radius: float, spacing: float, centre=(0.0, 0.0, 0.0),
                 retraction: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Points filling a sphere and their volumes.

    radius: R, m. spacing: target point spacing Δ, m (≈ 0.75 h for the flow grids).
    retraction: m, the points fill the sphere of radius R − retraction (see the module note).
    Returns positions (P,3) m (world, around ``centre``) and volumes (P,) m³, Σ = 4π R³/3.
    """
    if radius <= 0 or spacing <= 0:
        raise ValueError("radius and spacing must be positive")
    if not 0.0 <= retraction < radius:
        raise ValueError(f"retraction must be in [0, radius), got {retraction!r}")
    if retraction > 0.0:
        pos, vol = sphere_cloud(radius - retraction, spacing)
        vol = vol * (radius / (radius - retraction)) ** 3
        return pos + np.asarray(centre, float), vol
    n_shells = max(1, int(round(radius / spacing)))
    step = radius / n_shells
    pts, vols = [], []
    for k in range(n_shells):
        r_out = radius - k * step
        r_in = r_out - step
        r = 0.5 * (r_out + r_in)
        n = max(1, int(np.ceil(4.0 * np.pi * r * r / (step * step))))
        # The innermost shell (r = step/2) holds a handful of points; 1 point if n would be tiny.
        shell_volume = 4.0 * np.pi / 3.0 * (r_out**3 - max(r_in, 0.0) ** 3)
        pts.append(r * fibonacci_sphere(n))
        vols.append(np.full(n, shell_volume / n))
    return np.concatenate(pts) + np.asarray(centre, float), np.concatenate(vols)
