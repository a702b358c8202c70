"""The fluid's kinetic energy and viscous dissipation, cell by cell, inside and outside a body.

Per cell (edge h, volume h³) from the MAC face velocities:

    e   = ½ ρ |u|² h³                   |u|² = Σ_a the mean of u_a² over the cell's two
                                         a-faces (so Σ e is the solver's own energy norm,
                                         ½ ρ h³ Σ_faces u², in which the projection is
                                         orthogonal)
    Φ   = 2 µ S:S h³,  S = ½ (∇u + ∇uᵀ)  diagonal of S from the cell's own two faces,
                                         each off-diagonal S_ab² the mean over the cell's
                                         four a-b edges of the compact edge differences

(the MAC grid's own places for each derivative: the sum over the box is the discrete
viscous operator's dissipation, µ Σ |∇_h u|² h³, for a divergence-free field in a closed or
periodic box; central differences of cell-centred means would smear a skin's shear layer
over 2h and miss a third of it at 20 cells per body length). Beside a no-slip wall the
tangential velocity's image is its negative; a periodic axis wraps.

each weighted by the cell's fraction outside the body, ``outside`` (2³ sub-points per cell
tested against the body's elliptical sections, `inside_fraction`), so the energy budget
of the fluid around a swimming body can be taken without its interior, which moves with
the body and whose energy is the body's. Both the outside and the whole-box sums come back:
columns (e_out, Φ_out, e_all, Φ_all) of one partial row per i-plane (uniform grid) or per
block (a hierarchy's level), summed on the host in float64.

The body (stations k = 0..S-1, world frame): centreline points ``X`` (S,3), lateral and
dorsal unit vectors ``lat``, ``dor`` (S,3), half-width ``a`` and half-height ``b`` (S,);
a point belongs to the nearest centreline segment and is inside when its lateral and
dorsal offsets from that segment's nearest point fall inside the ellipse interpolated
there (beyond the snout or the tail it is outside: the skin's caps are flat). ``box``
(2,3) bounds the body (cells outside it skip the search).
"""
import taichi as ti

nd = ti.types.ndarray()


@ti.func
def inside_point(x, X: ti.template(), lat: ti.template(), dor: ti.template(),
                 a: ti.template(), b: ti.template(), S):
    """1.0 when the point x (3-vector, f64) is inside the body, else 0.0."""
    best = 1e300
    kb = 0
    tb = 0.0
    raw = 0.0
    for k in range(S - 1):
        p0 = ti.Vector([X[k, 0], X[k, 1], X[k, 2]])
        seg = ti.Vector([X[k + 1, 0], X[k + 1, 1], X[k + 1, 2]]) - p0
        L2 = seg.dot(seg)
        tau = (x - p0).dot(seg) / ti.max(L2, 1e-300)
        tc = ti.min(ti.max(tau, 0.0), 1.0)
        d = x - (p0 + tc * seg)
        dist = d.dot(d)
        if dist < best:
            best = dist
            kb = k
            tb = tc
            raw = tau
    out = 0.0
    beyond = (kb == 0 and raw < 0.0) or (kb == S - 2 and raw > 1.0)
    if not beyond:
        k = kb
        p0 = ti.Vector([X[k, 0], X[k, 1], X[k, 2]])
        p1 = ti.Vector([X[k + 1, 0], X[k + 1, 1], X[k + 1, 2]])
        d = x - (p0 + tb * (p1 - p0))
        nl = (1.0 - tb) * ti.Vector([lat[k, 0], lat[k, 1], lat[k, 2]]) \
            + tb * ti.Vector([lat[k + 1, 0], lat[k + 1, 1], lat[k + 1, 2]])
        nd_ = (1.0 - tb) * ti.Vector([dor[k, 0], dor[k, 1], dor[k, 2]]) \
            + tb * ti.Vector([dor[k + 1, 0], dor[k + 1, 1], dor[k + 1, 2]])
        aa = (1.0 - tb) * a[k] + tb * a[k + 1]
        bb = (1.0 - tb) * b[k] + tb * b[k + 1]
        if aa > 0.0 and bb > 0.0:
            q1 = d.dot(nl) / aa
            q2 = d.dot(nd_) / bb
            if q1 * q1 + q2 * q2 <= 1.0:
                out = 1.0
    return out


@ti.func
def outside_fraction(c, h, X: ti.template(), lat: ti.template(), dor: ti.template(),
                     a: ti.template(), b: ti.template(), S, box: ti.template()):
    """Fraction of the cell of centre c (f64 3-vector) and edge h outside the body (2³
    sub-points at ±h/4)."""
    frac = 1.0
    if S >= 2:
        near = True
        for q in ti.static(range(3)):
            if c[q] + 0.5 * h < box[0, q] or c[q] - 0.5 * h > box[1, q]:
                near = False
        if near:
            n_in = 0.0
            for sub in range(8):
                x = c + 0.25 * h * ti.Vector([2.0 * (sub // 4) - 1.0, 2.0 * (sub // 2 % 2) - 1.0,
                                              2.0 * (sub % 2) - 1.0])
                n_in += inside_point(x, X, lat, dor, a, b, S)
            frac = 1.0 - 0.125 * n_in
    return frac


@ti.func
def image(i, n, periodic):
    """(index, sign) of cell index i along an axis of n cells: itself inside, the periodic
    copy, or the no-slip wall's mirror image (sign −1) outside."""
    j, sign = i, 1.0
    if i < 0:
        j = i + n
        if not periodic:
            j, sign = -1 - i, -1.0
    elif i > n - 1:
        j = i - n
        if not periodic:
            j, sign = 2 * n - 1 - i, -1.0
    return j, sign


# --- face readers: get(f0, f1, f2, lay, ctx, c, i, j, k) -> component c's face (f64) ------
# The component c is a runtime value, so `cell_terms` walks components, pairs and edges in
# runtime loops and inlines each reader a few times only (the kernels' compile time).
@ti.func
def grid_face(f0: ti.template(), f1: ti.template(), f2: ti.template(), lay: ti.template(),
              ctx, c, i, j, k):
    """Uniform grid (tifish.flow.grid): ctx = (nx, ny, nz, periodic x, y, z)."""
    idx = ti.Vector([i, j, k])
    sign = 1.0
    for a in ti.static(range(3)):
        if a != c:
            q, sg = image(idx[a], ctx[a], ctx[3 + a] != 0)
            idx[a] = q
            sign *= sg
    v = 0.0
    if c == 0:
        v = ti.cast(f0[idx[0], idx[1], idx[2]], ti.f64)
    elif c == 1:
        v = ti.cast(f1[idx[0], idx[1], idx[2]], ti.f64)
    else:
        v = ti.cast(f2[idx[0], idx[1], idx[2]], ti.f64)
    return sign * v


@ti.func
def block_face(f0: ti.template(), f1: ti.template(), f2: ti.template(), lay: ti.template(),
               ctx, c, i, j, k):
    """A hierarchy's level (ghosted local indices; ghosts filled): ctx = (block slot, global
    cell index of local index 0 along x, y, z, the level's cells along x, y, z, periodic
    x, y, z). Beyond a wall the no-slip image of the first interior face."""
    idx = ti.Vector([i, j, k])
    sign = 1.0
    for a in ti.static(range(3)):
        if a != c:
            G = ctx[1 + a] + idx[a]
            q, sg = image(G, ctx[4 + a], ctx[7 + a] != 0)
            if sg < 0.0:
                idx[a] = q - ctx[1 + a]
                sign *= sg
    at = (ctx[0] * lay[1 + c, 0] + idx[0] * lay[1 + c, 1] + idx[1] * lay[1 + c, 2]
          + idx[2] * lay[1 + c, 3])
    v = 0.0
    if c == 0:
        v = ti.cast(f0[at], ti.f64)
    elif c == 1:
        v = ti.cast(f1[at], ti.f64)
    else:
        v = ti.cast(f2[at], ti.f64)
    return sign * v


@ti.func
def cell_terms(get: ti.template(), f0: ti.template(), f1: ti.template(), f2: ti.template(),
               lay: ti.template(), ctx, i, j, k, h, strain):
    """(|u|², 2 S:S) of cell (i, j, k) (module docstring); S:S only where ``strain`` ≠ 0
    (0 otherwise)."""
    inv = 1.0 / h
    q2 = 0.0
    ss = 0.0
    for c in range(3):
        e = ti.Vector([int(c == 0), int(c == 1), int(c == 2)])
        lo = get(f0, f1, f2, lay, ctx, c, i, j, k)
        hi = get(f0, f1, f2, lay, ctx, c, i + e[0], j + e[1], k + e[2])
        q2 += 0.5 * (lo * lo + hi * hi)
        ss += (hi - lo) * (hi - lo) * inv * inv
    off = 0.0
    if strain != 0:
        for pair in range(3):
            # the pair (a, b) = (0, 1), (0, 2), (1, 2); its four edges around the cell
            a = ti.select(pair == 2, 1, 0)
            b = ti.select(pair == 0, 1, 2)
            ea = ti.Vector([int(a == 0), int(a == 1), int(a == 2)])
            eb = ti.Vector([int(b == 0), int(b == 1), int(b == 2)])
            for corner in range(4):
                o = ti.Vector([i, j, k]) + (corner // 2) * ea + (corner % 2) * eb
                ma, mb = o - ea, o - eb
                # ∂u_a/∂x_b + ∂u_b/∂x_a at the edge through the corner o
                sab = 0.5 * ((get(f0, f1, f2, lay, ctx, a, o[0], o[1], o[2])
                              - get(f0, f1, f2, lay, ctx, a, mb[0], mb[1], mb[2]))
                             + (get(f0, f1, f2, lay, ctx, b, o[0], o[1], o[2])
                                - get(f0, f1, f2, lay, ctx, b, ma[0], ma[1], ma[2]))) * inv
                off += 0.25 * sab * sab
    return q2, 2.0 * (ss * ti.select(strain != 0, 1.0, 0.0) + 2.0 * off)


@ti.kernel
def grid_energy(u: ti.template(), v: ti.template(), w: ti.template(), h: ti.f64,
                origin: nd, periodic: nd, rho: ti.f64, mu: ti.f64, X: nd, lat: nd, dor: nd,
                a: nd, b: nd, S: ti.i32, box: nd, strain: ti.i32, partial: nd):
    """partial[i, :] = (e_out, Φ_out, e_all, Φ_all) over the cells of plane i (J, W)."""
    nx, ny, nz = ti.static(u.shape[0] - 1, u.shape[1], u.shape[2])
    for i in range(nx):
        ctx = ti.Vector([nx, ny, nz, periodic[0], periodic[1], periodic[2]])
        acc = ti.Vector([0.0, 0.0, 0.0, 0.0])
        vol = h * h * h
        for j, k in ti.ndrange(ny, nz):
            uu, ss = cell_terms(grid_face, u, v, w, periodic, ctx, i, j, k, h, strain)
            e = 0.5 * rho * uu * vol
            phi = mu * ss * vol
            c = ti.Vector([origin[0] + (i + 0.5) * h, origin[1] + (j + 0.5) * h,
                           origin[2] + (k + 0.5) * h])
            f = outside_fraction(c, h, X, lat, dor, a, b, S, box)
            acc += ti.Vector([f * e, f * phi, e, phi])
        for q in ti.static(range(4)):
            partial[i, q] = acc[q]


@ti.kernel
def block_energy(u0: nd, u1: nd, u2: nd, lay: nd, mask: nd, blocks: nd, nb: ti.i32,
                 B: ti.i32, g: ti.i32, h: ti.f64, origin: nd, cells: nd, periodic: nd,
                 rho: ti.f64, mu: ti.f64, X: nd, lat: nd, dor: nd, a: nd, b: nd,
                 S: ti.i32, box: nd, strain: ti.i32, partial: nd):
    """partial[s, :] = (e_out, Φ_out, e_all, Φ_all) over block s's interior cells where
    ``mask`` ≠ 0 (the level's valid cells: not covered by a finer level). Ghost faces must be
    filled (`AMRFlow.synchronise_velocity`)."""
    n = B + 2 * g
    for s in range(nb):
        ctx = ti.Vector([s, blocks[s, 0] * B - g, blocks[s, 1] * B - g, blocks[s, 2] * B - g,
                         cells[0], cells[1], cells[2], periodic[0], periodic[1], periodic[2]])
        acc = ti.Vector([0.0, 0.0, 0.0, 0.0])
        vol = h * h * h
        for i0, j0, k0 in ti.ndrange(B, B, B):
            i, j, k = i0 + g, j0 + g, k0 + g
            if mask[((s * n + i) * n + j) * n + k] != 0:
                uu, ss = cell_terms(block_face, u0, u1, u2, lay, ctx, i, j, k, h, strain)
                e = 0.5 * rho * uu * vol
                phi = mu * ss * vol
                c = ti.Vector([origin[0] + (ctx[1] + i + 0.5) * h,
                               origin[1] + (ctx[2] + j + 0.5) * h,
                               origin[2] + (ctx[3] + k + 0.5) * h])
                f = outside_fraction(c, h, X, lat, dor, a, b, S, box)
                acc += ti.Vector([f * e, f * phi, e, phi])
        for q in ti.static(range(4)):
            partial[s, q] = acc[q]
