"""Shared HDF5 helpers: opening with clear errors, checked reads."""
from __future__ import annotations

import os

import numpy as np

from tifish.errors import InputError


def open_h5(path: str | os.PathLike):
    """Open an HDF5 file for reading, turning every failure into one InputError line."""
    import h5py

    p = os.fspath(path)
    if not os.path.exists(p):
        raise InputError(p, "", "no such file")
    if os.path.isdir(p):
        raise InputError(p, "", "is a folder, not a file")
    try:
        return h5py.File(p, "r")
    except OSError as err:
        msg = str(err)
        if "truncated" in msg.lower() or "eof" in msg.lower():
            raise InputError(p, "", "truncated HDF5 file") from None
        raise InputError(p, "", "not an HDF5 file (cannot be opened)") from None


def check_format(f, path: str, fmt: str, version: int = 1) -> None:
    """Check the `format` and `version` attributes of an open file."""
    got = f.attrs.get("format")
    if isinstance(got, bytes):
        got = got.decode()
    if got is None:
        raise InputError(path, "/", f"attribute 'format' missing (expected {fmt!r})")
    if str(got) != fmt:
        raise InputError(path, "/", f"attribute 'format' is {got!r}, expected {fmt!r}")
    ver = f.attrs.get("version")
    if ver is None:
        raise InputError(path, "/", "attribute 'version' missing")
    try:
        ok = int(ver) == version
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(path, "/", f"unsupported version {ver!r} (this tifish reads {version})")


def read_array(f, path: str, where: str, ndim: int, shape: tuple | None = None,
               optional: bool = False) -> np.ndarray | None:
    """Read dataset ``where`` as float64, checking presence, rank, shape and finiteness.

    ``shape`` entries may be None (any length). Raises InputError naming file and path.
    """
    if where not in f:
        if optional:
            return None
        raise InputError(path, "/" + where.lstrip("/"), "missing")
    obj = f[where]
    import h5py

    if not isinstance(obj, h5py.Dataset):
        raise InputError(path, "/" + where.lstrip("/"), "is a group, expected a dataset")
    try:
        data = np.asarray(obj[()], dtype=float)
    except (TypeError, ValueError, OSError) as err:
        raise InputError(path, "/" + where.lstrip("/"), f"cannot be read as numbers ({err})") from None
    name = "/" + where.lstrip("/")
    if data.ndim != ndim:
        raise InputError(path, name, f"has {data.ndim} dimensions, expected {ndim}")
    if shape is not None:
        for axis, (got, want) in enumerate(zip(data.shape, shape)):
            if want is not None and got != want:
                raise InputError(path, name, f"has shape {data.shape}, expected "
                                 + str(tuple('*' if w is None else w for w in shape)))
    if data.size == 0:
        raise InputError(path, name, "is empty")
    if not np.all(np.isfinite(data)):
        bad = np.argwhere(~np.isfinite(data))[0]
        raise InputError(path, name, f"non-finite value at index {tuple(int(i) for i in bad)}")
    return data


def attr_float(f, path: str, obj: str, name: str, optional: bool = False) -> float | None:
    """Read a numeric attribute, checked to be finite."""
    node = f[obj] if obj not in ("", "/") else f
    obj = "/" + obj.strip("/")
    if name not in node.attrs:
        if optional:
            return None
        raise InputError(path, obj, f"attribute '{name}' missing")
    try:
        value = float(np.asarray(node.attrs[name]).reshape(()))
    except (TypeError, ValueError):
        raise InputError(path, obj, f"attribute '{name}' is not a number") from None
    if not np.isfinite(value):
        raise InputError(path, obj, f"attribute '{name}' is not finite")
    return value


def attr_str(f, name: str) -> str | None:
    value = f.attrs.get(name)
    if value is None:
        return None
    if isinstance(value, bytes):
        return value.decode()
    return str(value)
