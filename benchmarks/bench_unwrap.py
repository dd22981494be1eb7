"""Automatic UVs on meshes built to break them: polygons split by xatlas's triangle charts
(before: xatlas alone; after: usdwear's polygon-safe unwrap), overlap and time.

    python benchmarks/bench_unwrap.py [--quick]

Meshes: lumpy quad spheres (sculpts whose quads fold along a diagonal) of 2k, 32k and 50k
quads, long thin quads round a cylinder with two 256-gon caps, a cylinder with concave
star-shaped caps, and the 81,920-triangle icosphere xatlas 0.0.11 crashes on. Printed per
mesh: triangles, polygons, polygons split before and after, UV overlap (share of covered
texels two triangles share, at validate's grid), seconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from machine import describe

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_unwrap_polygons import _capped_cylinder, _fan, _sculpt, _split  # noqa: E402

from usdwear.bake.unwrap import automatic_uvs  # noqa: E402
from usdwear.bake.uv_raster import check_resolution, overlap_fraction  # noqa: E402
from usdwear.errors import GeometryError  # noqa: E402


def _icosphere():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=6)
    faces = [list(map(int, f)) for f in sphere.faces]
    return np.asarray(sphere.vertices), faces


MESHES = {
    "sculpt 2k quads": lambda: _sculpt(64, 34, 0.1),
    "sculpt 32k quads": lambda: _sculpt(256, 130, 0.01),
    "sculpt 50k quads": lambda: _sculpt(320, 160, 0.01),
    "thin quads + 256-gon caps": lambda: _capped_cylinder(),
    "concave star caps": lambda: _capped_cylinder(segments=40, radius=0.3, star=True),
    "icosphere 81,920 triangles": _icosphere,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="skip the 32k and 50k sculpts")
    args = parser.parse_args()
    print(describe())
    print(f"{'mesh':28} {'triangles':>9} {'polygons':>8} {'split before':>12} "
          f"{'split after':>11} {'overlap':>8} {'seconds':>8}")  # fmt: skip
    for name, make in MESHES.items():
        if args.quick and "k quads" in name and not name.startswith("sculpt 2k"):
            continue
        points, faces = make()
        triangles, corners = _fan(faces)
        try:
            before = str(_split(corners, automatic_uvs(points, triangles)))
        except GeometryError:
            before = "crash"
        started = time.perf_counter()
        uvs = automatic_uvs(points, triangles, corners=corners)
        seconds = time.perf_counter() - started
        overlap = overlap_fraction(uvs, resolution=check_resolution(len(triangles)))
        print(f"{name:28} {len(triangles):>9} {len(faces):>8} {before:>12} "
              f"{_split(corners, uvs):>11} {overlap:>8.4f} {seconds:>8.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
