"""Immersed-boundary kernels: regularised delta functions, interpolation and spreading.

Layout (docs/interfaces.md, flow grid): cubic cells of side ``h``, lower corner ``x0``; the face
component ``d`` (0 = u, 1 = v, 2 = w) with index ``(i, j, k)`` sits at
``x0 + ((i, j, k) + offset_d) h`` where ``offset_d`` is ½ in the two directions other than ``d``
and 0 along ``d``.

The regularised delta is the tensor product ``δ_h(x) = φ(x/h) φ(y/h) φ(z/h) / h³`` of a 1D
kernel ``φ``: Roma, Pellegrini & Canu (1999) three-point (support 3 h) or Peskin (2002)
four-point (support 4 h). Both satisfy Σ φ(r - j) = 1 and Σ (r - j) φ(r - j) = 0 for every shift
``r`` (so constants and linear fields are reproduced), and Σ φ² = const (1/2 for Roma, 3/8 for
Peskin: the interpolation weight does not depend on where a point sits relative to the grid).

Interpolation ``U(X) = Σ_faces u φφφ`` and spreading ``f_face += Σ_p F_p ΔV_p φφφ / h³`` are
adjoint: ``Σ_p U_p·F_p ΔV_p = Σ_faces u·f h³`` (tests/test_ib.py checks it). Face indices
outside the array are skipped (a body must keep its kernel support inside the domain; periodic
wrapping is not needed by any case here).

Kernels take fields and scalars only; the support width is a compile-time constant (3 or 4).
"""

import taichi as ti

from tifish.kernels.threads import LIGHT, POINT, one_thread, serial_scatter

ROMA3 = 3
PESKIN4 = 4
KERNELS = {"roma3": ROMA3, "peskin4": PESKIN4}

# Offsets of the face components in cell units (u, v, w).
FACE_OFFSETS = ((0.0, 0.5, 0.5), (0.5, 0.0, 0.5), (0.5, 0.5, 0.0))


@ti.func
def phi_roma3(r):
    """Roma et al. (1999) three-point kernel of the distance r in cells."""
    a = ti.abs(r)
    out = 0.0
    if a <= 0.5:
        out = (1.0 + ti.sqrt(1.0 - 3.0 * a * a)) / 3.0
    elif a <= 1.5:
        b = 1.0 - a
        out = (5.0 - 3.0 * a - ti.sqrt(ti.max(1.0 - 3.0 * b * b, 0.0))) / 6.0
    return out


@ti.func
def phi_peskin4(r):
    """Peskin (2002) four-point kernel (the cosine-free, Σφ² = 3/8 one) of r in cells."""
    a = ti.abs(r)
    out = 0.0
    if a <= 1.0:
        out = (3.0 - 2.0 * a + ti.sqrt(ti.max(1.0 + 4.0 * a - 4.0 * a * a, 0.0))) / 8.0
    elif a <= 2.0:
        out = (5.0 - 2.0 * a - ti.sqrt(ti.max(-7.0 + 12.0 * a - 4.0 * a * a, 0.0))) / 8.0
    return out


def _kernel_func(width: int):
    """The 1D kernel of a support width (a Python-level choice, resolved at compile time)."""
    if width == ROMA3:
        return phi_roma3
    if width == PESKIN4:
        return phi_peskin4
    raise ValueError(f"kernel width must be 3 (Roma) or 4 (Peskin), not {width}")




@ti.kernel
def phi_table(r: ti.types.ndarray(), out: ti.types.ndarray(), width: ti.template()):
    """Evaluate the 1D kernel at the distances r (cells) into out (same shape); for tests."""
    for i in range(r.shape[0]):
        out[i] = ti.static(_kernel_func(width))(r[i])


@ti.func
def _stencils(x, x0, h, width: ti.template()):
    """The 1D supports of the point x (m) along every axis, for both face offsets there.

    Along axis d the faces of component d sit on cell boundaries (offset 0) and those of the
    other two components at cell centres (offset ½), so three components need only these two
    supports per axis: 6 sets of ``width`` kernel values, not 9. Returns (lo_on, lo_mid,
    w_on, w_mid): first grid indices (3,) and weights (3, width) for offsets 0 and ½."""
    s = (x - x0) / h
    lo_on = ti.Vector([0, 0, 0])
    lo_mid = ti.Vector([0, 0, 0])
    w_on = ti.Matrix.zero(float, 3, width)
    w_mid = ti.Matrix.zero(float, 3, width)
    for d in ti.static(range(3)):
        # the kernel covers lo .. lo + width - 1
        lo_on[d] = ti.floor(s[d] - 0.5 * width + 1.0, ti.i32)
        lo_mid[d] = ti.floor(s[d] - 0.5 * width + 0.5, ti.i32)
        for a in ti.static(range(width)):
            w_on[d, a] = ti.static(_kernel_func(width))(s[d] - (lo_on[d] + a))
            w_mid[d, a] = ti.static(_kernel_func(width))(s[d] - 0.5 - (lo_mid[d] + a))
    return lo_on, lo_mid, w_on, w_mid


@ti.func
def _support(comp: ti.template(), st, width: ti.template()):
    """First grid index (3,) and 1D weights (3, width) of face component ``comp`` from the
    `_stencils` of a point: offset 0 along comp, ½ along the other two axes."""
    lo_on, lo_mid, w_on, w_mid = st
    lo = lo_mid
    w = w_mid
    lo[comp] = lo_on[comp]
    for a in ti.static(range(width)):
        w[comp, a] = w_on[comp, a]
    return lo, w


@ti.func
def _inside(face: ti.template(), lo, width: ti.template()):
    """The whole support lo .. lo + width - 1 lies inside the face array (the common case:
    one test instead of one per grid point)."""
    return (lo[0] >= 0) & (lo[1] >= 0) & (lo[2] >= 0) & (lo[0] + width <= face.shape[0]) \
        & (lo[1] + width <= face.shape[1]) & (lo[2] + width <= face.shape[2])


@ti.func
def _interpolate_one(face: ti.template(), comp: ti.template(), st, width: ti.template()):
    lo, w = _support(comp, st, width)
    acc = 0.0
    if _inside(face, lo, width):
        for a, b in ti.static(ti.ndrange(width, width)):
            row = 0.0
            for c in ti.static(range(width)):
                row += w[2, c] * face[lo[0] + a, lo[1] + b, lo[2] + c]
            acc += w[0, a] * w[1, b] * row
    else:
        n = ti.Vector([face.shape[0], face.shape[1], face.shape[2]])
        for a, b, c in ti.ndrange(width, width, width):
            idx = lo + ti.Vector([a, b, c])
            if 0 <= idx[0] < n[0] and 0 <= idx[1] < n[1] and 0 <= idx[2] < n[2]:
                acc += w[0, a] * w[1, b] * w[2, c] * face[idx]
    return acc


@ti.func
def _spread_one(face: ti.template(), comp: ti.template(), st, amount, width: ti.template()):
    lo, w = _support(comp, st, width)
    if _inside(face, lo, width):
        for a, b in ti.static(ti.ndrange(width, width)):
            wab = amount * w[0, a] * w[1, b]
            for c in ti.static(range(width)):
                face[lo[0] + a, lo[1] + b, lo[2] + c] += wab * w[2, c]
    else:
        n = ti.Vector([face.shape[0], face.shape[1], face.shape[2]])
        for a, b, c in ti.ndrange(width, width, width):
            idx = lo + ti.Vector([a, b, c])
            if 0 <= idx[0] < n[0] and 0 <= idx[1] < n[1] and 0 <= idx[2] < n[2]:
                face[idx] += amount * w[0, a] * w[1, b] * w[2, c]


@ti.kernel
def interpolate_face(face: ti.template(), points: ti.template(), out: ti.template(),
                     comp: ti.template(), x0: ti.math.vec3, h: float, width: ti.template()):
    """out[p][comp] = Σ face[i,j,k] φφφ: face component ``comp`` at the points.

    face: scalar field of one face component; points: (P,) vec3 field, m;
    out: (P,) vec3 field, its component ``comp`` is overwritten (m/s for a velocity).
    """
    ti.loop_config(serialize=ti.static(one_thread(points.shape, POINT / 3)))
    for p in range(points.shape[0]):
        out[p][comp] = _interpolate_one(face, comp, _stencils(points[p], x0, h, width), width)


@ti.kernel
def spread_face(force: ti.template(), volume: ti.template(), points: ti.template(),
                face: ti.template(), comp: ti.template(), x0: ti.math.vec3, h: float,
                scale: float, width: ti.template()):
    """face[i,j,k] += scale Σ_p force[p][comp] volume[p] φφφ / h³.

    force: (P,) vec3 field (a force per unit mass or volume); volume: (P,) point volumes, m³;
    face: the face component field, incremented in place (points overlap: atomic adds on a
    GPU, one thread on the CPU, see `threads.serial_scatter`);
    scale: a factor such as the time step, so the spread term lands directly on a velocity.
    """
    inv_h3 = 1.0 / (h * h * h)
    ti.loop_config(serialize=ti.static(serial_scatter()))
    for p in range(points.shape[0]):
        _spread_one(face, comp, _stencils(points[p], x0, h, width),
                    scale * force[p][comp] * volume[p] * inv_h3, width)


@ti.kernel
def interpolate_faces(u: ti.template(), v: ti.template(), w: ti.template(),
                      points: ti.template(), out: ti.template(), x0: ti.math.vec3, h: float,
                      width: ti.template()):
    """out[p] = (I[u], I[v], I[w])(X_p): all three face components in one pass over the points
    (the same sums as three `interpolate_face` calls, one launch and 6 kernel-value sets
    instead of three launches and 9 sets)."""
    ti.loop_config(serialize=ti.static(one_thread(points.shape, POINT)))
    for p in range(points.shape[0]):
        st = _stencils(points[p], x0, h, width)
        out[p] = ti.Vector([_interpolate_one(u, 0, st, width),
                            _interpolate_one(v, 1, st, width),
                            _interpolate_one(w, 2, st, width)])


@ti.kernel
def spread_faces(force: ti.template(), volume: ti.template(), points: ti.template(),
                 u: ti.template(), v: ti.template(), w: ti.template(), x0: ti.math.vec3,
                 h: float, scale: float, width: ti.template()):
    """(u, v, w) += scale Σ_p force[p] volume[p] δ_h: the three `spread_face` calls in one.

    Speed (128³ bench sphere, 38 800 points, float32, 2-core CPU): 20 ms with atomic adds on
    two threads and 27 kernel values per point; 12 ms with the 18 shared values and one bounds
    test per support; 3.8 ms with those on one thread, where the adds need no atomics."""
    inv_h3 = 1.0 / (h * h * h)
    ti.loop_config(serialize=ti.static(serial_scatter()))
    for p in range(points.shape[0]):
        st = _stencils(points[p], x0, h, width)
        amount = scale * force[p] * volume[p] * inv_h3
        _spread_one(u, 0, st, amount[0], width)
        _spread_one(v, 1, st, amount[1], width)
        _spread_one(w, 2, st, amount[2], width)


@ti.kernel
def direct_forcing(target: ti.template(), current: ti.template(), gain: ti.template(),
                   force: ti.template(), total: ti.template(), inv_dt: float, first: ti.i32):
    """force = (target - current) / (dt gain) and total += force (total = force when
    ``first``: the step's first pass, which saves a separate fill), per point and component.

    gain: (P,) vec3, the diagonal scaling (1 for plain direct forcing; the row sums of the
    interpolate-spread operator for the preconditioned passes), m/s².
    """
    ti.loop_config(serialize=ti.static(one_thread(force.shape, LIGHT)))
    for p in range(force.shape[0]):
        f = (target[p] - current[p]) * inv_dt / gain[p]
        force[p] = f
        if first:
            total[p] = f
        else:
            total[p] += f


@ti.kernel
def accumulate(total: ti.template(), vec: ti.template(), scale: float):
    """total += scale vec per point (vec3 fields of one shape): sums a forcing over the steps
    on the device (`tifish.run.loads.IBLoad`), so a step copies nothing to the host."""
    ti.loop_config(serialize=ti.static(one_thread(vec.shape, LIGHT)))
    for p in range(vec.shape[0]):
        total[p] += scale * vec[p]


@ti.kernel
def remove_rigid(force: ti.template(), total: ti.template(), points: ti.template(),
                 centre: ti.math.vec3, shift: ti.math.vec3, spin: ti.math.vec3):
    """force -= shift + spin × (X - centre), and the same from total, per point: takes a rigid
    (uniform plus rotational) part out of a forcing, m/s² (shift) and 1/s² (spin)."""
    ti.loop_config(serialize=ti.static(one_thread(force.shape, LIGHT)))
    for p in range(force.shape[0]):
        d = shift + spin.cross(points[p] - centre)
        force[p] -= d
        total[p] -= d


@ti.kernel
def remove_profile(force: ti.template(), total: ti.template(), gain: ti.template(),
                   shift: ti.math.vec3, scale: ti.math.vec3):
    """force -= shift + scale gain (per component), and the same from total: takes a part
    uniform plus proportional to the interpolate-spread row sums out of a forcing, m/s²
    (shift; scale likewise, gain is dimensionless). For the free body (`tifish.body.free`)."""
    ti.loop_config(serialize=ti.static(one_thread(force.shape, LIGHT)))
    for p in range(force.shape[0]):
        d = shift + scale * gain[p]
        force[p] -= d
        total[p] -= d


@ti.kernel
def weighted_product_sum(vec: ti.template(), gain: ti.template(),
                         volume: ti.template()) -> ti.math.vec3:
    """Σ_p vec[p] gain[p] volume[p] per component (the momentum a spread forcing adds to the
    velocity sampled back at the points, gain = the row sums of the interpolate-spread)."""
    acc = ti.math.vec3(0.0)
    ti.loop_config(serialize=ti.static(one_thread(vec.shape, LIGHT)))
    for p in range(vec.shape[0]):
        acc += vec[p] * gain[p] * volume[p]
    return acc


@ti.kernel
def weighted_sum(vec: ti.template(), volume: ti.template()) -> ti.math.vec3:
    """Σ_p vec[p] volume[p] (for the total force or the internal momentum of a body)."""
    acc = ti.math.vec3(0.0)
    ti.loop_config(serialize=ti.static(one_thread(vec.shape, LIGHT)))
    for p in range(vec.shape[0]):
        acc += vec[p] * volume[p]
    return acc


@ti.kernel
def weighted_moment(vec: ti.template(), volume: ti.template(), points: ti.template(),
                    centre: ti.math.vec3) -> ti.math.vec3:
    """Σ_p (X_p - centre) × vec[p] volume[p] (torque of point forces about ``centre``)."""
    acc = ti.math.vec3(0.0)
    ti.loop_config(serialize=ti.static(one_thread(vec.shape, LIGHT)))
    for p in range(vec.shape[0]):
        acc += (points[p] - centre).cross(vec[p]) * volume[p]
    return acc


@ti.kernel
def max_abs_diff(a: ti.template(), b: ti.template()) -> float:
    """max_p |a[p] - b[p]|_∞ (the slip left at the points after forcing, m/s)."""
    m = 0.0
    ti.loop_config(serialize=ti.static(one_thread(a.shape, LIGHT)))
    for p in range(a.shape[0]):
        d = a[p] - b[p]
        ti.atomic_max(m, ti.max(ti.abs(d[0]), ti.abs(d[1]), ti.abs(d[2])))
    return m


@ti.kernel
def face_sum(face: ti.template()) -> float:
    """Σ over all faces of one component (for tests of spreading)."""
    acc = 0.0
    for I in ti.grouped(face):
        acc += face[I]
    return acc
