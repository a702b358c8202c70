"""Validation `sphere-re100`: fixed sphere in a uniform stream at Re = 100, drag coefficient.

Reference: C_d = 1.087, Johnson & Patel (1999, J. Fluid Mech. 378), steady axisymmetric flow
(Re < 210). Set-up as `sphere-re20` (`tifish.validate._sphere`): D = U = ρ = 1, inflow 6 D
upstream, convective outflow, free-slip side walls, impulsive start, C_d averaged over the
end of the run; no blockage correction. Measured sensitivities (D/h 8, points retracted by
`tifish.flow.ib.RETRACTION`): side walls 8 D -> 12 D apart: -0.6 %; run to 15 -> 30 D/U:
-0.1 % (20 D/U: -0.03 %); D/h 8 -> 12 (walls 8 D): 1.1083 -> 1.0988. `full` is the grid study
D/h = 8, 12 with the walls 12 D apart and compares the finest grid.
"""
from __future__ import annotations

from tifish.validate import _sphere

RE = 100.0
CD_REFERENCE = 1.087

PRESETS = {
    "quick": {"d_over_h": 8, "upstream": 6.0, "downstream": 10.0, "lateral": 8.0,
              "t_end": 12.0, "average": 2.0, "tolerance": 0.15},
    # Grid study D/h = 8, 12 in a box with side walls 12 D apart (blockage 0.55 %); C_d is the
    # finest grid's, the extrapolation to h -> 0 is reported beside it.
    "full": {"d_over_h": (8, 12), "upstream": 6.0, "downstream": 10.0, "lateral": 12.0,
             "t_end": 20.0, "average": 3.0, "tolerance": 0.02},
}


def run(preset: str = "quick") -> dict:
    """Validation case `sphere-re100` (docs/interfaces.md contract)."""
    return _sphere.fixed_case(RE, CD_REFERENCE, "Johnson & Patel 1999", PRESETS, preset)
