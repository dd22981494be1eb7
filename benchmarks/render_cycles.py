"""Render a processed stage's wear stories in Cycles, through Blender's own USD importer.

    pip install -e ".[render]"      # bpy (Blender as a Python module); the README's two
                                    # commands do not need it
    python benchmarks/render_cycles.py sample_stages/kitchen/kitchen.wear.usda \\
        --out docs/images/cycles/kitchen --size 640 480 --samples 32
    python benchmarks/render_cycles.py STAGE.wear.usda --out DIR --focus /Kitchen/Cabinet_2/Door \\
        --crop 0.2                   # a close-up: a 20 cm wide view of that prim's centre
    python benchmarks/render_cycles.py STAGE.wear.usda --out DIR --look-at 0.60 -0.022 0.55 \\
        --crop 0.2 --azimuth -60 --elevation 15    # a 20 cm view centred on a stage point

For every story (``--stories``; default ``none`` and every story of the ``wearStory`` sets) a
small view layer sublayers the overlay and selects that variant on every wear root; Blender
imports it (``bpy.ops.wm.usd_import``: UsdPreviewSurface becomes a Principled BSDF) and Cycles
renders it on the CPU under a fixed studio rig: Blender's bundled ``studio.exr`` environment
as the thesis's HDRI set-up, plus one soft key light. The camera is fixed by the stage's
bounds (or ``--focus``, or ``--look-at``: a point in stage coordinates and units), so pictures
before and after a look change line up: a whole view stands back just far enough for all eight
corners of the bounds to fit the frame. The view exposure is ``--exposure`` (-1 stop: at 0 the
rig renders a 0.5 albedo paint near white). A close-up (``--crop``) is lit by a key light scaled
to the crop, not to the whole prim, at ``--light-azimuth`` (degrees from the camera's azimuth)
and ``--light-elevation``; move it when a wall or the object itself shadows the detail. Each
picture is ``<out>/<story>.png``. Prints the seconds each picture took.
``benchmarks/render_docs.py`` renders the fixed documentation set with this script.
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


#: Exposure (stops) of the view transform: the studio rig at 0 renders a 0.5 albedo paint
#: near white under AgX, which hides colour and roughness differences.
EXPOSURE = -1.0


def set_up_scene(width: int, height: int, samples: int, exposure: float = EXPOSURE) -> None:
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
    scene.view_settings.exposure = exposure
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


def stage_point(stage_path: Path, xyz) -> Vector:
    """A point given in stage coordinates and units, in Blender's metres (Z-up)."""
    stage = Usd.Stage.Open(str(stage_path))
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    v = Vector(xyz) * mpu
    return Vector((v.x, -v.z, v.y)) if UsdGeom.GetStageUpAxis(stage) == "Y" else v


#: The key light's default direction: 51.6 degrees round from the camera, 50.2 degrees up.
LIGHT_AZIMUTH, LIGHT_ELEVATION = math.degrees(0.9), math.degrees(math.atan(1.2))


def place_camera(
    low: Vector,
    high: Vector,
    *,
    azimuth: float,
    elevation: float,
    crop=None,
    light_azimuth: float = LIGHT_AZIMUTH,
    light_elevation: float = LIGHT_ELEVATION,
):
    scene = bpy.context.scene
    centre = (low + high) / 2
    size = (high - low).length
    camera_data = bpy.data.cameras.new("camera")
    camera_data.lens = 50.0
    camera = bpy.data.objects.new("camera", camera_data)
    scene.collection.objects.link(camera)
    scene.camera = camera
    tan_h = camera_data.sensor_width / (2 * camera_data.lens)  # horizontal half-angle
    tan_v = tan_h * scene.render.resolution_y / scene.render.resolution_x
    az, el = math.radians(azimuth), math.radians(elevation)
    direction = Vector((math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)))
    rotation = (-direction).to_track_quat("-Z", "Y")
    if crop:  # the crop is the frame's width at the point looked at
        distance = crop / (2 * tan_h)
    else:  # the nearest distance at which all eight corners of the bounds fit, 5 % margin
        right, up = rotation @ Vector((1, 0, 0)), rotation @ Vector((0, 1, 0))
        corners = [
            Vector((x, y, z)) - centre
            for x in (low.x, high.x) for y in (low.y, high.y) for z in (low.z, high.z)
        ]  # fmt: skip
        distance = max(
            max(abs(c.dot(right)) / (0.95 * tan_h), abs(c.dot(up)) / (0.95 * tan_v))
            + c.dot(direction)
            for c in corners
        )
    camera.location = centre + direction * distance
    camera.rotation_euler = rotation.to_euler()
    camera_data.clip_start = max(distance * 0.01, 0.001)
    camera_data.clip_end = distance * 10 + size * 10
    # one soft key light above and to the side of the camera (the environment fills); for a
    # close-up it is scaled to the crop (the same irradiance, a nearer and smaller source) so
    # that it is not shadowed by the rest of the prim, and it gives a modelling light
    reach = crop * 3.0 if crop else max(size, 0.5)
    light_data = bpy.data.lights.new("key", "AREA")
    light_data.energy = 60.0 * reach**2
    light_data.size = reach * 0.5 if crop else max(size * 0.5, 0.2)
    key = bpy.data.objects.new("key", light_data)
    scene.collection.objects.link(key)
    laz, lel = az + math.radians(light_azimuth), math.radians(light_elevation)
    side = Vector((math.cos(lel) * math.cos(laz), math.cos(lel) * math.sin(laz), math.sin(lel)))
    key.location = centre + side * reach * 1.5
    key.rotation_euler = (-side).to_track_quat("-Z", "Y").to_euler()


def render_story(view: Path, out: Path, args, low=None, high=None) -> float:
    set_up_scene(*args.size, args.samples, args.exposure)
    started = time.monotonic()
    bpy.ops.wm.usd_import(filepath=str(view), import_materials=True, import_usd_preview=True)
    if low is None:
        low, high = scene_box()
    place_camera(
        low,
        high,
        azimuth=args.azimuth,
        elevation=args.elevation,
        crop=args.crop,
        light_azimuth=args.light_azimuth,
        light_elevation=args.light_elevation,
    )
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
    parser.add_argument(
        "--look-at", type=float, nargs=3, metavar=("X", "Y", "Z"),
        help="frame this point (stage coordinates and units) instead; needs --crop",
    )  # fmt: skip
    parser.add_argument("--crop", type=float, help="with --focus/--look-at: view width, metres")
    parser.add_argument("--light-azimuth", type=float, default=LIGHT_AZIMUTH,
                        help="key light azimuth from the camera's, degrees")  # fmt: skip
    parser.add_argument("--light-elevation", type=float, default=LIGHT_ELEVATION,
                        help="key light elevation, degrees")  # fmt: skip
    parser.add_argument("--exposure", type=float, default=EXPOSURE,
                        help=f"view exposure, stops (default {EXPOSURE})")  # fmt: skip
    args = parser.parse_args(argv)
    if args.look_at and not args.crop:
        parser.error("--look-at needs --crop (the view width in metres)")
    roots, stories = stories_of(args.stage)
    chosen = args.stories or stories
    args.out.mkdir(parents=True, exist_ok=True)
    low = high = None
    if args.focus:
        low, high = focus_box(args.stage, args.focus)
    if args.look_at:
        low = high = stage_point(args.stage, args.look_at)
    with tempfile.TemporaryDirectory() as tmp:
        for story in chosen:
            view = view_layer(args.stage, roots, story, Path(tmp))
            seconds = render_story(view, args.out / f"{story}.png", args, low, high)
            print(f"{story}: {seconds:.1f} s -> {args.out / f'{story}.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
