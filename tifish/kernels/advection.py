"""Momentum right-hand side on the MAC grid and the Adams-Bashforth update.

H = -∇·(u u) + ν ∇²u at each velocity face, conservative form: the flux of component c through
the faces of its control volume is (advecting velocity, central average) × (face value of c,
QUICK: upwind-biased quadratic, third-order interpolation), so the convective term is second
order and mildly dissipative at the grid scale; the viscous term is the central 7-point
Laplacian. One fused loop per component; faces two or more points from every side take the
direct path, the rest fetch through `stencil.ghost` (boundary mirror images).

Speed notes (128³ float32, one thread of the 2-core CPU, A/B in one process): on the inside
the flux through a face's upper k-side is carried along the row as the next face's lower one
(`upper_flux`, `rhs_at` with ``carried``; the same expressions in the same order, so H is
unchanged): 67 -> 20 ms for the three components, more than the sixth of the arithmetic it
saves, since the shorter loop body also schedules better. (Parking the i- and j-fluxes in H as well measured
slower: the extra stores keep LLVM from sharing the loads of one face's stencil.) Rows that
cross the inside visit only their shell ends (about 5 % faster).
"""

import taichi as ti

from tifish.kernels.stencil import PERIODIC, kind, load
from tifish.kernels.threads import LIGHT, MOMENTUM, one_thread


@ti.func
def quick(qm, q0, q1, q2, a):
    """Value between q0 and q1 (spacing 1) for advecting velocity a: upwind-biased quadratic."""
    mid = 0.5 * (q0 + q1)
    return mid - 0.125 * ti.select(a > 0, qm - 2.0 * q0 + q1, q0 - 2.0 * q1 + q2)


@ti.func
def rhs_at(u: ti.template(), v: ti.template(), w: ti.template(), c: ti.template(),
           bc: ti.template(), ub0, ub1, ub2, inv_h, nu, safe: ti.template(),
           carried: ti.template(), lo_k, up_k, i, j, k):
    """H (m/s²) of component c at face (i, j, k).

    carried: the convective fluxes through the lower and upper k-sides are given (lo_k,
    up_k, from `upper_flux` carried along the row) instead of computed here."""
    f = ti.static((u, v, w)[c])
    ubs = (ub0, ub1, ub2)
    fc = f[i, j, k]
    conv = fc * 0.0
    lap = fc * 0.0
    for a in ti.static(range(3)):
        e = ti.static([1 if d == a else 0 for d in range(3)])
        ec = ti.static([1 if d == c else 0 for d in range(3)])
        fm1 = load(f, c, bc, ubs[c], safe, a, i - e[0], j - e[1], k - e[2])
        fp1 = load(f, c, bc, ubs[c], safe, a, i + e[0], j + e[1], k + e[2])
        if ti.static(carried and a == 2):
            conv += up_k - lo_k
        else:
            fm2 = load(f, c, bc, ubs[c], safe, a, i - 2 * e[0], j - 2 * e[1], k - 2 * e[2])
            fp2 = load(f, c, bc, ubs[c], safe, a, i + 2 * e[0], j + 2 * e[1], k + 2 * e[2])
            al = fc * 0.0
            au = fc * 0.0
            if ti.static(a == c):
                al = 0.5 * (fm1 + fc)
                au = 0.5 * (fc + fp1)
            else:
                g = ti.static((u, v, w)[a])
                al = 0.5 * (load(g, a, bc, ubs[a], safe, c, i - ec[0], j - ec[1], k - ec[2])
                            + g[i, j, k])
                au = 0.5 * (load(g, a, bc, ubs[a], safe, c, i - ec[0] + e[0],
                                 j - ec[1] + e[1], k - ec[2] + e[2])
                            + g[i + e[0], j + e[1], k + e[2]])
            conv += au * quick(fm1, fc, fp1, fp2, au) - al * quick(fm2, fm1, fc, fp1, al)
        lap += fp1 + fm1 - 2.0 * fc
    return (nu * inv_h * lap - conv) * inv_h


@ti.func
def upper_flux(u: ti.template(), v: ti.template(), w: ti.template(), c: ti.template(),
               bc: ti.template(), ub0, ub1, ub2, a: ti.template(), i, j, k):
    """Convective flux of component c through the upper a-side of the control volume of face
    (i, j, k) (the direct path: the reach stays inside the field): the same expression, in the
    same operand order, as the ``au`` term of `rhs_at`, so the lower flux of the next face
    along a equals it bit for bit."""
    f = ti.static((u, v, w)[c])
    ubs = (ub0, ub1, ub2)
    e = ti.static([1 if d == a else 0 for d in range(3)])
    ec = ti.static([1 if d == c else 0 for d in range(3)])
    fc = f[i, j, k]
    fm1 = f[i - e[0], j - e[1], k - e[2]]
    fp1 = f[i + e[0], j + e[1], k + e[2]]
    fp2 = f[i + 2 * e[0], j + 2 * e[1], k + 2 * e[2]]
    au = fc * 0.0
    if ti.static(a == c):
        au = 0.5 * (fc + fp1)
    else:
        g = ti.static((u, v, w)[a])
        au = 0.5 * (load(g, a, bc, ubs[a], False, c, i - ec[0] + e[0], j - ec[1] + e[1],
                         k - ec[2] + e[2])
                    + g[i + e[0], j + e[1], k + e[2]])
    return au * quick(fm1, fc, fp1, fp2, au)


@ti.kernel
def momentum_rhs(u: ti.template(), v: ti.template(), w: ti.template(), Hu: ti.template(),
                 Hv: ti.template(), Hw: ti.template(), slot: ti.i32, inv_h: float, nu: float,
                 bc: ti.template(), ub0: float, ub1: float, ub2: float):
    """H[slot] of every updated face (interior faces; face 0 too on periodic axes), m/s².

    Hu, Hv, Hw: fields of shape (2,) + face shape (this step's and the previous step's H;
    a runtime slot keeps one compiled kernel)."""
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        H = ti.static((Hu, Hv, Hw)[c])
        n = ti.static([f.shape[0], f.shape[1], f.shape[2]])
        lo = ti.static([(0 if kind(bc, c, 0) == PERIODIC else 1) if d == c else 0
                        for d in range(3)])
        hi = ti.static([n[d] - 1 if d == c else n[d] for d in range(3)])
        # the inside, where the 5-point reach stays in the field along every axis: direct
        # loads, no branches (k contiguous, innermost)
        i0 = ti.static(max(lo[0], 2))
        i1 = ti.static(max(i0, min(hi[0], n[0] - 2)))
        j0 = ti.static(max(lo[1], 2))
        j1 = ti.static(max(j0, min(hi[1], n[1] - 2)))
        k0 = ti.static(max(lo[2], 2))
        k1 = ti.static(max(k0, min(hi[2], n[2] - 2)))
        inside = ti.static((i1 - i0) * (j1 - j0) * (k1 - k0))
        ti.loop_config(serialize=ti.static(one_thread(inside, MOMENTUM)))
        for i in range(i0, i1):
            for j in range(j0, j1):
                # the flux through a face's upper k-side is the next face's lower one:
                # carried along the row (k innermost), each is computed once
                lo_k = upper_flux(u, v, w, c, bc, ub0, ub1, ub2, 2, i, j, k0 - 1)
                for k in range(k0, k1):
                    up_k = upper_flux(u, v, w, c, bc, ub0, ub1, ub2, 2, i, j, k)
                    H[slot, i, j, k] = rhs_at(u, v, w, c, bc, ub0, ub1, ub2, inv_h, nu, False,
                                              True, lo_k, up_k, i, j, k)
                    lo_k = up_k
        # the shell within two faces of a side: loads through the ghost rules. Rows that
        # cross the inside visit only their two ends, [lo, k0) then [k1, hi): one k loop that
        # jumps over the inside, so the guarded stencil is inlined once per component (with
        # a loop per end and one for the other rows, three times: the kernel then took about
        # 2 minutes to compile from an empty cache, now a few seconds)
        shell = ti.static((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]) - inside)
        ti.loop_config(serialize=ti.static(one_thread(shell, MOMENTUM)))
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                gap = 0
                if (i >= i0) & (i < i1) & (j >= j0) & (j < j1):
                    gap = k1 - k0
                for t in range(hi[2] - lo[2] - gap):
                    k = lo[2] + t
                    if k >= k0:
                        k += gap
                    H[slot, i, j, k] = rhs_at(u, v, w, c, bc, ub0, ub1, ub2, inv_h, nu,
                                              True, False, 0.0, 0.0, i, j, k)


@ti.kernel
def ab2_update(u: ti.template(), v: ti.template(), w: ti.template(), Hu: ti.template(),
               Hv: ti.template(), Hw: ti.template(), new: ti.i32, p: ti.template(),
               a_new: float, a_old: float, g_p: float, bc: ti.template()):
    """u += a_new H[new] - a_old H[1-new] - g_p (p[I] - p[I - e_c]) on the updated faces.

    a_new, a_old: s (AB2 weights × dt); g_p = dt/(ρ h), m³ s / kg."""
    old = 1 - new
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        H = ti.static((Hu, Hv, Hw)[c])
        n = ti.static([f.shape[0], f.shape[1], f.shape[2]])
        nc = ti.static(n[c] - 1)
        lo = ti.static([(0 if kind(bc, c, 0) == PERIODIC else 1) if d == c else 0
                        for d in range(3)])
        hi = ti.static([n[d] - 1 if d == c else n[d] for d in range(3)])
        e = ti.static([1 if d == c else 0 for d in range(3)])
        ti.loop_config(serialize=ti.static(one_thread(n[0] * n[1] * n[2], LIGHT)))
        for i in range(lo[0], hi[0]):
            for j in range(lo[1], hi[1]):
                for k in range(lo[2], hi[2]):
                    # the cell below the face; below face 0 (periodic) it is the last cell
                    im = i - e[0]
                    jm = j - e[1]
                    km = k - e[2]
                    if ti.static(lo[c] == 0):
                        if ti.static(c == 0):
                            im = ti.select(i == 0, nc - 1, im)
                        elif ti.static(c == 1):
                            jm = ti.select(j == 0, nc - 1, jm)
                        else:
                            km = ti.select(k == 0, nc - 1, km)
                    f[i, j, k] += a_new * H[new, i, j, k] - a_old * H[old, i, j, k] \
                        - g_p * (p[i, j, k] - p[im, jm, km])
