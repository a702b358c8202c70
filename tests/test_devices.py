"""The ctypes device probes against a second reader: `vulkaninfo --summary` (vulkan-tools)."""
import re
import shutil
import subprocess

import pytest

from tifish import devices


def _vulkaninfo() -> list[tuple[str, str]]:
    """(deviceName, kind) per device, as vulkaninfo prints them."""
    out = subprocess.run(["vulkaninfo", "--summary"], capture_output=True, text=True, timeout=120).stdout
    types = re.findall(r"deviceType\s*=\s*PHYSICAL_DEVICE_TYPE_(\w+)", out)
    names = re.findall(r"deviceName\s*=\s*(.+)", out)
    words = {"INTEGRATED_GPU": "integrated GPU", "DISCRETE_GPU": "discrete GPU",
             "VIRTUAL_GPU": "virtual GPU", "CPU": "CPU", "OTHER": "other"}
    return [(name.strip(), words[kind]) for name, kind in zip(names, types)]


@pytest.mark.skipif(shutil.which("vulkaninfo") is None, reason="vulkaninfo (vulkan-tools) not installed")
def test_vulkan_probe_lists_what_vulkaninfo_lists():
    expected = _vulkaninfo()
    if not expected:
        pytest.skip("the Vulkan loader lists no device here")
    assert sorted((d.name, d.kind) for d in devices.vulkan_devices()) == sorted(expected)


def test_best_prefers_hardware_and_software_is_no_gpu():
    soft = devices.Device("vulkan", "llvmpipe", "CPU")
    igpu = devices.Device("vulkan", "Intel UHD", "integrated GPU")
    dgpu = devices.Device("vulkan", "Radeon", "discrete GPU")
    assert devices.best([soft, igpu, dgpu]) is dgpu and devices.best([soft, igpu]) is igpu
    assert devices.best([soft]) is soft and not soft.is_hardware_gpu and igpu.is_hardware_gpu
    assert devices.best([]) is None
