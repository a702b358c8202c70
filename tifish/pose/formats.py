"""Readers (and, for the validation, writers) of other trackers' pose files -> `PoseTrack`.

Every reader returns the spine's keypoints, snout first, in the file's own units and image
axes (x right, y down for the video trackers), with a likelihood in [0, 1] per point (NaN
coordinates have likelihood 0). The first keypoint is taken as the snout (s = 0) and the last
as the tail tip (s = ℓ).

- `read_dlc`: DeepLabCut's CSV (three header rows: scorer / bodyparts / coords, then one row
  per frame: index, x, y, likelihood per body part) or its HDF5 table (pandas, same columns);
- `read_sleap`: a SLEAP analysis HDF5 (`tracks` stored (tracks, 2, nodes, frames),
  `node_names`, `track_occupancy` (frames, tracks), optional `point_scores`);
- `read_angles`: a tail-angle table (CSV with `head_x`, `head_y`, `head_angle`,
  `tail_angle_0` … `tail_angle_{n-1}`), turned into points: the first tail point H behind the
  head point along the body axis, then one segment of S per angle (angles from the body axis,
  cumulative, counter-clockwise in the table's x-y axes); spikes and short holes along the
  body are repaired first (`repair.repair_angles`); the chords whose angle was measured are
  marked (`PoseTrack.chords`), and only they are fitted.
"""
from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field

import numpy as np

from tifish.errors import InputError
from tifish.pose.repair import repair_angles


@dataclass
class PoseTrack:
    """Keypoints along the spine of one animal.

    points: (T,K,2) in file units (pixels, or table units). likelihood: (T,K) in [0,1].
    names: the K keypoint names, snout first. frames: (T,) frame numbers in the file.
    path: the source file. kind: "dlc", "sleap" or "angles". scale: metres per file unit when
    the format fixes it (angles tables), else None. y_down: image axes (y pointing down).
    chords: (T,K) bool or None; for chains of measured angles, whether the chord from point k
    to k+1 was measured (its points may still be placed by a filled-in angle).
    """

    points: np.ndarray
    likelihood: np.ndarray
    names: list[str]
    frames: np.ndarray
    path: str
    kind: str
    scale: float | None = None
    y_down: bool = True
    repaired: dict = field(default_factory=dict)
    chords: np.ndarray | None = None


def _pick_spine(path: str, available: list[str], spine: list[str]) -> list[int]:
    if len(spine) < 3:
        raise InputError(path, "--spine", f"needs at least 3 keypoints in order, got {len(spine)}")
    missing = [name for name in spine if name not in available]
    if missing:
        raise InputError(path, "--spine", f"no keypoint {missing[0]!r} in the file; it has "
                         f"{', '.join(available)}")
    return [available.index(name) for name in spine]


def read_dlc(path: str | os.PathLike, spine: list[str]) -> PoseTrack:
    """A DeepLabCut output file (CSV or HDF5), the keypoints ``spine`` in order (snout first)."""
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise InputError(p, "", "no such file")
    if p.lower().endswith((".h5", ".hdf5")):
        header, values, index = _dlc_h5(p)
    else:
        header, values, index = _dlc_csv(p)
    parts, coords = header
    names = list(dict.fromkeys(parts))
    cols = {(b, c): i for i, (b, c) in enumerate(zip(parts, coords))}
    for name in names:
        for c in ("x", "y", "likelihood"):
            if (name, c) not in cols:
                raise InputError(p, "coords", f"body part {name!r} has no {c!r} column")
    idx = _pick_spine(p, names, spine)
    pick = [names[i] for i in idx]
    xy = np.stack([np.stack([values[:, cols[(n, "x")]], values[:, cols[(n, "y")]]], -1) for n in pick], 1)
    lik = np.stack([values[:, cols[(n, "likelihood")]] for n in pick], 1)
    # DeepLabCut's index column is the frame number: rows cut from a longer file keep their times.
    frames = np.arange(values.shape[0]) if index is None else index
    return _track(p, "dlc", xy, lik, pick, frames)


def _frame_index(first_column: np.ndarray) -> np.ndarray | None:
    """The frame numbers when the index column holds increasing integers, else None."""
    v = np.asarray(first_column, dtype=float)
    if v.size and np.all(np.isfinite(v)) and np.all(v == np.round(v)) and np.all(np.diff(v) > 0):
        return v.astype(int)
    return None


def _dlc_csv(p: str):
    import pandas as pd

    with open(p, newline="", encoding="utf-8", errors="replace") as fh:
        rows = [row for _, row in zip(range(4), csv.reader(fh))]
    labels = [r[0].strip().lower() if r else "" for r in rows]
    if labels[:1] != ["scorer"] or len(rows) < 3:
        raise InputError(p, "row 1", "not a DeepLabCut CSV (expected the header rows scorer / "
                         "bodyparts / coords)")
    if labels[1] == "individuals":
        raise InputError(p, "row 2", "multi-animal DeepLabCut file (individuals row): not supported")
    if labels[1:3] != ["bodyparts", "coords"]:
        raise InputError(p, "rows 2-3", "not a DeepLabCut CSV (expected bodyparts and coords rows)")
    parts, coords = rows[1][1:], [c.strip() for c in rows[2][1:]]
    try:
        table = pd.read_csv(p, header=None, skiprows=3).to_numpy(dtype=float)
    except (ValueError, pd.errors.ParserError) as err:
        raise InputError(p, "data rows", f"not numbers ({err})") from None
    values = table[:, 1:]
    if values.shape[1] != len(parts):
        raise InputError(p, "data rows", f"{values.shape[1]} values per row, header has {len(parts)}")
    return (parts, coords), values, _frame_index(table[:, 0])


def _dlc_h5(p: str):
    import pandas as pd

    try:
        df = pd.read_hdf(p)
    except Exception as err:  # noqa: BLE001 - pandas/PyTables raise many kinds on a foreign file
        raise InputError(p, "", f"not a DeepLabCut HDF5 table ({type(err).__name__}: {err})") from None
    cols = df.columns
    if getattr(cols, "nlevels", 1) not in (3, 4) or "bodyparts" not in (cols.names or []):
        raise InputError(p, "columns", "not a DeepLabCut table (expected scorer/bodyparts/coords levels)")
    if cols.nlevels == 4:
        raise InputError(p, "columns", "multi-animal DeepLabCut file (individuals level): not supported")
    parts = [str(v) for v in cols.get_level_values("bodyparts")]
    coords = [str(v) for v in cols.get_level_values("coords")]
    try:
        index = _frame_index(df.index.to_numpy())
    except (TypeError, ValueError):
        index = None
    return (parts, coords), df.to_numpy(dtype=float), index


def read_sleap(path: str | os.PathLike, spine: list[str], track: int = 0) -> PoseTrack:
    """A SLEAP analysis HDF5 file, track number ``track``, the nodes ``spine`` in order."""
    import h5py

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise InputError(p, "", "no such file")
    try:
        f = h5py.File(p, "r")
    except OSError:
        raise InputError(p, "", "not an HDF5 file (expected a SLEAP analysis file)") from None
    with f:
        for key in ("tracks", "node_names"):
            if key not in f:
                raise InputError(p, f"/{key}", "missing (not a SLEAP analysis file)")
        tracks = np.asarray(f["tracks"][()], dtype=float)
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["node_names"][()]]
        occupancy = np.asarray(f["track_occupancy"][()]) if "track_occupancy" in f else None
        scores = np.asarray(f["point_scores"][()], dtype=float) if "point_scores" in f else None
    if tracks.ndim != 4 or tracks.shape[1] != 2 or tracks.shape[2] != len(names):
        raise InputError(p, "/tracks", f"has shape {tracks.shape}, expected (tracks, 2, {len(names)}, frames)")
    n_tracks, _, _, n_frames = tracks.shape
    if not 0 <= track < n_tracks:
        raise InputError(p, "--track", f"track {track} not in the file (it has {n_tracks})")
    idx = _pick_spine(p, names, spine)
    xy = np.transpose(tracks[track], (2, 1, 0))[:, idx, :]  # (frames, nodes, 2)
    lik = np.where(np.all(np.isfinite(xy), axis=-1), 1.0, 0.0)
    if scores is not None and scores.shape == (n_tracks, len(names), n_frames):
        lik = np.clip(np.nan_to_num(scores[track].T[:, idx]), 0.0, 1.0) * lik
    if occupancy is not None:
        occ = occupancy if occupancy.shape == (n_frames, n_tracks) else occupancy.T
        if occ.shape != (n_frames, n_tracks):
            raise InputError(p, "/track_occupancy", f"has shape {occupancy.shape}, expected ({n_frames}, {n_tracks})")
        lik = lik * (occ[:, track] > 0)[:, None]
    return _track(p, "sleap", xy, lik, [names[i] for i in idx], np.arange(n_frames))


def read_angles(path: str | os.PathLike, head_length: float, segment_length: float,
                scale: float = 1e-3) -> PoseTrack:
    """A tail-angle table (CSV) as points: head point, then H (m) back, then S (m) per angle.

    scale: metres per unit of head_x, head_y (default mm). Angles in rad. Empty cells or NaN
    mark what was not tracked; every point behind an untracked angle is unknown too.
    """
    import pandas as pd

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise InputError(p, "", "no such file")
    for name, value in (("--head-length", head_length), ("--segment-length", segment_length),
                        ("--scale", scale)):
        if value is None or not (np.isfinite(value) and value > 0):
            raise InputError(p, name, f"must be a positive length in metres, got {value}")
    try:
        df = pd.read_csv(p)
    except (ValueError, pd.errors.ParserError, UnicodeDecodeError) as err:
        raise InputError(p, "", f"not a CSV table ({err})") from None
    df.columns = [str(c).strip() for c in df.columns]
    for col in ("head_x", "head_y", "head_angle"):
        if col not in df.columns:
            raise InputError(p, col, "column missing (expected head_x, head_y, head_angle, tail_angle_0 ...)")
    n = 0
    while f"tail_angle_{n}" in df.columns:
        n += 1
    if n < 2:
        raise InputError(p, "tail_angle_0", "needs at least two tail-angle columns")
    try:
        table = df[["head_x", "head_y", "head_angle"] + [f"tail_angle_{i}" for i in range(n)]]
        table = table.apply(pd.to_numeric, errors="raise").to_numpy(dtype=float)
    except ValueError as err:
        raise InputError(p, "data rows", f"not numbers ({err})") from None
    head, heading = table[:, :2], table[:, 2]
    # Angles are measured from the body axis, not from the segment before: a missing one leaves
    # the others valid. Every hole is filled to place the points behind it, and only the
    # measured angles' chords are fitted.
    tail, repaired = repair_angles(table[:, 3:], longest=n)
    measured = np.isfinite(table[:, 3:]) & (tail == table[:, 3:])
    idx = np.arange(n)
    for row in tail:  # leading and trailing holes too: a placeholder that no fitted chord uses
        hole = ~np.isfinite(row)
        if hole.any() and not hole.all():
            row[hole] = np.interp(idx[hole], idx[~hole], row[~hole])
    back = heading + np.pi  # the body axis points from the head towards the tail
    steps = np.concatenate([np.full((len(table), 1), head_length), np.full((len(table), n), segment_length)], 1)
    angles = np.concatenate([back[:, None], back[:, None] + tail], 1)
    # Cumulative sums carry a NaN to every point behind it: an untracked angle breaks the chain.
    offsets = np.cumsum(steps[..., None] / scale * np.stack([np.cos(angles), np.sin(angles)], -1), 1)
    xy = np.concatenate([head[:, None, :], head[:, None, :] + offsets], 1)
    lik = np.where(np.all(np.isfinite(xy), axis=-1), 1.0, 0.0)
    names = ["head"] + [f"tail_{i}" for i in range(n + 1)]
    track = _track(p, "angles", xy, lik, names, np.arange(len(table)), scale=scale, y_down=False)
    track.repaired = repaired
    head_ok = np.all(np.isfinite(table[:, :3]), axis=1)
    track.chords = np.concatenate([head_ok[:, None], measured & head_ok[:, None],
                                   np.zeros((len(table), 1), bool)], axis=1)
    return track


def _track(p: str, kind: str, xy: np.ndarray, lik: np.ndarray, names: list[str], frames: np.ndarray,
           scale: float | None = None, y_down: bool = True) -> PoseTrack:
    if xy.shape[0] < 2:
        raise InputError(p, "", f"has {xy.shape[0]} frames; needs at least 2")
    lik = np.where(np.all(np.isfinite(xy), axis=-1), np.nan_to_num(lik), 0.0)
    return PoseTrack(points=xy, likelihood=lik, names=names, frames=frames, path=p, kind=kind,
                     scale=scale, y_down=y_down)


# ------------------------------------------------------------------ writers (validation, tests)

def write_dlc_csv(path: str | os.PathLike, points: np.ndarray, likelihood: np.ndarray,
                  names: list[str], scorer: str = "tifish_synthetic") -> None:
    """A DeepLabCut CSV of points (T,K,2) px and likelihood (T,K), body parts ``names``."""
    T, K, _ = points.shape
    data = np.concatenate([points, likelihood[..., None]], -1).reshape(T, 3 * K)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scorer"] + [scorer] * 3 * K)
        w.writerow(["bodyparts"] + [n for n in names for _ in range(3)])
        w.writerow(["coords"] + ["x", "y", "likelihood"] * K)
        for i, row in enumerate(data):
            w.writerow([i] + ["" if not np.isfinite(v) else f"{v:.6g}" for v in row])


def write_sleap(path: str | os.PathLike, points: np.ndarray, likelihood: np.ndarray,
                names: list[str]) -> None:
    """A one-track SLEAP analysis HDF5 of points (T,K,2) and scores (T,K), nodes ``names``."""
    import h5py

    with h5py.File(path, "w") as f:
        f["tracks"] = np.transpose(points, (2, 1, 0))[None]  # (1, 2, K, T), MATLAB order
        f["node_names"] = np.array([n.encode() for n in names])
        f["track_occupancy"] = np.any(likelihood > 0, axis=1).astype(np.uint8)[:, None]
        f["point_scores"] = likelihood.T[None]


def write_angles_csv(path: str | os.PathLike, head: np.ndarray, heading: np.ndarray,
                     tail: np.ndarray) -> None:
    """A tail-angle table: head (T,2) in table units, heading (T,) rad, tail angles (T,n) rad."""
    n = tail.shape[1]
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["head_x", "head_y", "head_angle"] + [f"tail_angle_{i}" for i in range(n)])
        for h, a, t in zip(head, heading, tail):
            w.writerow(["" if not np.isfinite(v) else f"{v:.9g}" for v in (*h, a, *t)])
