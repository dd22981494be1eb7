"""Pin the dates OpenImageIO's ``make_texture`` stamps into a ``.tx`` (TIFF), so the same
pixels give the same bytes, as every other texture usdwear writes.

``make_texture`` writes the time of the write into each MIP level's TIFF ``DateTime`` tag
(306) and the XMP packet's ``xmp:CreateDate`` (tag 700); no option turns that off. Both are
19 ASCII characters (``YYYY:MM:DD HH:MM:SS``), overwritten here in place with
:data:`PINNED_DATE`: offsets, lengths and the (zip) pixel data stay as they are.
"""

from __future__ import annotations

import os
import re
import struct

#: the date every ``.tx`` usdwear writes carries
PINNED_DATE = b"1970:01:01 00:00:00"
_DATETIME_TAG, _XMP_TAG = 306, 700
_CREATE_DATE = re.compile(rb'CreateDate="(\d{4}:\d\d:\d\d \d\d:\d\d:\d\d)"')
#: bytes per value of the TIFF field types (BYTE, ASCII, SHORT, LONG, RATIONAL, ..., UNDEFINED)
_TYPE_SIZES = {1: 1, 2: 1, 3: 2, 4: 4, 5: 8, 6: 1, 7: 1, 8: 2, 9: 4, 10: 8, 11: 4, 12: 8}


class TiffLayoutError(ValueError):
    """Not a classic TIFF this module can walk (e.g. BigTIFF)."""


def pin_dates(path: str | os.PathLike) -> int:
    """Overwrite the dates in every IFD of the classic TIFF ``path`` with :data:`PINNED_DATE`;
    return how many were pinned. Raises TiffLayoutError for a file it cannot walk."""
    with open(path, "r+b") as stream:
        data = bytearray(stream.read())
        order = {b"II": "<", b"MM": ">"}.get(bytes(data[:2]))
        if order is None or struct.unpack_from(order + "H", data, 2)[0] != 42:
            raise TiffLayoutError(f"{path}: not a classic TIFF")
        (ifd,) = struct.unpack_from(order + "I", data, 4)
        pinned, seen = 0, set()
        while ifd and ifd not in seen and ifd + 2 <= len(data):
            seen.add(ifd)
            (count,) = struct.unpack_from(order + "H", data, ifd)
            for entry in range(ifd + 2, ifd + 2 + 12 * count, 12):
                tag, kind, values = struct.unpack_from(order + "HHI", data, entry)
                size = _TYPE_SIZES.get(kind, 1) * values
                start = entry + 8
                if size > 4:  # the value lies elsewhere: the field holds its offset
                    (start,) = struct.unpack_from(order + "I", data, entry + 8)
                if tag == _DATETIME_TAG and size >= len(PINNED_DATE):
                    data[start : start + len(PINNED_DATE)] = PINNED_DATE
                    pinned += 1
                elif tag == _XMP_TAG:
                    for match in _CREATE_DATE.finditer(bytes(data[start : start + size])):
                        at = start + match.start(1)
                        data[at : at + len(PINNED_DATE)] = PINNED_DATE
                        pinned += 1
            (ifd,) = struct.unpack_from(order + "I", data, ifd + 2 + 12 * count)
        stream.seek(0)
        stream.write(data)
    return pinned
