"""Tagging kernels on block-pool levels: the vorticity magnitude at cell centres (the
regrid's refinement criterion). Array layout as in `tifish.kernels.amr_flow`."""
import taichi as ti

from tifish.kernels.threads import serial

from tifish.kernels.amr_flow import at

nd = ti.types.ndarray()


@ti.kernel
def cell_vorticity(u0: nd, u1: nd, u2: nd, out: nd, lay: nd, nb: ti.i32, B: ti.i32,
                   g: ti.i32, inv_h: float):
    """out = |ω| (1/s) at every interior cell: each component the mean of the curl on the
    four cell edges along it (MAC differences; every face read lies on the block's own
    faces or straight across one side, the ghosts a synchronised level holds)."""
    ti.loop_config(serialize=ti.static(serial()))
    for s, i0, j0 in ti.ndrange(nb, B, B):
        for k0 in range(B):
            i, j, k = i0 + g, j0 + g, k0 + g
            wx = 0.0
            wy = 0.0
            wz = 0.0
            for a, b in ti.static(ti.ndrange(2, 2)):
                # ω_x on the edge (j + b - ½, k + a - ½)
                jj, kk = j + b, k + a
                wx += (u2[at(lay, 3, s, i, jj, kk)] - u2[at(lay, 3, s, i, jj - 1, kk)]
                       - u1[at(lay, 2, s, i, jj, kk)] + u1[at(lay, 2, s, i, jj, kk - 1)])
                # ω_y on the edge (i + a - ½, k + b - ½)
                ii, kk2 = i + a, k + b
                wy += (u0[at(lay, 1, s, ii, j, kk2)] - u0[at(lay, 1, s, ii, j, kk2 - 1)]
                       - u2[at(lay, 3, s, ii, j, kk2)] + u2[at(lay, 3, s, ii - 1, j, kk2)])
                # ω_z on the edge (i + a - ½, j + b - ½)
                ii2, jj2 = i + a, j + b
                wz += (u1[at(lay, 2, s, ii2, jj2, k)] - u1[at(lay, 2, s, ii2 - 1, jj2, k)]
                       - u0[at(lay, 1, s, ii2, jj2, k)] + u0[at(lay, 1, s, ii2, jj2 - 1, k)])
            out[at(lay, 0, s, i, j, k)] = 0.25 * inv_h * ti.sqrt(wx * wx + wy * wy + wz * wz)
