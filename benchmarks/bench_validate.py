"""Benchmark ``usdwear validate`` on a generated stage with a few thousand small wear meshes.

Prints seconds for: opening the stage, the usdwear rules alone, and the full run (usdwear
rules + every built-in validator) over the stage as opened and every wearStory variant.
Usage: python benchmarks/bench_validate.py [--meshes 3000] [--stories 2] [--distinct-uvs]

Every mesh has the same UVs (as copies of one asset do) unless ``--distinct-uvs``, which
shrinks each mesh's UVs by its own tiny factor, so no two share a UV layout (validate
rasterises each distinct layout once).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.files.textures import write_texture


def build_stage(folder: Path, meshes: int, stories: int, distinct_uvs: bool = False) -> Path:
    """A Z-up stage: one wear root, ``meshes`` 2x2-quad grids in rows, one usage map."""
    write_texture(folder / "usage.png", np.full((64, 64), 0.5, np.float32), kind="data")
    names = [f"s{k}" for k in range(stories)]
    schemas = ", ".join(['"WearAPI"', *(f'"WearStoryAPI:{n}"' for n in names)])
    # a 2x2 grid of quads: 9 points, 4 faces, faceVarying UVs in non-overlapping cells
    points = [(x, y, 0) for y in range(3) for x in range(3)]
    faces = [(0, 1, 4, 3), (1, 2, 5, 4), (3, 4, 7, 6), (4, 5, 8, 7)]
    indices = [i for face in faces for i in face]
    uvs = [(points[i][0] / 2.0, points[i][1] / 2.0) for i in indices]
    mesh_body = (
        f"        int[] faceVertexCounts = [{', '.join('4' * 1 for _ in faces)}]\n"
        f"        int[] faceVertexIndices = [{', '.join(map(str, indices))}]\n"
        "        point3f[] points = [{points}]\n"
        f"        texCoord2f[] primvars:st = [{', '.join(f'({u}, {v})' for u, v in uvs)}] (\n"
        '            interpolation = "faceVarying"\n        )\n'
    )
    lines = [
        "#usda 1.0",
        '(\n    defaultPrim = "Set"\n    metersPerUnit = 1\n    upAxis = "Z"\n)',
        f'def Xform "Set" (\n    prepend apiSchemas = [{schemas}]\n)\n{{',
        "    asset wear:usageMap = @./usage.png@",
    ]
    for index in range(meshes):
        offset = np.array([3 * (index % 100), 3 * (index // 100), 0])
        moved = ", ".join(f"({x + offset[0]}, {y + offset[1]}, {z})" for x, y, z in points)
        lines.append(f'    def Mesh "M{index}"\n    {{')
        body = mesh_body.replace("{points}", moved)
        if distinct_uvs:
            shrink = 1 - 1e-2 * (index + 1) / meshes
            shrunk = ", ".join(f"({u * shrink:.7f}, {v * shrink:.7f})" for u, v in uvs)
            body = body.replace(", ".join(f"({u}, {v})" for u, v in uvs), shrunk)
        lines.append(body + "    }")
    lines.append("}")
    path = folder / "bench.usda"
    path.write_text("\n".join(lines) + "\n")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", type=int, default=3000)
    parser.add_argument("--stories", type=int, default=2)
    parser.add_argument("--distinct-uvs", action="store_true")
    args = parser.parse_args()
    from usdwear.usd.stage_io import open_stage
    from usdwear.validate import validate_file, validate_stage

    with tempfile.TemporaryDirectory() as tmp:
        path = build_stage(Path(tmp), args.meshes, args.stories, args.distinct_uvs)
        start = time.perf_counter()
        stage = open_stage(path)
        opened = time.perf_counter() - start
        start = time.perf_counter()
        ours = validate_stage(stage, builtins=False)
        rules_only = time.perf_counter() - start
        start = time.perf_counter()
        report = validate_file(path)
        full = time.perf_counter() - start
    print(
        f"meshes={args.meshes} stories={args.stories} (source stage, no overlay"
        f"{', distinct UVs' if args.distinct_uvs else ''})"
    )
    print(f"open stage           {opened:7.2f} s")
    print(f"usdwear rules only   {rules_only:7.2f} s  ({len(ours)} findings)")
    print(f"full validate        {full:7.2f} s  ({len(report.findings)} findings, incl. open)")


if __name__ == "__main__":
    main()
