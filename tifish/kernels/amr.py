"""Kernels on block-pool levels (`tifish.amr.layout`): flat arrays of n_slots · n³ values.

Arrays are Taichi ndarrays, so each kernel compiles once per precision, however many levels
and pools there are (a field argument would compile one copy per field). Interior loops run
over ``ti.ndrange(n_blocks, B, B)`` rows with the k loop inside (a 4-D range costs three
integer divisions per cell to unpack: the 7-point operator measured 49 ns per cell so). The
block loops (`block_kernels`) exist twice: with the block sizes as runtime arguments (one
compile serves every layout) and, for the layouts of large blocks (`for_layout`), with them
as constants, which halves a smoothing sweep's cost for one more compile per layout. Index
tables come from `tifish.amr.ghosts` and `tifish.amr.transfer`.
"""
from types import SimpleNamespace

import taichi as ti

from tifish.kernels.threads import serial

nd = ti.types.ndarray()


@ti.func
def cell(s, i, j, k, n, g):
    """Flat index of interior cell (i, j, k) ∈ [0, B)³ of slot s."""
    return ((s * n + i + g) * n + j + g) * n + k + g


@ti.func
def nb_sum(x: ti.template(), idx, n):
    return x[idx - 1] + x[idx + 1] + x[idx - n] + x[idx + n] + x[idx - n * n] + x[idx + n * n]


@ti.func
def copy_rows(x: ti.template(), rows: ti.template(), src: ti.template(),
              weight: ti.template(), count):
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(count):
        x[rows[r]] = weight[r] * x[src[r]]


@ti.func
def fill_rows(x: ti.template(), parent: ti.template(), rows: ti.template(),
              ptr: ti.template(), src: ti.template(), weight: ti.template(), count,
              parent_scale):
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(count):
        acc = x[0] * 0.0
        for e in range(ptr[r], ptr[r + 1]):
            k = src[e]
            if k < 0:
                acc += weight[e] * parent[-1 - k] * parent_scale
            else:
                acc += weight[e] * x[k]
        x[rows[r]] = acc


@ti.func
def smooth_colour(x: ti.template(), rhs: ti.template(), color, nb, B, n, g, h2):
    half = B // 2
    ti.loop_config(serialize=ti.static(serial()))
    for s, i, j in ti.ndrange(nb, B, B):
        k0 = (i + j + color) & 1
        for kk in range(half):
            idx = cell(s, i, j, 2 * kk + k0, n, g)
            x[idx] = (nb_sum(x, idx, n) - h2 * rhs[idx]) * (1.0 / 6.0)


@ti.kernel
def ghost_copy(x: nd, rows: nd, src: nd, weight: nd):
    """x[rows[r]] = weight[r] · x[src[r]]: the ghost rows that copy one value of the level
    (neighbour blocks, periodic images, wall mirrors), most of them."""
    copy_rows(x, rows, src, weight, rows.shape[0])


@ti.kernel
def ghost_fill(x: nd, parent: nd, rows: nd, ptr: nd, src: nd, weight: nd,
               parent_scale: float):
    """x[rows[r]] = Σ_e weight[e] · (x[src[e]] if src[e] ≥ 0 else parent[-1 - src[e]] ·
    parent_scale) over the entries e of row r (CSR ``ptr``; one index per entry, the
    parent's coded negative, so a fill reads a quarter fewer bytes than with a flag)."""
    fill_rows(x, parent, rows, ptr, src, weight, rows.shape[0], parent_scale)


@ti.kernel
def fill_ghosts(x: nd, parent: nd, copy_to: nd, copy_src: nd, copy_weight: nd,
                n_copy: ti.i32, rows: nd, ptr: nd, src: nd, weight: nd, n_rows: ti.i32,
                parent_scale: float):
    """`ghost_copy` (n_copy rows) then `ghost_fill` (n_rows) in one launch."""
    copy_rows(x, copy_to, copy_src, copy_weight, n_copy)
    fill_rows(x, parent, rows, ptr, src, weight, n_rows, parent_scale)


@ti.kernel
def reflux(x: nd, xp: nd, out: nd, start: nd, coarse: nd, covered: nd, fine: nd, ghost: nd,
           h: float, H: float, scale: float):
    """out[c] += scale · (mean fine outward flux - coarse flux) / H at every coarse-fine face
    (x: the fine level's array, ghosts filled; xp, out: the parent's). One pass per
    direction, so each coarse cell is written once per pass."""
    rr = fine.shape[1]
    for d in ti.static(range(6)):
        ti.loop_config(serialize=ti.static(serial()))
        for f in range(start[d], start[d + 1]):
            acc = x[0] * 0.0
            for q in range(rr):
                acc += x[fine[f, q]] - x[ghost[f, q]]
            fine_flux = acc / (rr * h)
            crs_flux = (xp[covered[f]] - xp[coarse[f]]) / H
            out[coarse[f]] += scale * (fine_flux - crs_flux) / H


@ti.kernel
def restrict_mean(child: nd, parent: nd, pflat: nd, cflat: nd):
    """parent[pflat[m]] = mean of child[cflat[m, :]]."""
    nq = cflat.shape[1]
    ti.loop_config(serialize=ti.static(serial()))
    for m in range(pflat.shape[0]):
        acc = child[0] * 0.0
        for q in range(nq):
            acc += child[cflat[m, q]]
        parent[pflat[m]] = acc / nq


@ti.kernel
def prolong_add(parent: nd, child: nd, cflat: nd, pidx: nd, weight: nd):
    """child[cflat[m]] += Σ_q weight[m, q] · parent[pidx[m, q]]."""
    ti.loop_config(serialize=ti.static(serial()))
    for m in range(cflat.shape[0]):
        acc = child[0] * 0.0
        for q in range(8):
            acc += weight[m, q] * parent[pidx[m, q]]
        child[cflat[m]] += acc


@ti.kernel
def axpby(x: nd, y: nd, out: nd, a: float, b: float):
    """out = a x + b y (whole arrays)."""
    ti.loop_config(serialize=ti.static(serial()))
    for m in range(out.shape[0]):
        out[m] = a * x[m] + b * y[m]


@ti.kernel
def bottom_solve(x: nd, rhs: nd, rows: nd, ptr: nd, src: nd, weight: nd, sweeps: ti.i32,
                 nb: ti.i32, B: ti.i32, n: ti.i32, g: ti.i32, h2: float):
    """``sweeps`` lexicographic Gauss-Seidel sweeps of ∇²x = rhs on a small uniform level
    (ghost rows refreshed before each sweep; no parent entries), in one serial launch."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        for it in range(sweeps):
            for r in range(rows.shape[0]):
                acc = x[0] * 0.0
                for e in range(ptr[r], ptr[r + 1]):
                    acc += weight[e] * x[src[e]]
                x[rows[r]] = acc
            for s, i, j, k in ti.ndrange(nb, B, B, B):
                idx = cell(s, i, j, k, n, g)
                x[idx] = (nb_sum(x, idx, n) - h2 * rhs[idx]) * (1.0 / 6.0)


def block_kernels(spec: tuple[int, int, int] | None = None) -> SimpleNamespace:
    """The kernels that loop over a level's blocks, compiled for ``spec`` = (B, n, g) as
    constants (None: the runtime arguments). They take the same arguments either way; with
    constants a red-black half sweep on 8³ blocks costs 5.6 against 11.4 ns per cell here
    (the strides fold into the addresses), so `for_layout` gives large blocks their own."""

    @ti.func
    def dims(B, n, g):
        Bq, nq, gq = B, n, g
        if ti.static(bool(spec)):
            Bq, nq, gq = spec
        return Bq, nq, gq

    @ti.kernel
    def fill_and_smooth(x: nd, parent: nd, copy_to: nd, copy_src: nd, copy_weight: nd,
                        n_copy: ti.i32, rows: nd, ptr: nd, src: nd, weight: nd, n_rows: ti.i32,
                        parent_scale: float, rhs: nd, color: ti.i32, nb: ti.i32, B_: ti.i32,
                        n_: ti.i32, g_: ti.i32, h2: float):
        """`ghost_copy` (n_copy rows), `ghost_fill` (n_rows) and a `smooth` half sweep in one
        launch (its loops run in order): the V-cycle's half sweeps cost three launches each
        otherwise, and on levels of a few thousand cells the launches are most of the time."""
        B, n, g = dims(B_, n_, g_)
        copy_rows(x, copy_to, copy_src, copy_weight, n_copy)
        fill_rows(x, parent, rows, ptr, src, weight, n_rows, parent_scale)
        smooth_colour(x, rhs, color, nb, B, n, g, h2)

    @ti.kernel
    def laplacian(x: nd, out: nd, nb: ti.i32, B_: ti.i32, n_: ti.i32, g_: ti.i32, inv_h2: float):
        """out = ∇²x (7 points) on the interior cells (ghosts filled)."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s, i, j in ti.ndrange(nb, B, B):
            for k in range(B):
                idx = cell(s, i, j, k, n, g)
                out[idx] = (nb_sum(x, idx, n) - 6.0 * x[idx]) * inv_h2

    @ti.kernel
    def residual(x: nd, rhs: nd, out: nd, nb: ti.i32, B_: ti.i32, n_: ti.i32, g_: ti.i32,
                 inv_h2: float):
        """out = rhs - ∇²x on the interior cells."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s, i, j in ti.ndrange(nb, B, B):
            for k in range(B):
                idx = cell(s, i, j, k, n, g)
                out[idx] = rhs[idx] - (nb_sum(x, idx, n) - 6.0 * x[idx]) * inv_h2

    @ti.kernel
    def axpby_interior(x: nd, y: nd, out: nd, a: float, b: float, nb: ti.i32, B_: ti.i32,
                       n_: ti.i32, g_: ti.i32):
        """out = a x + b y on the interior cells (a level array is 3.4 times its interior at
        B = 8 with two ghost layers: the solver's vectors need their ghosts only after a fill)."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s, i, j in ti.ndrange(nb, B, B):
            for k in range(B):
                idx = cell(s, i, j, k, n, g)
                out[idx] = a * x[idx] + b * y[idx]

    @ti.kernel
    def block_dot(x: nd, y: nd, mask: nd, partial: nd, nb: ti.i32, B_: ti.i32, n_: ti.i32,
                  g_: ti.i32, base: ti.i32):
        """partial[base + s] = Σ mask · x · y over the interior of block s (float64; one block
        per thread and no atomics, so every backend sums the same way; ``base``: the level's
        first entry, so that every level's sums come back in one download)."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s in range(nb):
            acc = ti.cast(0.0, ti.f64)
            for i in range(B):
                for j in range(B):
                    for k in range(B):
                        idx = cell(s, i, j, k, n, g)
                        acc += ti.cast(mask[idx], ti.f64) * ti.cast(x[idx], ti.f64) \
                            * ti.cast(y[idx], ti.f64)
            partial[base + s] = acc

    @ti.kernel
    def subtract_and_square(b: nd, r: nd, mask: nd, partial: nd, nb: ti.i32, B_: ti.i32,
                            n_: ti.i32, g_: ti.i32, base: ti.i32):
        """r = b - r on the interior cells and partial[base + s] = Σ mask · r² over block s:
        a residual's last two passes (`axpby_interior`, `block_dot`) in one, the same values."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s in range(nb):
            acc = ti.cast(0.0, ti.f64)
            for i in range(B):
                for j in range(B):
                    for k in range(B):
                        idx = cell(s, i, j, k, n, g)
                        v = b[idx] - r[idx]
                        r[idx] = v
                        acc += ti.cast(mask[idx], ti.f64) * ti.cast(v, ti.f64) * ti.cast(v, ti.f64)
            partial[base + s] = acc

    @ti.kernel
    def block_sum(x: nd, mask: nd, partial: nd, nb: ti.i32, B_: ti.i32, n_: ti.i32, g_: ti.i32,
                  base: ti.i32):
        """partial[base + s] = Σ mask · x over the interior of block s (float64)."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s in range(nb):
            acc = ti.cast(0.0, ti.f64)
            for i in range(B):
                for j in range(B):
                    for k in range(B):
                        idx = cell(s, i, j, k, n, g)
                        acc += ti.cast(mask[idx], ti.f64) * ti.cast(x[idx], ti.f64)
            partial[base + s] = acc

    @ti.kernel
    def fill_interior(x: nd, c: float, nb: ti.i32, B_: ti.i32, n_: ti.i32, g_: ti.i32):
        """x = c on every interior cell (ghosts untouched)."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s, i, j in ti.ndrange(nb, B, B):
            for k in range(B):
                x[cell(s, i, j, k, n, g)] = c

    @ti.kernel
    def add_interior(x: nd, c: float, nb: ti.i32, B_: ti.i32, n_: ti.i32, g_: ti.i32):
        """x += c on every interior cell."""
        B, n, g = dims(B_, n_, g_)
        ti.loop_config(serialize=ti.static(serial()))
        for s, i, j in ti.ndrange(nb, B, B):
            for k in range(B):
                x[cell(s, i, j, k, n, g)] += c

    return SimpleNamespace(**{k: v for k, v in locals().items() if k in _BLOCK_KERNELS})


_BLOCK_KERNELS = ("fill_and_smooth", "laplacian", "residual", "axpby_interior", "block_dot",
                  "subtract_and_square", "block_sum", "fill_interior", "add_interior")
#: the generic set, also as module names (``K.laplacian``) for callers without a layout
GENERIC = block_kernels(None)
(fill_and_smooth, laplacian, residual, axpby_interior, block_dot, subtract_and_square, block_sum,
 fill_interior, add_interior) = (getattr(GENERIC, k) for k in _BLOCK_KERNELS)
_specialised: dict = {}

#: Blocks of at least this many cells a side get kernels with their sizes as constants: the
#: refined levels (8³, 16³) and level 0, where the time goes; the multigrid's coarse levels
#: (4³, 2³ blocks) keep the generic ones, so that a cold start compiles one extra set
SPECIALISE_FROM = 8


def per_layout(cache: dict, layout, key, build, generic) -> SimpleNamespace:
    """``generic`` for a layout of blocks under `SPECIALISE_FROM` a side, else ``build(key)``,
    compiled once per key (kept in ``cache``)."""
    if layout.block < SPECIALISE_FROM:
        return generic
    if key not in cache:
        cache[key] = build(key)
    return cache[key]


def for_layout(layout) -> SimpleNamespace:
    """The block kernels for a `tifish.amr.layout.LevelLayout` (its block, n and ghost)."""
    key = (int(layout.block), int(layout.n), int(layout.ghost))
    return per_layout(_specialised, layout, key, block_kernels, GENERIC)
