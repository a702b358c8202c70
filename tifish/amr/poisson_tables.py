"""The composite Poisson solver's host tables (`tifish.amr.poisson`), as jobs for the worker
threads of `tifish.amr.host_pool`: NumPy only, no Taichi call."""
from __future__ import annotations

from functools import partial

import numpy as np

from tifish.amr.ghosts import build_ghost_table
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.transfer import prolongation_table, reflux_table, restriction_table


def level_jobs(m) -> dict:
    """Level m's host tables as independent jobs (NumPy only: they run on worker
    threads, the finest level's split so that no one job holds up the rest)."""
    gp = m.ghost_parent
    pl = gp.layout if gp else None
    rg = round(pl.h / m.layout.h) if gp else 1
    jobs = {"face": partial(build_ghost_table, m.layout, pl, rg, "face"),
            # every other ghost; "all" = face + rest (the face rows are built once)
            "rest": partial(build_ghost_table, m.layout, pl, rg, "rest")}
    if m.coarse is not None:
        rc = round(m.coarse.layout.h / m.layout.h)
        jobs["restrict"] = partial(restriction_table, m.layout, m.coarse.layout, rc)
        jobs["prolong"] = partial(prolongation_table, m.layout, m.coarse.layout, rc)
        if m.coarse is gp:
            jobs["reflux"] = partial(reflux_table, m.layout, gp.layout, rg)
    return jobs


def composite_tables(hier: Hierarchy) -> dict:
    """Valid-cell masks and, per finer level, the restriction and refluxing tables to
    the next coarser one (host)."""
    r = hier.refine_ratio
    masks, covered, reflux = [], [None], [None]
    for lay in hier.levels:
        mask = np.zeros(max(lay.size, 1))
        flat, _ = lay.interior_cells()
        mask[flat] = 1.0
        masks.append(mask)
    for l in range(1, hier.n_levels):
        fine, crs = hier.levels[l], hier.levels[l - 1]
        pflat, cflat = restriction_table(fine, crs, r)
        masks[l - 1][pflat] = 0.0
        covered.append((pflat, cflat))
        reflux.append(reflux_table(fine, crs, r))
    return {"masks": masks, "covered": covered, "reflux": reflux}
