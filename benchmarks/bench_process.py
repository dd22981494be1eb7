"""Benchmark of ``usdwear process`` on the stairwell sample: cold, warm, one story changed.

    python benchmarks/bench_process.py [--resolution 1024] [--rays 64] [--stage PATH]

Works on a copy of the sample in a temp folder (the repo is never touched) and prints:
- cold: empty bake cache, every texture derived;
- warm: nothing changed (target: well under a tenth of cold);
- story change: one story's usage map edited (bakes from the cache; target ~1 s per mesh).
"""

from __future__ import annotations

import argparse
import platform
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear import textures
from usdwear.pipeline import ProcessOptions, collect, process
from usdwear.usd.stage_io import open_stage

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STAGE = REPO / "sample_stages" / "stairwell" / "stairwell.usda"


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _edit_one_story_map(stage_path: Path, options: ProcessOptions) -> tuple[str, int]:
    """Rewrite the usage map of the first story that has its own; returns (story, meshes)."""
    roots = collect(open_stage(stage_path), options)
    for root in roots:
        for story in root.stories:
            users = [t for t in root.meshes if t.stories[story].usage_map]
            own = {t.stories[story].usage_map for t in users}
            if len(own) == 1:
                path = own.pop()
                image = textures.read_image(path)[..., 0]
                edited = np.clip(np.roll(image, image.shape[1] // 7, axis=1) * 0.9, 0, 1)
                textures.write_texture(Path(path), edited, kind="data", bit_depth=8)
                affected = [t for t in roots[0].meshes if t.stories[story].usage_map == path]
                return story, len(affected)
    raise SystemExit("no story with its own usage map to edit")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage", type=Path, default=DEFAULT_STAGE)
    parser.add_argument("--resolution", type=int, default=1024)
    parser.add_argument("--rays", type=int, default=64)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp) / args.stage.parent.name
        shutil.copytree(
            args.stage.parent, work, ignore=shutil.ignore_patterns("*_wear", "*.wear.usda")
        )
        stage = work / args.stage.name
        options = ProcessOptions(resolution=args.resolution, ao_rays=args.rays, jobs=args.jobs)

        t0 = time.perf_counter()
        cold = process(stage, options)
        t_cold = time.perf_counter() - t0

        t0 = time.perf_counter()
        warm = process(stage, options)
        t_warm = time.perf_counter() - t0

        story, affected = _edit_one_story_map(stage, options)
        t0 = time.perf_counter()
        changed = process(stage, options)
        t_changed = time.perf_counter() - t0

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"machine: {platform.node()} | {_cpu_model()} | {__import__('os').cpu_count()} cores")
    print(f"date: {time.strftime('%Y-%m-%d')}  python {sys.version.split()[0]}")
    print(
        f"stage: {args.stage.relative_to(REPO) if args.stage.is_relative_to(REPO) else args.stage}"
        f"  resolution {args.resolution}  rays {args.rays}  jobs {args.jobs}"
    )
    print(f"meshes {cold.meshes}  stories {cold.stories}")
    print(
        f"cold          {t_cold:8.2f} s  textures written {cold.textures_written}"
        f"  bakes computed {cold.bakes_computed}"
    )
    print(
        f"warm          {t_warm:8.2f} s  textures written {warm.textures_written}"
        f"  ({t_warm / t_cold:.3f} of cold)"
    )
    print(
        f"story change  {t_changed:8.2f} s  story {story}: textures written "
        f"{changed.textures_written}, bakes cached {changed.bakes_cached}, "
        f"{t_changed / max(affected, 1):.2f} s per affected mesh ({affected} meshes)"
    )
    print(f"peak RSS      {peak_mb:8.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
