"""The grid AO (:mod:`usdwear.bake.ao_grid`) against the full bake of the same mesh.

    python benchmarks/ao_grid_check.py [--prim /Stairwell/Flight_1/Stairs] [--resolution 4096]
        [--rays 64] [--out DIR]

Bakes the mesh's AO twice in one run, every texel traced (step 1) and on the grid the texel
size gives, from the same direction sets, and prints: seconds and rays of each, the share of
samples the grid traced, and the grid's error against the full bake over the covered texels
(RMSE, 99th and 99.9th percentile, max; the full bake is itself a 64-ray estimate, so its
noise, ~0.03-0.06 where half-occluded, is in these figures). ``--reference-rays R`` adds a
full bake at R rays as the truth both are measured against. ``--out`` writes the maps and
the difference (x10) as PNGs to look at, and a crop around the texel with the largest error.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from machine import describe

REPO = Path(__file__).resolve().parents[1]
STAIRWELL = REPO / "sample_stages" / "stairwell" / "stairwell.usda"


def load(prim_path: str, stage_path: Path):
    from pxr import Usd

    from usdwear.usd.geometry import extract_mesh, scene_meshes

    stage = Usd.Stage.Open(str(stage_path))
    geometry = extract_mesh(stage.GetPrimAtPath(prim_path))
    return geometry, scene_meshes(stage, exclude=[geometry.prim_path])


def bake_ao(geometry, corners, resolved, step: int, rays: int):
    from usdwear.bake.baker import bake_resolved

    timings: dict = {}
    settings = dataclasses.replace(resolved, ao_step=step, ao_rays=rays)
    maps = bake_resolved(geometry, corners, settings, timings=timings)
    return np.asarray(maps.ao, np.float32), np.asarray(maps.coverage), timings


def errors(values: np.ndarray, truth: np.ndarray) -> str:
    diff = np.abs(values.astype(np.float64) - truth)
    rmse = float(np.sqrt(np.mean(diff**2)))
    p99, p999 = np.percentile(diff, [99, 99.9])
    return f"RMSE {rmse:.4f}, p99 {p99:.4f}, p99.9 {p999:.4f}, max {diff.max():.4f}"


def save(out: Path, name: str, image: np.ndarray) -> None:
    import OpenImageIO as oiio

    pixels = np.clip(image, 0.0, 1.0)
    oiio.ImageBuf(np.ascontiguousarray(pixels, np.float32)).write(str(out / f"{name}.png"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage", type=Path, default=STAIRWELL)
    parser.add_argument("--prim", default="/Stairwell/Flight_1/Stairs")
    parser.add_argument("--resolution", type=int, default=4096)
    parser.add_argument("--rays", type=int, default=64)
    parser.add_argument("--reference-rays", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    sys.path.insert(0, str(REPO))
    from usdwear.bake import BakeSettings, occluder_triangles, resolve_settings

    print(describe())
    geometry, occluders = load(args.prim, args.stage)
    resolved = resolve_settings(geometry, BakeSettings(resolution=args.resolution))
    corners = occluder_triangles(geometry, occluders, resolved.ao_distance + resolved.offset)
    print(
        f"{args.prim} at {args.resolution}^2, {args.rays} rays, grid step {resolved.ao_step} "
        f"(texel {resolved.ao_step and 1000 * geometry.meters_per_unit:.3g} mm/unit)"
    )
    results = {}
    for label, step in (("full", 1), ("grid", resolved.ao_step)):
        started = time.perf_counter()
        ao, covered, timings = bake_ao(geometry, corners, resolved, step, args.rays)
        seconds = time.perf_counter() - started
        results[label] = ao
        print(
            f"{label:5s}: AO {timings['ao']:.2f} s (bake {seconds:.2f} s), traced "
            f"{timings['ao_traced']:,} of {timings['samples']:,} samples "
            f"({100 * timings['ao_traced'] / timings['samples']:.1f} %)"
        )
    full, grid = results["full"][covered], results["grid"][covered]
    print(f"grid against full ({args.rays} rays): {errors(grid, full)}")
    if args.reference_rays:
        started = time.perf_counter()
        truth, _, _ = bake_ao(geometry, corners, resolved, 1, args.reference_rays)
        print(f"reference: {args.reference_rays} rays, {time.perf_counter() - started:.1f} s")
        truth = truth[covered].astype(np.float64)
        print(f"full against reference: {errors(full, truth)}")
        print(f"grid against reference: {errors(grid, truth)}")
    if args.out:
        args.out.mkdir(parents=True, exist_ok=True)
        save(args.out, "ao_full", results["full"])
        save(args.out, "ao_grid", results["grid"])
        diff = np.abs(results["grid"] - results["full"]) * 10.0
        save(args.out, "ao_diff_x10", diff)
        r, c = np.unravel_index(int(np.argmax(np.where(covered, diff, 0))), diff.shape)
        window = (slice(max(0, r - 128), r + 128), slice(max(0, c - 128), c + 128))
        crop = np.concatenate(
            [results["full"][window], results["grid"][window], np.clip(diff[window], 0, 1)], axis=1
        )
        save(args.out, "ao_worst_crop", crop)
        print(f"pictures in {args.out} (worst texel at row {r}, column {c})")


if __name__ == "__main__":
    main()
