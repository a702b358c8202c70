"""Flow kernels on block-pool levels: divergence, pressure-gradient correction, the momentum
right-hand side (conservative QUICK convection and the viscous term) and the AB2 update.

Arrays: a cell array (`tifish.amr.layout`) and three face arrays (`tifish.amr.face_ghosts`),
each with its own strides, passed as ``lay`` (int32 (4, 4): row 0 the cells', rows 1-3 the
faces' (block, i, j, k) strides). Ghosts are filled before every kernel here, so the loops
read straight through (no boundary branches). Each component has its own kernel
(`flow_kernels`), compiled once per precision, or once per layout of large blocks
(`for_level`: the sizes and strides as constants, `ConstantStrides`).
"""
from types import SimpleNamespace

import taichi as ti

from tifish.kernels.threads import serial

from tifish.kernels.advection import quick

nd = ti.types.ndarray()


@ti.func
def at(lay: ti.template(), row, s, i, j, k):
    return s * lay[row, 0] + i * lay[row, 1] + j * lay[row, 2] + k   # k stride: 1


@ti.func
def strides(lay: ti.template(), row: ti.template()):
    """Row ``row`` of ``lay`` as a vector (read once per kernel: ndarray reads inside a loop
    are not hoisted, and `at` inside a loop reads four per access); ``lay`` an ndarray or a
    `ConstantStrides`, whose ints fold into the addresses."""
    return ti.Vector([lay[row, 0], lay[row, 1], lay[row, 2], lay[row, 3]])


class ConstantStrides:
    """The stride rows of one layout as Python ints, for kernels compiled for it: indexed
    like ``lay`` (row, column)."""

    def __init__(self, rows):
        self.rows = tuple(tuple(int(v) for v in r) for r in rows)

    def __getitem__(self, key):
        return self.rows[key[0]][key[1]]


@ti.func
def flat(st, s, i, j, k):
    # every row's k stride is 1 (cells and `face_strides`): a constant offset lets the
    # k loop compile with known offsets
    return s * st[0] + i * st[1] + j * st[2] + k


@ti.func
def _divergence(u0: ti.template(), u1: ti.template(), u2: ti.template(), out: ti.template(),
                lay: ti.template(), nb, B, g, inv_h):
    """out = ∇·u at every interior cell, 1/s."""
    sc, s0, s1, s2 = strides(lay, 0), strides(lay, 1), strides(lay, 2), strides(lay, 3)
    ti.loop_config(serialize=ti.static(serial()))
    for s, i0, j0 in ti.ndrange(nb, B, B):
        for k0 in range(B):
            i, j, k = i0 + g, j0 + g, k0 + g
            f0, f1, f2 = flat(s0, s, i, j, k), flat(s1, s, i, j, k), flat(s2, s, i, j, k)
            d = (u0[f0 + s0[1]] - u0[f0] + u1[f1 + s1[2]] - u1[f1] + u2[f2 + 1] - u2[f2])
            out[flat(sc, s, i, j, k)] = d * inv_h


# The own faces of component c: B + 1 planes along c, B across. Each block holds its upper
# c-face, which is also the next block's lower one; both copies must come out bitwise equal.
# So the innermost loop never runs along c: a loop of B + 1 along c would be compiled into a
# vector body and a scalar tail that round differently (k = 0 and k = B would differ in the
# last bit). For c = 2 the inner loop runs along j instead of k.
def face_extents(c: int) -> tuple[int, int]:
    """Extra planes (0 or 1) of the outer loop's two face axes (i, j; i, k for c = 2)."""
    return (1 if c == 0 else 0), (1 if c in (1, 2) else 0)


@ti.func
def face_ijk(c: ti.template(), a, b, q):
    """(i0, j0, k0) of the loop indices: for s, a, b in ti.ndrange(nb, B + e0, B + e1)
    (`face_extents`), for q in range(B)."""
    i0, j0, k0 = a, b, q
    if ti.static(c == 2):
        i0, j0, k0 = a, q, b
    return i0, j0, k0


@ti.func
def face_cells(c: ti.template(), sf, sc, s, a, b, q, g):
    """(flat face, flat cell above it, flat cell below it) of the own face of component c at
    loop indices (a, b, q) of block s (`face_ijk`); sf, sc: the face and cell strides."""
    i0, j0, k0 = face_ijk(c, a, b, q)
    i, j, k = i0 + g, j0 + g, k0 + g
    up = flat(sc, s, i, j, k)
    return flat(sf, s, i, j, k), up, up - (sc[1 + c] if ti.static(c < 2) else 1)


@ti.func
def _correct(f: ti.template(), phi: ti.template(), lay: ti.template(), c: ti.template(),
             nb, B, g, coef):
    """f -= coef (φ[cell above] - φ[cell below]) on the own faces of component c."""
    sc, sf = strides(lay, 0), strides(lay, 1 + c)
    e0, e1 = ti.static(face_extents(c))
    ti.loop_config(serialize=ti.static(serial()))
    for s, a, b in ti.ndrange(nb, B + e0, B + e1):
        for q in range(B):
            idx, up, dn = face_cells(c, sf, sc, s, a, b, q, g)
            f[idx] -= coef * (phi[up] - phi[dn])


@ti.func
def _momentum_rhs(f: ti.template(), g1: ti.template(), g2: ti.template(), H: ti.template(),
                  lay: ti.template(), c: ti.template(), nb, B, g, inv_h, nu):
    """H = -∇·(u u_c) + ν∇²u_c (m/s²) on the own faces of component c; f = u_c, g1 and g2
    the components c+1 and c+2 (mod 3). The same discretisation as the uniform solver's
    `advection.rhs_at`: central advecting velocities, QUICK face values."""
    # the strides, read once (ndarray reads inside the loop are not hoisted); the k stride
    # is 1 (`face_strides`), a constant, so the inner loop compiles with known offsets
    sf = strides(lay, 1 + c)
    s1 = strides(lay, 1 + (c + 1) % 3)
    s2 = strides(lay, 1 + (c + 2) % 3)
    e0, e1 = ti.static(face_extents(c))
    ti.loop_config(serialize=ti.static(serial()))
    for s, a0, b0 in ti.ndrange(nb, B + e0, B + e1):
        for q in range(B):
            i0, j0, k0 = face_ijk(c, a0, b0, q)
            i, j, k = i0 + g, j0 + g, k0 + g
            base = flat(sf, s, i, j, k)
            fc = f[base]
            conv = fc * 0.0
            lap = fc * 0.0
            for t in ti.static(range(3)):
                a = ti.static((c + t) % 3)
                sa = sf[1 + a] if ti.static(a < 2) else 1
                fm1 = f[base - sa]
                fp1 = f[base + sa]
                fm2 = f[base - 2 * sa]
                fp2 = f[base + 2 * sa]
                al = fc * 0.0
                au = fc * 0.0
                if ti.static(t == 0):
                    al = 0.5 * (fm1 + fc)
                    au = 0.5 * (fc + fp1)
                else:
                    st = s1 if ti.static(t == 1) else s2
                    mid = flat(st, s, i, j, k)
                    lo = mid - (st[1 + c] if ti.static(c < 2) else 1)
                    ga = ti.static(g1 if t == 1 else g2)
                    sg = st[1 + a] if ti.static(a < 2) else 1
                    al = 0.5 * (ga[lo] + ga[mid])
                    au = 0.5 * (ga[lo + sg] + ga[mid + sg])
                conv += au * quick(fm1, fc, fp1, fp2, au) - al * quick(fm2, fm1, fc, fp1, al)
                lap += fp1 + fm1 - 2.0 * fc
            H[base] = (nu * inv_h * lap - conv) * inv_h


@ti.func
def _ab2_update(f: ti.template(), h_new: ti.template(), h_old: ti.template(),
                p: ti.template(), lay: ti.template(), c: ti.template(), nb, B, g, a_new, a_old,
                g_p):
    """f += a_new H_new - a_old H_old - g_p (p[above] - p[below]) on the own faces of c."""
    sc, sf = strides(lay, 0), strides(lay, 1 + c)
    e0, e1 = ti.static(face_extents(c))
    ti.loop_config(serialize=ti.static(serial()))
    for s, a, b in ti.ndrange(nb, B + e0, B + e1):
        for q in range(B):
            idx, up, dn = face_cells(c, sf, sc, s, a, b, q, g)
            f[idx] += a_new * h_new[idx] - a_old * h_old[idx] - g_p * (p[up] - p[dn])


# --- the kernels, per component and optionally per layout ----------------------------------
def flow_kernels(spec: tuple | None = None) -> SimpleNamespace:
    """``CORRECT``, ``MOMENTUM_RHS``, ``AB2_UPDATE`` (one kernel per component: a compiled
    graph takes no template arguments, and a runtime component gave wrong momentum on the
    Vulkan backend) and ``divergence``. ``spec`` = (B, g, stride rows): compiled for that
    layout, its sizes and strides constants (the arguments B, g and ``lay`` are then not
    read); None: from the arguments."""
    Bc, gc, L = (spec[0], spec[1], ConstantStrides(spec[2])) if spec else (0, 0, None)

    def component(c):
        @ti.kernel
        def correct(f: nd, phi: nd, lay: nd, nb: ti.i32, B: ti.i32, g: ti.i32, coef: float):
            if ti.static(spec):
                _correct(f, phi, L, c, nb, Bc, gc, coef)
            else:
                _correct(f, phi, lay, c, nb, B, g, coef)

        @ti.kernel
        def momentum_rhs(f: nd, g1: nd, g2: nd, H: nd, lay: nd, nb: ti.i32, B: ti.i32,
                         g: ti.i32, inv_h: float, nu: float):
            if ti.static(spec):
                _momentum_rhs(f, g1, g2, H, L, c, nb, Bc, gc, inv_h, nu)
            else:
                _momentum_rhs(f, g1, g2, H, lay, c, nb, B, g, inv_h, nu)

        @ti.kernel
        def ab2_update(f: nd, h_new: nd, h_old: nd, p: nd, lay: nd, nb: ti.i32, B: ti.i32,
                       g: ti.i32, a_new: float, a_old: float, g_p: float):
            if ti.static(spec):
                _ab2_update(f, h_new, h_old, p, L, c, nb, Bc, gc, a_new, a_old, g_p)
            else:
                _ab2_update(f, h_new, h_old, p, lay, c, nb, B, g, a_new, a_old, g_p)
        return correct, momentum_rhs, ab2_update

    @ti.kernel
    def divergence(u0: nd, u1: nd, u2: nd, out: nd, lay: nd, nb: ti.i32, B: ti.i32, g: ti.i32,
                   inv_h: float):
        if ti.static(spec):
            _divergence(u0, u1, u2, out, L, nb, Bc, gc, inv_h)
        else:
            _divergence(u0, u1, u2, out, lay, nb, B, g, inv_h)

    per = [component(c) for c in range(3)]
    return SimpleNamespace(CORRECT=tuple(k[0] for k in per),
                           MOMENTUM_RHS=tuple(k[1] for k in per),
                           AB2_UPDATE=tuple(k[2] for k in per), divergence=divergence)


GENERIC = flow_kernels(None)
CORRECT, MOMENTUM_RHS, AB2_UPDATE = GENERIC.CORRECT, GENERIC.MOMENTUM_RHS, GENERIC.AB2_UPDATE
divergence = GENERIC.divergence
_specialised: dict = {}


def for_level(layout, rows) -> SimpleNamespace:
    """The flow kernels for a level of ``layout`` whose arrays have stride ``rows`` (the
    ``lay`` rows): compiled for it when its blocks are large (`kernels.amr.per_layout`), else
    the generic ones."""
    from tifish.kernels.amr import per_layout

    key = (int(layout.block), int(layout.ghost), tuple(tuple(int(v) for v in r) for r in rows))
    return per_layout(_specialised, layout, key, flow_kernels, GENERIC)


@ti.kernel
def block_max_abs(x: nd, mask: nd, partial: nd, nb: ti.i32, B: ti.i32, n: ti.i32,
                  g: ti.i32, base: ti.i32):
    """partial[base + s] = max |x| over the interior cells of block s where mask ≠ 0."""
    ti.loop_config(serialize=ti.static(serial()))
    for s in range(nb):
        m = ti.cast(0.0, ti.f64)
        for i, j, k in ti.ndrange(B, B, B):
            idx = ((s * n + i + g) * n + j + g) * n + k + g
            if mask[idx] != 0:
                m = ti.max(m, ti.abs(ti.cast(x[idx], ti.f64)))
        partial[base + s] = m


# --- the box's non-periodic sides (level 0): one row per boundary face ---------------------
OUTFLOW = 4


@ti.kernel
def side_outflow(f: nd, faces: nd, inner: nd, kinds: nd, store: nd, courant: float):
    """store = the convective outflow update f - C (f - f_inner) on outflow rows (from u^n)."""
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(faces.shape[0]):
        if kinds[r] == OUTFLOW:
            v = f[faces[r]]
            store[r] = v - courant * (v - f[inner[r]])


@ti.kernel
def side_set(f: nd, faces: nd, store: nd):
    """Boundary faces ← their stored values (walls 0, inflow, outflow)."""
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(faces.shape[0]):
        f[faces[r]] = store[r]


@ti.kernel
def side_sums_zero(out: nd):
    """out[0:3] = 0 (the sums `side_flux` adds to)."""
    for a in ti.static(range(3)):
        out[a] = 0.0


@ti.kernel
def side_flux(f: nd, faces: nd, outward: nd, kinds: nd, out: nd):
    """out[0] += inward flux through non-outflow rows, out[1] += outward flux through outflow
    rows, out[2] += outflow rows (velocity × faces; out: float64 (3,))."""
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(faces.shape[0]):
        v = outward[r] * f[faces[r]]
        if kinds[r] == OUTFLOW:
            out[1] += ti.cast(v, ti.f64)
            out[2] += 1.0
        else:
            out[0] -= ti.cast(v, ti.f64)


@ti.kernel
def side_balance(f: nd, faces: nd, outward: nd, kinds: nd, store: nd, out: nd):
    """Outflow rows: f and store += delta outwards, delta = (out[0] - out[1]) / out[2] (the
    net inflow shared over the outflow faces, from `side_flux`; nothing if out[2] is 0).
    Computed here, not on the host, so the step's boundary work replays as one graph; the
    same float64 operations, then one rounding to the flow's precision, as before."""
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(faces.shape[0]):
        if kinds[r] == OUTFLOW and out[2] > 0:
            delta = ti.cast((out[0] - out[1]) / out[2], float)
            f[faces[r]] += outward[r] * delta
            store[r] = f[faces[r]]


@ti.kernel
def block_speed_sum(u0: nd, u1: nd, u2: nd, partial: nd, lay: nd, nb: ti.i32, B: ti.i32,
                    g: ti.i32, base: ti.i32):
    """partial[base + s] = max over block s's interior cells of Σ_a max(|u_a| on the cell's two
    a-faces) (m/s, the CFL speed of `tifish.kernels.reduce.max_speed_sum`)."""
    s0, s1, s2 = strides(lay, 1), strides(lay, 2), strides(lay, 3)
    ti.loop_config(serialize=ti.static(serial()))
    for s in range(nb):
        m = ti.cast(0.0, ti.f64)
        for i0 in range(B):
            for j0 in range(B):
                for k0 in range(B):
                    i, j, k = i0 + g, j0 + g, k0 + g
                    f0, f1, f2 = flat(s0, s, i, j, k), flat(s1, s, i, j, k), flat(s2, s, i, j, k)
                    v = (ti.max(ti.abs(u0[f0]), ti.abs(u0[f0 + s0[1]]))
                         + ti.max(ti.abs(u1[f1]), ti.abs(u1[f1 + s1[2]]))
                         + ti.max(ti.abs(u2[f2]), ti.abs(u2[f2 + 1])))
                    m = ti.max(m, ti.cast(v, ti.f64))
        partial[base + s] = m


# --- momentum refluxing at coarse-fine boundaries (`tifish.amr.momentum_flux`) -------------
@ti.func
def edge_flux(uc: ti.template(), ua: ti.template(), idx: ti.template(), e, inv_h, nu):
    """F = -A quick(u_c) + ν ∂u_c/∂x_a (m²/s²) through the CV side of entry e: u_c at
    idx[e, 0:4] along a, the advecting velocity A the mean of u_a at idx[e, 4:6]."""
    A = 0.5 * (ua[idx[e, 4]] + ua[idx[e, 5]])
    q0, q1 = uc[idx[e, 1]], uc[idx[e, 2]]
    return -A * quick(uc[idx[e, 0]], q0, q1, uc[idx[e, 3]], A) + nu * inv_h * (q1 - q0)


@ti.kernel
def momentum_reflux(H: nd, uc0: nd, ua0: nd, uc1: nd, ua1: nd, dst: nd, ptr: nd, level: nd,
                    idx: nd, weight: nd, inv_h0: float, inv_h1: float, nu: float):
    """H[dst[r]] += Σ_e weight[e] F_e over row r's entries, F_e = `edge_flux` on the coarse
    (level 0: uc0, ua0) or the fine (1: uc1, ua1) arrays. Rows write distinct H values."""
    ti.loop_config(serialize=ti.static(serial()))
    for r in range(dst.shape[0]):
        acc = H[dst[r]] * 0.0
        for e in range(ptr[r], ptr[r + 1]):
            F = acc * 0.0
            if level[e] == 0:
                F = edge_flux(uc0, ua0, idx, e, inv_h0, nu)
            else:
                F = edge_flux(uc1, ua1, idx, e, inv_h1, nu)
            acc += weight[e] * F
        H[dst[r]] += acc
