"""What every benchmark prints about the machine it ran on (RESULTS.md needs it)."""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def describe() -> str:
    """``nproc 2, AMD EPYC ..., CPython 3.11.7, load 1.2 at start, 2026-12-13``."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return (
        f"nproc {os.cpu_count()}, {cpu_model()}, {platform.python_implementation()} "
        f"{platform.python_version()}, load {load:.1f} at start, {time.strftime('%Y-%m-%d')}"
    )
