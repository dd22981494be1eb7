"""Benchmark of the story-change loop: masks + layering of one 1024^2 mesh for one story.

Run: ``python benchmarks/bench_wear.py [--resolution 1024] [--repeat 3]``. Uses analytic stair
maps (tests/wear_maps.py), so it needs no baker. Prints seconds per phase (patterns with 1 and with
``--workers`` noise threads, default :data:`usdwear.kernels.noise.DEFAULT_WORKERS`, wall and
CPU); the story phases
(usage remap, masks, layer) are the < 1 s target, the pattern phase runs once per mesh and seed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from wear_maps import stair_maps  # noqa: E402

from usdwear.kernels import noise  # noqa: E402
from usdwear.wear.parameters import WearParameters  # noqa: E402
from usdwear.wear.stack import (
    compute_masks,  # noqa: E402
    layer,  # noqa: E402
    precompute_patterns,  # noqa: E402
)
from usdwear.wear.usage import remap_usage  # noqa: E402


def timed(fn, repeat):
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def timed_cpu(fn, repeat):
    """Best wall seconds and the CPU seconds (all threads) of that run."""
    best = (float("inf"), 0.0)
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - start, time.process_time() - cpu))
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=1024)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--workers", type=int, default=noise.DEFAULT_WORKERS)
    args = parser.parse_args(argv)
    n = args.resolution
    maps = stair_maps(n)
    params = WearParameters(under_material="cement", stairs=True, seed=1)
    painted = np.tile(np.linspace(0, 1, n, dtype=np.float32)[None, :], (n, 1))

    t_noise, _ = timed(lambda: noise.fbm(maps.position, scale=0.25, seed=0, octaves=4), args.repeat)
    pattern_times = {}
    for workers in sorted({1, args.workers}):
        pattern_times[workers] = timed_cpu(
            lambda w=workers: precompute_patterns(maps, params, workers=w), args.repeat
        )
    patterns = precompute_patterns(maps, params, workers=args.workers)
    t_usage, usage = timed(
        lambda: remap_usage(painted, min_usage=0.1, max_usage=0.9, usage_scale=0.8), args.repeat
    )
    t_masks, masks = timed(
        lambda: compute_masks(maps, usage, params, patterns=patterns, workers=args.workers),
        args.repeat,
    )
    t_layer, _ = timed(lambda: layer(maps, masks, params, patterns=patterns), args.repeat)
    story = t_usage + t_masks + t_layer
    print(f"resolution {n}^2, best of {args.repeat}")
    print(f"fbm 4 octaves (1 call)        {t_noise:7.3f} s")
    for workers, (wall, cpu) in pattern_times.items():
        label = f"patterns, {workers} noise thread{'s' if workers > 1 else ''}"
        print(f"{label:30s}{wall:7.3f} s  (cpu {cpu:.3f} s)")
    print(f"usage remap                   {t_usage:7.3f} s")
    print(f"masks                         {t_masks:7.3f} s")
    print(f"layer                         {t_layer:7.3f} s")
    print(f"story change total            {story:7.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
