"""`tifish info FILE`: a short summary of any tifish file."""
from __future__ import annotations

import os

from tifish.errors import InputError
from tifish.io.h5util import attr_str, open_h5


def describe(path: str | os.PathLike) -> dict:
    """Summarise a tifish file: kind, duration, frames, stations, body length, groups.

    The file is fully validated by the reader of its kind first, so a summary is only ever
    printed for a good file.
    """
    p = os.fspath(path)
    with open_h5(p) as f:
        fmt = attr_str(f, "format")
    if fmt == "tifish.sequence":
        from tifish.io.sequence import read_sequence

        seq = read_sequence(p)
        return {"kind": "sequence", "path": p, "duration": seq.duration, "frames": len(seq.time),
                "stations": len(seq.s), "length": seq.length, "age_dpf": seq.age_dpf,
                "fps": seq.fps, "source": seq.source,
                "mass": seq.morphology.mass(seq.length)}
    if fmt == "tifish.forces":
        from tifish.io.forces import read_forces

        fd = read_forces(p)
        return {"kind": "forces", "path": p, "duration": float(fd.time[-1] - fd.time[0]),
                "frames": len(fd.time), "stations": len(fd.s), "length": float(fd.s[-1])}
    if fmt == "tifish.results":
        from tifish.io.results import read_results

        res = read_results(p)
        t = res["time"]
        length = res.attrs.get("length")
        return {"kind": "results", "path": p, "duration": float(t[-1] - t[0]), "frames": len(t),
                "stations": len(res["s"]), "length": None if length is None else float(length),
                "preset": res.attrs.get("preset"), "groups": res.groups}
    raise InputError(p, "/", f"attribute 'format' is {fmt!r}: not a tifish file")


def format_summary(info: dict) -> str:
    """Human-readable lines for `describe`'s dict (lengths in mm, times in ms)."""
    lines = [f"{info['path']}: tifish {info['kind']}"]
    lines.append(f"  frames {info['frames']}, duration {info['duration'] * 1e3:.3f} ms, "
                 f"stations {info['stations']}")
    if info.get("length") is not None:
        lines.append(f"  body length {info['length'] * 1e3:.3f} mm")
    for key in ("age_dpf", "fps", "source", "preset"):
        if info.get(key) is not None:
            lines.append(f"  {key} {info[key]}")
    if info.get("mass") is not None:
        lines.append(f"  body mass {info['mass'] * 1e6:.4f} mg")
    if info.get("groups") is not None:
        lines.append("  groups " + ", ".join(info["groups"]))
    return "\n".join(lines)
