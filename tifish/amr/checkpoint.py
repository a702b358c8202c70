"""Checkpoints of a refined flow (`AMRFlow`): the hierarchy's blocks and every array and
number a step leaves behind, so a restored run continues bit for bit.

State: per level the face velocities, both Adams-Bashforth histories, the pressure and the
last ψ (the warm start of the next solve), plus the history slot, time, step count and the
previous dt (None before the first step: an entry all the same) and whether p's ghosts are
synchronised. The tables (ghosts, transfers) are not state: they follow from the blocks,
which the checkpoint holds so that a restore into another hierarchy is refused.
"""
from __future__ import annotations

import numpy as np

from tifish.run.snapshot import SnapshotMismatch


def _arrays(flow) -> dict:
    out = {}
    for l, lf in enumerate(flow.levels):
        for c in range(3):
            out[f"u{l}.{c}"] = lf.u[c]
            out[f"H{l}.{c}.0"] = lf.H[c][0]
            out[f"H{l}.{c}.1"] = lf.H[c][1]
        out[f"p{l}"] = flow.p[l]
        out[f"psi{l}"] = flow.psi[l]
    return out


def capture(flow) -> dict[str, np.ndarray]:
    """The state of ``flow`` as NumPy arrays (for ``np.savez``)."""
    out = {f"a:{k}": v.to_numpy() for k, v in _arrays(flow).items()}
    for l, lay in enumerate(flow.hier.levels):
        out[f"blocks:{l}"] = lay.blocks.copy()
    out["n:slot"] = np.asarray(flow.slot)
    out["n:time"] = np.asarray(flow.time)
    out["n:step_count"] = np.asarray(flow.step_count)
    out["n:dt_prev"] = np.asarray(np.nan if flow.dt_prev is None else flow.dt_prev)
    out["n:pressure_synchronised"] = np.asarray(flow.pressure_synchronised)
    return out


def restore(flow, saved: dict) -> None:
    """Put a `capture` back; `SnapshotMismatch` (nothing changed) if it was taken of another
    hierarchy or precision."""
    levels = sorted(int(k.split(":")[1]) for k in saved if k.startswith("blocks:"))
    if levels != list(range(flow.hier.n_levels)):
        raise SnapshotMismatch(f"checkpoint has {len(levels)} levels, this run "
                               f"{flow.hier.n_levels}")
    for l, lay in enumerate(flow.hier.levels):
        if not np.array_equal(saved[f"blocks:{l}"], lay.blocks):
            raise SnapshotMismatch(f"checkpoint level {l} has other blocks than this run's")
    arrays = _arrays(flow)
    for k, arr in arrays.items():
        got = saved.get(f"a:{k}")
        if got is None or got.shape != tuple(arr.shape) or got.dtype != arr.to_numpy().dtype:
            raise SnapshotMismatch(f"checkpoint entry {k} is missing or of another shape or "
                                   "precision")
    for k, arr in arrays.items():
        arr.from_numpy(saved[f"a:{k}"])
    flow.synchronised = False
    # p's ghosts as saved: synchronising them again would change their last bits (older
    # checkpoints, without the entry, are synchronised)
    flow.pressure_synchronised = bool(saved.get("n:pressure_synchronised", False))
    flow.slot = int(saved["n:slot"])
    flow.time = float(saved["n:time"])
    flow.step_count = int(saved["n:step_count"])
    dt = float(saved["n:dt_prev"])
    flow.dt_prev = None if np.isnan(dt) else dt
