"""The refined flow's launch sequences (`tifish.amr.flow.AMRFlow`), written against a
``launch(kernel, *args)`` callable as the Poisson solver's are (`tifish.amr.sequences`): run
at once, or recorded and replayed as a compiled graph (`tifish.amr.replay`). Numbers that
change from step to step (dt) are arguments that a recording takes as `replay.Scalar`s."""
from __future__ import annotations

from tifish.kernels import amr as K
from tifish.kernels import amr_flow as KF


def _restrict(F, launch) -> None:
    for l in range(F.hier.n_levels - 1, 0, -1):
        fine, crs = F.levels[l], F.levels[l - 1]
        for c in range(3):
            pf, cf = fine.restrict[c]
            launch(K.restrict_mean, fine.u[c], crs.u[c], pf, cf)


def _fill(F, launch, tables: str) -> None:
    """Every level's face rows ``tables`` ("ghosts" or "own"), coarsest first."""
    for l, lf in enumerate(F.levels):
        for c in range(3):
            t = getattr(lf, tables)[c]
            if not t.empty:
                parent = F.levels[l - 1].u[c] if l else lf.u[c]
                t.fill(lf.u[c], parent, 1.0, launch)


def synchronise_velocity(F, launch) -> None:
    """Coarse faces under finer levels ← the mean of their fine faces (finest first), then
    every level's ghost and duplicate faces (coarsest first)."""
    _restrict(F, launch)
    _fill(F, launch, "ghosts")


def synchronise_own_faces(F, launch) -> None:
    """`synchronise_velocity` for kernels that read only own faces: the restriction, then
    only the rows that write own faces (`tifish.amr.face_ghosts.own_face_rows`)."""
    _restrict(F, launch)
    _fill(F, launch, "own")


def momentum_rhs(F, launch, new: int) -> None:
    """H[new] = -∇·(u u) + ν∇²u on every level's own faces, then the coarse fluxes at
    coarse-fine boundaries from the fine ones (``F._flux_rows``, `tifish.amr.momentum_flux`)."""
    for lf in F.levels:
        lay = lf.layout
        for c in range(3):
            launch(lf.kernels.MOMENTUM_RHS[c], lf.u[c], lf.u[(c + 1) % 3], lf.u[(c + 2) % 3],
                   lf.H[c][new], lf.lay, lay.n_blocks, lay.block, lay.ghost, 1.0 / lay.h, F.nu)
    for l, groups in enumerate(F._flux_rows[1], start=1):
        crs, fine = F.levels[l - 1], F.levels[l]
        for t in groups:
            H = (fine if t.on_fine else crs).H[t.c][new]
            launch(KF.momentum_reflux, H, crs.u[t.c], crs.u[t.a], fine.u[t.c], fine.u[t.a],
                   t.dst, t.ptr, t.level, t.idx, t.weight, 1.0 / crs.layout.h,
                   1.0 / fine.layout.h, F.nu)


def ab2_update(F, launch, new: int, a_new, a_old, **pressure) -> None:
    """u += a_new H[new] - a_old H[old] - g_p ∇p on every level's own faces; ``pressure``
    holds each level's g_p = dt / (ρ h) as ``gp{l}``."""
    for l, lf in enumerate(F.levels):
        lay = lf.layout
        for c in range(3):
            launch(lf.kernels.AB2_UPDATE[c], lf.u[c], lf.H[c][new], lf.H[c][1 - new], F.p[l],
                   lf.lay, lay.n_blocks, lay.block, lay.ghost, a_new, a_old, pressure[f"gp{l}"])


def correct(F, launch) -> None:
    """u -= ∇ψ on every level's own faces (ψ synchronised by the solve)."""
    for lf, psi in zip(F.levels, F.psi):
        lay = lf.layout
        for c in range(3):
            launch(lf.kernels.CORRECT[c], lf.u[c], psi, lf.lay, lay.n_blocks, lay.block, lay.ghost,
                   1.0 / lay.h)


def divergence(F, launch, out: list) -> None:
    """out = ∇·u on every level's interior cells."""
    for lf, o in zip(F.levels, out):
        lay = lf.layout
        launch(lf.kernels.divergence, *lf.u, o, lf.lay, lay.n_blocks, lay.block, lay.ghost,
               1.0 / lay.h)


def pressure_update(F, launch, c) -> None:
    """p += c ψ on every level's whole array (ghosts included: ψ is synchronised)."""
    for p, psi in zip(F.p, F.psi):
        launch(K.axpby, p, psi, p, 1.0, c)
