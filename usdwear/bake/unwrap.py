"""Automatic UVs: a non-overlapping unwrap of a triangle mesh with xatlas (``wear:autoUV``).

xatlas (the library behind Blender's and Godot's lightmap packers, by Jonathan Young, MIT)
segments the surface into charts, parametrises each with least-squares conformal maps and
packs them without overlap into one atlas. It is the field's small, dependency-free answer to
"this mesh has no usable UVs"; the ``xatlas`` package binds it for numpy.

Arrays in, arrays out: ``points`` (n, 3) and ``triangles`` (m, 3) give (m, 3, 2) float32 UVs
per triangle corner in the 0-1 square. xatlas runs in a child process
(:mod:`usdwear.bake.xatlas_child`): it crashes on some meshes, and a crash must be one mesh's
named error, not the end of the run. Fixed options make the result the same bytes for the
same mesh (checked by the tests); the atlas is
scaled uniformly (its longer side is 1), so a texel is square on the surface up to the
charts' own stretch. Unwrap in object space: moving the asset must not move its texels.
"""

from __future__ import annotations

import importlib.metadata
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from usdwear.bake import unwrap_polygons, uv_raster
from usdwear.errors import GeometryError

#: the atlas xatlas packs into (texels a side) and the gap it keeps between charts (texels):
#: 4 of 1024 is a texel at 256^2, the smallest density-derived resolution, so border sampling
#: and dilation of one chart never reach the next
PACK_RESOLUTION = 1024
PACK_PADDING = 4
#: chart growth: xatlas's defaults, written out so that a new package default changes no UV
CHART_MAX_ITERATIONS = 1
CHART_NORMAL_DEVIATION_WEIGHT = 2.0
CHART_MAX_COST = 2.0
#: times a layout whose polygons were laid whole into one chart is packed again (each pass
#: detaches what the last one's mends made overlap, and what packing split)
PACK_PASSES = 3
#: times a mesh xatlas stops on is halved (at most 2^MAX_SPLITS parts) before it is an error
MAX_SPLITS = 5


def xatlas_version() -> str:
    """The installed ``xatlas`` package's version (it enters the unwrap's cache key)."""
    return importlib.metadata.version("xatlas")


def unwrap_settings() -> dict:
    """Every option of :func:`automatic_uvs`, for cache keys and records."""
    return {
        "pack_resolution": PACK_RESOLUTION,
        "pack_padding": PACK_PADDING,
        "chart_max_iterations": CHART_MAX_ITERATIONS,
        "chart_normal_deviation_weight": CHART_NORMAL_DEVIATION_WEIGHT,
        "chart_max_cost": CHART_MAX_COST,
        "xatlas": xatlas_version(),
    }


def automatic_uvs(
    points: np.ndarray,
    triangles: np.ndarray,
    *,
    corners: np.ndarray | None = None,
    prim_path: str = "",
) -> np.ndarray:
    """A non-overlapping UV layout of a triangle mesh.

    Parameters
    ----------
    points : (n, 3) float
        Positions (object space, any units: the layout is scale-free).
    triangles : (m, 3) int
        Indices into ``points``, counter-clockwise.
    corners : (m, 3) int, optional
        The face-vertex id of each triangle corner (``MeshGeometry.corner_ids``): the
        triangles of one polygon then give each of its face-vertices one UV, so the layout
        can be authored faceVarying on the polygons (:mod:`usdwear.bake.unwrap_polygons`).
    prim_path : str
        For messages only.

    Returns
    -------
    (m, 3, 2) float32
        UV of each triangle corner, inside [0, 1]; charts do not overlap.

    Raises
    ------
    GeometryError
        ``WearAutoUVFailed`` when xatlas fails (it runs in a child process,
        :mod:`usdwear.bake.xatlas_child`: a crash there is this error), gives no single atlas
        covering every triangle in the mesh's order, or a polygon cannot be kept whole.
    """
    points = np.ascontiguousarray(points, dtype=np.float32)
    triangles = np.ascontiguousarray(triangles, dtype=np.uint32)
    try:
        uvs = _atlas_uvs(points, triangles, None, prim_path)
    except XatlasStopped:
        # xatlas crashes on some meshes (81,920 triangles of an icosphere): chart them in
        # parts that it takes, then pack the parts' charts together
        uvs = _in_parts(points, triangles, corners, prim_path)
    if corners is None:
        return uvs.astype(np.float32)
    # the first pass unfolds split polygons into one of their charts; later ones detach what
    # packing split again (sliver triangles of long fans collapse, a chart may be cut)
    groups = unwrap_polygons.polygon_groups(corners)
    unfolded = np.zeros(0, np.int64)  # every triangle a pass unfolded: checked for overlap
    for unfold in (True, *[False] * (PACK_PASSES - 1)):
        mended, moved, unmended = unwrap_polygons.mend(
            points, triangles, corners, uvs, unfold=unfold, groups=groups
        )
        if not moved.size and not unmended:
            break
        unfolded = np.union1d(unfolded, moved)
        loose = _overlapping_polygons(mended, unfolded, groups)
        uvs = _repacked(points, triangles, corners, mended, [*loose, *unmended], prim_path)
    else:
        mended, _, unmended = unwrap_polygons.mend(points, triangles, corners, uvs, groups=groups)
    if unmended:
        raise _failed(prim_path, f"{len(unmended)} polygons stay split between charts")
    return np.clip(mended, 0.0, 1.0).astype(np.float32)


def _in_parts(points, triangles, corners, prim_path: str) -> np.ndarray:
    """(m, 3, 2) UVs charted part by part (:func:`unwrap_polygons.bisected`: halves of the
    mesh along its longest extent, polygons kept whole, halved again where xatlas still
    stops, at most :data:`MAX_SPLITS` times), each part's charts brought to one scale (UV per
    metre) and packed together."""
    uvs = np.zeros((len(triangles), 3, 2))
    pending = [(np.arange(len(triangles)), 0)]
    parts = []
    while pending:
        members, depth = pending.pop()
        used, local = np.unique(triangles[members], return_inverse=True)
        try:
            part = _atlas_uvs(points[used], local.reshape(-1, 3).astype(np.uint32), None, prim_path)
        except XatlasStopped:
            if depth >= MAX_SPLITS or len(members) < 2:
                raise
            halves = unwrap_polygons.bisected(points, triangles, corners, members)
            pending += [(half, depth + 1) for half in halves]
            continue
        parts.append((members, part))
    for k, (members, part) in enumerate(sorted(parts, key=lambda p: int(p[0][0]))):
        scale = unwrap_polygons.metric_scale(points, triangles[members], part)
        uvs[members] = part / max(scale, 1e-30) + (0.0, 3.0 * k * _extent(points))
    point_of, vertex_triangles, vertex_uvs = unwrap_polygons.welded(triangles, uvs)
    return _atlas_uvs(points[point_of], vertex_triangles, vertex_uvs, prim_path)


def _extent(points) -> float:
    """The longest side of the points' bounding box (at least 1e-12)."""
    return max(float(np.ptp(points, axis=0).max()) if len(points) else 0.0, 1e-12)


def _overlapping_polygons(uvs, moved, groups) -> list[np.ndarray]:
    """The polygons whose unfolded triangle (of ``moved``) overlaps anything in ``uvs``,
    looked for on twice the grid validate's check uses (a chart keeps its shape when packed,
    but lands on another texel grid)."""
    resolution = 2 * uv_raster.check_resolution(len(uvs))
    overlapping = moved[uv_raster.shared_texels(uvs, moved, resolution=resolution)]
    return unwrap_polygons.polygons_of(overlapping, groups) if overlapping.size else []


def _repacked(points, triangles, corners, uvs, detached, prim_path: str) -> np.ndarray:
    """The charts of ``uvs`` packed again after polygons were laid whole into them, each
    polygon of ``detached`` (triangle index arrays) first laid flat as an island of its own."""
    uvs = unwrap_polygons.detach(points, triangles, corners, uvs, detached)
    point_of, vertex_triangles, vertex_uvs = unwrap_polygons.welded(triangles, uvs)
    return _atlas_uvs(points[point_of], vertex_triangles, vertex_uvs, prim_path)


def _atlas_uvs(points, triangles, uvs, prim_path: str) -> np.ndarray:
    """(m, 3, 2) float64 UVs of xatlas's one atlas (charts of its own, or the islands of the
    vertices' ``uvs`` packed), one texel square on the surface, inside [0, 1]."""
    result = _run_child(points, triangles, prim_path, uvs)
    vertex_map, indices, atlas_uvs = result["vertex_map"], result["indices"], result["uvs"]
    count, width, height = (int(v) for v in result["atlas"])
    if count != 1 or indices.shape != triangles.shape:
        raise _failed(
            prim_path,
            f"xatlas packed the {len(triangles)} triangles into {count} atlases "
            f"({indices.shape[0]} triangles in the first)",
        )
    if not np.array_equal(vertex_map[indices], triangles):
        raise _failed(prim_path, "xatlas returned the triangles in another order")
    # xatlas normalises u by the atlas width and v by its height: undo the aspect, so one
    # texel stays square (the atlas then fills the square's lower-left, its longer side 1)
    side = float(max(width, height))
    scaled = np.asarray(atlas_uvs, np.float64) * np.array([width / side, height / side])
    return np.clip(scaled[indices], 0.0, 1.0)


def _options(packing_only: bool = False) -> dict:
    chart = {
        "max_iterations": CHART_MAX_ITERATIONS,
        "normal_deviation_weight": CHART_NORMAL_DEVIATION_WEIGHT,
        "max_cost": CHART_MAX_COST,
    }
    if packing_only:
        chart["use_input_mesh_uvs"] = True
    return {
        "chart": chart,
        "pack": {
            "resolution": PACK_RESOLUTION,
            "padding": PACK_PADDING,
            "bilinear": True,
            "blockAlign": False,
            "bruteForce": False,
            "rotate_charts": True,
        },
    }


def _run_child(points: np.ndarray, triangles: np.ndarray, prim_path: str, uvs=None) -> dict:
    given = io.BytesIO()
    arrays = {"points": points, "triangles": triangles}
    if uvs is not None:
        arrays["uvs"] = np.ascontiguousarray(uvs, dtype=np.float32)
    options = np.array(json.dumps(_options(packing_only=uvs is not None)))
    np.savez(given, options=options, **arrays)
    done = subprocess.run(
        # -P: the script's folder (usdwear/bake) is not put on sys.path; the environment and
        # site-packages are this process's, so the child finds the xatlas this one has
        [sys.executable, "-P", str(Path(__file__).with_name("xatlas_child.py"))],
        input=given.getvalue(),
        capture_output=True,
        check=False,
    )
    if done.returncode != 0:
        why = (
            f"signal {-done.returncode}"
            if done.returncode < 0
            else done.stderr.decode(errors="replace").strip().splitlines()[-1:] or "failed"
        )
        raise XatlasStopped(prim_path, f"xatlas {xatlas_version()} stopped ({why}) on this mesh")
    with np.load(io.BytesIO(done.stdout), allow_pickle=False) as result:
        return {name: result[name] for name in result.files}


class XatlasStopped(GeometryError):
    """The xatlas child process crashed or failed on a mesh (a ``WearAutoUVFailed``)."""

    def __init__(self, prim_path: str, what: str):
        super().__init__(prim_path, "WearAutoUVFailed", _failure(what))


def _failed(prim_path: str, what: str) -> GeometryError:
    return GeometryError(prim_path, "WearAutoUVFailed", _failure(what))


def _failure(what: str) -> str:
    return (
        f"no automatic UVs: {what}; give the mesh UVs of its own (laid out in the 0-1 square "
        "or in UDIM tiles), or set wear:autoUV = false to see why its UVs are unusable"
    )
