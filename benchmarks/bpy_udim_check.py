"""Blender's USD importer reads usdwear's UDIM textures as one tiled image per channel.

    python benchmarks/bpy_udim_check.py --make FOLDER        # usdwear: a two-tile UDIM block
    /tmp/bpyenv/bin/python benchmarks/bpy_udim_check.py FOLDER/shot.wear.usda [--story busy]

Optional (needs Blender as a Python module, ``pip install -e ".[render]"``); no test needs it.
``--make`` writes ``tests/stages.write_udim_block`` (a box whose faces lie in UDIM tiles 1001
and 1002) and processes it, so its wear textures are ``<name>.<channel>.<UDIM>.png`` with one
file per tile. The check imports the overlay with the story selected (``bpy.ops.wm.usd_import``,
as ``render_cycles.py`` does) and prints, for every image the importer made from a wear
texture, its source (``TILED`` for a UDIM image), its tile numbers and each tile's size as
Blender loaded it. Exits 1 unless every wear material's Base Color, Roughness and Normal come
from one tiled image holding exactly the tiles the material's ``customData.usdwear.tiles``
lists, each loaded with pixels.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
VARIANT_SET = "wearStory"
#: the Principled BSDF inputs a wear material drives through image textures
SOCKETS = ("Base Color", "Roughness", "Normal")


def make(folder: Path) -> Path:
    """Write and process the two-tile stage (usdwear's own Python, not bpy's)."""
    sys.path.insert(0, str(REPO / "tests"))
    from stages import write_udim_block

    import usdwear

    shot = write_udim_block(folder)
    result = usdwear.process(shot, usdwear.ProcessOptions(ao_rays=16))
    print(result.summary())
    for error in result.errors:
        print(error)
    return Path(result.overlay)


def _image_of(socket, depth: int = 0):
    """The image texture node feeding a Blender socket (through a normal map node)."""
    if not socket.is_linked:
        return None
    node = socket.links[0].from_node
    if node.type == "TEX_IMAGE":
        return node.image
    linked = [s for s in node.inputs if s.is_linked]
    return _image_of(linked[0], depth + 1) if linked and depth < 4 else None


def check(overlay: Path, story: str) -> int:
    try:
        import bpy
    except ImportError:  # an optional extra: say how to get it, never a traceback
        sys.exit("bpy_udim_check.py needs Blender as a Python module: pip install -e '.[render]'")
    from pxr import Usd, UsdShade
    from render_cycles import view_layer  # beside this script; needs bpy too

    stage = Usd.Stage.Open(str(overlay))
    roots = [p for p in stage.Traverse() if p.GetVariantSets().HasVariantSet(VARIANT_SET)]
    story = story or roots[0].GetVariantSet(VARIANT_SET).GetVariantSelection()
    with tempfile.TemporaryDirectory() as tmp:
        # the story's view layer render_cycles.py renders through, so both see the same stage
        view = view_layer(overlay, [str(r.GetPath()) for r in roots], story, Path(tmp))
        stage = Usd.Stage.Open(str(view))
        wanted = {}
        for prim in stage.Traverse():
            if prim.IsA(UsdShade.Material) and "WearMaterials" in str(prim.GetPath()):
                data = prim.GetCustomDataByKey("usdwear") or {}
                wanted[prim.GetName()] = sorted(int(t) for t in data.get("tiles", ()))
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.usd_import(filepath=str(view), import_materials=True, import_usd_preview=True)
        print(f"Blender {bpy.app.version_string}, story {story!r}")
        failed = 0
        for name, tiles in sorted(wanted.items()):
            print(f"\nmaterial {name}: customData.usdwear.tiles = {tiles}")
            material = bpy.data.materials.get(name)
            principled = (
                [n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
                if material is not None and material.use_nodes
                else []
            )
            if not principled or not tiles:
                print("  no node material imported" if not principled else "  not tiled")
                failed += 1
                continue
            for socket in SOCKETS:
                image = _image_of(principled[0].inputs[socket])
                if image is None:
                    print(f"  {socket:10s} <- no image")
                    failed += 1
                    continue
                image.reload()
                numbers = sorted(t.number for t in image.tiles)
                sizes = {}
                for tile in image.tiles:
                    image.tiles.active = tile
                    sizes[tile.number] = tuple(tile.size)
                loaded = all(w > 0 and h > 0 for w, h in sizes.values())
                name_shown = os.path.basename(bpy.path.abspath(image.filepath))
                print(
                    f"  {socket:10s} <- image {name_shown!r} source={image.source} "
                    f"tiles={numbers} sizes={[sizes[n] for n in numbers]}"
                )
                if image.source != "TILED" or numbers != tiles or not loaded:
                    print("    NOT one tiled image with the material's tiles")
                    failed += 1
    print(f"\n{'FAILED' if failed else 'OK'}: {failed} problem(s)")
    return 1 if failed else 0


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overlay", type=Path, nargs="?", help="a processed overlay to import")
    parser.add_argument("--make", type=Path, metavar="FOLDER", help="write and process the stage")
    parser.add_argument("--story", default="")
    args = parser.parse_args(argv)
    if args.make:
        print(f"wrote {make(args.make)}")
        return 0
    if args.overlay is None:
        parser.error("give an overlay to import, or --make FOLDER")
    return check(args.overlay.resolve(), args.story)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
