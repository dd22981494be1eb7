"""Contact sheets: labelled tiles side by side, and the grid of one mesh's bake maps.

Labels are drawn with a small built-in bitmap font (5 x 7 pixel glyphs, 2 rows of descender,
scaled by an integer): pure numpy, the same pixels on every machine, no font files.
(OpenImageIO's ``render_text`` works with the Droid fonts it ships, but only
:mod:`usdwear.files.textures` may touch OpenImageIO, and a bitmap keeps figures reproducible.)
All images here are (H, W, 3) float32, row 0 = top.
"""

from __future__ import annotations

import math

import numpy as np

GLYPH_WIDTH = 5
GLYPH_HEIGHT = 9  # 7 rows above the baseline, 2 for descenders
#: blank columns between glyphs (in font pixels)
GLYPH_SPACING = 1
#: label band height and margins around the text (in font pixels)
LABEL_MARGIN = 2
#: gap between tiles, image pixels
TILE_GAP = 4
#: linear grey of the sheet background and label bands
BACKGROUND = 0.06
#: linear value of label text
TEXT_VALUE = 0.92

# Each glyph: 7 rows (or 9 with descenders) of 5 columns, '#' = ink. Designed for this module.
_GLYPH_ROWS = {
    "A": ".###. #...# #...# ##### #...# #...# #...#",
    "B": "####. #...# #...# ####. #...# #...# ####.",
    "C": ".###. #...# #.... #.... #.... #...# .###.",
    "D": "####. #...# #...# #...# #...# #...# ####.",
    "E": "##### #.... #.... ####. #.... #.... #####",
    "F": "##### #.... #.... ####. #.... #.... #....",
    "G": ".###. #...# #.... #.### #...# #...# .####",
    "H": "#...# #...# #...# ##### #...# #...# #...#",
    "I": ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "J": "..### ...#. ...#. ...#. ...#. #..#. .##..",
    "K": "#...# #..#. #.#.. ##... #.#.. #..#. #...#",
    "L": "#.... #.... #.... #.... #.... #.... #####",
    "M": "#...# ##.## #.#.# #.#.# #...# #...# #...#",
    "N": "#...# #...# ##..# #.#.# #..## #...# #...#",
    "O": ".###. #...# #...# #...# #...# #...# .###.",
    "P": "####. #...# #...# ####. #.... #.... #....",
    "Q": ".###. #...# #...# #...# #.#.# #..#. .##.#",
    "R": "####. #...# #...# ####. #.#.. #..#. #...#",
    "S": ".#### #.... #.... .###. ....# ....# ####.",
    "T": "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    "U": "#...# #...# #...# #...# #...# #...# .###.",
    "V": "#...# #...# #...# #...# #...# .#.#. ..#..",
    "W": "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.",
    "X": "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    "Y": "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..",
    "Z": "##### ....# ...#. ..#.. .#... #.... #####",
    "a": "..... ..... .###. ....# .#### #...# .####",
    "b": "#.... #.... ####. #...# #...# #...# ####.",
    "c": "..... ..... .###. #.... #.... #.... .###.",
    "d": "....# ....# .#### #...# #...# #...# .####",
    "e": "..... ..... .###. #...# ##### #.... .###.",
    "f": "..##. .#... .#... ###.. .#... .#... .#...",
    "g": "..... ..... .#### #...# #...# #...# .#### ....# .###.",
    "h": "#.... #.... ####. #...# #...# #...# #...#",
    "i": "..#.. ..... .##.. ..#.. ..#.. ..#.. .###.",
    "j": "...#. ..... ..##. ...#. ...#. ...#. ...#. #..#. .##..",
    "k": "#.... #.... #..#. #.#.. ##... #.#.. #..#.",
    "l": ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###.",
    "m": "..... ..... ##.#. #.#.# #.#.# #.#.# #.#.#",
    "n": "..... ..... ####. #...# #...# #...# #...#",
    "o": "..... ..... .###. #...# #...# #...# .###.",
    "p": "..... ..... ####. #...# #...# #...# ####. #.... #....",
    "q": "..... ..... .#### #...# #...# #...# .#### ....# ....#",
    "r": "..... ..... #.##. ##..# #.... #.... #....",
    "s": "..... ..... .#### #.... .###. ....# ####.",
    "t": ".#... .#... ###.. .#... .#... .#..# ..##.",
    "u": "..... ..... #...# #...# #...# #..## .##.#",
    "v": "..... ..... #...# #...# #...# .#.#. ..#..",
    "w": "..... ..... #...# #...# #.#.# #.#.# .#.#.",
    "x": "..... ..... #...# .#.#. ..#.. .#.#. #...#",
    "y": "..... ..... #...# #...# #...# #...# .#### ....# .###.",
    "z": "..... ..... ##### ...#. ..#.. .#... #####",
    "0": ".###. #...# #..## #.#.# ##..# #...# .###.",
    "1": "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    "2": ".###. #...# ....# ...#. ..#.. .#... #####",
    "3": "####. ....# ....# .###. ....# ....# ####.",
    "4": "...#. ..##. .#.#. #..#. ##### ...#. ...#.",
    "5": "##### #.... ####. ....# ....# #...# .###.",
    "6": ".###. #.... #.... ####. #...# #...# .###.",
    "7": "##### ....# ...#. ..#.. .#... .#... .#...",
    "8": ".###. #...# #...# .###. #...# #...# .###.",
    "9": ".###. #...# #...# .#### ....# ....# .###.",
    " ": "..... ..... ..... ..... ..... ..... .....",
    "_": "..... ..... ..... ..... ..... ..... #####",
    "-": "..... ..... ..... ##### ..... ..... .....",
    "+": "..... ..#.. ..#.. ##### ..#.. ..#.. .....",
    "=": "..... ..... ##### ..... ##### ..... .....",
    ".": "..... ..... ..... ..... ..... ..... ..#..",
    ",": "..... ..... ..... ..... ..... ..... ..#.. .#...",
    ":": "..... ..... ..#.. ..... ..... ..#.. .....",
    "/": "....# ....# ...#. ..#.. .#... #.... #....",
    "(": "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ")": ".#... ..#.. ...#. ...#. ...#. ..#.. .#...",
    "'": "..#.. ..#.. ..... ..... ..... ..... .....",
    "?": ".###. #...# ....# ...#. ..#.. ..... ..#..",
    "%": "##..# ##..# ...#. ..#.. .#... #..## #..##",
    "#": ".#.#. ##### .#.#. .#.#. .#.#. ##### .#.#.",
}
#: drawn for characters the font does not have
_MISSING = "##### #...# #...# #...# #...# #...# #####"


def _bitmap(rows: str) -> np.ndarray:
    lines = rows.split()
    bitmap = np.zeros((GLYPH_HEIGHT, GLYPH_WIDTH), bool)
    bitmap[: len(lines)] = [[c == "#" for c in line] for line in lines]
    return bitmap


GLYPHS = {char: _bitmap(rows) for char, rows in _GLYPH_ROWS.items()}
_MISSING_GLYPH = _bitmap(_MISSING)


def text_mask(text: str, *, scale: int = 2) -> np.ndarray:
    """(GLYPH_HEIGHT * scale, width) bool: the pixels of ``text`` set in the bitmap font."""
    if not text:
        return np.zeros((GLYPH_HEIGHT * scale, 0), bool)
    spacer = np.zeros((GLYPH_HEIGHT, GLYPH_SPACING), bool)
    parts = []
    for char in text:
        parts.extend([GLYPHS.get(char, _MISSING_GLYPH), spacer])
    mask = np.concatenate(parts[:-1], axis=1)
    return np.repeat(np.repeat(mask, scale, axis=0), scale, axis=1)


def draw_text(
    image: np.ndarray, text: str, row: int, col: int, *, scale: int = 2, value: float = TEXT_VALUE
) -> None:
    """Draw ``text`` into ``image`` (H, W, C) in place, top-left at (row, col), clipped."""
    mask = text_mask(text, scale=scale)
    height, width = image.shape[:2]
    rows = slice(max(row, 0), min(row + mask.shape[0], height))
    cols = slice(max(col, 0), min(col + mask.shape[1], width))
    clipped = mask[rows.start - row : rows.stop - row, cols.start - col : cols.stop - col]
    image[rows, cols][clipped] = value


def label_height(scale: int) -> int:
    """Pixel height of a tile's label band for font ``scale``."""
    return (GLYPH_HEIGHT + 2 * LABEL_MARGIN) * scale


def _fit_label(text: str, width: int, scale: int) -> str:
    per_char = (GLYPH_WIDTH + GLYPH_SPACING) * scale
    room = max(1, (width - 2 * LABEL_MARGIN * scale + GLYPH_SPACING * scale) // per_char)
    return text if len(text) <= room else text[: max(room - 1, 0)] + "."


def labelled_grid(
    tiles: list[tuple[str, np.ndarray]], *, columns: int | None = None, scale: int | None = None
) -> np.ndarray:
    """Tiles in a grid, each with its label in a band below it.

    Parameters
    ----------
    tiles : list of (label, (h, w, 3) float32)
        All of the same shape.
    columns : int, optional
        Tiles per row (default: all in one row up to 6, else a near-square grid).
    scale : int, optional
        Font scale (default from the tile width: 1 below 160 px, 2 below 480 px, else 3).

    Returns
    -------
    (H, W, 3) float32
        ``H = rows * (h + band) + (rows + 1) * TILE_GAP``,
        ``W = columns * w + (columns + 1) * TILE_GAP``, band = :func:`label_height`.
    """
    if not tiles:
        raise ValueError("no tiles to lay out")
    shapes = {image.shape for _, image in tiles}
    if len(shapes) != 1:
        raise ValueError(f"tiles differ in shape: {sorted(shapes)}")
    tile_h, tile_w = tiles[0][1].shape[:2]
    count = len(tiles)
    columns = columns or (count if count <= 6 else math.ceil(math.sqrt(count)))
    rows = math.ceil(count / columns)
    scale = scale or (1 if tile_w < 160 else 2 if tile_w < 480 else 3)
    band = label_height(scale)
    sheet = np.full(
        (
            rows * (tile_h + band) + (rows + 1) * TILE_GAP,
            columns * tile_w + (columns + 1) * TILE_GAP,
            3,
        ),
        BACKGROUND,
        np.float32,
    )
    for index, (label, image) in enumerate(tiles):
        top = TILE_GAP + (index // columns) * (tile_h + band + TILE_GAP)
        left = TILE_GAP + (index % columns) * (tile_w + TILE_GAP)
        sheet[top : top + tile_h, left : left + tile_w] = image[..., :3]
        draw_text(
            sheet, _fit_label(label, tile_w, scale),
            top + tile_h + LABEL_MARGIN * scale, left + LABEL_MARGIN * scale, scale=scale,
        )  # fmt: skip
    return sheet


def tile_boxes(
    count: int, tile_shape: tuple[int, int], *, columns: int | None = None, scale: int | None = None
) -> list[tuple[slice, slice, slice]]:
    """Where :func:`labelled_grid` puts each tile: (rows, cols, label rows) slices."""
    tile_h, tile_w = tile_shape
    columns = columns or (count if count <= 6 else math.ceil(math.sqrt(count)))
    scale = scale or (1 if tile_w < 160 else 2 if tile_w < 480 else 3)
    band = label_height(scale)
    boxes = []
    for index in range(count):
        top = TILE_GAP + (index // columns) * (tile_h + band + TILE_GAP)
        left = TILE_GAP + (index % columns) * (tile_w + TILE_GAP)
        boxes.append(
            (slice(top, top + tile_h), slice(left, left + tile_w),
             slice(top + tile_h, top + tile_h + band))
        )  # fmt: skip
    return boxes


def display_values(array: np.ndarray) -> np.ndarray:
    """A map as an (N, N, 3) picture in [0, 1]: signed maps ([-1, 1]) show as ``x/2 + 1/2``."""
    values = np.asarray(array, np.float32)
    if values.ndim == 2:
        values = values[:, :, None]
    if values.shape[2] == 1:
        values = np.repeat(values, 3, axis=2)
    values = values[:, :, :3]
    if values.size and float(np.nanmin(values)) < 0.0:
        values = values * 0.5 + 0.5
    return np.clip(np.nan_to_num(values), 0.0, 1.0)


def resize_nearest(image: np.ndarray, size: int) -> np.ndarray:
    """(h, w, C) -> (size, size, C) by nearest texel centres (shows texels as they are)."""
    height, width = image.shape[:2]
    rows = np.minimum(((np.arange(size) + 0.5) * height / size).astype(int), height - 1)
    cols = np.minimum(((np.arange(size) + 0.5) * width / size).astype(int), width - 1)
    return image[rows][:, cols]


def maps_grid(named_arrays: dict, *, tile: int = 192, columns: int | None = None) -> np.ndarray:
    """A labelled grid of maps for tuning: one tile per ``{name: array}`` item, in order.

    Parameters
    ----------
    named_arrays : dict of str -> (N, N) or (N, N, C) float
        Values in [0, 1], or in [-1, 1] for signed maps (shown as ``x/2 + 1/2``).
    tile : int
        Tile width and height in pixels (maps are resampled by nearest texel).
    columns : int, optional
        Default: a near-square grid.

    Returns
    -------
    (H, W, 3) float32 in [0, 1], display values (not linear light).
    """
    if not named_arrays:
        raise ValueError("no maps to show")
    count = len(named_arrays)
    columns = columns or math.ceil(math.sqrt(count))
    tiles = [(name, resize_nearest(display_values(a), tile)) for name, a in named_arrays.items()]
    return labelled_grid(tiles, columns=columns)
