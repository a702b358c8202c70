"""Live and saved rerun (0.41) views of a simulation, and the replay of a results file.

Entities, on the timeline ``sim_time`` (s):

    body/skin              Mesh3D, world frame (m); coloured by M in replays
    body/points            Points3D, the Lagrangian points (optional)
    body/fluid_force       Arrows3D, force per unit length along the body (scaled for display)
    flow/vorticity         Image, vorticity magnitude (1/s) on the body's mid-plane
    grid/extent            Boxes3D, the grid's box
    grid/level{L}          Boxes3D, the blocks of refinement level L (refined runs), coloured
                           by level as in `tifish.viz.level_layout`
    series/force/{x,y,z}   Scalars, total fluid force on the body (N, world frame)
    series/M_mid           Scalars, bending moment at 0.5 ℓ (N m)
"""
from __future__ import annotations

import numpy as np


def open_stream(mode: str, target: str | None = None, name: str = "tifish"):
    """A rerun RecordingStream for ``mode``: "spawn", "save" (target = .rrd path),
    "connect" (target = URL, default rerun's), "serve" (gRPC server, prints its address)."""
    import rerun as rr

    rec = rr.RecordingStream(name)
    if mode == "save":
        if not target:
            raise ValueError("--rerun save needs a file name")
        rec.save(target)
    elif mode == "spawn":
        rec.spawn()
    elif mode == "connect":
        rec.connect_grpc(target) if target else rec.connect_grpc()
    elif mode == "serve":
        print(f"rerun: serving at {rec.serve_grpc()}")
    else:
        raise ValueError(f"unknown rerun mode {mode!r}")
    return rec


def _colours(values: np.ndarray) -> np.ndarray:
    """Diverging blue-white-red colours (uint8 RGB) for signed values, symmetric scale."""
    scale = float(np.max(np.abs(values))) or 1.0
    x = np.clip(values / scale, -1.0, 1.0)
    r = np.where(x > 0, 1.0, 1.0 + x)
    b = np.where(x < 0, 1.0, 1.0 - x)
    g = 1.0 - np.abs(x)
    return (np.stack([r, g, b], axis=-1) * 255).astype(np.uint8)


def level_colour(level: int) -> np.ndarray:
    """RGB (uint8) of refinement level ``level`` (`tifish.viz.level_layout.LEVEL_COLOURS`)."""
    from tifish.viz.level_layout import LEVEL_COLOURS

    hexa = LEVEL_COLOURS[level % len(LEVEL_COLOURS)]
    return np.array([int(hexa[i:i + 2], 16) for i in (1, 3, 5)], dtype=np.uint8)


class FrameLogger:
    """Logs one output frame of a running simulation to a rerun stream."""

    def __init__(self, rec, show_points: bool = False):
        self.rec = rec
        self.show_points = show_points

    def log_frame(self, t: float, mesh, *, points: np.ndarray | None = None,
                  vorticity: np.ndarray | None = None, boxes: list[tuple[np.ndarray, np.ndarray]] = (),
                  arrows: tuple[np.ndarray, np.ndarray] | None = None,
                  total_force: np.ndarray | None = None, moment_mid: float | None = None,
                  vertex_values: np.ndarray | None = None,
                  level_boxes: list[tuple[np.ndarray, np.ndarray]] = ()) -> None:
        """mesh: trimesh.Trimesh (world, m); points (P,3); vorticity (ny, nx) 1/s;
        boxes: [(lower corner (3,), upper corner (3,))]; arrows: (origins (S,3), vectors (S,3));
        total_force (3,) N; moment_mid N m; vertex_values: per-vertex scalars for colour;
        level_boxes: per refinement level, (lower corners (nb, 3), upper corners (nb, 3)) m."""
        import rerun as rr

        rec = self.rec
        rec.set_time("sim_time", duration=float(t))
        colours = None if vertex_values is None else _colours(np.asarray(vertex_values))
        rec.log("body/skin", rr.Mesh3D(vertex_positions=np.asarray(mesh.vertices, np.float32),
                                       triangle_indices=np.asarray(mesh.faces, np.uint32),
                                       vertex_colors=colours))
        if points is not None and self.show_points:
            rec.log("body/points", rr.Points3D(np.asarray(points, np.float32), radii=2e-6))
        if arrows is not None:
            rec.log("body/fluid_force", rr.Arrows3D(origins=np.asarray(arrows[0], np.float32),
                                                     vectors=np.asarray(arrows[1], np.float32)))
        if vorticity is not None:
            rec.log("flow/vorticity", rr.Image(np.asarray(vorticity, np.float32)))
        if boxes:
            lo = np.array([b[0] for b in boxes], float)
            hi = np.array([b[1] for b in boxes], float)
            rec.log("grid/extent", rr.Boxes3D(centers=(lo + hi) / 2, half_sizes=(hi - lo) / 2))
        for l, (lo, hi) in enumerate(level_boxes):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            rec.log(f"grid/level{l}", rr.Boxes3D(centers=(lo + hi) / 2, half_sizes=(hi - lo) / 2,
                                                 colors=level_colour(l)))
        if total_force is not None:
            for axis, name in enumerate("xyz"):
                rec.log(f"series/force/{name}", rr.Scalars(float(total_force[axis])))
        if moment_mid is not None:
            rec.log("series/M_mid", rr.Scalars(float(moment_mid)))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def replay(results_path: str, mode: str = "spawn", target: str | None = None) -> None:
    """`tifish view results.h5`: the centreline coloured by M, and the time series."""
    import rerun as rr

    from tifish.io.results import read_results

    res = read_results(results_path)
    rec = open_stream(mode, target, name="tifish-view")
    time, s = res["time"], res["s"]
    centre = res["kinematics/centreline"]
    M = res["beam/M"] if "beam/M" in res else np.zeros((len(time), len(s)))
    force = res["fluid/total_force"] if "fluid/total_force" in res else None
    mid = int(np.argmin(np.abs(s - s[-1] / 2)))
    colours = _colours(M)
    radius = float(s[-1]) * 0.02
    for i, t in enumerate(time):
        rec.set_time("sim_time", duration=float(t))
        rec.log("body/centreline", rr.Points3D(centre[i].astype(np.float32), colors=colours[i], radii=radius))
        rec.log("series/M_mid", rr.Scalars(float(M[i, mid])))
        if force is not None:
            for axis, name in enumerate("xyz"):
                rec.log(f"series/force/{name}", rr.Scalars(float(force[i, axis])))
    rec.flush()
    rec.disconnect()


def rrd_entities(path: str) -> dict[str, int]:
    """Rows per entity path of a saved .rrd file (for tests and checks)."""
    from collections import Counter

    import rerun.chunk as chunk

    rows: Counter = Counter()
    for ch in chunk.RrdReader(path).stream():
        rows[ch.entity_path] += ch.num_rows
    return dict(rows)
