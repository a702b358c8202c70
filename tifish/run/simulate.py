"""`tifish simulate seq.h5`: kinematics to bending moments, end to end.

    body (sequence -> kinematics -> Lagrangian points)
    flow (immersed-boundary projection solver on a box around the whole motion, fluid at rest)
    forces (traction on the offset skin -> force per unit length, head frame)
    beam (inverse dynamics -> N, Q, M) and power
    -> results.h5 (SPEC.md section 4), written atomically, with provenance.

Everything a user can get wrong (the sequence, the preset, the configuration, the output
folder) is checked before any work starts. Long runs show progress, write a checkpoint every
`checkpoint_every` wall seconds (once a step has been taken) and on Ctrl-C, and `resume=True`
continues from it to the same answer. Resuming with no checkpoint starts from the beginning
(with a notice), or does nothing if the output already holds this run's results; a checkpoint
of another sequence, configuration or version is refused in one line.
"""
from __future__ import annotations

import hashlib
import json
import os
import signal
import threading
import time as _time
from pathlib import Path
from typing import Callable

import numpy as np

from tifish import __version__
from tifish.errors import InputError
from tifish.io.digest import file_sha256
from tifish.run.config import Preset, load_preset


#: Layout of a checkpoint's entries (`tifish.run.snapshot`, `FlowRun.capture`); 1 had no entry for
#: what is None before the first step, 2 no fluid energy per frame. A checkpoint of another
#: format is refused.
CHECKPOINT_FORMAT = 3


#: Preset fields that do not change the numbers: a run resumed with another value is the same run.
KEY_EXCLUDED = ("checkpoint_every",)


def run_key(sequence_hash: str, preset: Preset) -> str:
    """Identity of a run: the sequence's content and the resolved configuration."""
    config = {k: v for k, v in preset.to_dict().items() if k not in KEY_EXCLUDED}
    blob = json.dumps({"sequence": sequence_hash, "config": config}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def _check_output(output: Path) -> None:
    folder = output.parent if str(output.parent) else Path(".")
    if output.exists() and output.is_dir():
        raise InputError(str(output), "", "is a folder; give a file name for the results")
    if not folder.exists():
        raise InputError(str(output), "", f"folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(str(output), "", f"folder {folder} is not writable")


def prepare(sequence_path: str | os.PathLike, output_path: str | os.PathLike | None,
            preset: str, config_path: str | os.PathLike | None, overrides: dict | None):
    """Read and check every input before any work: (sequence, preset, output path)."""
    from tifish.io.sequence import read_sequence

    seq_path = os.fspath(sequence_path)
    cfg = load_preset(preset, config_path, **(overrides or {}))
    if cfg.refine_ratio not in (2, 4):
        raise InputError("config", "[simulation].refine_ratio",
                         f"must be 2 or 4, got {cfg.refine_ratio}")
    if cfg.levels < 1:
        raise InputError("config", "[simulation].levels", f"must be at least 1, got {cfg.levels}")
    seq = read_sequence(seq_path)
    if len(seq.time) < 6:
        raise InputError(seq_path, "/time", f"has {len(seq.time)} frames; the quintic kinematics "
                         "splines need at least 6")
    if output_path is None:
        name = Path(seq_path).name
        stem = name[:-3] if name.endswith(".h5") else name
        output_path = Path(seq_path).with_name(f"{stem}.results.h5")
    out = Path(output_path)
    _check_output(out)
    if cfg.duration is not None and not (0 < cfg.duration <= seq.duration + 1e-12):
        raise InputError("config", "[simulation].duration",
                         f"{cfg.duration} s is outside the sequence's {seq.duration:.6g} s")
    return seq, cfg, out


def simulate(sequence_path: str | os.PathLike, output_path: str | os.PathLike | None = None,
             preset: str = "ci", arch: str = "auto", config_path: str | os.PathLike | None = None,
             resume: bool = False, quiet: bool = False, rerun: tuple[str, str | None] | None = None,
             overrides: dict | None = None, show_points: bool = False,
             notice: Callable[[str], None] | None = None, free: bool = False,
             swum_path: str | os.PathLike | None = None, six_dof: bool = False,
             flow_every: int | None = None) -> dict:
    """Run the whole pipeline on one sequence and write results.h5.

    sequence_path: seq.h5. output_path: results.h5 (default: beside the sequence,
    ``<name>.results.h5``). preset: ci | coarse | medium | paper (tifish.run.config). arch: auto |
    cpu | gpu. config_path: TOML overriding preset fields. resume: continue from the
    checkpoint beside the output (none: start from the beginning, unless the output already
    holds this run's results). quiet: no progress bar. rerun: (mode, target) with mode
    spawn | save | connect | serve. overrides: preset fields set from Python.
    notice: called with a one-line message the user should see (e.g. resuming without a
    checkpoint), whatever ``quiet``.
    free: let the body swim (`tifish.run.free_loop`): the sequence gives the body-frame deformation
    and the first pose, the fluid forces the rigid motion (planar, or all six degrees of
    freedom with ``six_dof``); the swum motion is written as a new seq.h5 to ``swum_path``
    (default ``<name>.free.h5`` beside the results). Free runs checkpoint and resume as the others (`FreeFlowRun.capture`).
    flow_every: write the flow (every level) at every k-th output frame, frames 0, k, 2k, ...,
    as VTKHDF OverlappingAMR snapshots ``<name>.flow/frame_NNNNN.vtkhdf`` beside the results
    (`tifish.io.amr_vtkhdf`; a uniform grid is one level of one box); it does not change the
    run's numbers (nor its key).
    Returns a summary dict (output, frames, steps, wall_s, cells, arch, key, and status:
    "ran", "resumed" or "already done"; swum for a free run; flow: the snapshot folder).
    """
    from tifish.io.checkpoint import checkpoint_path, save_checkpoint
    from tifish.run.runtime import init

    from tifish.io.amr_vtkhdf import flow_folder, frame_path

    seq, cfg, out = prepare(sequence_path, output_path, preset, config_path, overrides)
    if flow_every is not None and (isinstance(flow_every, bool) or int(flow_every) != flow_every
                                   or flow_every < 1):
        raise InputError("--flow-every", "", f"must be a whole number of output frames ≥ 1, "
                         f"got {flow_every!r}")
    flow_dir = flow_folder(out) if flow_every else None
    if free and cfg.levels > 1 and not cfg.vorticity_thresholds:
        raise InputError("--free", "", f"a free swimmer's path is not known in advance, so a "
                         f"hierarchy fixed in time (preset {cfg.name!r}, {cfg.levels} levels, no "
                         "vorticity_thresholds) cannot cover it: give vorticity_thresholds "
                         "(an adaptive hierarchy) or use a one-level preset")
    swum = None
    if free:
        t_end = seq.time[0] + (seq.duration if cfg.duration is None else cfg.duration)
        inside = seq.time[seq.time <= t_end + 1e-12]
        covered = inside.size + int(inside[-1] < t_end - 1e-9)   # as swum_sequence counts
        if covered < 6:
            raise InputError("config", "[simulation].duration",
                             f"{cfg.duration} s covers {covered} frames of {sequence_path}; the "
                             "swum sequence needs at least 6")
        swum = Path(swum_path) if swum_path is not None else out.with_name(
            out.name.removesuffix(".h5").removesuffix(".results") + ".free.h5")
        _check_output(swum)
    seq_hash = file_sha256(sequence_path)
    key = run_key(seq_hash, cfg) + (":free6" if six_dof else ":free" if free else "")
    ckpt = checkpoint_path(out)
    saved = None
    if resume and ckpt.exists():
        saved = _load_for_resume(ckpt, key)
    elif resume:
        done = _finished(out, key)
        if done is not None:
            return done
        if notice is not None:
            replaced = f"; {out} holds another run's results and will be replaced" if out.exists() else ""
            notice(f"{ckpt}: no checkpoint to resume from{replaced}; starting from the beginning")
    info = init(arch=arch, precision=cfg.precision, quiet=quiet)

    from tifish.body.kinematics import BodyKinematics

    run = build_run(BodyKinematics(seq), cfg, free, six_dof)
    if saved is not None:
        _restore(run, ckpt, *saved, precision=info["precision"])
        if notice is not None:
            notice(f"{ckpt}: resuming at t = {run.time * 1e3:.3f} ms, step {run.steps}")
    # A checkpoint killed while being written leaves its temporary file behind.
    for partial in ckpt.parent.glob(f".{ckpt.name}.*.tmp"):
        partial.unlink(missing_ok=True)
    logger = _open_rerun(rerun, show_points)
    start = _time.perf_counter()
    wall_before = float(run.wall_s)
    last_ckpt = _time.perf_counter()
    interrupted = {"flag": False}

    def on_sigint(signum, frame):  # noqa: ARG001 - signal handler signature
        interrupted["flag"] = True

    # Ctrl-C writes a checkpoint first; only the main thread may install handlers (a Dask
    # worker runs tasks in threads, where the scheduler handles interruption itself).
    main_thread = threading.current_thread() is threading.main_thread()
    old_handler = signal.signal(signal.SIGINT, on_sigint) if main_thread else None
    progress = None if quiet else _Progress(run.t_start, run.t_end)
    try:
        while not run.finished:
            run.advance_to_next_output()
            if logger is not None:
                run.log_frame(logger)
            frame = run.next_output - 1
            if flow_dir is not None and frame % int(flow_every) == 0:
                run.write_flow(frame_path(flow_dir, frame))
            run.wall_s = wall_before + _time.perf_counter() - start
            if progress is not None:
                progress.update(run.time, run.steps, run.wall_s)
            now = _time.perf_counter()
            # Before the first step there is nothing a checkpoint would save.
            due = run.steps > 0 and now - last_ckpt >= cfg.checkpoint_every
            if interrupted["flag"] or due:
                arrays, meta = run.capture()
                meta.update(key=key, format=CHECKPOINT_FORMAT, tifish_version=__version__,
                            precision=info["precision"])
                save_checkpoint(ckpt, arrays, meta)
                last_ckpt = now
                if interrupted["flag"]:
                    raise KeyboardInterrupt
    finally:
        if main_thread:
            signal.signal(signal.SIGINT, old_handler)
        if progress is not None:
            progress.close()
        if logger is not None:
            logger.close()
    data = run.results()
    from tifish.io.results import write_results

    attrs = {"tifish_version": __version__, "preset": cfg.name, "config": cfg.to_dict(),
             "arch": f"{info['arch']} ({info['backend']}, {info['precision']})",
             "wall_s": float(run.wall_s), "sequence": f"{os.fspath(sequence_path)} sha256:{seq_hash}",
             "sequence_sha256": seq_hash, "key": key, "length": float(seq.length),
             "age_dpf": seq.age_dpf, "domain_origin": run.domain.origin.tolist(),
             "domain_shape": list(run.domain.shape), "cell_size": run.domain.h, "steps": run.steps}
    summary = {}
    adapt = getattr(run, "adapt", None)
    if adapt is not None:
        # wall seconds of tagging, planning and rebuilding in this process (a resumed run:
        # since the resume), beside the loop's wall_s
        attrs["regrid_s"] = summary["regrid_s"] = float(adapt.wall)
        attrs["regrids"] = summary["regrids"] = int(adapt.regrids)
    if free:
        from tifish.io.sequence import write_sequence

        attrs["free"] = "six_dof" if six_dof else "planar"
        write_sequence(swum, run.swum_sequence(
            f"tifish simulate --free ({attrs['free']}, preset {cfg.name}) of {attrs['sequence']}"))
        summary["swum"] = str(swum)
    if flow_dir is not None:
        summary["flow"] = str(flow_dir)
    write_results(out, data, attrs, seq.morphology)
    if ckpt.exists():
        ckpt.unlink()
    return {"output": str(out), "frames": int(len(data["time"])), "steps": int(run.steps),
            "wall_s": float(run.wall_s), "cells": int(np.sum(data["grid/cells"][-1])),
            "arch": attrs["arch"], "key": key, "status": "ran" if saved is None else "resumed",
            **summary}


def build_run(kin, cfg, free: bool = False, six_dof: bool = False):
    """The time loop for the preset: free swimming (on one grid or an adaptive hierarchy), a
    refined hierarchy (levels > 1) or one uniform grid (`tifish.run.loop.FlowRun` and its subclasses). Build after `tifish.init`."""
    if free and cfg.levels > 1:
        from tifish.run.free_adaptive import FreeAdaptiveFlowRun

        return FreeAdaptiveFlowRun(kin, cfg, six_dof=six_dof)
    if free:
        from tifish.run.free_loop import FreeFlowRun

        return FreeFlowRun(kin, cfg, six_dof=six_dof)
    if cfg.levels > 1 and cfg.vorticity_thresholds:
        from tifish.run.adaptive_loop import AdaptiveFlowRun

        return AdaptiveFlowRun(kin, cfg)
    if cfg.levels > 1:
        from tifish.run.refined_loop import RefinedFlowRun

        return RefinedFlowRun(kin, cfg)
    from tifish.run.loop import FlowRun

    return FlowRun(kin, cfg)


def _load_for_resume(ckpt: Path, key: str) -> tuple[dict, dict]:
    """The arrays and metadata of the checkpoint ``ckpt`` if it belongs to the run ``key``
    and to this version of tifish; InputError saying which it is not otherwise."""
    from tifish.io.checkpoint import load_checkpoint

    arrays, meta = load_checkpoint(ckpt)
    restart = "run without --resume to start again"
    version = meta.get("tifish_version", "an earlier version")
    fmt = meta.get("format", 1)
    if version != __version__ or fmt != CHECKPOINT_FORMAT:
        raise InputError(str(ckpt), "", f"checkpoint written by tifish {version} (checkpoint format "
                         f"{fmt}); this is tifish {__version__} (format {CHECKPOINT_FORMAT}): resume "
                         f"with that version, or {restart}")
    if meta.get("key") != key:
        raise InputError(str(ckpt), "", f"checkpoint belongs to another sequence or configuration; {restart}")
    return arrays, meta


def _restore(run, ckpt: Path, arrays: dict, meta: dict, precision: str) -> None:
    """Put the checkpoint back into ``run``; InputError if it does not fit."""
    from tifish.run.snapshot import SnapshotMismatch

    if meta.get("precision") != precision:
        raise InputError(str(ckpt), "", f"checkpoint computed in {meta.get('precision')}, this run in "
                         f"{precision}: resume with --precision {meta.get('precision')}")
    try:
        run.restore(arrays, meta)
    except SnapshotMismatch as err:
        raise InputError(str(ckpt), "", f"checkpoint does not fit this run ({err}): written by another "
                         "configuration or version; run without --resume to start again") from None
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(str(ckpt), "", f"corrupt checkpoint ({type(err).__name__}: {err})") from None


def _finished(out: Path, key: str) -> dict | None:
    """The summary of ``out`` if it already holds the results of the run ``key``, else None."""
    from tifish.io.results import read_results

    if not out.is_file():
        return None
    try:
        res = read_results(out)
    except InputError:
        return None
    attrs = res.attrs
    if attrs.get("key") != key:
        return None
    return {"output": str(out), "frames": int(len(res["time"])), "steps": int(attrs.get("steps", 0)),
            "wall_s": float(attrs.get("wall_s", 0.0)),
            "cells": int(np.sum(res["grid/cells"][0])), "arch": str(attrs.get("arch", "")),
            "key": key, "status": "already done"}


def _open_rerun(rerun, show_points: bool):
    if rerun is None:
        return None
    from tifish.viz.stream import FrameLogger, open_stream

    mode, target = rerun
    return FrameLogger(open_stream(mode, target), show_points=show_points)


class _Progress:
    """A rich progress bar in simulated time, with steps per second and time left."""

    def __init__(self, t0: float, t1: float):
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        self.t0 = t0
        self.bar = Progress(TextColumn("simulate"), BarColumn(),
                            TextColumn("{task.fields[sim]} ms / {task.fields[span]} ms"),
                            TextColumn("{task.fields[rate]} steps/s"), TimeRemainingColumn())
        self.bar.start()
        self.task = self.bar.add_task("sim", total=t1 - t0, sim="0.000",
                                      span=f"{(t1 - t0) * 1e3:.2f}", rate="-")

    def update(self, t: float, steps: int, wall: float) -> None:
        self.bar.update(self.task, completed=t - self.t0, sim=f"{(t - self.t0) * 1e3:.3f}",
                        rate=f"{steps / max(wall, 1e-9):.1f}")

    def close(self) -> None:
        self.bar.stop()
