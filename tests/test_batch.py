"""`tifish batch` on real Dask with the real `simulate` (no mocked solver).

One module-scoped study (three steady swimmers and one truncated file, LocalCluster of two
worker processes) is the clean run the other tests compare with: a rerun that skips, a run in
which a worker process is killed mid-task, and a run through an external `dask scheduler` and
`dask worker` started as separate processes on 127.0.0.1.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from tifish.batch import (output_name, plan_batch, resolved_config, results_key, run_batch,
                          run_key, sequence_sha256)
from tifish.batch.progress import estimate_time_left
from tifish.io.results import read_results

# Each simulation: 1 ms of swimming (3 output frames) on a coarse grid (ℓ/10 cells).
OVERRIDES = {"duration": 1e-3, "cells_per_length": 10.0}
FREQUENCIES = (40.0, 50.0, 60.0)
COMPARED = ("beam/M", "beam/Q", "beam/N", "fluid/force", "kinematics/centreline")


def _write_swimmers(folder: Path) -> list[str]:
    from tifish.io.sequence import write_sequence
    from tifish.synth.steady import steady_swimmer

    paths = []
    for i, f in enumerate(FREQUENCIES):
        p = folder / f"fish{i}.seq.h5"
        write_sequence(p, steady_swimmer(frequency=f, cycles=0.5))
        paths.append(str(p))
    return paths


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """A clean batch: three good sequences and a truncated one, two local workers."""
    folder = tmp_path_factory.mktemp("batch")
    good = _write_swimmers(folder)
    data = Path(good[0]).read_bytes()
    bad = folder / "broken.seq.h5"
    bad.write_bytes(data[: len(data) // 2])  # a copy cut off half way, as by a failed transfer
    sequences = good[:2] + [str(bad)] + good[2:]
    report = run_batch(sequences, str(folder / "out"), preset="ci", workers=2, retries=1,
                       overrides=OVERRIDES, quiet=True)
    return {"folder": folder, "good": good, "bad": str(bad), "sequences": sequences,
            "report": report}


def _same_results(a: str, b: str) -> None:
    """Every dataset of two results files equal (to 1e-9 relative; seen bit-identical here)."""
    ra, rb = read_results(a), read_results(b)
    assert sorted(ra.keys()) == sorted(rb.keys()) and set(COMPARED) <= set(ra.keys())
    for key in ra.keys():
        scale = float(np.abs(ra[key]).max()) if ra[key].size else 0.0
        np.testing.assert_allclose(ra[key], rb[key], rtol=1e-9, atol=1e-12 * scale, err_msg=key)


# --- no cluster ---------------------------------------------------------------------------


def test_key_follows_sequence_bytes_and_configuration(tmp_path):
    import hashlib

    paths = _write_swimmers(tmp_path)
    raw = Path(paths[0]).read_bytes()
    assert sequence_sha256(paths[0]) == hashlib.sha256(raw).hexdigest()
    cfg = resolved_config("ci", None, OVERRIDES)
    assert cfg["duration"] == 1e-3 and cfg["cells_per_length"] == 10.0
    k = run_key(sequence_sha256(paths[0]), cfg)
    assert k == run_key(sequence_sha256(paths[0]), resolved_config("ci", None, dict(OVERRIDES)))
    assert k != run_key(sequence_sha256(paths[1]), cfg)
    assert k != run_key(sequence_sha256(paths[0]), resolved_config("ci", None, {**OVERRIDES, "cfl": 0.3}))
    # Wall-clock checkpoint spacing does not change the numbers, so it does not change the key.
    assert k == run_key(sequence_sha256(paths[0]),
                        resolved_config("ci", None, {**OVERRIDES, "checkpoint_every": 5.0}))
    assert [output_name(p) for p in ("a/fish.seq.h5", "b.h5", "c.hdf5")] == ["fish", "b", "c"]


def test_time_left_estimate():
    # Mean 10 s; 5 waiting; running for 4 s and 12 s: (5·10 + 6 + 0) / 2 slots = 28 s.
    assert estimate_time_left(10.0, 5, [4.0, 12.0], 2) == pytest.approx(28.0)
    assert estimate_time_left(None, 5, [], 2) is None


def test_clashing_names_and_missing_file_are_reported(tmp_path):
    from tifish.errors import InputError

    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    with pytest.raises(InputError, match="same name 'x'"):
        run_batch([str(tmp_path / "a/x.seq.h5"), str(tmp_path / "b/x.seq.h5")], str(tmp_path / "o"),
                  quiet=True)
    # A file that does not exist fails at planning: no cluster is started for it.
    start = time.perf_counter()
    rep = run_batch([str(tmp_path / "nowhere.seq.h5")], str(tmp_path / "o"), quiet=True)
    assert time.perf_counter() - start < 5.0
    assert [(r.status, r.attempts) for r in rep.records] == [("failed", 0)]
    assert "No such file" in rep.records[0].reason and rep.exit_status == 1


# --- LocalCluster ---------------------------------------------------------------------------


def test_local_cluster_three_done_corrupt_one_named(study):
    report = study["report"]
    by_name = {r.name: r for r in report.records}
    assert [r.name for r in report.records] == ["fish0", "fish1", "broken", "fish2"]
    assert (report.count("done"), report.count("failed"), report.count("skipped")) == (3, 1, 0)
    assert report.exit_status == 1
    broken = by_name["broken"]
    assert broken.status == "failed" and broken.attempts == 1  # bad input: not retried
    assert study["bad"] in broken.reason and "truncated" in broken.reason
    cfg = resolved_config("ci", None, OVERRIDES)
    for name, seq in zip(("fish0", "fish1", "fish2"), study["good"]):
        rec = by_name[name]
        res = read_results(rec.output)
        # 1 ms at 0.5 ms output interval: frames at 0, 0.5, 1 ms; one row of M per frame.
        assert rec.frames == 3 and res["beam/M"].shape == (3, res["s"].size)
        np.testing.assert_allclose(res["time"] - res["time"][0], [0.0, 5e-4, 1e-3], atol=1e-12)
        assert np.all(np.isfinite(res["beam/M"])) and np.abs(res["beam/M"]).max() > 0
        assert results_key(rec.output) == run_key(sequence_sha256(seq), cfg) == rec.key
    assert not os.path.exists(os.path.join(report.out_dir, "broken.results.h5"))


def test_rerun_skips_finished_and_reports_analysis(study):
    report = study["report"]
    outputs = [r.output for r in report.records if r.status == "done"]
    mtimes = [os.stat(p).st_mtime_ns for p in outputs]
    start = time.perf_counter()
    # Only the finished ones: nothing to run, no cluster starts.
    again = run_batch(study["good"], report.out_dir, workers=2, overrides=OVERRIDES, quiet=True)
    assert time.perf_counter() - start < 10.0
    assert [r.status for r in again.records] == ["skipped"] * 3 and again.exit_status == 0
    assert [os.stat(p).st_mtime_ns for p in outputs] == mtimes
    # All four again, with --analyze: the three are skipped, the broken file fails again, and
    # the analysis runs over the three (1 ms is shorter than a half-beat: it says so).
    again = run_batch(study["sequences"], report.out_dir, workers=1, overrides=OVERRIDES,
                      analyze=True, quiet=True)
    assert [r.status for r in again.records] == ["skipped", "skipped", "failed", "skipped"]
    assert [os.stat(p).st_mtime_ns for p in outputs] == mtimes
    assert again.exit_status == 1 and again.analysis is None
    assert "fish0.results.h5" in again.analysis_error and "half-beat" in again.analysis_error
    # A changed setting is another run: not skipped (the same settings are).
    changed = plan_batch(study["good"], report.out_dir,
                         resolved_config("ci", None, {**OVERRIDES, "cfl": 0.3}))
    assert [r.status for r in changed] == ["pending"] * 3
    same = plan_batch(study["good"], report.out_dir, resolved_config("ci", None, OVERRIDES))
    assert [r.status for r in same] == ["skipped"] * 3


def test_error_other_than_bad_input_is_retried(study, tmp_path):
    """A solver failure (here a fixed time step far beyond the explicit viscous limit of a
    very viscous fluid, which makes the flow diverge) is retried `retries` times, then reported
    with its type; the other runs are unaffected."""
    unstable = {**OVERRIDES, "duration": 2e-3, "dt": 2.5e-4, "viscosity": 10.0}
    report = run_batch([study["good"][0]], str(tmp_path / "out"), workers=1, retries=2,
                       overrides=unstable, quiet=True)
    rec = report.records[0]
    assert rec.status == "failed" and rec.attempts == 3 and report.exit_status == 1
    assert "FlowDiverged" in rec.reason and "diverged" in rec.reason


def test_killed_worker_task_reruns_elsewhere(study):
    """SIGKILL the worker process running a task once it has written a checkpoint: Dask reruns
    the task on another worker, which resumes it; results equal the clean run. A damaged
    checkpoint left beside the other output is not resumed: that run starts afresh."""
    from distributed import Client, LocalCluster

    from tifish.io.checkpoint import checkpoint_path

    out = study["folder"] / "killed"
    seqs = study["good"][:2]
    out.mkdir()
    checkpoint_path(out / "fish1.results.h5").write_bytes(b"not a checkpoint")
    box: dict = {}
    # The workers keep their own Taichi offline cache: a worker killed while it holds the
    # cache's lock file (writing the kernels it compiled, as on a cold cache) leaves the lock
    # behind, and every later Taichi process on that cache then warns on standard error and
    # saves no kernel (seen in a cold `make test`: the start-line tests after this one failed).
    env = {"ENABLE_TAICHI_HEADER_PRINT": "False",
           "TI_OFFLINE_CACHE_FILE_PATH": str(study["folder"] / "killed-ticache")}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      env=env) as cluster, \
            Client(cluster) as watcher:
        # A checkpoint after every output frame (checkpoint_every is not part of the skip
        # key: it does not change the numbers, so the clean run is comparable).
        thread = threading.Thread(target=lambda: box.update(report=run_batch(
            seqs, str(out), scheduler=cluster.scheduler_address,
            overrides={**OVERRIDES, "checkpoint_every": 0.0}, quiet=True)))
        thread.start()
        killed = None
        runner = None
        checkpoint = checkpoint_path(out / "fish0.results.h5")
        # the workers compile every kernel cold first: on a shared 2-core machine under load
        # that took more than 150 s once (the cold clean-clone run of this session)
        deadline = time.monotonic() + 300
        while killed is None and time.monotonic() < deadline and thread.is_alive():
            if runner is None:
                # Which worker runs fish0 is asked before its checkpoint exists: a worker busy
                # compiling answers late, and asking after the checkpoint appeared let the
                # task finish first under load (killed stayed None).
                running = watcher.run(lambda dask_worker: (os.getpid(), [
                    str(ts.key) for ts in dask_worker.state.executing]))
                for addr, (pid, keys) in running.items():
                    if any("simulate-fish0" in k for k in keys):
                        runner = (addr, pid)
                time.sleep(0.1)
            elif checkpoint.exists():
                os.kill(runner[1], signal.SIGKILL)
                killed = runner
            else:
                time.sleep(0.005)
        thread.join(timeout=240)
    assert killed is not None and not thread.is_alive()
    report = box["report"]
    assert [r.status for r in report.records] == ["done", "done"]
    fish0 = report.records[0]
    assert fish0.attempts >= 2 and fish0.worker != killed[0]
    clean = {r.name: r.output for r in study["report"].records}
    for rec in report.records:
        _same_results(rec.output, clean[rec.name])


# --- external scheduler ---------------------------------------------------------------------


def _dask_cli(*args: str, log: Path) -> subprocess.Popen:
    exe = Path(sys.executable).with_name("dask")
    env = dict(os.environ, ENABLE_TAICHI_HEADER_PRINT="False")
    return subprocess.Popen([str(exe), *args], stdout=log.open("w"), stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=20)


def test_external_scheduler_and_worker_processes(study):
    import json

    folder = study["folder"] / "external"
    folder.mkdir()
    sched_file = folder / "scheduler.json"
    procs = []
    try:
        procs.append(_dask_cli("scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file),
                               log=folder / "scheduler.log"))
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(_dask_cli("worker", address, "--nthreads", "1", "--nworkers", "1",
                               "--host", "127.0.0.1", "--no-dashboard",
                               "--resources", "GPU=1", log=folder / "worker.log"))
        # --gpus-per-task 1 sends the task only to workers declaring a GPU resource; on this
        # machine the task still simulates on the CPU (arch given), the resource is a label.
        report = run_batch(study["good"][2:], str(folder / "out"), scheduler=address,
                           gpus_per_task=1, arch="cpu", overrides=OVERRIDES, quiet=True)
    finally:
        for p in reversed(procs):
            _stop(p)
    assert report.scheduler == address and report.exit_status == 0
    rec = report.records[0]
    assert rec.status == "done" and rec.worker.startswith("tcp://127.0.0.1:")
    clean = {r.name: r.output for r in study["report"].records}
    _same_results(rec.output, clean[rec.name])

