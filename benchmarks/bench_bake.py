"""Bake benchmark: seconds per map at 1024^2 and 2048^2, AO rays/s against raw embree.

    python benchmarks/bench_bake.py [--resolutions 1024 2048] [--rays 64] [--peak 4096]
                                    [--write-results]

Mesh: the stairwell sample stage if ``sample_stages/stairwell/stairwell.usda`` exists (its
largest mesh, the rest of the stage as occluders), else a procedural stair block of ~34 k
triangles with a wall beside it as the occluder.

The raw embree figure is measured in the same run, on the same ``RayScene``, from the same
origins, with the same number of rays in the same batch sizes: cosine-distributed directions
made beforehand (untimed), so it is the ceiling the AO kernel can reach. ``--peak N`` bakes
once at ``N``^2 in a fresh process and reports its peak resident memory (``ru_maxrss``).
"""

from __future__ import annotations

import argparse
import datetime
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from machine import describe

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import meshes  # noqa: E402

from usdwear.bake import BakeSettings, occluder_triangles, resolve_settings  # noqa: E402
from usdwear.bake.ao import BATCH_RAYS, tangent_frames  # noqa: E402
from usdwear.bake.baker import _scene, bake_resolved  # noqa: E402
from usdwear.bake.lookup import texel_lookup  # noqa: E402
from usdwear.bake.normals import (  # noqa: E402
    geometric_normals,
    interpolate_corners,
    shading_normals,
)

STAIRWELL = REPO / "sample_stages" / "stairwell" / "stairwell.usda"
RESULTS = REPO / "benchmarks" / "RESULTS.md"


def load_stairwell():
    """(geometry, occluders, description) of the stairwell sample stage, or None."""
    if STAIRWELL.exists():
        try:
            from pxr import Usd

            from usdwear.usd.geometry import extract_mesh, scene_meshes
        except ImportError:
            pass
        else:
            stage = Usd.Stage.Open(str(STAIRWELL))
            candidates = []
            for prim in stage.Traverse():
                if prim.GetTypeName() != "Mesh":
                    continue
                try:
                    candidates.append(extract_mesh(prim))
                except Exception as error:  # the benchmark wants any bakeable mesh
                    print(f"skip {prim.GetPath()}: {error}", file=sys.stderr)
            if candidates:
                geometry = max(candidates, key=lambda g: g.triangle_count)
                occluders = scene_meshes(stage, exclude=[geometry.prim_path])
                return geometry, occluders, f"stairwell.usda {geometry.prim_path}"
    return None


def load_procedural():
    """(geometry, occluders, description) of a ~34 k-triangle stair block beside a wall."""
    geometry = meshes.stair_block(20, subdivisions=20, prim_path="/Stairs")
    wall = meshes.translated(
        meshes.box((0.2, 6.0, 4.0), subdivisions=4, prim_path="/Wall"), (2.05, -0.2, 0.0)
    )
    return geometry, [wall], "procedural stair block (20 steps) + wall"


def raw_embree_seconds(scene, origins, normals, rays: int, max_distance: float, seed: int):
    """(wall, CPU) seconds embree alone needs for ``len(origins) * rays`` occlusion rays."""
    rng = np.random.default_rng(seed)
    per_batch = max(1, BATCH_RAYS // rays)
    traced = cpu = 0.0
    for lo in range(0, len(origins), per_batch):
        hi = min(len(origins), lo + per_batch)
        n = normals[lo:hi]
        t, b = tangent_frames(n)
        s1 = rng.random((hi - lo, rays), dtype=np.float32)
        s2 = rng.random((hi - lo, rays), dtype=np.float32) * np.float32(2 * np.pi)
        r = np.sqrt(s1)[..., None]
        d = (r * np.cos(s2)[..., None]) * t[:, None] + (r * np.sin(s2)[..., None]) * b[:, None]
        d += np.sqrt(1 - s1)[..., None] * n[:, None]
        o = np.ascontiguousarray(
            np.broadcast_to(origins[lo:hi, None, :], d.shape).reshape(-1, 3), dtype=np.float32
        )
        d = np.ascontiguousarray(d.reshape(-1, 3), dtype=np.float32)
        start, cpu_start = time.perf_counter(), time.process_time()
        scene.occluded(o, d, max_distance)
        traced += time.perf_counter() - start
        cpu += time.process_time() - cpu_start
    return traced, cpu


def bench_resolution(geometry, occluders, resolution: int, rays: int, repeats: int):
    """Best of ``repeats`` interleaved (bake, raw embree) rounds: the machine is shared, so
    interleaving exposes both measurements to the same load."""
    settings = BakeSettings(resolution=resolution, ao_rays=rays)
    resolved = resolve_settings(geometry, settings)
    corners = occluder_triangles(geometry, occluders, resolved.ao_distance + resolved.offset)
    # the same scene and origins for the raw embree pass
    lookup = texel_lookup(geometry, resolution, dilation=resolved.dilation)
    tri, bary = lookup.sample_triangle, lookup.sample_barycentric
    mesh_corners = geometry.corner_positions()
    normals = shading_normals(geometry.normals, tri, bary).astype(np.float32)
    lift = geometric_normals(mesh_corners, geometry.normals)[tri]
    origins = (interpolate_corners(mesh_corners, tri, bary) + resolved.offset * lift).astype(
        np.float32
    )
    scene = _scene(geometry, corners)
    best, total, raw, raw_cpu = None, np.inf, np.inf, np.inf
    for _ in range(repeats):
        timings = {}
        start = time.perf_counter()
        bake_resolved(geometry, corners, resolved, timings=timings)
        elapsed = time.perf_counter() - start
        if elapsed < total:
            best, total = timings, elapsed
        wall, cpu = raw_embree_seconds(scene, origins, normals, rays, resolved.ao_distance, 1)
        raw, raw_cpu = min(raw, wall), min(raw_cpu, cpu)
    timings = best
    return {
        "resolution": resolution,
        "triangles": geometry.triangle_count,
        "occluder_triangles": len(corners),
        "samples": timings["samples"],
        "rays": timings["rays"],
        "total": total,
        "phases": {k: timings[k] for k in ("lookup", "points", "ao", "curvature", "surface")},
        "ao_rays_per_s": timings["rays"] / timings["ao"],
        "raw_rays_per_s": timings["rays"] / raw,
        "ao_rays_per_cpu_s": timings["rays"] / timings["ao_cpu"],
        "raw_rays_per_cpu_s": timings["rays"] / raw_cpu,
    }


def peak_memory(resolution: int, rays: int) -> dict:
    """Bake once at ``resolution`` in a fresh process; its peak RSS in MiB and seconds."""
    code = (
        f"import resource, sys, time; sys.path.insert(0, {str(REPO / 'benchmarks')!r});"
        "from bench_bake import load_procedural; from usdwear.bake import BakeSettings, bake_mesh;"
        "g, occ, _ = load_procedural(); t = time.perf_counter();"
        f"bake_mesh(g, occluders=occ, settings=BakeSettings(resolution={resolution}, "
        f"ao_rays={rays}));"
        "print(time.perf_counter() - t, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=REPO
    ).stdout.split()
    return {
        "mesh": "the procedural stair block",
        "resolution": resolution,
        "rays": rays,
        "seconds": float(out[0]),
        "peak_mib": float(out[1]) / 1024.0,
    }


def machine() -> str:
    return describe()


def load_mesh():
    """The stairwell stage's largest mesh if available, else the procedural stair block."""
    return load_stairwell() or load_procedural()


def report(rows: list[dict], peak: dict | None, where: str, rays: int) -> str:
    lines = [
        "## bake",
        "",
        f"`python benchmarks/bench_bake.py --write-results`: {rays} AO rays/texel, "
        f"stage-aware (occluders in reach). Machine: {where}; "
        f"{datetime.date.today().isoformat()}.",
        "",
        "| mesh | N | triangles (+occluders) | sampled texels | total s | lookup | points | AO "
        "| curvature "
        "| surface | AO Mrays/s | raw embree Mrays/s | AO / raw | AO / raw per CPU-s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        p = row["phases"]
        lines.append(
            f"| {row['mesh']} | {row['resolution']}^2 "
            f"| {row['triangles']} (+{row['occluder_triangles']}) "
            f"| {row['samples']} | **{row['total']:.2f}** | {p['lookup']:.2f} | {p['points']:.2f} "
            f"| {p['ao']:.2f} | {p['curvature']:.2f} | {p['surface']:.2f} "
            f"| {row['ao_rays_per_s'] / 1e6:.2f} | {row['raw_rays_per_s'] / 1e6:.2f} "
            f"| {row['ao_rays_per_s'] / row['raw_rays_per_s']:.0%} "
            f"| {row['ao_rays_per_cpu_s'] / row['raw_rays_per_cpu_s']:.0%} |"
        )
    if peak:
        lines += [
            "",
            f"Peak memory of one {peak['resolution']}^2 bake of {peak['mesh']} "
            f"({peak['rays']} rays, fresh process, `ru_maxrss`): "
            f"**{peak['peak_mib']:.0f} MiB** in {peak['seconds']:.1f} s.",
        ]
    lines += [
        "",
        "Seconds are wall time for all maps of the mesh (best of interleaved rounds); "
        '"raw embree" traces the same number of rays from the same origins on the same '
        "`RayScene`, in the same batches, with directions made beforehand (untimed). "
        "The per-CPU-second ratio (process CPU time, all threads) is the load-independent "
        "measure of the AO kernel's overhead on a shared machine.",
        "",
    ]
    return "\n".join(lines)


def write_results(section: str) -> None:
    text = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n\n"
    pattern = re.compile(r"^## bake\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    temporary = RESULTS.with_suffix(".md.tmp")
    temporary.write_text(text)
    os.replace(temporary, RESULTS)


def print_row(row: dict) -> None:
    phases = ", ".join(f"{k} {v:.2f}" for k, v in row["phases"].items())
    print(
        f"{row['resolution']}^2: {row['total']:.2f} s ({phases}); "
        f"AO {row['ao_rays_per_s'] / 1e6:.2f} Mrays/s, "
        f"raw embree {row['raw_rays_per_s'] / 1e6:.2f} Mrays/s "
        f"({row['ao_rays_per_s'] / row['raw_rays_per_s']:.0%}; per CPU-second "
        f"{row['ao_rays_per_cpu_s'] / row['raw_rays_per_cpu_s']:.0%})"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolutions", type=int, nargs="+", default=[1024, 2048])
    parser.add_argument("--rays", type=int, default=64)
    parser.add_argument("--repeats", type=int, default=2, help="interleaved rounds, best kept")
    parser.add_argument("--peak", type=int, default=0, help="also measure peak RSS at N^2")
    parser.add_argument("--peak-rays", type=int, default=64)
    parser.add_argument("--write-results", action="store_true")
    parser.add_argument("--mesh", choices=["both", "stairwell", "procedural"], default="both")
    args = parser.parse_args(argv)
    where = machine()
    print(where)
    rows = []
    # the sample stage when it exists (real units and neighbours), and always the
    # procedural block (large enough to load embree like a production mesh)
    candidates = (
        [load_stairwell(), load_procedural()]
        if args.mesh == "both"
        else [load_stairwell() if args.mesh == "stairwell" else load_procedural()]
    )
    for geometry, occluders, description in (c for c in candidates if c is not None):
        print(f"{description}: {geometry.triangle_count} triangles")
        for resolution in args.resolutions:
            row = bench_resolution(geometry, occluders, resolution, args.rays, args.repeats)
            row["mesh"] = description
            rows.append(row)
            print_row(row)
    peak = peak_memory(args.peak, args.peak_rays) if args.peak else None
    if peak:
        print(
            f"{peak['resolution']}^2 peak RSS {peak['peak_mib']:.0f} MiB ({peak['seconds']:.1f} s)"
        )
    if args.write_results:
        write_results(report(rows, peak, where, args.rays))
    return 0


if __name__ == "__main__":
    sys.exit(main())
