"""Benchmark `compile`: how long Taichi kernels take to compile from an empty cache.

Taichi keeps compiled kernels in an offline cache (``~/.cache/taichi``); a new user starts
with it empty, and every kernel instance then pays its compile (Taichi's passes and LLVM's)
on its first launch. This bench runs the workload in a subprocess whose
``TI_OFFLINE_CACHE_FILE_PATH`` is a new empty folder, so the measurement is really cold, then
once more with the cache that run filled (warm). It times each kernel instance's first
launch (the compile plus one run, which is negligible on these grids), in wall and CPU
seconds (CPU time is the figure to read on a shared machine), and the Python-side
translation of the kernel (CPU seconds; Taichi repeats it warm too).

Workloads (CPU backend): ``simulate`` (default): the kernels that ``tifish simulate
demos/steady_3dpf.h5 --preset ci`` needs (the ci preset cut to its first millisecond, two
output frames: later frames launch no new kernels); ``suite``: the test suite's first
launches (pytest in the subprocess, slow: the whole suite runs twice; with --quick only
`QUICK_SUITE`). Chosen by ``TIFISH_BENCH_COMPILE`` = ``simulate``, ``suite`` or ``both``,
since `tifish bench` takes no per-bench options.

Figures: ``cold_wall_s`` / ``warm_wall_s`` (the workload's wall time) and their ratio
``cold_over_warm``; ``compile_total_s`` / ``compile_total_cpu_s`` (Σ first launches, cold);
``warm_first_launch_s``; ``translate_cpu_s``; ``slowest_kernel``, ``slowest_compile_s`` and
``slowest_compile_cpu_s``; per kernel (by function) its instances and their summed and
slowest first launches.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "demos" / "steady_3dpf.h5"
SIMULATE_DURATION = 1.0e-3      # s of the sequence: two output frames of the ci preset
# a representative part of the suite (the multigrid, the solver, the stencils) for --quick
QUICK_SUITE = ("tests/test_poisson.py", "tests/test_solver.py", "tests/test_stencil.py")
TIMEOUT = 3600.0                # s, per workload subprocess (a pathological compile)
_records: list[dict] = []


def install_timer() -> None:
    """Time the first launch (which compiles) and the translation of every kernel instance.

    Wraps ``Kernel.materialize`` (Python AST to Taichi IR, once per instance) and
    ``Kernel.launch_kernel`` (compiles through the offline cache on the instance's first
    launch). Records go to the module list that `report` reads."""
    from taichi.lang.kernel_impl import Kernel

    if getattr(Kernel, "_tifish_timed", False):
        return
    materialize, launch = Kernel.materialize, Kernel.launch_kernel
    translate_s: dict = {}
    seen: set = set()

    def timed_materialize(self, key=None, args=None, arg_features=None):
        start = time.process_time()
        materialize(self, key, args, arg_features)
        if key is None:
            key = (self.func, 0, self.autodiff_mode)
        translate_s.setdefault(id(self.compiled_kernels.get(key)), time.process_time() - start)

    def timed_launch(self, t_kernel, *args):
        if id(t_kernel) in seen:
            return launch(self, t_kernel, *args)
        seen.add(id(t_kernel))
        name = f"{self.func.__module__}.{self.func.__name__}"
        print(f"compile: {name} ...", file=sys.stderr, flush=True)   # names a hang
        start, cpu = time.perf_counter(), time.process_time()
        out = launch(self, t_kernel, *args)
        _records.append({"kernel": name, "first_launch_s": time.perf_counter() - start,
                         "first_launch_cpu_s": time.process_time() - cpu,
                         "translate_cpu_s": translate_s.pop(id(t_kernel), 0.0)})
        r = _records[-1]
        print(f"compile: {name} {r['first_launch_s']:.2f} s (CPU {r['first_launch_cpu_s']:.2f} "
              f"s; translation {r['translate_cpu_s']:.2f} s)", file=sys.stderr, flush=True)
        return out

    Kernel.materialize, Kernel.launch_kernel = timed_materialize, timed_launch
    Kernel._tifish_timed = (materialize, launch)


def uninstall_timer() -> None:
    """Undo `install_timer` (the records stay)."""
    from taichi.lang.kernel_impl import Kernel

    if getattr(Kernel, "_tifish_timed", False):
        Kernel.materialize, Kernel.launch_kernel = Kernel._tifish_timed
        Kernel._tifish_timed = False


def report(records: list[dict], wall_s: float) -> dict:
    """Per-kernel summary of timer records (see the module docstring for the keys)."""
    kernels: dict[str, dict] = {}
    for r in records:
        k = kernels.setdefault(r["kernel"], dict.fromkeys(
            ("first_launch_s", "first_launch_cpu_s", "slowest_s", "slowest_cpu_s",
             "translate_cpu_s"), 0.0) | {"instances": 0})
        k["instances"] += 1
        for key in ("first_launch_s", "first_launch_cpu_s", "translate_cpu_s"):
            k[key] += r[key]
        k["slowest_s"] = max(k["slowest_s"], r["first_launch_s"])
        k["slowest_cpu_s"] = max(k["slowest_cpu_s"], r["first_launch_cpu_s"])
    slowest = max(kernels, key=lambda n: kernels[n]["slowest_s"], default=None)
    return {"wall_s": wall_s,
            "compile_total_s": sum(r["first_launch_s"] for r in records),
            "compile_total_cpu_s": sum(r["first_launch_cpu_s"] for r in records),
            "translate_cpu_s": sum(r["translate_cpu_s"] for r in records),
            "instances": len(records),
            "slowest_kernel": slowest,
            "slowest_compile_s": kernels[slowest]["slowest_s"] if slowest else 0.0,
            "slowest_compile_cpu_s": kernels[slowest]["slowest_cpu_s"] if slowest else 0.0,
            "kernels": dict(sorted(kernels.items(), key=lambda kv: -kv[1]["slowest_s"]))}


def _simulate_workload() -> None:
    from tifish.run.simulate import simulate

    with tempfile.TemporaryDirectory() as tmp:
        simulate(DEMO, Path(tmp) / "results.h5", preset="ci", arch="cpu", quiet=True,
                 overrides={"duration": SIMULATE_DURATION})


def _suite_workload(args: list[str]) -> int:
    import pytest

    return int(pytest.main(["-q", "-p", "no:cacheprovider", *args]))


def _in_subprocess(workload: str, args: list[str], cache: str) -> dict:
    """Run one workload in a subprocess with the Taichi offline cache in ``cache``."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "compile.json"
        env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=cache)
        cmd = [sys.executable, "-m", "tifish.bench.compile", workload, str(out), *args]
        try:
            proc = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True,
                                  timeout=TIMEOUT)
        except subprocess.TimeoutExpired as err:
            raw = err.stderr or b""      # bytes, whatever text= says (subprocess docs)
            text = raw.decode(errors="replace") if isinstance(raw, bytes) else raw
            last = text.strip().splitlines()[-1:]
            raise RuntimeError(f"bench compile: the {workload} run took over {TIMEOUT:.0f} s "
                               f"(last: {last[0] if last else 'nothing'})") from None
        if not out.exists():
            raise RuntimeError(f"bench compile: the {workload} run failed "
                               f"(exit {proc.returncode}): {proc.stderr.strip()[-2000:]}")
        result = json.loads(out.read_text())
        result["exit_code"] = proc.returncode
        return result


def _cold_and_warm(workload: str, args: list[str]) -> dict:
    """The workload's figures with a new, empty cache, then ``warm_*`` from a second run
    with the cache the first one filled (what a returning user gets)."""
    with tempfile.TemporaryDirectory() as cache:
        cold = _in_subprocess(workload, args, cache)
        warm = _in_subprocess(workload, args, cache)
    figures = {"cold_wall_s": cold.pop("wall_s"), "warm_wall_s": warm["wall_s"],
               "warm_first_launch_s": warm["compile_total_s"]}
    figures["cold_over_warm"] = figures["cold_wall_s"] / max(figures["warm_wall_s"], 1e-9)
    return figures | cold


def run(quick: bool = False) -> dict:
    """Cold compile figures of the selected workloads (``TIFISH_BENCH_COMPILE``, default
    ``simulate``); the top-level ``slowest_*`` keys are the simulate run's when it ran.
    quick: the suite workload runs `QUICK_SUITE` only."""
    choice = os.environ.get("TIFISH_BENCH_COMPILE", "simulate").strip() or "simulate"
    if choice not in ("simulate", "suite", "both"):
        raise ValueError(f"TIFISH_BENCH_COMPILE must be simulate, suite or both, not {choice!r}")
    if not DEMO.exists():
        raise FileNotFoundError(f"bench compile needs the repository's {DEMO}")
    out: dict = {}
    if choice in ("simulate", "both"):
        out.update(_cold_and_warm("simulate", []))
    if choice in ("suite", "both"):
        suite = _cold_and_warm("suite", list(QUICK_SUITE) if quick else [])
        if choice == "suite":
            out.update(suite)
        else:
            out["suite"] = suite
    return out


def main(argv: list[str]) -> int:
    """Subprocess entry: ``python -m tifish.bench.compile WORKLOAD OUT.json [pytest args]``."""
    workload, out = argv[0], Path(argv[1])
    install_timer()
    start = time.perf_counter()
    code = _suite_workload(argv[2:]) if workload == "suite" else _simulate_workload() or 0
    result = report(_records, time.perf_counter() - start)
    tmp = out.with_suffix(".part")
    tmp.write_text(json.dumps(result))
    tmp.replace(out)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
