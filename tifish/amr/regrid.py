"""Moving the flow onto a rebuilt hierarchy (same level 0, new finer levels).

`regrid` builds an `tifish.amr.flow.AMRFlow` on the new hierarchy and fills it level by
level, coarsest first, so each level's new blocks read their already rebuilt parent:

- face velocities: kept where the old level held the face, elsewhere the divergence-
  preserving prolongation of `tifish.amr.prolong` (the composite divergence is kept cell
  for cell, so no projection is needed after a regrid: `max_divergence` before and after
  agree to rounding, a test);
- the two Adams-Bashforth histories H: kept, or interpolated (no constraint), so the next
  step stays second order in time;
- pressure and the projection's ψ (the next solve's warm start): kept or interpolated;
- where a block goes away, the coarser level already holds the restriction of its faces
  (coarse faces under a finer level are the mean of the fine ones after every step), so
  nothing is lost: mass and the coarse fluxes are conserved.

The time, step count, previous dt, history slot and monitor carry over; forcings are the caller's to
hook onto the new flow (their patches change with the finest level).
"""
from __future__ import annotations

import numpy as np
import taichi as ti

from tifish.amr import device, host_pool
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.prolong import LevelTransfer


def _np(a) -> np.ndarray:
    return device.download(a).astype(np.float64, copy=False)


def _arrays(arrays) -> list[np.ndarray]:
    return [_np(a) for a in arrays]


def _put(dst, values: np.ndarray, dtype) -> None:
    device.upload(dst, values.astype(np.float32 if dtype == ti.f32 else np.float64,
                                     copy=False))


def same_level0(a: Hierarchy, b: Hierarchy) -> bool:
    la, lb = a.levels[0], b.levels[0]
    return (la.cells == lb.cells and la.h == lb.h and la.block == lb.block
            and np.array_equal(la.blocks, lb.blocks) and a.refine_ratio == b.refine_ratio
            and np.allclose(a.origin, b.origin) and a.periodic == b.periodic)


def _transfer_jobs(old: Hierarchy, new: Hierarchy) -> list:
    """The host jobs (function, arguments) of the level transfers, levels 1.. of ``new``."""
    return [(LevelTransfer, (new.levels[l - 1], new.levels[l],
                             old.levels[l] if l < old.n_levels else None, new.refine_ratio))
            for l in range(1, new.n_levels)]


def host_jobs(flow, hierarchy: Hierarchy) -> list:
    """Every host job (function, arguments) of ``regrid(flow, hierarchy)``: the transfers,
    the new flow's tables and its Poisson solver's."""
    from tifish.amr.flow import table_jobs
    from tifish.amr.poisson_tables import regrid_jobs

    return (_transfer_jobs(flow.hier, hierarchy)
            + table_jobs(hierarchy, flow.boundary.codes(), flow.reflux_tangential,
                         flow.reflux_normal)
            + regrid_jobs(hierarchy))


def prepare(flow, hierarchy: Hierarchy) -> None:
    """Start the host tables of a later ``regrid(flow, hierarchy)`` now, in the worker
    process, while ``flow`` steps on (`tifish.amr.host_pool.prepare`): that regrid then
    only uploads them. The jobs read the layouts alone, so the regrid's result is the same
    bit for bit."""
    for fn, args in host_jobs(flow, hierarchy):
        host_pool.prepare(fn, *args)


def regrid(flow, hierarchy: Hierarchy):
    """A new `AMRFlow` on ``hierarchy`` (its level 0, ratio and block size those of
    ``flow.hier``) carrying ``flow``'s state (module docstring)."""
    from tifish.amr.flow import AMRFlow

    if not same_level0(flow.hier, hierarchy):
        raise ValueError("a regrid keeps level 0, the ratio and the box")
    # the transfers' tables depend on the layouts alone: built on worker threads meanwhile
    moves = {l: host_pool.submit(fn, *args)
             for l, (fn, args) in enumerate(_transfer_jobs(flow.hier, hierarchy), 1)}
    new = AMRFlow(hierarchy, flow.dtype, flow.density, flow.density * flow.nu,
                  tolerance=flow.tolerance, velocity_scale=flow.velocity_scale,
                  boundary=flow.boundary, reuse=flow)
    flow.ensure_synchronised()
    dt = flow.dtype
    u = h0 = h1 = p = psi = None
    for l, lf in enumerate(new.levels):
        olf = flow.levels[l] if l < flow.hier.n_levels else None
        old_u = _arrays(olf.u) if olf else None
        old_h0 = _arrays(H[0] for H in olf.H) if olf else None
        old_h1 = _arrays(H[1] for H in olf.H) if olf else None
        old_p = _np(flow.p[l]) if olf else None
        old_psi = _np(flow.psi[l]) if olf else None
        if l == 0:          # the same layout: taken over whole
            u, h0, h1, p, psi = old_u, old_h0, old_h1, old_p, old_psi
        else:
            move = moves[l].result()
            u = move.velocity(u, old_u)
            h0 = move.velocity(h0, old_h0, solenoidal=False)
            h1 = move.velocity(h1, old_h1, solenoidal=False)
            p = move.cell_values(p, old_p)
            psi = move.cell_values(psi, old_psi)
        for c in range(3):
            _put(lf.u[c], u[c], dt)
            _put(lf.H[c][0], h0[c], dt)
            _put(lf.H[c][1], h1[c], dt)
        _put(new.p[l], p, dt)
        _put(new.psi[l], psi, dt)
    new.slot = flow.slot
    new.time = flow.time
    new.step_count = flow.step_count
    new.dt_prev = flow.dt_prev
    new.profile = flow.profile
    new.monitor = flow.monitor
    new.synchronised = False
    new.synchronise_velocity()
    return new
