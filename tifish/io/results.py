"""`results.h5`: output of `simulate` and `dynamics` (SPEC.md section 4).

Datasets carry `units` and are attached to HDF5 dimension scales (`time`, `s`, `component`
(head-frame x, y), `axis` (world x, y, z), `level`) so that
``xarray.open_dataset(path, engine="h5netcdf", group="beam")`` gives `time` and `s` coordinates.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

import numpy as np

from tifish.body.morphology import Morphology
from tifish.errors import InputError
from tifish.io.atomic import atomic_write
from tifish.io.h5util import check_format, open_h5, read_array

FORMAT = "tifish.results"
VERSION = 1

#: dims and units of the datasets SPEC.md section 4 names.
LAYOUT: dict[str, tuple[tuple[str, ...], str]] = {
    "kinematics/centreline": (("time", "s", "axis"), "m"),
    "kinematics/velocity": (("time", "s", "axis"), "m/s"),
    "kinematics/com_velocity": (("time", "axis"), "m/s"),
    "kinematics/curvature": (("time", "s"), "1/m"),
    "fluid/force": (("time", "s", "component"), "N/m"),
    "fluid/pressure_force": (("time", "s", "component"), "N/m"),
    "fluid/viscous_force": (("time", "s", "component"), "N/m"),
    "fluid/flux_force": (("time", "s", "component"), "N/m"),
    "fluid/layer_force": (("time", "s", "component"), "N/m"),
    "fluid/ib_force": (("time", "s", "component"), "N/m"),
    "fluid/total_force": (("time", "axis"), "N"),
    "fluid/total_torque": (("time", "axis"), "N m"),
    "beam/N": (("time", "s"), "N"),
    "beam/Q": (("time", "s"), "N"),
    "beam/M": (("time", "s"), "N m"),
    "beam/residual": (("time",), "1"),
    "power/fluid": (("time", "s"), "W/m"),
    "power/kinetic": (("time", "s"), "W/m"),
    "power/resultant": (("time", "s"), "W/m"),
    "grid/cells": (("time", "level"), "1"),
    "flow/kinetic_energy": (("time",), "J"),
    "flow/dissipation": (("time",), "W"),
    "flow/kinetic_energy_box": (("time",), "J"),
    "flow/dissipation_box": (("time",), "W"),
    "flow/predictor_energy": (("time",), "J"),
    "flow/forcing_energy": (("time",), "J"),
    "flow/projection_energy": (("time",), "J"),
}


@dataclass
class Results:
    """A results file in memory: ``attrs`` (dict), datasets by key (``res["beam/M"]``)."""

    attrs: dict
    data: dict[str, np.ndarray]
    morphology: Morphology | None = None
    path: str = ""
    config: dict = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key.strip("/")]

    def __contains__(self, key: str) -> bool:
        return key.strip("/") in self.data

    def keys(self):
        return self.data.keys()

    @property
    def groups(self) -> list[str]:
        return sorted({k.split("/")[0] for k in self.data if "/" in k})


def _dims_for(key: str, shape: tuple, T: int, S: int) -> tuple[str, ...]:
    if key in LAYOUT:
        return LAYOUT[key][0]
    dims = []
    for axis, n in enumerate(shape):
        if axis == 0 and n == T:
            dims.append("time")
        elif n == S and "s" not in dims:
            dims.append("s")
        elif n == 2:
            dims.append("component")
        elif n == 3:
            dims.append("axis")
        else:
            dims.append(f"dim_{key.replace('/', '_')}_{axis}")
    return tuple(dims)


def write_results(path: str | os.PathLike, datasets: dict[str, np.ndarray], attrs: dict,
                  morphology: Morphology | None = None) -> None:
    """Write a results file atomically.

    datasets: keys "time" (T,), "s" (S,) and group paths such as "beam/M" (SPEC.md section 4).
    attrs: root attributes; dicts/lists are stored as JSON strings (e.g. `config`).
    morphology: copied into /morphology.
    """
    import h5py

    from tifish.io.sequence import write_morphology

    if "time" not in datasets or "s" not in datasets:
        raise ValueError("results need 'time' and 's'")
    time = np.asarray(datasets["time"], float)
    s = np.asarray(datasets["s"], float)
    T, S = time.shape[0], s.shape[0]
    with atomic_write(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["version"] = VERSION
            for key, value in attrs.items():
                if value is None:
                    continue
                if isinstance(value, (dict, list, tuple)):
                    value = json.dumps(value, sort_keys=True, default=str)
                f.attrs[key] = value
            base = {"time": (time, "s"), "s": (s, "m"), "component": (np.array([0, 1]), "1"),
                    "axis": (np.array([0, 1, 2]), "1")}
            scales: dict[tuple[str, str], object] = {}

            def scale(group: str, dim: str, n: int):
                # Each group carries its own coordinate scales so that
                # xarray.open_dataset(..., group=G) shows time and s as coordinates.
                if (group, dim) not in scales:
                    values, units = base.get(dim, (np.arange(n), "1"))
                    d = f.create_dataset(f"{group}/{dim}" if group else dim, data=values)
                    d.attrs["units"] = units
                    d.make_scale(dim)
                    scales[group, dim] = d
                return scales[group, dim]

            scale("", "time", T)
            scale("", "s", S)
            for key, value in datasets.items():
                if key in ("time", "s"):
                    continue
                arr = np.asarray(value)
                dims = _dims_for(key, arr.shape, T, S)
                if len(dims) != arr.ndim:
                    raise ValueError(f"results dataset {key}: shape {arr.shape} does not fit dims {dims}")
                group = key.rsplit("/", 1)[0] if "/" in key else ""
                d = f.create_dataset(key, data=arr)
                d.attrs["units"] = LAYOUT.get(key, (None, "1"))[1]
                for axis, dim in enumerate(dims):
                    sc = scale(group, dim, arr.shape[axis])
                    if sc.shape[0] != arr.shape[axis]:
                        raise ValueError(f"results dataset {key}: axis {axis} has {arr.shape[axis]} "
                                         f"entries, dimension {dim} has {sc.shape[0]}")
                    d.dims[axis].attach_scale(sc)
            if morphology is not None:
                write_morphology(f.create_group("morphology"), morphology)


def read_results(path: str | os.PathLike) -> Results:
    """Read a results file fully into memory (they are small: T×S×3 floats)."""
    import h5py

    p = os.fspath(path)
    f = open_h5(p)
    data: dict[str, np.ndarray] = {}
    try:
        with f:
            check_format(f, p, FORMAT, VERSION)
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            time = read_array(f, p, "time", 1)
            s = read_array(f, p, "s", 1)
            data["time"], data["s"] = time, s

            def visit(name, obj):
                if (isinstance(obj, h5py.Dataset) and "/" in name
                        and not name.startswith("morphology/") and not obj.is_scale):
                    data[name] = np.asarray(obj[()])

            f.visititems(visit)
            morph = None
            if "morphology" in f:
                from tifish.io.sequence import _read_morphology

                morph = _read_morphology(f, p)
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - h5py raises many kinds on corrupt internals
        raise InputError(p, "", f"corrupt or unreadable HDF5 content ({type(err).__name__})") from None
    config = {}
    if isinstance(attrs.get("config"), str):
        try:
            config = json.loads(attrs["config"])
        except json.JSONDecodeError:
            config = {}
    return Results(attrs=attrs, data=data, morphology=morph, path=p, config=config)
