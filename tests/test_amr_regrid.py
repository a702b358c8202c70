"""Moving a flow onto a rebuilt hierarchy (tifish.amr.regrid): what was held is kept bit for
bit, the composite divergence is kept, and the state a step reads carries over."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.validate.amr_tgv import exact
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.regrid import regrid


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


# the Taylor-Green face means of `amr-tgv` (U = k = 1: solenoidal)
_tgv = exact(0.0)


def _hier(box):
    L = 2 * math.pi
    size = np.array([L, L, L / 4])
    lo, hi = (np.asarray(b) * size for b in box)
    return Hierarchy.from_boxes((16, 16, 4), L / 16, [(lo, hi)], refine_ratio=4)


A = ((0.125, 0.25, 0.0), (0.5, 0.625, 1.0))
B = ((0.25, 0.125, 0.0), (0.625, 0.5, 1.0))


def _stepped(hier, steps=2):
    f = AMRFlow(hier, ti.f64, 1.0, 0.02, tolerance=1e-12)
    f.set_velocity(_tgv)
    f.project(None)
    for _ in range(steps):
        f.step(0.01)
    return f


def _state(f):
    """Every level's own faces (velocity, both histories) and interior cells (p, ψ)."""
    from tifish.amr.prolong import own_faces
    out = []
    for l, lf in enumerate(f.levels):
        lay = f.hier.levels[l]
        for c in range(3):
            dst, _ = own_faces(lay, c)
            out += [a.to_numpy()[dst] for a in (lf.u[c], lf.H[c][0], lf.H[c][1])]
        cells, _ = lay.interior_cells()
        out += [f.p[l].to_numpy()[cells], f.psi[l].to_numpy()[cells]]
    return out


def test_regrid_onto_the_same_blocks_changes_nothing():
    f = _stepped(_hier(A))
    g = regrid(f, _hier(A))
    for a, b in zip(_state(f), _state(g)):
        assert np.array_equal(a, b)
    # and the next step is the same step
    f.step(0.01)
    g.step(0.01)
    for a, b in zip(_state(f), _state(g)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-14)


def test_regrid_keeps_the_composite_divergence_and_the_clock():
    f = _stepped(_hier(A))
    before = f.max_divergence()
    g = regrid(f, _hier(B))
    assert g.max_divergence() <= max(2 * before, 1e-13)
    assert (g.time, g.step_count, g.dt_prev, g.slot) == (f.time, f.step_count, f.dt_prev,
                                                        f.slot)
    # a step after the regrid stays on the vortex's decay (exact: F = exp(-2 ν t))
    g.step(0.01)
    num, den = g.velocity_error(exact(g.time, nu=0.02))
    assert num / den < 2e-3


def test_the_regridded_field_matches_a_direct_start_on_the_new_blocks():
    f = AMRFlow(_hier(A), ti.f64, 1.0, 0.02)
    f.set_velocity(_tgv)
    g = regrid(f, _hier(B))
    num, den = g.velocity_error(_tgv)
    assert num / den < 2e-3          # third-order prolongation at 16 cells per wavelength
    back = regrid(g, _hier(A))       # the faces B kept of A come back unchanged
    num_back, _ = back.velocity_error(_tgv)
    assert num_back <= num * 1.0001


def test_a_regrid_keeps_level_zero():
    f = AMRFlow(_hier(A), ti.f64, 1.0, 0.02)
    other = Hierarchy.from_boxes((32, 32, 8), 2 * math.pi / 32, [], refine_ratio=4)
    with pytest.raises(ValueError, match="level 0"):
        regrid(f, other)
