"""Incompressible flow over a refined hierarchy: the projection time step on every level.

One step (t^n → t^n + dt), one dt for all levels (no subcycling), as the uniform
`tifish.flow.solver.FlowSolver` does it:

1. predict   u* = u^n + dt [(1 + r/2) H^n - (r/2) H^{n-1}] - dt ∇p^n / ρ on every level's
             own faces, H = -∇·(u u) + ν∇²u with ghost faces from the same level or, at a
             coarse-fine boundary, interpolated from the coarser level; the coarse fluxes
             of the tangential components across a coarse-fine boundary are the fine
             ones' area mean (`tifish.amr.momentum_flux`);
2. force     the forcing hook (the immersed boundary acts on the finest level);
3. project   fine faces restricted onto the coarse faces they cover (fine faces are
             authoritative), ∇²ψ = ∇·u* on the composite grid (`CompositePoisson`, FAC
             cycles warm-started from the last ψ, BiCGStab if they stall);
4. correct   u^{n+1} = u* - ∇ψ (fine faces at coarse-fine boundaries with the quadratic
             ghosts of the composite operator, so the composite divergence vanishes to the
             solver's tolerance), then restricted again; p^{n+1} = p^n + ρ ψ / dt.

The box's sides are those of `tifish.flow.boundary.Boundary` (periodic, walls, inflow, the
convective outflow), set on level 0's boundary faces as the uniform solver sets them
(`tifish.amr.sides`); finer levels must stay inside the box for now.
"""
from __future__ import annotations

import math
import time
from collections import defaultdict
from contextlib import contextmanager
from functools import partial

import numpy as np
import taichi as ti

from tifish.amr import device, host_pool
from tifish.amr.face_ghosts import (build_face_ghost_table, face_dims, face_flat, face_size,
                                    face_strides, face_restriction_table, own_face_rows,
                                    parent_reads)
from tifish.amr.ghosts import pack
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.momentum_flux import momentum_flux_rows
from tifish.amr.poisson import CompositePoisson
from tifish.amr import flow_sequences as FS
from tifish.amr.replay import direct, replayed
from tifish.amr.sides import SideFaces
from tifish.flow.boundary import INFLOW, Boundary
from tifish.flow.cfl import stable_dt
from tifish.flow.solver import FlowSolver
from tifish.kernels import amr_flow as KF


class LevelFlow:
    """The flow arrays of one level: face velocities ``u[c]``, their H history ``H[c][0|1]``,
    pressure ``p``, the projection's ψ and divergence; the strides ``lay`` and face tables."""

    def __init__(self, layout, dtype):
        self.layout = layout
        self.u = [device.zeros(face_size(layout, c), dtype) for c in range(3)]
        self.H = [[device.zeros(face_size(layout, c), dtype) for _ in range(2)]
                  for c in range(3)]
        n = layout.n
        rows = [(n ** 3, n * n, n, 1)] + [face_strides(layout, c) for c in range(3)]
        # the flow kernels (`kernels.amr_flow.flat`) take the k stride as 1
        assert all(r[3] == 1 for r in rows)
        self.lay = device.index_array(np.asarray(rows))
        self.kernels = KF.for_level(layout, rows)     # compiled for this layout if large
        self.ghosts = [None] * 3
        self.own = [None] * 3            # the ghost rows that write own faces (`own_face_rows`)
        self.restrict = [None] * 3


def _face_tables(hierarchy: Hierarchy, c: int, sides) -> list:
    """Per level (coarsest first): (the ghost table of velocity component c and its rows
    that write own faces (`own_face_rows`), both packed for the device, the face
    restriction onto the parent or None): host work, finest first, since a level fills
    the ghosts its finer level's coarse-fine rows read."""
    r = hierarchy.refine_ratio
    out = []
    reads = np.zeros(0, dtype=np.int64)
    for l in range(hierarchy.n_levels - 1, -1, -1):
        lay = hierarchy.levels[l]
        parent = hierarchy.levels[l - 1] if l else None
        table = build_face_ghost_table(lay, parent, r, c, sides, also=reads)
        reads = parent_reads(table)
        out.append((pack(table), pack(own_face_rows(table, lay, c)),
                    face_restriction_table(lay, parent, r, c) if l else None))
    return out[::-1]


def flux_tables(hierarchy: Hierarchy, tangential: bool, normal: bool) -> list:
    """Host rows per finer level of the refluxing (`momentum_flux_rows`)."""
    r = hierarchy.refine_ratio
    return [momentum_flux_rows(hierarchy.levels[l], hierarchy.levels[l - 1], r, tangential,
                               normal) for l in range(1, hierarchy.n_levels)]


def table_jobs(hierarchy: Hierarchy, sides, tangential: bool, normal: bool) -> list:
    """The host jobs (function, arguments) of a flow's tables on ``hierarchy``: the three
    components' face tables, then the refluxing rows (`AMRFlow.reflux_tangential`, …)."""
    return ([(_face_tables, (hierarchy, c, tuple(sides))) for c in range(3)]
            + [(flux_tables, (hierarchy, bool(tangential), bool(normal)))])


class AMRFlow:
    """Projection solver on ``hierarchy`` (periodic). density: kg/m³; viscosity: Pa s;
    tolerance: the composite Poisson solve's relative residual, or, with ``velocity_scale``
    U (m/s), the uniform solver's criterion: rms(h_f ∇·u) ≤ tolerance · U. reuse: the flow
    of a hierarchy with the same level 0 (a regrid, `tifish.amr.regrid`), whose level-0
    solver parts and side faces are taken over."""

    def __init__(self, hierarchy: Hierarchy, dtype, density: float, viscosity: float,
                 tolerance: float = 1e-10, velocity_scale: float | None = None,
                 boundary: Boundary | None = None, reuse: "AMRFlow | None" = None):
        self.boundary = boundary or Boundary.periodic()
        if tuple(self.boundary.periodic_axes()) != tuple(hierarchy.periodic):
            raise ValueError("the boundary's periodic axes differ from the hierarchy's")
        inflow = np.asarray(self.boundary.inflow_velocity, dtype=float)
        sides = self.boundary.codes()
        for a in range(3):
            if INFLOW in sides[2 * a:2 * a + 2] and np.any(np.delete(inflow, a) != 0):
                raise NotImplementedError("an inflow with tangential velocity on the "
                                          "refined solver")
        self.hier = hierarchy
        self.dtype = dtype
        self.density = float(density)
        self.nu = float(viscosity) / self.density
        self.tolerance = float(tolerance)
        self.velocity_scale = velocity_scale
        # the host tables on worker threads (`host_pool`) while the Poisson solver builds
        *faces, fluxes = [host_pool.submit(fn, *args) for fn, args in
                          table_jobs(hierarchy, sides, self.reflux_tangential,
                                     self.reflux_normal)]
        pre, post = self.projection_sweeps
        self.poisson = CompositePoisson(hierarchy, dtype, pre=pre, post=post,
                                        reuse=reuse.poisson if reuse is not None else None)
        self.levels = [LevelFlow(lay, dtype) for lay in hierarchy.levels]
        for c, job in enumerate(faces):
            for lf, (table, own, restrict) in zip(self.levels, job.result()):
                lf.ghosts[c] = device.DeviceGhosts(table, dtype)
                lf.own[c] = device.DeviceGhosts(own, dtype)
                if restrict is not None:
                    lf.restrict[c] = tuple(device.index_array(a) for a in restrict)
        # the refluxing rows belong to the hierarchy: built with it, not in the first step
        self._flux_rows = self._upload_flux_rows(fluxes.result())
        self.sides = (reuse.sides if reuse is not None
                      else SideFaces(hierarchy.levels[0], sides, inflow, dtype))
        self.conv_speed = FlowSolver._convective_speed(self)
        self.p = self.poisson.new_vector()
        self.psi = self.poisson.new_vector()
        self.div = self.poisson.new_vector()
        self.slot = 0
        self.time = 0.0
        self.step_count = 0
        self.dt_prev: float | None = None
        self.forcings: list = []
        self.monitor = None              # as FlowSolver.monitor
        self.synchronised = False        # ghosts and covered faces match the own faces
        # p's ghosts and covered cells are those of a synchronised field: each step's
        # p += ρ ψ / dt adds a synchronised ψ to them (linear fills), so only new arrays (a
        # regrid's, a restore's of an unsynchronised p) are synchronised in the step
        self.pressure_synchronised = False
        self.last_iterations = 0
        self.profile = False             # time the phases (with a sync around each)
        self.timings: dict = defaultdict(float)

    @contextmanager
    def _phase(self, name: str):
        if not self.profile:
            yield
            return
        ti.sync()
        t = time.perf_counter()
        yield
        ti.sync()
        self.timings[name] += time.perf_counter() - t

    # --- the time step ---------------------------------------------------------------
    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds: predict, force, project, correct."""
        if self.monitor is not None:
            self.monitor.before(self)
        self.predict(dt)
        if self.monitor is not None:
            self.monitor.after_predict(self)
        with self._phase("forcing"):
            for forcing in self.forcings:
                forcing.apply(self, dt)
        self.sides.apply(self.levels[0].u)
        if self.monitor is not None:
            self.monitor.after_forcing(self)
        self.project(dt)
        if self.monitor is not None:
            self.monitor.after(self)
        self.time += dt
        self.step_count += 1
        self.dt_prev = dt

    def predict(self, dt: float) -> None:
        """u ← u* on every level (AB2 convection-diffusion, lagged pressure gradient)."""
        with self._phase("ghosts"):
            self.ensure_synchronised()       # the last projection left it so, as a rule
            if not self.pressure_synchronised:
                self.poisson.synchronise(self.p)
                self.pressure_synchronised = True
        first = self.dt_prev is None
        ratio = 0.0 if first else dt / self.dt_prev
        new = 1 - self.slot
        with self._phase("momentum"):
            self._momentum(dt, ratio, new)
            self.synchronised = False
        self.slot = new

    #: Gauss-Seidel sweeps (before, after) per level of the projection's V-cycles. The time
    #: step's solve is warm-started and stops at an absolute divergence tolerance, so it
    #: takes one cycle either way: V(1,1) needed 1.002 cycles per step on amr-sphere (full)
    #: against V(2,2)'s 1.000, at 68 against 74 ms per step (medians of 96 alternated
    #: steps), C_d the same to 2e-7. A standalone solver (amr-poisson) keeps V(2,2)
    projection_sweeps = (1, 1)
    #: refluxing at coarse-fine boundaries (`tifish.amr.momentum_flux`): the tangential
    #: components' coarse fluxes from the fine ones; the normal component's extended fine
    #: CVs make the slab case exactly conservative but put an O(h) error on the boundary
    #: faces (amr-tgv's error × 19), so they are off
    reflux_tangential = True
    reflux_normal = False
    _flux_rows = None

    def _momentum(self, dt: float, ratio: float, new: int) -> None:
        self._check_flux_rows()
        self._replay(("momentum", new, self._flux_rows[0]), partial(FS.momentum_rhs, new=new))
        self.sides.outflow_update(self.levels[0].u, self.conv_speed * dt / self.hier.levels[0].h)
        gp = {f"gp{l}": dt / (self.density * lay.h) for l, lay in enumerate(self.hier.levels)}
        self._replay(("ab2", new), partial(FS.ab2_update, new=new),
                     a_new=dt * (1.0 + 0.5 * ratio), a_old=dt * 0.5 * ratio, **gp)
        self.sides.apply(self.levels[0].u, balance=False)

    def _replay(self, key, body, **scalars) -> None:
        """``body(self, launch, **scalars)`` (a `tifish.amr.flow_sequences` function),
        replayed from a graph recorded once per ``key`` (``scalars``: its inputs) unless
        `CompositePoisson.replay` is off."""
        if not self.poisson.replay:
            body(self, direct, **scalars)
            return
        replayed(self.__dict__.setdefault("_graphs", {}), key, body, self, scalars)

    def _flux_key(self) -> tuple:
        return (tuple(id(lay) for lay in self.hier.levels), self.reflux_tangential,
                self.reflux_normal)

    def _upload_flux_rows(self, rows) -> tuple:
        return self._flux_key(), [[device.DeviceFluxRows(t, self.dtype) for t in groups]
                                  for groups in rows]

    def _check_flux_rows(self) -> None:
        """The refluxing rows for the current switches (rebuilt if a switch changed)."""
        if self._flux_rows is None or self._flux_rows[0] != self._flux_key():
            self._flux_rows = self._upload_flux_rows(flux_tables(
                self.hier, self.reflux_tangential, self.reflux_normal))

    def project(self, dt: float | None) -> None:
        """Make the composite velocity divergence free; with ``dt``, p += ρ ψ / dt."""
        with self._phase("ghosts"):
            # the divergence reads only own faces: the restriction and the own faces' second
            # copies (the forcing writes one), not the ghosts (the closing one fills those)
            self._replay("synchronise own", FS.synchronise_own_faces)
        with self._phase("divergence"):
            self._replay("divergence", partial(FS.divergence, out=self.div))
        with self._phase("solve"):
            rtol, atol = self.tolerance, 0.0
            if dt is None:   # initial conditions: to the precision's floor
                rtol = min(rtol, 1e-6 if self.dtype == ti.f32 else 1e-13)
            if self.velocity_scale is not None and dt is not None:
                rtol = 0.0
                atol = (self.tolerance * self.velocity_scale / self.hier.finest.h
                        * math.sqrt(self.poisson.volume))
            # at least one cycle per step, as the uniform solver: a warm start that already
            # meets a loose tolerance in the mean leaves the divergence near the body
            self.last_residual = self.poisson.solve_fac(self.div, self.psi, rtol=rtol,
                                                        atol=atol, max_cycles=60,
                                                        min_cycles=int(dt is not None))
        self.last_iterations = self.poisson.last_iterations
        self._replay("correct", FS.correct)
        if dt is not None:
            # whole arrays: p's ghosts stay those of a synchronised field (ψ ends synchronised)
            self._replay("pressure", FS.pressure_update, c=self.density / dt)
        else:
            for x in self.psi:
                x.fill(0)
        with self._phase("ghosts"):
            self.synchronise_velocity()

    # --- composite-grid operations -----------------------------------------------------
    def ensure_synchronised(self) -> None:
        """`synchronise_velocity` unless nothing changed the faces since the last one (a
        step's projection ends with one; whoever writes the face arrays directly sets
        ``synchronised = False``)."""
        if not self.synchronised:
            self.synchronise_velocity()

    def synchronise_velocity(self) -> None:
        """Coarse faces under finer levels ← the mean of their fine faces (finest first),
        then every level's ghost and duplicate faces (coarsest first)."""
        self._replay("synchronise", FS.synchronise_velocity)
        self.synchronised = True

    def divergence(self, out: list) -> None:
        """out = ∇·u on every level's interior cells (after `synchronise_velocity`, the
        composite divergence: coarse cells beside finer ones see the fine fluxes)."""
        self.synchronise_velocity()
        self._divergence(out)

    def _divergence(self, out: list) -> None:
        FS.divergence(self, direct, out)

    def max_divergence(self) -> float:
        """max |∇·u| (1/s) over the composite grid's cells."""
        self.divergence(self.div)
        P = self.poisson
        for l, (lay, o) in enumerate(zip(self.hier.levels, self.div)):
            KF.block_max_abs(o, P.masks[l], P._sums, lay.n_blocks, lay.block, lay.n,
                             lay.ghost, P.sums_base(l))
        return P.sums_max()

    def max_speed_sum(self) -> float:
        """max over every level's cells of Σ_a max(|u_a| on the cell's two a-faces), m/s."""
        P = self.poisson
        for l, (lf, lay) in enumerate(zip(self.levels, self.hier.levels)):
            KF.block_speed_sum(*lf.u, P._sums, lf.lay, lay.n_blocks, lay.block, lay.ghost,
                               P.sums_base(l))
        return P.sums_max()

    def cfl_dt(self, cfl: float = 0.3) -> float:
        """Largest stable step (s) at Courant number ``cfl`` on the finest cells
        (`tifish.flow.cfl.stable_dt`)."""
        return stable_dt(self.max_speed_sum(), self.hier.finest.h, self.nu, cfl)

    # --- NumPy access ------------------------------------------------------------------
    def own_faces(self, l: int, c: int) -> tuple[np.ndarray, np.ndarray]:
        """(flat indices, positions (m, 3)) of the lower faces of level l's interior cells
        (component c): each face of the level once, the top sides of the level aside."""
        lay = self.hier.levels[l]
        _, G = lay.interior_cells()
        slot = np.repeat(np.arange(lay.n_blocks), lay.block ** 3)
        loc = G - lay.blocks[slot] * lay.block + lay.ghost
        pos = self.hier.origin + (G + 0.5) * lay.h
        pos[:, c] -= 0.5 * lay.h
        return face_flat(lay, slot, loc, c), pos

    def set_velocity(self, fn) -> None:
        """Face velocities from ``fn(points (m, 3), c, h) -> (m,)`` (m/s) on every level: the
        mean velocity over each face of edge h centred at the points (a finite-volume field:
        exact face means of a solenoidal field have zero divergence in every cell, composite
        ones included)."""
        np_t = np.float32 if self.dtype == ti.f32 else np.float64
        for l, lf in enumerate(self.levels):
            lay = lf.layout
            for c in range(3):
                d = face_dims(lay, c)
                loc = np.stack(np.meshgrid(*[np.arange(k) for k in d], indexing="ij"),
                               -1).reshape(-1, 3)
                arr = np.zeros(face_size(lay, c))
                for s in range(lay.n_blocks):
                    F = lay.blocks[s] * lay.block + loc - lay.ghost
                    pos = self.hier.origin + (F + 0.5) * lay.h
                    pos[:, c] -= 0.5 * lay.h
                    arr[face_flat(lay, s, loc, c)] = fn(pos, c, lay.h)
                lf.u[c].from_numpy(arr.astype(np_t))
        self.sides.outflow_update(self.levels[0].u, 0.0)   # outflow faces keep their values
        self.sides.apply(self.levels[0].u)
        self.synchronise_velocity()

    def velocity_error(self, fn) -> tuple[float, float]:
        """(√Σ |u - fn|² h³, √Σ |fn|² h³) over the composite grid's cell faces (fn as in
        `set_velocity`)."""
        num = den = 0.0
        r = self.hier.refine_ratio
        for l, lf in enumerate(self.levels):
            lay = lf.layout
            _, G = lay.interior_cells()
            valid = np.ones(len(G), dtype=bool)
            if l + 1 < self.hier.n_levels:
                valid = ~self.hier.levels[l + 1].covers(G * r)
            for c in range(3):
                flat, pos = self.own_faces(l, c)
                got = lf.u[c].to_numpy().astype(np.float64)[flat][valid]
                want = fn(pos[valid], c, lay.h)
                num += float(np.sum((got - want) ** 2)) * lay.h ** 3
                den += float(np.sum(want ** 2)) * lay.h ** 3
        return math.sqrt(num), math.sqrt(den)
