"""`import tifish` stays light; `tifish.init` picks a backend."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_does_not_load_heavy_modules():
    code = ("import sys, tifish, tifish.io.sequence, tifish.io.results, tifish.cli; "
            "print(','.join(m for m in ('taichi', 'rerun', 'dask', 'distributed') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_init_auto_says_what_it_chose_in_one_line():
    code = "import tifish; print(tifish.init('auto'))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert len(out.stderr.splitlines()) == 1 and out.stderr.startswith("tifish: ")
    if "'arch': 'cpu'" in out.stdout:
        assert out.stderr.startswith("tifish: CPU x64, ") and "'precision': 'f64'" in out.stdout
    else:
        assert out.stderr.startswith("tifish: GPU ") and "'precision': 'f32'" in out.stdout


def test_init_keeps_standard_output_clean_and_taichi_in_the_debug_log():
    """`--json` output must parse: Taichi's import banner and its "Starting on arch" line
    never reach standard output; quiet, nothing reaches standard error either, and the
    debug log (`--verbose`) holds Taichi's line."""
    code = ("import logging, sys; logging.basicConfig(level=logging.DEBUG, stream=sys.stderr); "
            "import tifish; tifish.init('cpu', quiet=True); import taichi")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == ""
    assert "[Taichi] Starting on arch=x64" in out.stderr and "DEBUG:tifish.run.runtime" in out.stderr
    quiet = subprocess.run([sys.executable, "-c", "import tifish; tifish.init('cpu', quiet=True)"],
                           capture_output=True, text=True, check=True)
    assert quiet.stdout == "" and quiet.stderr == ""


TINY = """[simulation]
cells_per_length = 8
margin = 0.3
duration = 0.001
output_interval = 0.0005
checkpoint_every = 0.0
"""


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    """`tifish simulate demos/steady_3dpf.h5 --preset ci` (1 ms of it, coarse), as a user runs it."""
    d = tmp_path_factory.mktemp("start")
    (d / "tiny.toml").write_text(TINY)
    cmd = [sys.executable, "-m", "tifish.cli", "simulate", str(ROOT / "demos" / "steady_3dpf.h5"),
           "--preset", "ci", "--config", str(d / "tiny.toml"), "-o", str(d / "demo.results.h5")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=900, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return proc


def _before_progress(proc) -> list[str]:
    lines = (proc.stderr + proc.stdout).splitlines()
    progress = next(i for i, line in enumerate(lines) if line.startswith("simulate "))
    return lines[:progress]


def test_simulate_prints_one_start_line_before_its_progress(demo_run):
    start = _before_progress(demo_run)
    assert len(start) == 1, start
    assert start[0].startswith(("tifish: CPU x64, ", "tifish: GPU ")), start


def test_auto_never_picks_the_software_vulkan_device(demo_run):
    from tifish.run import devices

    found = devices.vulkan_devices()
    if not any(d.kind == "CPU" for d in found) or any(d.is_hardware_gpu for d in found) or devices.cuda_devices():
        pytest.skip("needs a software Vulkan device (mesa-vulkan-drivers) and no GPU")
    start = _before_progress(demo_run)[0]
    assert start.startswith("tifish: CPU x64, ") and "a software device" in start, start
    assert "on cpu (x64" in demo_run.stdout


def test_compile_mode_sets_taichis_optimisation_passes(monkeypatch):
    """TIFISH_COMPILE=fast (the suite's, tests/conftest.py) starts Taichi without its IR
    optimisation passes, full with them; anything else is refused before Taichi starts."""
    import taichi as ti

    from tifish.run import runtime

    monkeypatch.setenv("TIFISH_COMPILE", "typo")
    with pytest.raises(ValueError, match="TIFISH_COMPILE"):
        runtime.compile_mode()
    try:
        for mode, expect in (("full", True), ("fast", False)):
            monkeypatch.setenv("TIFISH_COMPILE", mode)
            runtime._start(ti, "x64", "f64", 1)
            assert ti.lang.impl.current_cfg().advanced_optimization is expect
    finally:
        runtime._state.update(arch=None, want=None)   # the next tifish.init starts afresh
