"""Reductions over the grid (one fused pass each), returned to Python as floats."""

import taichi as ti

from tifish.kernels.readback import scratch
from tifish.kernels.stencil import PERIODIC, kind
from tifish.kernels.threads import LIGHT, one_thread

def _scratch():
    return scratch(4)


@ti.kernel
def _max_abs(a: ti.template(), out: ti.template()):
    out[0] = 0.0
    ti.loop_config(serialize=ti.static(one_thread(a.shape, LIGHT / 2)))
    for i in range(a.shape[0]):
        m = a[0, 0, 0] * 0.0
        for j, k in ti.ndrange(a.shape[1], a.shape[2]):
            m = ti.max(m, ti.abs(a[i, j, k]))
        ti.atomic_max(out[0], ti.cast(m, ti.f64))


def max_abs(a) -> float:
    """max |a| over a field."""
    out = _scratch()
    _max_abs(a, out)
    return float(out[0])


@ti.kernel
def _max_speed_sum(u: ti.template(), v: ti.template(), w: ti.template(), out: ti.template()):
    out[0] = 0.0
    ti.loop_config(serialize=ti.static(one_thread(w.shape, LIGHT)))
    for i in range(w.shape[0]):
        m = u[0, 0, 0] * 0.0
        for j in range(w.shape[1]):
            for k in range(w.shape[2] - 1):
                s = ti.max(ti.abs(u[i, j, k]), ti.abs(u[i + 1, j, k])) \
                    + ti.max(ti.abs(v[i, j, k]), ti.abs(v[i, j + 1, k])) \
                    + ti.max(ti.abs(w[i, j, k]), ti.abs(w[i, j, k + 1]))
                m = ti.max(m, s)
        ti.atomic_max(out[0], ti.cast(m, ti.f64))


def max_speed_sum(u, v, w) -> float:
    """max over cells of Σ_a max(|u_a| on the cell's two a-faces), m/s (the CFL speed)."""
    out = _scratch()
    _max_speed_sum(u, v, w, out)
    return float(out[0])


@ti.kernel
def _face_energy(u: ti.template(), v: ti.template(), w: ti.template(), bc: ti.template(),
                 out: ti.template()):
    out[0] = 0.0
    for c in ti.static(range(3)):
        f = ti.static((u, v, w)[c])
        n = ti.static(f.shape[c] - 1)
        per = ti.static(kind(bc, c, 0) == PERIODIC)
        ti.loop_config(serialize=ti.static(one_thread(f.shape, LIGHT)))
        for I in ti.grouped(f):
            wgt = 1.0
            if I[c] == 0 or I[c] == n:
                # periodic: the last face repeats the first; walls: half a control volume
                wgt = ti.select(per, ti.select(I[c] == n, 0.0, 1.0), 0.5)
            out[0] += wgt * ti.cast(f[I], ti.f64) ** 2


def face_energy(u, v, w, bc: int) -> float:
    """Σ over the distinct faces of u_c² (m²/s²); boundary faces of walls count half."""
    out = _scratch()
    _face_energy(u, v, w, bc, out)
    return float(out[0])


@ti.kernel
def _sum(a: ti.template(), out: ti.template()):
    out[0] = 0.0
    ti.loop_config(serialize=ti.static(one_thread(a.shape, LIGHT)))
    for I in ti.grouped(a):
        out[0] += ti.cast(a[I], ti.f64)


def total(a) -> float:
    """Σ a over a field (float64 accumulation)."""
    out = _scratch()
    _sum(a, out)
    return float(out[0])
