"""Stress-sampling kernels: pressure and velocity gradient at surface points, and the traction.

Grid layout (tifish/flow/grid.py): cubic cells of edge ``h``, lower corner ``x0``; ``p`` at
cell centres x0 + (i+½, j+½, k+½) h, the velocity component ``a`` on the faces normal to
``a`` (offset 0 along ``a``, ½ along the other two).

Velocity gradient G[a, b] = ∂u_a/∂x_b is first formed by the compact difference of two
neighbouring ``u_a`` values, which is second order at its own natural node:

- a == b: (u_a[I + e_a] − u_a[I]) / h at the cell centre I (offset ½, ½, ½);
- a != b: (u_a[I] − u_a[I − e_b]) / h at the cell edge I (offset 0 along a and b, ½ along
  the third axis);

and then interpolated trilinearly from those nodes to the point (second order too). Compact
differences are used rather than wider central ones because near an immersed body the stencil
should reach as few cells into the body (where the velocity is the forced one) as possible.
Node indices beyond the array are clamped (constant extrapolation); the stress surface sits
well inside the box, so this only guards against reading out of bounds.

Per-face inputs and outputs are NumPy arrays (Taichi ndarray arguments) of the runtime float
type: (F,3) vectors, (F,3,3) matrices, (F,) scalars.

Refinement: every point carries a level index; ``sample_stress`` processes only the points
whose level equals ``this_level`` and is called once per level with that level's fields, so
each point is sampled from the level chosen for it (the finest covering it). A uniform grid is
level 0.
"""

import taichi as ti

# Per-face arrays are ndarrays (NumPy arrays of the runtime float type), so one compiled
# kernel serves surfaces of any size; the grid fields stay templates.
VEC = ti.types.ndarray(dtype=ti.math.vec3, ndim=1)
MAT = ti.types.ndarray(dtype=ti.math.mat3, ndim=1)
SCALAR = ti.types.ndarray(ndim=1)


@ti.func
def _corner(corner, lo, fr):
    """Offset (3,) i32 and trilinear weight of corner 0..7 of the cell starting at lo."""
    c = ti.Vector([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
    wgt = 1.0
    for d in ti.static(range(3)):
        wgt *= ti.select(c[d] == 1, fr[d], 1.0 - fr[d])
    return c, wgt


@ti.func
def _trilinear_cells(f: ti.template(), s):
    """Trilinear value of the cell-centred field f at grid coordinates s = (x − x0)/h."""
    t = s - 0.5
    lo = ti.floor(t, ti.i32)
    fr = t - lo
    hi = ti.Vector([f.shape[0] - 1, f.shape[1] - 1, f.shape[2] - 1])
    acc = 0.0
    # A run-time corner loop (not ti.static): the same arithmetic, an eighth of the code to
    # compile (the kernel unrolls nine gradient components).
    for corner in range(8):
        c, wgt = _corner(corner, lo, fr)
        I = ti.math.clamp(lo + c, 0, hi)
        acc += wgt * f[I]
    return acc


@ti.func
def _trilinear_face(fa: ti.template(), a: ti.template(), s):
    """Trilinear value of the face component fa = u_a at grid coordinates s."""
    off = ti.Vector([0.5, 0.5, 0.5])
    off[a] = 0.0
    t = s - off
    lo = ti.floor(t, ti.i32)
    fr = t - lo
    hi = ti.Vector([fa.shape[0] - 1, fa.shape[1] - 1, fa.shape[2] - 1])
    acc = 0.0
    for corner in range(8):
        c, wgt = _corner(corner, lo, fr)
        I = ti.math.clamp(lo + c, 0, hi)
        acc += wgt * fa[I]
    return acc


@ti.func
def _gradient_component(fa: ti.template(), a: ti.template(), b: ti.template(), s, inv_h):
    """Trilinear ∂u_a/∂x_b at grid coordinates s from the compact differences of fa = u_a."""
    # Offsets of the difference nodes (see the module docstring) and their index ranges.
    off = ti.Vector([0.5, 0.5, 0.5])
    lo_idx = ti.Vector([0, 0, 0])
    # Cell counts along each axis: the face field is one longer along a.
    n = ti.Vector([fa.shape[0], fa.shape[1], fa.shape[2]])
    n[a] -= 1
    hi_idx = n - 1
    if ti.static(a != b):
        off[a] = 0.0
        off[b] = 0.0
        hi_idx[a] = n[a]          # edges along a: the n_a + 1 face positions
        lo_idx[b] = 1             # interior edges along b: both neighbours exist
        hi_idx[b] = n[b] - 1
    t = s - off
    lo = ti.floor(t, ti.i32)
    fr = t - lo
    acc = 0.0
    for corner in range(8):
        c, wgt = _corner(corner, lo, fr)
        I = ti.math.clamp(lo + c, lo_idx, hi_idx)
        e = ti.Vector([0, 0, 0])
        d = 0.0
        if ti.static(a == b):
            e[a] = 1
            d = fa[I + e] - fa[I]
        else:
            e[b] = 1
            d = fa[I] - fa[I - e]
        acc += wgt * d
    return acc * inv_h


@ti.kernel
def sample_stress(p: ti.template(), u: ti.template(), v: ti.template(), w: ti.template(),
                  points: VEC, level: ti.types.ndarray(dtype=ti.i32, ndim=1),
                  this_level: ti.i32, x0: ti.math.vec3, h: float, p_out: SCALAR,
                  grad_out: MAT, vel_out: VEC):
    """Pressure (Pa), velocity gradient (1/s) and velocity (m/s) at the points of level
    ``this_level``.

    p, u, v, w: the level's fields (grid layout above). points: (F,3) array, world m.
    level: (F,) int32. x0: the level's lower corner (m); h: its cell edge (m).
    p_out: (F,) array; grad_out: (F,3,3) array, grad_out[f, a, b] = ∂u_a/∂x_b;
    vel_out: (F,3) array (for the momentum flux through the surface).
    Points of other levels are left untouched.
    """
    inv_h = 1.0 / h
    for f in range(points.shape[0]):
        if level[f] == this_level:
            s = (points[f] - x0) * inv_h
            p_out[f] = _trilinear_cells(p, s)
            g = ti.Matrix.zero(float, 3, 3)
            for b in ti.static(range(3)):
                g[0, b] = _gradient_component(u, 0, b, s, inv_h)
                g[1, b] = _gradient_component(v, 1, b, s, inv_h)
                g[2, b] = _gradient_component(w, 2, b, s, inv_h)
            grad_out[f] = g
            vel_out[f] = ti.Vector([_trilinear_face(u, 0, s), _trilinear_face(v, 1, s),
                                    _trilinear_face(w, 2, s)])


@ti.kernel
def traction_forces(p_s: SCALAR, grad_s: MAT, normals: VEC, areas: SCALAR, mu: float,
                    pressure_force: VEC, viscous_force: VEC):
    """Face forces (N) of the traction (−p I + µ(∇u + ∇uᵀ))·n over each face's area.

    p_s (F,), grad_s (F,3,3): sampled by `sample_stress`; normals (F,3) unit, pointing into
    the fluid; areas (F,) m²; mu: dynamic viscosity, Pa s.
    pressure_force[f] = −p n A and viscous_force[f] = µ (G + Gᵀ) n A, both (F,3) N.
    """
    for f in range(normals.shape[0]):
        n = normals[f]
        g = grad_s[f]
        pressure_force[f] = -p_s[f] * areas[f] * n
        viscous_force[f] = mu * areas[f] * ((g + g.transpose()) @ n)


@ti.kernel
def momentum_flux(vel: VEC, surface_velocity: VEC, normals: VEC, areas: SCALAR, rho: float,
                  flux_force: VEC):
    """flux_force[f] = −ρ u ((u − w_s)·n) A (N): momentum carried out of the surface.

    vel (F,3): fluid velocity sampled at the faces; surface_velocity (F,3): velocity of the
    surface itself (m/s; zero for a fixed surface); rho: density, kg/m³. The force on what the
    surface encloses, in a steady or slowly varying flow, is the traction plus this term
    (momentum balance of the fluid between the body and the surface).
    """
    for f in range(normals.shape[0]):
        u = vel[f]
        flux_force[f] = -rho * areas[f] * (u - surface_velocity[f]).dot(normals[f]) * u


@ti.kernel
def add_uniform(face: ti.template(), value: float):
    """face += value on every face of one velocity component (m/s).

    Used by the stress validation cases to hold the mean flow of a periodic box: a uniform
    body force that returns the momentum the immersed body takes out.
    """
    for I in ti.grouped(face):
        face[I] += value
