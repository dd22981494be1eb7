"""Contact-sheet layout, the bitmap font and the bake-map grid, on synthetic arrays."""

from __future__ import annotations

import numpy as np
import pytest

from usdwear.preview.sheet import (
    BACKGROUND,
    GLYPH_HEIGHT,
    GLYPH_SPACING,
    GLYPH_WIDTH,
    GLYPHS,
    TEXT_VALUE,
    TILE_GAP,
    display_values,
    label_height,
    labelled_grid,
    maps_grid,
    resize_nearest,
    text_mask,
    tile_boxes,
)


def test_font_covers_story_names_and_every_glyph_is_distinct():
    needed = "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.:/()"
    assert set(needed) <= set(GLYPHS)
    bitmaps = {char: GLYPHS[char].tobytes() for char in needed}
    assert len(set(bitmaps.values())) == len(needed)
    assert all(GLYPHS[c].any() for c in needed)
    assert not GLYPHS[" "].any()


def test_text_mask_size_scales_with_length_and_scale():
    for scale in (1, 2, 3):
        mask = text_mask("busy_01", scale=scale)
        assert mask.shape == (
            GLYPH_HEIGHT * scale,
            (7 * GLYPH_WIDTH + 6 * GLYPH_SPACING) * scale,
        )
    # scaling repeats font pixels: downsampling a scale-3 mask gives the scale-1 mask
    np.testing.assert_array_equal(
        text_mask("Quiet", scale=3)[::3, ::3], text_mask("Quiet", scale=1)
    )
    assert text_mask("", scale=2).shape == (GLYPH_HEIGHT * 2, 0)


@pytest.mark.parametrize("count,columns", [(1, None), (3, None), (4, 2), (8, None)])
def test_labelled_grid_places_every_tile_and_label(count, columns):
    tile_h, tile_w = 20, 30
    tiles = [
        (f"s{i}", np.full((tile_h, tile_w, 3), 0.1 * (i + 1), np.float32)) for i in range(count)
    ]
    sheet = labelled_grid(tiles, columns=columns, scale=1)
    columns = columns or (count if count <= 6 else 3)
    rows = -(-count // columns)
    band = label_height(1)
    assert sheet.shape == (
        rows * (tile_h + band) + (rows + 1) * TILE_GAP,
        columns * tile_w + (columns + 1) * TILE_GAP,
        3,
    )
    boxes = tile_boxes(count, (tile_h, tile_w), columns=columns, scale=1)
    covered = np.zeros(sheet.shape[:2], bool)
    for i, (rows_, cols, label_rows) in enumerate(boxes):
        np.testing.assert_array_equal(sheet[rows_, cols], tiles[i][1])
        band_pixels = sheet[label_rows, cols]
        assert (band_pixels == TEXT_VALUE).any()
        assert set(np.unique(band_pixels)) <= {np.float32(BACKGROUND), np.float32(TEXT_VALUE)}
        covered[rows_, cols] = True
        covered[label_rows, cols] = True
    # everything else is background
    assert np.all(sheet[~covered] == np.float32(BACKGROUND))


def test_labelled_grid_rejects_mixed_shapes_and_nothing():
    with pytest.raises(ValueError):
        labelled_grid([("a", np.zeros((4, 4, 3))), ("b", np.zeros((4, 5, 3)))])
    with pytest.raises(ValueError):
        labelled_grid([])


def test_long_labels_are_cut_to_the_tile():
    tile = np.zeros((10, 40, 3), np.float32)
    sheet = labelled_grid([("a_very_long_story_name", tile)], scale=1)
    ((_, cols, label_rows),) = tile_boxes(1, (10, 40), scale=1)
    band = sheet[label_rows]
    ink = np.nonzero((band == TEXT_VALUE).any(axis=0))[0]
    assert ink.max() < cols.stop  # no ink beyond the tile's column range


def test_display_values_of_signed_and_unsigned_maps():
    unsigned = np.linspace(0, 1, 16, dtype=np.float32).reshape(4, 4)
    np.testing.assert_array_equal(display_values(unsigned), np.repeat(unsigned[..., None], 3, 2))
    signed = np.linspace(-1, 1, 48, dtype=np.float32).reshape(4, 4, 3)
    shown = display_values(signed)
    np.testing.assert_allclose(shown, signed * 0.5 + 0.5)
    assert shown.min() == 0.0 and shown.max() == 1.0


def test_resize_nearest_keeps_texels():
    image = np.arange(4 * 4, dtype=np.float32).reshape(4, 4, 1)
    big = resize_nearest(image, 8)
    np.testing.assert_array_equal(big[::2, ::2], image)
    np.testing.assert_array_equal(resize_nearest(big, 4), image)


def test_maps_grid_one_labelled_tile_per_map_in_order():
    size = 16
    ramp = np.tile(np.linspace(0, 1, size, dtype=np.float32), (size, 1))
    normal = np.zeros((size, size, 3), np.float32)
    normal[..., 2] = 1.0
    maps = {"ao": ramp, "curvature": ramp * 2 - 1, "world_normal": normal, "usage": 1 - ramp}
    tile = 32
    grid = maps_grid(maps, tile=tile)
    boxes = tile_boxes(len(maps), (tile, tile), columns=2)
    assert (
        grid.shape == labelled_grid([(n, np.zeros((tile, tile, 3))) for n in maps], columns=2).shape
    )
    for (name, array), (rows, cols, label_rows) in zip(maps.items(), boxes, strict=True):
        expected = resize_nearest(display_values(array), tile)
        np.testing.assert_array_equal(grid[rows, cols], expected)
        assert (grid[label_rows, cols] == TEXT_VALUE).any(), name
    # signed curvature in [-1, 1] shows like the unsigned ramp
    np.testing.assert_allclose(
        grid[boxes[1][0], boxes[1][1]], grid[boxes[0][0], boxes[0][1]], atol=1e-6
    )
