"""The composite Poisson solver's launch sequences (`tifish.amr.poisson`), written against a
``launch(kernel, *args)`` callable so that they run at once (`tifish.amr.replay.direct`) or
are recorded and replayed as a compiled graph (`tifish.amr.replay.Launches`).

Each function is the same kernels in the same order either way; none branches on data, only
on the hierarchy (which tables are empty, whether the bottom is solved on the host).
"""
from __future__ import annotations

from tifish.kernels import amr as K


def fill(m, x, parent, kind: str, scale: float, launch) -> None:
    """MG level m's ghosts of x ("face" or "all"; parent entries scaled by ``scale``)."""
    t = m.ghosts_face if kind == "face" else m.ghosts_all
    if not t.empty:
        t.fill(x, parent, scale, launch)


def smooth(m, sweeps: int, scale: float, launch) -> None:
    """``sweeps`` red-black Gauss-Seidel sweeps on m's correction, each half sweep with its
    colour's ghost fill in the same launch."""
    parent = m.ghost_parent.e if m.ghost_parent else m.e
    nb, B, n, g = m.args()
    h2 = m.layout.h ** 2
    for _ in range(sweeps):
        for color in (0, 1):
            # a half sweep reads only the other colour's neighbours
            t = m.ghosts_colour[1 - color]
            launch(m.kernels.fill_and_smooth, m.e, parent, t.copy_rows, t.copy_src,
                   t.copy_weight, t.n_copy, t.rows, t.ptr, t.src, t.weight, t.n_rows, scale, m.rhs,
                   color, nb, B, n, g, h2)


def _levels(P):
    """(level, its MG level's kernels, (n_blocks, B, n, g)) per refinement level."""
    return [(l, P.levels[l].kernels, (lay.n_blocks, lay.block, lay.n, lay.ghost)) for l, lay in
            enumerate(P.hier.levels)]


def _sums(P, l: int) -> tuple:
    """The per-block sums' array and level l's first entry in it."""
    return P._sums, P.sums_base(l)


def dot(P, launch, x: list, y: list) -> None:
    """Per-block sums of x y over valid cells into ``P._sums`` (float64)."""
    for l, kern, args in _levels(P):
        sums, base = _sums(P, l)
        launch(kern.block_dot, x[l], y[l], P.masks[l], sums, *args, base)


def integral(P, launch, x: list) -> None:
    """Per-block sums of x over valid cells into ``P._sums``."""
    for l, kern, args in _levels(P):
        sums, base = _sums(P, l)
        launch(kern.block_sum, x[l], P.masks[l], sums, *args, base)


def add(P, launch, x: list, c) -> None:
    """x += c on every level's interior cells."""
    for l, kern, args in _levels(P):
        launch(kern.add_interior, x[l], c, *args)


def axpby(P, launch, x: list, y: list, out: list, a, b) -> None:
    """out = a x + b y on every level's interior cells."""
    for l, kern, args in _levels(P):
        launch(kern.axpby_interior, x[l], y[l], out[l], a, b, *args)


def synchronise(P, launch, x: list, kind: str = "face") -> None:
    """Covered cells ← mean of their children (finest first), then ghosts (coarsest first)."""
    for l in range(P.hier.n_levels - 1, 0, -1):
        pflat, cflat = P.covered_by[l]
        launch(K.restrict_mean, x[l], x[l - 1], pflat, cflat)
    for l in range(P.hier.n_levels):
        fill(P.levels[l], x[l], x[l - 1] if l else x[l], kind, 1.0, launch)


def apply(P, launch, x: list, out: list) -> None:
    """out = L x on the composite grid (x synchronised first)."""
    synchronise(P, launch, x)
    for l, lay in enumerate(P.hier.levels):
        launch(P.levels[l].kernels.laplacian, x[l], out[l], lay.n_blocks, lay.block, lay.n,
               lay.ghost, 1.0 / lay.h ** 2)
    for l in range(1, P.hier.n_levels):
        t = P.reflux_r[l]
        if t is not None:
            launch(K.reflux, x[l], x[l - 1], out[l - 1], t.start, t.coarse, t.covered,
                   t.fine, t.ghost, P.hier.levels[l].h, P.hier.levels[l - 1].h, 1.0)


def residual(P, launch, x: list, b: list, r: list) -> None:
    """r = b - L x, and each level's per-block sums of r² (``P._sums``)."""
    apply(P, launch, x, r)
    for l, lay in enumerate(P.hier.levels):
        sums, base = _sums(P, l)
        launch(P.levels[l].kernels.subtract_and_square, b[l], r[l], P.masks[l], sums,
               lay.n_blocks, lay.block, lay.n, lay.ghost, base)


def down(P, launch, r: list) -> None:
    """The V-cycle from r to the bottom (its Gauss-Seidel solve included)."""
    for l, (m, lay) in enumerate(zip(P.levels, P.hier.levels)):
        launch(m.kernels.axpby_interior, r[l], r[l], m.rhs, 1.0, 0.0, lay.n_blocks,
               lay.block, lay.n, lay.ghost)
    # the corrections' ghosts are filled before every read (colour fills before each half
    # sweep, the face fill before the residual, the full fill before prolongation), so
    # only the interiors start from zero
    for m in P.mg:
        launch(m.kernels.fill_interior, m.e, 0.0, *m.args())
    for m in P.mg[:-1]:
        smooth(m, P.pre, 0.0, launch)
        parent = m.ghost_parent.e if m.ghost_parent else m.e
        fill(m, m.e, parent, "face", 0.0, launch)
        nb, B, n, g = m.args()
        launch(m.kernels.residual, m.e, m.rhs, m.res, nb, B, n, g,
               1.0 / m.layout.h ** 2)
        pflat, cflat = m.restrict
        launch(K.restrict_mean, m.res, m.coarse.rhs, pflat, cflat)
        if m.reflux is not None:
            t = m.reflux
            launch(K.reflux, m.e, parent, m.coarse.rhs, t.start, t.coarse, t.covered,
                   t.fine, t.ghost, m.layout.h, m.ghost_parent.layout.h, -1.0)
    if P.direct_bottom is None:
        m = P.mg[-1]
        t = P.bottom_ghosts
        nb, B, n, g = m.args()
        launch(K.bottom_solve, m.e, m.rhs, t.rows, t.ptr, t.src, t.weight, P.bottom_sweeps,
               nb, B, n, g, m.layout.h ** 2)


def up(P, launch, z: list, add: bool = False) -> None:
    """The V-cycle from the bottom's solution up, its correction into z (``add``: onto z,
    a FAC cycle's x += V r without a pass that copies the correction out first)."""
    for m in reversed(P.mg[:-1]):
        c = m.coarse
        fill(c, c.e, c.ghost_parent.e if c.ghost_parent else c.e, "all", 1.0, launch)
        cf, pidx, w = m.prolong
        launch(K.prolong_add, c.e, m.e, cf, pidx, w)
        smooth(m, P.post, 1.0, launch)
    for l, (m, lay) in enumerate(zip(P.levels, P.hier.levels)):
        launch(m.kernels.axpby_interior, m.e, z[l] if add else m.e, z[l], 1.0,
               1.0 if add else 0.0, lay.n_blocks, lay.block, lay.n, lay.ghost)
