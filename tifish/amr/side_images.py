"""Face values beyond the box's non-periodic sides as weighted sums of faces inside: the
images of `tifish.amr.face_ghosts`' rows for ghost faces outside the box, as the uniform
solver's `tifish.kernels.stencil.ghost` images them."""
from __future__ import annotations

import numpy as np

from tifish.amr.layout import LevelLayout


# side kinds (as `tifish.flow.boundary`)
PERIODIC, NOSLIP, FREESLIP, INFLOW, OUTFLOW = 0, 1, 2, 3, 4


def side_images(level: LevelLayout, F: np.ndarray, axis: int, sides) -> list:
    """Terms [(faces (m, 3), weights (m,))] (zero weights to be dropped) whose weighted sum is the value of component
    ``axis`` at faces F (m, 3) beyond a non-periodic side, as the uniform solver's
    `tifish.kernels.stencil.ghost` images them: the normal component is odd about a wall's
    face (at an inflow: 2 u_side - u_image, the side face holding the inflow value) and
    clamped to the side face at an outflow; a tangential one is odd about a no-slip wall
    (an inflow's tangential components must be 0) and even at free-slip walls and outflows.
    ``sides``: six kinds (x lo, x hi, y lo, ...)."""
    terms = [(np.array(F, dtype=np.int64, copy=True), np.ones(len(F)))]
    for a in range(3):
        if level.periodic[a]:
            continue
        n = level.cells[a]
        normal = a == axis
        top = n if normal else n - 1
        out = []
        for Fs, ws in terms:
            below, above = Fs[:, a] < 0, Fs[:, a] > top
            kind = np.where(below, sides[2 * a], np.where(above, sides[2 * a + 1], -1))
            img = Fs.copy()
            img[:, a] = np.where(below, (0 if normal else -1) - Fs[:, a],
                                 np.where(above, (2 * n if normal else 2 * n - 1) - Fs[:, a],
                                          Fs[:, a]))
            side = Fs.copy()
            side[:, a] = np.where(below, 0, n)
            outside = below | above
            if normal:
                clamp = outside & (kind == OUTFLOW)
                img[clamp] = side[clamp]
                sign = np.where(outside & ~clamp, -1.0, 1.0)
                inflow = outside & (kind == INFLOW)
                if inflow.any():     # full length: weight 0 where not an inflow
                    out.append((side, np.where(inflow, 2.0 * ws, 0.0)))
            else:
                sign = np.where(outside & ((kind == NOSLIP) | (kind == INFLOW)), -1.0, 1.0)
            out.append((img, sign * ws))
        terms = out
    return terms
