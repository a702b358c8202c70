"""Cell-centred multigrid kernels for A x = b, A the 7-point Laplacian × h² (A x = Σ_nb (x_nb - x)).

Per axis the condition is periodic or homogeneous Neumann (the missing neighbour is dropped),
given as bit flags ``per`` (bit a set: axis a periodic), a compile-time template argument.
Equations are scaled by h² on every level, so the operator has no h: the coarse right-hand
side is 4 × (mean of the 8 children's residuals) = ½ Σ children.

Why fields (compile-time shapes), although Taichi then compiles each kernel once per level and
per solver (every distinct field is its own instance): the same kernels on ndarrays (run-time
shapes, one instance per precision) measured a V-cycle of 24.6 instead of 13.2 ns/cell of CPU
time at 128³ float32 (26 -> 45 at 32³; the bench box's step 49 -> 67 ns/cell), and their
results differed in the last bit (LLVM's fast-math reassociation follows the known shapes).
"""

import taichi as ti

from tifish.kernels.threads import LIGHT, one_thread


@ti.func
def nb_sum(x: ti.template(), per: ti.template(), safe: ti.template(), i, j, k):
    """(Σ of the neighbours of (i, j, k), their count) under the per-axis conditions."""
    s = x[i, j, k] * 0.0
    cnt = 0
    I = ti.Vector([i, j, k])
    for a in ti.static(range(3)):
        n = ti.static(x.shape[a])
        if ti.static(n > 1 or (per >> a) & 1 == 0):
            e = ti.static([1 if d == a else 0 for d in range(3)])
            if ti.static(not safe):
                s += x[I - ti.Vector(e)] + x[I + ti.Vector(e)]
                cnt += 2
            elif ti.static((per >> a) & 1):
                m = I[a] - 1
                p = I[a] + 1
                if m < 0:
                    m += n
                if p >= n:
                    p -= n
                Jm = I
                Jm[a] = m
                Jp = I
                Jp[a] = p
                s += x[Jm] + x[Jp]
                cnt += 2
            else:
                if I[a] > 0:
                    Jm = I
                    Jm[a] = I[a] - 1
                    s += x[Jm]
                    cnt += 1
                if I[a] < n - 1:
                    Jp = I
                    Jp[a] = I[a] + 1
                    s += x[Jp]
                    cnt += 1
    return s, cnt


@ti.func
def apply_at(x: ti.template(), per: ti.template(), safe: ti.template(), i, j, k):
    """(A x)(i, j, k); ``safe``: (i, j, k) may touch a side."""
    s, cnt = nb_sum(x, per, safe, i, j, k)
    return s - cnt * x[i, j, k]


@ti.func
def row_split(n: ti.template()):
    """k ranges [0, 1) guarded, [1, n-1) direct, [n-1, n) guarded (degenerate for n < 3)."""
    a = ti.static(min(1, n))
    b = ti.static(max(a, n - 1))
    return a, b


@ti.func
def gs_update(x: ti.template(), b: ti.template(), per: ti.template(), shift, i, j, k):
    """Gauss-Seidel update of a cell that may touch a side (neighbour count varies)."""
    s, cnt = nb_sum(x, per, True, i, j, k)
    if cnt > 0:
        x[i, j, k] = (s - b[i, j, k] + shift) / cnt


@ti.func
def _smooth(x: ti.template(), b: ti.template(), color, per: ti.template(), shift,
            serial: ti.template()):
    """One red-black Gauss-Seidel half sweep on A x = b - shift: cells with
    (i+j+k) % 2 == color. (shift: the mean of b on a singular problem, else 0.)

    Speed: interior rows run a branch-free loop over their cells of this colour (stride 2 in
    k, multiply by 1/6); only the first and last cell of a row and the rows on the sides take
    the guarded path (about 7 % faster than testing every cell, measured A/B at 128³ float32)."""
    nx, ny, nz = ti.static(x.shape[0], x.shape[1], x.shape[2])
    sixth = 1.0 / 6.0
    ti.loop_config(serialize=ti.static(serial or one_thread(nx * ny * nz // 2, LIGHT)))
    for i in range(nx):
        for j in range(ny):
            par = (i + j + color) & 1
            if (i >= 1) & (i <= nx - 2) & (j >= 1) & (j <= ny - 2) & (nz >= 3):
                if par == 0:
                    gs_update(x, b, per, shift, i, j, 0)
                # cells k = start + 2m with 1 <= k <= nz - 2
                start = 2 - par
                if par == 1:
                    start = 1
                count = (nz - 2 - start) // 2 + 1
                for m in range(count):
                    k = start + 2 * m
                    s, cnt = nb_sum(x, per, False, i, j, k)
                    x[i, j, k] = (s - b[i, j, k] + shift) * sixth
                if (nz - 1 - par) % 2 == 0:
                    gs_update(x, b, per, shift, i, j, nz - 1)
            else:
                for kk in range((nz + 1) // 2):
                    k = 2 * kk + par
                    if k < nz:
                        gs_update(x, b, per, shift, i, j, k)


@ti.func
def _restrict(x: ti.template(), b: ti.template(), bc: ti.template(), xc: ti.template(),
              per: ti.template(), shift, serial: ti.template()):
    """bc = ½ Σ over the 8 children of (b - shift - A x); xc = 0 (the coarse initial guess)."""
    nx, ny, nz = ti.static(x.shape[0], x.shape[1], x.shape[2])
    ti.loop_config(serialize=ti.static(serial or one_thread(nx * ny * nz, 2 * LIGHT)))
    for I in range(bc.shape[0]):
        for J in range(bc.shape[1]):
            for K in range(bc.shape[2]):
                acc = b[0, 0, 0] * 0.0
                inner = (I >= 1) & (I <= bc.shape[0] - 2) & (J >= 1) \
                    & (J <= bc.shape[1] - 2) & (K >= 1) & (K <= bc.shape[2] - 2)
                if inner:
                    for d in ti.static(ti.grouped(ti.ndrange(2, 2, 2))):
                        acc += b[2 * I + d[0], 2 * J + d[1], 2 * K + d[2]] - apply_at(
                            x, per, False, 2 * I + d[0], 2 * J + d[1], 2 * K + d[2])
                else:
                    # a loop over the children in the same order (d[0] slowest), not a
                    # static one: eight inlined copies of the guarded stencil took about 6 s
                    # to compile, per level (measured cold, alone, 2-4 s as a loop); the
                    # coarse cells on the sides are few
                    for d in range(8):
                        i = 2 * I + (d >> 2)
                        j = 2 * J + ((d >> 1) & 1)
                        k = 2 * K + (d & 1)
                        acc += b[i, j, k] - apply_at(x, per, True, i, j, k)
                bc[I, J, K] = 0.5 * acc - 4.0 * shift
                xc[I, J, K] = 0.0


@ti.func
def coarse_nb(n: ti.template(), periodic: ti.template(), m):
    """Coarse index m (one past either end at most) wrapped when periodic, clamped otherwise
    (Neumann: the mirror image of a boundary cell is the cell itself)."""
    out = m
    if ti.static(periodic):
        out = ti.select(m < 0, m + n, ti.select(m >= n, m - n, m))
    else:
        out = ti.max(0, ti.min(n - 1, m))
    return out


@ti.func
def _prolong(xc: ti.template(), x: ti.template(), per: ti.template(), serial: ti.template()):
    """x += trilinear interpolation of the coarse correction (cell-centred weights ¾, ¼).

    Per fine row (i, j) the four coarse columns it draws on are summed into one plane value
    per coarse K, q(K) = 9 xc[I0,J0,K] + 3 (xc[I1,J0,K] + xc[I0,J1,K]) + xc[I1,J1,K]; the fine
    pair k = 2K, 2K+1 is then (3 q(K) + q(K∓1)) / 64. A window of three q slides along K, so
    each coarse value is read once per row (about twice as fast as 8 reads per fine cell)."""
    cx, cy, cz = ti.static(xc.shape[0], xc.shape[1], xc.shape[2])
    per_z = ti.static((per >> 2) & 1)
    ti.loop_config(serialize=ti.static(serial or one_thread(x.shape, LIGHT)))
    for i in range(x.shape[0]):
        I0 = i // 2
        I1 = coarse_nb(cx, (per >> 0) & 1, I0 + 2 * (i % 2) - 1)
        for j in range(x.shape[1]):
            J0 = j // 2
            J1 = coarse_nb(cy, (per >> 1) & 1, J0 + 2 * (j % 2) - 1)
            km = coarse_nb(cz, per_z, -1)
            q_lo = 9.0 * xc[I0, J0, km] + 3.0 * (xc[I1, J0, km] + xc[I0, J1, km]) \
                + xc[I1, J1, km]
            q_mid = 9.0 * xc[I0, J0, 0] + 3.0 * (xc[I1, J0, 0] + xc[I0, J1, 0]) + xc[I1, J1, 0]
            for K in range(cz):
                kp = coarse_nb(cz, per_z, K + 1)
                q_hi = 9.0 * xc[I0, J0, kp] + 3.0 * (xc[I1, J0, kp] + xc[I0, J1, kp]) \
                    + xc[I1, J1, kp]
                x[i, j, 2 * K] += (3.0 * q_mid + q_lo) * (1.0 / 64.0)
                x[i, j, 2 * K + 1] += (3.0 * q_mid + q_hi) * (1.0 / 64.0)
                q_lo = q_mid
                q_mid = q_hi


@ti.kernel
def residual_stats(x: ti.template(), b: ti.template(), per: ti.template(),
                   out: ti.template()):
    """out[0] = Σ r, out[1] = Σ r² with r = b - A x (float64 accumulators)."""
    out[0] = 0.0
    out[1] = 0.0
    nx, ny, nz = ti.static(x.shape[0], x.shape[1], x.shape[2])
    ti.loop_config(serialize=ti.static(one_thread(nx * ny * nz, LIGHT)))
    for i in range(nx):
        s1 = ti.cast(0.0, ti.f64)
        s2 = ti.cast(0.0, ti.f64)
        for j in range(ny):
            if (i >= 1) & (i <= nx - 2) & (j >= 1) & (j <= ny - 2):
                for k in range(nz):
                    r = b[i, j, k] * 0.0
                    if (k >= 1) & (k <= nz - 2):
                        r = b[i, j, k] - apply_at(x, per, False, i, j, k)
                    else:
                        r = b[i, j, k] - apply_at(x, per, True, i, j, k)
                    s1 += ti.cast(r, ti.f64)
                    s2 += ti.cast(r, ti.f64) * ti.cast(r, ti.f64)
            else:
                for k in range(nz):
                    r = b[i, j, k] - apply_at(x, per, True, i, j, k)
                    s1 += ti.cast(r, ti.f64)
                    s2 += ti.cast(r, ti.f64) * ti.cast(r, ti.f64)
        out[0] += s1
        out[1] += s2


@ti.kernel
def residual_stats_color(x: ti.template(), b: ti.template(), color: ti.i32,
                         per: ti.template(), out: ti.template()):
    """out[0] = Σ r, out[1] = Σ r² over the cells with (i+j+k) % 2 == color only.

    Right after a Gauss-Seidel half sweep of the other colour, those cells satisfy their
    equations (each was solved for with its neighbours, all of this colour, which no later
    update touched), so their residual is zero up to rounding and the sums over this colour
    are the sums over the grid at half the cost. Needs every periodic axis of even length
    (else a wrapped neighbour has the same colour); the caller checks."""
    out[0] = 0.0
    out[1] = 0.0
    nx, ny, nz = ti.static(x.shape[0], x.shape[1], x.shape[2])
    ti.loop_config(serialize=ti.static(one_thread(nx * ny * nz // 2, LIGHT)))
    for i in range(nx):
        s1 = ti.cast(0.0, ti.f64)
        s2 = ti.cast(0.0, ti.f64)
        for j in range(ny):
            par = (i + j + color) & 1
            if (i >= 1) & (i <= nx - 2) & (j >= 1) & (j <= ny - 2) & (nz >= 3):
                # the interior cells of this colour, k = start + 2m in [1, nz - 2]
                start = 2 - par
                if par == 1:
                    start = 1
                t1 = b[i, j, 0] * 0.0
                t2 = b[i, j, 0] * 0.0
                for m in range((nz - 2 - start) // 2 + 1):
                    k = start + 2 * m
                    r = b[i, j, k] - apply_at(x, per, False, i, j, k)
                    t1 += r
                    t2 += r * r
                s1 += ti.cast(t1, ti.f64)
                s2 += ti.cast(t2, ti.f64)
                if par == 0:
                    r = ti.cast(b[i, j, 0] - apply_at(x, per, True, i, j, 0), ti.f64)
                    s1 += r
                    s2 += r * r
                if (nz - 1 - par) % 2 == 0:
                    r = ti.cast(b[i, j, nz - 1] - apply_at(x, per, True, i, j, nz - 1), ti.f64)
                    s1 += r
                    s2 += r * r
            else:
                for kk in range((nz + 1) // 2):
                    k = 2 * kk + par
                    if k < nz:
                        r = ti.cast(b[i, j, k] - apply_at(x, per, True, i, j, k), ti.f64)
                        s1 += r
                        s2 += r * r
        out[0] += s1
        out[1] += s2


@ti.kernel
def field_stats(b: ti.template(), out: ti.template()):
    """out[0] = Σ b, out[1] = Σ b² (float64 per row of cells)."""
    out[0] = 0.0
    out[1] = 0.0
    ti.loop_config(serialize=ti.static(one_thread(b.shape, LIGHT / 2)))
    for i in range(b.shape[0]):
        s1 = ti.cast(0.0, ti.f64)
        s2 = ti.cast(0.0, ti.f64)
        for j in range(b.shape[1]):
            t1 = b[0, 0, 0] * 0.0
            t2 = b[0, 0, 0] * 0.0
            for k in range(b.shape[2]):
                t1 += b[i, j, k]
                t2 += b[i, j, k] * b[i, j, k]
            s1 += ti.cast(t1, ti.f64)
            s2 += ti.cast(t2, ti.f64)
        out[0] += s1
        out[1] += s2


@ti.func
def _coarse(x: ti.template(), b: ti.template(), per: ti.template(), sweeps, singular,
            nx, ny, nz):
    """Solve the small coarsest system: remove the mean of b when singular, then
    ``sweeps`` lexicographic Gauss-Seidel sweeps, serially (one launch; the grid is tiny).

    nx, ny, nz: x's shape as run-time values. With the field's compile-time shape as the
    loop bounds (a few cells, so LLVM may unroll the loops inside the sweep loop), LLVM's
    code generation ran for over 30 minutes on a 2³ level (stack samples: DAGCombiner);
    with run-time bounds the kernel compiles in about a second (the same loops, in the
    same order)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        if singular:
            mean = b[0, 0, 0] * 0.0
            for i, j, k in ti.ndrange(nx, ny, nz):
                mean += b[i, j, k]
            mean /= nx * ny * nz
            for i, j, k in ti.ndrange(nx, ny, nz):
                b[i, j, k] -= mean
        for it in range(sweeps):
            for i, j, k in ti.ndrange(nx, ny, nz):
                s, cnt = nb_sum(x, per, True, i, j, k)
                if cnt > 0:
                    x[i, j, k] = (s - b[i, j, k]) / cnt
        if singular:
            mean = x[0, 0, 0] * 0.0
            for i, j, k in ti.ndrange(nx, ny, nz):
                mean += x[i, j, k]
            mean /= nx * ny * nz
            for i, j, k in ti.ndrange(nx, ny, nz):
                x[i, j, k] -= mean


@ti.kernel
def smooth(x: ti.template(), b: ti.template(), color: ti.i32, per: ti.template(),
           shift: float):
    """One red-black Gauss-Seidel half sweep (`_smooth`)."""
    _smooth(x, b, color, per, shift, False)


@ti.kernel
def restrict_residual(x: ti.template(), b: ti.template(), bc: ti.template(),
                      xc: ti.template(), per: ti.template(), shift: float):
    """bc = ½ Σ children (b - shift - A x), xc = 0 (`_restrict`)."""
    _restrict(x, b, bc, xc, per, shift, False)


@ti.kernel
def prolong_add(xc: ti.template(), x: ti.template(), per: ti.template()):
    """x += trilinear interpolation of the coarse correction (`_prolong`)."""
    _prolong(xc, x, per, False)


@ti.kernel
def coarse_solve(x: ti.template(), b: ti.template(), per: ti.template(), sweeps: ti.i32,
                 singular: ti.i32, nx: ti.i32, ny: ti.i32, nz: ti.i32):
    """Serial Gauss-Seidel on the coarsest level (`_coarse`); nx, ny, nz: x.shape."""
    _coarse(x, b, per, sweeps, singular, nx, ny, nz)


@ti.kernel
def descend(x: ti.template(), b: ti.template(), bc: ti.template(), xc: ti.template(),
            per: ti.template(), shift: float, half_sweeps: ti.i32):
    """The down leg of a V-cycle on a level that runs on one thread (`threads.one_thread`):
    ``half_sweeps`` red-black half sweeps (red first), then the restriction, in one launch.

    Two launches per level (this and `ascend`) instead of eight: on the CPU a launch costs
    about 20 µs of Python, as much as a half sweep of 16³ cells. The sweeps run in a serial
    loop around one copy of the sweep, so it compiles to no more code than `smooth`."""
    ti.loop_config(serialize=True)
    for s in range(half_sweeps):
        _smooth(x, b, s & 1, per, shift, True)
    _restrict(x, b, bc, xc, per, shift, True)


@ti.kernel
def ascend(xc: ti.template(), x: ti.template(), b: ti.template(), per: ti.template(),
           shift: float, half_sweeps: ti.i32):
    """The up leg on a one-thread level: prolongation, then ``half_sweeps`` half sweeps."""
    _prolong(xc, x, per, True)
    ti.loop_config(serialize=True)
    for s in range(half_sweeps):
        _smooth(x, b, s & 1, per, shift, True)
