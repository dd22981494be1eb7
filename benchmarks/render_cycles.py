"""Render a processed stage's wear stories in Cycles, through Blender's own USD importer.

    pip install -e ".[render]"      # bpy (Blender as a Python module); the README's two
                                    # commands do not need it
    python benchmarks/render_cycles.py sample_stages/kitchen/kitchen.wear.usda \\
        --out docs/images/cycles/kitchen --size 640 480 --samples 32
    python benchmarks/render_cycles.py STAGE.wear.usda --out DIR --focus /Kitchen/Door_2 \\
        --crop 0.2                   # a close-up: a 20 cm wide view of that prim's centre

For every story (``--stories``; default ``none`` and every story of the ``wearStory`` sets) a
small view layer sublayers the overlay and selects that variant on every wear root; Blender
imports it (``bpy.ops.wm.usd_import``: UsdPreviewSurface becomes a Principled BSDF) and Cycles
renders it on the CPU under a fixed studio rig: Blender's bundled ``studio.exr`` environment
as the thesis's HDRI set-up, plus one soft key light. The camera is fixed by the stage's
bounds (or ``--focus``), so pictures before and after a look change line up. Each picture is
``<out>/<story>.png``; ``--sheet`` also writes them side by side as ``<out>/stories.png``.
Prints the seconds each picture took.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

try:
    import bpy
    from mathutils import Vector
except ImportError:  # an optional extra: say how to get it, never a traceback
    sys.exit("render_cycles.py needs Blender as a Python module: pip install -e '.[render]'")

from pxr import Sdf, Usd, UsdGeom

VARIANT_SET = "wearStory"


def stories_of(stage_path: Path) -> tuple[list[str], list[str]]:
    """(wear roots, story names incl. ``none``) of a processed stage."""
    stage = Usd.Stage.Open(str(stage_path))
    roots, names = [], []
    for prim in stage.Traverse():
        vset = prim.GetVariantSets().GetVariantSet(VARIANT_SET)
        if prim.GetVariantSets().HasVariantSet(VARIANT_SET):
            roots.append(str(prim.GetPath()))
            names += [n for n in vset.GetVariantNames() if n not in names]
    return roots, ["none", *sorted(n for n in names if n != "none")]


def view_layer(stage_path: Path, roots: list[str], story: str, folder: Path) -> Path:
    """A layer beside nothing: it sublayers the overlay (absolute path) and picks ``story``."""
    layer = Sdf.Layer.CreateNew(str(folder / f"view_{story}.usda"))
    source = Sdf.Layer.FindOrOpen(str(stage_path))
    layer.subLayerPaths.append(str(stage_path.resolve()))
    for key in ("upAxis", "metersPerUnit", "defaultPrim"):
        if source.pseudoRoot.HasInfo(key):
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    for root in roots:
        spec = Sdf.CreatePrimInLayer(layer, root)
        spec.specifier = Sdf.SpecifierOver
        spec.variantSelections[VARIANT_SET] = story
    layer.Save()
    return Path(layer.realPath)


def focus_box(stage_path: Path, prim_path: str) -> tuple[Vector, Vector]:
    """World-space bounds of a prim, in metres (Blender imports with the stage's scale)."""
    stage = Usd.Stage.Open(str(stage_path))
    prim = stage.GetPrimAtPath(prim_path)
    if not prim:
        sys.exit(f"--focus {prim_path}: no such prim in {stage_path}")
    box = UsdGeom.BBoxCache(Usd.TimeCode.Default(), ["default", "render"]).ComputeWorldBound(prim)
    rng = box.ComputeAlignedRange()
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    up_y = UsdGeom.GetStageUpAxis(stage) == "Y"

    def convert(p):  # Blender is Z-up: its USD importer rotates a Y-up stage
        v = Vector((p[0], p[1], p[2])) * mpu
        return Vector((v.x, -v.z, v.y)) if up_y else v

    a, b = convert(rng.GetMin()), convert(rng.GetMax())
    return Vector(map(min, a, b)), Vector(map(max, a, b))


def scene_box() -> tuple[Vector, Vector]:
    points = [
        obj.matrix_world @ Vector(corner)
        for obj in bpy.context.scene.objects
        if obj.type == "MESH"
        for corner in obj.bound_box
    ]
    low = Vector(map(min, *points)) if len(points) > 1 else points[0]
    high = Vector(map(max, *points)) if len(points) > 1 else points[0]
    return low, high


def set_up_scene(width: int, height: int, samples: int) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = True
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "AgX"
    world = bpy.data.worlds.new("studio")
    scene.world = world
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    background = nodes["Background"]
    hdri = Path(bpy.utils.resource_path("LOCAL")) / "datafiles/studiolights/world/studio.exr"
    environment = nodes.new("ShaderNodeTexEnvironment")
    environment.image = bpy.data.images.load(str(hdri))
    links.new(environment.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = 0.6


def place_camera(low: Vector, high: Vector, *, azimuth: float, elevation: float, crop=None):
    scene = bpy.context.scene
    centre = (low + high) / 2
    size = (high - low).length
    camera_data = bpy.data.cameras.new("camera")
    camera_data.lens = 50.0
    camera = bpy.data.objects.new("camera", camera_data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    fov = 2 * math.atan(camera_data.sensor_width / (2 * camera_data.lens))
    # far enough for the bounding sphere (or the crop width) to fill the frame
    distance = (crop if crop else size) / (2 * math.tan(fov / 2)) * (1.0 if crop else 1.1)
    az, el = math.radians(azimuth), math.radians(elevation)
    direction = Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    camera.location = centre + direction * distance
    camera.rotation_euler = (-direction).to_track_quat("-Z", "Y").to_euler()
    camera_data.clip_start = max(distance * 0.01, 0.001)
    camera_data.clip_end = distance * 10 + size * 10
    # one soft key light above and to the side of the camera (the environment fills)
    light_data = bpy.data.lights.new("key", "AREA")
    light_data.energy = 60.0 * max(size, 0.5) ** 2
    light_data.size = max(size * 0.5, 0.2)
    key = bpy.data.objects.new("key", light_data)
    scene.collection.objects.link(key)
    side = Vector((math.cos(az + 0.9), math.sin(az + 0.9), 1.2)).normalized()
    key.location = centre + side * max(size, 0.5) * 1.5
    key.rotation_euler = (-side).to_track_quat("-Z", "Y").to_euler()


def render_story(view: Path, out: Path, args, low=None, high=None) -> float:
    set_up_scene(*args.size, args.samples)
    started = time.monotonic()
    bpy.ops.wm.usd_import(filepath=str(view), import_materials=True, import_usd_preview=True)
    if low is None:
        low, high = scene_box()
    place_camera(low, high, azimuth=args.azimuth, elevation=args.elevation, crop=args.crop)
    bpy.context.scene.render.filepath = str(out)
    bpy.ops.render.render(write_still=True)
    return time.monotonic() - started


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("stage", type=Path, help="a processed stage (the .wear.usda overlay)")
    parser.add_argument("--out", type=Path, required=True, help="folder for the pictures")
    parser.add_argument("--stories", nargs="*", help="stories to render (default: all + none)")
    parser.add_argument("--size", type=int, nargs=2, default=(640, 480), metavar=("W", "H"))
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--azimuth", type=float, default=-55.0, help="camera azimuth, degrees")
    parser.add_argument("--elevation", type=float, default=28.0, help="camera elevation")
    parser.add_argument("--focus", help="frame this prim instead of the whole stage")
    parser.add_argument("--crop", type=float, help="with --focus: view width in metres")
    args = parser.parse_args(argv)
    roots, stories = stories_of(args.stage)
    chosen = args.stories or stories
    args.out.mkdir(parents=True, exist_ok=True)
    low = high = None
    if args.focus:
        low, high = focus_box(args.stage, args.focus)
    with tempfile.TemporaryDirectory() as tmp:
        for story in chosen:
            view = view_layer(args.stage, roots, story, Path(tmp))
            seconds = render_story(view, args.out / f"{story}.png", args, low, high)
            print(f"{story}: {seconds:.1f} s -> {args.out / f'{story}.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
