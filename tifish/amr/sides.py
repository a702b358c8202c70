"""The box's non-periodic sides on a refined hierarchy: level 0's boundary faces.

Level 0 covers the box, so its faces on a wall, inflow or outflow side are the hierarchy's
boundary faces (finer levels stay inside for now). As in the uniform solver
(`tifish.flow.solver.FlowSolver`, `tifish.flow.boundary`): walls hold 0, an inflow side its
velocity, an outflow side the convective update ∂u/∂t + U_c ∂u/∂n = 0 (explicit upwind, from
u^n), then all outflow faces are shifted by one uniform amount so the box conserves mass
exactly. The ghost faces beyond the sides are images of the faces inside
(`tifish.amr.side_images`); the pressure's ghosts are even mirrors (zero normal
gradient), so the correction leaves the boundary faces alone.
"""
from __future__ import annotations

from functools import partial

import numpy as np

import taichi as ti

from tifish.amr import device
from tifish.amr.face_ghosts import INFLOW, OUTFLOW, PERIODIC, canonical_face
from tifish.amr.layout import LevelLayout
from tifish.amr.replay import direct, replayed
from tifish.kernels import amr_flow as KF


class SideFaces:
    """Boundary-face rows of level 0 per component: ``faces`` (canonical flat), ``inner``
    (the face one cell inside, for the outflow update), ``kinds``, ``outward`` (±1) and
    ``store`` (the values they are set to, m/s). sides: six kinds; inflow: (3,) m/s."""

    def __init__(self, level: LevelLayout, sides, inflow, dtype):
        self.rows = []
        for c in range(3):
            lo, hi = sides[2 * c], sides[2 * c + 1]
            if lo == PERIODIC:
                self.rows.append(None)
                continue
            across = [np.arange(level.cells[a]) for a in range(3) if a != c]
            t = np.stack(np.meshgrid(*across, indexing="ij"), -1).reshape(-1, 2)
            parts = {k: [] for k in ("faces", "inner", "kinds", "outward", "store")}
            for plane, step, kind, sign in ((0, 1, lo, -1.0), (level.cells[c], -1, hi, 1.0)):
                F = np.insert(t, c, plane, axis=1)
                parts["faces"].append(canonical_face(level, F, c))
                F[:, c] += step
                parts["inner"].append(canonical_face(level, F, c))
                parts["kinds"].append(np.full(len(t), kind))
                parts["outward"].append(np.full(len(t), sign))
                parts["store"].append(np.full(len(t), float(inflow[c]) if kind == INFLOW
                                              else 0.0))
            cat = {k: np.concatenate(v) for k, v in parts.items()}
            if np.any(cat["faces"] < 0) or np.any(cat["inner"] < 0):
                raise ValueError("level 0 does not hold every boundary face")
            self.rows.append({
                "faces": device.index_array(cat["faces"]),
                "inner": device.index_array(cat["inner"]),
                "kinds": device.index_array(cat["kinds"]),
                "outward": device.real_array(cat["outward"], dtype),
                "store": device.real_array(cat["store"], dtype)})
        self.has_outflow = OUTFLOW in tuple(sides)
        self.empty = all(t is None for t in self.rows)     # a periodic box: no sides
        self._sums = ti.ndarray(ti.f64, shape=(3,))     # `side_flux`'s sums

    #: replay the launches from compiled graphs (`tifish.amr.replay`), as the solver does:
    #: about fifteen launches a step, most of them of a few hundred faces
    replay = True

    def _run(self, key, body, u: list, **scalars) -> None:
        if not self.replay:
            body(self, direct, u=u, **scalars)
            return
        replayed(self.__dict__.setdefault("_graphs", {}), key, body, self, scalars, {"u": u},
                 lambda: [ti.ndarray(a.dtype, a.shape) for a in u])

    def outflow_update(self, u: list, courant: float) -> None:
        """Convective outflow values from the current (old) velocity, before it changes."""
        if self.has_outflow:
            self._run("outflow", _outflow, u, courant=courant)

    def apply(self, u: list, balance: bool = True) -> None:
        """Set every boundary face; with ``balance``, shift the outflow faces so the net
        volume flux through the box is zero."""
        if self.empty:
            return
        balance = bool(balance and self.has_outflow)
        self._run(("apply", balance), partial(_apply, balance=balance), u)


def _outflow(S: SideFaces, launch, u: list, courant) -> None:
    for c, t in enumerate(S.rows):
        if t is not None:
            launch(KF.side_outflow, u[c], t["faces"], t["inner"], t["kinds"], t["store"],
                   courant)


def _apply(S: SideFaces, launch, u: list, balance: bool) -> None:
    for c, t in enumerate(S.rows):
        if t is not None:
            launch(KF.side_set, u[c], t["faces"], t["store"])
    if not balance:
        return
    launch(KF.side_sums_zero, S._sums)
    for c, t in enumerate(S.rows):
        if t is not None:
            launch(KF.side_flux, u[c], t["faces"], t["outward"], t["kinds"], S._sums)
    for c, t in enumerate(S.rows):
        if t is not None:
            launch(KF.side_balance, u[c], t["faces"], t["outward"], t["kinds"], t["store"],
                   S._sums)
