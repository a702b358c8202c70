"""The field pool: a collected owner's set goes to the next owner asking for the same set,
zeroed; live owners never share a field; a solver on handed-on fields computes bit for bit
what it computes on new ones."""
import gc

import numpy as np
import pytest

import tifish

ti = pytest.importorskip("taichi")


@pytest.fixture(scope="module")
def pool():
    tifish.init(arch="cpu", precision="f64", quiet=True)
    from tifish.kernels import pool
    return pool


class Owner:
    pass


def test_collected_set_is_handed_on_zeroed(pool):
    specs = [pool.spec(ti.f64, (3, 4)), pool.spec(ti.f64, 5, 3)]
    first = Owner()
    a, b = pool.fields(first, specs)
    a.fill(2.5)
    b.fill(-1.0)
    del first
    gc.collect()
    second = Owner()
    a2, b2 = pool.fields(second, specs)
    assert a2 is a and b2 is b
    assert not a2.to_numpy().any() and not b2.to_numpy().any()


def test_live_owners_never_share_and_other_specs_get_new_fields(pool):
    specs = [pool.spec(ti.f64, 7)]
    one, two = Owner(), Owner()
    (f1,), (f2,) = pool.fields(one, specs), pool.fields(two, specs)
    assert f1 is not f2
    del one
    gc.collect()
    (g,) = pool.fields(Owner(), [pool.spec(ti.f64, 8)])        # another shape: a new field
    assert g is not f1
    (h,) = pool.fields(Owner(), [pool.spec(ti.f32, 7)])        # another type: a new field
    assert h is not f1
    # a set is handed on whole: asking for part of it does not take it apart
    (k,) = pool.fields(Owner(), [pool.spec(ti.f64, 7), pool.spec(ti.f64, 7)])[:1]
    assert k is not f1


def _run_solver():
    """A few steps of a closed box with a fixed sphere; the grid, solver and body arrays."""
    from tifish.body.sphere import sphere_cloud
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.ib import ImmersedBody
    from tifish.flow.solver import FlowSolver

    grid = Grid((8, 8, 12), 1.0 / 8, (-0.5, -0.5, -0.75))
    solver = FlowSolver(grid, 1.0, 0.02, Boundary.closed_box(), tolerance=1e-8)
    body = ImmersedBody(*sphere_cloud(0.2, 0.75 / 8))
    solver.forcings.append(body)
    u, v, w = grid.velocity_numpy()
    rng = np.random.default_rng(4)
    grid.set_velocity(u + rng.random(u.shape), v + rng.random(v.shape), w)
    solver.make_divergence_free()
    for _ in range(3):
        solver.step(0.005)
    fields = (grid.u, solver.mg.stats, body.X)
    out = [*grid.velocity_numpy(), grid.pressure_numpy(), solver.psi.to_numpy(), body.force]
    return fields, out


def test_solver_on_handed_on_fields_is_bit_identical(pool):
    first_fields, first = _run_solver()
    gc.collect()
    second_fields, second = _run_solver()
    # the second run got the first one's fields (so no kernel compiled again) ...
    assert all(a is b for a, b in zip(first_fields, second_fields))
    # ... and every number is the same, bit for bit
    for a, b in zip(first, second):
        assert np.array_equal(a, b)
