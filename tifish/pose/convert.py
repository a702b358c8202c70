"""A pose track -> `seq.h5`: screening, scale, midline fit, repair, smoothing, bouts, provenance.

`import_track` runs the steps in order:

1. the frames asked for (``frames`` = (A, B), Python slice rules);
2. `repair.screen` drops unlikely, out-of-image and off-body keypoints;
3. the keypoints' arc-length positions σ_k are the cumulative median segment lengths over the
   recording (the body is inextensible), their sum the spine length in file units; the scale
   (m per unit) is given, fixed by the format, or the body length over that spine length;
4. image axes (y down) become world axes (y up, z up out of the dish), so angles stay
   counter-clockwise positive about +z; the body is planar at the constant depth z = 0;
5. `midline.fit_frames` fits every frame; frames that could not be fitted, fit badly (RMS
   distance of the points to the curve above ``max_rms`` × ℓ) or jump (`repair.jumps`) are
   unusable; `repair.segments` bridges gaps of up to ``max_gap`` s and splits at longer ones;
6. per segment the fit parameters (ψ, c, snout) are bridged and smoothed in time
   (`repair.smooth_in_time`: an order-4 Whittaker smoother that halves a wave 3.8 times the
   fastest tail beat found in the data, `bouts.beat_bandwidth`, unless ``smooth`` gives a
   bandwidth in s; a cubic smoothing spline by generalised cross-validation where there is
   no beat). Tail-angle tables (chains of
   angles) are fitted twice: the first fit finds the outlying angles, then the angles are
   smoothed in time (`repair.smooth_chords`) and fitted again with a light spatial penalty,
   whose fit parameters are smoothed at the same bandwidth;
7. with ``bouts``, each segment is split into swim bouts (`bouts.find_bouts`);
8. each piece becomes a Sequence on ``stations`` uniform stations, with the default larva's
   morphology scaled to ℓ, and is written atomically with provenance attributes.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tifish.errors import InputError
from tifish.pose import repair
from tifish.pose.formats import PoseTrack
from tifish.pose.midline import fit_frames, make_basis

SHORTEST = 8  # frames: the fewest a piece may have (the temporal smoothing needs a few per beat)
LOOSE = 4.0  # a fit parameter with this many times its median variance is bridged, not trusted
CHAIN_PENALTY = 3e-5  # spatial penalty of the fit to a time-smoothed chain (import-synthetic: 3e-4 biases, 3e-6 is noisy)
PLANAR = "planar body at constant depth z = 0, seen from above (2D pose import)"


@dataclass
class ImportOptions:
    """fps: frames per second. scale: m per file unit, or None. length: body length ℓ (m), or
    None. age_dpf: for the metadata. frames: (A, B) or None. min_likelihood: DLC/SLEAP
    threshold. max_gap: longest bridged gap (s). smooth: temporal smoothing bandwidth (s), or None
    for the one the tail beat sets (step 6).
    head: stiff head's end, s/ℓ. stations: output stations. bouts: split into bouts.
    max_rms: largest RMS point-to-curve distance of a usable frame (fraction of ℓ; not applied
    to angle tables, whose chained points drift by construction). outlier: a point farther
    than this × ℓ from its frame's curve is dropped (`midline.fit_frames`)."""

    fps: float
    scale: float | None = None
    length: float | None = None
    age_dpf: float | None = None
    frames: tuple[int | None, int | None] | None = None
    min_likelihood: float = 0.5
    max_gap: float = 0.02
    smooth: float | None = None
    head: float = 0.1
    stations: int = 101
    bouts: bool = False
    max_rms: float = 0.03
    outlier: float = 0.03


@dataclass
class Piece:
    """One output: frames [start, stop) of the (sliced) track, time (N,) s, psi (N,) rad,
    coef (N,J), snout (N,2) m, the tail-beat frequency (Hz) when it is a bout, and the
    temporal smoothing bandwidth (s, or "gcv") its stretch was smoothed with."""

    start: int
    stop: int
    time: np.ndarray
    psi: np.ndarray
    coef: np.ndarray
    snout: np.ndarray
    frequency: float = float("nan")
    bandwidth: float | str = "gcv"


def import_track(track: PoseTrack, options: ImportOptions) -> dict:
    """Steps 1-7 of the module docstring. Returns a dict with ``pieces`` (list of Piece),
    ``length`` (m), ``basis``, ``scale`` and the provenance counts."""
    o = options
    p = track.path
    if o.fps is None or not (np.isfinite(o.fps) and o.fps > 0):
        raise InputError(p, "--fps", f"the frame rate is required and must be positive, got {o.fps}")
    pts, lik, frames, chords = track.points, track.likelihood, track.frames, track.chords
    if o.frames is not None:
        sl = slice(*o.frames)
        pts, lik, frames = pts[sl], lik[sl], frames[sl]
        chords = None if chords is None else chords[sl]
        if len(frames) < 2:
            raise InputError(p, "--frames", f"{o.frames[0]}:{o.frames[1]} selects {len(frames)} frames")
    good, counts = repair.screen(pts, lik, o.min_likelihood, image=track.kind != "angles")
    counts.update(track.repaired)
    if good.mean() < 0.05:
        raise InputError(p, "keypoints", f"only {100 * good.mean():.1f} % of the keypoints pass the "
                         f"likelihood threshold {o.min_likelihood} (missing or untracked keypoints)")
    seg = np.linalg.norm(np.diff(pts, axis=1), axis=-1)
    both = good[:, 1:] & good[:, :-1]
    if not both.any(axis=0).all():
        k = int(np.argmin(both.any(axis=0)))
        raise InputError(p, "keypoints", f"{track.names[k]!r} and {track.names[k + 1]!r} are never "
                         "both tracked")
    med = np.array([np.median(seg[both[:, k], k]) for k in range(seg.shape[1])])
    spine = float(med.sum())
    sigma = np.concatenate([[0.0], np.cumsum(med)]) / spine
    scale = _scale(track, o, spine)
    length = spine * scale if o.length is None else float(o.length)
    world = pts * scale
    if track.y_down:
        world = world * np.array([1.0, -1.0])
    basis = make_basis(o.head, intervals=int(np.clip((len(sigma) - 1) // 3, 1, 4)))
    chain = track.kind == "angles"
    band = None
    fit = fit_frames(world, good, sigma, length, basis, outlier=o.outlier, chords_only=chain, chords=chords)
    if chain:
        # Chains of angles: the first fit finds the outlying angles, the second fits the chain
        # smoothed in time (`repair.smooth_chords`) with a light spatial penalty.
        time = frames / float(o.fps)
        known = fit.fitted & np.isfinite(fit.coef).all(axis=1)
        band = _bandwidth(time[known], np.nan_to_num(fit.coef[known]), np.ones(known.sum()), basis, o) \
            if known.sum() >= SHORTEST else "gcv"
        world, kept = repair.smooth_chords(time, world, fit.chords & fit.fitted[:, None], band)
        first = fit
        fit = fit_frames(world, np.isfinite(world).all(-1), sigma, length, basis, chords_only=True,
                         chords=kept, chord_penalty=CHAIN_PENALTY, passes=-1)
        fit.rejected = first.rejected
    usable = fit.fitted & ((fit.rms <= o.max_rms * length) | (track.kind == "angles"))
    jumped = repair.jumps(np.where(usable[:, None], fit.snout, np.nan), length)
    usable &= ~jumped
    gap = max(0, int(np.floor(o.max_gap * o.fps + 1e-9)))
    minimum = SHORTEST
    runs = repair.segments(usable, gap)
    long_runs = [r for r in runs if r[1] - r[0] >= minimum]
    if not long_runs:
        raise InputError(p, "frames", f"no stretch of at least {minimum} usable frames to fit "
                         f"(longest {max([b - a for a, b in runs], default=0)}; bout too short or "
                         "too many keypoints missing)")
    pieces = []
    for a, b in long_runs:
        pieces.extend(_pieces(a, b, frames, fit, usable, o, basis, band))
    if not pieces:
        raise InputError(p, "--bouts", "no swim bout found (the tail never moved above the threshold)")
    counts.update(rejected_far_from_curve=fit.rejected, frames_unusable=int((~usable).sum()),
                  frames_jump=int(jumped.sum()),
                  frames_bridged=int(sum(int((~usable[a:b]).sum()) for a, b in long_runs)),
                  frames_dropped=int(len(usable) - sum(b - a for a, b in long_runs)))
    return {"pieces": pieces, "length": length, "basis": basis, "scale": scale, "counts": counts,
            "frames_total": int(len(frames)), "sigma": sigma, "segments": long_runs}


def _scale(track: PoseTrack, o: ImportOptions, spine: float) -> float:
    if o.scale is not None:
        if not (np.isfinite(o.scale) and o.scale > 0):
            raise InputError(track.path, "--scale", f"must be positive (m per unit), got {o.scale}")
        return float(o.scale)
    if o.length is not None:
        if not (np.isfinite(o.length) and o.length > 0):
            raise InputError(track.path, "--length", f"must be positive (m), got {o.length}")
        return float(o.length) / spine
    if track.scale is not None:
        return float(track.scale)
    raise InputError(track.path, "--scale", "give --scale (m per pixel) or --length (body length, m)")


def _pieces(a: int, b: int, frames, fit, usable, o: ImportOptions, basis,
            chain_band: float | str | None = None) -> list[Piece]:
    """Frames [a, b) smoothed and bridged in time, and split into bouts with ``o.bouts``.
    chain_band: for a chain of angles, the bandwidth its angles were smoothed with (its fit
    parameters are smoothed at the same one)."""
    from tifish.pose.bouts import find_bouts

    ok = usable[a:b]
    psi = fit.psi[a:b].copy()
    psi[ok] = np.unwrap(psi[ok])
    values = np.concatenate([psi[:, None], fit.coef[a:b], fit.snout[a:b]], axis=1)
    var = fit.variance[a:b]
    var = np.concatenate([var[:, 2:3], var[:, 3:], var[:, :2]], axis=1)  # same order as values
    # Each frame's value is weighted by how well its points determine it (the inverse of its
    # variance, capped at the typical one); a parameter they leave loose (variance well above
    # its usual) is bridged from the neighbouring frames like a lost frame.
    typical = np.nanmedian(var[ok], axis=0) if ok.any() else np.ones(var.shape[1])
    ok_col = ok[:, None] & (var <= LOOSE * typical[None, :])
    ok_col[:, ~ok_col.any(axis=0)] = ok[:, None]  # never firm: trust the frames as they are
    with np.errstate(all="ignore"):
        weight = np.where(ok_col, np.minimum(1.0, typical[None, :] / var), 0.0)
    time = frames[a:b] / float(o.fps)
    weight = np.nan_to_num(weight)
    J = basis.size
    # A chain's fit parameters are smoothed again at its angles' bandwidth: the refitted chain
    # leaves frame-to-frame noise that cross-validation kept (import-synthetic, angle table,
    # fast start: curvature_rms_rel 0.103 cross-validated, 0.099 so; 0.09-0.12 on three other
    # draws, each 0.004-0.009 lower), and its gaps are bridged with the order-4 fill as a choice.
    band = (_bandwidth(time, values[:, 1:1 + J], weight[:, 1:1 + J], basis, o)
            if chain_band is None else chain_band)
    smooth = repair.smooth_in_time(time, values, weight, band)
    whole = Piece(a, b, time, smooth[:, 0], smooth[:, 1:1 + J], smooth[:, 1 + J:], bandwidth=band)
    if not o.bouts:
        return [whole]
    tail = smooth[:, 1:1 + J] @ basis.Phi[-1]
    out = []
    for bout in find_bouts(time, tail):
        i, j = bout.start, bout.stop
        if j - i < SHORTEST:
            continue
        out.append(Piece(a + i, a + j, time[i:j], whole.psi[i:j], whole.coef[i:j], whole.snout[i:j],
                         bout.frequency, band))
    return out


def _bandwidth(time, coef, weight, basis, o: ImportOptions) -> float | str:
    """Temporal smoothing of one stretch: ``o.smooth`` if given, else `bouts.beat_bandwidth` of
    its tail angle (from coef (N,J), lightly smoothed by cross-validation first), else "gcv"
    (no beat found: cross-validation alone)."""
    from tifish.pose.bouts import beat_bandwidth

    if o.smooth is not None:
        return o.smooth
    light = repair.smooth_in_time(time, coef, weight, "gcv")
    h = beat_bandwidth(time, light @ basis.Phi[-1])
    return "gcv" if h is None else h


def to_sequence(piece: Piece, result: dict, options: ImportOptions, source: str):
    """The `Sequence` of one piece: curvature on uniform stations, snout at z = 0, head yaw."""
    from tifish.body.centreline import quat_from_yaw
    from tifish.body.larva import default_larva
    from tifish.body.morphology import Morphology
    from tifish.io.sequence import Sequence

    length = result["length"]
    s = np.linspace(0.0, length, int(options.stations))
    morph0, l0 = default_larva(3.0 if options.age_dpf is None else options.age_dpf)
    k = length / l0
    morph = Morphology(s=morph0.s * k, width=morph0.width * k, height=morph0.height * k,
                       density=morph0.density)
    position = np.concatenate([piece.snout, np.zeros((len(piece.time), 1))], axis=1)
    return Sequence(time=piece.time, head_position=position, head_rotation=quat_from_yaw(piece.psi),
                    s=s, curvature=result["basis"].curvature(piece.coef, s / length, length),
                    length=length, morphology=morph, age_dpf=options.age_dpf, fps=options.fps,
                    source=source)


def write_pieces(track: PoseTrack, options: ImportOptions, output: str | os.PathLike) -> dict:
    """Import ``track`` and write it: without bouts the longest piece to ``output`` (a file);
    with bouts one `bout_NNN.h5` per bout and `bouts.csv` into ``output`` (a folder).
    Returns a summary (files, bouts, counts)."""
    from tifish.io.atomic import atomic_write
    from tifish.io.digest import file_sha256

    result = import_track(track, options)
    digest = file_sha256(track.path)
    out = Path(output)
    pieces = result["pieces"]
    if options.bouts:
        out.mkdir(parents=True, exist_ok=True)
        targets = [out / f"bout_{i:03d}.h5" for i in range(len(pieces))]
    else:
        pieces = [max(pieces, key=lambda q: q.stop - q.start)]
        targets = [out]
    frames = track.frames if options.frames is None else track.frames[slice(*options.frames)]
    for piece, target in zip(pieces, targets):
        provenance = {"source_file": os.path.abspath(track.path), "sha256": digest, "format": track.kind,
                      "keypoints": track.names, "options": _options_json(options),
                      "scale_m_per_unit": result["scale"], "frames_kept": [int(frames[piece.start]),
                                                                           int(frames[piece.stop - 1]) + 1],
                      "points_repaired": result["counts"], "frames_in_file": result["frames_total"],
                      "smoothing_bandwidth_s": piece.bandwidth}
        _write(target, to_sequence(piece, result, options, f"tifish.pose.{track.kind} {track.path}"),
               provenance, atomic_write)
    summary = {"files": [str(t) for t in targets], "length": result["length"],
               "counts": result["counts"], "segments": len(result["segments"]),
               "bouts": [{"file": str(t), "start_frame": int(frames[q.start]), "start_s": float(q.time[0]),
                          "duration_s": float(q.time[-1] - q.time[0]), "frames": q.stop - q.start,
                          "tail_beat_hz": q.frequency} for q, t in zip(pieces, targets)]}
    if options.bouts:
        with atomic_write(out / "bouts.csv") as tmp:
            lines = ["file,start_frame,start_s,duration_s,frames,tail_beat_hz"]
            lines += [f"{Path(b['file']).name},{b['start_frame']},{b['start_s']:.6f},{b['duration_s']:.6f},"
                      f"{b['frames']},{b['tail_beat_hz']:.3f}" for b in summary["bouts"]]
            tmp.write_text("\n".join(lines) + "\n")
    return summary


def _options_json(o: ImportOptions) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in o.__dict__.items()}


def _write(target: Path, seq, provenance: dict, atomic_write) -> None:
    import h5py

    from tifish.io.sequence import write_sequence

    with atomic_write(target) as tmp:
        write_sequence(tmp, seq)
        with h5py.File(tmp, "a") as f:
            f.attrs["provenance"] = json.dumps(provenance)
            f.attrs["planar"] = PLANAR


def import_file(kind: str, path: str | os.PathLike, output: str | os.PathLike, fps: float | None,
                spine: str | list[str] | None = None, track: int = 0, head_length: float | None = None,
                segment_length: float | None = None, **options) -> dict:
    """Read ``path`` as ``kind`` (dlc, sleap, angles) and write it (`write_pieces`).

    spine: keypoint names snout first (a comma-separated string or a list; dlc, sleap).
    track: sleap track. head_length, segment_length: angles, m. options: `ImportOptions`
    fields (scale, length, age_dpf, frames, bouts, ...). Raises InputError on bad input.
    """
    from tifish.pose.formats import read_angles, read_dlc, read_sleap

    p = os.fspath(path)
    if fps is None:
        raise InputError(p, "--fps", "the frame rate is required (frames per second of the video)")
    if kind in ("dlc", "sleap"):
        if not spine:
            raise InputError(p, "--spine", "give the spine's keypoints in order, snout first (e.g. Head,SB,T1,...,Tail)")
        names = [n.strip() for n in spine.split(",")] if isinstance(spine, str) else list(spine)
        data = read_dlc(p, names) if kind == "dlc" else read_sleap(p, names, track)
    elif kind == "angles":
        scale = options.pop("scale", None)
        data = read_angles(p, head_length, segment_length, 1e-3 if scale is None else scale)
    else:
        raise InputError(p, "kind", f"unknown format {kind!r} (dlc, sleap or angles)")
    return write_pieces(data, ImportOptions(fps=fps, **options), output)
