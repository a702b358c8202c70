"""A worker process for host tables started ahead (`tifish.amr.host_pool.prepare`).

Why a process of its own and not `multiprocessing`: a spawned `multiprocessing` child imports
the parent's main module again, and a user's script without a ``__main__`` guard would run
its whole simulation a second time there. This worker is ``python -m
tifish.amr.table_worker DIR`` with the parent's module path: it reads pickled jobs
``(id, function, arguments)`` from its stdin, runs them one after the other, writes each
result to a file in DIR (in memory, /dev/shm, where there is one; `write_result`: its
arrays' data out of band, so the parent maps them instead of copying) and answers ``(id, ok,
Stored(path) or exception)`` on its stdout. It stops when its stdin closes (the parent
ended). NumPy only: no job calls Taichi.

Why files: a regrid's tables at ℓ/128 are about 500 MB. Read from the pipe by a thread of the
parent, they took minutes: that thread needs the interpreter lock for every chunk, and the
stepping thread holds it through each Taichi launch. The parent now reads a file once, when
the regrid takes its tables (`Stored.load`, a few tenths of a second).
"""
from __future__ import annotations

import atexit
import mmap
import os
import pickle
import queue
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
from concurrent.futures import Future


class Stored:
    """A job's result in a file of the worker's directory."""

    def __init__(self, path: str):
        self.path = path

    def load(self):
        """The result (the file is removed). Its arrays are views of the file mapped into
        memory (copy on write), not copies: unpickling a regrid's tables into fresh memory
        was 0.15 s of each rebuild at ℓ/128, most of it the kernel's page faults."""
        with open(self.path, "rb") as f:
            mapped = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_COPY)
        self.discard()
        return read_result(memoryview(mapped))

    def discard(self) -> None:
        """Remove the file, on a thread of its own: freeing a regrid's 500 MB of files in
        memory took 0.6 s of the regrid's thread here."""
        _removals().put(self.path)


_removal_queue: queue.Queue | None = None


def _removals() -> queue.Queue:
    global _removal_queue
    if _removal_queue is None:
        _removal_queue = queue.Queue()
        threading.Thread(target=_remove, args=(_removal_queue,), daemon=True,
                         name="tifish-table-rm").start()
    return _removal_queue


def _forget_removals() -> None:
    global _removal_queue
    _removal_queue = None       # a forked child starts its own thread


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_removals)


def _remove(paths: queue.Queue) -> None:
    while True:
        try:
            os.unlink(paths.get())
        except FileNotFoundError:
            pass


#: free space a memory file system needs to take the tables (a container's /dev/shm is
#: often 64 MB; a regrid's tables at ℓ/128 are about 500 MB)
SHM_FREE = 4 << 30


def _scratch() -> str:
    shm = "/dev/shm"
    where = None
    try:
        st = os.statvfs(shm)
        if os.access(shm, os.W_OK) and st.f_bavail * st.f_frsize >= SHM_FREE:
            where = shm
    except OSError:
        pass
    path = tempfile.mkdtemp(prefix="tifish-tables-", dir=where)
    atexit.register(shutil.rmtree, path, True)
    return path


class TableWorker:
    """The parent's end: `submit` returns a Future set when the worker's answer arrives."""

    def __init__(self):
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        self.dir = _scratch()
        self.proc = subprocess.Popen([sys.executable, "-m", "tifish.amr.table_worker",
                                      self.dir], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, env=env)
        self.futures: dict[int, Future] = {}
        self.failed: str | None = None
        self.next_id = 0
        self.lock = threading.Lock()
        self.outbox: queue.Queue = queue.Queue()
        # pickling and the pipe's writes off the caller's thread: a full pipe blocks
        threading.Thread(target=self._send, daemon=True, name="tifish-table-send").start()
        threading.Thread(target=self._receive, daemon=True, name="tifish-table-recv").start()

    def submit(self, fn, *args) -> Future:
        fut: Future = Future()
        with self.lock:
            if self.failed is not None:
                fut.set_exception(RuntimeError(self.failed))
                return fut
            job = self.next_id
            self.next_id += 1
            self.futures[job] = fut
        self.outbox.put((job, fn, args))
        return fut

    def alive(self) -> bool:
        return self.failed is None and self.proc.poll() is None

    def _send(self) -> None:
        try:
            while True:
                item = self.outbox.get()
                pickle.dump(item, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self.proc.stdin.flush()
        except (OSError, ValueError, pickle.PicklingError) as e:
            self._fail(e)

    def _receive(self) -> None:
        try:
            while True:
                job, ok, value = pickle.load(self.proc.stdout)
                with self.lock:
                    fut = self.futures.pop(job, None)
                if fut is None or not fut.set_running_or_notify_cancel():
                    if isinstance(value, Stored):
                        value.discard()
                    continue
                if ok:
                    fut.set_result(value)
                else:
                    fut.set_exception(value)
        except Exception as e:      # EOF, a broken pipe, an answer that does not unpickle
            self._fail(e)

    def _fail(self, error: Exception) -> None:
        # the worker is gone: every job still out fails, so no caller waits for ever
        with self.lock:
            self.failed = f"the table worker process stopped: {error!r}"
            futures, self.futures = self.futures, {}
        for fut in futures.values():
            if fut.set_running_or_notify_cancel():
                fut.set_exception(RuntimeError(self.failed))


#: alignment of each array's data in a result file (a cache line)
ALIGN = 64


def write_result(f, value) -> None:
    """Write ``value`` to binary file ``f``: the lengths of its pickle (protocol 5, its
    contiguous arrays' data out of band) and of each array buffer (n + 1 little-endian
    uint64, led by n), the pickle, then the buffers, each at an `ALIGN`-byte offset."""
    buffers: list[pickle.PickleBuffer] = []
    head = pickle.dumps(value, protocol=5, buffer_callback=buffers.append)
    raws = [b.raw() for b in buffers]
    sizes = [len(head)] + [r.nbytes for r in raws]
    f.write(struct.pack(f"<Q{len(sizes)}Q", len(raws), *sizes))
    pos = 8 * (len(sizes) + 1)
    for chunk in [head] + raws:
        pad = -pos % ALIGN
        f.write(b"\0" * pad)
        f.write(chunk)
        pos += pad + len(chunk)


def read_result(data: memoryview):
    """The value `write_result` wrote, from its bytes ``data``; its arrays view ``data``."""
    (n,) = struct.unpack_from("<Q", data, 0)
    sizes = struct.unpack_from(f"<{n + 1}Q", data, 8)
    pos, chunks = 8 * (n + 2), []
    for size in sizes:
        pos += -pos % ALIGN
        chunks.append(data[pos:pos + size])
        pos += size
    return pickle.loads(chunks[0], buffers=chunks[1:])


def _serve(where: str) -> None:
    """Answer jobs until the parent is gone (its pipe closed, or this process re-parented),
    then remove the directory: files written after the parent's own clean-up at its exit
    would otherwise stay in memory."""
    # the answers get the pipe on fd 1 to themselves: whatever an import prints (Taichi's
    # banner) goes to /dev/null instead of into the stream
    stdin = sys.stdin.buffer
    stdout = os.fdopen(os.dup(1), "wb")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    parent = os.getppid()
    try:
        while True:
            try:
                job, fn, args = pickle.load(stdin)
            except (EOFError, OSError):
                return
            if os.getppid() != parent:
                return
            answer = _answer(where, job, fn, args)
            try:
                pickle.dump(answer, stdout, protocol=pickle.HIGHEST_PROTOCOL)
                stdout.flush()
            except (BrokenPipeError, OSError):
                return
    finally:
        shutil.rmtree(where, ignore_errors=True)


def _answer(where: str, job: int, fn, args) -> tuple:
    """(job, True, Stored) or (job, False, the error: sent back to the caller, who raises
    it; as a RuntimeError of its text where the error itself does not pickle)."""
    try:
        path = os.path.join(where, f"{job}.pickle")
        with open(path + ".part", "wb") as f:
            write_result(f, fn(*args))
        os.replace(path + ".part", path)
        return job, True, Stored(path)
    except Exception as e:
        try:
            pickle.dumps(e)
        except Exception:
            e = RuntimeError(f"{type(e).__name__}: {e}")
        return job, False, e


if __name__ == "__main__":
    # the module's own copy (not __main__'s), so that its answers unpickle in the parent
    from tifish.amr.table_worker import _serve as serve
    serve(sys.argv[1])
