"""Benchmark ``usdwear traffic`` on the stairwell sample (16 routes, 5 walked meshes).

Runs on a copy of ``sample_stages/stairwell`` with a ``bench`` story whose routes author no
walker count, so ``--walkers-per-day`` sets every route's walkers. Prints seconds (wall, and
the CPU time of all threads) for the whole simulation (routes, walkers, contacts, texel
lookups, splat) and for writing and authoring the maps, per case: walkers in total (spread
over the routes) or per route, and the map resolution (the sample's 512, or each mesh's wear
resolution).

Usage: python benchmarks/bench_traffic.py [--walkers 10000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from machine import describe
from pxr import Usd

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.threads import available_cores
from usdwear.traffic.author import write_and_author
from usdwear.traffic.simulate import TrafficOptions, simulate_traffic

SAMPLE = Path(__file__).resolve().parents[1] / "sample_stages" / "stairwell"
WALKED = ["/Stairwell/Floor"] + [f"/Stairwell/Flight_{k}/Stairs" for k in range(1, 5)]


def bench_copy(folder: Path) -> Path:
    shutil.copytree(SAMPLE, folder / "stairwell")
    path = folder / "stairwell" / "stairwell.usda"
    stage = Usd.Stage.Open(str(path))
    stage.GetDefaultPrim().ApplyAPI("WearStoryAPI", "bench")
    stage.GetRootLayer().Save()
    return path


def run_case(path: Path, walkers_per_route: float, resolution, repeat: int) -> dict:
    best = {}
    for _ in range(repeat):
        stage = Usd.Stage.Open(str(path))
        options = TrafficOptions(
            story="bench",
            paths=["/Stairwell/Routes"],
            walkers_per_day=walkers_per_route,
            days=1,
            seed=1,
            resolution=resolution,
            only=WALKED,
        )
        start, cpu = time.perf_counter(), time.process_time()
        result = simulate_traffic(stage, options)
        simulated = time.perf_counter() - start
        simulated_cpu = time.process_time() - cpu
        write_and_author(stage, result, path.with_name("bench_out.usda"))
        written = time.perf_counter() - start - simulated
        timings = (("simulate", simulated), ("cpu", simulated_cpu), ("write", written))
        for key, value in timings:
            best[key] = min(best.get(key, float("inf")), value)
        best["walkers"] = result.simulated_walkers
        best["footsteps"] = result.footsteps
        best["routes"] = len(result.routes)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walkers", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(describe(), f"cores for rays {available_cores()}")
    with tempfile.TemporaryDirectory() as tmp:
        path = bench_copy(Path(tmp))
        routes = 16
        cases = [
            (f"{args.walkers} walkers in total, 512^2", args.walkers / routes, 512),
            (f"{args.walkers} walkers on every route, 512^2", args.walkers, 512),
            (f"{args.walkers} walkers in total, 1024^2", args.walkers / routes, 1024),
            (f"{args.walkers} walkers in total, wear resolution", args.walkers / routes, None),
        ]
        for name, per_route, resolution in cases:
            best = run_case(path, per_route, resolution, args.repeat)
            print(
                f"{name:48s} simulate {best['simulate']:6.2f} s (cpu {best['cpu']:5.2f} s)  "
                f"write {best['write']:5.2f} s  "
                f"({best['walkers']:,} walkers simulated on {best['routes']} routes, "
                f"{best['footsteps']:,} footsteps)"
            )


if __name__ == "__main__":
    main()
