"""Malformed input as a hostile or careless user makes it, fed to the command line.

Every case starts from a copy of a shot processed once (``shot.usda``, its overlay and
``shot_wear/``), breaks one thing and runs ``usdwear.cli.main`` in-process. The contract for all
of them: exit 1 for a content problem, 2 for a usage error, 3 for a tool or storage failure (0
only where the contract documents a warning and a fallback, said at the case); one ``usdwear
<command>: error:`` line per error naming what it is about, no traceback; the source files
untouched; a failed run leaves the previous overlay as it was; every texture left in the texture
folder is one the overlay on disk references.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import random
import re
import resource
import shutil
import stat
import struct
import threading
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdUtils
from stages import define_box, write_floor_and_block, write_usage_map

from usdwear.cli import main
from usdwear.schema import settings

SHOT = "shot.usda"
OVERLAY = "shot.wear.usda"
TEXTURES = "shot_wear"
BLOCK = "/Asset/Block"


# --- the cases ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    """One malformed input. ``build(folder)`` breaks the copied shot and returns the argv."""

    category: str
    name: str
    build: Callable[[Path], list[str]]
    code: int
    #: words every failing case's error lines must hold: the prim, the attribute or the file
    words: tuple[str, ...] = ()
    #: (overlay, texture folder) pairs the command may write, relative to the case folder
    #: ("": no texture folder may be written)
    outputs: tuple[tuple[str, str], ...] = ((OVERLAY, TEXTURES),)
    #: files of someone else inside a texture folder: kept as they are, never orphans
    foreign: tuple[str, ...] = ()
    #: words a logged warning must hold (the fallbacks the contract documents)
    warning: tuple[str, ...] = ()
    #: cap the address space while it runs (a reader of /dev/zero never ends on its own)
    memory_cap: bool = False

    @property
    def id(self) -> str:
        return f"{self.category}/{self.name}"


CASES: list[Case] = []


def case(category: str, name: str, code: int, *words: str, **options):
    def register(build):
        CASES.append(Case(category, name, build, code, words, **options))
        return build

    return register


# --- helpers that break a copied shot ----------------------------------------------------------


def _process(folder: Path, *flags: str) -> list[str]:
    return ["process", str(folder / SHOT), "--rays", "4", *flags]


@contextlib.contextmanager
def _editing(folder: Path, name: str = SHOT):
    """The stage ``folder/name`` to edit; saved on exit."""
    stage = Usd.Stage.Open(str(folder / name))
    yield stage
    stage.GetRootLayer().Save()


def _author(
    folder: Path, prim: str, name: str, type_name: str, default=None, samples=None, uniform=False
):
    """Replace whatever ``prim.name`` is in ``shot.usda`` by an attribute of ``type_name``
    with ``default`` and/or only ``samples`` (time -> value)."""
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    spec = layer.GetPrimAtPath(prim)
    if name in spec.properties:
        spec.RemoveProperty(spec.properties[name])
    variability = Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying
    attribute = Sdf.AttributeSpec(spec, name, getattr(Sdf.ValueTypeNames, type_name), variability)
    if default is not None:
        attribute.default = default
    for time, value in (samples or {}).items():
        layer.SetTimeSample(attribute.path, time, value)
    assert layer.Save()


def _declare_story(folder: Path, story: str) -> None:
    """Add ``WearStoryAPI:<story>`` to /Asset as raw metadata, whatever the name."""
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    spec = layer.GetPrimAtPath("/Asset")
    schemas = list(spec.GetInfo("apiSchemas").prependedItems)
    spec.SetInfo("apiSchemas", Sdf.TokenListOp.Create([*schemas, f"WearStoryAPI:{story}"]))
    assert layer.Save()


def _no_auto_uv(mesh: Usd.Prim) -> None:
    # automatic UVs (wear:autoUV, on by default) would unwrap these meshes: off, the UV cases
    # stay the named errors they test
    mesh.CreateAttribute("wear:autoUV", Sdf.ValueTypeNames.Bool).Set(False)


def _set_block_uvs(folder: Path, uvs, interpolation=UsdGeom.Tokens.faceVarying) -> None:
    with _editing(folder) as stage:
        mesh = stage.GetPrimAtPath(BLOCK)
        primvars = UsdGeom.PrimvarsAPI(mesh)
        primvars.RemovePrimvar("st")
        primvar = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, interpolation)
        primvar.Set([Gf.Vec2f(*map(float, uv)) for uv in uvs])
        _no_auto_uv(mesh)


def _block_uvs(folder: Path) -> np.ndarray:
    stage = Usd.Stage.Open(str(folder / SHOT))
    return np.array(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(BLOCK)).GetPrimvar("st").Get())


def _set_block_points(folder: Path, transform: Callable[[np.ndarray], np.ndarray]) -> None:
    with _editing(folder) as stage:
        points = UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).GetPointsAttr()
        moved = transform(np.array(points.Get(), dtype=np.float64))
        points.Set([Gf.Vec3f(*map(float, p)) for p in moved])


def _use_map(folder: Path, authored: str) -> None:
    """Make ``authored`` the busy story's usage map."""
    _author(folder, "/Asset", "wear:story:busy:usageMap", "Asset", Sdf.AssetPath(authored))


def _png_header(path: Path, width: int, height: int) -> Path:
    """A grey PNG whose header says ``width`` x ``height`` over 64 bytes of pixels: written by
    hand, since OpenImageIO takes ~5 s to write a real 20000^2 image (constant or not)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(bytes(64)))
    path.write_bytes(png + chunk(b"IEND", b""))
    return path


def _write_exr(path: Path, pixels: np.ndarray) -> Path:
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 1, "float")
    output = oiio.ImageOutput.create(str(path))
    assert output.open(str(path), spec) and output.write_image(pixels[..., None]), oiio.geterror()
    output.close()
    return path


def _textures(folder: Path, story: str = "busy") -> list[Path]:
    return sorted((folder / TEXTURES / "Asset" / story).glob("*.png"))


def _move_aside(folder: Path, relative: str, name: str) -> Path:
    """Move ``folder/relative`` to ``folder/elsewhere/name`` and leave a link to it."""
    target = folder / "elsewhere" / name
    target.parent.mkdir(exist_ok=True)
    (folder / relative).rename(target)
    (folder / relative).symlink_to(target, target_is_directory=target.is_dir())
    return target


# --- 1. schema values --------------------------------------------------------------------------


@case("schema", "min_usage_above_one", 1, "</Asset>", "wear:minUsage")
def _(folder):
    _author(folder, "/Asset", "wear:minUsage", "Float", 1.5)
    return _process(folder)


@case("schema", "max_below_min", 1, "</Asset>", "wear:minUsage", "wear:maxUsage")
def _(folder):
    _author(folder, "/Asset", "wear:minUsage", "Float", 0.6)
    _author(folder, "/Asset", "wear:maxUsage", "Float", 0.2)
    return _process(folder)


@case("schema", "negative_pattern_scale", 1, "</Asset>", "wear:patternScale")
def _(folder):
    _author(folder, "/Asset", "wear:patternScale", "Float", -0.25)
    return _process(folder)


@case("schema", "resolution_zero", 1, "</Asset>", "wear:resolution")
def _(folder):
    _author(folder, "/Asset", "wear:resolution", "Int", 0)
    return _process(folder)


@case("schema", "resolution_huge", 1, "</Asset>", "wear:resolution")
def _(folder):
    _author(folder, "/Asset", "wear:resolution", "Int", 2**31 - 1)
    return _process(folder)


@case("schema", "unknown_under_material", 1, "</Asset>", "wear:underMaterial", "marble")
def _(folder):
    _author(folder, "/Asset", "wear:underMaterial", "Token", "marble", uniform=True)
    return _process(folder)


@case("schema", "default_story_not_declared", 1, "</Asset>", "wear:defaultStory", "rushHour")
def _(folder):
    _author(folder, "/Asset", "wear:defaultStory", "Token", "rushHour", uniform=True)
    return _process(folder)


@case("schema", "default_story_escapes", 1, "</Asset>", "wear:defaultStory", "../x")
def _(folder):
    _author(folder, "/Asset", "wear:defaultStory", "Token", "../x", uniform=True)
    return _process(folder)


@case("schema", "story_escapes_the_folder", 1, "../x")
def _(folder):
    _declare_story(folder, "../x")
    return _process(folder)


@case("schema", "story_absolute_path", 1, "/tmp/evil")
def _(folder):
    _declare_story(folder, "/tmp/evil")
    return _process(folder)


@case("schema", "story_with_a_space", 1, "rush hour")
def _(folder):
    _declare_story(folder, "rush hour")
    return _process(folder)


@case("schema", "story_named_none", 1, "none")
def _(folder):
    _declare_story(folder, "none")
    return _process(folder)


@case("schema", "story_of_65_characters", 1, "s" * 65)
def _(folder):
    _declare_story(folder, "s" * 65)
    return _process(folder)


@case("schema", "paint_color_out_of_range", 1, "</Asset>", "wear:paintColor")
def _(folder):
    _author(folder, "/Asset", "wear:paintColor", "Color3f", Gf.Vec3f(2, 0, -1))
    return _process(folder)


@case("schema", "usage_scale_nan", 1, "</Asset>", "wear:story:quiet:usageScale")
def _(folder):
    _author(folder, "/Asset", "wear:story:quiet:usageScale", "Float", float("nan"))
    return _process(folder)


@case("schema", "negative_seed", 1, "</Asset>", "wear:seed")
def _(folder):
    _author(folder, "/Asset", "wear:seed", "Int", -5)
    return _process(folder)


@case("schema", "uv_set_with_prefix", 1, "</Asset>", "wear:uvSet")
def _(folder):
    _author(folder, "/Asset", "wear:uvSet", "Token", "primvars:st", uniform=True)
    return _process(folder)


# --- 2. attribute types ------------------------------------------------------------------------


@case("types", "string_usage_map", 1, "</Asset>", "wear:usageMap")
def _(folder):
    _author(folder, "/Asset", "wear:usageMap", "String", "./maps/default.png")
    return _process(folder)


@case("types", "float_paint_color", 1, "</Asset>", "wear:paintColor")
def _(folder):
    _author(folder, "/Asset", "wear:paintColor", "Float", 0.5)
    return _process(folder)


@case("types", "string_stairs_off", 1, "</Asset>", "wear:stairs")
def _(folder):
    _author(folder, "/Asset", "wear:stairs", "String", "off")
    return _process(folder)


@case("types", "float_resolution", 1, "</Asset>", "wear:resolution")
def _(folder):
    _author(folder, "/Asset", "wear:resolution", "Float", 32.7)
    return _process(folder)


@case("types", "string_usage_scale", 1, "</Asset>", "wear:story:quiet:usageScale")
def _(folder):
    _author(folder, "/Asset", "wear:story:quiet:usageScale", "String", "0.3")
    return _process(folder)


@case("types", "string_seed", 1, "</Asset/Block>", "wear:seed")
def _(folder):
    _author(folder, BLOCK, "wear:seed", "String", "7")
    return _process(folder)


@case("types", "double_min_usage_on_a_mesh", 1, "</Asset/Floor>", "wear:minUsage")
def _(folder):
    _author(folder, "/Asset/Floor", "wear:minUsage", "Double", 0.2)
    return _process(folder)


@case("types", "asset_under_material", 1, "</Asset>", "wear:underMaterial")
def _(folder):
    _author(folder, "/Asset", "wear:underMaterial", "Asset", Sdf.AssetPath("wood"))
    return _process(folder)


# --- 3. settings that exist only as time samples -----------------------------------------------


def _samples_only(name: str, type_name: str, value, prim: str = "/Asset"):
    def build(folder):
        _author(folder, prim, name, type_name, samples={1: value, 24: value})
        return _process(folder)

    return build


# (wear:story:<story>:usageScale may have only time samples: the story ages, test_aging.py)
for _name, _type, _value, _prim in (
    ("wear:minUsage", "Float", 0.2, "/Asset"),
    ("wear:paintColor", "Color3f", Gf.Vec3f(0.5, 0.5, 0.5), BLOCK),
    ("wear:usageMap", "Asset", Sdf.AssetPath("./maps/default.png"), "/Asset"),
    ("wear:story:busy:usageMap", "Asset", Sdf.AssetPath("./maps/busy.png"), "/Asset"),
    ("wear:resolution", "Int", 16, "/Asset"),
    ("wear:stairs", "Bool", True, "/Asset"),
):
    case("time_samples", _name.replace(":", "_"), 1, f"<{_prim}>", _name, "time samples")(
        _samples_only(_name, _type, _value, _prim)
    )


def _samples_beside_a_default(name: str, type_name: str, value, prim: str = "/Asset"):
    def build(folder):
        _author(folder, prim, name, type_name, default=value, samples={1: value, 24: value})
        return _process(folder)

    return build


# time samples beside a default: only a story's usageScale may vary in time
for _name, _type, _value, _prim in (
    ("wear:seed", "Int", 3, "/Asset"),
    ("wear:resolution", "Int", 16, "/Asset"),
    ("wear:story:busy:usageMap", "Asset", Sdf.AssetPath("./maps/busy.png"), "/Asset"),
    ("wear:minUsage", "Float", 0.2, BLOCK),
):
    case(
        "time_sampled", _name.replace(":", "_"), 1, f"<{_prim}>", _name, "remove the time samples"
    )(_samples_beside_a_default(_name, _type, _value, _prim))


# --- 4. usage maps -----------------------------------------------------------------------------


@case("maps", "missing_file", 1, "</Asset", "wear:story:busy:usageMap", "missing.png")
def _(folder):
    _use_map(folder, "./maps/missing.png")
    return _process(folder)


@case("maps", "a_folder", 1, "wear:story:busy:usageMap", "maps/painted.png")
def _(folder):
    (folder / "maps" / "painted.png").mkdir()
    _use_map(folder, "./maps/painted.png")
    return _process(folder)


@case("maps", "named_pipe", 1, "wear:story:busy:usageMap", "busy.png")
def _(folder):
    (folder / "maps" / "busy.png").unlink()
    os.mkfifo(folder / "maps" / "busy.png")
    return _process(folder)


@case("maps", "dev_zero_by_link", 1, "wear:story:busy:usageMap", "busy.png", memory_cap=True)
def _(folder):
    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero on this machine")
    (folder / "maps" / "busy.png").unlink()
    (folder / "maps" / "busy.png").symlink_to("/dev/zero")
    return _process(folder)


@case("maps", "empty_file", 1, "wear:story:busy:usageMap", "busy.png")
def _(folder):
    (folder / "maps" / "busy.png").write_bytes(b"")
    return _process(folder)


@case("maps", "random_bytes_named_png", 1, "wear:story:busy:usageMap", "busy.png")
def _(folder):
    (folder / "maps" / "busy.png").write_bytes(random.Random(7).randbytes(4096))
    return _process(folder)


@case("maps", "nan_and_inf_exr", 1, "wear:story:busy:usageMap", "busy.exr")
def _(folder):
    pixels = np.full((16, 16), 0.5, np.float32)
    pixels[2, 3], pixels[9, 9] = np.nan, np.inf
    _write_exr(folder / "maps" / "busy.exr", pixels)
    _use_map(folder, "./maps/busy.exr")
    return _process(folder)


@case("maps", "header_of_20000_squared", 1, "wear:story:busy:usageMap", "huge.png", "20000")
def _(folder):
    _png_header(folder / "maps" / "huge.png", 20000, 20000)
    _use_map(folder, "./maps/huge.png")
    return _process(folder)


@case("maps", "relative_path_only_found_from_the_cwd", 1, "wear:story:busy:usageMap", "painted")
def _(folder):
    # the run's current folder (see the test) holds painted/busy.png, the layer's folder not:
    # usage maps resolve against their layer, never the current folder
    (folder.parent / "cwd" / "painted").mkdir(parents=True)
    write_usage_map(folder.parent / "cwd" / "painted" / "busy.png", centre=(0.2, 0.8))
    _use_map(folder, "painted/busy.png")
    return _process(folder)


@case("maps", "dangling_link", 1, "wear:story:busy:usageMap", "busy.png")
def _(folder):
    (folder / "maps" / "busy.png").unlink()
    (folder / "maps" / "busy.png").symlink_to(folder / "maps" / "gone.png")
    return _process(folder)


# contract (textures.read_usage_map): float values outside [0, 1] are clamped, with a warning
@case("maps", "float_values_beyond_one", 0, warning=("busy.exr", "clamped"))
def _(folder):
    _write_exr(
        folder / "maps" / "busy.exr", np.linspace(-0.5, 3, 256, dtype=np.float32).reshape(16, 16)
    )
    _use_map(folder, "./maps/busy.exr")
    return _process(folder)


# --- 5. meshes ---------------------------------------------------------------------------------


@case("meshes", "nan_points", 1, "</Asset/Block>", "WearNonFinitePoints")
def _(folder):
    _set_block_points(folder, lambda p: np.where(np.arange(len(p))[:, None] == 3, np.nan, p))
    return _process(folder)


@case("meshes", "points_near_float32_max", 1, "</Asset/Block>", "WearPointsOutOfRange")
def _(folder):
    _set_block_points(folder, lambda p: p * 3e38)
    return _process(folder)


@case("meshes", "transform_scale_1e30", 1, "</Asset/Block>", "WearPointsOutOfRange")
def _(folder):
    with _editing(folder) as stage:
        UsdGeom.Xformable(stage.GetPrimAtPath(BLOCK)).AddScaleOp().Set(Gf.Vec3f(1e30))
    return _process(folder)


@case("meshes", "zero_area_triangles_only", 1, "</Asset/Block>", "WearDegenerateMesh")
def _(folder):
    _set_block_points(folder, lambda p: p * [1.0, 0.0, 0.0])  # every face flat on the x axis
    return _process(folder)


@case("meshes", "no_faces", 1, "</Asset/Block>")
def _(folder):
    with _editing(folder) as stage:
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK))
        mesh.GetFaceVertexCountsAttr().Set([])
        mesh.GetFaceVertexIndicesAttr().Set([])
    return _process(folder)


@case("meshes", "index_past_the_points", 1, "</Asset/Block>", "WearBadTopology")
def _(folder):
    with _editing(folder) as stage:
        indices = UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).GetFaceVertexIndicesAttr()
        indices.Set([999, *list(indices.Get())[1:]])
    return _process(folder)


@case("meshes", "hole_index_past_the_faces", 1, "</Asset/Block>", "WearBadTopology")
def _(folder):
    with _editing(folder) as stage:
        UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).CreateHoleIndicesAttr([2, 42])
    return _process(folder)


@case("meshes", "every_face_a_hole", 1, "</Asset/Block>", "WearDegenerateMesh")
def _(folder):
    with _editing(folder) as stage:
        UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).CreateHoleIndicesAttr(list(range(6)))
    return _process(folder)


# contract (geometry code WearTimeSampledPoints, a warning): points only as time samples bake
# their earliest sample
@case("meshes", "time_sampled_points", 0, warning=("/Asset/Block", "WearTimeSampledPoints"))
def _(folder):
    with _editing(folder) as stage:
        points = UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).GetPointsAttr()
        rest = points.Get()
        points.Clear()
        points.Set(rest, 1)
        points.Set([p + Gf.Vec3f(0, 0, 1) for p in rest], 24)
    return _process(folder)


# contract (geometry code WearDegenerateTriangles, a warning): faces of fewer than three
# vertices are dropped, the rest is baked
@case("meshes", "faces_of_two_vertices", 0, warning=("/Asset/Block", "WearDegenerateTriangles"))
def _(folder):
    with _editing(folder) as stage:
        UsdGeom.Mesh(stage.GetPrimAtPath(BLOCK)).GetFaceVertexCountsAttr().Set([4] * 5 + [2, 2])
    return _process(folder)


@case("meshes", "wear_root_with_only_guide_meshes", 1, "</Guides>")
def _(folder):
    with _editing(folder) as stage:
        root = UsdGeom.Xform.Define(stage, "/Guides").GetPrim()
        guide = define_box(stage, "/Guides/Helper", (1, 1, 1), (5, 0, 0))
        UsdGeom.Imageable(guide).CreatePurposeAttr(UsdGeom.Tokens.guide)
        settings.apply_wear(root)
    return _process(folder)


@case("meshes", "wear_root_with_no_meshes", 1, "</Empty>")
def _(folder):
    with _editing(folder) as stage:
        settings.apply_wear(UsdGeom.Xform.Define(stage, "/Empty").GetPrim())
    return _process(folder)


@case("meshes", "wear_api_on_a_lone_empty_mesh", 1, "</Lone>")
def _(folder):
    with _editing(folder) as stage:
        settings.apply_wear(UsdGeom.Mesh.Define(stage, "/Lone").GetPrim())
    return _process(folder)


# --- 6. UVs (every failing fixture sets wear:autoUV = 0 on its mesh) ---------------------------


@case("uvs", "no_uvs", 1, "</Asset/Block>", "WearMissingUVs")
def _(folder):
    with _editing(folder) as stage:
        mesh = stage.GetPrimAtPath(BLOCK)
        UsdGeom.PrimvarsAPI(mesh).RemovePrimvar("st")
        _no_auto_uv(mesh)
    return _process(folder)


@case("uvs", "across_a_tile_border", 1, "</Asset/Block>", "WearUVOutOfRange", "1001, 1002")
def _(folder):
    uvs = _block_uvs(folder)
    uvs[1, 0] += 1.0  # face 0 spans tiles 1001 and 1002: no UDIM layout (a tile of its own is)
    _set_block_uvs(folder, uvs)
    return _process(folder)


@case("uvs", "all_identical", 1, "</Asset/Block>", "WearZeroUVArea")
def _(folder):
    _set_block_uvs(folder, [(0.5, 0.5)] * 24)
    return _process(folder)


@case("uvs", "nan", 1, "</Asset/Block>", "WearUVOutOfRange")
def _(folder):
    uvs = _block_uvs(folder)
    uvs[5] = np.nan
    _set_block_uvs(folder, uvs)
    return _process(folder)


@case("uvs", "face_varying_count_short", 1, "</Asset/Block>", "WearBadPrimvar")
def _(folder):
    _set_block_uvs(folder, _block_uvs(folder)[:5])
    return _process(folder)


@case("uvs", "uniform_with_a_value_per_corner", 1, "</Asset/Block>", "WearBadPrimvar")
def _(folder):
    _set_block_uvs(folder, _block_uvs(folder), UsdGeom.Tokens.uniform)
    return _process(folder)


@case("uvs", "float3_uvs", 1, "</Asset/Block>", "primvars:st")
def _(folder):
    with _editing(folder) as stage:
        mesh = stage.GetPrimAtPath(BLOCK)
        primvars = UsdGeom.PrimvarsAPI(mesh)
        uvs = np.array(primvars.GetPrimvar("st").Get())
        primvars.RemovePrimvar("st")
        primvar = primvars.CreatePrimvar(
            "st", Sdf.ValueTypeNames.Float3Array, UsdGeom.Tokens.faceVarying
        )
        primvar.Set([Gf.Vec3f(float(u), float(v), 0.0) for u, v in uvs])
        _no_auto_uv(mesh)
    return _process(folder)


# contract (validate rule WearUVOverlap, a warning: "process bakes the wear mesh anyway"):
# overlapping islands share texels, nothing refuses them
@case("uvs", "overlapping", 0)
def _(folder):
    uvs = _block_uvs(folder)
    _set_block_uvs(folder, [(0.1, 0.1), (0.4, 0.1), (0.4, 0.4), (0.1, 0.4)] * (len(uvs) // 4))
    return _process(folder)


# --- 7. composition ----------------------------------------------------------------------------


@case("composition", "missing_sublayer", 1, "missing_sub.usda")
def _(folder):
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    layer.subLayerPaths.append("./missing_sub.usda")
    assert layer.Save()
    return _process(folder)


@case("composition", "missing_reference", 1, "missing_ref.usda", "</Asset/Prop>")
def _(folder):
    with _editing(folder) as stage:
        stage.DefinePrim("/Asset/Prop").GetReferences().AddReference("./missing_ref.usda")
    return _process(folder)


@case("composition", "reference_to_a_missing_prim", 1, "part.usda", "</Nope>")
def _(folder):
    (folder / "part.usda").write_text(
        '#usda 1.0\n(\n    defaultPrim = "Part"\n)\ndef Xform "Part"\n{\n}\n'
    )
    with _editing(folder) as stage:
        stage.DefinePrim("/Asset/Prop").GetReferences().AddReference("./part.usda", "/Nope")
    return _process(folder)


@case("composition", "payload_of_a_missing_file", 1, "missing_payload.usda")
def _(folder):
    with _editing(folder) as stage:
        stage.DefinePrim("/Asset/Heavy").GetPayloads().AddPayload("./missing_payload.usda")
    return _process(folder)


@case("composition", "sublayer_of_junk", 1, "junk_sub.usda")
def _(folder):
    (folder / "junk_sub.usda").write_bytes(b"#usda 1.0\n" + random.Random(3).randbytes(300))
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    layer.subLayerPaths.append("./junk_sub.usda")
    assert layer.Save()
    return _process(folder)


@case("composition", "sublayer_cycle", 1, "loop.usda")
def _(folder):
    (folder / "loop.usda").write_text("#usda 1.0\n(\n    subLayers = [@./shot.usda@]\n)\n")
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    layer.subLayerPaths.append("./loop.usda")
    assert layer.Save()
    return _process(folder)


@case("composition", "reference_cycle", 1, "ping.usda")
def _(folder):
    for name, other in (("ping", "pong"), ("pong", "ping")):
        (folder / f"{name}.usda").write_text(
            f'#usda 1.0\n(\n    defaultPrim = "P"\n)\n'
            f'def Xform "P" (\n    prepend references = @./{other}.usda@\n)\n{{\n}}\n'
        )
    with _editing(folder) as stage:
        stage.DefinePrim("/Asset/Prop").GetReferences().AddReference("./ping.usda")
    return _process(folder)


# contract (output_contract.md, Instances): a wear root inside an instance is de-instanced in
# the overlay and gets wear of its own
@case("composition", "wear_root_inside_an_instance", 0)
def _(folder):
    asset = Usd.Stage.CreateNew(str(folder / "chair.usda"))
    UsdGeom.SetStageUpAxis(asset, "Z")
    root = UsdGeom.Xform.Define(asset, "/Chair").GetPrim()
    asset.SetDefaultPrim(root)
    define_box(asset, "/Chair/Seat", (1, 1, 0.2), (0, 0, 0.5))
    settings.apply_wear(root, usage_map="./maps/default.png", resolution=16)
    asset.GetRootLayer().Save()
    with _editing(folder) as stage:
        chair = UsdGeom.Xform.Define(stage, "/Set/Chair_0").GetPrim()
        chair.GetReferences().AddReference("./chair.usda")
        chair.SetInstanceable(True)
        UsdGeom.XformCommonAPI(chair).SetTranslate((6, 0, 0))
    return _process(folder)


# --- 8. files and folders ----------------------------------------------------------------------


@case(
    "files",
    "a_folder_where_the_overlay_goes",
    2,
    "other.wear.usda",
    outputs=((OVERLAY, TEXTURES), ("other.wear.usda", "other_wear")),
)
def _(folder):
    (folder / "other.wear.usda").mkdir()
    return _process(folder, "-o", str(folder / "other.wear.usda"))


# contract (pipeline.run.author_output): a corrupt overlay is written anew, its old bytes kept
# as shot.wear.usda.corrupt, with a warning
@case("files", "corrupt_existing_overlay", 0, warning=("shot.wear.usda",))
def _(folder):
    (folder / OVERLAY).write_bytes(b"#usda 1.0\n(\n  this is { not usd\n")
    return _process(folder)


@case("files", "cache_dir_is_a_file", 2, "cache_file")
def _(folder):
    (folder / "cache_file").write_bytes(b"x")
    return _process(folder, "--cache-dir", str(folder / "cache_file"))


@case("files", "texture_folder_is_a_file", 2, "other_wear", outputs=(("other.wear.usda", ""),))
def _(folder):
    (folder / "other_wear").write_bytes(b"not a folder")
    return _process(folder, "-o", str(folder / "other.wear.usda"))


@case("files", "read_only_texture_folder", 3, "shot_wear")
def _(folder):
    if os.geteuid() == 0:
        pytest.skip("running as root: chmod cannot make a folder read-only")
    for path in (folder / TEXTURES).rglob("*"):
        if path.is_dir():
            path.chmod(0o555)
    (folder / TEXTURES).chmod(0o555)
    return _process(folder, "--force")


# contract (output_contract.md, Textures): a story may be 64 characters; file names stay short
@case("files", "story_of_64_characters_and_a_long_mesh_name", 0)
def _(folder):
    deep = "/Asset/" + "/".join(f"Very_long_group_name_number_{i:02d}" for i in range(8))
    with _editing(folder) as stage:
        define_box(
            stage, deep + "/Mesh_with_a_long_name_as_exported_by_a_dcc", (1, 1, 1), (3, 0, 0)
        )
        settings.apply_story(stage.GetPrimAtPath("/Asset"), "s" * 64)
    return _process(folder)


@case(
    "files",
    "usda_header_then_random_bytes",
    1,
    "junk.usda",
    outputs=(("junk.wear.usda", "junk_wear"),),
)
def _(folder):
    (folder / "junk.usda").write_bytes(b"#usda 1.0\n" + random.Random(0).randbytes(500))
    return ["process", str(folder / "junk.usda"), "--rays", "4"]


@case(
    "files",
    "stage_does_not_exist",
    2,
    "nosuch.usda",
    outputs=(("nosuch.wear.usda", "nosuch_wear"),),
)
def _(folder):
    return ["process", str(folder / "nosuch.usda"), "--rays", "4"]


@case("files", "stage_is_a_folder", 2, "scene.usda", outputs=(("scene.wear.usda", "scene_wear"),))
def _(folder):
    (folder / "scene.usda").mkdir()
    return ["process", str(folder / "scene.usda"), "--rays", "4"]


@case("files", "empty_stage_file", 1, "empty.usda", outputs=(("empty.wear.usda", "empty_wear"),))
def _(folder):
    (folder / "empty.usda").write_bytes(b"")  # not even a header: USD cannot open it
    return ["process", str(folder / "empty.usda"), "--rays", "4"]


@case("files", "overlay_is_the_source", 2, "shot.usda")
def _(folder):
    return _process(folder, "-o", str(folder / SHOT))


# --- 9. symlinks -------------------------------------------------------------------------------


@case("symlinks", "root_folder_linked_outside", 2, "shot_wear/Asset")
def _(folder):
    (_move_aside(folder, f"{TEXTURES}/Asset", "Asset") / "keep.png").write_bytes(b"theirs")
    return _process(folder, "--force")


@case("symlinks", "story_folder_linked_outside", 2, "shot_wear/Asset/busy")
def _(folder):
    _move_aside(folder, f"{TEXTURES}/Asset/busy", "busy")
    return _process(folder, "--force")


@case("symlinks", "texture_file_linked_outside", 2, "Block")
def _(folder):
    texture = next(p for p in _textures(folder) if p.name.startswith("Block"))
    _move_aside(folder, texture.relative_to(folder).as_posix(), "victim.png")
    return _process(folder, "--force")


# contract (output_contract.md, Textures): deletes only files usdwear proves it wrote, never
# through a link; a crafted overlay naming other files is no proof, and the run goes on
@case("symlinks", "crafted_overlay_names_files_through_a_link", 0)
def _(folder):
    (folder / "shared_target").mkdir()
    (folder / "shared_target" / "X.0123456789ab.baseColor.png").write_bytes(b"shared")
    (folder / "shared").symlink_to(folder / "shared_target", target_is_directory=True)
    (folder / "maps" / "Notes.0123456789ab.todo.png").write_bytes(b"artist notes")
    text = (folder / OVERLAY).read_text()
    first, second = (f"{p.relative_to(folder).as_posix()}" for p in _textures(folder)[:2])
    text = text.replace(f"@./{first}@", "@./shared/X.0123456789ab.baseColor.png@")
    text = text.replace(f'"{first}"', '"shared/X.0123456789ab.baseColor.png"')
    text = text.replace(f"@./{second}@", "@./maps/Notes.0123456789ab.todo.png@")
    text = text.replace(f'"{second}"', '"maps/Notes.0123456789ab.todo.png"')
    assert "shared/X" in text and "Notes" in text
    (folder / OVERLAY).write_text(text)
    return _process(folder, "--force")


# contract (output_folder docs): shot_wear may be a link to farm storage; it is written into,
# and another show's usdwear-named files there are not swept
@case(
    "symlinks",
    "texture_folder_linked_to_another_shows_folder",
    0,
    foreign=("farm/Asset/busy/Floor.0123456789ab.baseColor.png",),
)
def _(folder):
    theirs = folder / "farm" / "Asset" / "busy" / "Floor.0123456789ab.baseColor.png"
    theirs.parent.mkdir(parents=True)
    theirs.write_bytes(b"another show's")
    shutil.rmtree(folder / TEXTURES)
    (folder / TEXTURES).symlink_to(folder / "farm", target_is_directory=True)
    return _process(folder)


@case("symlinks", "active_lock_planted_as_a_link", 2, ".active.lock")
def _(folder):
    (folder / TEXTURES / ".active.lock").unlink()
    (folder / TEXTURES / ".active.lock").symlink_to(folder / "created_by_usdwear")
    return _process(folder)


@case("symlinks", "overlay_lock_planted_as_a_link", 2, ".shot.wear.usda.lock")
def _(folder):
    (folder / TEXTURES / ".shot.wear.usda.lock").unlink()
    (folder / TEXTURES / ".shot.wear.usda.lock").symlink_to(folder / "created_by_usdwear")
    return _process(folder, "--force")


@case("symlinks", "default_cache_linked_outside", 2, ".cache")
def _(folder):
    _move_aside(folder, f"{TEXTURES}/.cache", "cache")
    return _process(folder, "--force")


# contract (textures.read_usage_map): a usage map may be a link to a regular file; the same
# bytes are the same inputs, so nothing is re-derived
@case("symlinks", "usage_map_linked_to_a_regular_file", 0)
def _(folder):
    _move_aside(folder, "maps/busy.png", "busy.png")
    return _process(folder)


# --- 10. the command line and apply -o ---------------------------------------------------------


def _apply(folder: Path, *flags: str, stage: str = SHOT) -> list[str]:
    return ["apply", "/Asset", str(folder / stage), *flags]


@case("cli", "apply_output_onto_a_usage_map", 2, "maps/default.png")
def _(folder):
    return _apply(folder, "--seed", "3", "-o", str(folder / "maps" / "default.png"))


@case("cli", "apply_output_onto_a_sublayer", 2, "sub.usda")
def _(folder):
    (folder / "sub.usda").write_text("#usda 1.0\n")
    layer = Sdf.Layer.FindOrOpen(str(folder / SHOT))
    layer.subLayerPaths.append("./sub.usda")
    assert layer.Save()
    return _apply(folder, "--seed", "3", "-o", str(folder / "sub.usda"))


@case("cli", "apply_uv_set_with_a_newline", 2, "--uv-set")
def _(folder):
    return _apply(folder, "--uv-set", "st\nfoo")


@case("cli", "apply_story_escaping_the_folder", 2, "../x")
def _(folder):
    return _apply(folder, "--story", "../x")


@case("cli", "apply_on_a_missing_prim", 2, "/NoSuchPrim")
def _(folder):
    return ["apply", "/NoSuchPrim", str(folder / SHOT), "--seed", "3"]


@case("cli", "apply_on_a_usdz", 2, "shot.usdz", "usdz")
def _(folder):
    assert UsdUtils.CreateNewUsdzPackage(str(folder / SHOT), str(folder / "shot.usdz"))
    return _apply(folder, "--seed", "3", stage="shot.usdz")


@case("cli", "apply_resolution_5", 2, "--resolution")
def _(folder):
    return _apply(folder, "--resolution", "5")


@case("cli", "process_rays_0", 2, "--rays")
def _(folder):
    return ["process", str(folder / SHOT), "--rays", "0"]


@case("cli", "process_jobs_0", 2, "--jobs")
def _(folder):
    return _process(folder, "--jobs", "0")


@case("cli", "process_story_none", 2, "--story none")
def _(folder):
    return _process(folder, "--story", "none")


@case("cli", "process_story_unknown", 2, "--story rushHour")
def _(folder):
    return _process(folder, "--story", "rushHour")


@case("cli", "process_only_a_missing_prim", 2, "/NoSuchPrim")
def _(folder):
    return _process(folder, "--only", "/NoSuchPrim")


@case("cli", "process_resolution_5", 2, "--resolution")
def _(folder):
    return _process(folder, "--resolution", "5")


# --- the check ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def processed_shot(tmp_path_factory) -> Path:
    """The shot every case copies, processed once (wear:resolution 16, 4 rays)."""
    folder = tmp_path_factory.mktemp("adversarial") / "shot"
    shot = write_floor_and_block(folder)
    with _editing(folder) as stage:
        settings.apply_wear(stage.GetPrimAtPath("/Asset"), resolution=16)
    assert main(["process", str(shot), "--rays", "4"]) == 0
    assert len(_textures(folder)) == 8
    return folder


def _state(path: Path) -> str:
    """What ``path`` is, without following a final link or opening a FIFO or device."""
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return "missing"
    if stat.S_ISLNK(info.st_mode):
        return f"link -> {os.readlink(path)}"
    if stat.S_ISDIR(info.st_mode):
        return "folder"
    if not stat.S_ISREG(info.st_mode):
        return stat.filemode(info.st_mode)
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _inside(relative: str, prefixes) -> bool:
    return any(relative == p or relative.startswith(p + "/") for p in prefixes)


def _tree(folder: Path, excluded) -> dict[str, str]:
    """relative path -> :func:`_state` of everything under ``folder`` (links not followed)."""
    found = {}
    for here, folders, files in os.walk(folder):
        for name in folders + files:
            relative = (Path(here) / name).relative_to(folder).as_posix()
            if not _inside(relative, excluded):
                found[relative] = _state(Path(here) / name)
        folders[:] = [
            f for f in folders if not _inside(f"{Path(here, f).relative_to(folder)}", excluded)
        ]
    return found


def _output_paths(folder: Path, outputs) -> set[str]:
    """The overlays (and their kept-aside ``.corrupt`` and hand-``.edited`` copies) and texture
    folders, lexical
    and as they resolve when inside the case folder."""
    paths = set()
    for overlay, textures in outputs:
        paths |= {overlay, overlay + ".corrupt", overlay + ".edited"}
        if not textures:
            continue
        paths.add(textures)
        real = Path(os.path.realpath(folder / textures))
        if real.is_relative_to(folder.resolve()):
            paths.add(real.relative_to(folder.resolve()).as_posix())
    return paths


def _orphans(folder: Path, overlay: str, textures: str, foreign) -> set[str]:
    """Texture files (not hidden, not in .cache, no links) the overlay on disk does not name."""
    root = folder / textures
    if not textures or not root.is_dir():
        return set()
    on_disk = set()
    for here, folders, files in os.walk(os.path.realpath(root)):
        folders[:] = [f for f in folders if not f.startswith(".")]
        for name in files:
            path = Path(here) / name
            if not name.startswith(".") and not path.is_symlink() and path.is_file():
                on_disk.add(os.path.realpath(path))
    referenced = set()
    if (folder / overlay).is_file():
        layer = Sdf.Layer.OpenAsAnonymous(str(folder / overlay))
        text = layer.ExportToString() if layer else ""
        for asset in re.findall(r"asset inputs:file = @([^@]+)@", text):
            referenced.add(os.path.realpath((folder / overlay).parent / asset))
    theirs = {os.path.realpath(folder / f) for f in foreign}
    return {os.path.relpath(p, folder) for p in on_disk - referenced - theirs}


@contextlib.contextmanager
def _fifos_never_opened(folder: Path):
    """Yield a list that gets the FIFOs under ``folder`` someone opened for reading. A writer
    knocks every 20 ms (a non-blocking open fails unless a reader waits), so a reader that
    would block forever is let through and reported instead of hanging the suite."""
    fifos = [p for p in folder.rglob("*") if not p.is_symlink() and p.is_fifo()]
    opened: list[str] = []
    done = threading.Event()

    def knock():
        while not done.wait(0.02):
            for fifo in fifos:
                try:
                    os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
                    opened.append(fifo.name)
                except OSError:
                    pass

    thread = threading.Thread(target=knock, daemon=True)
    if fifos:
        thread.start()
    try:
        yield opened
    finally:
        done.set()
        if fifos:
            thread.join()


@contextlib.contextmanager
def _address_space_cap(enabled: bool, headroom: int = 3 << 30):
    """A MemoryError after ``headroom`` more bytes of address space instead of a machine
    swapping to death (a reader of /dev/zero)."""
    if not enabled:
        yield
        return
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    with open("/proc/self/statm") as statm:
        used = int(statm.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    resource.setrlimit(resource.RLIMIT_AS, (used + headroom, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def _run(argv: list[str]) -> int:
    try:  # -q: a slow case's farm-log progress lines are not what the cases check
        return main([*argv, "-q"])
    except SystemExit as exit:  # argparse refuses some flags before main can
        return int(exit.code)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_malformed_input_is_one_named_error_and_loses_nothing(
    case, processed_shot, tmp_path, monkeypatch, capsys, caplog
):
    folder = tmp_path / "shot"
    shutil.copytree(processed_shot, folder, symlinks=True)
    (tmp_path / "cwd").mkdir(exist_ok=True)
    monkeypatch.chdir(tmp_path / "cwd")
    argv = case.build(folder)
    outputs = {(OVERLAY, TEXTURES), *case.outputs}
    excluded = _output_paths(folder, outputs)
    sources = _tree(folder, excluded)
    overlays = {overlay: _state(folder / overlay) for overlay, _ in outputs}
    foreign = {path: _state(folder / path) for path in case.foreign}
    capsys.readouterr()
    caplog.clear()

    with _fifos_never_opened(folder) as opened, _address_space_cap(case.memory_cap):
        code = _run(argv)
    err = capsys.readouterr().err

    command = argv[0]
    prefix = f"usdwear {command}: error: "
    lines = [line for line in err.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith(prefix)]
    problems = []
    if code != case.code:
        problems.append(f"exit code {code}, expected {case.code}")
    if "Traceback" in err:
        problems.append("a traceback on stderr")
    stray = [line for line in lines if not line.startswith((prefix, "usage: ", "  "))]
    if stray:
        problems.append(f"stderr lines that are no one-line error: {stray[:3]}")
    if case.code != 0:
        if not errors:
            problems.append("no error line")
        missing = [w for w in case.words if not any(w in line for line in errors)]
        if missing:
            problems.append(f"the error does not name {missing}")
    elif errors:
        problems.append("error lines for an input the contract accepts")
    if case.warning:
        warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
        if not any(all(w in message for w in case.warning) for message in warned):
            problems.append(f"no warning naming {list(case.warning)} (warnings: {warned[:3]})")
    if opened:
        problems.append(f"opened the FIFO {opened[0]} for reading (it would block forever)")

    after = _tree(folder, excluded)
    changed = sorted(p for p in sources.keys() | after.keys() if sources.get(p) != after.get(p))
    if changed:
        problems.append(f"source files changed: {changed[:5]}")
    touched = [p for p, state in foreign.items() if _state(folder / p) != state]
    if touched:
        problems.append(f"someone else's files changed: {touched}")
    if case.code != 0 or code != 0:
        replaced = [o for o, state in overlays.items() if _state(folder / o) != state]
        if replaced:
            problems.append(f"a failed run changed the overlay: {replaced}")
    else:
        overlay = folder / case.outputs[0][0]
        if not (overlay.is_file() and Sdf.Layer.OpenAsAnonymous(str(overlay))):
            problems.append(f"no readable overlay {overlay.name} after a run that succeeded")
    for overlay, textures in sorted(outputs):
        orphans = _orphans(folder, overlay, textures, case.foreign)
        if orphans:
            problems.append(f"textures {overlay} does not reference: {sorted(orphans)[:3]}")

    first = errors[0] if errors else (lines[0] if lines else "")
    assert not problems, f"{'; '.join(problems)} [exit {code}; stderr: {first!r}]"
