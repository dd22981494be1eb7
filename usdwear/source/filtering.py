"""Filtered texture lookups: a mip pyramid sampled with an anisotropic trilinear filter.

Pure numpy (arrays in, arrays out). A wear texel covers a footprint in the source texture: the
footprint's two edges are the texture-space derivatives ``dx`` and ``dy`` of one wear texel step
(one column right, one row down). The lookup is the classic GPU approximation of that area:

1. The pyramid is built once per (file, colour space) from **linear** values (colour is decoded
   before filtering, so averages are physically meaningful), each level a 2 x 2 box average of
   the one below (odd sizes repeat their last row/column).
2. The level of detail is chosen from the footprint's *minor* axis (``log2`` of its length in
   level-0 texels), and up to :data:`MAX_ANISOTROPY` trilinear taps are spread along its
   *major* axis, so a texel that is long and thin in the texture is averaged over its length
   instead of being blurred isotropically or aliased.
3. Each tap is bilinear in two neighbouring levels, blended by the fractional level.

Why not OpenImageIO's ``TextureSystem``: its Python binding answers one point per call (a
1024^2 wear map is a million Python calls per texture), it filters the *stored* values (sRGB
bytes would be averaged before decoding) and it keeps process-wide cache state. This filter is
vectorised, deterministic (the same bytes on every run and thread count) and colour-correct.

Coordinates follow USD: ``st = (0, 0)`` is the image's lower-left, rows are stored top first,
so texel ``(row, col)`` of an ``H x W`` level has its centre at ``s = (col + 0.5) / W``,
``t = 1 - (row + 0.5) / H``.

Wrap modes, per axis: ``repeat``, ``clamp``, ``mirror`` and ``black`` (outside [0, 1] reads
zero in every channel, alpha too, as ``UsdUVTexture`` defines it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.errors import UsageInputError
from usdwear.kernels import fixedmath

#: most taps along the footprint's major axis (GPU hardware uses 16; 8 keeps the cost bounded)
MAX_ANISOTROPY = 8
WRAP_MODES = ("repeat", "clamp", "mirror", "black")


@dataclass(frozen=True, eq=False)
class MipTexture:
    """A texture ready for filtered lookups.

    Attributes
    ----------
    levels : tuple of (h, w, C) float32
        Level 0 is the image as decoded (linear), each next level half the size (at least 1).
    """

    levels: tuple

    @property
    def channels(self) -> int:
        return int(self.levels[0].shape[2])

    @property
    def size(self) -> tuple[int, int]:
        """(height, width) of level 0."""
        return int(self.levels[0].shape[0]), int(self.levels[0].shape[1])


def build_mip_texture(image: np.ndarray) -> MipTexture:
    """A :class:`MipTexture` from an (H, W, C) (or (H, W)) float image, row 0 = top."""
    level = np.asarray(image, dtype=np.float32)
    if level.ndim == 2:
        level = level[:, :, None]
    if level.ndim != 3 or level.shape[0] < 1 or level.shape[1] < 1:
        raise UsageInputError("image", level.shape, "must be (H, W) or (H, W, C), non-empty")
    levels = [level]
    while level.shape[0] > 1 or level.shape[1] > 1:
        level = _halve(level)
        levels.append(level)
    return MipTexture(tuple(levels))


def _halve(level: np.ndarray) -> np.ndarray:
    """2 x 2 box average; an odd row/column count repeats its last row/column first."""
    if level.shape[0] > 1:
        if level.shape[0] % 2:
            level = np.concatenate([level, level[-1:]], axis=0)
        level = 0.5 * (level[0::2] + level[1::2])
    if level.shape[1] > 1:
        if level.shape[1] % 2:
            level = np.concatenate([level, level[:, -1:]], axis=1)
        level = 0.5 * (level[:, 0::2] + level[:, 1::2])
    return level.astype(np.float32)


def _wrap_index(index: np.ndarray, size: int, mode: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Texel indices mapped into [0, size) and, for ``black``, a mask of those inside."""
    if mode == "repeat":
        return np.mod(index, size), None
    if mode == "mirror":
        period = np.mod(index, 2 * size)
        return np.where(period >= size, 2 * size - 1 - period, period), None
    inside = (index >= 0) & (index < size) if mode == "black" else None
    return np.clip(index, 0, size - 1), inside


def _bilinear(level: np.ndarray, s: np.ndarray, t: np.ndarray, wrap: tuple[str, str]):
    """(k, C) float32 bilinear lookup of one level at (k,) ``s``, ``t`` (USD st convention)."""
    height, width, channels = level.shape
    x = s * width - 0.5
    y = (1.0 - t) * height - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)
    fy = (y - y0).astype(np.float32)
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    columns = [_wrap_index(x0 + step, width, wrap[0]) for step in (0, 1)]
    rows = [_wrap_index(y0 + step, height, wrap[1]) for step in (0, 1)]
    flat = level.reshape(-1, channels)
    result = np.zeros((s.shape[0], channels), dtype=np.float32)
    for row_step, (row, row_in) in enumerate(rows):
        weight_y = fy if row_step else 1.0 - fy
        row_start = row * width
        for column_step, (column, column_in) in enumerate(columns):
            weight = weight_y * (fx if column_step else 1.0 - fx)
            for inside in (row_in, column_in):
                if inside is not None:
                    weight = weight * inside
            result += weight[:, None] * flat[row_start + column]
    return result


def _trilinear(texture: MipTexture, st, lower, blend, wrap) -> np.ndarray:
    """(k, C) lookups at (k, 2) ``st`` between levels ``lower`` and ``lower + 1``."""
    last = len(texture.levels) - 1
    result = np.empty((st.shape[0], texture.channels), dtype=np.float32)
    levels = np.unique(lower)
    for level_index in levels:
        rows = slice(None) if len(levels) == 1 else np.nonzero(lower == level_index)[0]
        s, t = st[rows, 0], st[rows, 1]
        value = _bilinear(texture.levels[level_index], s, t, wrap)
        weight = blend[rows]
        if level_index < last and np.any(weight > 0.0):
            upper = _bilinear(texture.levels[level_index + 1], s, t, wrap)
            value += weight[:, None] * (upper - value)
        result[rows] = value
    return result


def sample(
    texture: MipTexture,
    st: np.ndarray,
    dx: np.ndarray,
    dy: np.ndarray,
    *,
    wrap: tuple[str, str] = ("repeat", "repeat"),
) -> np.ndarray:
    """Filtered values of ``texture`` over the footprints of ``k`` wear texels.

    Parameters
    ----------
    texture : MipTexture
    st : (k, 2) float
        Texture coordinate of each footprint's centre (USD ``st``: (0, 0) lower-left).
    dx, dy : (k, 2) float
        Texture-space change of ``st`` over one wear texel step along columns and rows.
    wrap : (str, str)
        Wrap mode along s and t, each one of :data:`WRAP_MODES`.

    Returns
    -------
    (k, C) float32
    """
    for mode in wrap:
        if mode not in WRAP_MODES:
            raise UsageInputError("wrap", mode, f"must be one of {', '.join(WRAP_MODES)}")
    st = np.asarray(st, dtype=np.float64).reshape(-1, 2)
    height, width = texture.size
    texel_scale = np.array([width, height], dtype=np.float64)
    axis_x = np.asarray(dx, dtype=np.float64).reshape(-1, 2) * texel_scale
    axis_y = np.asarray(dy, dtype=np.float64).reshape(-1, 2) * texel_scale
    length_x = np.hypot(axis_x[:, 0], axis_x[:, 1])
    length_y = np.hypot(axis_y[:, 0], axis_y[:, 1])
    x_is_major = length_x >= length_y
    major = np.where(x_is_major, length_x, length_y)
    minor = np.where(x_is_major, length_y, length_x)
    taps = np.clip(np.ceil(major / np.maximum(minor, 1e-12)), 1, MAX_ANISOTROPY).astype(np.int64)
    # the filter width is the minor axis, widened when the taps cannot cover the major axis
    width_texels = np.maximum(minor, major / taps)
    last = len(texture.levels) - 1
    lod = np.clip(fixedmath.log2(np.maximum(width_texels, 1e-12)), 0.0, float(last))
    lower = np.floor(lod).astype(np.int64)
    blend = (lod - lower).astype(np.float32)
    most = int(taps.max(initial=1))
    if most == 1:
        return _trilinear(texture, st, lower, blend, wrap)
    major_axis = np.where(x_is_major[:, None], axis_x, axis_y) / texel_scale
    result = np.zeros((st.shape[0], texture.channels), dtype=np.float32)
    for tap in range(most):
        rows = np.nonzero(tap < taps)[0]
        offset = ((tap + 0.5) / taps[rows] - 0.5)[:, None] * major_axis[rows]
        value = _trilinear(texture, st[rows] + offset, lower[rows], blend[rows], wrap)
        result[rows] += value / taps[rows, None].astype(np.float32)
    return result
