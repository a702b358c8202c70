"""MAC-grid stencils: ghost values at the box sides, boundary faces, divergence, correction.

Layout as in `tifish.flow.grid`: u (nx+1, ny, nz), v (nx, ny+1, nz), w (nx, ny, nz+1), cell
fields (nx, ny, nz). ``bc`` is `Boundary.code()` (a compile-time template argument), so the
branches for the kinds not in use compile away.
"""

import taichi as ti

from tifish.kernels.threads import LIGHT, one_thread

PERIODIC, NOSLIP, FREESLIP, INFLOW, OUTFLOW = 0, 1, 2, 3, 4


def kind(bc: int, axis: int, high: int) -> int:
    return (bc >> (3 * (2 * axis + high))) & 7


def _image(side: int, normal: bool) -> tuple[float, bool, bool]:
    """(sign, whether twice the inflow value is added, whether the index is clamped to the
    side's face) of the mirror image across one non-periodic side, for the normal component
    (``normal``) or a tangential one."""
    if normal:
        return (1.0, False, True) if side == OUTFLOW else (-1.0, side == INFLOW, False)
    return (-1.0 if side in (NOSLIP, INFLOW) else 1.0), side == INFLOW, False


@ti.func
def ghost(f: ti.template(), c: ti.template(), bc: ti.template(), ub, a: ti.template(),
          i, j, k):
    """Value of velocity component ``c`` (field ``f``) at (i, j, k), which may lie up to two
    points outside the field along axis ``a`` only: periodic wrap, or the mirror image that
    the side's kind implies (odd about a wall or inflow face for the normal component; for
    tangential components odd about a no-slip wall or an inflow, even at free-slip and outflow
    sides). ``ub``: the inflow value of component c, m/s.

    Branch-free (selects between the two sides' images, the per-side choices made at compile
    time): the momentum kernel inlines this for every load near a side, and with an if/else
    per side Taichi's passes over the many small blocks took most of its compile time."""
    n = ti.static(f.shape[a] - 1 if a == c else f.shape[a])   # cells along a
    lo = ti.static(kind(bc, a, 0))
    hi = ti.static(kind(bc, a, 1))
    m = [i, j, k][a]
    mm = m
    sign = 1.0
    add = 0.0
    if ti.static(lo == PERIODIC):
        mm = ti.select(m < 0, m + n, ti.select(m >= n, m - n, m))
    else:
        normal = ti.static(a == c)             # faces 0..n, else cell centres 0..n-1
        s_lo, in_lo, clamp_lo = ti.static(_image(lo, normal))
        s_hi, in_hi, clamp_hi = ti.static(_image(hi, normal))
        m_lo = ti.static(0 if normal else -1) - m          # the image about the side
        m_hi = ti.static(2 * n if normal else 2 * n - 1) - m
        if ti.static(clamp_lo):
            m_lo = 0
        if ti.static(clamp_hi):
            m_hi = n
        add_lo = 0.0
        add_hi = 0.0
        if ti.static(in_lo):
            add_lo = 2.0 * ub
        if ti.static(in_hi):
            add_hi = 2.0 * ub
        below = m < 0
        above = m > ti.static(n if normal else n - 1)
        mm = ti.select(below, m_lo, ti.select(above, m_hi, m))
        sign = ti.select(below, s_lo, ti.select(above, s_hi, 1.0))
        add = ti.select(below, add_lo, ti.select(above, add_hi, 0.0))
    if ti.static(a == 0):
        return add + sign * f[mm, j, k]
    if ti.static(a == 1):
        return add + sign * f[i, mm, k]
    return add + sign * f[i, j, mm]


@ti.func
def load(f: ti.template(), c: ti.template(), bc: ti.template(), ub, safe: ti.template(),
         a: ti.template(), i, j, k):
    """f[i, j, k], through `ghost` (out of range along axis ``a`` only) when ``safe``."""
    if ti.static(safe):
        return ghost(f, c, bc, ub, a, i, j, k)
    return f[i, j, k]


@ti.func
def face_range(f: ti.template(), c: ti.template(), bc: ti.template()):
    """First and one-past-last index along c of the faces that the momentum equation updates
    (interior faces; face 0 too when periodic)."""
    n = ti.static(f.shape[c] - 1)
    lo = 0 if ti.static(kind(bc, c, 0) == PERIODIC) else 1
    return lo, n


@ti.kernel
def fill_boundary(u: ti.template(), v: ti.template(), w: ti.template(), bc: ti.template(),
                  u0: float, u1: float, u2: float):
    """Boundary faces: 0 on walls, the inflow component on inflow sides, last = first when
    periodic. Outflow faces are left alone (the convective condition sets them)."""
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        ub = (u0, u1, u2)[c]
        n = ti.static(f.shape[c] - 1)
        sh = ti.static([f.shape[a] for a in range(3) if a != c])
        o = ti.static([a for a in range(3) if a != c])
        lo = ti.static(kind(bc, c, 0))
        hi = ti.static(kind(bc, c, 1))
        ti.loop_config(serialize=ti.static(one_thread(sh[0] * sh[1], LIGHT)))
        for p, q in ti.ndrange(sh[0], sh[1]):
            I = ti.Vector([0, 0, 0])
            I[o[0]] = p
            I[o[1]] = q
            J = I
            J[c] = n
            if ti.static(lo == PERIODIC):
                f[J] = f[I]
            else:
                if ti.static(lo == INFLOW):
                    f[I] = ub
                elif ti.static(lo != OUTFLOW):
                    f[I] = 0.0
                if ti.static(hi == INFLOW):
                    f[J] = ub
                elif ti.static(hi != OUTFLOW):
                    f[J] = 0.0


@ti.kernel
def convective_outflow(u: ti.template(), v: ti.template(), w: ti.template(), courant: float,
                       bc: ti.template()):
    """Outflow faces: ∂u_n/∂t + U_c ∂u_n/∂n = 0, explicit upwind; courant = U_c dt / h."""
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        n = ti.static(f.shape[c] - 1)
        sh = ti.static([f.shape[a] for a in range(3) if a != c])
        o = ti.static([a for a in range(3) if a != c])
        for side in ti.static(range(2)):
            if ti.static(kind(bc, c, side) == OUTFLOW):
                ti.loop_config(serialize=ti.static(one_thread(sh[0] * sh[1], LIGHT)))
                for p, q in ti.ndrange(sh[0], sh[1]):
                    I = ti.Vector([0, 0, 0])
                    I[o[0]] = p
                    I[o[1]] = q
                    I[c] = n if side == 1 else 0
                    J = I
                    J[c] = n - 1 if side == 1 else 1
                    f[I] = f[I] - courant * (f[I] - f[J])


@ti.kernel
def boundary_flux(u: ti.template(), v: ti.template(), w: ti.template(), bc: ti.template(),
                  out: ti.template()):
    """out[0]: net inward volume flux (in units of velocity × face count) through every side
    that is not an outflow; out[1]: outward flux through outflow sides; out[2]: outflow faces."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        n = ti.static(f.shape[c] - 1)
        sh = ti.static([f.shape[a] for a in range(3) if a != c])
        o = ti.static([a for a in range(3) if a != c])
        if ti.static(kind(bc, c, 0) != PERIODIC):
            ti.loop_config(serialize=ti.static(one_thread(sh[0] * sh[1], LIGHT)))
            for p, q in ti.ndrange(sh[0], sh[1]):
                I = ti.Vector([0, 0, 0])
                I[o[0]] = p
                I[o[1]] = q
                J = I
                J[c] = n
                if ti.static(kind(bc, c, 0) == OUTFLOW):
                    out[1] += -f[I]
                    out[2] += 1.0
                else:
                    out[0] += f[I]
                if ti.static(kind(bc, c, 1) == OUTFLOW):
                    out[1] += f[J]
                    out[2] += 1.0
                else:
                    out[0] -= f[J]


@ti.kernel
def shift_outflow(u: ti.template(), v: ti.template(), w: ti.template(), bc: ti.template(),
                  delta: float):
    """Add ``delta`` (m/s, outward) to every outflow face."""
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        n = ti.static(f.shape[c] - 1)
        sh = ti.static([f.shape[a] for a in range(3) if a != c])
        o = ti.static([a for a in range(3) if a != c])
        for side in ti.static(range(2)):
            if ti.static(kind(bc, c, side) == OUTFLOW):
                ti.loop_config(serialize=ti.static(one_thread(sh[0] * sh[1], LIGHT)))
                for p, q in ti.ndrange(sh[0], sh[1]):
                    I = ti.Vector([0, 0, 0])
                    I[o[0]] = p
                    I[o[1]] = q
                    I[c] = n if side == 1 else 0
                    f[I] += delta if side == 1 else -delta


def balance_outflow(u, v, w, bc: int) -> None:
    """Shift the outflow faces uniformly so the net volume flux out of the box is zero."""
    from tifish.kernels.readback import read3, scratch

    out = scratch(3)
    boundary_flux(u, v, w, bc, out)
    q_in, q_out, n_out = read3(out)
    if n_out > 0:
        shift_outflow(u, v, w, bc, (q_in - q_out) / n_out)


@ti.kernel
def divergence(u: ti.template(), v: ti.template(), w: ti.template(), b: ti.template(),
               h: float, out: ti.template()):
    """b = h² ∇·u at the cell centres (m²/s); out[0] = Σ b, out[1] = Σ b², out[2] = Σ over
    the cells of u² + v² + w² on their lower faces (float64): the velocity scale."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    ti.loop_config(serialize=ti.static(one_thread(b.shape[0] * b.shape[1] * b.shape[2],
                                                  2 * LIGHT)))
    for i in range(b.shape[0]):
        s1 = ti.cast(0.0, ti.f64)
        s2 = ti.cast(0.0, ti.f64)
        s3 = ti.cast(0.0, ti.f64)
        for j in range(b.shape[1]):
            # sums of one row in the field precision, rows in float64 (the float64 cast and
            # add per cell cost more than the divergence itself)
            t1 = b[0, 0, 0] * 0.0
            t2 = b[0, 0, 0] * 0.0
            t3 = b[0, 0, 0] * 0.0
            for k in range(b.shape[2]):
                d = h * (u[i + 1, j, k] - u[i, j, k] + v[i, j + 1, k] - v[i, j, k]
                         + w[i, j, k + 1] - w[i, j, k])
                b[i, j, k] = d
                t1 += d
                t2 += d * d
                t3 += u[i, j, k] * u[i, j, k] + v[i, j, k] * v[i, j, k] \
                    + w[i, j, k] * w[i, j, k]
            s1 += ti.cast(t1, ti.f64)
            s2 += ti.cast(t2, ti.f64)
            s3 += ti.cast(t3, ti.f64)
        out[0] += s1
        out[1] += s2
        out[2] += s3


@ti.kernel
def correct(u: ti.template(), v: ti.template(), w: ti.template(), p: ti.template(),
            psi: ti.template(), inv_h: float, rho_dt: float, bc: ti.template()):
    """u -= ∇ψ on the faces the momentum equation updates (boundary faces keep their values;
    on periodic axes face 0 is corrected across the wrap and the last face copies it);
    p += ρ/dt ψ (rho_dt = ρ/dt, kg/m³/s).

    Speed: one pass over the rows of cells updates u, v, w and p of the row together (the
    row of ψ is read from memory once, not four times as with one loop per field)."""
    nx, ny, nz = ti.static(p.shape[0], p.shape[1], p.shape[2])
    per = ti.static([kind(bc, a, 0) == PERIODIC for a in range(3)])
    ti.loop_config(serialize=ti.static(one_thread(nx * ny * nz, 2 * LIGHT)))
    for i in range(nx):
        for j in range(ny):
            # face (i, j, k) of each component lies between cells I - e_c and I
            if i >= 1 or ti.static(per[0]):
                im = ti.select(i == 0, nx - 1, i - 1)
                for k in range(nz):
                    u[i, j, k] -= inv_h * (psi[i, j, k] - psi[im, j, k])
            if j >= 1 or ti.static(per[1]):
                jm = ti.select(j == 0, ny - 1, j - 1)
                for k in range(nz):
                    v[i, j, k] -= inv_h * (psi[i, j, k] - psi[i, jm, k])
            if ti.static(per[2]):
                w[i, j, 0] -= inv_h * (psi[i, j, 0] - psi[i, j, nz - 1])
            for k in range(1, nz):
                w[i, j, k] -= inv_h * (psi[i, j, k] - psi[i, j, k - 1])
            for k in range(nz):
                p[i, j, k] += rho_dt * psi[i, j, k]
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        if ti.static(per[c]):
            nc = ti.static(f.shape[c] - 1)
            sh = ti.static([f.shape[a] for a in range(3) if a != c])
            o = ti.static([a for a in range(3) if a != c])
            ti.loop_config(serialize=ti.static(one_thread(sh[0] * sh[1], LIGHT)))
            for q, r in ti.ndrange(sh[0], sh[1]):
                I = ti.Vector([0, 0, 0])
                I[o[0]] = q
                I[o[1]] = r
                J = I
                J[c] = nc
                f[J] = f[I]
