"""How many texels a metre the artist's own textures carry on a mesh's surface (issue 24).

A mesh whose bound material is textured (``wear:finish`` / ``wear:underMaterial = bound``)
must not get wear textures coarser than its own: every story would then be blurrier than the
``none`` variant. For every texture a bound network reads (``UsdUVTexture``, MaterialX
``image`` / ``tiledimage``), its size in pixels (the file's header, not its pixels), the UV set
it reads and the repeats on the way (``UsdTransform2d`` ``scale``, ``tiledimage``
``uvtiling``) give, on each triangle bound to that material, the texture's texels per metre::

    sqrt(width * height * |scale_s * scale_t| * UV area / surface area (m²))

A triangle keeps the densest texture it reads; the mesh's artist density is the
surface-area-weighted median over the triangles that read any (a small, finely mapped detail
does not size the whole mesh). :func:`usdwear.wear.mesh_measures.density_resolution` turns it
into a resolution of the wear UVs like ``wear:texelDensity``.

What cannot be measured (a file that does not resolve or does not open, a UDIM file name, a UV
set the mesh lacks) is left out; with nothing left the density is None. Reads no pixels and
writes nothing.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np
from pxr import Sdf, Usd, UsdGeom

from usdwear.arrays.mesh import MeshGeometry
from usdwear.errors import TextureError, UsdwearError
from usdwear.files.textures import image_info
from usdwear.source.evaluate import _UDIM_MARKERS
from usdwear.source.graph import AssetFile, Link, Node, walk
from usdwear.source.read import _face_materials
from usdwear.source.texels import corner_layout
from usdwear.source.usd_network import DEFAULT_CONTEXTS, read_material_network
from usdwear.usd.primvars import corner_primvar, find_primvar
from usdwear.usd.uv_sets import AUTO_UV_SET, FALLBACK_UV_SETS


@dataclass(frozen=True)
class ArtistDensity:
    """The artist's texels per metre on a mesh and the texture that gives the most of them.

    Attributes
    ----------
    texels_per_metre : float
        Area-weighted median over the triangles that read a texture.
    texture : str
        The file (as authored) of the densest texture on the median's triangles.
    size : (int, int)
        That texture's width and height in pixels.
    """

    texels_per_metre: float
    texture: str
    size: tuple[int, int]


def _stamp(path: str) -> tuple[int, int]:
    """(size, mtime) of a file, (0, 0) for an asset that is no plain file (a usdz member)."""
    try:
        info = os.stat(path)
    except OSError:
        return 0, 0
    return info.st_size, info.st_mtime_ns


@functools.lru_cache(maxsize=1024)
def _image_size(path: str, size: int = 0, mtime: int = 0) -> tuple[int, int] | None:
    """(width, height) from the file's header (:func:`usdwear.files.textures.image_info`),
    None when it does not open (``size`` and ``mtime`` key the cache: a file replaced on disk
    is read again)."""
    try:
        info = image_info(path)
    except TextureError:  # an unreadable texture is the read's warning, not ours
        return None
    return info.width, info.height


def _repeats(value) -> float:
    scale = np.abs(np.asarray(value if value is not None else (1.0, 1.0), dtype=np.float64))
    scale = np.broadcast_to(scale.reshape(-1), (2,)) if scale.size == 1 else scale.reshape(-1)
    return float(scale[0] * scale[1])


def _coordinates(node: Node, default_set: str) -> tuple[str, float]:
    """(UV set, repeats) a texture node reads: its coordinate input followed through
    ``UsdTransform2d`` nodes to the primvar reader (unconnected: the mesh's default set)."""
    name = "st" if node.node_id == "UsdUVTexture" else "texcoord"
    repeats = _repeats(node.authored("uvtiling")) if "tiledimage" in node.node_id else 1.0
    value = node.inputs.get(name)
    for _ in range(16):  # a chain of transforms; a cycle cannot be a USD network, but stop
        if not isinstance(value, Link):
            return default_set, repeats
        upstream = value.node
        if upstream.node_id == "UsdTransform2d":  # in * scale: scale repeats the image
            repeats *= _repeats(upstream.authored("scale"))
            value = upstream.inputs.get("in")
        elif upstream.node_id == "ND_place2d_vector2":  # texcoord / scale: scale enlarges it
            scale = _repeats(upstream.authored("scale"))
            if not scale > 0:
                return default_set, 0.0  # a collapsed placement: nothing to measure
            repeats /= scale
            value = upstream.inputs.get("texcoord")
        elif upstream.node_id == "UsdPrimvarReader_float2":
            return str(upstream.authored("varname") or default_set), repeats
        elif upstream.node_id == "ND_geompropvalue_vector2":
            return str(upstream.authored("geomprop") or default_set), repeats
        elif upstream.node_id.startswith("ND_texcoord_"):
            index = int(float(np.asarray(upstream.authored("index") or 0.0).reshape(-1)[0]))
            return (default_set if index == 0 else f"st{index}"), repeats
        else:
            return default_set, repeats
    return default_set, repeats


def _textures(network_surface: Node, default_set: str):
    """(authored file, resolved path, UV set, repeats) of every texture node of a network."""
    for node in walk(network_surface):
        if node.node_id != "UsdUVTexture" and not node.node_id.startswith(
            ("ND_image_", "ND_tiledimage_")
        ):
            continue
        asset = node.authored("file")
        if not isinstance(asset, AssetFile) or not asset.resolved:
            continue
        if any(marker in asset.authored for marker in _UDIM_MARKERS):
            continue
        uv_set, repeats = _coordinates(node, default_set)
        yield asset.authored, asset.resolved, uv_set, repeats


def _uv_areas(prim, geometry, uv_set: str, layout: dict) -> np.ndarray | None:
    """(m,) float64 UV area of every triangle in ``uv_set``, None when the mesh lacks it."""
    primvar = find_primvar(UsdGeom.PrimvarsAPI(prim), uv_set)
    if primvar is None:
        return None
    time = Usd.TimeCode.Default() if geometry.time is None else Usd.TimeCode(geometry.time)
    uv = corner_primvar(primvar, 2, time, layout, geometry.prim_path)
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def _weighted_median(values: np.ndarray, weights: np.ndarray) -> int:
    """Index into ``values`` of their ``weights``-weighted median."""
    order = np.argsort(values, kind="stable")
    cumulative = np.cumsum(weights[order])
    return int(order[np.searchsorted(cumulative, 0.5 * cumulative[-1])])


def artist_density(
    prim: Usd.Prim,
    geometry: MeshGeometry,
    *,
    purpose: str = "full",
    material: str | None = None,
    ignore: str | None = None,
    contexts: tuple[str, ...] = DEFAULT_CONTEXTS,
) -> ArtistDensity | None:
    """The artist's texels per metre on ``geometry`` (extracted from ``prim``), or None when
    no bound texture can be measured. ``material`` and ``ignore``: as for
    :func:`usdwear.source.read.read_source_look`."""
    face_material, paths = _face_materials(prim, purpose, material, ignore)
    triangle_material = face_material[geometry.face_indices.astype(np.int64)]
    corners = geometry.corner_positions().astype(np.float64) * geometry.meters_per_unit
    world = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    primvars = UsdGeom.PrimvarsAPI(prim)
    # the mesh's own UV set, never usdwear's automatic one (the overlay authors it after the
    # first process, so measuring it would size process and validate differently)
    own_set = geometry.auto_uv.source_uv_set if geometry.auto_uv is not None else geometry.uv_set
    default_set = next((n for n in FALLBACK_UV_SETS if primvars.HasPrimvar(n)), own_set)
    best = np.zeros(len(world))
    source = np.full(len(world), -1, dtype=np.int64)
    found: list[tuple[str, tuple[int, int]]] = []
    layout = None
    areas: dict[str, np.ndarray | None] = {}
    for index, path in enumerate(paths):
        network = read_material_network(prim.GetStage(), Sdf.Path(path), contexts=contexts)
        if network.surface is None:
            continue
        mine = triangle_material == index
        if not mine.any():
            continue
        for authored, resolved, uv_set, repeats in _textures(network.surface, default_set):
            size = _image_size(resolved, *_stamp(resolved))
            if size is None or not repeats > 0 or not uv_set or uv_set == AUTO_UV_SET:
                continue
            if uv_set not in areas:
                try:
                    layout = layout or corner_layout(prim, geometry)
                    areas[uv_set] = _uv_areas(prim, geometry, uv_set, layout)
                except UsdwearError:
                    areas[uv_set] = None
            uv_area = areas[uv_set]
            if uv_area is None:
                continue
            with np.errstate(divide="ignore", invalid="ignore"):
                density = np.sqrt(size[0] * size[1] * repeats * uv_area / world)
            density = np.where(mine & np.isfinite(density), density, 0.0)
            denser = density > best
            if denser.any():
                found.append((authored, size))
                best[denser] = density[denser]
                source[denser] = len(found) - 1
    textured = best > 0
    if not textured.any():
        return None
    median = np.flatnonzero(textured)[_weighted_median(best[textured], world[textured])]
    texture, size = found[source[median]]
    return ArtistDensity(float(best[median]), texture, size)
