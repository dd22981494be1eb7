"""What every benchmark prints about the machine it ran on (RESULTS.md needs it)."""

from __future__ import annotations

import os
import platform
import subprocess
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


def run_child(command: list[str], env: dict, cwd: Path | None = None, allowed=(0,)) -> dict:
    """Run ``command`` in a fresh process: its wall and CPU seconds (user + sys, every thread,
    from ``wait4``), peak RSS (bytes), exit code and output (stdout and stderr together).
    Exits naming the command when its exit code is not in ``allowed``."""
    started = time.perf_counter()
    child = subprocess.Popen(
        command, env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    output = child.stdout.read()
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - started
    child.returncode = code = os.waitstatus_to_exitcode(status)
    if code not in allowed:
        raise SystemExit(f"{' '.join(command)} failed ({code}):\n{output[-3000:]}")
    return {
        "wall": wall,
        "cpu": usage.ru_utime + usage.ru_stime,
        "peak": usage.ru_maxrss * 1024,
        "code": code,
        "output": output,
    }
