"""Which GPUs this machine has, asked of the CUDA driver and the Vulkan loader directly.

`tifish.init(arch="auto")` must never run on a software device: Mesa's Vulkan driver
(llvmpipe/lavapipe, installed on many headless Linux machines) presents the CPU as a Vulkan
device, and Taichi's own Vulkan start accepts it, many times slower than Taichi's x64 backend.
Taichi does not report a device's type, so the probes here ask the same libraries Taichi loads
(``libcuda.so.1``, ``libvulkan.so.1`` with the same ICDs) through ctypes: no extra package (the
`vulkaninfo` tool is not installed with the driver), no subprocess, no text to parse, and no
Taichi warning when a library is missing.
"""
from __future__ import annotations

import ctypes
from dataclasses import dataclass

# VkPhysicalDeviceType (Vulkan 1.0 spec, section 5.1)
VULKAN_DEVICE_TYPES = {0: "other", 1: "integrated GPU", 2: "discrete GPU", 3: "virtual GPU", 4: "CPU"}
HARDWARE_TYPES = ("discrete GPU", "integrated GPU")


@dataclass(frozen=True)
class Device:
    """One device: api "cuda" or "vulkan", its name, and its kind ("discrete GPU", "CPU", ...)."""

    api: str
    name: str
    kind: str

    @property
    def is_hardware_gpu(self) -> bool:
        return self.kind in HARDWARE_TYPES


def cuda_devices() -> list[Device]:
    """CUDA devices the driver sees ([] without a driver or a device). Every CUDA device is a GPU."""
    try:
        lib = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return []
    count = ctypes.c_int(0)
    if lib.cuInit(0) != 0 or lib.cuDeviceGetCount(ctypes.byref(count)) != 0:
        return []
    found = []
    for ordinal in range(count.value):
        dev, name = ctypes.c_int(0), ctypes.create_string_buffer(256)
        if lib.cuDeviceGet(ctypes.byref(dev), ordinal) == 0 and lib.cuDeviceGetName(name, 256, dev) == 0:
            found.append(Device("cuda", name.value.decode(errors="replace"), "discrete GPU"))
    return found


class _InstanceCreateInfo(ctypes.Structure):
    # VkInstanceCreateInfo; no layers, no extensions, no application info
    _fields_ = [("sType", ctypes.c_uint32), ("pNext", ctypes.c_void_p), ("flags", ctypes.c_uint32),
                ("pApplicationInfo", ctypes.c_void_p), ("enabledLayerCount", ctypes.c_uint32),
                ("ppEnabledLayerNames", ctypes.c_void_p), ("enabledExtensionCount", ctypes.c_uint32),
                ("ppEnabledExtensionNames", ctypes.c_void_p)]


# VkPhysicalDeviceProperties begins with apiVersion, driverVersion, vendorID, deviceID (uint32
# each), then deviceType (enum, offset 16) and deviceName (char[256], offset 20); the whole
# struct is 824 bytes on 64-bit Linux, the buffer leaves room.
_PROPERTIES_BYTES = 4096
_TYPE_OFFSET, _NAME_OFFSET, _NAME_BYTES = 16, 20, 256


def vulkan_devices() -> list[Device]:
    """Vulkan physical devices the loader lists ([] without a loader, a driver or a device)."""
    try:
        lib = ctypes.CDLL("libvulkan.so.1")
    except OSError:
        return []
    lib.vkEnumeratePhysicalDevices.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint32),
                                               ctypes.c_void_p]
    lib.vkGetPhysicalDeviceProperties.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    lib.vkDestroyInstance.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    info = _InstanceCreateInfo(sType=1)  # VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO
    instance = ctypes.c_void_p()
    if lib.vkCreateInstance(ctypes.byref(info), None, ctypes.byref(instance)) != 0:
        return []
    try:
        count = ctypes.c_uint32(0)
        if lib.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), None) != 0 or not count.value:
            return []
        handles = (ctypes.c_void_p * count.value)()
        if lib.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), handles) not in (0, 5):
            return []  # 5: VK_INCOMPLETE, still a valid partial list
        found = []
        for handle in handles[:count.value]:
            props = ctypes.create_string_buffer(_PROPERTIES_BYTES)
            lib.vkGetPhysicalDeviceProperties(handle, props)
            kind = int.from_bytes(props.raw[_TYPE_OFFSET:_TYPE_OFFSET + 4], "little")
            name = props.raw[_NAME_OFFSET:_NAME_OFFSET + _NAME_BYTES].split(b"\0", 1)[0]
            found.append(Device("vulkan", name.decode(errors="replace"), VULKAN_DEVICE_TYPES.get(kind, "other")))
        return found
    finally:
        lib.vkDestroyInstance(instance, None)


def best(devices: list[Device]) -> Device | None:
    """The device Taichi's Vulkan start prefers: discrete, then integrated, then the rest."""
    order = ("discrete GPU", "integrated GPU", "virtual GPU", "other", "CPU")
    return min(devices, key=lambda d: order.index(d.kind), default=None)
