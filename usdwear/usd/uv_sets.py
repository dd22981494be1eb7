"""Which UV set a mesh is baked with, and its UVs per triangle corner.

The requested primvar wins; when it is missing the names the bound material's
``UsdPrimvarReader_float2`` shaders read are tried, then :data:`FALLBACK_UV_SETS`. UVs must
lie inside [0, 1] (one texture per channel) or form a UDIM layout (every triangle inside one
tile of 1001-1100, one texture per tile: :mod:`usdwear.arrays.udim`), and cover some area.
"""

from __future__ import annotations

import logging

import numpy as np
from pxr import Usd, UsdGeom, UsdShade

from usdwear.arrays.udim import (
    FIRST_TILE,
    LAST_TILE,
    TILE_COLUMNS,
    TILE_ROWS,
    tile_number,
    triangle_tiles,
)
from usdwear.usd.geometry_codes import (
    GEOMETRY_LOGGER,
    IssueLog,
    geometry_error,
)
from usdwear.usd.primvars import corner_primvar, find_primvar

logger = logging.getLogger(GEOMETRY_LOGGER)

#: the primvar name tried first, and the UV set names real assets use (USD_NOTES)
DEFAULT_UV_SET = "st"
FALLBACK_UV_SETS = ("st", "st0", "UVMap", "map1")
#: total UV area (in units of the whole [0, 1]² square) at or below which nothing can be baked
ZERO_UV_AREA = 1e-10
#: shader id of the reader that names a material's UV set
PRIMVAR_READER_ID = "UsdPrimvarReader_float2"
#: the automatic unwrap usdwear authors in its overlay (wear:autoUV): its own output, never a
#: UV set to bake with (a processed stage's wear material reads it)
AUTO_UV_SET = "wear:st"


def material_uv_sets(prim: Usd.Prim) -> list[str]:
    """UV set names the material bound to ``prim`` reads, in the material's prim order.

    Looks at every ``UsdPrimvarReader_float2`` in the bound material (interface connections
    resolved) and returns its ``inputs:varname`` values, without duplicates.
    """
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()
    if not material:
        return []
    names: list[str] = []
    shaders = Usd.PrimRange(material.GetPrim(), Usd.TraverseInstanceProxies())
    for shader_prim in shaders:
        shader = UsdShade.Shader(shader_prim)
        if not shader or shader.GetShaderId() != PRIMVAR_READER_ID:
            continue
        varname = shader.GetInput("varname")
        if not varname:
            continue
        for attribute in varname.GetValueProducingAttributes():
            value = attribute.Get()
            if value and str(value) not in names:
                names.append(str(value))
    return names


def resolve_uv_primvar(
    prim: Usd.Prim, primvars: UsdGeom.PrimvarsAPI, uv_set: str, issues: IssueLog
) -> tuple[str, UsdGeom.Primvar]:
    """The UV primvar to use and its name: ``uv_set``, else the first fallback that exists
    (``WearUVSetFallback`` unless ``uv_set`` is the default), else ``WearMissingUVs``."""
    primvar = find_primvar(primvars, uv_set)
    if primvar is not None:
        return uv_set, primvar
    candidates = [n for n in (*material_uv_sets(prim), *FALLBACK_UV_SETS) if n != AUTO_UV_SET]
    for name in candidates:
        if name == uv_set:
            continue
        primvar = find_primvar(primvars, name)
        if primvar is not None:
            message = f"primvars:{uv_set} not found; using primvars:{name}"
            if uv_set == DEFAULT_UV_SET:
                logger.info("<%s> %s", issues.prim_path, message)
            else:
                issues.warn("WearUVSetFallback", message)
            return name, primvar
    tried = ", ".join(dict.fromkeys([uv_set, *candidates]))
    message = f"primvars:{uv_set} = None: no UV set found (tried {tried})"
    raise geometry_error(issues.prim_path, "WearMissingUVs", message, unusable_uvs=True)


def read_uvs(prim, primvars, uv_set, time, layout, issues) -> tuple[str, np.ndarray]:
    """The UV set name used and its (m, 3, 2) float32 UVs per triangle corner, checked to be
    finite, to form a single-tile or UDIM layout and to cover some area (``WearUVOutOfRange``,
    ``WearZeroUVArea``)."""
    path = issues.prim_path
    name, primvar = resolve_uv_primvar(prim, primvars, uv_set, issues)
    uvs = corner_primvar(primvar, 2, time, layout, path)
    tiles, fits = triangle_tiles(uvs)
    if not fits.all():
        first = int(np.argmax(~fits))
        face = int(layout["face_indices"][first])
        finite = uvs[np.isfinite(uvs)]
        span = f"[{finite.min():.4g}, {finite.max():.4g}]" if finite.size else "[nan]"
        raise geometry_error(
            path,
            "WearUVOutOfRange",
            f"primvars:{name} spans {span}: {int((~fits).sum())} triangles lie outside the 0-1 "
            f"square and outside any single UDIM tile {FIRST_TILE}-{LAST_TILE} (first from "
            f"face {face}, {_corner_tiles(uvs[first])})",
            unusable_uvs=_tiling(uvs),
        )
    if uv_triangle_areas(uvs).sum() <= ZERO_UV_AREA:
        raise geometry_error(
            path, "WearZeroUVArea", f"primvars:{name}: total UV area is zero", unusable_uvs=True
        )
    return name, uvs.astype(np.float32)


def _corner_tiles(corners: np.ndarray) -> str:
    """Which tiles one triangle's corners lie in, for a message."""
    if not np.isfinite(corners).all():
        return "not finite"
    cells = np.floor(corners).astype(np.int64)
    named = []
    for column, row in cells:
        inside = 0 <= column < TILE_COLUMNS and 0 <= row < TILE_ROWS
        named.append(str(tile_number(column, row)) if inside else f"({column}, {row})")
    return "corners in tiles " + ", ".join(dict.fromkeys(named))


def _tiling(uvs: np.ndarray) -> bool:
    """True for finite UVs that repeat a texture (negative, or triangles across integer tile
    borders: a ground grid in [-1, 1]); False for non-finite UVs (broken data). A UDIM layout
    (every triangle inside one tile) is not tiling: it is read as one texture per tile."""
    if not np.isfinite(uvs).all():
        return False
    return not bool(triangle_tiles(uvs)[1].all())


def uv_triangle_areas(uvs: np.ndarray) -> np.ndarray:
    """(m,) float64 unsigned UV-space area of each triangle; ``uvs`` (m, 3, 2)."""
    uv = uvs.astype(np.float64)
    edge_1 = uv[:, 1] - uv[:, 0]
    edge_2 = uv[:, 2] - uv[:, 0]
    return 0.5 * np.abs(edge_1[:, 0] * edge_2[:, 1] - edge_1[:, 1] * edge_2[:, 0])
