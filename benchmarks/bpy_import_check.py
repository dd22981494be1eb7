"""What Blender's USD importer builds from a processed overlay's wear materials.

    /tmp/bpyenv/bin/python benchmarks/bpy_import_check.py STAGE.wear.usda [--story busy]

Optional (needs Blender as a Python module, ``pip install -e ".[render]"``); no test needs it.
Every wear material now carries two contexts reading the same files: UsdPreviewSurface
(``outputs:surface``) and MaterialX OpenPBR (``outputs:mtlx:surface``). This imports the overlay
(``bpy.ops.wm.usd_import``, as ``render_cycles.py`` does) with the story selected and prints,
for each imported material, what feeds the Principled BSDF's Base Color, Roughness and Normal
(image file, its colour space, any node between), next to the files each USD context reads.
A normal map read through a Normal Map node with no math node before it means Blender decodes
the stored 0..1 values itself (it ignores UsdUVTexture scale/bias): the files must hold
``n * 0.5 + 0.5``, PNG and EXR alike. Exits 1 if Blender's image for a channel is not the
UsdPreviewSurface context's file.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

try:
    import bpy
except ImportError:  # an optional extra: say how to get it, never a traceback
    sys.exit("bpy_import_check.py needs Blender as a Python module: pip install -e '.[render]'")

from pxr import Usd, UsdShade
from render_cycles import view_layer

VARIANT_SET = "wearStory"
#: Principled BSDF input -> the UsdPreviewSurface input it comes from
PRINCIPLED = {"Base Color": "diffuseColor", "Roughness": "roughness", "Normal": "normal"}


def _context_files(material: UsdShade.Material, context: str) -> dict[str, str]:
    """surface input -> resolved file, following connections from the context's output."""
    output = material.GetSurfaceOutput(context)
    sources = output.GetConnectedSources()[0] if output else []
    if not sources:
        return {}
    surface = UsdShade.Shader(sources[0].source.GetPrim())
    files = {}
    for shader_input in surface.GetInputs():
        node = shader_input
        for _ in range(4):  # through a normal map node to the image
            found = node.GetConnectedSources()[0]
            if not found:
                break
            shader = UsdShade.Shader(found[0].source.GetPrim())
            file_input = shader.GetInput("file")
            if file_input:
                files[shader_input.GetBaseName()] = os.path.realpath(file_input.Get().resolvedPath)
                break
            upstream = [i for i in shader.GetInputs() if i.HasConnectedSource()]
            if not upstream:
                break
            node = upstream[0]
    return files


def _feeder(socket, depth: int = 0) -> str:
    """What feeds a Blender socket: 'Image Texture(file, colourspace) <- ...' or a value."""
    if not socket.is_linked:
        value = socket.default_value
        return f"value {tuple(value)[:3] if hasattr(value, '__len__') else round(value, 3)}"
    node = socket.links[0].from_node
    if node.type == "TEX_IMAGE" and node.image is not None:
        image = node.image
        path = os.path.realpath(bpy.path.abspath(image.filepath))
        return f"Image Texture({Path(path).name}, {image.colorspace_settings.name}) = {path}"
    inputs = [s for s in node.inputs if s.is_linked]
    below = f" <- {_feeder(inputs[0], depth + 1)}" if inputs and depth < 4 else ""
    return f"{node.bl_idname}{below}"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("overlay", type=Path)
    parser.add_argument("--story", default="")
    args = parser.parse_args(argv)
    overlay = args.overlay.resolve()
    stage = Usd.Stage.Open(str(overlay))
    roots = [p for p in stage.Traverse() if p.GetVariantSets().HasVariantSet(VARIANT_SET)]
    story = args.story or roots[0].GetVariantSet(VARIANT_SET).GetVariantSelection()
    with tempfile.TemporaryDirectory() as tmp:
        # the story's view layer render_cycles.py renders through, so both see the same stage
        view = view_layer(overlay, [str(r.GetPath()) for r in roots], story, Path(tmp))
        stage = Usd.Stage.Open(str(view))
        wanted = {}
        for prim in stage.Traverse():
            if prim.IsA(UsdShade.Material) and "WearMaterials" in str(prim.GetPath()):
                material = UsdShade.Material(prim)
                wanted[prim.GetName()] = (
                    _context_files(material, ""),
                    _context_files(material, "mtlx"),
                )
        bpy.ops.wm.read_factory_settings(use_empty=True)
        bpy.ops.wm.usd_import(filepath=str(view), import_materials=True, import_usd_preview=True)
    print(f"Blender {bpy.app.version_string}, story {story!r}")
    failed = 0
    for name, (preview, mtlx) in sorted(wanted.items()):
        blender = bpy.data.materials.get(name)
        print(f"\nmaterial {name}:")
        print(f"  USD outputs:surface reads      {sorted(Path(p).name for p in preview.values())}")
        print(f"  USD outputs:mtlx:surface reads {sorted(Path(p).name for p in mtlx.values())}")
        if blender is None or not blender.use_nodes:
            print("  Blender: no node material imported")
            failed += 1
            continue
        nodes = blender.node_tree.nodes
        print(f"  Blender nodes: {sorted(n.bl_idname for n in nodes)}")
        principled = [n for n in nodes if n.type == "BSDF_PRINCIPLED"]
        if not principled:
            failed += 1
            continue
        for socket_name, usd_input in PRINCIPLED.items():
            feeder = _feeder(principled[0].inputs[socket_name])
            print(f"  Principled {socket_name:10s} <- {feeder.split(' = ')[0]}")
            if usd_input in preview and not feeder.endswith(" = " + preview[usd_input]):
                print(f"    NOT the UsdPreviewSurface file {preview[usd_input]}")
                failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
