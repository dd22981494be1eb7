"""Peak memory of ``usdwear process`` on one 4096^2 mesh (DESIGN: under 2 GB).

Run: ``python benchmarks/bench_memory.py [--resolution 4096] [--rays 8]``. Copies the test cube
sample stage to a temporary folder, runs ``python -m usdwear process`` on it in a fresh child
process (bake, patterns, one texture set per story, overlay) and prints the child's peak
resident set size (``ru_maxrss``) and its wall seconds. Fewer rays only shorten the AO bake;
every map and pattern still has the full resolution.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import describe

SAMPLE = Path(__file__).resolve().parents[1] / "sample_stages" / "test_cube"


def run(resolution: int, rays: int) -> tuple[float, float]:
    """``(peak RSS in GB, seconds)`` of one process run in a child."""
    with tempfile.TemporaryDirectory() as folder:
        stage_folder = Path(folder) / "test_cube"
        shutil.copytree(SAMPLE, stage_folder)
        command = [
            sys.executable,
            "-m",
            "usdwear",
            "process",
            str(stage_folder / "test_cube.usda"),
            "--resolution",
            str(resolution),
            "--rays",
            str(rays),
        ]
        env = dict(os.environ, USDWEAR_CACHE=str(Path(folder) / "cache"))
        start = time.perf_counter()
        subprocess.run(command, check=True, env=env, stdout=subprocess.DEVNULL)
        seconds = time.perf_counter() - start
    # the only child this process waited for: its peak RSS (KiB on Linux)
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return peak_kib / 1024**2, seconds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=4096)
    parser.add_argument("--rays", type=int, default=8)
    args = parser.parse_args(argv)
    print(describe())
    peak_gb, seconds = run(args.resolution, args.rays)
    print(
        f"process test_cube {args.resolution}^2, {args.rays} rays: "
        f"peak RSS {peak_gb:.2f} GB, {seconds:.1f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
