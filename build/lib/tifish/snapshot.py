"""Exact snapshots of solver objects for checkpoints: every Taichi field, NumPy array and
number an object (and the objects it holds) carries, so a resumed run continues bit for bit.

The walk is generic on purpose: the flow solver, its multigrid and the immersed boundary each
keep history (Adams-Bashforth terms, warm-start pressure, previous body positions) and a
checkpoint that forgot one of them would resume to a slightly different answer.
"""
from __future__ import annotations

import numbers

import numpy as np


#: Attributes never walked: other objects' state (saved by their owners) or unbounded logs.
SKIP = {"forcings", "history"}


def _walk(obj, prefix: str, out: dict, seen: set, depth: int):
    import dataclasses

    import taichi as ti

    if id(obj) in seen or depth > 4:
        return
    seen.add(id(obj))
    items = obj.items() if isinstance(obj, dict) else (
        enumerate(obj) if isinstance(obj, (list, tuple)) else vars(obj).items())
    for name, value in items:
        if name in SKIP:
            continue
        key = f"{prefix}{name}"
        if isinstance(value, ti.Field):
            out[key] = value
        elif isinstance(value, np.ndarray):
            out[key] = value
        elif isinstance(value, (bool, numbers.Number)) and not isinstance(value, type):
            out[key] = value
        elif dataclasses.is_dataclass(value) and not isinstance(value, type):
            continue  # configuration (e.g. the frozen Boundary), not state
        elif isinstance(value, (list, tuple, dict)) or hasattr(value, "__dict__") and _is_ours(value):
            _walk(value, key + ".", out, seen, depth + 1)


def _is_ours(value) -> bool:
    return type(value).__module__.startswith("tifish.flow") or type(value).__module__.startswith(
        "tifish.forces")


def capture(objects: dict) -> dict[str, np.ndarray]:
    """Arrays of the state of each named object (``{"solver": solver, "ib": forcing}``)."""
    import taichi as ti

    found: dict = {}
    seen: set = set()
    for name, obj in objects.items():
        _walk(obj, name + ".", found, seen, 0)
    out = {}
    for key, value in found.items():
        if isinstance(value, ti.Field):
            out["f:" + key] = value.to_numpy()
        elif isinstance(value, np.ndarray):
            out["n:" + key] = value.copy()
        else:
            out["s:" + key] = np.asarray(value)
    return out


def restore(objects: dict, arrays: dict[str, np.ndarray]) -> None:
    """Put a `capture` back into the same kind of objects (built with the same configuration)."""
    import taichi as ti

    found: dict = {}
    for name, obj in objects.items():
        _walk(obj, name + ".", found, set(), 0)
    for tagged, value in arrays.items():
        tag, key = tagged.split(":", 1)
        if key not in found:
            raise ValueError(f"checkpoint holds {key}, which this run does not have")
        target = found[key]
        if tag == "f":
            target.from_numpy(value)
        else:
            _assign(objects, key, value.copy() if tag == "n" else value.item())


def _assign(objects: dict, dotted: str, value) -> None:
    parts = dotted.split(".")
    obj = objects[parts[0]]
    for part in parts[1:-1]:
        obj = obj[int(part)] if isinstance(obj, (list, tuple)) else (
            obj[part] if isinstance(obj, dict) else getattr(obj, part))
    last = parts[-1]
    if isinstance(obj, list):
        obj[int(last)] = value
    elif isinstance(obj, dict):
        obj[last] = value
    elif isinstance(obj, tuple):
        return  # tuples hold configuration, not state
    else:
        setattr(obj, last, value)
