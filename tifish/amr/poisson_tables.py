"""The composite Poisson solver's host tables (`tifish.amr.poisson`), as jobs for the worker
threads of `tifish.amr.host_pool`: NumPy only, no Taichi call."""
from __future__ import annotations

from functools import partial

import numpy as np

from tifish.amr.ghosts import build_ghost_table, pack, split_by_colour
from tifish.amr.hierarchy import Hierarchy
from tifish.amr.layout import LevelLayout
from tifish.amr.transfer import prolongation_table, reflux_table, restriction_table


def level_jobs(layout: LevelLayout, parent: LevelLayout | None,
               coarse: LevelLayout | None) -> dict:
    """The host tables of the multigrid level on ``layout`` as independent jobs (NumPy
    only: they run on worker threads, the finest level's split so that no one job holds up
    the rest). parent: the layout its coarse-fine ghosts read (None on the uniform chain);
    coarse: the next multigrid level's (None at the bottom), refluxed onto when it is the
    parent."""
    rg = round(parent.h / layout.h) if parent is not None else 1
    jobs = {"face": partial(face_ghosts, layout, parent, rg),
            # every other ghost; "all" = face + rest (the face rows are built once)
            "rest": partial(rest_ghosts, layout, parent, rg)}
    if coarse is not None:
        rc = round(coarse.h / layout.h)
        jobs["restrict"] = partial(restriction_table, layout, coarse, rc)
        jobs["prolong"] = partial(prolongation_table, layout, coarse, rc)
        if coarse is parent:
            jobs["reflux"] = partial(reflux_table, layout, parent, rg)
    return jobs


def face_ghosts(layout: LevelLayout, parent: LevelLayout | None, ratio: int) -> dict:
    """The face ghosts' rows packed for the device: all ("face") and by colour ("colours":
    even, odd; `split_by_colour`)."""
    face = build_ghost_table(layout, parent, ratio, "face")
    return {"face": pack(face), "colours": [pack(c) for c in split_by_colour(face, layout)]}


def rest_ghosts(layout: LevelLayout, parent: LevelLayout | None, ratio: int):
    """Every other ghost's rows packed for the device (`PackedGhosts`)."""
    return pack(build_ghost_table(layout, parent, ratio, "rest"))


def fresh_levels(hier: Hierarchy, reuse: bool) -> list[tuple[LevelLayout, int, str]]:
    """(layout, refinement level, kind) of the multigrid levels a solver on ``hier`` builds
    from the finest down: each refinement level ("amr") and, at ratio 4, the same blocks at
    twice the spacing ("half"); level 0 too unless it is reused (a regrid)."""
    r, lv = hier.refine_ratio, hier.levels
    out = []
    for l in range(hier.n_levels - 1, 0 if reuse else -1, -1):
        out.append((lv[l], l, "amr"))
        if l > 0 and r == 4:
            out.append((LevelLayout(2 * lv[l].h, tuple(c // 2 for c in lv[l].cells),
                                    lv[l].block // 2, 1, lv[l].blocks, hier.periodic),
                        l, "half"))
    return out


def regrid_jobs(hier: Hierarchy) -> list:
    """The host jobs (function, arguments) of a solver on ``hier`` that reuses level 0's:
    the composite tables, then every fresh level's (`level_jobs`), in the order
    `tifish.amr.poisson.CompositePoisson` submits them."""
    plan = fresh_levels(hier, reuse=True)
    below = [lay for lay, _, _ in plan[1:]] + [hier.levels[0]]
    jobs = [(composite_tables, (hier,))]
    for (lay, l, _), coarse in zip(plan, below):
        jobs += [(job, ()) for job in level_jobs(lay, hier.levels[l - 1], coarse).values()]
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
