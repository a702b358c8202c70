"""`tifish batch`: a study of many sequences on Dask, resumable, failures reported not fatal.

    report = run_batch(["a.seq.h5", "b.seq.h5"], "study/", preset="coarse")
    report.exit_status   # 0 when every sequence is done (or was already), 1 when any failed

Each sequence is one Dask task that runs `tifish.run.simulate.simulate` in a worker process and
writes ``OUTDIR/<name>.results.h5``; the task returns a small status record (a dict), never the
arrays. Without ``scheduler`` a `distributed.LocalCluster` starts in this process (worker
processes, one thread each: Taichi keeps one runtime per process, initialised by the first task
a worker runs and reused by the next ones); with ``scheduler`` the same tasks go to that address
(a `dask scheduler` on a cluster, a dask-jobqueue SLURMCluster, ...).

Skip key: SHA-256 of the sequence file's bytes plus the resolved configuration (preset, TOML
file and overrides; `name` and `checkpoint_every` left out, they do not change the numbers). It
is recomputed from what every results file stores (`sequence` attr: path and SHA-256; `config`
attr: the configuration as JSON), so a results file with the same key is not recomputed.

Failures: bad input (`tifish.errors.InputError`: a corrupt or invalid sequence) is not retried;
any other error in a task (solver divergence, out of memory) is retried up to ``retries`` times
by Dask; a worker process that dies mid-task is replaced by its nanny and the task rescheduled
by Dask (up to `distributed.scheduler.allowed-failures` deaths, default 3). The other sequences
go on either way. The report lists every sequence: done, skipped, failed and why.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import time as _time
import uuid
from pathlib import Path

from tifish.batch.progress import BatchReport, SequenceStatus
from tifish.batch.task import EVENT_TOPIC, simulate_task
from tifish.errors import InputError
from tifish.io.digest import file_sha256

__all__ = ["BatchReport", "SequenceStatus", "run_batch", "plan_batch", "run_key", "results_key",
           "resolved_config", "sequence_sha256", "output_name", "simulate_task"]

#: Preset fields that do not change the results, left out of the skip key.
KEY_EXCLUDED = ("name", "checkpoint_every")
_SHA256 = re.compile(r"\b[0-9a-f]{64}\b")


# ---------------------------------------------------------------------------------------------
# Skip keys


#: Hex SHA-256 of a sequence file's bytes.
sequence_sha256 = file_sha256


def resolved_config(preset: str = "ci", config_path: str | os.PathLike | None = None,
                    overrides: dict | None = None) -> dict:
    """The configuration a run uses, as plain JSON values (tuples become lists)."""
    from tifish.run.config import load_preset

    cfg = load_preset(preset, config_path, **(overrides or {})).to_dict()
    return json.loads(json.dumps(cfg, sort_keys=True))


def _key_fields(config: dict) -> dict | None:
    """The preset fields of a stored or resolved configuration, without KEY_EXCLUDED.

    A results file's `config` JSON may hold the preset fields at its top level or under
    "preset" (next to other facts such as the grid); either is accepted.
    """
    from dataclasses import fields

    from tifish.run.config import Preset

    names = [f.name for f in fields(Preset) if f.name not in KEY_EXCLUDED]
    for candidate in (config, config.get("preset") if isinstance(config, dict) else None):
        if isinstance(candidate, dict) and all(n in candidate for n in names):
            return {n: candidate[n] for n in names}
    return None


def run_key(sequence_sha: str, config: dict) -> str:
    """Skip key: hex SHA-256 of the sequence hash and the configuration's preset fields."""
    fields_ = _key_fields(config)
    if fields_ is None:
        raise ValueError("configuration lacks preset fields")
    text = json.dumps({"sequence_sha256": sequence_sha, "config": fields_}, sort_keys=True,
                      separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def results_key(path: str | os.PathLike) -> str | None:
    """The skip key of an existing results file, or None (missing, unreadable, no key facts)."""
    from tifish.io.results import read_results

    if not os.path.isfile(path):
        return None
    try:
        res = read_results(path)
    except InputError:
        return None
    found = _SHA256.search(str(res.attrs.get("sequence", "")))
    fields_ = _key_fields(res.config)
    if found is None or fields_ is None:
        return None
    return run_key(found.group(0), fields_)


def output_name(sequence_path: str | os.PathLike) -> str:
    """Study name of a sequence: its file name without ``.h5`` and a trailing ``.seq``."""
    name = Path(sequence_path).name
    for suffix in (".h5", ".hdf5", ".seq"):
        if name.endswith(suffix) and len(name) > len(suffix):
            name = name[: -len(suffix)]
    return name


# ---------------------------------------------------------------------------------------------
# The task (runs in a worker process)


# ---------------------------------------------------------------------------------------------
# The batch (runs in the client process)


def plan_batch(sequences: list[str], out_dir: str, config: dict) -> list[SequenceStatus]:
    """One SequenceStatus per sequence: "skipped" when an up-to-date results file exists,
    "failed" when the file cannot be read at all, else "pending". Raises InputError when two
    sequences would write the same results file."""
    records, seen = [], {}
    for seq in sequences:
        seq = os.fspath(seq)
        name = output_name(seq)
        if name in seen:
            raise InputError(seq, "", f"has the same name {name!r} as {seen[name]}; "
                                      "results would overwrite each other (rename one)")
        seen[name] = seq
        rec = SequenceStatus(name=name, sequence=seq,
                             output=os.path.join(out_dir, f"{name}.results.h5"))
        try:
            rec.key = run_key(sequence_sha256(seq), config)
        except OSError as err:
            rec.status, rec.reason = "failed", f"{seq}: {err.strerror or err}"
            records.append(rec)
            continue
        if results_key(rec.output) == rec.key:
            rec.status = "skipped"
        records.append(rec)
    return records


def run_batch(sequences: list[str], out_dir: str, preset: str = "ci", workers: int | None = None,
              scheduler: str | None = None, gpus_per_task: int = 0, retries: int = 1,
              analyze: bool = False, config_path: str | None = None,
              overrides: dict | None = None, quiet: bool = False,
              arch: str | None = None) -> BatchReport:
    """Simulate every sequence on Dask; skip those already done; report each one.

    sequences: seq.h5 paths. out_dir: gets ``<name>.results.h5`` per sequence (and
    ``report/`` with ``analyze``). preset, config_path, overrides: as for `simulate`
    (overrides: Preset fields, e.g. {"duration": 2e-3}). workers: LocalCluster worker
    processes (default: half the CPU cores, at most one per sequence to run, and 1 with
    ``gpus_per_task``; ignored with ``scheduler``). scheduler: address of a running Dask scheduler ("tcp://host:8786") instead
    of a LocalCluster. gpus_per_task: K > 0 makes each task require the worker resource
    {"GPU": K} (workers started with ``--resources GPU=1``) and simulate with arch "gpu".
    retries: extra attempts for a task that failed other than by bad input. analyze: run
    `tifish.analysis.study.run_analysis` over every done or skipped results file into
    ``out_dir/report``. quiet: no progress display and no final table. arch: override the
    Taichi arch ("cpu", "gpu", "auto"); default "gpu" with GPUs per task, else "cpu".

    Returns a BatchReport (``exit_status`` 0 or 1). Raises InputError for a bad preset or
    configuration file, clashing sequence names or an unreachable scheduler.
    """
    from tifish.batch.progress import BatchDisplay

    start = _time.perf_counter()
    if retries < 0 or gpus_per_task < 0 or (workers is not None and workers < 1):
        raise InputError("batch", "", "--retries and --gpus-per-task must be ≥ 0, --workers ≥ 1")
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    config = resolved_config(preset, config_path, overrides)
    arch = arch or ("gpu" if gpus_per_task > 0 else "cpu")
    records = plan_batch(list(sequences), out_dir, config)
    report = BatchReport(records=records, out_dir=out_dir, scheduler=scheduler or "")
    display = BatchDisplay(records, quiet=quiet)
    todo = [r for r in records if r.status == "pending"]
    with display:
        if todo:
            report.scheduler = _run_on_dask(todo, display, preset=preset, arch=arch,
                                            config_path=config_path, overrides=overrides,
                                            workers=workers, scheduler=scheduler,
                                            gpus_per_task=gpus_per_task, retries=retries,
                                            quiet=quiet)
    if analyze:
        _analyse(report)
    report.wall_s = _time.perf_counter() - start
    display.final(report)
    return report


def _run_on_dask(todo: list[SequenceStatus], display, *, preset, arch, config_path, overrides,
                 workers, scheduler, gpus_per_task, retries, quiet) -> str:
    """Submit one task per record, wait for all, fill the records in. Returns the address."""
    import contextlib
    import logging

    from distributed import Client, LocalCluster, wait

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            # Taichi's CPU backend threads every kernel over all cores: half the cores as
            # processes keeps a few simulations going without thrashing. With GPUs, one
            # worker (the local cluster does not pin workers to devices).
            n = workers or (1 if gpus_per_task else
                            max(1, min(len(todo), (os.cpu_count() or 2) // 2)))
            cluster = stack.enter_context(LocalCluster(
                n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                resources={"GPU": gpus_per_task} if gpus_per_task else None,
                silence_logs=logging.ERROR if quiet else logging.WARNING,
                # Taichi prints a banner on import in every worker; keep the display clean.
                env={"ENABLE_TAICHI_HEADER_PRINT": "False"}))
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout="30s"))
            except (OSError, TimeoutError) as err:
                raise InputError("--scheduler", "", f"cannot reach {scheduler} ({err})") from None
        address = client.scheduler.address
        display.connected(address, _slots(client, gpus_per_task))
        by_output = {r.output: r for r in todo}
        batch_id = uuid.uuid4().hex
        client.subscribe_topic(EVENT_TOPIC,
                               lambda event: _on_event(event, batch_id, by_output, display))
        futures = {}
        for rec in todo:
            # The key names the sequence (readable on a dashboard) and its run key, so two
            # clients submitting the same work share one task.
            fut = client.submit(simulate_task, rec.sequence, rec.output, preset, arch,
                                config_path, overrides, batch_id,
                                key=f"simulate-{rec.name}-{rec.key[:16]}",
                                retries=retries, pure=False,
                                resources={"GPU": gpus_per_task} if gpus_per_task else None)
            futures[fut] = rec
        pending = set(futures)
        while pending:
            try:
                finished, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:  # nothing finished this second: refresh the display
                finished = set()
                display.slots(_slots(client, gpus_per_task))
            for fut in finished:
                _finish(futures[fut], fut, retries)
                display.finished(futures[fut])
            display.refresh()
        client.unsubscribe_topic(EVENT_TOPIC)
        _count_attempts(client, batch_id, by_output)
        return address


def _slots(client, gpus_per_task: int) -> int:
    """Tasks the cluster can run at once: worker threads, or GPU slots when tasks need GPUs."""
    try:
        info = client.scheduler_info(n_workers=-1)["workers"].values()
    except Exception:  # noqa: BLE001 - a display detail; never stop the batch for it
        return 0
    if gpus_per_task:
        return sum(int(w.get("resources", {}).get("GPU", 0) // gpus_per_task) for w in info)
    return sum(int(w.get("nthreads", 1)) for w in info)


def _on_event(event, batch_id: str, by_output: dict, display) -> None:
    _, msg = event
    if not isinstance(msg, dict) or msg.get("batch") != batch_id or msg.get("event") != "start":
        return
    rec = by_output.get(msg.get("output"))
    if rec is not None:
        rec.attempts += 1
        rec.worker = str(msg.get("worker", ""))
        display.started(rec)


def _count_attempts(client, batch_id: str, by_output: dict) -> None:
    """Attempts from the scheduler's event log: a start event may reach the client's handler
    after the task's result does. The log is bounded (distributed.admin.low-level-log-length),
    so the larger of the two counts is kept."""
    try:
        events = client.get_events(EVENT_TOPIC)
    except Exception:  # noqa: BLE001 - the counts from the live handler stand
        return
    counts: dict[str, int] = {}
    for _, msg in events:
        if isinstance(msg, dict) and msg.get("batch") == batch_id and msg.get("event") == "start":
            counts[msg.get("output")] = counts.get(msg.get("output"), 0) + 1
    for output, rec in by_output.items():
        rec.attempts = max(rec.attempts, counts.get(output, 0))


def _finish(rec: SequenceStatus, fut, retries: int) -> None:
    """Fill a record from a finished future (its result record or its exception)."""
    if fut.status == "finished":
        out = fut.result()
        rec.status, rec.reason = out["status"], out.get("reason", "")
        rec.wall_s, rec.frames = out.get("wall_s"), out.get("frames")
        rec.worker = out.get("worker") or rec.worker
        rec.attempts = max(rec.attempts, 1)
        if rec.status == "done" and results_key(rec.output) != rec.key:
            rec.status = "failed"
            rec.reason = (f"{rec.output}: results file lacks the sequence hash or the "
                          "configuration it was made from (cannot be skipped next time)")
        return
    err = fut.exception()
    rec.status = "failed"
    if type(err).__name__ == "KilledWorker":
        rec.reason = ("worker process died while running it, on every allowed try "
                      "(distributed.scheduler.allowed-failures); out of memory?")
    else:
        rec.reason = f"{err} (after {max(rec.attempts, 1 + retries)} attempts)"
        rec.attempts = max(rec.attempts, 1 + retries)


def _analyse(report: BatchReport) -> None:
    """run_analysis over every done or skipped results file into out_dir/report."""
    from tifish.analysis.study import run_analysis

    paths = [r.output for r in report.records if r.status in ("done", "skipped")]
    report.report_dir = os.path.join(report.out_dir, "report")
    if not paths:
        report.analysis_error = "no finished results to analyse"
        return
    try:
        report.analysis = run_analysis(paths, report.report_dir)
    except InputError as err:
        report.analysis_error = str(err)
