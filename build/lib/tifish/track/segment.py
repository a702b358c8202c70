"""Reading the camera videos, estimating the empty-tank background, and the body's coverage.

Background. A larva is thin (under 0.5 mm) against a smooth, bright background, and in a short
high-speed clip it may never uncover part of the tank, so a per-pixel temporal statistic alone
leaves a ghost of the fish. We take the temporal median of up to 15 frames spread over the
clip (the larva moves, so most of the ghost is gone and the noise averages down; the blurs
below average it further) and then a grey-level morphological closing with a square wider
than the body's projected width: a closing removes every dark feature narrower than the
element and leaves smooth background unchanged, so the ghost is replaced by the surrounding
background level. (A square rather than a disc: OpenCV closes with a rectangle in time
independent of its size, with a 200 px disc, a 1024² image's larva, in seconds.)

Coverage. With the image formation ``I = B (1 − c · coverage)``, coverage = (1 − I/B) / c per
pixel, where the contrast c is the darkness of fully covered pixels: a high percentile of
(1 − I/B) over the frames (the head and trunk are many pixels wide and always fully covered).
"""
from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from tifish.errors import InputError
from tifish.track.cameras import Camera


def video_path(videos_dir: str | os.PathLike, name: str, listed: str | None = None) -> Path:
    """The video of camera ``name``: the manifest's entry, else ``<name>.avi`` or ``<name>/``."""
    d = Path(videos_dir)
    if listed:
        return d / listed
    for cand in (d / f"{name}.avi", d / name, d / f"{name}.mp4", d / f"{name}.mkv"):
        if cand.exists():
            return cand
    raise InputError(str(d), name, f"no video for camera {name!r} (expected {name}.avi or a folder {name}/ of PNG frames)")


def read_video(path: str | os.PathLike) -> np.ndarray:
    """All frames of a video file or a folder of image frames (sorted by name): (T,H,W) uint8.

    Raises InputError when the file is missing, unreadable, empty, or frames differ in size.
    """
    p = Path(path)
    if not p.exists():
        raise InputError(str(p), "", "no such video file or folder")
    frames = []
    if p.is_dir():
        names = sorted(q for q in p.iterdir() if q.suffix.lower() in (".png", ".tif", ".tiff", ".bmp", ".jpg"))
        for q in names:
            img = cv2.imread(str(q), cv2.IMREAD_GRAYSCALE)
            if img is None:
                raise InputError(str(q), "", "unreadable image frame")
            frames.append(img)
    else:
        cap = cv2.VideoCapture(str(p))
        if not cap.isOpened():
            raise InputError(str(p), "", "OpenCV cannot open this video")
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        while True:
            ok, img = cap.read()
            if not ok:
                break
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            frames.append(img)
        cap.release()
    if not frames:
        raise InputError(str(p), "", "no readable frames")
    shapes = {f.shape for f in frames}
    if len(shapes) > 1:
        raise InputError(str(p), "", f"frames differ in size: {sorted(shapes)}")
    return np.stack(frames)


def read_camera_videos(videos_dir: str | os.PathLike, cameras: list[Camera],
                       listed: dict[str, str] | None = None) -> tuple[list[np.ndarray], list[str]]:
    """Frames (T,H,W) uint8 of every camera, in calibration order, and the video paths.

    Checks that every camera has a video, all have the same number of frames, and each frame
    size equals the calibration's image size; InputError otherwise.
    """
    videos, paths = [], []
    for cam in cameras:
        p = video_path(videos_dir, cam.name, (listed or {}).get(cam.name))
        v = read_video(p)
        w, h = cam.image_size
        if v.shape[1:] != (h, w):
            raise InputError(str(p), "", f"frames are {v.shape[2]}x{v.shape[1]} px but the calibration of "
                             f"camera {cam.name!r} says {w}x{h}")
        videos.append(v)
        paths.append(str(p))
    counts = [v.shape[0] for v in videos]
    if len(set(counts)) > 1:
        detail = ", ".join(f"{c.name}: {n}" for c, n in zip(cameras, counts))
        raise InputError(str(videos_dir), "", f"videos have unequal frame counts ({detail})")
    return videos, paths


def estimate_background(frames: np.ndarray, feature_px: float) -> np.ndarray:
    """Empty-tank image (H,W) float32 from frames (T,H,W): temporal median of ≤ 15 frames, then a
    grey closing with a square ``feature_px`` (px) wide (wider than the larva), then a light blur
    to average the remaining noise."""
    T = frames.shape[0]
    pick = np.unique(np.linspace(0, T - 1, min(T, 15)).round().astype(int))
    med = np.median(frames[pick], axis=0).astype(np.float32)
    med = cv2.GaussianBlur(med, (0, 0), 1.0)
    k = int(np.ceil(feature_px)) | 1
    square = cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))
    closed = cv2.morphologyEx(med, cv2.MORPH_CLOSE, square, borderType=cv2.BORDER_REPLICATE)
    return cv2.GaussianBlur(closed, (0, 0), 2.0)


def darkness(frame: np.ndarray, background: np.ndarray) -> np.ndarray:
    """1 − I/B (float32, same shape), the fraction of light blocked."""
    return 1.0 - frame.astype(np.float32) / np.maximum(background, 1.0)


def estimate_contrast(frames: np.ndarray, background: np.ndarray, n: int = 8) -> float:
    """Darkness of fully covered pixels: median of the darkest 0.5 % of pixels over ≤ n frames,
    floored so a frame without a larva cannot give a zero."""
    T = frames.shape[0]
    pick = np.unique(np.linspace(0, T - 1, min(T, n)).round().astype(int))
    vals = []
    for k in pick:
        d = darkness(frames[k], background).ravel()
        m = max(20, d.size // 200)
        vals.append(np.median(np.partition(d, d.size - m)[-m:]))
    return float(max(np.median(vals), 0.05))


def coverage(frame: np.ndarray, background: np.ndarray, contrast: float) -> np.ndarray:
    """Body coverage (float32, same shape as frame): (1 − I/B) / contrast, clipped to [−0.5, 1.5]
    (not to [0, 1], so noise stays unbiased for the least-squares fit)."""
    return np.clip(darkness(frame, background) / contrast, -0.5, 1.5)
