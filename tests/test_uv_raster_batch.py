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


def test_the_compiled_covering_search_is_the_reference_byte_for_byte(monkeypatch):
    """usdwear.bake.uv_raster_compiled against the numpy reference in chunks of candidate
    pairs (two workers, small chunks so merges across chunks happen): shared edges, overlaps,
    slivers, triangles beyond the grid, both windings."""
    from usdwear.bake import uv_raster, uv_raster_compiled

    if not uv_raster_compiled.AVAILABLE:
        import pytest

        pytest.skip("numba not importable")
    rng = np.random.default_rng(8)
    sphere = meshes.uv_sphere(1.0).uvs
    grid_edges = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], dtype=float)
    sliver = np.array([[[0.1, 0.1], [0.9, 0.1000001], [0.5, 0.1000002]]])
    cases = [
        (sphere, 256),
        (np.concatenate([sphere, sphere[::-1] + 1e-3]), 128),  # overlapping copies
        (rng.uniform(-0.3, 1.3, (300, 3, 2)), 97),
        (np.concatenate([grid_edges, grid_edges[:, ::-1], sliver]), 8),
        (np.concatenate([grid_edges, sliver]), 64),
    ]
    monkeypatch.setattr(uv_raster, "LOOKUP_CHUNK_PAIRS", 5000)
    for uvs, n in cases:
        monkeypatch.setattr(uv_raster, "USE_COMPILED", False)
        reference = uv_raster.covering_triangles(uvs, n, workers=2)
        monkeypatch.setattr(uv_raster, "USE_COMPILED", True)
        compiled = uv_raster.covering_triangles(uvs, n)
        assert (reference[0] >= 0).any()
        assert np.array_equal(compiled[0], reference[0]), n
        assert np.array_equal(compiled[1].view(np.uint32), reference[1].view(np.uint32)), n
