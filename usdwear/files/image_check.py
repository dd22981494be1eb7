"""Does an image file decode whole? For files usdwear has just written (a texture, a traffic
map) before they replace anything, and for ``validate``, which must not pass a texture that
only has a readable header.

OpenImageIO's writers may report success on a full disk and leave a short or empty file, and
its readers open such a file and fail only on the missing rows: so every row is decoded, in
bands (as bytes, whatever the file's type: memory stays small) and thrown away. A PNG usdwear
has just written is checked by its chunks' CRC-32s instead (:func:`png_problem`: a short or
zero-filled file fails them, at a tenth of a decode's cost).
"""

from __future__ import annotations

import os
import struct
import zlib

import OpenImageIO as oiio

from usdwear.errors import TextureWriteError
from usdwear.files.atomic import free_space, fsync_file, os_error_reason

#: texels decoded per band
BAND_TEXELS = 1 << 20
#: bytes of a PNG chunk checksummed per read
PNG_READ_BYTES = 1 << 20
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour type -> channels
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}


def _one_line(message: str) -> str:
    parts = [part.strip() for part in message.splitlines() if part.strip()]
    return "; ".join(dict.fromkeys(parts))


def decode_problem(path: str | os.PathLike, shape: tuple[int, ...] | None = None) -> str | None:
    """Why ``path`` does not decode whole (``"not an image"``, ``"Read error: hit end of file
    ..."``, ``"holds 32x16x3, not 32x32x3"``), or None if every row of subimage 0 / mip 0
    decodes. ``shape``: the (height, width, channels) it must hold."""
    image_input = oiio.ImageInput.open(str(path))
    if image_input is None:
        return _one_line(oiio.geterror()) or "not an image"
    try:
        spec = image_input.spec()
        found = (spec.height, spec.width, spec.nchannels)
        if shape is not None and found != tuple(shape):
            return f"holds {found[1]}x{found[0]}x{found[2]}, not {shape[1]}x{shape[0]}x{shape[2]}"
        if min(found) <= 0:
            return "holds no pixels"
        rows = max(1, BAND_TEXELS // spec.width)
        if spec.tile_width > 0:
            rows = max(1, rows // spec.tile_height) * spec.tile_height
        for first in range(0, spec.height, rows):
            y0, y1 = spec.y + first, spec.y + min(first + rows, spec.height)
            if spec.tile_width > 0:
                x0, x1, z = spec.x, spec.x + spec.width, spec.z
                band = image_input.read_tiles(0, 0, x0, x1, y0, y1, z, z + 1, 0, found[2], "uint8")
            else:
                band = image_input.read_scanlines(0, 0, y0, y1, spec.z, 0, found[2], "uint8")
            error = image_input.geterror()
            if band is None or error:
                return _one_line(error) or "pixel data could not be decoded"
    finally:
        image_input.close()
    return None


def png_problem(path: str | os.PathLike, shape: tuple[int, ...] | None = None) -> str | None:
    """Why the PNG ``path`` is not whole, or None: its signature, header and every chunk's
    CRC-32 up to IEND, and nothing after it. A file cut short or zero-filled by a full disk
    fails its CRC or misses IEND; reading it costs one CRC pass, not a decode (a 4096^2 16-bit
    normal map: ~0.03 s instead of ~0.4 s). ``shape`` as in :func:`decode_problem`."""
    with open(path, "rb") as stream:
        if stream.read(8) != _PNG_SIGNATURE:
            return "not a PNG"
        first = True
        while True:
            head = stream.read(8)
            if len(head) < 8:
                return "the file ends before its IEND chunk"
            length, kind = struct.unpack(">I4s", head)
            if first and (kind != b"IHDR" or length != 13):
                return "no IHDR chunk first"
            crc = zlib.crc32(kind)
            left = length
            data = b""
            while left:
                piece = stream.read(min(left, PNG_READ_BYTES))
                if not piece:
                    return f"the file ends inside its {kind.decode('latin-1')} chunk"
                crc = zlib.crc32(piece, crc)
                if first:
                    data += piece
                left -= len(piece)
            stored = stream.read(4)
            if len(stored) < 4 or struct.unpack(">I", stored)[0] != crc:
                return f"a {kind.decode('latin-1')} chunk fails its CRC-32"
            if first:
                width, height, _depth, colour = struct.unpack(">IIBB", data[:10])
                found = (height, width, _PNG_CHANNELS.get(colour, 0))
                if shape is not None and found != tuple(shape):
                    return (
                        f"holds {found[1]}x{found[0]}x{found[2]}, "
                        f"not {shape[1]}x{shape[0]}x{shape[2]}"
                    )
                first = False
            if kind == b"IEND":
                return "bytes after its IEND chunk" if stream.read(1) else None


def check_written(temp: str | os.PathLike, path: str | os.PathLike, shape) -> None:
    """Flush ``temp`` (a file just written for ``path``) to its device and decode all of it:
    TextureWriteError naming ``path`` unless it holds the whole ``shape`` (height, width,
    channels); a PNG by its chunks' checksums (:func:`png_problem`), other formats decoded.
    A writer renames ``temp`` over ``path`` only after this."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        fsync_file(temp)
    except OSError as error:
        raise TextureWriteError(
            f"{path}: write failed ({os_error_reason(error, folder)})"
        ) from None
    is_png = os.fspath(temp).lower().endswith(".png")
    problem = (png_problem if is_png else decode_problem)(temp, shape)
    if problem:
        raise TextureWriteError(
            f"{path}: the file written does not read back whole ({problem}); "
            f"{free_space(folder)}: free space and run again"
        )
