"""Writing traffic's usage maps and authoring them as a story's usage maps.

Maps are 16-bit PNGs beside the layer that references them, under ``maps/traffic/<story>/``
(inputs belong with the asset, never in the ``*_wear/`` folder ``process`` sweeps), each
written atomically (:func:`usdwear.files.textures.write_texture`). They are authored as
``wear:story:<story>:usageMap`` on each touched mesh (WearStoryAPI applied, as ``usdwear
apply --story`` does) on the stage's root layer, saved atomically, or on a copy written to
``output``. A mesh this story's traffic no longer touches loses the traffic map an earlier
run authored on it.

A failed run changes nothing the stage references: every map is first written (and read back
whole) under a staging name, ``.<mesh>.staged-<pid>.png``; the layer is saved next, and only
then are the staged maps renamed over the maps it names. If writing a map or saving the layer
fails (a full disk, a read-only layer), the staged maps and the folders this run made are
removed and the maps and layer on disk are as they were.

Runs for several stories (or an ``apply``) on one layer at once take turns under the layer's
edit lock (:mod:`usdwear.files.layer_lock`): each re-reads the layer before it authors, so
every story's maps stay authored. With ``-o`` the copy is this run's source layer plus its
story: two runs writing one ``-o`` file take turns too, and the later one's copy is the file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

from pxr import Sdf, Usd

from usdwear.errors import UsageError
from usdwear.files.layer_lock import layer_lock
from usdwear.files.textures import write_texture
from usdwear.output import contract
from usdwear.schema import settings as wear_settings
from usdwear.traffic.simulate import TrafficResult
from usdwear.usd.stage_io import reanchor_relative_paths, save_layer_atomically

#: maps live here, beside the layer that references them
MAPS_FOLDER = Path("maps") / "traffic"


def target_layer_path(stage: Usd.Stage, output: Path | None) -> Path:
    """The layer traffic writes: ``output``, else the stage's root layer file.

    Raises UsageError for an anonymous or packaged root layer without ``output``, or an
    ``output`` that is not a .usda/.usdc/.usd file in an existing folder.
    """
    layer = stage.GetRootLayer()
    if output is not None:
        output = Path(output)
        if output.suffix.lower() not in contract.LAYER_SUFFIXES:
            raise UsageError(f"-o {output}: write a layer (.usda, .usdc or .usd)")
        if not output.parent.is_dir():
            raise UsageError(f"-o {output}: folder {output.parent} does not exist; create it")
        return output
    if layer.anonymous or not layer.realPath:
        raise UsageError("the stage's root layer is not a file: give -o FILE.usda")
    if layer.GetFileFormat().IsPackage():
        raise UsageError(
            f"{layer.realPath}: a usdz package is read-only: write a layer over it with "
            "-o FILE.usda"
        )
    return Path(layer.realPath)


def maps_folder(layer_path: Path, story: str) -> Path:
    """``<layer folder>/maps/traffic/<story>``."""
    return Path(layer_path).parent / MAPS_FOLDER / story


def _asset_path(file: Path, layer_path: Path) -> str:
    relative = os.path.relpath(file, Path(layer_path).parent).replace(os.sep, "/")
    return relative if relative.startswith("../") else "./" + relative


def _traffic_map(attribute: Usd.Attribute, story: str) -> bool:
    value = attribute.Get() if attribute and attribute.HasAuthoredValue() else None
    text = value.path if isinstance(value, Sdf.AssetPath) else ""
    return f"{MAPS_FOLDER.as_posix()}/{story}/" in text


def write_and_author(stage: Usd.Stage, result: TrafficResult, output: Path | None) -> Path:
    """Write ``result``'s maps and author them on the root layer (or ``output``); return the
    layer file written."""
    wear_settings.check_story_name(result.story)
    layer_path = target_layer_path(stage, output)
    # one edit of a layer at a time (usdwear.files.layer_lock): traffic for another story,
    # or an apply, saved meanwhile is read again before this story's maps are authored
    with layer_lock(layer_path, "traffic"):
        if output is None:
            stage.GetRootLayer().Reload(force=True)
        return _write_and_author(stage, result, output, layer_path)


def _write_and_author(stage, result: TrafficResult, output, layer_path: Path) -> Path:
    folder = maps_folder(layer_path, result.story)
    made = _missing_folders(folder, layer_path.parent)
    staged: dict[Path, Path] = {}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        files = {}
        for mesh in result.maps:
            final = folder / f"{mesh.name}.png"
            temporary = folder / f".{mesh.name}.staged-{os.getpid()}.png"
            staged[temporary] = final
            write_texture(temporary, mesh.usage, kind="data", bit_depth=16)
            files[mesh.mesh_path] = final
        written = _author(stage, result, output, layer_path, files)
        for temporary, final in staged.items():
            os.replace(temporary, final)
    except BaseException:
        for temporary in staged:
            temporary.unlink(missing_ok=True)
        for made_folder in made:  # deepest first; only folders left empty
            with contextlib.suppress(OSError):
                made_folder.rmdir()
        raise
    return written


def _missing_folders(folder: Path, base: Path) -> list[Path]:
    """The folders from ``folder`` up to (not including) ``base`` that do not exist yet."""
    missing = []
    while folder != base and folder != folder.parent and not folder.exists():
        missing.append(folder)
        folder = folder.parent
    return missing


def _author(stage, result: TrafficResult, output, layer_path: Path, files: dict) -> Path:
    layer = stage.GetRootLayer()
    source = Path(layer.realPath).parent if layer.realPath else layer_path.parent
    if output is not None:
        # the copy's own relative paths must name the same files from its folder
        reanchor_relative_paths(layer, source, layer_path.parent)
    stage.SetEditTarget(layer)
    attribute_name = wear_settings.story_attribute(result.story, "usageMap")
    for path in result.untouched:
        attribute = stage.GetPrimAtPath(path).GetAttribute(attribute_name)
        spec = layer.GetAttributeAtPath(Sdf.Path(path).AppendProperty(attribute_name))
        if spec is not None and _traffic_map(attribute, result.story):
            attribute.Clear()
    for mesh_path, file in files.items():
        wear_settings.apply_story(
            stage.GetPrimAtPath(mesh_path), result.story, usage_map=_asset_path(file, layer_path)
        )
    return save_layer_atomically(layer, layer_path)
