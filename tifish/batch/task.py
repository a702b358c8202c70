"""The task of `tifish batch` that runs in a Dask worker process: one `simulate` call.

It returns a small status record (a dict; never the arrays) and logs a "start" event on the
Dask topic EVENT_TOPIC so the client can show what runs where and count attempts. Bad input
comes back as a "failed" record (a returned value is not retried); any other error is raised
as a one-line, picklable TaskError, which Dask retries.
"""
from __future__ import annotations

import os
import time as _time

from tifish.errors import InputError

#: Dask event topic on which tasks announce that they started (progress: running, attempts).
EVENT_TOPIC = "tifish-batch"


class TaskError(RuntimeError):
    """A task failure other than bad input, reduced to one line (always picklable)."""


def simulate_task(sequence: str, output: str, preset: str, arch: str,
                  config_path: str | None, overrides: dict | None, batch_id: str = "") -> dict:
    """Run `tifish.run.simulate.simulate` for one sequence; return a small status record.

    batch_id tags the "start" event this task logs on the Dask topic EVENT_TOPIC (the client
    counts attempts and shows what runs where from these events).

    Bad input comes back as {"status": "failed", ...} (Dask does not retry a returned value);
    any other exception is raised as TaskError so that Dask retries it. A checkpoint left by
    an interrupted earlier attempt (a worker that died) is resumed; one that simulate refuses
    (another run's, or damaged) is ignored and the run starts afresh.
    """
    import socket

    start = _time.perf_counter()
    record = {"sequence": sequence, "output": output, "worker": "", "pid": os.getpid(),
              "host": socket.gethostname()}
    try:
        from distributed import get_worker

        worker = get_worker()
        record["worker"] = worker.address
        worker.log_event(EVENT_TOPIC, {"event": "start", "batch": batch_id, "output": output,
                                       "worker": worker.address, "pid": os.getpid()})
    except ValueError:  # not inside a Dask worker (called directly): no events
        pass
    try:
        import tifish.run.simulate as sim
        from tifish.io.checkpoint import checkpoint_path

        resume = checkpoint_path(output).exists()
        try:
            summary = sim.simulate(sequence, output, preset=preset, arch=arch,
                                   config_path=config_path, resume=resume, quiet=True,
                                   rerun=None, overrides=overrides)
        except InputError:
            if not resume:
                raise
            # The checkpoint may belong to another configuration or be damaged: afresh.
            summary = sim.simulate(sequence, output, preset=preset, arch=arch,
                                   config_path=config_path, resume=False, quiet=True,
                                   rerun=None, overrides=overrides)
    except InputError as err:
        return record | {"status": "failed", "reason": str(err),
                         "wall_s": _time.perf_counter() - start}
    except Exception as err:  # noqa: BLE001 - every solver failure is reported with its type
        raise TaskError(f"{type(err).__name__}: {err}") from None
    summary = summary if isinstance(summary, dict) else {}
    frames = summary.get("frames")
    return record | {"status": "done", "reason": "",
                     "wall_s": float(summary.get("wall_s", _time.perf_counter() - start)),
                     "frames": int(frames) if frames is not None else None}
