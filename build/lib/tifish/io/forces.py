"""`forces.h5`: external load per unit length in the head frame (SPEC.md section 3)."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from tifish.errors import InputError
from tifish.io.atomic import atomic_write
from tifish.io.h5util import attr_str, check_format, open_h5, read_array

FORMAT = "tifish.forces"
VERSION = 1


@dataclass
class ForceData:
    """time (T,) s; s (S,) m; force (T,S,2) N/m head frame; moment (T,S) N m/m (zeros if absent)."""

    time: np.ndarray
    s: np.ndarray
    force: np.ndarray
    moment: np.ndarray


def read_forces(path: str | os.PathLike) -> ForceData:
    """Read and validate a `forces.h5` file (raises InputError)."""
    p = os.fspath(path)
    f = open_h5(p)
    try:
        with f:
            check_format(f, p, FORMAT, VERSION)
            frame = attr_str(f, "frame")
            if frame is not None and frame != "head":
                raise InputError(p, "/", f"attribute 'frame' is {frame!r}; only 'head' is supported")
            time = read_array(f, p, "time", 1)
            s = read_array(f, p, "s", 1)
            T, S = time.shape[0], s.shape[0]
            force = read_array(f, p, "force", 3, (T, S, 2))
            moment = read_array(f, p, "moment", 2, (T, S), optional=True)
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - h5py raises many kinds on corrupt internals
        raise InputError(p, "", f"corrupt or unreadable HDF5 content ({type(err).__name__})") from None
    if T >= 2 and np.any(np.diff(time) <= 0):
        raise InputError(p, "/time", "not strictly increasing")
    if S >= 2 and np.any(np.diff(s) <= 0):
        raise InputError(p, "/s", "stations not strictly increasing")
    return ForceData(time, s, force, np.zeros((T, S)) if moment is None else moment)


def write_forces(path: str | os.PathLike, data: ForceData) -> None:
    """Write a `forces.h5` file atomically."""
    import h5py

    with atomic_write(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = VERSION
            f.attrs["frame"] = "head"
            f.create_dataset("time", data=np.asarray(data.time, float)).attrs["units"] = "s"
            f.create_dataset("s", data=np.asarray(data.s, float)).attrs["units"] = "m"
            f.create_dataset("force", data=np.asarray(data.force, float)).attrs["units"] = "N/m"
            f.create_dataset("moment", data=np.asarray(data.moment, float)).attrs["units"] = "N m/m"
