"""Synthetic high-speed video of a sequence: the body's skin seen by each calibrated camera.

Each frame is the larva's surface (elliptic cross-sections of the morphology around the
centreline of the sequence, at the exact sequence time through `BodyKinematics`) projected into
the camera and filled triangle by triangle (the silhouette of an opaque body is the union of
its projected triangles, whatever their depth order). Coverage is computed on an 8× finer grid
and area-averaged to pixels (sub-pixel edges; OpenCV's fill includes pixels its edges
touch, which widens the silhouette by about half a fine pixel, 0.06 px, all round), optionally averaged over several
instants within the exposure (motion blur), blurred by a Gaussian point-spread function, and
turned into a dark larva on a bright, vignetted background with Gaussian sensor noise:
``I = B (1 − contrast · coverage) + noise`` (8-bit).

Output per camera: ``<name>.avi`` (FFV1, lossless, 8-bit grey; readable with cv2.VideoCapture)
or a folder ``<name>/000000.png ...``; plus ``videos.json`` recording the frame rate, the time of
the first frame and the rendering settings. AVI containers are written at a nominal 100 fps
(the muxer rejects 2000 fps time bases); the true rate is in ``videos.json``.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

from tifish.body.centreline import centreline_from_curvature
from tifish.body.kinematics import BodyKinematics
from tifish.errors import InputError
from tifish.io.atomic import atomic_write
from tifish.track.cameras import Camera, read_cameras

MANIFEST = "videos.json"
SUPERSAMPLE = 8
AVI_NOMINAL_FPS = 100.0


@dataclass
class RenderSettings:
    """Image formation. background: grey level at the image centre. vignetting: relative drop
    at the corners. contrast: fraction of light the larva blocks. blur_sigma: Gaussian PSF, px.
    noise_sigma: sensor noise, grey levels. motion_blur: exposure as a fraction of the frame
    interval (0: none). motion_samples: instants averaged over the exposure. seed: noise seed.
    n_around, n_along: surface mesh resolution."""

    background: float = 210.0
    vignetting: float = 0.15
    contrast: float = 0.75
    blur_sigma: float = 1.0
    noise_sigma: float = 2.0
    motion_blur: float = 0.0
    motion_samples: int = 3
    seed: int = 0
    n_around: int = 16
    n_along: int = 121


def body_rings(kin: BodyKinematics, t: float, n_along: int = 121, n_around: int = 16) -> np.ndarray:
    """World-frame surface points (n_along, n_around, 3), m, of the body at time t (s).

    Curvature is taken piecewise linear between the sequence's stations (SPEC convention), so
    the finer stations used here lie exactly on the sequence's centreline.
    """
    L = kin.length
    s = np.linspace(0.0, L, n_along)
    kappa = np.interp(s, kin.s, kin.curvature(t))
    c = centreline_from_curvature(s, kappa)
    hf = kin.head_frame(t)
    R = hf.rotation
    centre = hf.position + c.r @ R[:, :2].T
    lateral = np.outer(-np.sin(c.theta), R[:, 0]) + np.outer(np.cos(c.theta), R[:, 1])
    dorsal = R[:, 2]
    m = kin.morphology
    a = 0.5 * m.width_at(s)[:, None, None]
    b = 0.5 * m.height_at(s)[:, None, None]
    phi = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    return (centre[:, None, :] + a * np.cos(phi)[None, :, None] * lateral[:, None, :]
            + b * np.sin(phi)[None, :, None] * dorsal[None, None, :])


def _triangles(rings: np.ndarray) -> np.ndarray:
    """Surface triangles (F,3,3) of a ring mesh, with fan caps at both ends."""
    n, m = rings.shape[:2]
    i = np.arange(n - 1)[:, None]
    j = np.arange(m)[None, :]
    j1 = (j + 1) % m
    a, b = rings[i, j], rings[i, j1]
    c, d = rings[i + 1, j], rings[i + 1, j1]
    side = np.concatenate([np.stack([a, b, c], -2).reshape(-1, 3, 3),
                           np.stack([b, d, c], -2).reshape(-1, 3, 3)])
    caps = []
    for k in (0, n - 1):
        ctr = np.broadcast_to(rings[k].mean(axis=0), (m, 3))
        caps.append(np.stack([ctr, rings[k], rings[k, (np.arange(m) + 1) % m]], 1))
    return np.concatenate([side] + caps)


def _skin_triangles(kin: BodyKinematics, t: float, st: RenderSettings) -> np.ndarray:
    """Surface triangles (F,3,3) from `tifish.body.skin.skin_mesh` when that module exists,
    else from `body_rings` (the same elliptic-section surface)."""
    try:
        from tifish.body.skin import skin_mesh
    except ImportError:
        return _triangles(body_rings(kin, t, st.n_along, st.n_around))
    mesh = skin_mesh(kin, t, n_around=st.n_around, n_along=st.n_along)
    return np.asarray(mesh.vertices)[np.asarray(mesh.faces)]


def coverage_image(cam: Camera, triangles: np.ndarray, out: np.ndarray) -> None:
    """Add the body's pixel coverage (area fraction, 0..1) in ``cam`` to ``out`` (H,W) float32.

    triangles: (F,3,3) world-frame surface triangles, m. Triangles behind the camera are skipped.
    """
    h, w = out.shape
    pts = triangles.reshape(-1, 3)
    front = cam.depth(pts).reshape(-1, 3).min(axis=1) > 0
    px = cam.project(pts).reshape(-1, 3, 2)[front]
    if px.size == 0:
        return
    lo = np.floor(px.reshape(-1, 2).min(axis=0)).astype(int) - 1
    hi = np.ceil(px.reshape(-1, 2).max(axis=0)).astype(int) + 2
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [w, h])
    if np.any(hi <= lo):
        return
    ss = SUPERSAMPLE
    sub = np.zeros(((hi[1] - lo[1]) * ss, (hi[0] - lo[0]) * ss), np.uint8)
    # Pixel centres are integers: fine-grid centre k maps to (k + 0.5)/ss − 0.5 (coarse px).
    shift = 4
    fine = np.round((((px - lo) + 0.5) * ss - 0.5) * (1 << shift)).astype(np.int32)
    for tri in fine:
        cv2.fillConvexPoly(sub, tri, 255, cv2.LINE_8, shift)
    small = cv2.resize(sub.astype(np.float32) / 255.0, (hi[0] - lo[0], hi[1] - lo[1]),
                       interpolation=cv2.INTER_AREA)
    out[lo[1]:hi[1], lo[0]:hi[0]] += small


def background_image(size: tuple[int, int], st: RenderSettings) -> np.ndarray:
    """Bright background (H,W) float32 with a smooth radial fall-off (vignetting)."""
    w, h = size
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    r2 = ((x - (w - 1) / 2) ** 2 + (y - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2 + ((h - 1) / 2) ** 2)
    return (st.background * (1.0 - st.vignetting * r2)).astype(np.float32)


def render_frame(cam: Camera, kin: BodyKinematics, t: float, dt: float, st: RenderSettings,
                 background: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One 8-bit frame (H,W) of ``cam`` at time t (s); dt: frame interval (s) for motion blur."""
    w, h = cam.image_size
    cov = np.zeros((h, w), np.float32)
    if st.motion_blur > 0 and st.motion_samples > 1:
        offs = (np.linspace(0.0, 1.0, st.motion_samples) - 0.5) * st.motion_blur * dt
    else:
        offs = np.zeros(1)
    times = np.clip(t + offs, kin.t_start, kin.t_end)
    for ti in times:
        coverage_image(cam, _skin_triangles(kin, float(ti), st), cov)
    cov /= len(times)
    np.minimum(cov, 1.0, out=cov)
    if st.blur_sigma > 0:
        cov = cv2.GaussianBlur(cov, (0, 0), st.blur_sigma)
    img = background * (1.0 - st.contrast * cov)
    if st.noise_sigma > 0:
        img = img + rng.normal(0.0, st.noise_sigma, img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def render_videos(sequence_path: str | os.PathLike, cameras_path: str | os.PathLike,
                  out_dir: str | os.PathLike, video_format: str = "avi",
                  settings: RenderSettings | None = None, frames: slice | None = None) -> dict:
    """Render one video per camera of the sequence in ``sequence_path`` (seq.h5).

    cameras_path: calibration JSON (`tifish.track.cameras`). out_dir: folder for the videos
    and ``videos.json``. video_format: "avi" (lossless FFV1) or "png" (a folder of frames per
    camera). settings: `RenderSettings` (defaults if None). frames: which sequence frames to
    render (all if None). Returns the manifest written to ``videos.json``.
    """
    from tifish.io.sequence import read_sequence

    if video_format not in ("avi", "png"):
        raise InputError("--format", "", f"must be avi or png, not {video_format!r}")
    st = settings or RenderSettings()
    seq = read_sequence(sequence_path)
    cams = read_cameras(cameras_path)
    kin = BodyKinematics(seq)
    idx = np.arange(seq.time.size)[frames or slice(None)]
    fps = float(seq.fps) if seq.fps else float(1.0 / np.median(np.diff(seq.time)))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {}
    for ci, cam in enumerate(cams):
        rng = np.random.default_rng([st.seed, ci])
        bg = background_image(cam.image_size, st)
        frames_iter = (render_frame(cam, kin, float(seq.time[k]), 1.0 / fps, st, bg, rng) for k in idx)
        files[cam.name] = _write_video(out, cam, frames_iter, video_format)
    manifest = {"format": "tifish.videos", "version": 1, "fps": fps,
                "time0": float(seq.time[idx[0]]), "frame_count": int(idx.size),
                "videos": files, "sequence": os.fspath(sequence_path),
                "cameras": os.fspath(cameras_path), "render": asdict(st)}
    with atomic_write(out / MANIFEST) as tmp:
        tmp.write_text(json.dumps(manifest, indent=1))
    return manifest


def _write_video(out: Path, cam: Camera, frames, video_format: str) -> str:
    w, h = cam.image_size
    if video_format == "png":
        folder = out / cam.name
        folder.mkdir(exist_ok=True)
        for old in folder.glob("*.png"):
            old.unlink()
        for k, img in enumerate(frames):
            cv2.imwrite(str(folder / f"{k:06d}.png"), img)
        return cam.name
    name = f"{cam.name}.avi"
    tmp = out / f".{name}.tmp.avi"
    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"FFV1"), AVI_NOMINAL_FPS, (w, h), False)
    if not writer.isOpened():
        raise InputError(str(out / name), "", "OpenCV cannot write FFV1 AVI here; use --format png")
    try:
        for img in frames:
            writer.write(img)
    finally:
        writer.release()
    os.replace(tmp, out / name)
    return name
