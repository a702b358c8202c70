"""CLI plumbing of --arch and --precision into `tifish.init` (validate; bench uses the same)."""
import json
import re
import subprocess
import sys

import pytest


def _tifish(*args):
    return subprocess.run([sys.executable, "-m", "tifish.cli", *args], capture_output=True, text=True,
                          timeout=900, stdin=subprocess.DEVNULL)


def test_validate_runs_on_the_asked_arch_and_precision():
    proc = _tifish("validate", "kinematics", "--arch", "cpu", "--precision", "f32", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert (out["device"]["backend"], out["device"]["precision"]) == ("x64", "f32")
    assert re.fullmatch(r"tifish: CPU x64, \d+ threads?, f32 \(asked for\)\n", proc.stderr), proc.stderr


def test_arch_gpu_without_a_gpu_is_one_line_and_exit_2():
    from tifish import devices

    if devices.cuda_devices() or any(d.is_hardware_gpu for d in devices.vulkan_devices()):
        pytest.skip("this machine has a GPU")
    proc = _tifish("validate", "kinematics", "--arch", "gpu", "--json")
    assert proc.returncode == 2 and proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1 and proc.stderr.startswith("tifish: --arch gpu: no GPU found")
