"""The oscillating sphere's exact force and its fit (tifish.validate.added_mass)."""
import math

import numpy as np
import pytest

from tifish.validate import added_mass as am


def test_exact_coefficients_reach_the_classical_limits():
    """δ → 0: C_a → the potential-flow added mass ½ρV; slow oscillation (δ ≫ R): C_v → Stokes
    6πµR; and at δ/R = 0.2 the Basset history adds 90 % to the added mass."""
    V = 4 / 3 * math.pi * am.R ** 3
    cv, ca = am.exact_coefficients(nu=1e-12)
    assert ca == pytest.approx(0.5 * am.RHO * V, rel=1e-5)
    cv, ca = am.exact_coefficients(nu=1.0, omega=1e-8)
    assert cv == pytest.approx(6 * math.pi * am.RHO * 1.0 * am.R, rel=1e-3)
    cv, ca = am.exact_coefficients()
    assert ca == pytest.approx(0.5 * am.RHO * V * 1.9)
    assert am.effective_radius(ca) == pytest.approx(am.R, rel=1e-10)
    assert am.effective_radius(am.exact_coefficients(radius=0.55)[1]) == pytest.approx(0.55)


def test_fit_recovers_the_coefficients_of_a_synthetic_force():
    t = np.linspace(0.0, 3.0, 901)
    U = am.AMPLITUDE * am.OMEGA * np.sin(am.OMEGA * t)
    dU = am.AMPLITUDE * am.OMEGA ** 2 * np.cos(am.OMEGA * t)
    rng = np.random.default_rng(0)
    # a start-up transient before the window must not enter the fit
    force = -1.7 * U - 0.6 * dU + np.where(t < 1.0, 0.3, 0.0) + 1e-6 * rng.standard_normal(t.size)
    cv, ca = am.fit_coefficients(t, force, 2.0)
    assert cv == pytest.approx(1.7, rel=1e-4) and ca == pytest.approx(0.6, rel=1e-4)


@pytest.mark.slow
def test_quick_case_runs_and_reports():
    """`tifish validate added-mass --preset quick`: the figures the README quotes."""
    out = am.run("quick")
    m = out["metrics"]
    assert [r["d_over_h"] for r in m["runs"]] == [8, 12]
    assert all(r["max_div"] < 1e-3 for r in m["runs"])
    # the regularised sphere acts bigger: more added mass, less with a finer grid
    assert 0 < m["runs"][1]["ca_rel_err"] < m["runs"][0]["ca_rel_err"]
