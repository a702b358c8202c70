"""The body on the finest level (tifish.amr.patch) against independent answers."""
import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.patch import FinestLevelBody, FinestPatch, SupportError
from tifish.body.sphere import sphere_cloud
from tifish.flow.ib import ImmersedBody


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _linear(X, c, _h):
    return 0.3 + 0.2 * X[:, 0] - 0.1 * X[:, 1] + 0.05 * c * X[:, 2]


def _refined_box():
    """16³ level 0 over [0, 1)³ (periodic), level 1 (ratio 2) over the middle half."""
    hier = Hierarchy.from_boxes((16, 16, 16), 1.0 / 16, [((0.25,) * 3, (0.75,) * 3)],
                                refine_ratio=2, block=8)
    return AMRFlow(hier, ti.f64, 1.0, 0.01, tolerance=1e-12)


def test_patch_holds_the_finest_faces_and_scatters_them_back_unchanged():
    f = _refined_box()
    f.set_velocity(_linear)
    before = [u.to_numpy().copy() for u in f.levels[1].u]
    patch = FinestPatch(f)
    patch.gather_velocity()
    g = patch.grid
    for c, field in enumerate((g.u, g.v, g.w)):
        got = field.to_numpy()
        fs = g.face_shape(c)
        I = np.stack(np.meshgrid(*[np.arange(n) for n in fs], indexing="ij"), -1).reshape(-1, 3)
        pos = g.origin + (I + 0.5 - 0.5 * np.eye(3)[c]) * g.h
        held = patch.absent[c].to_numpy().reshape(-1) == 0
        # a linear field's face mean is its value at the face centre
        assert np.abs(got.reshape(-1)[held] - _linear(pos[held], c, g.h)).max() < 1e-13
        assert np.all(got.reshape(-1)[~held] == 0.0)
        # the level's own faces: the 16³ cells of level 1, so 17·16² faces per component
        assert held.sum() == 17 * 16 * 16
    patch.scatter_velocity()
    for b, u in zip(before, f.levels[1].u):
        flat, _ = f.own_faces(1, 0)
        assert np.array_equal(b[flat], u.to_numpy()[flat])


def test_support_outside_the_finest_level_is_counted_and_fails_the_run():
    f = _refined_box()
    patch = FinestPatch(f)
    h = f.hier.finest.h
    inside = np.array([[0.5, 0.5, 0.5], [0.25 + 2 * h, 0.5, 0.5]])
    edge = np.array([[0.25 + 0.5 * h, 0.5, 0.5], [0.9, 0.5, 0.5]])
    assert patch.violations(inside, 3) == 0
    assert patch.violations(edge, 3) == 2
    pos, vol = sphere_cloud(0.2, 0.75 * h, centre=(0.3, 0.5, 0.5))
    f.forcings.append(FinestLevelBody(ImmersedBody(pos, vol), patch))
    with pytest.raises(SupportError, match="outside the finest level"):
        f.step(1e-3)


def test_support_checks_of_two_point_sets_compile_once(monkeypatch):
    """The body's points and the skin's samples are checked in turn (every output): after
    the first check of each, no kernel is compiled again and the counts stay right."""
    from taichi.lang import kernel_impl

    f = _refined_box()
    patch = FinestPatch(f)
    h = f.hier.finest.h
    body = np.array([[0.5, 0.5, 0.5], [0.25 + 0.5 * h, 0.5, 0.5]])
    skin = np.array([[0.5, 0.5, 0.5], [0.5, 0.6, 0.5], [0.9, 0.5, 0.5]])
    assert patch.violations(body, 4) == 1 and patch.violations(skin, 3) == 1
    compiled = []
    real = kernel_impl.Kernel.materialize

    def materialize(self, key=None, args=None, arg_features=None):
        if key is not None and key not in self.compiled_kernels:
            compiled.append(self.func.__name__)
        return real(self, key, args, arg_features)
    monkeypatch.setattr(kernel_impl.Kernel, "materialize", materialize)
    for _ in range(3):
        assert patch.violations(body, 4) == 1
        assert patch.violations(skin, 3) == 1
    assert compiled == []


def test_body_on_a_fully_refined_level_equals_the_uniform_solver():
    """Level 1 over the whole periodic box: the refined run with the body on level 1 is the
    uniform run with the same body at the fine spacing (a second implementation), to
    round-off: forces, velocities."""
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    n, L = 16, 1.0
    h = L / n
    pos, vol = sphere_cloud(0.2, 0.75 * h, centre=(0.5, 0.5, 0.5))

    def motion(t):
        return pos + np.array([0.1 * t, 0.0, 0.0]), np.tile([0.1, 0.0, 0.0], (len(pos), 1))

    hier = Hierarchy.from_boxes((n // 2,) * 3, 2 * h, [((0,) * 3, (L,) * 3)],
                                refine_ratio=2, block=8)
    f = AMRFlow(hier, ti.f64, 1.0, 0.01, tolerance=1e-13)
    # the whole level as the patch: its periodic images are the solver's wrap
    patch = FinestPatch(f, lo=(0, 0, 0), hi=(n, n, n))
    amr_body = ImmersedBody(pos, vol, motion=motion, iterations=2)
    f.forcings.append(FinestLevelBody(amr_body, patch))
    g = Grid((n,) * 3, h)
    s = FlowSolver(g, 1.0, 0.01, tolerance=1e-12, max_cycles=200)
    uni_body = ImmersedBody(pos, vol, motion=motion, iterations=2)
    s.forcings.append(uni_body)
    for _ in range(4):
        f.step(0.01)
        s.step(0.01)
    fa, fu = amr_body.force_history()[1], uni_body.force_history()[1]
    assert np.abs(fa - fu).max() < 1e-9 * np.abs(fu).max()
    flat, posf = f.own_faces(1, 0)
    I = np.rint(posf / h - 0.5 + 0.5 * np.eye(3)[0]).astype(int)
    want = g.u.to_numpy()[I[:, 0], I[:, 1], I[:, 2]]
    assert np.abs(f.levels[1].u[0].to_numpy()[flat] - want).max() < 1e-10
