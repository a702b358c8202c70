"""Validation `sphere-re20`: fixed sphere in a uniform stream at Re = 20, drag coefficient.

Reference: Schiller-Naumann, C_d = 24/Re (1 + 0.15 Re^0.687) = 2.61 at Re = 20 (the standard
correlation for an unbounded sphere, within a few per cent of experiments and resolved
simulations at this Re). Set-up in `tifish.validate._sphere`: D = U = ρ = 1, inflow 6 D
upstream, convective outflow downstream, free-slip side walls; impulsive start, C_d averaged
over the last stretch of the run. Points fill the sphere at 0.75 h (DESIGN.md), Roma kernel,
preconditioned multi-direct forcing (tifish/flow/ib.py). No blockage correction is applied;
the box was sized by measurement (quick grid D/h = 8, Re 20): side walls 8 D -> 12 D changed
C_d by -0.4 %, inflow 3 D -> 6 D upstream (outflow 7 D -> 10 D) by -2.7 %, 6 D -> 12 D
upstream by -0.13 %, outflow 10 D -> 20 D by +0.02 %; the run to 10 -> 30 D/U by -0.05 %
(before the points were retracted by `tifish.flow.ib.RETRACTION`, which lowered C_d at D/h 8
from 2.827 to 2.739). `full` is the grid study D/h = 8, 12 with the side walls 12 D apart
and compares the finest grid. Note: correlations differ by more than that band here: Clift, Grace & Weber (1978),
24/Re (1 + 0.1935 Re^0.6305), gives 2.73 at Re 20, 5 % above Schiller-Naumann.
"""
from __future__ import annotations

from tifish.validate import _sphere

RE = 20.0
CD_REFERENCE = 24.0 / RE * (1.0 + 0.15 * RE ** 0.687)

PRESETS = {
    # D/h, upstream, downstream, lateral (D), run time and averaging window (D/U)
    "quick": {"d_over_h": 8, "upstream": 6.0, "downstream": 10.0, "lateral": 8.0,
              "t_end": 10.0, "average": 2.0, "tolerance": 0.15},
    # Grid study D/h = 8, 12 with the side walls 12 D apart; C_d is the finest grid's, the
    # extrapolation to h -> 0 is reported beside it.
    "full": {"d_over_h": (8, 12), "upstream": 6.0, "downstream": 10.0, "lateral": 12.0,
             "t_end": 10.0, "average": 2.0, "tolerance": 0.03},
}


def run(preset: str = "quick") -> dict:
    """Validation case `sphere-re20` (docs/interfaces.md contract)."""
    return _sphere.fixed_case(RE, CD_REFERENCE, "Schiller-Naumann correlation", PRESETS, preset)
