"""The box's walls, inflow and outflow on a refined hierarchy (tifish.amr.sides) against the
uniform solver (a second implementation of the same boundary conditions)."""
import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.amr.flow import AMRFlow
from tifish.amr.hierarchy import Hierarchy


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


@pytest.mark.parametrize("lateral", ["freeslip", "noslip"])
def test_channel_on_level0_equals_the_uniform_solver(lateral):
    """Inflow, convective outflow and side walls on level 0 (the boundary faces and the
    images beyond them, `tifish.amr.sides`) give the uniform solver's answer (a second
    implementation of the same scheme) to round-off after ten steps of a perturbed stream."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    bnd = Boundary.channel(1.0, lateral=lateral)
    shape, h, origin = (16, 8, 8), 0.25, np.array([-1.0, -1.0, -1.0])

    def stream(pos, c, _h):
        x, y, z = pos.T
        if c == 0:
            return 1.0 + 0.3 * np.sin(np.pi * y) * np.cos(0.5 * np.pi * z) * np.exp(-x * x)
        if c == 1:
            return 0.2 * np.sin(1.3 * x) * np.cos(0.5 * np.pi * z)
        return 0.1 * np.cos(0.7 * x + 0.3 * y)

    hier = Hierarchy(shape, h, block=8, periodic=bnd.periodic_axes(), origin=origin)
    f = AMRFlow(hier, ti.f64, 1.0, 0.01, tolerance=1e-13, boundary=bnd)
    f.set_velocity(stream)
    f.project(None)
    g = Grid(shape, h, origin)
    s = FlowSolver(g, 1.0, 0.01, bnd, tolerance=1e-12, max_cycles=200)
    faces = []
    for c in range(3):
        fs = g.face_shape(c)
        I = np.stack(np.meshgrid(*[np.arange(n) for n in fs], indexing="ij"), -1).reshape(-1, 3)
        pos = origin + (I + 0.5 - 0.5 * np.eye(3)[c]) * h
        faces.append(stream(pos, c, h).reshape(fs))
    g.set_velocity(*faces)
    s.make_divergence_free(1e-13)
    for _ in range(10):
        f.step(0.02)
        s.step(0.02)
    err = 0.0
    for c in range(3):
        flat, pos = f.own_faces(0, c)
        I = np.rint((pos - origin) / h - 0.5 + 0.5 * np.eye(3)[c]).astype(int)
        want = (g.u, g.v, g.w)[c].to_numpy()[I[:, 0], I[:, 1], I[:, 2]]
        err = max(err, float(np.abs(f.levels[0].u[c].to_numpy()[flat] - want).max()))
    assert err < 1e-10
    assert f.max_divergence() < 1e-10
