"""Blender Cycles baking only the AO of one mesh of a stage: the peer usdwear is timed against.

    /path/to/bpy-python benchmarks/cycles_ao_bake.py STAGE --prim /Stairwell/Flight_1/Stairs
        --resolution 4096 --samples 64 --distance D [--out ao.png]

Runs under a Python with ``bpy`` (the ``[render]`` extra, in its own environment: see
docs/rendering.md). Imports the stage with Blender's own USD importer (every mesh, so the
neighbours occlude as in usdwear's stage-aware bake), gives the named mesh an image of
``--resolution`` squared on its UV map, and bakes Cycles' ``AO`` pass on the CPU (all cores,
``--samples`` non-adaptive samples, AO distance ``--distance`` in stage units = Blender metres
for a metre stage). Prints one line ``cycles_ao_seconds <s>`` (the bake call alone, import
excluded) and writes the baked image if ``--out`` is given (row 0 = top, as usdwear's maps).
"""

from __future__ import annotations

import argparse
import sys
import time

import bpy


def find_object(prim_path: str):
    """The Blender object the importer made of ``prim_path`` (named after its last parts)."""
    parts = [p for p in prim_path.split("/") if p]
    candidates = [o for o in bpy.data.objects if o.type == "MESH"]
    for depth in range(len(parts), 0, -1):
        name = parts[-depth:]
        for obj in candidates:
            chain, parent = [obj.name.split(".")[0]], obj.parent
            while parent is not None:
                chain.insert(0, parent.name.split(".")[0])
                parent = parent.parent
            if chain[-len(name) :] == name:
                return obj
    raise SystemExit(f"{prim_path}: no such mesh after import ({len(candidates)} meshes)")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--" in argv:
        argv = argv[argv.index("--") + 1 :]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage")
    parser.add_argument("--prim", required=True)
    parser.add_argument("--resolution", type=int, default=4096)
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--distance", type=float, required=True)
    parser.add_argument("--out")
    args = parser.parse_args(argv)

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=args.stage, import_materials=False)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = args.samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.render.threads_mode = "AUTO"
    if scene.world is None:
        scene.world = bpy.data.worlds.new("World")
    scene.world.light_settings.distance = args.distance

    target = find_object(args.prim)
    image = bpy.data.images.new("ao", args.resolution, args.resolution, float_buffer=True)
    material = bpy.data.materials.new("bake")
    material.use_nodes = True
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    material.node_tree.nodes.active = node
    target.data.materials.clear()
    target.data.materials.append(material)
    for obj in bpy.data.objects:
        obj.select_set(obj == target)
    bpy.context.view_layer.objects.active = target

    started = time.perf_counter()
    bpy.ops.object.bake(type="AO", margin=8, use_clear=True)
    seconds = time.perf_counter() - started
    print(f"cycles_ao_seconds {seconds:.2f}", flush=True)
    if args.out:
        image.filepath_raw = args.out
        image.file_format = "PNG"
        image.save()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
