"""Checkpoints of a running simulation: NumPy arrays plus JSON metadata in one .npz, atomic.

A checkpoint holds everything the time loop needs to continue bit for bit: the flow fields and
the solver's history (e.g. the previous convection term of Adams-Bashforth), the step count
and time, and the output frames gathered so far. `meta["key"]` ties it to the run (sequence
hash + configuration) so a checkpoint of another run is never resumed.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from tifish.errors import InputError
from tifish.io.atomic import atomic_write


def checkpoint_path(output_path: str | os.PathLike) -> Path:
    """Where the checkpoint of a run writing ``output_path`` lives: beside it, hidden."""
    out = Path(output_path)
    return out.with_name(f".{out.name}.checkpoint.npz")


def save_checkpoint(path: str | os.PathLike, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Write arrays and metadata atomically (a crash mid-write leaves the old checkpoint)."""
    payload = {f"a/{k}": np.asarray(v) for k, v in arrays.items()}
    payload["meta"] = np.frombuffer(json.dumps(meta, sort_keys=True, default=float).encode(), dtype=np.uint8)
    with atomic_write(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **payload)


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, np.ndarray], dict]:
    """Read a checkpoint written by `save_checkpoint`; InputError if it is unreadable."""
    p = os.fspath(path)
    try:
        with np.load(p, allow_pickle=False) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            arrays = {k[2:]: data[k] for k in data.files if k.startswith("a/")}
    except FileNotFoundError:
        raise InputError(p, "", "no checkpoint to resume from") from None
    except Exception as err:  # noqa: BLE001 - any decoding failure is a corrupt checkpoint
        raise InputError(p, "", f"corrupt checkpoint ({type(err).__name__})") from None
    return arrays, meta
