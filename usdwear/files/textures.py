"""Image files in and out: the only module that touches OpenImageIO and OpenColorIO.

Conventions shared with every array in usdwear (see :mod:`usdwear.arrays.baked`):

* Arrays are ``(H, W)`` or ``(H, W, C)`` float32, **row 0 = top of the image**, exactly as the
  file stores them. USD's ``st = (0, 0)`` is the image's *lower-left* corner, so texel row ``r``
  covers ``t = 1 - (r + 0.5) / H``. Nothing in this module ever flips rows.
* Integer files are normalised on read (8-bit code 255 and 16-bit code 65535 read as 1.0).
* Alpha is read and written *unassociated* (``oiio:UnassociatedAlpha = 1``): colour under an
  alpha of 0 keeps its value instead of being premultiplied to black.
* Colour conversions go through OpenColorIO's built-in config ``ocio://default`` (never
  ``$OCIO``: a studio config may rename or redefine spaces, and texture encoding must be the
  standard sRGB curve whatever the site). The transform is the *colour space* conversion
  ``lin_rec709_scene -> srgb_rec709_scene`` (alias ``"sRGB - Texture"``): the piecewise sRGB
  curve on Rec.709 primaries, which is what ``sourceColorSpace = "sRGB"`` undoes in every Hydra
  delegate. It is deliberately **not** a display/view transform (``sRGB - Display`` with an
  ACES view would tone-map albedo and not invert on read).

Files written are deterministic (no timestamps or software tags; the same pixels give the same
bytes) and atomic (a temp file in the target folder, then ``os.replace``).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import PyOpenColorIO as OCIO
from OpenImageIO import ImageBufAlgo

from usdwear.errors import SettingError, TextureError, UsageMapError
from usdwear.files.assets import asset_problem
from usdwear.files.image_check import check_written
from usdwear.files.tiff_dates import pin_dates

_LOG = logging.getLogger(__name__)

#: Rec.709 / sRGB luminance weights for R, G, B (ITU-R BT.709)
REC709_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)

#: OpenColorIO config used for every colour conversion (built in, independent of $OCIO)
OCIO_CONFIG_URI = "ocio://default"
#: scene-linear Rec.709 primaries (what the layering code produces for base colour)
LINEAR_REC709 = "lin_rec709_scene"
#: sRGB-encoded Rec.709 texture space ("sRGB - Texture")
SRGB_REC709 = "srgb_rec709_scene"
#: OIIO colour-space tag for non-colour data (PNG: no sRGB/gAMA chunks are written)
RAW_COLOR_SPACE = "Raw"

#: OCIO optimisation for processors: lossless, so no fast pow/exp approximations (exact curve
#: within float precision, the same on every CPU; measured cost is small, see benchmarks)
_OCIO_OPTIMIZATION = OCIO.OPTIMIZATION_LOSSLESS

#: zlib level by PNG max code (libpng's default is 6). 8-bit, a noisy 1024^2 RGB map: 6 0.23 s /
#: 2.04 MB, 3 0.18 s / 2.09 MB, 1 0.17 s / 2.10 MB; 16-bit (a 4096^2 normal map): 3 1.86 s, 1 1.31 s
PNG_COMPRESSION_LEVELS = {255: 3, 65535: 1}  # both 42 MB there; 8-bit grows 5-12 % at level 1
#: PNG row filter (libpng PNG_FILTER_UP): one fixed filter instead of libpng's per-row search
#: of all five halves the write time for ~3 % larger files (0.088 s vs 0.18 s at level 3).
PNG_ROW_FILTER = 0x20
#: EXR compression: zip is lossless, deterministic and read by every EXR reader
EXR_COMPRESSION = "zip"
#: mipmapped tiled TIFF for render farms (any bit depth); wrap as output.contract.WRAP authors
TX_EXTENSION, TX_WRAP = ".tx", "clamp"

#: resampling filter for usage maps: a tent (width 2 output texels) is non-negative, so the
#: result stays inside the range of the input (no ringing: untouched 0 stays >= 0, no overshoot
#: past 1); it averages properly when shrinking and is bilinear interpolation when enlarging.
USAGE_RESIZE_FILTER = "triangle"

#: largest finite half-float value
HALF_MAX = float(np.finfo(np.float16).max)

#: texture kinds :func:`write_texture` knows
TEXTURE_KINDS = ("color", "data", "normal")

#: marker in temporary file names (``.<stem>.tmp-<pid>-<thread><suffix>``)
TEMP_MARKER = ".tmp-"

#: largest usage map side (px), checked on the header: 16384^2 is 1 GiB as float32 (the one
#: full-size buffer a read costs); the bake resamples to wear:resolution (<= 8192) anyway
MAX_USAGE_MAP_SIZE = 16384
#: largest image file read or hashed (bytes): a 16384^2 RGBA float EXR, stored uncompressed
MAX_IMAGE_FILE_BYTES = 4 << 30
#: texels decoded per band (a few MB of float temporaries)
READ_BLOCK_TEXELS = 1 << 20


@dataclass(frozen=True)
class _Encoding:
    """How one ``bit_depth`` is stored: OIIO pixel type, file extension, integer code range."""

    pixel_type: str
    extension: str
    max_code: int  # 0 for floating-point formats


_ENCODINGS = {
    8: _Encoding("uint8", ".png", 255),
    16: _Encoding("uint16", ".png", 65535),
    "half": _Encoding("half", ".exr", 0),
    "float": _Encoding("float", ".exr", 0),
}
_CHANNEL_NAMES = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


@dataclass(frozen=True)
class ImageInfo:
    """Header of an image file (no pixels decoded).

    Attributes
    ----------
    width, height, channels : int
    format : str
        Stored pixel type as OIIO names it: ``'uint8'``, ``'uint16'``, ``'half'``, ``'float'``...
    color_space : str
        OIIO's ``oiio:ColorSpace`` for the file (``''`` if none). Note that OIIO reports PNG and
        JPEG files without colour chunks as sRGB (``srgb_rec709_scene``): the tag tells what
        the file *claims*, never what the pixels mean to usdwear.
    alpha_channel : int
        Index of the alpha channel, -1 if there is none.
    """

    width: int
    height: int
    channels: int
    format: str
    color_space: str
    alpha_channel: int = -1


@dataclass(frozen=True)
class ReaderSettings:
    """What a ``UsdUVTexture`` reading a file written by :func:`write_texture` must author.

    Attributes
    ----------
    source_color_space : str
        ``"sRGB"`` for 8/16-bit colour, ``"raw"`` for data, normals and (linear) EXR colour.
    scale, bias : tuple of 4 floats
        ``inputs:scale`` / ``inputs:bias``: ``(2, 2, 2, 1)`` / ``(-1, -1, -1, 0)`` for
        normals, PNG and EXR alike (stored as ``n * 0.5 + 0.5``), identity otherwise.
    """

    source_color_space: str
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


# --------------------------------------------------------------------------------------------
# colour


@functools.cache
def _ocio_config() -> OCIO.Config:
    return OCIO.Config.CreateFromFile(OCIO_CONFIG_URI)


@functools.cache
def _cpu_processor(source: str, destination: str) -> OCIO.CPUProcessor:
    """Cached OCIO CPU processor (processors are immutable and thread-safe)."""
    processor = _ocio_config().getProcessor(source, destination)
    return processor.getOptimizedCPUProcessor(_OCIO_OPTIMIZATION)


def _apply_transfer(values: np.ndarray, source: str, destination: str) -> np.ndarray:
    """Apply a per-channel OCIO conversion (same primaries) to an array of any shape."""
    array = np.asarray(values, dtype=np.float32)
    flat = np.array(array, dtype=np.float32, copy=True).reshape(-1)
    padding = (-flat.size) % 3
    if padding:
        flat = np.concatenate([flat, np.zeros(padding, dtype=np.float32)])
    _cpu_processor(source, destination).applyRGB(flat)
    return flat[: array.size].reshape(array.shape)


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Encode scene-linear Rec.709 values with the sRGB curve (OCIO, ``ocio://default``).

    Parameters
    ----------
    linear : array_like of any shape, float
        Linear values; each element is encoded on its own (the sRGB curve is per channel and
        both spaces share Rec.709 primaries), so pass colour channels only, never alpha.

    Returns
    -------
    ndarray, same shape, float32
        sRGB-encoded values (not clamped; linear 0.5 gives ~0.7354).
    """
    return _apply_transfer(linear, LINEAR_REC709, SRGB_REC709)


def decode_srgb(srgb: np.ndarray) -> np.ndarray:
    """Inverse of :func:`encode_srgb`: sRGB-encoded values to scene-linear Rec.709, float32."""
    return _apply_transfer(srgb, SRGB_REC709, LINEAR_REC709)


def reader_settings(kind: str, bit_depth: int | str) -> ReaderSettings:
    """The ``UsdUVTexture`` settings that decode a file written with ``kind`` / ``bit_depth``."""
    encoding = _encoding(bit_depth)
    _check_kind(kind)
    integer = encoding.max_code > 0
    if kind == "color":
        return ReaderSettings("sRGB" if integer else "raw")
    if kind == "normal":  # every format stores n * 0.5 + 0.5 (see write_texture)
        return ReaderSettings("raw", (2.0, 2.0, 2.0, 1.0), (-1.0, -1.0, -1.0, 0.0))
    return ReaderSettings("raw")


# --------------------------------------------------------------------------------------------
# reading


def _read_config() -> oiio.ImageSpec:
    config = oiio.ImageSpec()
    # keep colour as stored under alpha (OIIO premultiplies PNG colour otherwise)
    config.attribute("oiio:UnassociatedAlpha", 1)
    return config


def _one_line(message: str) -> str:
    """OIIO/libpng errors span lines and repeat themselves; errors here are one line."""
    parts = [part.strip() for part in message.splitlines() if part.strip()]
    return "; ".join(dict.fromkeys(parts))


def file_problem(path: str | os.PathLike) -> str | None:
    """Why ``path`` cannot be read as an image (``"file not found"``, ``"not a regular file (a
    FIFO)"``, ...), or None: a non-empty regular file (a final symlink is followed) of at most
    :data:`MAX_IMAGE_FILE_BYTES`, checked before anything opens it (``assets.asset_problem``)."""
    return asset_problem(os.path.abspath(path), max_bytes=MAX_IMAGE_FILE_BYTES)


def file_digest(path: str | os.PathLike) -> str:
    """sha256 hex of an image file's bytes, hashed in chunks (memory stays flat); TextureError
    if :func:`file_problem` refuses the path (checked before it is opened) or reading fails."""
    problem = file_problem(path)
    if problem:
        raise TextureError(f"{path}: {problem}")
    try:
        with open(path, "rb") as stream:
            return hashlib.file_digest(stream, "sha256").hexdigest()
    except OSError as error:
        raise TextureError(f"{path}: cannot read the file ({error.strerror or error})") from None


def _open_image(path: Path) -> tuple[oiio.ImageInput, oiio.ImageSpec]:
    """Subimage 0 opened after :func:`file_problem`; TextureError(problem) if not."""
    problem = file_problem(path)
    if problem:
        raise TextureError(problem)
    image_input = oiio.ImageInput.open(str(path), _read_config())
    if image_input is None:
        raise TextureError(f"unreadable image ({_one_line(oiio.geterror()) or 'not an image'})")
    spec = image_input.spec()
    if spec.width <= 0 or spec.height <= 0 or spec.nchannels <= 0:
        image_input.close()
        raise TextureError("file is empty")
    return image_input, spec


def image_info(path: str | os.PathLike, *, shown: str | None = None) -> ImageInfo:
    """Read only the header of an image (fast: no pixels are decoded); TextureError if the
    file is missing, not a regular file (:func:`file_problem`), empty or not an image.
    ``shown``: the name messages give the file (an asset path; ``path`` a local copy)."""
    try:
        image_input, spec = _open_image(Path(path))
    except TextureError as error:
        raise TextureError(f"{shown or path}: {error}") from None
    image_input.close()
    colour_space = spec.get_string_attribute("oiio:ColorSpace", "")
    return ImageInfo(
        spec.width, spec.height, spec.nchannels, str(spec.format), colour_space, spec.alpha_channel
    )


def _pixel_bands(image_input, spec: oiio.ImageSpec) -> Iterator[tuple[int, np.ndarray]]:
    """Subimage 0 / mip 0 as (first row, (rows, W, C) float32) bands of ~:data:`READ_BLOCK_TEXELS`
    texels (whole rows of tiles if tiled), top to bottom; TextureError if decoding fails."""
    if spec.depth > 1:
        raise TextureError(f"a volume image ({spec.depth} deep), not a 2D one")
    rows = max(1, READ_BLOCK_TEXELS // spec.width)
    if spec.tile_width > 0:
        rows = max(1, rows // spec.tile_height) * spec.tile_height
    for first in range(0, spec.height, rows):
        count = min(rows, spec.height - first)
        y0, y1, channels = spec.y + first, spec.y + first + count, spec.nchannels
        if spec.tile_width > 0:
            x0, x1, z = spec.x, spec.x + spec.width, spec.z
            band = image_input.read_tiles(0, 0, x0, x1, y0, y1, z, z + 1, 0, channels, "float")
        else:
            band = image_input.read_scanlines(0, 0, y0, y1, spec.z, 0, channels, "float")
        error = image_input.geterror()
        if band is None or error:
            why = _one_line(error) or "pixel data could not be decoded"
            raise TextureError(f"unreadable image ({why})")
        yield first, np.asarray(band, dtype=np.float32).reshape(count, spec.width, channels)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image's stored values.

    Returns
    -------
    (H, W, C) float32
        Row 0 = top. Integer formats are normalised to [0, 1]; no colour decoding, alpha
        unassociated (colour under alpha 0 is kept).

    Raises
    ------
    TextureError
        If the file is missing, not a regular file, unreadable or empty.
    """
    try:
        image_input, spec = _open_image(Path(path))
        try:
            pixels = np.empty((spec.height, spec.width, spec.nchannels), np.float32)
            for first, band in _pixel_bands(image_input, spec):
                pixels[first : first + len(band)] = band
        finally:
            image_input.close()
    except TextureError as error:
        raise TextureError(f"{path}: {error}") from None
    return pixels


def _usage_channels(spec: oiio.ImageSpec) -> list[int] | None:
    """Channels whose stored values make usage (alpha ignored); None if the layout is unknown."""
    colour = [c for c in range(spec.nchannels) if c != spec.alpha_channel]
    if spec.nchannels == 2 and spec.alpha_channel < 0:
        # grey + alpha files whose alpha is not flagged (e.g. channel names Y, A2)
        colour = [0]
    return colour if len(colour) == 1 else colour[:3] if len(colour) >= 3 else None


def _resize(source: oiio.ImageBuf, resolution: int) -> np.ndarray:
    """One-channel float ImageBuf -> (N, N) float32 with :data:`USAGE_RESIZE_FILTER`."""
    roi = oiio.ROI(0, resolution, 0, resolution, 0, 1, 0, 1)
    if source.spec().height <= resolution and source.spec().width <= resolution:
        # pure enlargement: the tent filter is bilinear interpolation, which resample does
        # identically (within 2e-7) and ~10x faster (1024^2 -> 2048^2: 0.04 s vs 0.36 s)
        resized = ImageBufAlgo.resample(source, True, roi=roi)
    else:
        resized = ImageBufAlgo.resize(source, USAGE_RESIZE_FILTER, roi=roi)
    if resized.has_error:
        raise TextureError(f"resize to {resolution}x{resolution} failed: {resized.geterror()}")
    return np.asarray(resized.get_pixels(oiio.FLOAT), dtype=np.float32)[:, :, 0]


def read_usage_map(
    path: str | os.PathLike,
    *,
    resolution: int,
    prim_path: str | None = None,
    attribute: str | None = None,
    shown: str | None = None,
) -> np.ndarray:
    """Read a painted usage map (white = heavily used) as an N x N array.

    Usage is **data**: values are used exactly as stored, whatever colour space the file is
    tagged with (no sRGB decoding; an artist painting 50 % grey means usage 0.5). Any size up
    to :data:`MAX_USAGE_MAP_SIZE` a side, PNG/EXR/TIFF/JPEG, 8/16-bit/half/float, grey,
    grey+alpha, RGB or RGBA is accepted: RGB is reduced to Rec.709 luminance of the stored
    values, alpha is ignored (and read unassociated, so colour under alpha 0 is not lost).
    Other sizes are resampled with a tent filter (:data:`USAGE_RESIZE_FILTER`: area-averaging
    when shrinking, bilinear when enlarging, never outside the input's range); non-square maps
    are stretched to the square UV space.

    File type and header are checked before any pixel is decoded; bands of pixels are then
    reduced into one full-size float32 usage buffer (H x W x 4 bytes, whatever the channels).

    Parameters
    ----------
    path : path-like
        Image file (a regular file, or a symlink to one).
    resolution : int
        ``N``, width and height of the result.
    prim_path, attribute, shown : str, optional
        Where the map was authored and the asset path it resolved to (``path`` may be a
        local copy of an asset read through Ar), for messages.

    Returns
    -------
    (N, N) float32 in [0, 1]
        Row 0 = top of the image (``t`` near 1); column 0 = ``u`` near 0.

    Raises
    ------
    SettingError
        ``resolution`` is not a positive integer.
    UsageMapError
        The file is missing, not a regular file (FIFO, device, directory), unreadable, empty,
        over :data:`MAX_USAGE_MAP_SIZE` a side, of an unsupported channel layout or holds NaN /
        infinite values. Float values outside [0, 1] are clamped with a logged warning.
    """
    if (
        isinstance(resolution, bool)
        or not isinstance(resolution, int | np.integer)
        or resolution < 1
    ):
        raise SettingError(
            prim_path or "", "wear:resolution", resolution, "must be an integer >= 1"
        )
    path = Path(path)
    shown = shown or path
    where = f"<{prim_path}> " if prim_path else ""
    where += f"{attribute} = " if attribute else "usage map "

    def error(problem: str, fix: str = "re-export it as an 8/16-bit PNG or an EXR"):
        return UsageMapError(f"{where}@{shown}@: {problem}; {fix}")

    try:
        image_input, spec = _open_image(path)
    except TextureError as failure:
        problem = str(failure)
        if problem == "file not found":
            raise error(problem, "paint the map there or fix the asset path (relative paths "
                        "resolve against the layer)") from None  # fmt: skip
        if problem.startswith("not a regular file"):
            raise error(problem, "point the asset path at an image file (PNG or EXR)") from None
        raise error(problem) from None
    try:
        if max(spec.width, spec.height) > MAX_USAGE_MAP_SIZE:
            size, most = f"{spec.width}x{spec.height} px", MAX_USAGE_MAP_SIZE
            raise error(f"{size} is larger than {most} px a side", f"downsize it to {most}^2 "
                        "at most (the bake resamples it to wear:resolution anyway)")  # fmt: skip
        channels = _usage_channels(spec)
        if channels is None:
            layout = f"unsupported channel layout {tuple(spec.channelnames)}"
            raise error(layout, "use a grey, grey+alpha, RGB or RGBA image")
        usage, bad, low, high = _read_usage(image_input, spec, channels, int(resolution))
    except TextureError as failure:
        raise error(str(failure)) from None
    finally:
        image_input.close()
    if bad:
        raise error(f"{bad} NaN or infinite values", "re-export it with finite values in [0, 1]")
    if low < 0.0 or high > 1.0:
        _LOG.warning("%s@%s@: usage values in [%g, %g] clamped to [0, 1]", where, shown, low, high)
    return usage


def _read_usage(
    image_input: oiio.ImageInput, spec: oiio.ImageSpec, channels: list[int], resolution: int
) -> tuple[np.ndarray | None, int, float, float]:
    """(usage (N, N) float32 in [0, 1], None if a value is not finite; NaN/inf count; min; max).
    Bands go to one full-size float32 buffer: the result if the map is N x N, else the source."""
    same_size = (spec.height, spec.width) == (resolution, resolution)
    if same_size:
        target = np.empty((resolution, resolution), np.float32)
    else:
        source = oiio.ImageBuf(oiio.ImageSpec(spec.width, spec.height, 1, "float"))
    bad, low, high = 0, np.inf, -np.inf
    for first, band in _pixel_bands(image_input, spec):
        rows = len(band)
        bad += int(band.size - np.count_nonzero(np.isfinite(band)))
        if not bad:
            if len(channels) == 1:
                usage = band[:, :, channels[0]]
            else:  # Rec.709 luminance of the stored values
                usage = np.tensordot(band[:, :, channels], REC709_LUMA, axes=([2], [0]))
            low, high = min(low, float(usage.min())), max(high, float(usage.max()))
            if same_size:
                np.clip(usage, 0.0, 1.0, out=target[first : first + rows])
            else:
                roi = oiio.ROI(0, spec.width, first, first + rows, 0, 1, 0, 1)
                source.set_pixels(roi, np.clip(usage, 0.0, 1.0)[:, :, None])
    if bad:
        return None, bad, low, high
    if same_size:
        return target, 0, low, high
    # the tent filter is a convex combination; clip only float rounding at the ends
    return np.clip(_resize(source, resolution), 0.0, 1.0), 0, low, high


# --------------------------------------------------------------------------------------------
# writing


def _encoding(bit_depth: int | str) -> _Encoding:
    if isinstance(bit_depth, bool) or bit_depth not in _ENCODINGS:
        raise TextureError(
            f"bit_depth = {bit_depth!r}: must be one of {', '.join(map(repr, _ENCODINGS))}"
        )
    return _ENCODINGS[bit_depth]


def _check_kind(kind: str) -> None:
    if kind not in TEXTURE_KINDS:
        raise TextureError(f"kind = {kind!r}: must be one of {', '.join(TEXTURE_KINDS)}")


#: rows encoded at a time: the float temporaries of one block, not of the whole image
ENCODE_BLOCK_TEXELS = 1 << 20


def _encode(pixels: np.ndarray, kind: str, encoding: _Encoding, path: Path) -> np.ndarray:
    """(H, W, C) float32 as given -> the array to hand to OIIO (uint8/uint16/float32).

    Raises TextureError on NaN / infinite pixels (or values beyond half range). Works in row
    blocks (every step is per element, so the bytes do not depend on the block size): a
    4096^2 colour map needs its 50 MB of codes and a few MB of temporaries, not five float
    copies of 200 MB each.
    """
    integer = encoding.max_code > 0
    height, width, channels = pixels.shape
    step = max(1, ENCODE_BLOCK_TEXELS // max(width, 1))
    # a buffer of its own: normals are encoded (the caller's array never is)
    out = np.empty(pixels.shape, {255: np.uint8, 65535: np.uint16}.get(encoding.max_code, "f4"))
    bad = 0
    peak = 0.0
    for first in range(0, height, step):
        block = pixels[first : first + step]
        finite = np.isfinite(block)
        if not finite.all():
            bad += int((~finite).sum())
            continue
        if kind == "normal":  # PNG and EXR alike
            block = block * np.float32(0.5) + np.float32(0.5)
        if not integer:
            peak = max(peak, float(np.abs(block).max(initial=0.0)))
            out[first : first + step] = block
            continue
        if kind == "color":
            colour_channels = 3 if channels >= 3 else 1
            stored = block.copy()
            stored[:, :, :colour_channels] = encode_srgb(block[:, :, :colour_channels])
        else:
            stored = block.copy()
        np.clip(stored, 0.0, 1.0, out=stored)
        stored *= np.float32(encoding.max_code)
        np.rint(stored, out=stored)
        out[first : first + step] = stored
    if bad:
        raise TextureError(f"{path}: {bad} NaN or infinite pixel values")
    if encoding.pixel_type == "half" and peak > HALF_MAX:
        raise TextureError(f"{path}: values beyond half-float range ({HALF_MAX}); use 'float'")
    return out


def _spec(shape: tuple[int, int, int], kind: str, encoding: _Encoding) -> oiio.ImageSpec:
    height, width, channels = shape
    spec = oiio.ImageSpec(width, height, channels, encoding.pixel_type)
    spec.channelnames = _CHANNEL_NAMES[channels]
    spec.alpha_channel = channels - 1 if channels in (2, 4) else -1
    integer = encoding.max_code > 0
    if kind == "color":
        spec.attribute("oiio:ColorSpace", SRGB_REC709 if integer else LINEAR_REC709)
    else:
        spec.attribute("oiio:ColorSpace", RAW_COLOR_SPACE)
    # stored colour is not premultiplied; without this OIIO divides colour by alpha on write
    spec.attribute("oiio:UnassociatedAlpha", 1)
    # an empty DateTime keeps OpenEXR from stamping the write time (capDate): same bytes
    spec.attribute("DateTime", "")
    if encoding.extension == ".png":
        spec.attribute("png:compressionLevel", PNG_COMPRESSION_LEVELS[encoding.max_code])
        spec.attribute("png:filter", PNG_ROW_FILTER)
    else:
        spec.attribute("compression", EXR_COMPRESSION)
    return spec


def _write_file(path: Path, stored: np.ndarray, spec: oiio.ImageSpec) -> None:
    """Write ``stored`` (H, W, C) to ``path`` with OIIO; raise TextureError on any failure."""
    image_output = oiio.ImageOutput.create(str(path))
    if image_output is None:
        raise TextureError(f"{path}: no image writer ({_one_line(oiio.geterror())})")
    if not image_output.open(str(path), spec):
        raise TextureError(
            f"{path}: cannot open for writing ({_one_line(image_output.geterror())})"
        )
    try:
        written = image_output.write_image(stored)
    finally:
        closed = image_output.close()
    if not written or not closed:
        raise TextureError(f"{path}: write failed ({_one_line(image_output.geterror())})")


def _write_tx(path: Path, stored: np.ndarray, spec: oiio.ImageSpec) -> None:
    """``stored`` as a tiled, mipmapped TIFF (``make_texture``, wrap clamp), dates pinned."""
    source = oiio.ImageBuf(spec)
    source.set_pixels(oiio.ROI(0, spec.width, 0, spec.height, 0, 1, 0, spec.nchannels), stored)
    config = oiio.ImageSpec()
    config.attribute("wrapmodes", f"{TX_WRAP},{TX_WRAP}")
    config.attribute("compression", "zip")
    if not ImageBufAlgo.make_texture(oiio.MakeTxTexture, source, str(path), config):
        raise TextureError(f"{path}: make_texture failed ({_one_line(oiio.geterror())})")
    pin_dates(path)


def _temp_path(path: Path) -> Path:
    # same folder (os.replace must not cross file systems) and same suffix (OIIO picks the
    # format from it); pid + thread keep concurrent writers of one name apart
    name = f".{path.stem}{TEMP_MARKER}{os.getpid()}-{threading.get_ident()}{path.suffix}"
    return path.with_name(name)


def remove_temp_files(folder: str | os.PathLike) -> list[Path]:
    """Delete temp files a killed :func:`write_texture` left in ``folder``; return them.

    Only names of the form ``.<stem>.tmp-<pid>-<thread>.<png|exr>`` are touched. Call it when no
    other writer targets the folder (e.g. at the start of ``usdwear process``).
    """
    removed = []
    for candidate in sorted(Path(folder).glob(f".*{TEMP_MARKER}*")):
        counters = candidate.stem.rpartition(TEMP_MARKER)[2].split("-")
        known_suffix = candidate.suffix in (".png", ".exr", TX_EXTENSION)
        if known_suffix and len(counters) == 2 and all(c.isdigit() for c in counters):
            candidate.unlink(missing_ok=True)
            removed.append(candidate)
    if removed:
        _LOG.info("removed %d stale temp texture(s) in %s", len(removed), folder)
    return removed


def write_texture(
    path: str | os.PathLike,
    pixels: np.ndarray,
    *,
    kind: str = "color",
    bit_depth: int | str = 8,
) -> Path:
    """Write a texture deterministically and atomically.

    Parameters
    ----------
    path : path-like
        Target file: ``.png`` for ``bit_depth`` 8 or 16, ``.exr`` for ``"half"`` / ``"float"``;
        or ``.tx`` for any: a tiled, mipmapped TIFF of the same values (:func:`_write_tx`).
        The folder must exist.
    pixels : (H, W) or (H, W, C) float, C in 1..4
        Row 0 = top. 2 and 4 channels carry (unassociated) alpha in the last channel.

        * ``kind="color"``: **linear** Rec.709. PNG: colour channels are sRGB-encoded with
          OCIO (``lin_rec709_scene -> srgb_rec709_scene``), then quantised; tagged sRGB
          (author ``sourceColorSpace = "sRGB"``). EXR: stored linear, tagged
          ``lin_rec709_scene`` (author ``"raw"``).
        * ``kind="data"``: stored as given, tagged ``Raw``.
        * ``kind="normal"``: (H, W, 3) unit vectors in [-1, 1] (tangent space, +Y). PNG and
          EXR store ``n * 0.5 + 0.5`` (scale 2, bias -1, :func:`reader_settings`), as Blender
          4.5's importer (which ignores scale/bias) and MaterialX ``normalmap`` read them.

        Integer formats clamp to [0, 1] and round to the nearest code. Alpha is never encoded.
    kind : {"color", "data", "normal"}
    bit_depth : {8, 16, "half", "float"}

    Returns
    -------
    Path
        ``path``. The same pixels always give byte-identical files; the file appears under its
        final name only complete (temp file + ``os.replace``), an older file stays intact until
        then and no temp file is left behind on failure.

    Raises
    ------
    TextureError
        Bad kind / bit depth / extension / shape, NaN or infinite pixels, or a failed write.
    """
    path = Path(path)
    encoding = _encoding(bit_depth)
    _check_kind(kind)
    if path.suffix.lower() not in (encoding.extension, TX_EXTENSION):
        raise TextureError(
            f"{path}: bit_depth {bit_depth!r} is written as {encoding.extension}, "
            f"not {path.suffix or 'no extension'}; rename the file"
        )
    array = np.asarray(pixels, dtype=np.float32)
    if array.ndim == 2:
        array = array[:, :, None]
    if array.ndim != 3 or array.shape[2] not in _CHANNEL_NAMES or 0 in array.shape:
        raise TextureError(
            f"{path}: pixels of shape {np.shape(pixels)}: need (H, W) or (H, W, 1..4)"
        )
    if kind == "normal" and array.shape[2] != 3:
        raise TextureError(f"{path}: a normal map needs (H, W, 3) pixels, got {array.shape}")
    stored = _encode(array, kind, encoding, path)
    spec = _spec(array.shape, kind, encoding)

    temp = _temp_path(path)
    try:
        (_write_tx if path.suffix.lower() == TX_EXTENSION else _write_file)(temp, stored, spec)
        check_written(temp, path, array.shape)  # flushed and decoded: a full disk fails
        os.replace(temp, path)
    except BaseException as error:
        temp.unlink(missing_ok=True)
        if isinstance(error, TextureError):
            raise
        if isinstance(error, Exception):
            raise TextureError(f"{path}: write failed ({error})") from error
        raise
    return path
