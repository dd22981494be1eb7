"""The output contract of ``usdwear process``, defined once: names, keys and wiring.

Everything a reader of the output needs to know about its shape lives here — where the
overlay and its textures go, how materials, collections and texture files are named, which
``customData`` keys hold the provenance, how the four texture channels are wired into a
UsdPreviewSurface (the universal ``outputs:surface``) and how the same files are wired into a
MaterialX OpenPBR network (``outputs:mtlx:surface``). :mod:`usdwear.output.author` writes by
it, :mod:`usdwear.validate` checks by it; neither spells a name of its own.
See ``docs/output_contract.md``.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from pathlib import Path, PurePosixPath
from typing import NamedTuple

from pxr import Sdf, UsdShade

from usdwear.arrays.udim import TILE_NUMBER, UDIM_TOKEN, tile_files
from usdwear.usd import uv_sets

# --- provenance keys -------------------------------------------------------------------------
#: key of usdwear's dictionary in ``customLayerData`` (overlay) and ``customData`` (materials)
PROVENANCE_KEY = "usdwear"
#: key of the inputs record (JSON) in a material's ``customData.usdwear``
INPUTS_RECORD_KEY = "inputsRecord"
#: key of the UDIM tiles (int[]) in a material's ``customData.usdwear``, for a mesh laid out
#: in tiles: its ``textures`` then hold ``<UDIM>`` paths, one file per tile listed here
TILES_KEY = "tiles"
#: key of an aging story's per-time-code records in a material's ``customData.usdwear``:
#: ``{time code key: {inputsHash, inputsRecord, textures}}`` (:func:`time_code_key`)
TIME_SAMPLES_KEY = "timeSamples"
#: the source root layer's time metadata the overlay (its root layer from then on) copies,
#: so stage times and the overlay's ``inputs:file`` samples mean the same frames
TIME_METADATA = ("timeCodesPerSecond", "framesPerSecond", "startTimeCode", "endTimeCode")


def time_code_key(time: float) -> str:
    """A time code as a ``customData`` key: the shortest text that reads back as the same
    float (``1.0``, ``50.0``, ``12.5``)."""
    return repr(float(time))


def time_code_of(key: str) -> float:
    """The time code a :func:`time_code_key` names."""
    return float(key)


# --- prims -------------------------------------------------------------------------------------
#: scope under each wear root holding one scope of materials per story
MATERIALS_SCOPE = "WearMaterials"
#: prefix of the collection (and binding) names on a wear root, one per wear mesh
COLLECTION_PREFIX = "wear_"
#: name of the primvar reader inside each wear material
TEXCOORD_READER = "TexCoordReader"
#: the UV set of a mesh with automatic UVs (wear:autoUV, usdwear.usd.uv_sets): the overlay
#: authors it on the mesh as ``primvars:wear:st``, its wear materials read it
AUTO_UV_SET = uv_sets.AUTO_UV_SET
SURFACE_SHADER = "PreviewSurface"
#: material purposes the wear binding is authored for (UsdShade's standard three)
MATERIAL_PURPOSES = (UsdShade.Tokens.allPurpose, UsdShade.Tokens.preview, UsdShade.Tokens.full)

# --- texture files -----------------------------------------------------------------------------
#: channel name -> (texture kind for usdwear.files.textures, PNG bit depth)
TEXTURE_CHANNELS = {
    "baseColor": ("color", 8),
    "roughness": ("data", 8),
    "normal": ("normal", 16),
    "occlusion": ("data", 8),
}
#: channels a material has only when it needs them: ``metallic`` where the asset's own
#: material wears (``wear:finish`` / ``wear:underMaterial = bound``); without it
#: UsdPreviewSurface ``metallic`` and OpenPBR ``base_metalness`` are the constant 0.
#: ``opacity`` where such a material is not opaque (an opacity texture, or a constant below
#: 1: glass, a cut-out); without it both surfaces keep their default, opaque
OPTIONAL_CHANNELS = {"metallic": ("data", 8), "opacity": ("data", 8)}
#: channel -> the :class:`usdwear.wear.layers.base.Surface` field it is written from (the
#: normal map is derived from the surface's height and artist normal, usdwear.wear.relief)
SURFACE_CHANNELS = {
    "baseColor": "base_color",
    "roughness": "roughness",
    "occlusion": "occlusion",
    "metallic": "metallic",
    "opacity": "opacity",
}
#: every channel's (kind, PNG bit depth)
CHANNEL_KINDS = {**TEXTURE_CHANNELS, **OPTIONAL_CHANNELS}
#: channel -> EXR pixel type (``--format exr``): half, but float for normals, whose 16-bit PNG
#: precision half's 11 bits in [0.5, 1) would not keep (they store n * 0.5 + 0.5, as PNG does)
EXR_BIT_DEPTHS = {
    channel: "float" if kind == "normal" else "half"
    for channel, (kind, _bits) in CHANNEL_KINDS.items()
}
#: hex digits of the inputs hash in a texture's name
HASH_CHARS = 12
#: ``<mesh_id>.<hash12>.<channel>[.<tile>].<ext>``: the only file names usdwear writes for
#: textures (``<tile>``: a UDIM tile number 1001-1100, for a mesh laid out in UDIM tiles)
TEXTURE_NAME = re.compile(
    rf"^[A-Za-z0-9_]+\.[0-9a-f]{{12}}\.[A-Za-z]+(\.{TILE_NUMBER})?\.(png|exr|tx)$"
)
#: in a texture folder: the shared lock of every run writing into it
ACTIVE_LOCK = ".active.lock"
#: the bake and pattern caches' folder inside a texture folder (default location)
CACHE_FOLDER = ".cache"
#: suffixes of the layers an overlay (or a sibling overlay) may have
LAYER_SUFFIXES = (".usda", ".usdc", ".usd")


class Wiring(NamedTuple):
    """How one texture channel reaches the UsdPreviewSurface."""

    shader: str  # UsdUVTexture prim name inside the material
    surface_input: str
    input_type: Sdf.ValueTypeName
    output: str  # UsdUVTexture output
    output_type: Sdf.ValueTypeName
    #: ``sourceColorSpace`` for PNG (sRGB-encoded colour) and for EXR (linear)
    color_space_png: str
    color_space_exr: str
    #: ``inputs:fallback``: what the channel means where its file is missing, as a texel of the
    #: file reads before scale/bias (so the normal's is the encoded flat normal)
    fallback: tuple[float, float, float, float]


_T = Sdf.ValueTypeNames
#: linear albedo the base colour falls back to (UsdPreviewSurface's own diffuseColor default)
FALLBACK_ALBEDO = 0.18
#: channel -> its wiring into the surface
WIRING = {
    "baseColor": Wiring(
        "BaseColor", "diffuseColor", _T.Color3f, "rgb", _T.Float3, "sRGB", "raw",
        (FALLBACK_ALBEDO, FALLBACK_ALBEDO, FALLBACK_ALBEDO, 1.0),
    ),
    "roughness": Wiring(
        "Roughness", "roughness", _T.Float, "r", _T.Float, "raw", "raw", (0.5, 0.5, 0.5, 1.0)
    ),
    "normal": Wiring(
        "Normal", "normal", _T.Normal3f, "rgb", _T.Float3, "raw", "raw", (0.5, 0.5, 1.0, 1.0)
    ),
    "occlusion": Wiring(
        "Occlusion", "occlusion", _T.Float, "r", _T.Float, "raw", "raw", (1.0, 1.0, 1.0, 1.0)
    ),
}  # fmt: skip
#: the optional channels' wiring (:data:`OPTIONAL_CHANNELS`)
OPTIONAL_WIRING = {
    "metallic": Wiring(
        "Metallic", "metallic", _T.Float, "r", _T.Float, "raw", "raw", (0.0, 0.0, 0.0, 1.0)
    ),
    "opacity": Wiring(
        "Opacity", "opacity", _T.Float, "r", _T.Float, "raw", "raw", (1.0, 1.0, 1.0, 1.0)
    ),
}
#: normal maps, PNG and EXR alike, store n * 0.5 + 0.5: UsdUVTexture scale/bias decode them
#: (Blender 4.5's importer ignores scale/bias and decodes 0..1 itself, so EXR is stored so too)
NORMAL_SCALE = (2.0, 2.0, 2.0, 1.0)
NORMAL_BIAS = (-1.0, -1.0, -1.0, 0.0)
#: wrap mode of every wear texture (authored explicitly: the defaults differ between readers)
WRAP = "clamp"

# --- the MaterialX context ---------------------------------------------------------------------
#: render context of the MaterialX network: the material's ``outputs:mtlx:surface``
MTLX_CONTEXT = "mtlx"


class MtlxNode(NamedTuple):
    """A MaterialX node authored as a USD shader (UsdMtlx's convention: ``info:id`` = nodedef)."""

    shader: str  # prim name inside the material
    node_id: str  # MaterialX 1.39 nodedef name


#: every MaterialX node's (single) output, as UsdMtlx names it
MTLX_OUTPUT = "out"
#: the surface: ``outputs:mtlx:surface`` <- OpenPbrSurface.outputs:out (a token, surfaceshader)
MTLX_SURFACE = MtlxNode("OpenPbrSurface", "ND_open_pbr_surface_surfaceshader")
#: the UV reader: ``string inputs:geomprop`` = the same UV set as the preview's TexCoordReader
MTLX_TEXCOORD_READER = MtlxNode("MtlxTexCoord", "ND_geompropvalue_vector2")
MTLX_TEXCOORD_INPUT = "geomprop"
#: tangent-space normal: ``inputs:in`` takes the stored 0..1 value (it decodes ``in * 2 - 1``)
MTLX_NORMAL_MAP = MtlxNode("MtlxNormalMap", "ND_normalmap_float")
MTLX_NORMAL_MAP_INPUT = "in"
#: every image node's ``texcoord`` input and its address modes (clamp, as the preview's wrap)
MTLX_IMAGE_TEXCOORD = "texcoord"
MTLX_ADDRESS_INPUTS = ("uaddressmode", "vaddressmode")
MTLX_ADDRESS_MODE = "clamp"
#: the image node input MaterialX reads where the file is missing (the channel's fallback)
MTLX_IMAGE_DEFAULT = "default"


class MtlxWiring(NamedTuple):
    """How one texture channel reaches the OpenPBR surface: the *same file* as the preview's
    :data:`WIRING` shader of that channel, through an ``ND_image_*`` node."""

    shader: str  # ND_image_* prim name inside the material
    node_id: str
    value_type: Sdf.ValueTypeName  # the image node's output (and ``default``) type
    surface_input: str  # OpenPBR input (the normal's goes through MTLX_NORMAL_MAP)
    #: ``colorSpace`` metadata on ``inputs:file`` (PNG, EXR); "" = data, never colour-managed
    color_space_png: str
    color_space_exr: str


#: channel -> its wiring into OpenPBR. Occlusion has no OpenPBR input (a path tracer traces
#: its own; multiplying it into base_color would darken crevices twice): preview only
MTLX_WIRING = {
    "baseColor": MtlxWiring(
        "MtlxBaseColor", "ND_image_color3", _T.Color3f, "base_color", "srgb_texture", "lin_rec709"
    ),
    "roughness": MtlxWiring(
        "MtlxRoughness", "ND_image_float", _T.Float, "specular_roughness", "", ""
    ),
    "normal": MtlxWiring("MtlxNormal", "ND_image_vector3", _T.Float3, "geometry_normal", "", ""),
}
#: the optional channels' wiring into OpenPBR (the same file as :data:`OPTIONAL_WIRING`'s)
OPTIONAL_MTLX_WIRING = {
    "metallic": MtlxWiring("MtlxMetallic", "ND_image_float", _T.Float, "base_metalness", "", ""),
    "opacity": MtlxWiring("MtlxOpacity", "ND_image_float", _T.Float, "geometry_opacity", "", ""),
}
#: every channel's wiring, the four textures' and the optional ones', in each context
ALL_WIRING = {**WIRING, **OPTIONAL_WIRING}
ALL_MTLX_WIRING = {**MTLX_WIRING, **OPTIONAL_MTLX_WIRING}
#: OpenPBR inputs authored as constants (UsdPreviewSurface says metallic = 0 likewise)
MTLX_SURFACE_CONSTANTS = {"base_metalness": (_T.Float, 0.0)}
#: every nodedef a wear material's MaterialX context uses
MTLX_NODE_IDS = frozenset(
    {
        MTLX_SURFACE.node_id,
        MTLX_TEXCOORD_READER.node_id,
        MTLX_NORMAL_MAP.node_id,
        *(wiring.node_id for wiring in MTLX_WIRING.values()),
    }
)


def mtlx_default(channel: str):
    """The ``inputs:default`` of a channel's image node: its :data:`WIRING` fallback in the
    node's own type (a float, or the first three components)."""
    fallback = ALL_WIRING[channel].fallback
    if ALL_MTLX_WIRING[channel].value_type == _T.Float:
        return fallback[0]
    return tuple(fallback[:3])


# --- names -------------------------------------------------------------------------------------
_UNSAFE = re.compile(r"[^A-Za-z0-9_]")


def path_id(path) -> str:
    """An identifier- and file-name-safe id of a prim path: ``/A/B`` -> ``A__B``."""
    return _UNSAFE.sub("_", str(path).strip("/").replace("/", "__")) or "root"


def mesh_ids(root_path, mesh_paths: Iterable) -> dict[str, str]:
    """mesh path -> its id under ``root_path``, for every wear mesh of one root, in order.

    Ids are given over *every* mesh of the root (so ``--only`` cannot change them); paths that
    differ only in unsafe characters get ``_`` appended until unique.
    """
    root = Sdf.Path(str(root_path))
    taken: set[str] = set()
    ids = {}
    for path in mesh_paths:
        mesh_id = path_id(Sdf.Path(str(path)).MakeRelativePath(root))
        while mesh_id in taken:
            mesh_id += "_"
        taken.add(mesh_id)
        ids[str(path)] = mesh_id
    return ids


def default_overlay_path(source: Path) -> Path:
    """``shot.usda`` -> ``shot.wear.usda`` beside it; a package ``shot.usdz`` (which USD
    cannot write) -> ``shot.wear.usda``, sublayering the package."""
    source = Path(source)
    suffix = source.suffix if source.suffix.lower() in LAYER_SUFFIXES else ".usda"
    return source.with_name(source.stem + ".wear" + suffix)


def texture_folder_name(overlay: Path) -> str:
    """``shot.wear.usda`` -> ``shot_wear`` (the folder beside the overlay)."""
    stem = Path(overlay).stem
    stem = stem[: -len(".wear")] if stem.endswith(".wear") else stem
    return stem + "_wear"


def texture_folder(overlay: Path) -> Path:
    """The folder beside ``overlay`` its textures go into."""
    overlay = Path(overlay)
    return overlay.parent / texture_folder_name(overlay)


def texture_extension(texture_format: str) -> str:
    return texture_format if texture_format in ("exr", "tx") else "png"


#: longest id usdwear puts into a file or folder name: with the hash, the channel, the
#: extension and a writer's temp marker, a name stays well under the 255 bytes file systems allow
MAX_FILE_ID = 120


def file_id(name: str) -> str:
    """``name`` as it may stand in a file name: unchanged up to :data:`MAX_FILE_ID`
    characters, else its start and a hash of the whole (deep mesh paths stay unique)."""
    if len(name) <= MAX_FILE_ID:
        return name
    tail = hashlib.sha256(name.encode()).hexdigest()[:10]
    return f"{name[: MAX_FILE_ID - len(tail) - 1]}_{tail}"


def texture_paths(
    root_id: str,
    story: str,
    mesh_id: str,
    digest: str,
    texture_format: str,
    optional: Iterable[str] = (),
    *,
    tiled: bool = False,
) -> dict[str, str]:
    """channel -> path relative to the texture folder, content-addressed by ``digest``: the
    :data:`TEXTURE_CHANNELS`, then the ``optional`` ones (of :data:`OPTIONAL_CHANNELS`).
    ``tiled`` (a UDIM layout): ``<mesh_id>.<hash12>.<channel>.<UDIM>.<ext>``, one file per
    tile (:func:`usdwear.arrays.udim.tile_path` names each)."""
    ext = texture_extension(texture_format)
    short = digest[:HASH_CHARS]
    folder = f"{file_id(root_id)}/{file_id(story)}"
    tile = f".{UDIM_TOKEN}" if tiled else ""
    return {
        channel: f"{folder}/{file_id(mesh_id)}.{short}.{channel}{tile}.{ext}"
        for channel in (*TEXTURE_CHANNELS, *(c for c in OPTIONAL_CHANNELS if c in optional))
    }


def texture_files(textures: dict, tiles: Iterable[int] = ()) -> list[str]:
    """Every file a material's ``textures`` (channel -> path) name: one per tile in ``tiles``
    for a tiled path (``<UDIM>``), the path itself otherwise."""
    tiles = tuple(tiles)
    return [f for path in textures.values() for f in tile_files(path, tiles)]


def texture_channel(name: str) -> str:
    """The channel of a texture file name usdwear writes (:data:`TEXTURE_NAME`)."""
    return name.split(".")[2]


def is_texture_path(path: str) -> bool:
    """True for a path usdwear itself names (``.../<mesh_id>.<hash12>.<channel>.<ext>``),
    relative and without ``..``. A matching name is not proof usdwear wrote the file."""
    parts = PurePosixPath(path).parts
    return (
        ".." not in parts
        and not PurePosixPath(path).is_absolute()
        and bool(TEXTURE_NAME.match(parts[-1] if parts else ""))
    )


def materials_scope(root_path: str) -> str:
    return f"{root_path}/{MATERIALS_SCOPE}"


def material_path(root_path: str, story: str, mesh_id: str) -> str:
    """Path of the wear material of one mesh in one story."""
    return f"{materials_scope(root_path)}/{story}/{mesh_id}"


def collection_name(mesh_id: str) -> str:
    """Name of the collection (and of its binding) on the wear root for one mesh."""
    return COLLECTION_PREFIX + mesh_id
