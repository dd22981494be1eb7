"""Texture files to linear, filter-ready :class:`~usdwear.source.filtering.MipTexture` s.

Files are read with :func:`usdwear.files.textures.read_image` (stored values, integer formats
normalised to [0, 1], alpha unassociated, row 0 = top). Colour is decoded **before** the mip
pyramid is built, so filtering averages linear light:

* ``UsdUVTexture.sourceColorSpace``: ``raw`` keeps the values; ``sRGB`` decodes the colour
  channels with :func:`usdwear.files.textures.decode_srgb`; ``auto`` is sRGB for 8-bit images with
  three or four channels and raw otherwise (what Hydra's image reader does).
* MaterialX ``colorspace`` names (``srgb_texture``, ``lin_rec709``, ``acescg``, ``g22_ap1``,
  ``lin_displayp3``, ...) are the aliases of OpenColorIO's built-in config
  (:data:`usdwear.files.textures.OCIO_CONFIG_URI`): each is converted to
  :data:`usdwear.files.textures.LINEAR_REC709`. ``none``/``raw``/``data`` keep the values.
  Only ``color3``/``color4`` images are converted (MaterialX leaves data types alone).

Alpha (channel 4, or 2 of a grey+alpha image) is never colour-converted.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections.abc import Iterator

import numpy as np
import PyOpenColorIO as OCIO

from usdwear.errors import TextureError
from usdwear.files.assets import local_file, read_asset
from usdwear.files.textures import (
    LINEAR_REC709,
    MAX_IMAGE_FILE_BYTES,
    OCIO_CONFIG_URI,
    decode_srgb,
    image_info,
    read_image,
)
from usdwear.source import memo
from usdwear.source.filtering import MipTexture, build_mip_texture

#: colour-space names meaning "do not convert"
RAW_NAMES = frozenset({"raw", "none", "data", "", "utility - raw"})
#: integer pixel formats ``auto`` decodes as sRGB when the image has colour channels
_AUTO_SRGB_FORMATS = frozenset({"uint8", "int8"})


@functools.cache
def _config() -> OCIO.Config:
    return OCIO.Config.CreateFromFile(OCIO_CONFIG_URI)


@functools.cache
def _processor(source: str) -> OCIO.CPUProcessor:
    # textures.py converts sRGB <-> linear only (and is at its size limit); conversions from
    # other spaces (other primaries too) start here, from the same built-in config
    processor = _config().getProcessor(source, LINEAR_REC709)
    # lossless, as textures.py: exact curves, the same values on every CPU
    return processor.getOptimizedCPUProcessor(OCIO.OPTIMIZATION_LOSSLESS)


def known_colour_space(name: str) -> bool:
    """True for the raw names and every colour space or alias of the built-in OCIO config."""
    return name.lower() in RAW_NAMES or _config().getColorSpace(name) is not None


def colour_channels(channels: int) -> int:
    """How many leading channels hold colour: 1 (grey), 1 (grey + alpha), 3 (RGB[A])."""
    return 3 if channels >= 3 else 1


def decode(pixels: np.ndarray, colour_space: str) -> np.ndarray:
    """(H, W, C) stored values -> linear Rec.709 in the colour channels (alpha untouched).
    ``colour_space`` is ``sRGB``, a raw name or an OCIO colour-space name or alias."""
    if colour_space.lower() in RAW_NAMES:
        return pixels
    count = colour_channels(pixels.shape[2])
    result = pixels.copy()
    colour = pixels[:, :, :count]
    if colour_space in ("sRGB", "srgb_texture", "srgb_rec709_scene"):
        result[:, :, :count] = decode_srgb(colour)
        return result
    if count == 1:
        colour = np.repeat(colour, 3, axis=2)
    flat = np.ascontiguousarray(colour, dtype=np.float32).reshape(-1)
    _processor(colour_space).applyRGB(flat)
    converted = flat.reshape(colour.shape)
    result[:, :, :count] = converted[:, :, :count] if count == 3 else converted[:, :, 1:2]
    return result


#: colour spaces whose decode of [0, 1] values stays in [0, 1] and cannot fail
_MONOTONE_SPACES = frozenset({"sRGB", "srgb_texture", "srgb_rec709_scene"})
#: stored formats read as values in [0, 1]
_UNIT_FORMATS = frozenset({"uint8", "uint16"})
_VALUES = threading.local()


@contextlib.contextmanager
def values_unused() -> Iterator[None]:
    """Inside (on this thread): a read whose texture values nobody uses, only what it says
    (``validate``'s WearBoundMaterialUnreadable). Every file is still read, decoded and
    digested as always, so a file that does not resolve, open or decode, and a colour space
    OpenColorIO does not know, give the same messages; but a texture stored as unsigned
    integers (values in [0, 1]) and decoded raw or from sRGB (which keeps [0, 1] in [0, 1])
    is not colour-converted nor filtered into a mip pyramid: it is one black texel. The one
    message that reads values, a UsdUVTexture normal map without scale/bias "reads in [0,
    1]" (``surfaces._normal``: the filtered values' minimum >= 0), is the same for any such
    texture: bilinear, trilinear and anisotropic taps are convex blends of non-negative
    values."""
    previous = getattr(_VALUES, "unused", False)
    _VALUES.unused = True
    try:
        yield
    finally:
        _VALUES.unused = previous


class TextureCache:
    """Textures of one read, each file decoded once per colour space; records every file
    read and its sha256 (for :func:`usdwear.source.source_inputs_digest`)."""

    def __init__(self):
        self._textures: dict[tuple[str, str], MipTexture] = {}
        self._auto: dict[str, str] = {}  # path -> the colour space ``auto`` means for it
        self._formats: dict[str, str] = {}  # path -> its stored pixel format
        self._values_unused = getattr(_VALUES, "unused", False)
        self.digests: dict[str, str] = {}

    def _stored(self, path: str) -> tuple[np.ndarray, str]:
        """(stored values, ``auto``'s colour space) of the asset ``path``, read through Ar (a
        file, a file in a usdz, a custom resolver's asset); its sha256 is recorded."""
        asset = read_asset(path, max_bytes=MAX_IMAGE_FILE_BYTES)
        self.digests[path] = asset.digest
        suffix = os.path.splitext(path.rstrip("]"))[1]
        with local_file(asset.data, suffix) as local:
            try:
                info = image_info(local, shown=path)
                pixels = read_image(local)
            except TextureError as error:  # named by the asset, not the private copy
                raise TextureError(str(error).replace(local, path)) from None
        colour = info.channels >= 3
        self._formats[path] = info.format
        return pixels, "sRGB" if colour and info.format in _AUTO_SRGB_FORMATS else "raw"

    def get(self, path: str, colour_space: str) -> MipTexture:
        """The texture at ``path`` (a resolved asset path) decoded from ``colour_space``
        (``auto`` allowed); TextureError or AssetError if it cannot be read. Each file is
        read once per colour space it is decoded from, ``auto`` and what it means alike; in a
        run that reads the same plain file for many meshes (:func:`usdwear.source.memo.
        reading_once`), once in that run (its digest recorded here all the same)."""
        identity = memo.file_identity(path) if memo.active() else None
        if identity is None:
            return self._get(path, colour_space)

        def decoded():
            return self._get(path, colour_space), self.digests[path]

        key = ("texture", identity, colour_space, self._values_unused)
        texture, self.digests[path] = memo.remember(key, decoded, lambda v: _nbytes(v[0]))
        return texture

    def _get(self, path: str, colour_space: str) -> MipTexture:
        pixels = None
        if colour_space == "auto":
            if path not in self._auto:
                pixels, self._auto[path] = self._stored(path)
            colour_space = self._auto[path]
        key = (path, colour_space)
        if key not in self._textures:
            if pixels is None:
                pixels, self._auto[path] = self._stored(path)
            unit = self._formats.get(path) in _UNIT_FORMATS
            space_keeps_unit = colour_space.lower() in RAW_NAMES or colour_space in _MONOTONE_SPACES
            if self._values_unused and unit and space_keeps_unit:
                black = np.zeros((1, 1, pixels.shape[2]), dtype=np.float32)
                self._textures[key] = MipTexture((black,))  # see values_unused
                return self._textures[key]
            try:
                linear = decode(pixels, colour_space)
            except OCIO.Exception as error:
                raise TextureError(f"{path}: colour space {colour_space!r}: {error}") from None
            self._textures[key] = build_mip_texture(linear)
        return self._textures[key]


def _nbytes(texture: MipTexture) -> int:
    return sum(level.nbytes for level in texture.levels)
