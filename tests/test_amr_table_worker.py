"""The worker process of tables started ahead (tifish.amr.table_worker): answers, errors, a
job that prints, and a worker that stops."""
import os
import time

import numpy as np
import pytest

from tifish.amr.table_worker import ALIGN, Stored, TableWorker, read_result, write_result


def _noisy(n):
    print("a job that prints must not break the answers' stream")
    os.write(1, b"nor one that writes to fd 1\n")
    return np.arange(n) * 2


def _fails():
    raise ValueError("nesting violated in the job")


@pytest.fixture(scope="module")
def worker():
    w = TableWorker()
    yield w
    w.proc.stdin.close()
    w.proc.wait(timeout=30)


def test_answers_come_back_as_files_read_once(worker):
    jobs = [worker.submit(_noisy, n) for n in (3, 5)]
    values = [j.result(timeout=60) for j in jobs]
    assert all(isinstance(v, Stored) for v in values)
    path = values[0].path
    assert os.path.exists(path)
    assert np.array_equal(values[0].load(), [0, 2, 4])
    for _ in range(200):            # removed by a thread of its own
        if not os.path.exists(path):
            break
        time.sleep(0.01)
    assert not os.path.exists(path)
    assert np.array_equal(values[1].load(), np.arange(5) * 2)


def test_a_result_file_gives_back_its_arrays_as_aligned_writable_views(tmp_path):
    rng = np.random.default_rng(3)
    value = {"rows": rng.integers(0, 99, 1001).astype(np.int32), "empty": np.zeros(0),
             "weights": [rng.random((7, 3)), rng.random(5)[::2]],     # the last not contiguous
             "n": 17, "name": "level 2"}
    path = tmp_path / "r.bin"
    with open(path, "wb") as f:
        write_result(f, value)
    data = bytearray(path.read_bytes())
    back = read_result(memoryview(data))
    assert back["n"] == 17 and back["name"] == "level 2"
    for a, b in [(value["rows"], back["rows"]), (value["empty"], back["empty"]),
                 *zip(value["weights"], back["weights"])]:
        assert a.dtype == b.dtype and np.array_equal(a, b)
    # the contiguous arrays view the file's bytes (no copy), each at an aligned offset
    base = np.frombuffer(data, np.uint8).ctypes.data
    for b in (back["rows"], back["weights"][0]):
        assert (b.ctypes.data - base) % ALIGN == 0 and base <= b.ctypes.data < base + len(data)
        b[0] = b[0]                 # writable: a consumer may change its copy in place


def test_a_failing_job_raises_its_error_in_the_caller(worker):
    with pytest.raises(ValueError, match="nesting violated"):
        worker.submit(_fails).result(timeout=60)
    assert worker.alive()


def test_jobs_out_when_the_worker_stops_fail_instead_of_waiting():
    w = TableWorker()
    w.proc.kill()
    w.proc.wait(timeout=30)
    job = w.submit(_noisy, 3)
    with pytest.raises(RuntimeError, match="table worker process stopped"):
        job.result(timeout=60)
    assert not w.alive()
    with pytest.raises(RuntimeError, match="table worker process stopped"):
        w.submit(_noisy, 4).result(timeout=60)


def test_host_pool_prepares_on_threads_when_the_worker_is_gone(monkeypatch):
    from tifish.amr import host_pool

    dead = TableWorker()
    dead.proc.kill()
    dead.proc.wait(timeout=30)
    monkeypatch.setattr(host_pool, "_process", dead)
    monkeypatch.setattr(host_pool, "_no_process", False)
    host_pool.prepare(_noisy, 6)
    assert host_pool._no_process
    assert np.array_equal(host_pool.submit(_noisy, 6).result(), np.arange(6) * 2)
    assert host_pool.prepared() == 0
    # nothing left in the worker's directory: markers consumed, unread answers removed
    where = host_pool._process.dir
    for _ in range(300):
        if not os.listdir(where):
            break
        time.sleep(0.01)
    assert os.listdir(where) == []


def test_a_prepared_job_that_failed_runs_again_in_the_caller(monkeypatch):
    """A worker that stopped or a table file that could not be written: the regrid
    builds the job itself instead of failing."""
    from concurrent.futures import Future

    from tifish.amr import host_pool

    broken = Future()
    broken.set_exception(RuntimeError("the table worker process stopped"))
    monkeypatch.setitem(host_pool._prepared, host_pool.job_key(_noisy, (7,)), broken)
    assert np.array_equal(host_pool.submit(_noisy, 7).result(), np.arange(7) * 2)
    with pytest.raises(ValueError, match="nesting violated"):      # its own error stays
        monkeypatch.setitem(host_pool._prepared, host_pool.job_key(_fails, ()), broken)
        host_pool.submit(_fails).result()


_EXITING = """
import numpy as np
from tifish.amr import host_pool
host_pool.prepare(np.ones, 20_000_000)
host_pool.prepare(np.ones, 20_000_000 + 1)
print(host_pool._process.dir, flush=True)
"""


def test_a_run_that_ends_with_jobs_out_leaves_nothing_behind():
    """The parent exits while the worker still computes: no traceback from the worker, no
    worker process and no table files left in memory."""
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run([sys.executable, "-c", _EXITING], capture_output=True, text=True,
                          env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    where = done.stdout.strip().splitlines()[-1]
    for _ in range(300):
        if not os.path.exists(where):
            break
        time.sleep(0.05)
    assert not os.path.exists(where)
    time.sleep(0.5)
    assert "Traceback" not in done.stderr
