"""The xatlas call of :mod:`usdwear.bake.unwrap`, run as a child process.

xatlas is C++ that crashes (a segmentation fault) on some meshes (jpcy/xatlas issue 151):
in its own process such a crash is survived (the mesh is charted in parts,
:mod:`usdwear.bake.unwrap`), never the end of the run. Run by path
(``python xatlas_child.py``) it imports only numpy and xatlas. It reads one ``.npz`` from
stdin (``points`` (n, 3) float32, ``triangles`` (m, 3) uint32, ``options``: JSON of the
chart and pack options, and optionally ``uvs`` (n, 2) float32: charts given, only packed)
and writes one to stdout: ``vertex_map``, ``indices``, ``uvs`` of
atlas 0 and ``atlas`` = (atlas count, width, height).
"""

from __future__ import annotations

import io
import json
import sys

import numpy as np
import xatlas


def parametrize(points: np.ndarray, triangles: np.ndarray, options: dict, uvs=None) -> dict:
    """xatlas's atlas 0 of a mesh with the given chart and pack options (``uvs``: the
    vertices' UVs, whose islands are packed as they are)."""
    atlas = xatlas.Atlas()
    atlas.add_mesh(points, triangles, uvs=uvs)
    chart_options = xatlas.ChartOptions()
    for name, value in options["chart"].items():
        setattr(chart_options, name, value)
    pack_options = xatlas.PackOptions()
    for name, value in options["pack"].items():
        setattr(pack_options, name, value)
    atlas.generate(chart_options, pack_options)
    vertex_map, indices, uvs = atlas[0]
    return {
        "vertex_map": vertex_map,
        "indices": indices,
        "uvs": uvs,
        "atlas": np.array([atlas.atlas_count, atlas.width, atlas.height], np.int64),
    }


def main() -> int:
    with np.load(io.BytesIO(sys.stdin.buffer.read()), allow_pickle=False) as given:
        points, triangles = given["points"], given["triangles"]
        options = json.loads(str(given["options"]))
        uvs = given["uvs"] if "uvs" in given.files else None
    result = parametrize(points, triangles, options, uvs)
    out = io.BytesIO()
    np.savez(out, **result)
    sys.stdout.buffer.write(out.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
