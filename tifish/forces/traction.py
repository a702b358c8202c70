"""Traction on a stress surface from the flow fields, and the skin-stress entry point.

`surface_force` integrates the traction over a closed surface; `SkinStress` is what
`simulate` calls at each output time: offset skin → face forces (sampled through
`tifish.forces.sampling.SurfaceTraction`, re-exported here with `assign_levels`) → f(s) in
the head frame plus world totals, and the momentum flux and the fluid layer's momentum
(`tifish.forces.layer`) that make it the force on the body.
"""
from __future__ import annotations

import numpy as np

from tifish.forces.offset import OffsetSkin, Surface
from tifish.forces.sampling import MARGIN, SurfaceTraction, as_grids, assign_levels  # noqa: F401
from tifish.forces.segments import METHODS, Segments, total_force_torque


def surface_force(grid_or_solver, surface: Surface, viscosity: float | None = None,
                  centre=None, density: float | None = None) -> dict:
    """Integrated traction over a closed, fixed ``surface`` (the force of the fluid outside it).

    grid_or_solver: a `FlowSolver`, a `Grid` or a list of grids (then ``viscosity``, Pa s, is
    required). centre: torque reference point (3,) m (default the origin). density (kg/m³,
    default the solver's; None with grids): also return the momentum flux.
    Returns dict of (3,) arrays: ``force`` (traction), ``pressure_force``, ``viscous_force``
    (N) and ``torque`` (N m), world frame; with a density also ``flux_force`` (N), the
    momentum flux −∮ ρ u (u·n) dA, which a steady flow adds to the traction to give the force
    on what the surface encloses.
    """
    grids, mu = as_grids(grid_or_solver)
    mu = mu if viscosity is None else float(viscosity)
    if mu is None:
        raise ValueError("viscosity is required when passing grids")
    st = SurfaceTraction(surface.n_faces, grids[0].dtype)
    fp, fv = st.forces(grids, surface, mu)
    c = np.zeros(3) if centre is None else np.asarray(centre, dtype=np.float64)
    total, torque = total_force_torque(surface.centres, fp + fv, c)
    out = {"force": total, "pressure_force": fp.sum(axis=0), "viscous_force": fv.sum(axis=0),
           "torque": torque}
    if density is None and hasattr(grid_or_solver, "density"):
        density = grid_or_solver.density
    if density is not None:
        out["flux_force"] = st.flux(density).sum(axis=0)
    return out


class SkinStress:
    """Fluid force on a swimming body from the flow fields: the entry point for `simulate`.

    grid_or_solver: a `FlowSolver` (viscosity taken from it), a `Grid`, or a list of grids
    (levels; sampled from the finest covering each face). kinematics: `BodyKinematics`.
    offset: distance (m) of the stress surface outside the skin; None: `default_offset` of the
    finest cell (20 µm, or 1.33 h on coarser grids). viscosity: Pa s (required without a
    solver). resolution: triangle size in finest cells. method: "hat" or "nearest" (see
    `tifish.forces.segments`). stations: (S,) m, default ``kinematics.s``.

    ``sample(t)`` reads the fields as they are now (the caller steps the flow to t first) and
    returns a dict:

    - ``force``, ``pressure_force``, ``viscous_force``: (S,2) N/m, head frame (x along the
      head, y lateral), f = pressure + viscous; the trapezoid integral over the stations equals
      the summed face forces (head x, y);
    - ``total_force`` (3,) N and ``total_torque`` (3,) N m: world frame, on the body, torque
      about the centre of mass at t (``kinematics.com_position(t)``);
    - ``total_pressure_force``, ``total_viscous_force`` (3,) N world;
    - with ``momentum_flux``: ``flux_force`` (S,2) N/m head frame and ``total_flux_force``
      (3,) N world, both included in ``force``, ``total_force`` and ``total_torque``;
    - with ``layer``: ``layer_momentum`` (S,3) kg/s (momentum per length, world frame) and
      ``layer_angular_momentum`` (3,) kg m²/s about the centre of mass of the fluid between
      the skin and the stress surface (`tifish.forces.layer`); their rates, which the caller
      takes over the output times, are the rest of the force on the body.
    """

    def __init__(self, grid_or_solver, kinematics, offset: float | None = None,
                 viscosity: float | None = None, resolution: float = 1.0,
                 method: str = "hat", stations: np.ndarray | None = None,
                 momentum_flux: bool = False, density: float | None = None,
                 layer: bool = False):
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, not {method!r}")
        self.source = grid_or_solver
        grids, mu = as_grids(grid_or_solver)
        self.viscosity = mu if viscosity is None else float(viscosity)
        if self.viscosity is None:
            raise ValueError("viscosity is required when passing grids")
        self.kin = kinematics
        h = grids[0].h
        self.skin = OffsetSkin(kinematics, h, offset=offset, resolution=resolution)
        self.offset = self.skin.offset
        s = kinematics.s if stations is None else stations
        # Spread each face over the spacing of the skin's sections, so f(s) has no comb
        # where the stations are finer than the stress surface.
        self.segments = Segments(self.skin.station, s, method,
                                 width=kinematics.length / max(self.skin.n_along - 1, 1))
        self.traction = SurfaceTraction(self.skin.station.shape[0], grids[0].dtype)
        self.momentum_flux = bool(momentum_flux)
        self.density = density if density is not None else getattr(grid_or_solver, "density",
                                                                    None)
        self.layer = bool(layer)
        if (self.momentum_flux or self.layer) and self.density is None:
            raise ValueError("momentum_flux and layer need a density (or a solver)")
        if self.layer:
            from tifish.forces.layer import LayerMomentum

            self._layer = LayerMomentum(kinematics, h, self.offset, s, self.density,
                                        grids[0].dtype, resolution)

    @property
    def n_faces(self) -> int:
        return self.traction.n_faces

    def sample(self, t: float) -> dict:
        """Forces at time t (s) from the current fields (see the class docstring)."""
        grids, _ = as_grids(self.source)
        surface = self.skin.surface(t)
        fp, fv = self.traction.forces(grids, surface, self.viscosity)
        R = self.kin.head_frame(float(t)).rotation
        pressure = self.segments.per_length(fp, R)
        viscous = self.segments.per_length(fv, R)
        centre = self.kin.com_position(float(t))
        face_total = fp + fv
        out = {"pressure_force": pressure, "viscous_force": viscous,
               "total_pressure_force": fp.sum(axis=0), "total_viscous_force": fv.sum(axis=0)}
        force = pressure + viscous
        if self.layer:
            out["layer_momentum"], out["layer_angular_momentum"] = self._layer.sample(
                grids, t, centre)
        if self.momentum_flux:
            ff = self.traction.flux(self.density, self.skin.face_velocity(t))
            out["flux_force"] = self.segments.per_length(ff, R)
            out["total_flux_force"] = ff.sum(axis=0)
            force = force + out["flux_force"]
            face_total = face_total + ff
        total, torque = total_force_torque(surface.centres, face_total, centre)
        out.update(force=force, total_force=total, total_torque=torque)
        return out
