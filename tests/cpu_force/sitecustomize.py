"""Force library CPU paths in a child Python (on ``PYTHONPATH`` only where a test or
``benchmarks/cpu_paths.py`` puts it: never imported by usdwear).

``USDWEAR_FORCE_EMBREE`` : an embree device config (``"isa=avx2"``, ``"isa=sse4.2"``...).
embreex creates its device with ``rtcNewDevice(NULL)`` and offers no config, so every
``EmbreeScene()`` made without a device gets one whose device handle was swapped, through
ctypes, for ``rtcNewDevice(config)`` from the same loaded libembree4. numpy and OpenBLAS need
nothing here: ``NPY_DISABLE_CPU_FEATURES`` and ``OPENBLAS_CORETYPE`` are their own variables.
"""

from __future__ import annotations

import os


def _force_embree(config: str) -> None:
    import ctypes
    import glob

    import embreex
    import embreex.mesh_construction  # noqa: F401  (checks EmbreeScene's type on import: first)
    from embreex import rtcore, rtcore_scene

    libs = os.path.join(os.path.dirname(os.path.dirname(embreex.__file__)), "embreex.libs")
    found = sorted(glob.glob(os.path.join(libs, "libembree4*.so*")))
    library = ctypes.CDLL(found[0] if found else "libembree4.so.4")
    library.rtcNewDevice.restype = ctypes.c_void_p
    library.rtcNewDevice.argtypes = [ctypes.c_char_p]
    library.rtcReleaseDevice.argtypes = [ctypes.c_void_p]
    # EmbreeDevice is a PyObject header followed by its RTCDevice pointer (no vtable)
    if rtcore.EmbreeDevice.__basicsize__ != 2 * ctypes.sizeof(ctypes.c_void_p) + 8:
        raise RuntimeError("embreex.rtcore.EmbreeDevice layout changed: cannot force the ISA")
    offset = rtcore.EmbreeDevice.__basicsize__ - ctypes.sizeof(ctypes.c_void_p)
    original = rtcore_scene.EmbreeScene

    def scene(device=None, robust=True):
        if device is None:
            device = rtcore.EmbreeDevice()
            forced = library.rtcNewDevice(config.encode())
            if not forced:
                raise RuntimeError(f"embree refused the device config {config!r}")
            slot = ctypes.c_void_p.from_address(id(device) + offset)
            library.rtcReleaseDevice(slot.value)
            slot.value = forced
        return original(device, robust)

    rtcore_scene.EmbreeScene = scene


if os.environ.get("USDWEAR_FORCE_EMBREE"):
    _force_embree(os.environ["USDWEAR_FORCE_EMBREE"])
