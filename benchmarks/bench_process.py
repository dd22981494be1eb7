"""Benchmark of ``usdwear process`` on the stairwell sample: cold, warm, one story changed.

    python benchmarks/bench_process.py [--resolution 1024] [--rays 64] [--stage PATH]
    python benchmarks/bench_process.py --layout 1000 [--jobs 1 2] [--before DIR]

``--layout N`` runs a generated layout of N wear meshes instead (benchmarks/layout_scene.py:
referenced assets, native instances, a PointInstancer; 64^2 unless --resolution, 2 rays
unless --rays) and prints cold / warm / story change for every ``--jobs`` value, plus the
row of a 2-worker Dask LocalCluster when this build's ProcessOptions has a ``dask`` field
(the ``--dask`` mode) and ``distributed`` is installed. ``--before DIR`` runs the same
layout with the package of another checkout (``git worktree add DIR REV``) first, in a
child process, so before and after are measured in one run on one machine.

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


def _timed(stage: Path, options: ProcessOptions):
    started = time.perf_counter()
    result = process(stage, options)
    if result.errors:
        raise SystemExit(f"{stage}: {result.errors[0]}")
    return time.perf_counter() - started, result


def _layout_rows(args, label: str) -> list[str]:
    """cold / warm / story change of a fresh layout for each --jobs value (and Dask)."""
    import dataclasses

    from layout_scene import write_layout

    rows = []
    runs = [(f"--jobs {jobs}", {"jobs": jobs}) for jobs in args.jobs]
    if "dask" in {f.name for f in dataclasses.fields(ProcessOptions)}:
        try:
            from distributed import LocalCluster
        except ImportError:
            rows.append(f"{label} 2-worker LocalCluster: not run (pip install usdwear[dask])")
        else:
            runs.append(("2-worker LocalCluster", {"dask": LocalCluster}))
    else:
        rows.append(f"{label} 2-worker LocalCluster: not run (no ProcessOptions.dask here)")
    for name, extra in runs:
        with tempfile.TemporaryDirectory() as tmp:
            stage = write_layout(Path(tmp), args.layout, resolution=args.resolution)
            cluster = None
            if extra.get("dask") is not None:  # the lead's hook: a cluster per row
                cluster = extra["dask"](n_workers=2, threads_per_worker=1, processes=True)
                extra = {"dask": cluster.scheduler_address}
            try:
                options = ProcessOptions(ao_rays=args.rays, **extra)
                t_cold, cold = _timed(stage, options)
                t_warm, warm = _timed(stage, options)
                story, affected = _change_one_story(stage)
                t_changed, changed = _timed(stage, options)
            finally:
                if cluster is not None:
                    cluster.close()
        rows.append(
            f"{label} {name:22s} meshes {cold.meshes}  cold {t_cold:8.2f} s  "
            f"warm {t_warm:6.2f} s ({warm.textures_written} written)  "
            f"story change {t_changed:6.2f} s ({changed.textures_written} written, "
            f"{affected} meshes: {story})"
        )
    return rows


def _layout_main(args) -> int:
    rows = []
    if args.before is not None:
        import os
        import subprocess
        import sys

        command = [sys.executable, __file__, "--layout", str(args.layout), "--quiet-machine"]
        command += ["--resolution", str(args.resolution), "--rays", str(args.rays)]
        command += ["--jobs", *map(str, args.jobs), "--label", "before"]
        env = dict(os.environ, PYTHONPATH=str(Path(args.before).resolve()))
        done = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
        rows += done.stdout.splitlines()
    rows += _layout_rows(args, args.label)
    if not args.quiet_machine:
        print(f"machine: {describe()}")
        print(f"layout of {args.layout} wear meshes, {args.resolution}^2, {args.rays} rays")
    print("\n".join(rows))
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage", type=Path, default=DEFAULT_STAGE)
    parser.add_argument("--resolution", type=int, default=None)
    parser.add_argument("--rays", type=int, default=None)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1])
    parser.add_argument("--layout", type=int, default=None, help="wear meshes of a layout")
    parser.add_argument("--before", type=Path, default=None, help="checkout to compare with")
    parser.add_argument("--label", default="after", help=argparse.SUPPRESS)
    parser.add_argument("--quiet-machine", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.layout is not None:
        args.resolution = args.resolution or 64
        args.rays = args.rays or 2
        return _layout_main(args)
    args.resolution = args.resolution or 1024
    args.rays = args.rays or 64
    args.jobs = args.jobs[0]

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
