"""Grid AO (usdwear.bake.texel_grid): traced on a coarse grid, blended between, traced in full
where the surface is not smooth; against the full bake of the same mesh."""

from __future__ import annotations

import dataclasses

import meshes
import numpy as np
import pytest

from usdwear.bake import BakeSettings, occluder_triangles, resolve_settings
from usdwear.bake.baker import bake_resolved
from usdwear.bake.lookup import texel_lookup
from usdwear.bake.texel_grid import GRID_METRES, MAX_STEP, grid_step


@pytest.mark.parametrize(
    ("texel", "step"), [(0.0005, MAX_STEP), (0.002, 4), (0.003, 2), (0.004, 2), (0.005, 1)]
)
def test_the_grid_step_keeps_its_span_within_grid_metres(texel, step):
    assert grid_step(texel) == step
    assert step == 1 or step * texel <= GRID_METRES


def _bake(step: int, *, workers: int = 2, resolution: int = 512, rays: int = 16):
    # a small flight (2 mm texels at 512^2): steps 5 cm high, islands one per tread and riser
    stairs = meshes.stair_block(steps=3, width=0.35, rise=0.05, run=0.08, subdivisions=2)
    resolved = resolve_settings(
        stairs, BakeSettings(resolution=resolution, ao_rays=rays, curvature_radius=0.01)
    )
    corners = occluder_triangles(stairs, (), resolved.ao_distance + resolved.offset)
    timings: dict = {}
    settings = dataclasses.replace(resolved, ao_step=step)
    maps = bake_resolved(stairs, corners, settings, workers=workers, timings=timings)
    return maps, timings, resolved


@pytest.fixture(scope="module")
def bakes():
    full, full_timings, resolved = _bake(1)
    grid, grid_timings, _ = _bake(4)
    return full, grid, full_timings, grid_timings, resolved


def test_fine_texels_get_a_grid_and_trace_a_fraction(bakes):
    full, grid, full_timings, grid_timings, resolved = bakes
    assert resolved.ao_step == 4
    assert full_timings["ao_traced"] == full_timings["samples"]
    assert grid_timings["ao_traced"] < 0.5 * grid_timings["samples"]
    assert full_timings["curvature_evaluated"] == full_timings["samples"]
    assert grid_timings["curvature_evaluated"] < 0.5 * grid_timings["samples"]


def test_grid_ao_stays_close_to_the_full_bake(bakes):
    full, grid, *_ = bakes
    covered = full.coverage
    diff = np.abs(grid.ao[covered].astype(np.float64) - full.ao[covered])
    # the full bake is a 16-ray estimate (noise ~0.1 where half open): the grid smooths it
    assert np.sqrt(np.mean(diff**2)) < 0.06
    assert np.percentile(diff, 99) < 0.25
    bend = np.abs(grid.curvature[covered].astype(np.float64) - full.curvature[covered])
    assert np.sqrt(np.mean(bend**2)) < 0.05


def test_grid_texels_and_cells_reaching_past_an_island_are_traced_as_the_full_bake(bakes):
    full, grid, *_ = bakes
    n, step = full.resolution, 4
    stairs = meshes.stair_block(steps=3, width=0.35, rise=0.05, run=0.08, subdivisions=2)
    sampled = np.zeros(n * n, dtype=bool)
    sampled[texel_lookup(stairs, n).sample_texel] = True
    sampled = sampled.reshape(n, n)
    rows, cols = np.nonzero(sampled)
    on_grid = (rows % step == 0) & (cols % step == 0)
    # the corners of each sample's grid cell that its blend would need
    r0, c0 = rows // step * step, cols // step * step
    padded = np.zeros((n + step, n + step), dtype=bool)
    padded[:n, :n] = sampled
    reaches_out = ~padded[r0, c0]
    reaches_out |= (cols % step > 0) & ~padded[r0, c0 + step]
    reaches_out |= (rows % step > 0) & ~padded[r0 + step, c0]
    reaches_out |= (rows % step > 0) & (cols % step > 0) & ~padded[r0 + step, c0 + step]
    traced = on_grid | reaches_out
    # every crease and nosing of the flight is an island border, so these are its texels
    assert reaches_out.sum() > 1000
    for name in ("ao", "curvature"):
        np.testing.assert_array_equal(
            getattr(grid, name)[rows[traced], cols[traced]],
            getattr(full, name)[rows[traced], cols[traced]],
        )
    blended = ~traced
    assert (grid.ao[rows[blended], cols[blended]] != full.ao[rows[blended], cols[blended]]).any()


def test_grid_ao_is_the_same_bytes_for_any_thread_count(bakes):
    _, grid, *_ = bakes
    one, _, _ = _bake(4, workers=1)
    assert one.ao.tobytes() == grid.ao.tobytes()
    assert one.curvature.tobytes() == grid.curvature.tobytes()


def test_coarse_texels_are_traced_in_full():
    # 8 mm texels: the grid would span beyond GRID_METRES, so every texel is traced
    maps, timings, resolved = _bake(1, resolution=128)
    assert resolve_settings(
        meshes.stair_block(steps=3, width=0.35, rise=0.05, run=0.08, subdivisions=2),
        BakeSettings(resolution=128),
    ).ao_step in (1, 2)
    assert timings["ao_traced"] == timings["samples"]
