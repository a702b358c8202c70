"""The one place that initialises Taichi (DESIGN.md: `tifish.init`)."""
from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import platform
import sys
import tempfile

_state: dict = {"arch": None, "precision": None}


def cpu_threads_default() -> int:
    """Threads for parallel loops on the CPU when none is asked for: ``TIFISH_CPU_THREADS``
    if set, else 1 on machines with two or fewer cores, else all cores.

    Why 1 on two cores (measured on the project's 2-vCPU KVM machines, float32): the momentum
    kernel at 128³ took 64-76 ms on one thread and 66-69 ms on two, and every parallel loop
    costs about 80 µs to hand to the thread pool; the whole bench step ran 148-158 ms per step
    with every loop serial against 172-193 ms threaded (3.3 against 4.8 ms at 32³)."""
    env = os.environ.get("TIFISH_CPU_THREADS", "").strip()
    if env:
        try:
            n = int(env)
        except ValueError:
            raise ValueError(f"TIFISH_CPU_THREADS must be a whole number, not {env!r}") from None
        if n < 1:
            raise ValueError(f"TIFISH_CPU_THREADS must be at least 1, not {n}")
        return n
    cores = os.cpu_count() or 1
    return 1 if cores <= 2 else cores


ARCHS = ("auto", "cpu", "gpu", "vulkan")
log = logging.getLogger("tifish.run.runtime")


@contextlib.contextmanager
def _into_debug_log(what: str):
    """Send everything written to file descriptors 1 and 2 meanwhile (Taichi's C++ warnings,
    its "[Taichi] Starting on arch" line, Mesa's notices) to the debug log instead: a run says
    what it chose in one line of its own (`--verbose` shows the rest)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            with contextlib.redirect_stdout(sys.stderr):
                yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            with contextlib.suppress(OSError, AttributeError, TypeError):
                ctypes.CDLL(None).fflush(None)  # C stdio buffers, before the descriptors move back
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            sink.seek(0)
            text = sink.read().decode(errors="replace").strip()
    if text:
        log.debug("%s:\n%s", what, text)


def _choose(arch: str) -> tuple[str, str, str, str]:
    """(Taichi arch name, device name, device kind, why) for an `init` arch argument; never a software
    device unless asked for by name ("vulkan")."""
    from tifish.run import devices
    from tifish.errors import InputError

    if arch == "cpu":
        return "x64", "", "CPU", "asked for"
    with _into_debug_log("device probes"):
        vulkan = devices.vulkan_devices()
        cuda = devices.cuda_devices() if arch != "vulkan" else []
    found = devices.best(vulkan)
    if arch == "vulkan":
        if found is None:
            raise InputError("--arch vulkan", "", "the Vulkan loader lists no device (are libvulkan1 "
                             "and a driver such as mesa-vulkan-drivers installed, XDG_RUNTIME_DIR set?)")
        return "vulkan", found.name, found.kind, "asked for"
    if cuda:
        return "cuda", cuda[0].name, cuda[0].kind, "CUDA GPU found"
    if found is not None and found.is_hardware_gpu:
        return "vulkan", found.name, found.kind, f"Vulkan {found.kind}"
    why = "no CUDA GPU; " + ("no Vulkan device" if found is None else
                            f"Vulkan has only {found.name}, a "
                            f"{'software' if found.kind == 'CPU' else found.kind} device")
    if arch == "gpu":
        raise InputError("--arch gpu", "", f"no GPU found ({why}); --arch vulkan runs on it anyway")
    return "x64", "", "CPU", why


def start_line(info: dict) -> str:
    """The one line a run prints about its device, e.g. ``tifish: CPU x64, 1 thread, f64``."""
    if info["arch"] == "cpu":
        n = info["cpu_threads"]
        what = f"CPU x64, {n} thread{'s' if n != 1 else ''}"
    else:
        soft = info["device_kind"] == "CPU"
        what = f"{'software Vulkan device' if soft else 'GPU'} {info['device']} ({info['backend']})"
    return f"tifish: {what}, {info['precision']} ({info['why']})"


def init(arch: str = "auto", precision: str | None = None, quiet: bool = False,
         cpu_threads: int | None = None) -> dict:
    """Initialise Taichi once for this process and print one line saying on what (stderr).

    arch: "auto" (a CUDA GPU, else a Vulkan device that is a discrete or integrated GPU, else
    the CPU: never Mesa's software Vulkan device), "cpu", "gpu" (as auto, but no CPU) or
    "vulkan" (Taichi's Vulkan backend on whatever device the loader offers, software included).
    precision: "f32" or "f64"; default f64 on the CPU and f32 on a GPU.
    cpu_threads: threads for the CPU backend's parallel loops; 1 runs every loop serially
        (default `cpu_threads_default`). Results agree to rounding either way.
    quiet: no start line. Taichi's own output goes to the "tifish.run.runtime" debug log.
    Returns {"arch": "cpu"|"gpu", "precision": "f32"|"f64", "backend": "x64"|"cuda"|"vulkan",
    "device": name, "device_kind", "why", "cpu_threads": n (CPU only)}.
    Calling again with the same arguments is a no-op; with different ones Taichi is reset.
    """
    import taichi as ti

    from tifish.kernels import threads

    if arch not in ARCHS:
        raise ValueError(f"arch must be one of {', '.join(ARCHS)}, not {arch!r}")
    n_threads = int(cpu_threads) if cpu_threads is not None else cpu_threads_default()
    if n_threads < 1:
        raise ValueError(f"cpu_threads must be at least 1, not {n_threads}")
    want = (arch, precision, n_threads)
    if _state.get("want") == want and _state["arch"] is not None:
        return dict(_state["info"])
    ti.reset()
    backend, device, kind, why = _choose(arch)
    on_gpu = backend != "x64"
    prec = precision or ("f32" if on_gpu else "f64")
    got = _start(ti, backend, prec, n_threads)
    if got != backend:  # Taichi falls back to the CPU by itself when a backend fails to start
        failed = f"Taichi could not start its {backend} backend on {device}"
        if arch != "auto":
            raise RuntimeError(f"{failed} (it fell back to {got}); --verbose shows Taichi's messages")
        ti.reset()
        backend, device, kind, why = "x64", "", "CPU", failed
        prec = precision or "f64"
        on_gpu = False
        _start(ti, backend, prec, n_threads)
    info = {"arch": "gpu" if on_gpu else "cpu", "precision": prec, "backend": backend,
            "device": device or platform.processor() or platform.machine(),
            "device_kind": kind, "why": why}
    if not on_gpu:
        info["cpu_threads"] = n_threads
    threads.set_cpu_threads(n_threads)
    _state.update(arch=info["arch"], precision=prec, want=want, info=info, asked_precision=precision)
    if not quiet:
        print(start_line(info), file=sys.stderr)
    return dict(info)


def compile_mode() -> str:
    """``TIFISH_COMPILE``: "full" (default) or "fast".

    fast turns Taichi's own IR optimisation passes off (``advanced_optimization``), which
    halves a cold compile (tests/test_poisson.py and test_ib.py from an empty cache: 133 s →
    63 s here) and costs the big grids run time (`tifish bench flow`, 128³: f32 62 → 94 ns,
    f64 83 → 99 ns per cell and step); the small grids of the test suite run as fast either
    way. `make test` uses it (tests/conftest.py); runs and benches keep full."""
    mode = os.environ.get("TIFISH_COMPILE", "").strip() or "full"
    if mode not in ("full", "fast"):
        raise ValueError(f"TIFISH_COMPILE must be full or fast, not {mode!r}")
    return mode


def _start(ti, backend: str, prec: str, n_threads: int) -> str:
    """ti.init on one backend, its output to the debug log; returns the arch Taichi runs on."""
    from tifish.kernels import pos_info

    pos_info.install()
    with _into_debug_log(f"ti.init(arch={backend}, {prec})"):
        ti.init(arch=getattr(ti, backend), default_fp=getattr(ti, prec), default_ip=ti.i32,
                offline_cache=True, log_level=ti.WARN, cpu_max_num_threads=n_threads,
                advanced_optimization=compile_mode() == "full")
    return str(ti.lang.impl.current_cfg().arch).split(".")[-1]


def same_arch() -> str:
    """The `init` arch argument that selects the device in use again (for a re-init at another
    precision), "auto" before `init` ran."""
    info = current()
    if info is None:
        return "auto"
    return "vulkan" if info["backend"] == "vulkan" else info["arch"]


def asked_precision() -> str | None:
    """The precision `init` was last given explicitly (None: it took the device's default)."""
    return _state.get("asked_precision")


def current() -> dict | None:
    """What `init` chose, or None before it ran."""
    return dict(_state["info"]) if _state.get("arch") else None
