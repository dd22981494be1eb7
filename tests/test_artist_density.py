"""The artist's texel density (usdwear.source.density) and the resolution that keeps it
(issue 24, part 2): a mesh wearing its own textured material never gets wear textures coarser
than those textures on its surface."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fixtures import make_source_looks as fx
from pxr import Usd

from usdwear import apply_wear
from usdwear.cache.unwrap import UnwrapCache
from usdwear.pipeline.tasks import (
    FROM_ARTIST,
    FROM_DENSITY,
    ProcessOptions,
    detail_capped,
    effective_summary,
    mesh_task,
    resolution_of,
    wear_geometry,
)
from usdwear.source.density import artist_density
from usdwear.usd.geometry import extract_mesh

MESH = "/Asset/Grid"


def _asset(folder, *, diffuse_size: int, transform=None, finish="bound"):
    """The fixture's textured grid (1 m square, UVs 0-1) with a diffuse of ``diffuse_size``
    pixels (the packed and normal textures stay 256^2), under WearAPI."""
    path = fx.make_textured(folder, transform=transform)
    fx.write_image(folder / "textured_diffuse.png", fx.diffuse_stored, size=diffuse_size)
    stage = Usd.Stage.Open(str(path))
    apply_wear(stage, "/Asset", finish=finish)
    stage.GetRootLayer().Save()
    return stage


def _task(stage):
    mesh = stage.GetPrimAtPath(MESH)
    task = mesh_task(mesh, stage.GetPrimAtPath("/Asset"), "grid", [])
    task.geometry = extract_mesh(mesh)
    task.geometry = wear_geometry(mesh, task, None, UnwrapCache(None))
    return task


def test_the_density_is_the_densest_texture_per_metre_of_surface(tmp_path):
    stage = _asset(tmp_path, diffuse_size=1024)
    prim = stage.GetPrimAtPath(MESH)
    density = artist_density(prim, extract_mesh(prim))
    # 1024 pixels across a 1 m grid whose st spans 0-1 (the 256^2 textures are coarser)
    assert density.texels_per_metre == pytest.approx(1024.0, rel=1e-6)
    assert density.texture == "./textured_diffuse.png"
    assert density.size == (1024, 1024)


def test_repeats_of_a_transform2d_count(tmp_path):
    stage = _asset(tmp_path, diffuse_size=512, transform=fx.TRANSFORM)
    prim = stage.GetPrimAtPath(MESH)
    sx, sy = fx.TRANSFORM["scale"]
    density = artist_density(prim, extract_mesh(prim))
    assert density.texels_per_metre == pytest.approx(512.0 * math.sqrt(sx * sy), rel=1e-6)


def test_a_bound_finish_gets_at_least_the_artists_resolution(tmp_path):
    stage = _asset(tmp_path, diffuse_size=2048)
    task = _task(stage)
    assert resolution_of(task, ProcessOptions()) == (2048, FROM_ARTIST)
    summary = effective_summary(stage.GetPrimAtPath(MESH))
    assert summary["resolution"] == 2048
    assert summary["resolution_from"].startswith(FROM_ARTIST)
    assert "./textured_diffuse.png" in summary["resolution_from"]
    assert detail_capped(task, ProcessOptions()) is None
    # --resolution still wins
    assert resolution_of(task, ProcessOptions(resolution=256))[0] == 256


def test_coarse_artist_textures_leave_the_density_alone(tmp_path):
    stage = _asset(tmp_path, diffuse_size=128)  # 256 texels a metre at most, under 512
    task = _task(stage)
    assert task.artist.texels_per_metre == pytest.approx(256.0, rel=1e-6)
    assert resolution_of(task, ProcessOptions()) == (512, FROM_DENSITY)


def test_usdwears_own_paint_ignores_the_artists_textures(tmp_path):
    stage = _asset(tmp_path, diffuse_size=2048, finish="paint")
    task = _task(stage)
    assert task.artist is None
    assert resolution_of(task, ProcessOptions()) == (512, FROM_DENSITY)


def test_more_detail_than_the_largest_map_is_capped_with_a_named_warning(tmp_path):
    repeats = {"scale": (16.0, 16.0), "rotation": 0.0, "translation": (0.0, 0.0)}
    stage = _asset(tmp_path, diffuse_size=1024, transform=repeats)
    task = _task(stage)
    assert task.artist.texels_per_metre == pytest.approx(16384.0, rel=1e-6)
    assert resolution_of(task, ProcessOptions()) == (8192, FROM_ARTIST)
    warning = detail_capped(task, ProcessOptions())
    assert warning.startswith(f"<{MESH}> WearDetailCapped")
    assert "./textured_diffuse.png" in warning and "8192^2 keeps 8192 a metre (50 %)" in warning


def test_a_texture_that_does_not_resolve_is_left_out(tmp_path):
    stage = _asset(tmp_path, diffuse_size=1024)
    (tmp_path / "textured_diffuse.png").unlink()
    prim = stage.GetPrimAtPath(MESH)
    density = artist_density(prim, extract_mesh(prim))
    assert density.texels_per_metre == pytest.approx(256.0, rel=1e-6)  # packed / normal


def test_place2d_scale_enlarges_the_image_and_transform2d_repeats_it():
    from usdwear.source.density import _coordinates
    from usdwear.source.graph import Link, Node

    reader = Node("st", "ND_texcoord_vector2", {"index": 0.0})
    place = Node(
        "place", "ND_place2d_vector2", {"texcoord": Link(reader, "out"), "scale": (4.0, 4.0)}
    )
    image = Node("image", "ND_image_color3", {"texcoord": Link(place, "out")})
    assert _coordinates(image, "st") == ("st", 1.0 / 16.0)
    primvar = Node("read", "UsdPrimvarReader_float2", {"varname": "st1"})
    transform = Node("t", "UsdTransform2d", {"in": Link(primvar, "result"), "scale": (2.0, 3.0)})
    texture = Node("tex", "UsdUVTexture", {"st": Link(transform, "result")})
    assert _coordinates(texture, "st") == ("st1", 6.0)


@pytest.mark.parametrize("greedy_drops", [0, 32])
def test_the_kept_triangles_are_found_in_order_whatever_the_path(monkeypatch, greedy_drops):
    """source.texels._kept_rows: the rows of the full triangulation the geometry kept (it drops
    zero-area triangles, duplicates of one face together), by the greedy walk or the hashed
    sort; a reordered set is no subsequence (None: WearBadTopology)."""
    from usdwear.source import texels

    monkeypatch.setattr(texels, "GREEDY_DROPS", greedy_drops)
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(1, 300))
        faces = np.sort(rng.integers(0, n // 2 + 1, n))
        triangles = rng.integers(0, 5, (n, 3))
        full = np.column_stack([faces, triangles])
        _, group = np.unique(full, axis=0, return_inverse=True)
        keep = (rng.random(n) > rng.choice([0.0, 0.02, 0.3]))[group.reshape(-1)]
        rows = texels._kept_rows(faces, triangles, faces[keep], triangles[keep])
        assert rows is not None and np.array_equal(rows, np.flatnonzero(keep))
    swapped = texels._kept_rows(
        np.array([0, 0]), np.array([[1, 2, 3], [4, 5, 6]]), np.array([0, 0]),
        np.array([[4, 5, 6], [1, 2, 3]]),
    )  # fmt: skip
    assert swapped is None
