"""Scratches (thesis 2.1.1): their directions, their prefilter and what they do to the output."""

from __future__ import annotations

import math

import numpy as np
from wear_maps import flat_maps, stair_maps

from usdwear.look import DEFAULT_LOOK
from usdwear.wear.layers.scratches import (
    MIN_GROOVE_TEXELS,
    climb_direction,
    groove_width,
    object_up,
    scratch_frames,
)
from usdwear.wear.parameters import WearParameters
from usdwear.wear.stack import precompute_patterns, story_channels

N = 128


def _treads(maps) -> np.ndarray:
    return (maps.up_facing > 0.99) & (np.abs(maps.curvature) < 1e-3)


def test_a_flight_climbs_along_its_run_and_a_floor_does_not():
    stairs = stair_maps(N)  # two steps climbing along object y, z up: rise 0.2 over 0.3 run
    up = object_up(stairs.position, stairs.up_facing, stairs.coverage)
    assert abs(up[2]) > math.cos(math.radians(1.0))  # within a degree (nosings count a little)
    along = climb_direction(stairs.position, stairs.up_facing, stairs.coverage, up, 0.2)
    assert along is not None and abs(abs(along[1]) - 1.0) < 1e-3
    floor = flat_maps(N)
    up = object_up(floor.position, floor.up_facing, floor.coverage)
    assert climb_direction(floor.position, floor.up_facing, floor.coverage, up, 0.2) is None


def test_tread_scratches_run_either_side_of_the_walking_direction():
    frames = scratch_frames(stair_maps(N), DEFAULT_LOOK, seed=3, stairs=True)
    assert len(frames.climb) == 2
    half = math.radians(DEFAULT_LOOK.scratches.climb_spread) / 2
    for frame in frames.climb:
        # in the tread's plane, at half the spread from +-y (the walking direction)
        assert abs(frame[0][2]) < 0.01
        assert math.isclose(abs(frame[0][1]), math.cos(half), abs_tol=1e-3)
    # without the stairs switch every surface takes the random families only
    assert scratch_frames(stair_maps(N), DEFAULT_LOOK, seed=3, stairs=False).climb == ()


def test_climb_slope_decides_what_is_a_flight():
    """The two steps rise 0.67 over their run: a threshold above that makes them a floor."""
    maps = stair_maps(N)
    steep = DEFAULT_LOOK.replace(scratches={"climb_slope": 0.8})
    assert scratch_frames(maps, steep, seed=3, stairs=True).climb == ()
    flight = precompute_patterns(maps, WearParameters(stairs=True, seed=3))
    floor = precompute_patterns(maps, WearParameters(stairs=True, seed=3, look=steep))
    treads = _treads(maps)
    lines = flight.scratches.scratch_lines[treads], floor.scratches.scratch_lines[treads]
    assert not np.array_equal(*lines)


def test_tread_scratches_are_long_along_the_walking_direction():
    """On the treads (t runs along the climb, u across the width) the grooves change far less
    along t than across it."""
    maps = stair_maps(256)
    patterns = precompute_patterns(maps, WearParameters(stairs=True, seed=3, pattern_scale=0.5))
    lines = np.asarray(patterns.scratches.scratch_lines)
    treads = _treads(maps)
    inner = treads & np.roll(treads, 1, 0) & np.roll(treads, -1, 0)
    inner &= np.roll(treads, 1, 1) & np.roll(treads, -1, 1)
    along = np.abs(np.diff(lines, axis=0))[inner[1:]].mean()
    across = np.abs(np.diff(lines, axis=1))[inner[:, 1:]].mean()
    assert lines[treads].max() > 0.5
    assert along < 0.5 * across, (along, across)


def test_grooves_finer_than_two_texels_are_widened_and_made_shallower():
    look = DEFAULT_LOOK
    wanted = look.scratches.width * look.scratches.spacing * 0.25
    fine = groove_width(look, 0.25, wanted / 10)
    assert fine == (wanted, 1.0)
    coarse_texel = wanted  # a groove one texel wide
    drawn, kept = groove_width(look, 0.25, coarse_texel)
    assert drawn == MIN_GROOVE_TEXELS * coarse_texel
    assert math.isclose(kept, 1.0 / MIN_GROOVE_TEXELS)


def test_heavy_use_scratches_roughen_the_treads_and_light_use_does_not():
    maps = stair_maps(N)
    treads = _treads(maps)
    none = DEFAULT_LOOK.replace(scratches={"roughness": 0.0, "depth": 0.0})

    def roughness(usage, look):
        params = WearParameters(stairs=True, seed=3, look=look)
        patterns = precompute_patterns(maps, params)
        used = np.full((N, N), usage, np.float32)
        return story_channels(maps, used, params, patterns=patterns).roughness

    # what the scratches add (their roughness and the paint their deep grooves cut)
    heavy = roughness(1.0, DEFAULT_LOOK) - roughness(1.0, none)
    light = roughness(0.2, DEFAULT_LOOK) - roughness(0.2, none)
    assert heavy[treads].max() > 0.1
    assert np.abs(light[treads]).max() < 1e-6
