"""`seq.h5`: one swimming sequence (SPEC.md section 2), read with full validation."""
from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from tifish.body.morphology import Morphology
from tifish.errors import InputError
from tifish.io.atomic import atomic_write
from tifish.io.h5util import attr_float, attr_str, check_format, open_h5, read_array

FORMAT = "tifish.sequence"
VERSION = 1
QUATERNION_TOL = 1e-6


@dataclass
class Sequence:
    """A swimming sequence.

    time: (T,) s, strictly increasing. head_position: (T,3) m, snout, world frame.
    head_rotation: (T,4) unit quaternions (w,x,y,z), head frame -> world frame.
    s: (S,) arc-length stations, m, in [0, length]. curvature: (T,S) 1/m, signed, head x-y plane.
    length: body length ℓ, m. morphology: width/height tables and density.
    age_dpf, fps, source: optional metadata.
    """

    time: np.ndarray
    head_position: np.ndarray
    head_rotation: np.ndarray
    s: np.ndarray
    curvature: np.ndarray
    length: float
    morphology: Morphology
    age_dpf: float | None = None
    fps: float | None = None
    source: str | None = None

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])


def validate_sequence(seq: Sequence, path: str = "<sequence>") -> None:
    """Check the rules of SPEC.md section 2; raise InputError on the first violation."""
    t = np.asarray(seq.time)
    T = t.shape[0]
    S = np.asarray(seq.s).shape[0]
    for name, arr, shape in (("/time", seq.time, (T,)), ("/head/position", seq.head_position, (T, 3)),
                             ("/head/rotation", seq.head_rotation, (T, 4)), ("/body/s", seq.s, (S,)),
                             ("/body/curvature", seq.curvature, (T, S))):
        a = np.asarray(arr, dtype=float)
        if a.shape != shape:
            raise InputError(path, name, f"has shape {a.shape}, expected {shape}")
        if not np.all(np.isfinite(a)):
            raise InputError(path, name, "contains non-finite values")
    if T < 2:
        raise InputError(path, "/time", "needs at least 2 frames")
    dt = np.diff(t)
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise InputError(path, "/time", f"not strictly increasing at index {i + 1}")
    if not (np.isfinite(seq.length) and seq.length > 0):
        raise InputError(path, "/", f"attribute 'length' must be positive, got {seq.length}")
    norms = np.linalg.norm(seq.head_rotation, axis=1)
    if np.any(np.abs(norms - 1.0) > QUATERNION_TOL):
        i = int(np.argmax(np.abs(norms - 1.0)))
        raise InputError(path, "/head/rotation",
                         f"quaternion at index {i} has norm {norms[i]:.9g}, not 1 (tolerance 1e-6)")
    s = np.asarray(seq.s)
    tol = 1e-9 * seq.length
    if s.min() < -tol or s.max() > seq.length + tol:
        raise InputError(path, "/body/s", f"stations outside [0, length={seq.length:g}]")
    if S >= 2 and np.any(np.diff(s) <= 0):
        raise InputError(path, "/body/s", "stations not strictly increasing")
    m = seq.morphology
    M = np.asarray(m.s).shape[0]
    for name, arr in (("/morphology/s", m.s), ("/morphology/width", m.width),
                      ("/morphology/height", m.height)):
        a = np.asarray(arr)
        if a.shape != (M,):
            raise InputError(path, name, f"has shape {a.shape}, expected ({M},)")
        if not np.all(np.isfinite(a)):
            raise InputError(path, name, "contains non-finite values")
    if m.muscle_area is not None and np.asarray(m.muscle_area).shape != (M,):
        raise InputError(path, "/morphology/muscle_area", f"has shape {np.shape(m.muscle_area)}, expected ({M},)")
    if M >= 2 and np.any(np.diff(m.s) <= 0):
        raise InputError(path, "/morphology/s", "stations not strictly increasing")
    if m.s.min() < -tol or m.s.max() > seq.length + tol:
        raise InputError(path, "/morphology/s", f"stations outside [0, length={seq.length:g}]")
    inside = (m.s > tol) & (m.s < seq.length - tol)
    for name, arr in (("/morphology/width", m.width), ("/morphology/height", m.height)):
        if np.any(arr[inside] <= 0):
            raise InputError(path, name, "must be positive inside the body")
        if np.any(arr < 0):
            raise InputError(path, name, "negative value")
    if not (np.isfinite(m.density) and m.density > 0):
        raise InputError(path, "/morphology", f"attribute 'density' must be positive, got {m.density}")


def read_sequence(path: str | os.PathLike) -> Sequence:
    """Read and validate a `seq.h5` file. Raises InputError (one line) on any problem."""
    p = os.fspath(path)
    f = open_h5(p)
    try:
        with f:
            check_format(f, p, FORMAT, VERSION)
            length = attr_float(f, p, "/", "length")
            time = read_array(f, p, "time", 1)
            T = time.shape[0]
            s = read_array(f, p, "body/s", 1)
            S = s.shape[0]
            seq = Sequence(
                time=time,
                head_position=read_array(f, p, "head/position", 2, (T, 3)),
                head_rotation=read_array(f, p, "head/rotation", 2, (T, 4)),
                s=s,
                curvature=read_array(f, p, "body/curvature", 2, (T, S)),
                length=length,
                morphology=_read_morphology(f, p),
                age_dpf=attr_float(f, p, "/", "age_dpf", optional=True),
                fps=attr_float(f, p, "/", "fps", optional=True),
                source=attr_str(f, "source"),
            )
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - h5py raises many kinds on corrupt internals
        # h5py raises these on corrupt internals; name the file rather than show a traceback.
        raise InputError(p, "", f"corrupt or unreadable HDF5 content ({type(err).__name__}: {err})") from None
    validate_sequence(seq, p)
    return seq


def _read_morphology(f, p: str) -> Morphology:
    if "morphology" not in f:
        raise InputError(p, "/morphology", "missing")
    ms = read_array(f, p, "morphology/s", 1)
    M = ms.shape[0]
    density = attr_float(f, p, "morphology", "density")
    return Morphology(
        s=ms,
        width=read_array(f, p, "morphology/width", 1, (M,)),
        height=read_array(f, p, "morphology/height", 1, (M,)),
        density=density,
        muscle_area=read_array(f, p, "morphology/muscle_area", 1, (M,), optional=True),
    )


def write_morphology(group, m: Morphology) -> None:
    """Write a Morphology into an open h5py group (used by sequences and results)."""
    group.create_dataset("s", data=np.asarray(m.s, float)).attrs["units"] = "m"
    group.create_dataset("width", data=np.asarray(m.width, float)).attrs["units"] = "m"
    group.create_dataset("height", data=np.asarray(m.height, float)).attrs["units"] = "m"
    if m.muscle_area is not None:
        group.create_dataset("muscle_area", data=np.asarray(m.muscle_area, float)).attrs["units"] = "m^2"
    group.attrs["density"] = float(m.density)
    group.attrs["density_units"] = "kg/m^3"


def write_sequence(path: str | os.PathLike, seq: Sequence) -> None:
    """Validate and write a `seq.h5` file atomically."""
    import h5py

    validate_sequence(seq, os.fspath(path))
    with atomic_write(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = VERSION
            f.attrs["length"] = float(seq.length)
            for key in ("age_dpf", "fps"):
                value = getattr(seq, key)
                if value is not None:
                    f.attrs[key] = float(value)
            if seq.source is not None:
                f.attrs["source"] = str(seq.source)
            f.create_dataset("time", data=np.asarray(seq.time, float)).attrs["units"] = "s"
            f.create_dataset("head/position", data=np.asarray(seq.head_position, float)).attrs["units"] = "m"
            f.create_dataset("head/rotation", data=np.asarray(seq.head_rotation, float)).attrs["units"] = "1"
            f.create_dataset("body/s", data=np.asarray(seq.s, float)).attrs["units"] = "m"
            f.create_dataset("body/curvature", data=np.asarray(seq.curvature, float)).attrs["units"] = "1/m"
            write_morphology(f.create_group("morphology"), seq.morphology)
