"""Quick presets of the immersed-boundary sphere cases against their published references.

Issue 4 asks for the quick cases in CI: about 1, 1 and 5 minutes on two cores (the moving
sphere runs two boxes at D/h 12).
"""
from __future__ import annotations

import pytest

import tifish


@pytest.fixture(scope="module", autouse=True)
def _cpu():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def test_sphere_re20_quick():
    """C_d within 15 % of Schiller-Naumann's 2.61 at D/h = 8."""
    from tifish.validate import sphere_re20
    out = sphere_re20.run("quick")
    assert abs(out["metrics"]["cd"] / 2.61 - 1.0) <= 0.15, out["metrics"]
    assert out["passed"]


def test_sphere_re100_quick():
    """C_d within 15 % of Johnson & Patel's 1.087 at D/h = 8."""
    from tifish.validate import sphere_re100
    out = sphere_re100.run("quick")
    assert abs(out["metrics"]["cd"] / 1.087 - 1.0) <= 0.15, out["metrics"]
    assert out["passed"]


def test_moving_sphere_quick():
    """Towed and fixed sphere drag agree within 2 % (Galilean invariance)."""
    from tifish.validate import moving_sphere
    out = moving_sphere.run("quick")
    m = out["metrics"]
    assert abs(m["cd_towed"] / m["cd_fixed"] - 1.0) <= 0.02, m


def test_richardson_recovers_known_limit_and_order():
    """C(h) = C₀ + a h^1.5 on three grids gives C₀ and p = 1.5; two grids assume p = 1."""
    from tifish.validate._sphere import richardson
    h = [1 / 8, 1 / 12, 1 / 16]
    c0, order = richardson(h, [2.61 + 3.0 * x**1.5 for x in h])
    assert abs(c0 - 2.61) < 1e-9 and abs(order - 1.5) < 1e-6
    c0, order = richardson(h[:2], [1.087 + 0.7 * x for x in h[:2]])
    assert abs(c0 - 1.087) < 1e-12 and order is None
