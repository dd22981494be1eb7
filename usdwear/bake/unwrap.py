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


def automatic_uvs(points: np.ndarray, triangles: np.ndarray, *, prim_path: str = "") -> np.ndarray:
    """A non-overlapping UV layout of a triangle mesh.

    Parameters
    ----------
    points : (n, 3) float
        Positions (object space, any units: the layout is scale-free).
    triangles : (m, 3) int
        Indices into ``points``, counter-clockwise.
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
        :mod:`usdwear.bake.xatlas_child`: a crash there is this error) or gives no single atlas
        covering every triangle in the mesh's order.
    """
    points = np.ascontiguousarray(points, dtype=np.float32)
    triangles = np.ascontiguousarray(triangles, dtype=np.uint32)
    result = _run_child(points, triangles, prim_path)
    vertex_map, indices, uvs = result["vertex_map"], result["indices"], result["uvs"]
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
    scaled = np.asarray(uvs, np.float64) * np.array([width / side, height / side])
    return np.clip(scaled[indices], 0.0, 1.0).astype(np.float32)


def _options() -> dict:
    return {
        "chart": {
            "max_iterations": CHART_MAX_ITERATIONS,
            "normal_deviation_weight": CHART_NORMAL_DEVIATION_WEIGHT,
            "max_cost": CHART_MAX_COST,
        },
        "pack": {
            "resolution": PACK_RESOLUTION,
            "padding": PACK_PADDING,
            "bilinear": True,
            "blockAlign": False,
            "bruteForce": False,
            "rotate_charts": True,
        },
    }


def _run_child(points: np.ndarray, triangles: np.ndarray, prim_path: str) -> dict:
    given = io.BytesIO()
    np.savez(given, points=points, triangles=triangles, options=np.array(json.dumps(_options())))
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
        raise _failed(prim_path, f"xatlas {xatlas_version()} stopped ({why}) on this mesh")
    with np.load(io.BytesIO(done.stdout), allow_pickle=False) as result:
        return {name: result[name] for name in result.files}


def _failed(prim_path: str, what: str) -> GeometryError:
    return GeometryError(
        prim_path,
        "WearAutoUVFailed",
        f"no automatic UVs: {what}; give the mesh UVs of its own (laid out in the 0-1 square "
        "or in UDIM tiles), or set wear:autoUV = false to see why its UVs are unusable",
    )
