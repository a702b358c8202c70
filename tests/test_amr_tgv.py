"""Validation case `amr-tgv` (tifish/validate/amr_tgv.py): the Stokes vortex's measure."""
import tifish
from tifish.validate import amr_tgv


def test_refinement_lowers_the_stokes_vortex_error():
    """The exact Taylor-Green decay at Re 0.005 (viscous fluxes only): the composite grid's
    error is below level 0's alone and second order. With the fine faces' ghosts built from
    uncorrected coarse face means the ratio was 1.05 and 1.53 (n0 16, 32; order 1.45)."""
    tifish.init(arch="cpu", precision="f64", quiet=True)
    got = amr_tgv.stokes_ratios((16, 32), 0.25)
    assert max(got["err_ratio_stokes_per_n0"]) < 0.97
    assert got["stokes_order"] > 1.9
