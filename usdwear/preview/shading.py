"""UsdPreviewSurface networks: read them from USD as authored, evaluate them at surface points.

Reading (:func:`read_surface_network`) follows the connections of the bound material's
``UsdPreviewSurface`` the way Hydra delegates do: each input is a constant or a
``UsdUVTexture`` (``file``, ``sourceColorSpace``, ``scale``, ``bias``, ``fallback``, ``wrapS``,
``wrapT``) whose ``st`` comes from a ``UsdPrimvarReader_float2`` (``varname``), optionally
through a ``UsdTransform2d``. Interface connections (material inputs) are resolved.

Evaluation (:func:`evaluate_surface`, :func:`sample_bilinear`) is pure numpy: images in,
per-point material values out. Image conventions follow :mod:`usdwear.files.textures`: row 0 is the
top of the image and ``st = (0, 0)`` its lower-left corner, so a point samples row
``(1 - t) * H`` and column ``s * W`` (texel centres at half-integers), bilinearly.

A ``<UDIM>`` file (:mod:`usdwear.arrays.udim`) is read as one image per tile file found; a point
samples the tile its ``st`` lies in, at ``st`` minus the tile's offset (points of tiles with
no file take the texture's fallback).
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from pxr import UsdShade

from usdwear.arrays import udim
from usdwear.errors import AssetError, TextureError
from usdwear.files.assets import local_file, outer_file, read_asset
from usdwear.files.textures import MAX_IMAGE_FILE_BYTES, decode_srgb, image_info, read_image

log = logging.getLogger(__name__)

PREVIEW_SURFACE_ID = "UsdPreviewSurface"
UV_TEXTURE_ID = "UsdUVTexture"
PRIMVAR_READER_ID = "UsdPrimvarReader_float2"
TRANSFORM_2D_ID = "UsdTransform2d"

#: linear albedo of meshes without a (readable) UsdPreviewSurface material
NEUTRAL_GREY = 0.45

#: the UsdPreviewSurface inputs the preview evaluates, with the spec's fallbacks
SURFACE_DEFAULTS = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "specularColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": (0.0,),
    "roughness": (0.5,),
    "metallic": (0.0,),
    "normal": (0.0, 0.0, 1.0),
    "occlusion": (1.0,),
}

#: channel indices of each UsdUVTexture output
TEXTURE_OUTPUTS = {
    "r": (0,),
    "g": (1,),
    "b": (2,),
    "a": (3,),
    "rgb": (0, 1, 2),
    "rgba": (0, 1, 2, 3),
}

WRAP_MODES = ("repeat", "clamp", "mirror", "black")


@dataclass(frozen=True)
class TextureInput:
    """One ``UsdUVTexture`` output feeding a surface input.

    Attributes
    ----------
    shader_path : str
        The texture shader, for messages.
    path : str
        Resolved file path, ``""`` when the asset does not resolve (the fallback is used).
    output : str
        ``r``, ``g``, ``b``, ``a``, ``rgb`` or ``rgba``.
    source_color_space : str
        ``sRGB``, ``raw`` or ``auto`` (sRGB for 8-bit files).
    scale, bias, fallback : (4,) float32
    wrap_s, wrap_t : str
        One of :data:`WRAP_MODES` (``useMetadata`` reads as ``black``, as the spec's default).
    varname : str or None
        Primvar the ``st`` reader names, None if ``st`` is a constant.
    st_constant : (2,) float32
        ``st`` when no reader is connected.
    st_transform : (2, 3) float64
        Affine map applied to ``st`` (``UsdTransform2d``; identity otherwise).
    """

    shader_path: str
    path: str
    output: str
    source_color_space: str
    scale: np.ndarray
    bias: np.ndarray
    fallback: np.ndarray
    wrap_s: str
    wrap_t: str
    varname: str | None
    st_constant: np.ndarray
    st_transform: np.ndarray = field(default_factory=lambda: np.eye(2, 3))

    @property
    def image_key(self) -> tuple[str, str]:
        return (self.path, self.source_color_space)


@dataclass(frozen=True)
class SurfaceNetwork:
    """What a preview needs of one material: each surface input as a constant or a texture.

    Attributes
    ----------
    material_path : str
        ``""`` for the neutral grey of unbound meshes.
    inputs : dict
        Name (a key of :data:`SURFACE_DEFAULTS`) -> (c,) float32 constant or TextureInput.
    """

    material_path: str
    inputs: dict

    @property
    def textures(self) -> list[TextureInput]:
        return [value for value in self.inputs.values() if isinstance(value, TextureInput)]

    @property
    def uv_set(self) -> str | None:
        """The primvar the first texture reads, None if the network has no texture."""
        names = [t.varname for t in self.textures if t.varname]
        return names[0] if names else None


def neutral_network() -> SurfaceNetwork:
    """The material of unbound meshes: neutral grey, rough, dielectric."""
    grey = np.full(3, NEUTRAL_GREY, np.float32)
    return SurfaceNetwork("", {"diffuseColor": grey})


# --------------------------------------------------------------------------------------------
# reading from USD


def _source(usd_input, time=None):
    """(shader, output base name) feeding ``usd_input``, or (None, value) for a constant (at
    ``time``, a ``Usd.TimeCode`` or number; None: the default time)."""
    from pxr import UsdShade

    attributes = usd_input.GetValueProducingAttributes()
    if not attributes:
        return None, None
    attribute = attributes[0]
    base, kind = UsdShade.Utils.GetBaseNameAndType(attribute.GetName())
    if kind == UsdShade.AttributeType.Output:
        return UsdShade.Shader(attribute.GetPrim()), str(base)
    return None, (attribute.Get() if time is None else attribute.Get(time))


def _input_value(shader, name: str, default, time=None):
    usd_input = shader.GetInput(name)
    if not usd_input:
        return default
    source, value = _source(usd_input, time)
    if source is not None or value is None:
        return default
    return value


def _vec4(value, default) -> np.ndarray:
    array = np.asarray(value if value is not None else default, np.float32).reshape(-1)
    if array.size < 4:
        array = np.concatenate([array, np.asarray(default, np.float32)[array.size :]])
    return array[:4]


def _wrap(shader, name: str) -> str:
    value = str(_input_value(shader, name, "useMetadata"))
    return value if value in WRAP_MODES else "black"


def _transform_2d(shader) -> np.ndarray:
    """(2, 3) affine of a UsdTransform2d: scale, then rotate (degrees), then translate."""
    scale = np.asarray(_input_value(shader, "scale", (1.0, 1.0)), np.float64)
    angle = math.radians(float(_input_value(shader, "rotation", 0.0)))
    translation = np.asarray(_input_value(shader, "translation", (0.0, 0.0)), np.float64)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return np.concatenate([rotation @ np.diag(scale), translation[:, None]], axis=1)


def _st_source(texture_shader) -> tuple[str | None, np.ndarray, np.ndarray]:
    """(varname, constant st, (2, 3) transform) of a texture's ``st`` input."""
    transform = np.eye(2, 3)
    usd_input = texture_shader.GetInput("st")
    if not usd_input:
        return None, np.zeros(2, np.float32), transform
    source, value = _source(usd_input)
    if source is not None and source.GetShaderId() == TRANSFORM_2D_ID:
        transform = _transform_2d(source)
        inner = source.GetInput("in")
        source, value = _source(inner) if inner else (None, None)
    if source is None:
        constant = np.asarray(value if value is not None else (0.0, 0.0), np.float32)
        return None, constant.reshape(2), transform
    if source.GetShaderId() != PRIMVAR_READER_ID:
        log.warning(
            "<%s> st comes from %s, not %s: sampled at st = (0, 0)",
            texture_shader.GetPath(), source.GetShaderId(), PRIMVAR_READER_ID,
        )  # fmt: skip
        return None, np.zeros(2, np.float32), transform
    varname = _input_value(source, "varname", None)
    return (str(varname) if varname else None), np.zeros(2, np.float32), transform


def _tiled_template(shader, asset) -> str:
    """The resolved ``<UDIM>`` template of a tiled file (anchored to the layer authoring its
    value: a default or, for an aging story, time samples), ""."""
    attr = shader.GetInput("file").GetAttr()
    for spec in attr.GetPropertyStack():
        if spec.HasDefaultValue() or spec.layer.GetNumTimeSamplesForPath(spec.path):
            return UsdShade.UdimUtils.ResolveUdimPath(asset.path, spec.layer) or ""
    return ""


def _texture_input(shader, output: str, time=None) -> TextureInput:
    # the file at ``time``: an aging story's inputs:file is time-sampled
    asset = _input_value(shader, "file", None, time)
    resolved = (asset.resolvedPath if asset is not None else "") or ""
    if asset is not None and UsdShade.UdimUtils.IsUdimIdentifier(asset.path):
        resolved = _tiled_template(shader, asset)
    if not resolved:
        log.warning(
            "<%s> inputs:file = @%s@ does not resolve: its fallback is used",
            shader.GetPath(), asset.path if asset is not None else "",
        )  # fmt: skip
    varname, st_constant, st_transform = _st_source(shader)
    return TextureInput(
        shader_path=str(shader.GetPath()),
        path=resolved,
        output=output if output in TEXTURE_OUTPUTS else "rgb",
        source_color_space=str(_input_value(shader, "sourceColorSpace", "auto")),
        scale=_vec4(_input_value(shader, "scale", None), (1, 1, 1, 1)),
        bias=_vec4(_input_value(shader, "bias", None), (0, 0, 0, 0)),
        fallback=_vec4(_input_value(shader, "fallback", None), (0, 0, 0, 1)),
        wrap_s=_wrap(shader, "wrapS"),
        wrap_t=_wrap(shader, "wrapT"),
        varname=varname,
        st_constant=st_constant,
        st_transform=st_transform,
    )


def read_surface_network(material, time=None) -> SurfaceNetwork:
    """The preview network of a ``UsdShade.Material`` (a falsy material gives neutral grey)
    at ``time`` (a ``Usd.TimeCode`` or number; None: the default time): constants and texture
    files as they are then.

    Inputs fed by anything but a constant or a ``UsdUVTexture`` keep the spec's fallback,
    with a warning; a surface that is not a ``UsdPreviewSurface`` renders neutral grey.
    """
    if not material:
        return neutral_network()
    path = str(material.GetPath())
    surface = material.ComputeSurfaceSource()[0]
    if not surface or surface.GetShaderId() != PREVIEW_SURFACE_ID:
        found = surface.GetShaderId() if surface else "nothing"
        log.warning("<%s> surface is %s, not %s: rendered grey", path, found, PREVIEW_SURFACE_ID)
        return neutral_network()
    inputs = {}
    for name, default in SURFACE_DEFAULTS.items():
        usd_input = surface.GetInput(name)
        if not usd_input:
            continue
        source, value = _source(usd_input, time)
        if source is None:
            if value is not None:
                inputs[name] = np.asarray(value, np.float32).reshape(-1)[: len(default)]
            continue
        if source.GetShaderId() == UV_TEXTURE_ID:
            inputs[name] = _texture_input(source, value, time)
        else:
            log.warning(
                "<%s> inputs:%s comes from %s: the fallback %s is used",
                surface.GetPath(), name, source.GetShaderId(), default,
            )  # fmt: skip
    return SurfaceNetwork(path, inputs)


# --------------------------------------------------------------------------------------------
# images


def decoded_image(pixels: np.ndarray, source_color_space: str, is_8bit: bool) -> np.ndarray:
    """Stored texel values -> what the shader samples: (H, W, 4) float32.

    ``pixels`` : (H, W, C) float32 as read (row 0 = top). Grey is broadcast to RGB (as Storm
    swizzles one-channel textures), missing alpha is 1. Colour channels are sRGB-decoded for
    ``sRGB`` (and ``auto`` on 8-bit files), before filtering, as GPUs do; alpha never is.
    """
    height, width, channels = pixels.shape
    rgba = np.ones((height, width, 4), np.float32)
    if channels <= 2:
        rgba[:, :, :3] = pixels[:, :, :1]
        if channels == 2:
            rgba[:, :, 3] = pixels[:, :, 1]
    else:
        rgba[:, :, : min(channels, 4)] = pixels[:, :, :4]
    srgb = source_color_space == "sRGB" or (source_color_space == "auto" and is_8bit)
    if srgb:
        rgba[:, :, :3] = decode_srgb(rgba[:, :, :3])
    return rgba


def _read_texture(resolved: str) -> tuple[np.ndarray, bool]:
    """(pixels, 8-bit?) of a resolved texture: a file as it is, anything else (a file inside a
    usdz, a resolver's asset) through Ar from a local copy of its bytes."""
    if outer_file(resolved) == resolved:
        return read_image(resolved), image_info(resolved).format == "uint8"
    asset = read_asset(resolved, max_bytes=MAX_IMAGE_FILE_BYTES)
    with local_file(asset.data, os.path.splitext(resolved.rstrip("]"))[1]) as path:
        del asset
        try:
            return read_image(path), image_info(path).format == "uint8"
        except TextureError as error:
            raise TextureError(str(error).replace(path, resolved)) from None


def load_images(networks, images: dict) -> dict:
    """Read every texture of ``networks`` not yet in ``images`` (keyed by ``image_key``).

    Unreadable files are logged and left out: their inputs use the texture's fallback.
    """

    for network in networks:
        for texture in network.textures:
            key = texture.image_key
            if key in images or not texture.path:
                continue
            if udim.is_tiled(texture.path):
                images[key] = _load_tiles(texture)
                continue
            try:
                pixels, is_8bit = _read_texture(texture.path)
            except (AssetError, TextureError) as error:
                log.warning("<%s> %s: its fallback is used", texture.shader_path, error)
                images[key] = None
                continue
            images[key] = decoded_image(pixels, texture.source_color_space, is_8bit)
    return images


def _load_tiles(texture: TextureInput) -> dict | None:
    """tile -> decoded image of every tile file of a ``<UDIM>`` texture; None for none."""
    folder, name = os.path.split(texture.path)
    pattern = udim.tile_name_pattern(name)
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        names = []
    tiles = {}
    for found in names:
        match = pattern.match(found)
        if match is None:
            continue
        try:
            pixels, is_8bit = _read_texture(os.path.join(folder, found))
        except (AssetError, TextureError) as error:
            log.warning("<%s> %s: its fallback is used there", texture.shader_path, error)
            continue
        tiles[int(match.group(1))] = decoded_image(pixels, texture.source_color_space, is_8bit)
    if not tiles:
        log.warning("<%s> @%s@: no tile file: its fallback is used", texture.shader_path,
                    texture.path)  # fmt: skip
    return tiles or None


def _wrap_index(index: np.ndarray, size: int, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Integer texel index -> (index inside [0, size), valid mask)."""
    if mode == "repeat":
        return np.mod(index, size), np.ones(index.shape, bool)
    if mode == "mirror":
        period = np.mod(index, 2 * size)
        return np.where(period < size, period, 2 * size - 1 - period), np.ones(index.shape, bool)
    inside = (index >= 0) & (index < size)
    return np.clip(index, 0, size - 1), (inside if mode == "black" else np.ones(index.shape, bool))


def sample_bilinear(
    image: np.ndarray, st: np.ndarray, *, wrap_s: str = "repeat", wrap_t: str = "repeat"
) -> np.ndarray:
    """Bilinear lookup of ``image`` at texture coordinates.

    Parameters
    ----------
    image : (H, W, C) float32
        Row 0 = top of the image.
    st : (k, 2) float
        USD texture coordinates: (0, 0) = lower-left corner, (1, 1) = upper-right.
    wrap_s, wrap_t : {"repeat", "clamp", "mirror", "black"}
        Behaviour outside [0, 1]; ``black`` gives 0 outside.

    Returns
    -------
    (k, C) float32
    """
    height, width = image.shape[:2]
    x = np.asarray(st[:, 0], np.float64) * width - 0.5
    y = (1.0 - np.asarray(st[:, 1], np.float64)) * height - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    result = np.zeros((len(x), image.shape[2]), np.float64)
    for dx, wx in ((0, 1.0 - fx), (1, fx)):
        col, col_ok = _wrap_index(x0 + dx, width, wrap_s)
        for dy, wy in ((0, 1.0 - fy), (1, fy)):
            row, row_ok = _wrap_index(y0 + dy, height, wrap_t)
            weight = wx * wy * (col_ok & row_ok)[:, None]
            result += weight * image[row, col]
    return result.astype(np.float32)


# --------------------------------------------------------------------------------------------
# evaluation


@dataclass(frozen=True)
class SurfaceSample:
    """Material values at ``k`` surface points (all float32).

    Attributes
    ----------
    diffuse_color, emissive_color, specular_color : (k, 3)
        Linear RGB.
    use_specular_workflow : (k,) bool
    roughness, metallic, occlusion : (k,)
        Clamped to [0, 1].
    normal : (k, 3) or None
        Tangent-space normal (+Y, unnormalised as read); None where the network authors none.
    """

    diffuse_color: np.ndarray
    emissive_color: np.ndarray
    specular_color: np.ndarray
    use_specular_workflow: np.ndarray
    roughness: np.ndarray
    metallic: np.ndarray
    occlusion: np.ndarray
    normal: np.ndarray | None


def _texture_values(texture: TextureInput, st: np.ndarray | None, count: int, images) -> np.ndarray:
    channels = TEXTURE_OUTPUTS[texture.output]
    image = images.get(texture.image_key) if texture.path else None
    if image is None:
        return np.broadcast_to(texture.fallback[list(channels)], (count, len(channels)))
    coordinates = (
        st
        if (texture.varname and st is not None)
        else np.broadcast_to(texture.st_constant, (count, 2))
    )
    coordinates = coordinates @ texture.st_transform[:, :2].T + texture.st_transform[:, 2]
    if isinstance(image, dict):  # <UDIM>: each point samples the tile its st lies in
        texel = _sample_tiles(image, coordinates, texture)
    else:
        texel = sample_bilinear(image, coordinates, wrap_s=texture.wrap_s, wrap_t=texture.wrap_t)
    value = texel * texture.scale + texture.bias
    return value[:, list(channels)]


def _sample_tiles(tiles: dict, st: np.ndarray, texture: TextureInput) -> np.ndarray:
    """(k, 4) texels of a tiled texture at ``st`` (k, 2): the fallback outside its tiles."""
    cell = np.floor(np.asarray(st, np.float64))
    number = udim.tile_number(cell[:, 0], cell[:, 1])
    inside = (cell[:, 0] >= 0) & (cell[:, 0] < udim.TILE_COLUMNS) & (cell[:, 1] >= 0)
    out = np.broadcast_to(texture.fallback, (len(st), 4)).astype(np.float32)
    for tile, image in tiles.items():
        mine = inside & (number == tile)
        if mine.any():
            local = st[mine] - cell[mine]
            out[mine] = sample_bilinear(image, local, wrap_s="clamp", wrap_t="clamp")
    return out


def evaluate_surface(
    network: SurfaceNetwork, st: np.ndarray | None, count: int, images: Mapping
) -> SurfaceSample:
    """Evaluate ``network`` at ``count`` points.

    Parameters
    ----------
    st : (count, 2) float or None
        Interpolated UVs of the points (the mesh's UV set), None if the mesh has none (the
        textures then sample at ``st = (0, 0)``, the reader's fallback).
    images : mapping
        ``TextureInput.image_key`` -> (H, W, 4) float32 from :func:`load_images`.
    """
    values = {}
    for name, default in SURFACE_DEFAULTS.items():
        source = network.inputs.get(name)
        width = len(default)
        if isinstance(source, TextureInput):
            value = _texture_values(source, st, count, images)
            if value.shape[1] != width:  # a one-channel output feeding a colour: grey
                value = np.repeat(value[:, :1], width, axis=1)
        else:
            constant = np.asarray(source if source is not None else default, np.float32)
            value = np.broadcast_to(constant.reshape(1, -1)[:, :width], (count, width))
        values[name] = np.asarray(value, np.float32)
    has_normal = "normal" in network.inputs
    return SurfaceSample(
        diffuse_color=np.clip(values["diffuseColor"], 0.0, None),
        emissive_color=np.clip(values["emissiveColor"], 0.0, None),
        specular_color=np.clip(values["specularColor"], 0.0, None),
        use_specular_workflow=values["useSpecularWorkflow"][:, 0] > 0.5,
        roughness=np.clip(values["roughness"][:, 0], 0.0, 1.0),
        metallic=np.clip(values["metallic"][:, 0], 0.0, 1.0),
        occlusion=np.clip(values["occlusion"][:, 0], 0.0, 1.0),
        normal=values["normal"] if has_normal else None,
    )
