"""The fluid's kinetic energy and dissipation (tifish.flow.energy) against exact answers."""
import math

import numpy as np
import pytest
import taichi as ti

import tifish
from tifish.flow.energy import BodySections, fluid_energy, power_balance

RHO, MU, U = 1000.0, 20.0, 1.0     # ν = 0.02 m²/s (the tgv case)
L = 2 * math.pi


@pytest.fixture(scope="module", autouse=True)
def _init():
    tifish.init(arch="cpu", precision="f64", quiet=True)


def _tgv_solver(n: int):
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver
    from tifish.validate import tgv

    g = Grid((n, n, n // 4), L / n)
    s = FlowSolver(g, RHO, MU, Boundary.periodic(), tolerance=1e-10)
    g.set_velocity(*tgv.exact_velocity(g, 0.0, MU / RHO))
    return s


def _tgv_exact():
    """The 2-D Taylor-Green vortex U sin x cos y, −U cos x sin y on [0, 2π)² × [0, π/2):
    e = ρU²V/4, Φ = 2µ⟨S:S⟩V = µU²V (S:S = 2U² cos²x cos²y; S_xy = 0)."""
    V = L * L * L / 4
    return RHO * U * U * V / 4, MU * U * U * V


def test_taylor_green_energy_exact_and_dissipation_second_order():
    e_ex, phi_ex = _tgv_exact()
    errs = []
    for n in (16, 32, 64):
        e_out, phi_out, e, phi = fluid_energy(_tgv_solver(n))
        assert (e_out, phi_out) == (e, phi)          # no body: all outside
        errs.append((abs(e / e_ex - 1), abs(phi / phi_ex - 1)))
    errs = np.asarray(errs)
    # e is the face norm: point samples of sin² on a periodic grid average to ½ exactly
    assert np.all(errs[:, 0] < 1e-12), errs
    order = np.log2(errs[1, 1] / errs[2, 1])
    assert errs[2, 1] < 1e-3 and order > 1.8, (errs, order)


def test_taylor_green_decay_rate_is_the_dissipation():
    """Over a short run of the solver −Δe equals ∫Φ dt (trapezoid) to the scheme's own
    dissipation: the periodic box has no other sink."""
    s = _tgv_solver(32)
    dt = 0.25 * (L / 32) / (2 * U)
    t, e, phi = [0.0], [], []
    q = fluid_energy(s)
    e.append(q[2]), phi.append(q[3])
    for _ in range(20):
        s.step(dt)
        q = fluid_energy(s)
        e.append(q[2]), phi.append(q[3])
        t.append(t[-1] + dt)
    loss = e[0] - e[-1]
    dissipated = np.trapezoid(phi, t)
    # analytic: e(t) = e0 exp(−4νt)
    e_ex, _ = _tgv_exact()
    analytic = e_ex * (1 - math.exp(-4 * MU / RHO * t[-1]))
    assert loss == pytest.approx(dissipated, rel=0.03)
    assert dissipated == pytest.approx(analytic, rel=0.02)


def _elliptic_cylinder(axis_angle: float, length: float, a: float, b: float, centre):
    """A straight body of elliptical section along the direction axis_angle in the xy plane."""
    S = 30
    d = np.array([math.cos(axis_angle), math.sin(axis_angle), 0.0])
    X = np.asarray(centre) + np.linspace(-0.5, 0.5, S)[:, None] * length * d
    lat = np.broadcast_to([-d[1], d[0], 0.0], (S, 3)).copy()
    dor = np.broadcast_to([0.0, 0.0, 1.0], (S, 3)).copy()
    r = max(a, b)
    return BodySections(X, lat, dor, np.full(S, a), np.full(S, b),
                        np.stack([X.min(0) - r, X.max(0) + r]))


def test_outside_share_is_the_body_volume():
    """A uniform stream U: e_all − e_out = ½ρU² V_body with V_body = π a b ℓ exactly
    (tilted elliptic cylinder, flat caps); the sub-sampled cell fractions converge to it."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    length, a, b = 0.4, 0.08, 0.05
    body = _elliptic_cylinder(0.3, length, a, b, (0.5, 0.5, 0.25))
    vol = math.pi * a * b * length
    errs = []
    for n in (32, 64):
        g = Grid((n, n, n // 2), 1.0 / n)
        s = FlowSolver(g, RHO, MU, Boundary.periodic())
        u, v, w = (np.zeros(g.face_shape(c)) for c in range(3))
        u[:] = U
        g.set_velocity(u, v, w)
        e_out, phi_out, e, phi = fluid_energy(s, body)
        assert phi == pytest.approx(0.0, abs=1e-12) and phi_out == pytest.approx(0.0, abs=1e-12)
        errs.append(abs((e - e_out) / (0.5 * RHO * U * U * vol) - 1))
    assert errs[1] < 0.02, errs


def _amr_tgv(n0: int, box):
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.validate import amr_tgv

    size = np.array([L, L, L / 4])
    boxes = [] if box is None else [(np.asarray(box[0]) * size, np.asarray(box[1]) * size)]
    hier = Hierarchy.from_boxes((n0, n0, n0 // 4), L / n0, boxes, refine_ratio=2)
    flow = AMRFlow(hier, ti.f64, RHO, MU)
    flow.set_velocity(amr_tgv.exact(0.0))       # finite-volume face means
    return flow


def test_hierarchy_sums_each_cell_once():
    """Level 1 over the whole box gives the single level at its spacing to round-off (the
    covered coarse cells drop out); level 1 over the middle quarter lies between the two
    levels' errors; a body inside the refined box is cut out as on a uniform grid."""
    e_ex, phi_ex = _tgv_exact()
    exact = np.array([e_ex, phi_ex, e_ex, phi_ex])
    full = fluid_energy(_amr_tgv(16, ((0, 0, 0), (1, 1, 1))))
    one = fluid_energy(_amr_tgv(32, None))
    np.testing.assert_allclose(full, one, rtol=1e-12)
    coarse = np.abs(fluid_energy(_amr_tgv(16, None)) / exact - 1)
    part = _amr_tgv(16, ((0.25, 0.25, 0.0), (0.75, 0.75, 1.0)))
    mixed = np.abs(fluid_energy(part) / exact - 1)
    fine = np.abs(one / exact - 1)
    assert np.all(fine < mixed) and np.all(mixed < coarse), (fine, mixed, coarse)
    size = np.array([L, L, L / 4])
    body = _elliptic_cylinder(0.5, 1.2, 0.3, 0.2, 0.5 * size)
    q_amr = fluid_energy(part, body)
    q_uni = fluid_energy(_amr_tgv(32, None), body)
    # the body lies inside level 1: its cut is the fine level's
    assert q_amr[2] - q_amr[0] == pytest.approx(q_uni[2] - q_uni[0], rel=1e-9)
    assert q_amr[3] - q_amr[1] == pytest.approx(q_uni[3] - q_uni[1], rel=1e-9)


def test_power_balance_of_an_exact_budget():
    """P = de/dt + Φ sampled: the balance closes to the trapezoid's error."""
    t = np.linspace(0.0, 0.1, 201)
    e = 2e-9 * np.sin(2 * np.pi * 50 * t) ** 2 + 1e-8 * t
    phi = 3e-7 * (1 + np.cos(2 * np.pi * 50 * t) ** 2)
    P = 2e-9 * 2 * np.sin(2 * np.pi * 50 * t) * np.cos(2 * np.pi * 50 * t) * 2 * np.pi * 50 \
        + 1e-8 + phi
    pb = power_balance(t, P, e, phi)
    assert abs(pb.error) < 1e-4
    assert pb.budget == pytest.approx(pb.work, rel=1e-4)
    lossy = power_balance(t, 1.1 * P, e, phi)
    assert lossy.error == pytest.approx(1 - 1 / 1.1, abs=1e-3)


def test_box_dissipation_is_the_discrete_viscous_operators():
    """A random divergence-free field in a periodic box: Σ 2µ S:S h³ equals µ Σ |∇_h u|² h³
    over every face difference (summation by parts on the MAC grid), brute force in NumPy."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    n, h = 16, 0.1
    g = Grid((n, n, n), h)
    s = FlowSolver(g, RHO, MU, Boundary.periodic(), tolerance=1e-13)
    rng = np.random.default_rng(3)
    u, v, w = (rng.standard_normal(g.face_shape(c)) for c in range(3))
    u[-1], v[:, -1], w[:, :, -1] = u[0], v[:, 0], w[:, :, 0]
    g.set_velocity(u, v, w)
    s.make_divergence_free(1e-13)
    brute = 0.0
    for a, f in enumerate(g.velocity_numpy()):
        sl = [slice(None)] * 3
        sl[a] = slice(0, -1)
        f = f[tuple(sl)]                                  # distinct faces
        for ax in range(3):
            d = (np.roll(f, -1, axis=ax) - f) / h
            brute += np.sum(d * d)
    brute *= MU * h ** 3
    assert fluid_energy(s)[3] == pytest.approx(brute, rel=1e-9)


def test_walls_on_a_hierarchy_as_on_the_grid():
    """A closed box (no-slip walls, tangential images): level 0 of a hierarchy and the
    uniform grid give the same sums for the same faces."""
    from tifish.amr.flow import AMRFlow
    from tifish.amr.hierarchy import Hierarchy
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    n, h = 16, 0.1

    def fn(points, c, _h=None):
        x, y, z = points.T
        # zero through the walls (what both solvers hold there), not along them
        return (np.sin(3 * x + c) * np.cos(2 * y) + 0.3 * np.cos(z + c) + 0.1 * c) * np.sin(
            np.pi * points[:, c] / (n * h))

    g = Grid((n, n, n), h)
    s = FlowSolver(g, RHO, MU, Boundary.closed_box())
    g.set_velocity(*(fn(g.face_points(c).reshape(-1, 3), c).reshape(g.face_shape(c))
                     for c in range(3)))
    hier = Hierarchy.from_boxes((n, n, n), h, [], periodic=(False, False, False))
    flow = AMRFlow(hier, ti.f64, RHO, MU, boundary=Boundary.closed_box())
    for c in range(3):
        flat, pos = flow.own_faces(0, c)
        arr = flow.levels[0].u[c].to_numpy()
        arr[flat] = fn(pos, c)
        flow.levels[0].u[c].from_numpy(arr)
    flow.synchronised = False
    np.testing.assert_allclose(fluid_energy(flow), fluid_energy(s), rtol=1e-12)


def test_step_energy_splits_a_step():
    """The vortex (no forcing): the parts sum to the whole change, the forcing's is nothing,
    and predictor + projection removes ∫Φ dt (to the time discretisation: 0.1 % here)."""
    from tifish.flow.energy import StepEnergy, box_kinetic_energy

    s = _tgv_solver(32)
    mon = StepEnergy()
    s.monitor = mon
    dt = 0.25 * (L / 32) / (2 * U)
    e0 = box_kinetic_energy(s)
    phi = [fluid_energy(s)[3]]
    for _ in range(10):
        s.step(dt)
        phi.append(fluid_energy(s)[3])
    assert box_kinetic_energy(s) - e0 == pytest.approx(mon.totals().sum(), rel=1e-12)
    assert abs(mon.forcing) < 1e-12 * abs(mon.predictor)      # round-off
    viscous = np.trapezoid(phi, dx=dt)
    lost = -(mon.predictor + mon.projection)
    assert lost == pytest.approx(viscous, rel=0.03)


def test_balance_metrics_of_a_results_file():
    """A results file's balance: the body's work from power/fluid over s and t, the split's
    scheme share from the cumulative step sums, by hand."""
    from tifish.flow.energy import balance_metrics

    t = np.linspace(0.0, 0.01, 11)
    s = np.linspace(0.0, 0.004, 5)
    res = {"time": t, "s": s, "power/fluid": np.full((11, 5), 2.0e-3),   # W/m: 8 µW total
           "flow/kinetic_energy": 1e-8 * t / t[-1], "flow/dissipation": np.full(11, 4e-6),
           "flow/dissipation_box": np.full(11, 5e-6),
           "flow/predictor_energy": -9e-8 * t / t[-1], "flow/forcing_energy": 1e-7 * t / t[-1],
           "flow/projection_energy": -1e-9 * t / t[-1]}
    m = balance_metrics(res)
    assert m["body_work"] == pytest.approx(8e-8)
    assert m["power_balance_err"] == pytest.approx((8e-8 - 1e-8 - 4e-8) / 8e-8)
    assert m["forcing_work"] == pytest.approx(1e-7)
    assert m["scheme_share"] == pytest.approx((9.1e-8 - 5e-8) / 1e-7)
    assert balance_metrics({"time": t}) == {}


def test_box_kinetic_energy_is_the_face_sum_of_fluid_energy():
    """The cheap box sum (the solver's face norm) equals `fluid_energy`'s cell sum, on a
    periodic box and in a closed one."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.energy import box_kinetic_energy
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    s = _tgv_solver(16)
    assert box_kinetic_energy(s) == pytest.approx(fluid_energy(s)[2], rel=1e-12)
    g = Grid((8, 8, 8), 0.1)
    c = FlowSolver(g, RHO, MU, Boundary.closed_box())
    rng = np.random.default_rng(5)
    u, v, w = (rng.standard_normal(g.face_shape(a)) for a in range(3))
    g.set_velocity(u, v, w)
    c.apply_boundary()                      # walls: zero normal faces
    assert box_kinetic_energy(c) == pytest.approx(fluid_energy(c)[2], rel=1e-12)


def test_step_energy_sums_once_per_step_what_it_summed_twice():
    """The start of a step is the end of the last one: three sums a step, and the split
    equals the one that sums four times (a monitor started afresh each step)."""
    from tifish.flow import energy as E

    calls = {"n": 0}
    real = E.box_kinetic_energy

    def counted(solver):
        calls["n"] += 1
        return real(solver)

    s = _tgv_solver(16)
    mon = E.StepEnergy()
    s.monitor = mon
    dt = 0.25 * (L / 16) / (2 * U)
    try:
        E.box_kinetic_energy = counted
        for _ in range(5):
            s.step(dt)
    finally:
        E.box_kinetic_energy = real
    assert calls["n"] == 1 + 3 * 5
    t = _tgv_solver(16)
    fresh = np.zeros(3)
    for _ in range(5):
        m = E.StepEnergy()
        t.monitor = m
        t.step(dt)
        fresh += m.totals()
    np.testing.assert_allclose(mon.totals(), fresh, rtol=1e-12)
