"""Benchmark of ``usdwear preview``: seconds per sheet tile and ray throughput.

    python benchmarks/bench_preview.py [--size 512] [--samples 4] [--stage PATH] [--repeat 3]

Without ``--stage`` it builds (in a temp folder) a processed-looking stage: a 20 k-triangle
sphere on a floor slab under a wear root, with a ``wearStory`` variant whose material reads
512^2 base colour, roughness, normal and occlusion textures. With ``--stage`` it renders that
(processed) stage's default story. Prints, best of ``--repeat``:
- seconds of scene setup (mesh extraction, material reading, texture decoding; once per stage);
- seconds per tile (all shading, textures, key-light shadows, environment samples);
- camera rays per second of the whole render, and the raw embree closest-hit rate of the same
  camera rays (the ray engine's share of the time);
- the same with ``--ambient-shadows`` (8 more occlusion rays per camera ray).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import cpu_model
from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade

import usdwear  # noqa: F401  (registers the schema before any stage opens)
from usdwear.files.textures import write_texture
from usdwear.preview.camera import pixel_offsets, primary_rays
from usdwear.preview.render import Lighting, render_image
from usdwear.preview.scene import PreviewScene, select_story, story_variants
from usdwear.raytrace import RayScene
from usdwear.usd.stage_io import open_stage

TEXTURE_SIZE = 512
SPHERE_RINGS, SPHERE_SEGMENTS = 100, 100
POLE_GAP = 0.01


def _sphere(stage, path, radius, centre):
    rings, segments = SPHERE_RINGS, SPHERE_SEGMENTS
    theta = np.linspace(POLE_GAP, math.pi - POLE_GAP, rings + 1)  # no zero-area pole quads
    phi = np.linspace(0, 2 * math.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    points = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], -1)
    points = points.reshape(-1, 3) * radius + centre
    uv = np.stack(
        [np.tile(phi / (2 * math.pi), rings + 1), np.repeat(1 - theta / math.pi, segments + 1)], 1
    )
    grid = np.arange((rings + 1) * (segments + 1)).reshape(rings + 1, segments + 1)
    quads = np.stack([grid[:-1, :-1], grid[:-1, 1:], grid[1:, 1:], grid[1:, :-1]], -1).reshape(
        -1, 4
    )
    quads = quads[:, ::-1]  # outward winding
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([Gf.Vec3f(*map(float, q)) for q in points])
    mesh.CreateFaceVertexCountsAttr([4] * len(quads))
    mesh.CreateFaceVertexIndicesAttr(quads.reshape(-1).tolist())
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex
    )
    st.Set([Gf.Vec2f(*map(float, q)) for q in uv])
    return mesh


def _floor(stage, path, half):
    mesh = UsdGeom.Mesh.Define(stage, path)
    mesh.CreatePointsAttr([(-half, 0, half), (half, 0, half), (half, 0, -half), (-half, 0, -half)])
    mesh.CreateFaceVertexCountsAttr([4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying
    )
    st.Set([(0, 0), (1, 0), (1, 1), (0, 1)])
    return mesh


def _textures(folder: Path) -> dict:
    n = TEXTURE_SIZE
    y, x = np.mgrid[0:n, 0:n] / n
    pattern = 0.5 + 0.5 * np.sin(40 * x) * np.sin(40 * y)
    base = np.stack([0.6 * pattern + 0.1, 0.4 * pattern + 0.1, 0.2 + 0 * x], -1)
    slope = np.cos(40 * x) * np.sin(40 * y) * 0.4
    normal = np.stack([slope, 0 * x, np.ones_like(x)], -1)
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    files = {
        "BaseColor": (write_texture(folder / "base.png", base, kind="color"), "rgb",
                      "diffuseColor"),
        "Roughness": (write_texture(folder / "rough.png", pattern, kind="data"), "r",
                      "roughness"),
        "Normal": (write_texture(folder / "normal.png", normal, kind="normal", bit_depth=16), "rgb",
                   "normal"),
        "Occlusion": (write_texture(folder / "ao.png", 0.7 + 0.3 * pattern, kind="data"), "r",
                      "occlusion"),
    }  # fmt: skip
    return files


def _material(stage, path, files):
    material = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, f"{path}/PreviewSurface")
    surface.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    reader = UsdShade.Shader.Define(stage, f"{path}/TexCoordReader")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
    for name, (file, output, target) in files.items():
        texture = UsdShade.Shader.Define(stage, f"{path}/{name}")
        texture.CreateIdAttr("UsdUVTexture")
        texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(str(file))
        space = "sRGB" if name == "BaseColor" else "raw"
        texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(space)
        texture.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
        texture.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
        if name == "Normal":
            texture.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(2, 2, 2, 1))
            texture.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(-1, -1, -1, 0))
        texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
            reader.ConnectableAPI(), "result"
        )
        kind = Sdf.ValueTypeNames.Float if output == "r" else Sdf.ValueTypeNames.Color3f
        surface.CreateInput(target, kind).ConnectToSource(texture.ConnectableAPI(), output)
    return material


def build_stage(folder: Path) -> Path:
    """The benchmark stage (see the module docstring); returns its path."""
    path = folder / "bench.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    root = UsdGeom.Xform.Define(stage, "/Asset").GetPrim()
    root.SetMetadata("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["WearAPI"]))
    sphere = _sphere(stage, "/Asset/Sphere", 1.0, np.array([0.0, 1.0, 0.0]))
    floor = _floor(stage, "/Asset/Floor", 2.5)
    files = _textures(folder)
    variant_set = root.GetVariantSets().AddVariantSet("wearStory")
    variant_set.AddVariant("none")
    variant_set.AddVariant("busy")
    variant_set.SetVariantSelection("busy")
    with variant_set.GetVariantEditContext():
        material = _material(stage, "/Asset/WearMaterials/busy/All", files)
        for mesh in (sphere, floor):
            UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    stage.GetRootLayer().Save()
    return path


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--samples", type=int, default=4)
    parser.add_argument("--stage", type=Path)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as temp:
        stage_path = args.stage or build_stage(Path(temp))
        stage = open_stage(stage_path)
        stories = story_variants(stage)
        story = stories[0] if stories else "none"
        select_story(stage, story)
        scene = PreviewScene(stage)
        meshes = scene.meshes()
        size, samples = args.size, args.samples
        triangles = sum(m.geometry.triangle_count for m in meshes)
        camera_rays = size * size * samples

        camera = scene.camera(None, meshes, 1.0)
        setup = _best(lambda: PreviewScene(stage).meshes(), 1)

        def render(shadows: bool):
            lighting = Lighting.studio(scene.up, camera, environment_shadows=shadows)
            return render_image(meshes, camera, width=size, height=size, samples=samples,
                                lighting=lighting, images=scene.images)  # fmt: skip

        plain = _best(lambda: render(False), args.repeat)
        shadowed = _best(lambda: render(True), args.repeat)

        offsets = pixel_offsets(samples, size * size, np.random.default_rng(0))
        origins, directions = primary_rays(camera.fitted(1.0), size, size, range(size), offsets)
        ray_scene = RayScene([(m.geometry.points, m.geometry.triangles) for m in meshes])
        raw = _best(lambda: ray_scene.intersect(origins, directions), args.repeat)

    print(f"machine: nproc {len(__import__('os').sched_getaffinity(0))}, {cpu_model()}, "
          f"python {sys.version.split()[0]}")  # fmt: skip
    print(f"stage: {stage_path if args.stage else 'built-in sphere + floor'}, story {story}, "
          f"{len(meshes)} meshes, {triangles} triangles")  # fmt: skip
    print(f"tile {size}x{size}, {samples} samples/pixel = {camera_rays} camera rays")
    print(f"scene setup (geometry, materials, textures): {setup:.3f} s, once per stage")
    print(f"render:                   {plain:.3f} s/tile, "
          f"{camera_rays / plain / 1e6:.2f} M camera rays/s")  # fmt: skip
    print(f"render, ambient shadows:  {shadowed:.3f} s/tile, "
          f"{camera_rays * 9 / shadowed / 1e6:.2f} M rays/s "
          "(camera + 8 occlusion per camera ray, upper bound)")  # fmt: skip
    print(f"raw embree closest hit:   {raw:.3f} s, {camera_rays / raw / 1e6:.2f} M rays/s "
          f"({100 * raw / plain:.0f} % of the render)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
