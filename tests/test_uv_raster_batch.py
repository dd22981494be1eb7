"""Batched UV-overlap rasters give each mesh the value of its own raster."""

from __future__ import annotations

import meshes
import numpy as np

from usdwear.bake.uv_raster import overlap_fraction, overlap_fractions


def test_a_batch_gives_every_mesh_the_fraction_of_its_own_raster(monkeypatch):
    from usdwear.bake import uv_raster

    rng = np.random.default_rng(3)
    box = meshes.box((1, 1, 1), subdivisions=2).uvs
    folded = box.copy()
    folded[: len(box) // 3] = folded[len(box) // 3 : 2 * (len(box) // 3)]  # shared texels
    uv_sets = [box, folded, rng.uniform(0, 1, (40, 3, 2)), np.zeros((0, 3, 2))]
    uv_sets += [meshes.uv_sphere(1.0).uvs, rng.uniform(-0.5, 1.5, (7, 3, 2))]
    alone = [overlap_fraction(uvs) for uvs in uv_sets]
    assert alone[0] == 0.0 and alone[1] > 0.1 and alone[3] == 0.0
    assert overlap_fractions(uv_sets) == alone
    monkeypatch.setattr(uv_raster, "BATCH_TEXELS", 1)  # one mesh per batch: same values
    assert overlap_fractions(uv_sets) == alone
    assert overlap_fractions(uv_sets, resolution=32) == [
        overlap_fraction(uvs, resolution=32) for uvs in uv_sets
    ]
