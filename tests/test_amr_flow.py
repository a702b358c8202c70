"""The time step over a hierarchy (tifish.amr.flow) against independent answers."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.validate import amr_tgv


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


L = 2 * math.pi
SIZE = np.array([L, L, L / 4])


def _flow(n0, boxes, nu=amr_tgv.NU, ratio=4):
    bx = [(np.asarray(lo) * SIZE, np.asarray(hi) * SIZE) for lo, hi in boxes]
    hier = Hierarchy.from_boxes((n0, n0, n0 // 4), L / n0, bx, refine_ratio=ratio)
    return AMRFlow(hier, ti.f64, 1000.0, 1000.0 * nu)


def test_fully_refined_equals_uniform_at_fine_spacing():
    """Level 1 over the whole box: the composite run is the uniform run at the fine spacing
    (the coarse level only serves the multigrid), to round-off."""
    dt = 0.01
    runs = []
    for n0, boxes, ratio in ((32, [], 4), (8, [((0, 0, 0), (1, 1, 1))], 4)):
        f = _flow(n0, boxes, ratio=ratio)
        f.set_velocity(amr_tgv.exact(0.0))
        f.project(None)
        for _ in range(3):
            f.step(dt)
        runs.append(f.velocity_error(amr_tgv.exact(3 * dt))[0])
    assert runs[1] == pytest.approx(runs[0], rel=1e-9)


def test_uniform_stream_crosses_coarse_fine_faces_unchanged():
    f = _flow(16, [amr_tgv.BOX])
    U = np.array([1.0, 0.5, 0.25])
    f.set_velocity(lambda X, c, h: np.full(len(X), U[c]))
    for _ in range(3):
        f.step(0.02)
    err, norm = f.velocity_error(lambda X, c, h: np.full(len(X), U[c]))
    assert err < 1e-12 * norm


def test_projection_leaves_no_composite_divergence():
    f = _flow(16, [amr_tgv.BOX])
    rng = np.random.default_rng(2)
    f.set_velocity(lambda X, c, h: np.sin(X[:, 0] + c) * np.cos(2 * X[:, 1])
                   + 0.1 * rng.standard_normal(len(X)))
    assert f.max_divergence() > 1e-2
    f.project(None)
    assert f.max_divergence() * f.hier.finest.h < 1e-10


def test_taylor_green_second_order_on_the_hierarchy():
    errs = [amr_tgv.simulate(n, 0.05)["error"] for n in (16, 32)]
    assert math.log2(errs[0] / errs[1]) > 1.8


def test_checkpoint_restart_is_bit_identical(tmp_path):
    from tifish.amr import checkpoint
    from tifish.run.snapshot import SnapshotMismatch

    def fresh():
        f = _flow(16, [amr_tgv.BOX])
        f.set_velocity(amr_tgv.exact(0.0))
        f.project(None)
        return f

    dt = 0.01
    ref = fresh()
    for _ in range(4):
        ref.step(dt)
    a = fresh()
    for _ in range(2):
        a.step(dt)
    np.savez(tmp_path / "ck.npz", **checkpoint.capture(a))
    b = fresh()
    checkpoint.restore(b, dict(np.load(tmp_path / "ck.npz")))
    for _ in range(2):
        b.step(dt)
    for l in range(2):
        for c in range(3):
            assert np.array_equal(ref.levels[l].u[c].to_numpy(), b.levels[l].u[c].to_numpy())
        assert np.array_equal(ref.p[l].to_numpy(), b.p[l].to_numpy())
    assert b.step_count == 4 and b.time == pytest.approx(4 * dt, rel=1e-15)
    other = _flow(16, [((0.25, 0.25, 0.0), (0.5, 0.5, 1.0))])
    with pytest.raises(SnapshotMismatch):
        checkpoint.restore(other, dict(np.load(tmp_path / "ck.npz")))



def test_pressure_stays_synchronised_without_a_fill():
    """The step fills p's ghosts and covered cells only for new arrays: p += ρ ψ / dt with ψ
    synchronised keeps them those of a synchronised p. A fresh fill of the p a few steps
    leave agrees with them to round-off (and in the cells the step reads, the face ghosts)."""
    f = _flow(16, [amr_tgv.BOX])
    f.set_velocity(amr_tgv.exact(0.0))
    f.project(None)
    for _ in range(4):
        f.step(0.02)
    assert f.pressure_synchronised
    kept = [p.to_numpy() for p in f.p]
    f.poisson.synchronise(f.p)
    scale = max(np.max(np.abs(k)) for k in kept)
    assert scale > 1e-3                         # the vortex's pressure, not zeros
    assert not f.poisson.levels[1].ghosts_face.empty     # there are ghosts to fill
    for k, p in zip(kept, f.p):
        np.testing.assert_allclose(k, p.to_numpy(), rtol=0, atol=1e-12 * scale)
