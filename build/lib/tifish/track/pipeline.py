"""`tifish track`: multi-camera videos -> seq.h5, by fitting the body model frame by frame.

Steps: read the calibration and one video per camera (checked: every camera present, equal
frame counts, frame size = calibration size); estimate each camera's background and contrast;
find the larva in the first frame (triangulated blob centre, best straight axes, both head
directions, each screened at the coarsest stage, the best carried through the coarse-to-fine
fit and restarted once from its result); then fit every following frame from a
constant-velocity prediction (a frame whose residual jumps is refitted from coarser stages);
track runs of frames whose residual still stands out again from the good frames next to them
(backwards, forwards, backwards; a step whose starting states have not changed since it last
ran is not repeated), keeping the better fit; optionally smooth the state trajectories
(Savitzky-Golay); write seq.h5.
"""
from __future__ import annotations

import json
import os
import time as _time
from pathlib import Path

import numpy as np

from tifish.body.larva import default_larva
from tifish.body.morphology import Morphology
from tifish.errors import InputError
from tifish.track.cameras import read_cameras, triangulate
from tifish.track.fit import Fitter, FitSettings
from tifish.track.start import initial_candidates, predict
from tifish.track.model import BodyModel, matrix_to_quat
from tifish.track.render import MANIFEST
from tifish.track.segment import coverage, estimate_background, estimate_contrast, read_camera_videos


def read_morphology(path: str | os.PathLike) -> tuple[Morphology, float]:
    """Morphology and body length (m) from an HDF5 file with a ``/morphology`` group and a root
    ``length`` attribute (a seq.h5 qualifies)."""
    from tifish.io.h5util import attr_float, open_h5, read_array

    p = os.fspath(path)
    f = open_h5(p)
    with f:
        if "morphology" not in f:
            raise InputError(p, "/morphology", "missing")
        length = attr_float(f, p, "/", "length")
        ms = read_array(f, p, "morphology/s", 1)
        M = ms.shape[0]
        morph = Morphology(s=ms, width=read_array(f, p, "morphology/width", 1, (M,)),
                           height=read_array(f, p, "morphology/height", 1, (M,)),
                           density=attr_float(f, p, "morphology", "density"))
    if not (length > 0) or np.any(morph.width[1:-1] <= 0) or np.any(morph.height[1:-1] <= 0):
        raise InputError(p, "/morphology", "length, width and height must be positive")
    return morph, float(length)


def _read_manifest(videos_dir: Path) -> dict:
    p = videos_dir / MANIFEST
    if not p.exists():
        return {}
    try:
        doc = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise InputError(str(p), "", f"unreadable manifest ({err})") from None
    if not isinstance(doc, dict):
        raise InputError(str(p), "", "manifest is not a JSON object")
    return doc


def smooth_states(positions: np.ndarray, rotations: np.ndarray, controls: np.ndarray,
                  window: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Savitzky-Golay smoothing (cubic, ``window`` frames, odd) of positions (T,3), rotations
    (T,3,3) (through sign-continuous quaternions, renormalised) and controls (T,n)."""
    from scipy.signal import savgol_filter
    from tifish.body.centreline import quat_continuous, quat_to_matrix

    T = positions.shape[0]
    w = min(window | 1, T if T % 2 else T - 1)
    if w < 5:
        return positions, rotations, controls
    q = quat_continuous(matrix_to_quat(rotations))
    f = lambda a: savgol_filter(a, w, 3, axis=0, mode="interp")  # noqa: E731
    q = f(q)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return f(positions), quat_to_matrix(q), f(controls)


def track_videos(videos_dir: str | os.PathLike, cameras_path: str | os.PathLike,
                 out_path: str | os.PathLike, age_dpf: float = 3.0,
                 morphology_path: str | os.PathLike | None = None, fps: float | None = None,
                 smooth: int = 0, n_control: int = 6, n_stations: int = 41,
                 settings: FitSettings | None = None) -> dict:
    """Track the larva in one video per camera and write seq.h5 (SPEC.md section 2).

    videos_dir: folder with ``<camera>.avi`` or ``<camera>/`` PNG folders (and, when rendered
    by tifish, ``videos.json`` giving fps and the first frame's time). cameras_path: the
    calibration JSON. age_dpf: default larva's age (days) when no morphology_path (a seq.h5-like
    HDF5 with /morphology and attr length) is given. fps: frame rate (Hz), needed when the
    videos do not carry it. smooth: Savitzky-Golay window in frames (0: off). n_control:
    curvature control points; n_stations: stations written. Returns a summary
    {frames, wall_s, frames_per_s, cpu_s, frames_per_cpu_s, residual_rms (per frame),
    cameras_used (per frame), ...}; the timings cover fitting and background estimation,
    not video decoding.
    """
    from tifish.io.sequence import Sequence, write_sequence

    vdir = Path(videos_dir)
    if not vdir.is_dir():
        raise InputError(str(vdir), "", "no such videos folder")
    cams = read_cameras(cameras_path)
    manifest = _read_manifest(vdir)
    listed = manifest.get("videos") if isinstance(manifest.get("videos"), dict) else None
    videos, paths = read_camera_videos(vdir, cams, listed)
    rate = fps or manifest.get("fps")
    if not rate:
        import cv2
        cap = cv2.VideoCapture(paths[0])
        rate = cap.get(cv2.CAP_PROP_FPS) if cap.isOpened() else 0.0
        cap.release()
        if not rate:
            raise InputError(str(vdir), "", "frame rate unknown: give --fps")
    rate = float(rate)
    time0 = float(manifest.get("time0", 0.0))
    if morphology_path is not None:
        morph, length = read_morphology(morphology_path)
        age = None
    else:
        morph, length = default_larva(age_dpf)
        age = float(age_dpf)

    t_start = _time.perf_counter()
    cpu_start = _time.process_time()
    model = BodyModel(morph, length, n_stations=n_stations, n_control=n_control)
    st = settings or FitSettings()
    fitter = Fitter(model, cams, st)
    aim = triangulate(cams, [np.array([(c.image_size[0] - 1) / 2, (c.image_size[1] - 1) / 2]) for c in cams])
    scale = [c.pixel_scale(aim) for c in cams]
    thick = float(max(morph.width.max(), morph.height.max()))
    bgs = [estimate_background(v, 2.5 * thick * sc + 3) for v, sc in zip(videos, scale)]
    contrast = [estimate_contrast(v, b) for v, b in zip(videos, bgs)]

    def cov_fn(ci, frame, roi):
        x0, y0, x1, y1 = roi
        return coverage(frame[y0:y1, x0:x1], bgs[ci][y0:y1, x0:x1], contrast[ci])

    T = videos[0].shape[0]
    margin = 0.1 * length * max(scale)

    def step(k, prev):
        """Fit frame k from the states of the two frames before it in tracking order."""
        frames = [v[k] for v in videos]
        p, R, c = predict(prev)
        x_pred = np.concatenate([p / length, np.zeros(3), c * length])
        views = fitter.make_views(frames, cov_fn, x_pred, R, st.stages, margin)
        x, rms = fitter.fit(x_pred, R, views, st.stages)
        return model.split(x, R), rms, sum(v is not None for v in views), (x_pred, R)

    # A step's result depends only on the frame and the two states it starts from, so each
    # (frame, direction) remembers the versions of those states it was last tracked from: the
    # repair passes below skip steps that could only repeat an earlier outcome.
    version = np.zeros(T, int)
    tracked_from: dict[tuple[int, int], tuple[int, int]] = {}

    def sources(k, direction):
        return tuple(int(version[j]) if 0 <= j < T else -1 for j in (k - direction, k - 2 * direction))

    history, rms_all, used = [], [], []
    for k in range(T):
        if k == 0:
            state, rms = _first_frame(fitter, [v[0] for v in videos], cov_fn, st, length * max(scale))
            n_used = len(cams)
        else:
            tracked_from[k, 1] = sources(k, 1)
            state, rms, n_used, (x_pred, R) = step(k, history[-2:])
            typical = np.median(rms_all[-20:])
            if rms > st.refit_ratio * typical:
                frames = [v[k] for v in videos]
                views = fitter.make_views(frames, cov_fn, x_pred, R, st.refit_stages, 3 * margin)
                x2, rms2 = fitter.fit(x_pred, R, views, st.refit_stages, st.refit_max_nfev)
                if rms2 < rms:
                    state, rms = model.split(x2, R), rms2
        history.append(state)
        rms_all.append(rms)
        used.append(n_used)

    # Repair: runs of frames whose residual stands out against the better-fitted frames (the
    # first frames, found from scratch; a thin tail the forward pass lost) are tracked again
    # from the good frame next to them, backwards then forwards then backwards, and each frame
    # keeps whichever fit explains its images better.
    repaired = 0
    for direction in (-1, 1, -1):
        typical = float(np.percentile(rms_all, 30))
        bad = np.array(rms_all) > st.repair_ratio * typical
        order = range(T - 2, -1, -1) if direction < 0 else range(1, T)
        k_iter = iter(order)
        for k in k_iter:
            good = k - direction  # the neighbour the run is tracked from
            if not (bad[k] and 0 <= good < T and not bad[good]):
                continue
            nxt = good - direction
            prev = [history[nxt], history[good]] if 0 <= nxt < T else [history[good]]
            j = k
            while 0 <= j < T and bad[j]:
                if tracked_from.get((j, direction)) != sources(j, direction):
                    tracked_from[j, direction] = sources(j, direction)
                    state, rms, n_used, _ = step(j, prev)
                    if rms < rms_all[j]:
                        history[j], rms_all[j], used[j] = state, rms, n_used
                        version[j] += 1
                        repaired += 1
                prev = [prev[-1], history[j]]
                bad[j] = False
                j += direction

    pos = np.array([h[0] for h in history])
    rot = np.array([h[1] for h in history])
    ctl = np.array([h[2] for h in history])
    if smooth:
        pos, rot, ctl = smooth_states(pos, rot, ctl, smooth)
    wall = _time.perf_counter() - t_start
    cpu = _time.process_time() - cpu_start
    from tifish.body.centreline import quat_continuous
    seq = Sequence(time=time0 + np.arange(T) / rate, head_position=pos,
                   head_rotation=quat_continuous(matrix_to_quat(rot)), s=model.s.copy(),
                   curvature=ctl @ model.B.T, length=length, morphology=morph, age_dpf=age,
                   fps=rate, source="tifish track: " + ", ".join(paths))
    write_sequence(out_path, seq)
    return {"frames": T, "wall_s": wall, "frames_per_s": T / wall, "cpu_s": cpu,
            "frames_per_cpu_s": T / cpu, "residual_rms": rms_all,
            "cameras_used": used, "repaired_frames": repaired, "contrast": contrast,
            "source": seq.source}


def _first_frame(fitter: Fitter, frames, cov_fn, st: FitSettings, body_px: float):
    """Global search and full fit in the first frame -> ((position, R, control), rms).

    Every straight starting pose (`initial_candidates`) is fitted at the coarsest stage only
    (st.screen_max_nfev iterations); those whose residual is within st.screen_keep of the
    best go through the remaining stages, and the best of them is refitted from its own
    result through st.restart_stages (fresh crops and sample-segment pairs around the body
    it has found: the first coarse-to-fine pass starts from a straight body, and its last
    stages can stall with the tail not yet in place)."""
    import cv2

    model = fitter.model
    coarse = []
    for ci, (cam, fr) in enumerate(zip(fitter.cameras, frames)):
        w, h = cam.image_size
        coarse.append(cv2.GaussianBlur(cov_fn(ci, fr, (0, 0, w, h)), (0, 0), 2.0))
    first, rest = st.first_stages[:1], st.first_stages[1:]

    def refit(state, stages, nfev, margin):
        pos, R, c = state
        x0 = model.state(pos, R, c, R)
        views = fitter.make_views(frames, cov_fn, x0, R, stages, margin)
        x, rms = fitter.fit(x0, R, views, stages, nfev, st.search_lm_rtol)
        return model.split(x, R), rms

    screened = [refit((pos, R, np.zeros(model.n_control)), first, st.screen_max_nfev, 0.6 * body_px)
                for pos, R in initial_candidates(fitter, coarse)]
    lowest = min(rms for _, rms in screened)
    best = None
    for state, rms in screened:
        if rms > st.screen_keep * lowest:
            continue
        if rest:
            state, rms = refit(state, rest, st.first_max_nfev, 0.3 * body_px)
        if best is None or rms < best[1]:
            best = (state, rms)
    if st.restart_stages:
        again = refit(best[0], st.restart_stages, st.first_max_nfev, 0.3 * body_px)
        if again[1] < best[1]:
            best = again
    return best
