"""UDIM tiles: which integer UV tile each triangle lies in, and ``<UDIM>`` file names.

A UV layout is either the single 0-1 tile (tile 1001, today's single texture per channel) or
a *UDIM layout*: every triangle lies inside one integer tile ``(column, row)`` with
``column`` in 0-9 and ``row`` in 0-9, tile number ``1001 + column + 10 * row`` (tiles
1001-1100, the convention of Mari, Blender, MaterialX and ``UsdUVTexture``). One texture file
is written per used tile, ``<name>.1001.png``, ``<name>.1002.png``, ..., and authored once as
``<name>.<UDIM>.png``.

A triangle whose corners lie in different tiles (beyond :data:`TILE_TOLERANCE`) is not part
of a UDIM layout: such UVs *tile* (a texture repeated across a plane) or wrap, and cannot
address one texel per surface point. Pure functions on arrays and strings; no pxr, no files.
"""

from __future__ import annotations

import re

import numpy as np

#: the token a tiled file name carries in place of the tile number (authored asset paths)
UDIM_TOKEN = "<UDIM>"
#: the first tile (u, v in [0, 1]) and the layout's columns per row
FIRST_TILE = 1001
TILE_COLUMNS = 10
#: rows of tiles usdwear writes (tiles 1001-1100)
TILE_ROWS = 10
LAST_TILE = FIRST_TILE + TILE_COLUMNS * TILE_ROWS - 1
#: UVs may stray this far past their tile's border (float noise of exporters), UV units
TILE_TOLERANCE = 1e-4
#: a concrete tile number in a file name, where :data:`UDIM_TOKEN` stood
TILE_NUMBER = r"1[0-9]{3}"


def tile_number(column, row):
    """The UDIM tile of integer ``(column, row)`` (arrays or ints)."""
    return FIRST_TILE + column + TILE_COLUMNS * row


def tile_offset(tile: int) -> tuple[int, int]:
    """``(column, row)`` of a tile: the UV offset of its lower-left corner."""
    index = int(tile) - FIRST_TILE
    return index % TILE_COLUMNS, index // TILE_COLUMNS


def triangle_tiles(uvs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tile of each UV triangle and whether it fits in it.

    Parameters
    ----------
    uvs : (m, 3, 2) float
        UV of each triangle corner (``st`` convention).

    Returns
    -------
    tiles : (m,) int64
        Tile of each triangle's centroid (meaningless where ``fits`` is False).
    fits : (m,) bool
        Every corner is finite and within :data:`TILE_TOLERANCE` of that tile, and the tile is
        one of 1001-1100.
    """
    uv = np.asarray(uvs, dtype=np.float64).reshape(-1, 3, 2)
    with np.errstate(invalid="ignore"):
        cell = np.floor(uv.mean(axis=1))  # (m, 2)
        finite = np.isfinite(uv).all(axis=(1, 2))
        cell = np.where(np.isfinite(cell), cell, 0.0)
        inside = np.all(
            (uv >= cell[:, None, :] - TILE_TOLERANCE)
            & (uv <= cell[:, None, :] + 1.0 + TILE_TOLERANCE),
            axis=(1, 2),
        )
    in_range = (cell[:, 0] >= 0) & (cell[:, 0] < TILE_COLUMNS) & (cell[:, 1] >= 0)
    in_range &= cell[:, 1] < TILE_ROWS
    column, row = cell[:, 0].astype(np.int64), cell[:, 1].astype(np.int64)
    return tile_number(column, row), finite & inside & in_range


def layout_tiles(uvs: np.ndarray | None) -> tuple[int, ...] | None:
    """The tiles a (valid) UV layout uses, ascending; None for a layout inside the single
    0-1 tile (one texture per channel, no ``<UDIM>``) or for no UVs."""
    if uvs is None or len(uvs) == 0:
        return None
    tiles, _ = triangle_tiles(uvs)
    used = tuple(int(t) for t in np.unique(tiles))
    return None if used == (FIRST_TILE,) else used


def local_uvs(uvs: np.ndarray, tile: int) -> np.ndarray:
    """``uvs`` (m, 3, 2) moved so that ``tile`` is the 0-1 square (float64)."""
    column, row = tile_offset(tile)
    return np.asarray(uvs, dtype=np.float64) - np.array([column, row], dtype=np.float64)


def shift_into_first_tile(uvs: np.ndarray) -> np.ndarray:
    """(m, 3, 2) float64: every triangle that fits a tile moved by its tile's offset into the
    0-1 square (the others as they are): the UV area a texel density works with."""
    uv = np.asarray(uvs, dtype=np.float64)
    tiles, fits = triangle_tiles(uv)
    index = tiles - FIRST_TILE
    offset = np.stack([index % TILE_COLUMNS, index // TILE_COLUMNS], axis=1).astype(np.float64)
    return uv - np.where(fits[:, None], offset, 0.0)[:, None, :]


def is_tiled(path: str) -> bool:
    """True for a file name or asset path with :data:`UDIM_TOKEN`."""
    return UDIM_TOKEN in str(path)


def tile_path(path: str, tile: int) -> str:
    """``path`` with :data:`UDIM_TOKEN` replaced by ``tile`` (unchanged if it has none)."""
    return str(path).replace(UDIM_TOKEN, str(int(tile)))


def tile_files(path: str, tiles) -> list[str]:
    """Every tile's file of a tiled ``path`` (``[path]`` for a path without the token)."""
    if not is_tiled(path):
        return [str(path)]
    return [tile_path(path, t) for t in tiles]


def tile_name_pattern(name: str) -> re.Pattern:
    """A regex matching the concrete tile files of a tiled file ``name`` (no folders)."""
    before, _, after = str(name).partition(UDIM_TOKEN)
    return re.compile(f"^{re.escape(before)}({TILE_NUMBER}){re.escape(after)}$")
