"""Benchmark of ``usdwear process`` on the stairwell sample: cold, warm, one story changed.

    python benchmarks/bench_process.py [--resolution 1024] [--rays 64] [--stage PATH]

Works on a copy of the sample in a temp folder (the repo is never touched) and prints:
- cold: empty bake cache, every texture derived;
- warm: nothing changed (target: well under a tenth of cold);
- story change: one story's usageScale raised on a flight (bakes from the cache; target ~1 s
  per mesh);
- usage map repainted: one mesh's painted map brightened in a band (every story that reads it
  re-derived; bakes and patterns from the cache).
"""

from __future__ import annotations

import argparse
import resource
import shutil
import tempfile
import time
from pathlib import Path

from machine import describe

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.pipeline import ProcessOptions, process
from usdwear.usd.stage_io import open_stage

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STAGE = REPO / "sample_stages" / "stairwell" / "stairwell.usda"


def _change_one_story(stage_path: Path) -> tuple[str, int]:
    """Layout's story change: raise one prim's usageScale in one story (the last one authored).

    Returns ``(description, meshes affected)``; saved into the copy's root layer.
    """
    from pxr import Usd

    from usdwear.schema import settings

    stage = open_stage(stage_path)
    authored = [
        attr
        for prim in stage.Traverse()
        for attr in prim.GetAttributes()
        if attr.GetName().endswith(":usageScale") and attr.HasAuthoredValue()
    ]
    if not authored:
        raise SystemExit("no usageScale authored: nothing to change")
    attr = authored[-1]
    attr.Set(min(4.0, attr.Get() + 0.2))
    stage.GetRootLayer().Save()
    prim = attr.GetPrim()
    affected = [m for m in settings.wear_meshes(prim)] if prim.IsA(Usd.Typed) else []
    story = attr.GetName().split(":")[2]
    return f"{prim.GetPath()} {story} usageScale +0.2", max(len(affected), 1)


def _repaint_one_usage_map(stage_path: Path) -> tuple[str, int]:
    """An artist's repaint: brighten a horizontal band of the first authored usage map.

    Returns ``(description, (mesh, story) pairs that read it)``.
    """
    import numpy as np
    import OpenImageIO as oiio

    from usdwear.schema import settings

    stage = open_stage(stage_path)
    for prim in stage.Traverse():
        attr = prim.GetAttribute("wear:usageMap")
        if attr and attr.HasAuthoredValue():
            break
    else:
        raise SystemExit("no wear:usageMap authored: nothing to repaint")
    path = attr.Get().resolvedPath
    image = oiio.ImageBuf(path)
    pixels = image.get_pixels(oiio.FLOAT)
    rows = pixels.shape[0]
    pixels[rows // 3 : rows // 2] = np.clip(pixels[rows // 3 : rows // 2] + 0.25, 0.0, 1.0)
    spec = image.spec()
    out = oiio.ImageBuf(oiio.ImageSpec(spec.width, spec.height, spec.nchannels, spec.format))
    out.set_pixels(oiio.ROI(), pixels)
    if not out.write(path):
        raise SystemExit(f"{path}: {out.geterror()}")
    # the default map: every story without its own map reads it (the samples author none)
    pairs = len(settings.wear_meshes(prim)) * len(settings.stories(settings.wear_root_of(prim)))
    return f"{Path(path).name} of {prim.GetPath()} brightened", pairs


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

        story, affected = _change_one_story(stage)
        t0 = time.perf_counter()
        changed = process(stage, options)
        t_changed = time.perf_counter() - t0

        repaint, pairs = _repaint_one_usage_map(stage)
        t0 = time.perf_counter()
        repainted = process(stage, options)
        t_repaint = time.perf_counter() - t0

    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"machine: {describe()}")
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
    print(
        f"usage repaint {t_repaint:8.2f} s  {repaint}: textures written "
        f"{repainted.textures_written}, bakes cached {repainted.bakes_cached}, "
        f"{t_repaint / max(pairs, 1):.2f} s per (mesh, story) ({pairs})"
    )
    print(f"peak RSS      {peak_mb:8.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
