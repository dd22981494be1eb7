"""Shelf packing of UV charts into the unit square with one uniform texel density."""

from __future__ import annotations

import numpy as np

#: Bisection steps for the largest scale that still fits (2**-40 relative precision).
SCALE_SEARCH_STEPS = 40


def shelf_layout(sizes: np.ndarray, scale: float, padding: float) -> tuple[np.ndarray, float]:
    """Place rectangles left to right on shelves, tallest first.

    Parameters
    ----------
    sizes : (k, 2) float64
        Width and height of each chart in world units; charts must be sorted tallest first.
    scale : float
        UV units per world unit.
    padding : float
        Empty UV margin kept around every chart (so two charts are ``2 * padding`` apart).

    Returns
    -------
    offsets : (k, 2) float64
        Lower-left UV corner of each chart's content (padding already added).
    used_height : float
        Height of the stack of shelves in UV units; the layout fits when it is <= 1.
    """
    offsets = np.zeros_like(sizes)
    cursor_x, shelf_y, shelf_height = 0.0, 0.0, 0.0
    for index, (width, height) in enumerate(sizes * scale):
        cell_w, cell_h = width + 2 * padding, height + 2 * padding
        if cursor_x > 0.0 and cursor_x + cell_w > 1.0:
            shelf_y += shelf_height
            cursor_x, shelf_height = 0.0, 0.0
        offsets[index] = (cursor_x + padding, shelf_y + padding)
        cursor_x += cell_w
        shelf_height = max(shelf_height, cell_h)
    return offsets, shelf_y + shelf_height


def pack_charts(sizes: np.ndarray, *, padding: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Pack charts into [0, 1]^2 at the largest uniform scale that fits.

    Parameters
    ----------
    sizes : (k, 2) float64
        Width and height of each chart in world units (any order, any aspect).
    padding : float
        UV margin around each chart.

    Returns
    -------
    offsets : (k, 2) float64
        Lower-left UV corner of each chart (in the input order).
    rotated : (k,) bool
        Charts turned a quarter turn counter-clockwise so that width >= height.
    scale : float
        UV units per world unit, the same for every chart (uniform texel density).
    """
    sizes = np.asarray(sizes, dtype=np.float64)
    rotated = sizes[:, 1] > sizes[:, 0]
    upright = np.where(rotated[:, None], sizes[:, ::-1], sizes)
    # Tallest first, ties by width then by input order: deterministic for equal charts.
    order = np.lexsort((np.arange(len(sizes)), -upright[:, 0], -upright[:, 1]))
    sorted_sizes = upright[order]

    def fits(scale: float) -> bool:
        if np.any(sorted_sizes[:, 0] * scale + 2 * padding > 1.0):
            return False
        return shelf_layout(sorted_sizes, scale, padding)[1] <= 1.0

    low, high = 0.0, (1.0 - 2 * padding) / float(sorted_sizes.max())
    for _ in range(SCALE_SEARCH_STEPS):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if fits(middle) else (low, middle)
    sorted_offsets, _ = shelf_layout(sorted_sizes, low, padding)
    offsets = np.empty_like(sorted_offsets)
    offsets[order] = sorted_offsets
    return offsets, rotated, low
