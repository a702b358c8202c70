"""Exact snapshots of solver objects for checkpoints: every Taichi field, NumPy array and
number an object (and the objects it holds) carries, so a resumed run continues bit for bit.

The walk is generic on purpose: the flow solver, its multigrid and the immersed boundary each
keep history (Adams-Bashforth terms, warm-start pressure, previous body positions) and a
checkpoint that forgot one of them would resume to a slightly different answer.

The entries of a snapshot are fixed by how the objects were built (their configuration), not
by the values they hold now: an attribute that is None (the solver's previous step before the
first step) is an entry too, saved as "none". A freshly built solver and one that has taken a
thousand steps therefore have the same entries, and `restore` refuses a snapshot whose entries,
shapes or number types differ from the objects' (`SnapshotMismatch`): it was taken of objects
built another way (another configuration or version).
"""
from __future__ import annotations

import numbers

import numpy as np

#: Attributes never walked: other objects' state (saved by their owners) or unbounded logs.
SKIP = {"forcings", "history"}

#: Tags of an entry: Taichi field, NumPy array, number, None.
FIELD, ARRAY, NUMBER, NONE = "f", "n", "s", "z"


class SnapshotMismatch(ValueError):
    """A snapshot that does not fit the objects it is restored into: built another way."""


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
        if value is None:
            out[key] = None  # e.g. no previous step yet: an entry all the same
        elif isinstance(value, ti.Field):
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


def entries(objects: dict) -> dict:
    """Dotted name -> current value (field, array, number or None) of every entry."""
    found: dict = {}
    seen: set = set()
    for name, obj in objects.items():
        _walk(obj, name + ".", found, seen, 0)
    return found


def _tag(value) -> str:
    import taichi as ti

    if value is None:
        return NONE
    if isinstance(value, ti.Field):
        return FIELD
    return ARRAY if isinstance(value, np.ndarray) else NUMBER


def capture(objects: dict) -> dict[str, np.ndarray]:
    """Arrays of the state of each named object (``{"solver": solver, "ib": forcing}``),
    keyed ``"<tag>:<dotted name>"``."""
    out = {}
    for key, value in entries(objects).items():
        tag = _tag(value)
        if tag == FIELD:
            out[f"{tag}:{key}"] = value.to_numpy()
        elif tag == ARRAY:
            out[f"{tag}:{key}"] = value.copy()
        elif tag == NUMBER:
            out[f"{tag}:{key}"] = np.asarray(value)
        else:
            out[f"{tag}:{key}"] = np.zeros(0)
    return out


def restore(objects: dict, arrays: dict[str, np.ndarray]) -> None:
    """Put a `capture` back into the same kind of objects (built with the same configuration).

    Raises SnapshotMismatch, before changing anything, if the entries differ (names, or the
    shape and number type of a field or array); numbers and None may replace each other.
    """
    found = entries(objects)
    saved = {}
    for tagged, value in arrays.items():
        tag, key = tagged.split(":", 1)
        saved[key] = (tag, value)
    _check_entries(found, saved)
    for key, (tag, value) in saved.items():
        if tag == FIELD:
            found[key].from_numpy(value)
        elif tag == ARRAY:
            _assign(objects, key, value.copy())
        else:
            _assign(objects, key, None if tag == NONE else value.item())


def check_names(expected, saved) -> None:
    """SnapshotMismatch naming the entries ``saved`` lacks and those it holds beyond
    ``expected`` (both iterables of names)."""
    missing = sorted(set(expected) - set(saved))
    extra = sorted(set(saved) - set(expected))
    if missing or extra:
        parts = ([f"lacks {_few(missing)}"] if missing else []) + (
            [f"holds {_few(extra)}, which this run does not have"] if extra else [])
        raise SnapshotMismatch("snapshot " + " and ".join(parts))


def _check_entries(found: dict, saved: dict) -> None:
    check_names(found, saved)
    for key, (tag, value) in saved.items():
        now = _tag(found[key])
        if {tag, now} <= {NUMBER, NONE}:
            continue  # an optional number (None until set)
        if tag != now:
            raise SnapshotMismatch(f"{key} is a {_KIND[tag]} in the snapshot, a {_KIND[now]} here")
        shape, dtype = _layout(found[key])
        if tuple(value.shape) != shape or value.dtype != dtype:
            raise SnapshotMismatch(f"{key} is {value.dtype} {tuple(value.shape)} in the snapshot, "
                                   f"{dtype} {shape} here")


_KIND = {FIELD: "field", ARRAY: "array", NUMBER: "number", NONE: "number"}


def _layout(value) -> tuple[tuple, np.dtype]:
    """Shape and NumPy type of what ``capture`` makes of a field or array."""
    import taichi as ti

    if isinstance(value, ti.Field):
        from taichi.lang.util import to_numpy_type

        shape = tuple(value.shape)
        if isinstance(value, ti.MatrixField):
            shape += (value.n,) if value.ndim == 1 else (value.n, value.m)
        return shape, np.dtype(to_numpy_type(value.dtype))
    return tuple(value.shape), value.dtype


def _few(keys: list[str]) -> str:
    return ", ".join(keys[:3]) + (f" (and {len(keys) - 3} more)" if len(keys) > 3 else "")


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
