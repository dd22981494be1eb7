"""Benchmark many small meshes under one wear root (issue 21, B): seconds per mesh of a cold
``process`` (resolution 16, 2 AO rays: the bake is cheap, what grows with the count shows)
and of authoring the overlay alone, for each N; growth is linear when the per-mesh figure
stays flat.

Usage: python benchmarks/bench_scale.py [--process 100 300 1000 3000] [--author 100 300 1000 3000]
       [--legacy 100 200 300]

``--legacy``: authoring alone with the collections written as before commit 707e489 (one
``Usd.CollectionAPI.Apply`` + ``CreateIncludesRel`` + ``CreateExpansionRuleAttr`` +
``MaterialBindingAPI.Bind`` per mesh), in the same run, for the before/after figures.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdShade

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.files.textures import write_texture
from usdwear.output import author, contract, folder
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.results import StoryResult
from usdwear.pipeline.tasks import MeshTask, RootTask

sys.path.insert(0, str(Path(__file__).parent))
from machine import describe  # noqa: E402

# a unit cube: 8 points, 6 quads (12 triangles), faceVarying UVs in a 3 x 2 atlas
_POINTS = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
_FACES = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]


def _cube_uvs() -> list[tuple[float, float]]:
    uvs = []
    for face in range(6):
        col, row = face % 3, face // 3
        u0, v0, u1, v1 = col / 3 + 0.02, row / 2 + 0.02, (col + 1) / 3 - 0.02, (row + 1) / 2 - 0.02
        uvs += [(u0, v0), (u1, v0), (u1, v1), (u0, v1)]
    return uvs


def build_stage(where: Path, count: int) -> Path:
    """``scale.usda``: ``count`` unit cubes in rows under wear root /Set, one story, one map."""
    write_texture(where / "usage.png", np.full((32, 32), 0.5, np.float32), kind="data")
    indices = ", ".join(str(i) for face in _FACES for i in face)
    uvs = ", ".join(f"({u:.4f}, {v:.4f})" for u, v in _cube_uvs())
    lines = [
        "#usda 1.0",
        '(\n    defaultPrim = "Set"\n    metersPerUnit = 1\n    upAxis = "Z"\n)',
        'def Xform "Set" (\n    prepend apiSchemas = ["WearAPI", "WearStoryAPI:used"]\n)\n{',
        "    asset wear:usageMap = @./usage.png@",
    ]
    for k in range(count):
        dx, dy = 2 * (k % 100), 2 * (k // 100)
        points = ", ".join(f"({x + dx}, {y + dy}, {z})" for x, y, z in _POINTS)
        lines += [
            f'    def Mesh "C{k}"\n    {{',
            f"        int[] faceVertexCounts = [{', '.join('4' for _ in _FACES)}]",
            f"        int[] faceVertexIndices = [{indices}]",
            f"        point3f[] points = [{points}]",
            f"        texCoord2f[] primvars:st = [{uvs}] (",
            '            interpolation = "faceVarying"\n        )',
            '        uniform token subdivisionScheme = "none"',
            "    }",
        ]
    lines.append("}")
    path = where / "scale.usda"
    path.write_text("\n".join(lines) + "\n")
    return path


def synthetic_run(count: int, stories=("used",)) -> tuple[list, dict]:
    """A wear root /Set of ``count`` meshes with a record per (mesh, story): what authoring
    reads, without a bake."""
    meshes = [MeshTask("/Set", f"/Set/C{k}", f"C{k}", None, {}) for k in range(count)]
    root = RootTask("/Set", "Set", list(stories), stories[0], meshes)
    records = {}
    for task in meshes:
        for story in stories:
            stem = f"scale_wear/Set/{story}/{task.mesh_id}.0123456789ab"
            textures = {c: f"{stem}.{c}.png" for c in contract.WIRING}
            records[(task.mesh_path, story)] = StoryResult(
                task.mesh_path, story, "0123456789ab" * 4, textures, True, "st", {}
            )
    return [root], records


def _legacy_collections(stage, prim, bindings) -> None:
    """The collections as authored before: through Usd, one mesh at a time."""
    binding_api = UsdShade.MaterialBindingAPI(prim)
    for binding in bindings:
        collection = Usd.CollectionAPI.Apply(prim, binding.name)
        collection.CreateIncludesRel().SetTargets([Sdf.Path(binding.mesh_path)])
        collection.CreateExpansionRuleAttr(Usd.Tokens.expandPrims)
        material = UsdShade.Material(stage.GetPrimAtPath(binding.material_path))
        for purpose in contract.MATERIAL_PURPOSES:
            binding_api.Bind(
                collection,
                material,
                bindingName=binding.name,
                bindingStrength=UsdShade.Tokens.strongerThanDescendants,
                materialPurpose=purpose,
            )


def time_authoring(count: int, legacy: bool = False) -> float:
    roots, records = synthetic_run(count)
    saved = author._author_collections
    if legacy:
        author._author_collections = _legacy_collections
    try:
        start = time.perf_counter()
        author.author_overlay(
            Sdf.Layer.CreateAnonymous(".usda"), None, Path("scale.wear.usda"), roots, records
        )
        return time.perf_counter() - start
    finally:
        author._author_collections = saved


class _Timed:
    """Seconds spent in ``module.name`` while installed."""

    def __init__(self, module, name: str):
        self.module, self.name, self.seconds = module, name, 0.0
        self.original = getattr(module, name)

    def __enter__(self):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return self.original(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        setattr(self.module, self.name, timed)
        return self

    def __exit__(self, *exc):
        setattr(self.module, self.name, self.original)


def time_process(count: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = build_stage(Path(tmp), count)
        with (
            _Timed(author, "author_overlay") as authoring,
            _Timed(folder, "sweep_journals") as sweep,
        ):
            start = time.perf_counter()
            result = process(path, ProcessOptions(resolution=16, ao_rays=2))
            total = time.perf_counter() - start
        assert result.errors == [] and result.overlay_written, result.errors[:3]
        assert result.textures_written == 4 * count, result.textures_written
        return {"total": total, "author": authoring.seconds, "sweep": sweep.seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--process", type=int, nargs="*", default=[100, 300, 1000, 3000])
    parser.add_argument("--author", type=int, nargs="*", default=[100, 300, 1000, 3000])
    parser.add_argument("--legacy", type=int, nargs="*", default=[100, 200, 300])
    args = parser.parse_args()
    print(describe())
    print("authoring alone (one story, synthetic records)")
    print("     N   legacy s  legacy ms/mesh   now s  now ms/mesh")
    for count in sorted(set(args.author) | set(args.legacy)):
        old = time_authoring(count, legacy=True) if count in args.legacy else None
        new = time_authoring(count) if count in args.author else None
        cells = [
            f"{old:9.2f}  {1000 * old / count:14.2f}" if old is not None else " " * 25,
            f"{new:7.2f}  {1000 * new / count:11.2f}" if new is not None else "",
        ]
        print(f"{count:6d}  {cells[0]}  {cells[1]}", flush=True)
    print("cold process (resolution 16, 2 AO rays, 4 textures per mesh)")
    print("     N   total s  s/mesh   author s  author ms/mesh   sweep s")
    for count in args.process:
        t = time_process(count)
        print(
            f"{count:6d}  {t['total']:8.1f}  {t['total'] / count:6.3f}  {t['author']:9.2f}  "
            f"{1000 * t['author'] / count:14.2f}  {t['sweep']:8.2f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
