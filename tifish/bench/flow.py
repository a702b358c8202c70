"""Benchmark `flow`: the full time step (predict, force, project to the tolerance, correct).

Case: a sphere in a box. A closed box (no-slip walls, fluid of water) of n³ cells holding a
Gaussian swirl (a vortex blob, made divergence free) and a fixed sphere of diameter a quarter
of the box at its centre, held by the immersed boundary (volume-filling points at 0.75 h, two
direct-forcing passes, as in the validation cases). Per size and precision: median wall time of
single steps after warm-up, with a Taichi sync around each; the pressure is solved to the
validation cases' tolerance (``TOLERANCE``). Also: the multigrid factor, a
memory-bandwidth figure (a large array copy by a Taichi kernel in the same run) and the bytes
the fluid step moves per cell, so the fraction of the bandwidth limit shows; and, when PhiFlow
(`import phi`, extra ``[peers]``) is installed, the same 32³ sphere-in-a-box step in PhiFlow
(semi-Lagrangian advection, explicit diffusion, CG pressure solve with the sphere as an
obstacle, the same relative tolerance, NumPy backend): ``phiflow_ratio`` = its seconds per step
over tifish's (float32).
"""

import math
import os
import time

import numpy as np

SIZES = (32, 64, 128)
DENSITY = 1000.0         # kg/m³
VISCOSITY = 1e-3         # Pa s
SWIRL = 0.05             # m/s, peak swirl speed
BOX = 0.01               # m, box edge
CFL = 0.3
SPHERE_DIAMETER = 0.25 * BOX
# The pressure solve's tolerance in the sphere validation cases and the simulate presets
# (rms(h ∇·u) ≤ TOLERANCE rms|u|, `FlowSolver`); PhiFlow's CG gets the same relative tolerance.
TOLERANCE = 1e-3
PHIFLOW_STEPS = 5
MIN_SECONDS = 0.5        # timed stepping per size, at least (small grids take more steps)
MAX_STEPS = 100

# Arrays streamed once per step (each a cell-sized field; stencil neighbours assumed cached):
# momentum (read u,v,w; write H) 6, AB2 update (u, H, H_old, p read; u written) 15,
# divergence 4, correction (u, v, w, p read and written, ψ read once) 9; per V(1,2)-cycle on
# the finest level: 6 red-black half sweeps × 2, restriction 2, prolongation 2, residual
# norm 2 = 18, × 8/7 for the coarse levels.
ARRAYS_FIXED = 6 + 15 + 4 + 9
ARRAYS_PER_CYCLE = 18 * 8 / 7


def _swirl_solver(n: int, sphere: bool = False):
    """The bench box with n³ cells (and the immersed sphere when ``sphere``)."""
    from tifish.flow.boundary import Boundary
    from tifish.flow.grid import Grid
    from tifish.flow.solver import FlowSolver

    h = BOX / n
    grid = Grid((n, n, n), h)
    solver = FlowSolver(grid, DENSITY, VISCOSITY, Boundary.closed_box(), tolerance=TOLERANCE)
    c = 0.5 * BOX
    sigma2 = (0.15 * BOX) ** 2

    def swirl(axis):
        P = grid.face_points(axis) - c
        g = np.exp(-(P ** 2).sum(-1) / (2 * sigma2)) * SWIRL / math.sqrt(sigma2)
        if axis == 0:
            return -P[..., 1] * g
        if axis == 1:
            return P[..., 0] * g
        return 0.3 * P[..., 0] * g       # a tilt, so the flow is fully 3-D
    grid.set_velocity(swirl(0), swirl(1), swirl(2))
    solver.make_divergence_free()
    if sphere:
        from tifish.body.sphere import sphere_cloud
        from tifish.flow.ib import RETRACTION, ImmersedBody
        pos, vol = sphere_cloud(0.5 * SPHERE_DIAMETER, 0.75 * h, centre=(c, c, c),
                                retraction=RETRACTION * h)
        solver.forcings.append(ImmersedBody(pos, vol, iterations=2))
    return solver


def time_steps(n: int, warmup: int, steps: int) -> dict:
    """Median ns/cell/step of the sphere in the swirl box with n³ cells."""
    import taichi as ti

    solver = _swirl_solver(n, sphere=True)
    dt = solver.cfl_dt(CFL)
    for _ in range(warmup):
        solver.step(dt)
    times, cycles = [], []
    # at least `steps` steps and, on small grids, at least MIN_SECONDS of them (the median
    # of a few 5 ms steps on a shared machine is mostly noise), at most MAX_STEPS
    while len(times) < steps or (sum(times) < MIN_SECONDS and len(times) < MAX_STEPS):
        ti.sync()
        t = time.perf_counter()
        solver.step(dt)
        ti.sync()
        times.append(time.perf_counter() - t)
        cycles.append(solver.last_cycles)
    return {"ns": float(np.median(times)) / n ** 3 * 1e9,
            "ns_min": float(np.min(times)) / n ** 3 * 1e9,
            "cycles": float(np.mean(cycles)), "max_div_h_over_u":
            solver.max_divergence() * solver.grid.h / SWIRL}


def copy_bandwidth(mbytes: int = 256) -> float:
    """GB/s of a Taichi kernel copying one large float32 array into another (read + write)."""
    import taichi as ti

    count = mbytes * 2 ** 20 // 4
    a = ti.field(ti.f32, shape=count)
    b = ti.field(ti.f32, shape=count)

    @ti.kernel
    def copy(src: ti.template(), dst: ti.template()):
        for i in src:
            dst[i] = src[i]

    a.fill(1.0)
    copy(a, b)
    ti.sync()
    best = math.inf
    for _ in range(5):
        t = time.perf_counter()
        copy(a, b)
        ti.sync()
        best = min(best, time.perf_counter() - t)
    return 2 * count * 4 / best / 1e9


def _phiflow_step_time() -> float | None:
    """Median seconds per step of the 32³ sphere in the swirl box in PhiFlow, or None when
    PhiFlow is absent."""
    try:
        import phi.flow as pf
    except ImportError:
        return None
    import warnings

    n = 32
    domain = dict(x=n, y=n, z=n, bounds=pf.Box(x=BOX, y=BOX, z=BOX),
                  extrapolation=pf.extrapolation.ZERO)
    c = 0.5 * BOX
    sigma2 = (0.15 * BOX) ** 2

    def swirl(x):
        px, py = x.vector["x"] - c, x.vector["y"] - c
        r2 = px ** 2 + py ** 2 + (x.vector["z"] - c) ** 2
        g = pf.math.exp(-r2 / (2 * sigma2)) * SWIRL / math.sqrt(sigma2)
        return pf.vec(x=-py * g, y=px * g, z=0.3 * px * g)

    obstacle = pf.Obstacle(pf.Sphere(center=pf.vec(x=c, y=c, z=c),
                                     radius=0.5 * SPHERE_DIAMETER))
    dt = CFL * BOX / n / SWIRL
    nu = VISCOSITY / DENSITY

    def project(v, p):
        solve = pf.Solve("CG", TOLERANCE, 1e-12, max_iterations=5000, x0=p)
        return pf.fluid.make_incompressible(v, (obstacle,), solve)

    def step(v, p):
        v = pf.advect.semi_lagrangian(v, v, dt)
        v = pf.diffuse.explicit(v, nu, dt)
        return project(v, p)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")   # PhiFlow's notes on rank deficiency and sparse formats
        vel, p = project(pf.StaggeredGrid(swirl, **domain), None)
        vel, p = step(vel, p)
        times = []
        for _ in range(PHIFLOW_STEPS):
            t = time.perf_counter()
            vel, p = step(vel, p)
            times.append(time.perf_counter() - t)
    return float(np.median(times))


def run(quick: bool = False, sizes: tuple[int, ...] | None = None) -> dict:
    """Bench `flow` (docs/interfaces.md contract): figures as a JSON-ready dict.

    sizes: cells per side to time (default SIZES); a subset gives a quicker run (the
    bandwidth fraction is reported only when 128 is among them)."""
    import tifish
    from tifish import runtime
    from tifish.validate import poisson

    sizes = tuple(int(n) for n in (sizes or SIZES))
    warmup, steps = (2, 3) if quick else (3, 7)
    before = runtime.current()
    arch = runtime.same_arch()
    asked = runtime.asked_precision()
    out: dict = {"case": "sphere (D = box/4, immersed boundary) in a closed box with a Gaussian "
                         "swirl, no-slip walls", "sizes": list(sizes),
                 "load_average_start": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    for prec, key in (("f32", "ns_per_cell_step"), ("f64", "ns_per_cell_step_f64")):
        if asked is not None and prec != asked:
            continue
        info = tifish.init(arch=arch, precision=prec, quiet=True)
        out["arch"] = info["arch"]
        out["backend"] = info["backend"]
        if "cpu_threads" in info:
            out["cpu_threads"] = info["cpu_threads"]
        figures = {str(n): time_steps(n, warmup, steps) for n in sizes}
        out[key] = {k: f["ns"] for k, f in figures.items()}
        # the fastest single step: closer to the unloaded cost on a shared machine
        out[key + "_min"] = {k: f["ns_min"] for k, f in figures.items()}
        out[key.replace("ns_per_cell_step", "vcycles_per_step")] = \
            {k: f["cycles"] for k, f in figures.items()}
        out[key.replace("ns_per_cell_step", "max_div_h_over_u")] = \
            {k: f["max_div_h_over_u"] for k, f in figures.items()}
        if prec == (asked or "f32"):
            out["mg_factor"] = max(poisson.convergence_factor(64, False, 1e-5)["factor"],
                                   poisson.convergence_factor(64, True, 1e-5)["factor"])
            bw = copy_bandwidth()
            out["copy_bandwidth_gb_s"] = bw
            # the copy runs under the same thread policy as the step (`tifish.init`)
            out["copy_bandwidth_threads"] = info.get("cpu_threads")
            cyc = figures["128"]["cycles"] if "128" in figures else 1.0
            bytes_cell = (ARRAYS_FIXED + ARRAYS_PER_CYCLE * cyc) * (4 if prec == "f32" else 8)
            out["bytes_per_cell_step"] = bytes_cell
            ns = out[key].get("128")
            if ns:
                out["bandwidth_fraction_128"] = bytes_cell / ns / bw
    try:
        phi_t = _phiflow_step_time()
    except Exception as err:  # noqa: BLE001 - an optional peer must not sink the bench
        phi_t = None
        out["phiflow_error"] = f"{type(err).__name__}: {err}"
    if phi_t is not None and "32" in out.get("ns_per_cell_step", {}):
        ours = out["ns_per_cell_step"]["32"] * 32 ** 3 * 1e-9
        out["phiflow_s_per_step"] = phi_t
        out["phiflow_ratio"] = phi_t / ours
    out["load_average_end"] = os.getloadavg()[0]
    if before is not None:
        tifish.init(arch=arch, precision=before["precision"], quiet=True)
    return out
