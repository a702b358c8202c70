"""Validation `track-synthetic`: render synthetic swimmers in three cameras, track, compare.

A steady swimmer and a fast start (`tifish.synth`) are rendered by `tifish.track.render` into a
paper-like three-camera set-up (`three_camera_setup`, rig turned 45° so the side cameras see
the larva obliquely), tracked by `tifish.track.pipeline.track_videos` with the default 3 dpf
larva, and compared with the truth on 41 common stations:

- ``centreline_rms_over_L``: RMS over frames and stations of |X_tracked(s) − X_true(s)| / ℓ;
- ``heading_err_deg``: RMS over frames of the angle between tracked and true head x axes;
- ``curvature_rms_rel``: RMS(κ_tracked − κ_true) / RMS(κ_true) over frames and stations;
- ``frames_per_s``: tracked frames per second of tracking wall time (background estimation
  included, video decoding excluded) on this machine; ``frames_per_cpu_s`` per second of the
  process's CPU time (what the machine's load does not change).

Each metric is given per case (``..._steady``, ``..._fast_start``) and as the worse of the two.
Issue 7 asks for ≤ 0.01, ≤ 2°, ≤ 0.1 and ≥ 5 frames/s. Presets: ``quick`` (CI: 320² px,
36 frames of each motion at 2000 fps), ``full`` (1024² px, 40 ms at 2000 fps = 81 frames each).
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

PRESETS = {
    "quick": {"image": 320, "frames": 36, "steady_start": 0.025},
    "full": {"image": 1024, "frames": 81, "steady_start": 0.020},
}
REFERENCE = {"centreline_rms_over_L": 0.01, "heading_err_deg": 2.0, "curvature_rms_rel": 0.1,
             "frames_per_s": 5.0}


def window(seq, t0: float, n: int):
    """The n frames of a Sequence from time t0 on (a new Sequence)."""
    from tifish.io.sequence import Sequence

    i0 = int(np.searchsorted(seq.time, t0 - 1e-12))
    sl = slice(i0, i0 + n)
    if seq.time[sl].size < n:
        raise ValueError(f"sequence too short for {n} frames from t = {t0} s")
    return Sequence(time=seq.time[sl], head_position=seq.head_position[sl],
                    head_rotation=seq.head_rotation[sl], s=seq.s, curvature=seq.curvature[sl],
                    length=seq.length, morphology=seq.morphology, age_dpf=seq.age_dpf,
                    fps=seq.fps, source=seq.source)


def compare(truth, tracked, n: int = 41) -> dict:
    """Centreline, heading and curvature errors of ``tracked`` against ``truth`` (same frames)."""
    from tifish.body.centreline import centreline_from_curvature, head_to_world, quat_to_matrix

    L = truth.length
    s = np.linspace(0.0, L, n)

    def world(seq):
        k = np.array([np.interp(s, seq.s, kk) for kk in seq.curvature])
        r = centreline_from_curvature(s, k).r
        return head_to_world(r, seq.head_position, seq.head_rotation), k

    xa, ka = world(truth)
    xb, kb = world(tracked)
    d = np.linalg.norm(xa - xb, axis=-1)
    ha = quat_to_matrix(truth.head_rotation)[:, :, 0]
    hb = quat_to_matrix(tracked.head_rotation)[:, :, 0]
    ang = np.degrees(np.arccos(np.clip(np.sum(ha * hb, axis=1), -1.0, 1.0)))
    return {"centreline_rms_over_L": float(np.sqrt(np.mean(d ** 2)) / L),
            "centreline_max_over_L": float(d.max() / L),
            "heading_err_deg": float(np.sqrt(np.mean(ang ** 2))),
            "heading_max_deg": float(ang.max()),
            "curvature_rms_rel": float(np.sqrt(np.mean((ka - kb) ** 2)) / np.sqrt(np.mean(ka ** 2)))}


def track_case(truth, folder: Path, image: int, **track_options) -> dict:
    """Render ``truth`` into three cameras framing its motion, track it, and compare."""
    from tifish.io.sequence import read_sequence, write_sequence
    from tifish.body.centreline import centreline_from_curvature, head_to_world
    from tifish.track.cameras import three_camera_setup
    from tifish.track.pipeline import track_videos
    from tifish.track.render import render_videos

    folder.mkdir(parents=True, exist_ok=True)
    write_sequence(folder / "truth.h5", truth)
    pts = head_to_world(centreline_from_curvature(truth.s, truth.curvature).r,
                        truth.head_position, truth.head_rotation).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    fov = float(np.max(hi[:2] - lo[:2])) + 0.35 * truth.length
    three_camera_setup(folder / "cams.json", centre=0.5 * (lo + hi), field_of_view=fov,
                       image_size=(image, image), azimuth_deg=45.0)
    t0 = time.perf_counter()
    render_videos(folder / "truth.h5", folder / "cams.json", folder / "videos")
    render_s = time.perf_counter() - t0
    summary = track_videos(folder / "videos", folder / "cams.json", folder / "tracked.h5",
                           age_dpf=truth.age_dpf or 3.0, **track_options)
    out = compare(truth, read_sequence(folder / "tracked.h5"))
    out.update(frames_per_s=summary["frames_per_s"], frames_per_cpu_s=summary["frames_per_cpu_s"],
               render_s=render_s, repaired_frames=summary["repaired_frames"],
               frames_without_camera=sum(n == 0 for n in summary["cameras_used"]),
               pixel_um=1e6 * fov / image, frames=summary["frames"])
    return out


def run(preset: str = "quick") -> dict:
    """Run the case (see the module docstring); returns {"metrics", "reference", "passed"}."""
    from tifish.synth.faststart import fast_start
    from tifish.synth.steady import steady_swimmer

    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, not {preset!r}")
    p = PRESETS[preset]
    n = p["frames"]
    cases = {
        "steady": window(steady_swimmer(cycles=3.0), p["steady_start"], n),
        "fast_start": window(fast_start(beats=3.0), 0.0, n),
    }
    metrics: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="tifish-track-") as tmp:
        for name, truth in cases.items():
            res = track_case(truth, Path(tmp) / name, p["image"])
            for key, val in res.items():
                metrics[f"{key}_{name}"] = float(val)
    for key in ("centreline_rms_over_L", "heading_err_deg", "curvature_rms_rel"):
        metrics[key] = max(metrics[f"{key}_steady"], metrics[f"{key}_fast_start"])
    metrics["frames_per_s"] = min(metrics["frames_per_s_steady"], metrics["frames_per_s_fast_start"])
    passed = all(metrics[k] <= REFERENCE[k] for k in ("centreline_rms_over_L", "heading_err_deg",
                                                      "curvature_rms_rel"))
    passed = passed and metrics["frames_per_s"] >= REFERENCE["frames_per_s"]
    return {"metrics": metrics, "reference": dict(REFERENCE), "passed": bool(passed)}
