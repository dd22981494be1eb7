"""Benchmark: a story change on the artist's own finish (``wear:finish = bound``) vs on paint.

    python benchmarks/bench_bound.py [--resolution 1024] [--rays 16] [--repeats 3]

Works on two copies of the step stool sample (sample_stages/step_stool) in a temp folder: the
stage as bundled (both stools ``wear:finish = bound``: the artist's UsdPreviewSurface textures
and the ``.mtlx`` look) and the same stage with ``wear:finish = paint`` on both. Each copy is
processed cold, then one story's usageScale is raised on one stool ``--repeats`` times (the
bake, the patterns and the read of the artist's material come from their caches), timing each
story change. Prints the median story change of each finish and their ratio (issue 13's
target: bound within 1.3x of paint), both measured in this one run, interleaved.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from machine import describe
from pxr import Usd

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.pipeline import ProcessOptions, process

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "sample_stages" / "step_stool"
STAGE = "step_stool.usda"
ROOT = "/Workshop/StoolRed"
STORY = "oneYear"


def _copy(work: Path, finish: str) -> Path:
    folder = work / finish
    shutil.copytree(SAMPLE, folder, ignore=shutil.ignore_patterns("*_wear", "*.wear.usda"))
    stage = Usd.Stage.Open(str(folder / STAGE))
    for root in ("/Workshop/StoolRed", "/Workshop/StoolTeal"):
        stage.GetPrimAtPath(root).GetAttribute("wear:finish").Set(finish)
    stage.GetRootLayer().Save()
    return folder / STAGE


def _change_story(path: Path, step: int) -> None:
    stage = Usd.Stage.Open(str(path))
    attribute = stage.GetPrimAtPath(ROOT).GetAttribute(f"wear:story:{STORY}:usageScale")
    attribute.Set(0.45 + 0.05 * step)
    stage.GetRootLayer().Save()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=1024)
    parser.add_argument("--rays", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    options = ProcessOptions(resolution=args.resolution, ao_rays=args.rays)
    changes: dict[str, list[float]] = {"bound": [], "paint": []}
    cold: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        stages = {finish: _copy(Path(tmp), finish) for finish in changes}
        for finish, path in stages.items():
            t0 = time.perf_counter()
            result = process(path, options)
            cold[finish] = time.perf_counter() - t0
            if result.errors:
                raise SystemExit(f"{finish}: {result.errors}")
        for step in range(1, args.repeats + 1):
            for finish, path in stages.items():  # interleaved: the same load for both
                _change_story(path, step)
                t0 = time.perf_counter()
                result = process(path, options)
                changes[finish].append(time.perf_counter() - t0)
                assert result.textures_written and not result.errors, result.errors
    print(f"machine: {describe()}")
    print(f"stage: sample_stages/step_stool  resolution {args.resolution}  rays {args.rays}")
    for finish in changes:
        times = ", ".join(f"{t:.2f}" for t in changes[finish])
        median = statistics.median(changes[finish])
        print(f"{finish:5s}  cold {cold[finish]:7.2f} s  story change median {median:6.2f} s"
              f"  ({times})")  # fmt: skip
    ratio = statistics.median(changes["bound"]) / statistics.median(changes["paint"])
    print(f"bound / paint story change: {ratio:.2f}x (target <= 1.3x)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
