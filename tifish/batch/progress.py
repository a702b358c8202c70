"""Progress display and final table of `tifish batch` (rich).

On a terminal a live line (stderr) shows sequences done, skipped, running, failed, elapsed time
and an estimate of the time left; elsewhere (a SLURM log, a pipe) one line per started or
finished sequence is printed instead. The final table (stdout) lists every sequence.
SequenceStatus and BatchReport are what a batch returns.
"""
from __future__ import annotations

import math
import os
import threading
import time as _time
from dataclasses import asdict, dataclass


@dataclass
class SequenceStatus:
    """What happened to one sequence of a batch.

    status: "done" (simulated now), "skipped" (an up-to-date results file existed) or "failed".
    reason: why it failed (one line), "" otherwise. attempts: task starts seen (retries and
    reruns after a worker died count). wall_s: simulation wall time (s), None if not run.
    frames: output frames written. worker: Dask address of the worker that finished it.
    key: the skip key (hex SHA-256), "" when the sequence could not be read.
    """

    name: str
    sequence: str
    output: str
    status: str = "pending"
    reason: str = ""
    attempts: int = 0
    wall_s: float | None = None
    frames: int | None = None
    worker: str = ""
    key: str = ""


@dataclass
class BatchReport:
    """The outcome of a batch: one SequenceStatus per input sequence, in input order.

    analysis: the summary returned by `run_analysis` when ``analyze`` was asked and it ran;
    analysis_error: why it could not run ("" otherwise). wall_s: the whole batch (s).
    """

    records: list[SequenceStatus]
    out_dir: str
    scheduler: str = ""
    wall_s: float = 0.0
    analysis: dict | None = None
    analysis_error: str = ""
    report_dir: str = ""

    def count(self, status: str) -> int:
        return sum(r.status == status for r in self.records)

    @property
    def exit_status(self) -> int:
        """0 when every sequence is done or skipped (and the analysis, if asked, ran), else 1."""
        ok = all(r.status in ("done", "skipped") for r in self.records)
        return 0 if ok and not self.analysis_error else 1

    def to_dict(self) -> dict:
        """JSON-ready form (the analysis summary is reduced to its counts)."""
        out = {"out_dir": self.out_dir, "scheduler": self.scheduler, "wall_s": self.wall_s,
               "exit_status": self.exit_status,
               "counts": {s: self.count(s) for s in ("done", "skipped", "failed")},
               "sequences": [asdict(r) for r in self.records]}
        if self.analysis is not None:
            out["analysis"] = {"report_dir": self.report_dir, "counts": self.analysis.get("counts")}
        if self.analysis_error:
            out["analysis_error"] = self.analysis_error
        return out


def estimate_time_left(mean_wall: float | None, waiting: int, running_elapsed: list[float],
                       slots: int) -> float | None:
    """Seconds until the batch ends, assuming every task takes the mean wall time so far.

    mean_wall: mean simulation wall time of the tasks finished in this batch (s), None before
    the first. waiting: tasks not started. running_elapsed: seconds each running task has run.
    slots: tasks the cluster runs at once. The work left (waiting tasks in full, running ones
    what remains of the mean) is shared by the slots; None when it cannot be estimated.
    """
    if mean_wall is None or slots <= 0:
        return None
    work = waiting * mean_wall + sum(max(mean_wall - e, 0.0) for e in running_elapsed)
    return work / slots


def _clock(seconds: float | None) -> str:
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class BatchDisplay:
    """Live view of a batch. Methods are called by the batch loop and (``started``) by the
    Dask client's event thread, hence the lock. ``quiet`` shows nothing at all."""

    def __init__(self, records: list, quiet: bool = False):
        from rich.console import Console

        self.records = records
        self.quiet = quiet
        self.err = Console(stderr=True)
        self.out = Console()
        self.live = None
        self.lock = threading.Lock()
        self.start = _time.monotonic()
        self.running: dict[str, float] = {}  # output path -> monotonic start time
        self.address = ""
        self.n_slots = 0

    # -- lifecycle ------------------------------------------------------------------------
    def __enter__(self):
        if not self.quiet and self.err.is_terminal:
            from rich.live import Live

            self.live = Live(get_renderable=self._render, console=self.err,
                             refresh_per_second=2, transient=False)
            self.live.__enter__()
        return self

    def __exit__(self, *exc):
        if self.live is not None:
            self.live.__exit__(*exc)
            self.live = None
        return False

    # -- events ---------------------------------------------------------------------------
    def connected(self, address: str, slots: int) -> None:
        self.address, self.n_slots = address, slots
        self._line(f"batch: {sum(r.status == 'pending' for r in self.records)} to run on "
                   f"{address} ({slots} at a time), {self._count('skipped')} already done")

    def slots(self, n: int) -> None:
        self.n_slots = n or self.n_slots

    def started(self, rec) -> None:
        with self.lock:
            self.running[rec.output] = _time.monotonic()
        again = f" (attempt {rec.attempts})" if rec.attempts > 1 else ""
        self._line(f"batch: started {rec.name} on {rec.worker}{again}")

    def finished(self, rec) -> None:
        with self.lock:
            self.running.pop(rec.output, None)
        detail = f"{rec.wall_s:.1f} s" if rec.status == "done" and rec.wall_s else rec.reason
        self._line(f"batch: {rec.status} {rec.name}: {detail}  [{self._summary()}]")

    def refresh(self) -> None:
        if self.live is not None:
            self.live.refresh()

    def final(self, report) -> None:
        if self.quiet:
            return
        self.out.print(report_table(report))
        tail = f" Report: {report.report_dir}" if report.analysis is not None else ""
        if report.analysis_error:
            tail = f" Analysis not run: {report.analysis_error}"
        self.out.print(f"{report.count('done')} done, {report.count('skipped')} skipped, "
                       f"{report.count('failed')} failed in {report.wall_s:.1f} s.{tail}",
                       highlight=False, markup=False)

    # -- rendering ------------------------------------------------------------------------
    def _count(self, status: str) -> int:
        return sum(r.status == status for r in self.records)

    def time_left(self) -> float | None:
        walls = [r.wall_s for r in self.records if r.status == "done" and r.wall_s]
        now = _time.monotonic()
        with self.lock:
            elapsed = [now - t for t in self.running.values()]
        waiting = self._count("pending") - len(elapsed)
        mean = sum(walls) / len(walls) if walls else None
        return estimate_time_left(mean, max(waiting, 0), elapsed, self.n_slots)

    def _summary(self) -> str:
        with self.lock:
            running = len(self.running)
        return (f"{len(self.records)} sequences: {self._count('done')} done, "
                f"{self._count('skipped')} skipped, {running} running, {self._count('failed')} "
                f"failed; {_clock(_time.monotonic() - self.start)} elapsed, "
                f"~{_clock(self.time_left())} left")

    def _render(self):
        from rich.progress_bar import ProgressBar
        from rich.table import Table

        finished = len(self.records) - self._count("pending")
        grid = Table.grid(padding=(0, 1))
        grid.add_row(ProgressBar(total=max(len(self.records), 1), completed=finished, width=20),
                     self._summary())
        return grid

    def _line(self, text: str) -> None:
        # With a live display the line would fight the redraw: the live line carries it.
        if not self.quiet and self.live is None:
            self.err.print(text, highlight=False, markup=False, soft_wrap=True)


def report_table(report):
    """rich Table of every sequence: status, attempts, wall time, frames, reason or output."""
    from rich.table import Table
    from rich.text import Text

    style = {"done": "green", "skipped": "cyan", "failed": "bold red"}
    table = Table(title=f"tifish batch: {report.out_dir}", title_justify="left")
    for col, just in (("sequence", "left"), ("status", "left"), ("tries", "right"),
                      ("wall s", "right"), ("frames", "right"), ("reason / results", "left")):
        table.add_column(col, justify=just, overflow="fold")
    for r in report.records:
        # Text, not markup: reasons quote things like "[simulation].dt".
        table.add_row(Text(r.name), Text(r.status, style=style.get(r.status, "")), str(r.attempts),
                      f"{r.wall_s:.1f}" if r.wall_s is not None else "",
                      "" if r.frames is None else str(r.frames),
                      Text(r.reason if r.status == "failed" else os.path.basename(r.output)))
    return table
