"""The finest level near a body as a dense box: the immersed boundary and the skin stress on a
refined hierarchy.

The body's kernels (`tifish.flow.ib.ImmersedBody`: interpolation, multi-direct forcing,
spreading, the momentum balance; `tifish.forces.traction`: the offset-skin traction) work on a
dense `tifish.flow.grid.Grid`. A `FinestPatch` is such a grid over a box of the finest level
(by default the bounding box of its blocks, grown by the widest delta support): before the
forcing its faces are gathered from the block pool (the predicted u*), the body acts on them,
and the faces are scattered back (the canonical copy of every face, once), so the forcing
acts on the finest level's own faces and the composite projection that follows sees them as
they are. Faces of the box that the finest level does not hold read 0 and are flagged
(``absent``): a Lagrangian point or a skin sample whose support touches one is a violation
(`SupportError`), so nothing is ever interpolated from, or spread onto, a coarser level by
accident. The copy costs one pass over the box's faces per step (the box is the finest level's
extent: small against the step).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import taichi as ti

from tifish.amr import device, host_pool
from tifish.amr.face_ghosts import canonical_face
from tifish.kernels import amr_patch as KP
from tifish.kernels import ib as kib


def box_face_slots(lay, lo: tuple, face_shape: tuple, c: int) -> np.ndarray:
    """Flat slots on level ``lay`` of the faces of component c of a box from cell ``lo``
    (its face array's shape ``face_shape``); -1: absent."""
    I = np.stack(np.meshgrid(*[np.arange(n) for n in face_shape], indexing="ij"), -1)
    return canonical_face(lay, (I + np.asarray(lo)).reshape(-1, 3), c).reshape(face_shape)


def box_cell_slots(lay, lo: tuple, shape: tuple) -> np.ndarray:
    """Flat slots on level ``lay`` of the cells of a box from cell ``lo``; -1: absent."""
    I = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1)
    G = (I + np.asarray(lo)).reshape(-1, 3)
    inside = np.all((G >= 0) & (G < np.asarray(lay.cells)), axis=1)
    cells = np.full(len(G), -1, dtype=np.int64)
    cells[inside] = lay.locate(lay.wrap(G[inside]))
    return cells.reshape(shape)


def slot_jobs(lay, lo, grid) -> list:
    """The host jobs (function, arguments) of a box's look-ups on ``lay`` at ``lo``: the
    three face components, then the cells."""
    lo = tuple(int(v) for v in lo)
    return ([(box_face_slots, (lay, lo, tuple(grid.face_shape(c)), c)) for c in range(3)]
            + [(box_cell_slots, (lay, lo, tuple(grid.shape)))])


class SupportError(RuntimeError):
    """A Lagrangian point's or skin sample's support leaves the finest level."""


class FinestPatch:
    """A dense grid over the cells ``lo`` .. ``hi`` (exclusive; finest-level global cell
    indices, (3,)) of ``flow``'s finest level; default the bounding box of its blocks grown
    by ``margin`` cells."""

    def __init__(self, flow, lo=None, hi=None, margin: int = 3):
        from tifish.flow.grid import Grid
        lay = flow.hier.finest
        if lo is None or hi is None:
            lo = lay.blocks.min(0) * lay.block - margin
            hi = (lay.blocks.max(0) + 1) * lay.block + margin
        shape = tuple(int(v) for v in np.asarray(hi) - np.asarray(lo))
        self.grid = Grid(shape, lay.h, flow.hier.origin + np.asarray(lo) * lay.h)
        self.absent = [ti.field(self.grid.dtype, shape=self.grid.face_shape(c))
                       for c in range(3)]
        self._probe: dict = {}
        self.bind(flow, lo)

    def bind(self, flow, lo) -> None:
        """Put the box (its shape kept, so the body's compiled kernels and fields are reused)
        at finest cell ``lo`` of ``flow`` (after a regrid: the new flow and finest level)."""
        self.flow = flow
        lay = flow.hier.finest
        self.level = len(flow.hier.levels) - 1
        self.lo = np.asarray(lo, dtype=np.int64)
        self.hi = self.lo + np.asarray(self.grid.shape)
        self.grid.origin = flow.hier.origin + self.lo * lay.h
        # the look-ups of the three components and the cells on worker threads (or taken
        # from the worker process, when prepared ahead: `slot_jobs`)
        *flats, cells = [j.result() for j in [host_pool.submit(fn, *args) for fn, args in
                                              slot_jobs(lay, self.lo, self.grid)]]
        self.faces = []
        for c, flat in enumerate(flats):
            self.faces.append(device.index_array(flat))
            self.absent[c].from_numpy((flat < 0).astype(
                np.float32 if self.grid.dtype == ti.f32 else np.float64))
        self.cells = device.index_array(cells)

    def holds(self, points: np.ndarray, margin: int, lo=None) -> bool:
        """Whether every point (P, 3) m lies at least ``margin`` cells inside the box (or
        inside the box moved to finest cell ``lo``)."""
        origin = (self.grid.origin if lo is None
                  else self.flow.hier.origin + np.asarray(lo) * self.grid.h)
        s = (np.asarray(points).reshape(-1, 3) - origin) / self.grid.h
        return bool(np.all((s >= margin) & (s <= np.asarray(self.grid.shape) - margin)))

    # --- copies ------------------------------------------------------------------------
    def gather_velocity(self) -> None:
        u = self.flow.levels[self.level].u
        for c, f in enumerate((self.grid.u, self.grid.v, self.grid.w)):
            KP.gather(f, u[c], self.faces[c])

    def scatter_velocity(self) -> None:
        self.flow.synchronised = False
        u = self.flow.levels[self.level].u
        for c, f in enumerate((self.grid.u, self.grid.v, self.grid.w)):
            KP.scatter(f, u[c], self.faces[c])

    def gather_pressure(self) -> None:
        KP.gather(self.grid.p, self.flow.p[self.level], self.cells)

    def gather(self) -> None:
        """Velocity and pressure of the finest level into the box (after a step)."""
        self.flow.ensure_synchronised()
        self.gather_velocity()
        self.gather_pressure()

    # --- support checks ----------------------------------------------------------------
    def violations(self, points: np.ndarray, width: int) -> int:
        """Points (P, 3) m whose delta support (``width`` cells) touches a face the finest
        level does not hold, or leaves the box."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        g = self.grid
        s = (pts - g.origin) / g.h
        out = np.any((s < 0.5 * width) | (s > np.asarray(g.shape) - 0.5 * width), axis=1)
        # one pair of probe fields per point count (the body's points and the skin's
        # samples alternate): a new field is a new kernel instance to compile and a new
        # field tree that is never freed, so they must not be made per call
        if len(pts) not in self._probe:
            self._probe[len(pts)] = (ti.Vector.field(3, g.dtype, shape=len(pts)),
                                     ti.Vector.field(3, g.dtype, shape=len(pts)))
        X, val = self._probe[len(pts)]
        X.from_numpy(pts.astype(np.float32 if g.dtype == ti.f32 else np.float64))
        x0 = ti.math.vec3(*[float(v) for v in g.origin])
        kib.interpolate_faces(*self.absent, X, val, x0, g.h, width)
        out |= np.any(val.to_numpy() > 0, axis=1)
        return int(out.sum())


class FinestLevelBody:
    """A `tifish.flow.ib.ImmersedBody` (or a subclass) acting on the finest level of an
    `tifish.amr.flow.AMRFlow` through a `FinestPatch`: append it to ``flow.forcings``.
    ``force``, ``torque``, ``slip`` and ``force_history()`` are the body's."""

    def __init__(self, body, patch: FinestPatch):
        self.body = body
        self.patch = patch
        self._checked = False

    def _view(self, flow):
        return SimpleNamespace(grid=self.patch.grid, time=flow.time, density=flow.density,
                               viscosity=flow.density * flow.nu, nu=flow.nu)

    def apply(self, flow, dt: float) -> None:
        # a free body's points at t + dt are known only once it has taken the fluid's
        # momentum (inside its apply): those are checked after it, before the scatter
        free = self.body.moves_freely
        if not free and (self.body.motion is not None or not self._checked):
            self._check(flow.time + dt)
            self._checked = True
        self.patch.gather_velocity()
        self.body.apply(self._view(flow), dt)
        if free:
            self._check(flow.time + dt)
        self.patch.scatter_velocity()

    def _check(self, t: float) -> None:
        pos, _ = self.body.state(t)
        bad = self.patch.violations(pos, self.body.width)
        if bad:
            raise SupportError(f"{bad} of {len(pos)} immersed-boundary points have "
                               f"a support outside the finest level at t = "
                               f"{t:.6g} s: refine further around the body")

    def view(self, flow):
        """A solver-like view of the box (``grid``, ``viscosity``, ``density``) for
        `tifish.forces.traction` after `FinestPatch.gather`."""
        return self._view(flow)

    def __getattr__(self, name):
        if name == "body":
            raise AttributeError(name)
        return getattr(self.body, name)
