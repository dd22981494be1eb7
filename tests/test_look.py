"""The look as data: defaults, digest, validation, and every field reaching the textures."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from wear_maps import make_maps, stair_maps, uv_grid

from usdwear.cache.patterns import pattern_key
from usdwear.errors import UsageInputError
from usdwear.look import (
    DEFAULT_LOOK,
    DIRT_LEVELS,
    DirtLevelLook,
    GrimeLayerLook,
    HighWearLook,
    Look,
    part_types,
)
from usdwear.materials import dirt
from usdwear.wear.parameters import WearParameters
from usdwear.wear.relief import relief_normal
from usdwear.wear.stack import precompute_patterns, story_channels

N = 32


def leaves(part, path=()):
    """``(path, value)`` of every leaf field of a look part, depth first."""
    for f in dataclasses.fields(part):
        value = getattr(part, f.name)
        if dataclasses.is_dataclass(value):
            yield from leaves(value, (*path, f.name))
        else:
            yield (*path, f.name), value


LEAVES = list(leaves(DEFAULT_LOOK))


def nested(path, value) -> dict:
    """``{"a": {"b": value}}`` for path ``("a", "b")``: what ``Look.replace`` takes."""
    out = value
    for name in reversed(path[1:]):
        out = {name: out}
    return {path[0]: out}


def _candidates(x):
    if isinstance(x, int):
        return [x + 1]
    return [x * 1.1, x * 0.9, x + 0.01, x - 0.01] if x else [0.01]


def changed_look(path, value) -> Look:
    """DEFAULT_LOOK with leaf ``path`` moved a little (to the first valid value tried)."""
    options = []
    if isinstance(value, tuple):
        for i, item in enumerate(value):
            options += [value[:i] + (c,) + value[i + 1 :] for c in _candidates(item)]
    else:
        options = _candidates(value)
    for option in options:
        try:
            return DEFAULT_LOOK.replace(**nested(path, option))
        except UsageInputError:
            continue
    raise AssertionError(f"no valid change of {'.'.join(path)} = {value!r}")


def test_default_look_is_the_thesis_look():
    look = DEFAULT_LOOK
    assert look == Look()
    assert tuple(look.dirt.level(v).threshold for v in DIRT_LEVELS) == (0.46, 0.24, 0.08)
    assert (look.dirt.stain.scan_level, look.dirt.stain.scan_contrast) == (0.8, 0.3)
    assert look.dirt.deposit.amount == 0.95 and look.dirt.band_softness == 0.07
    assert look.surface.exposure_ao_range == (0.45, 0.95)
    assert look.edge_wear.high.level == 0.62 and look.edge_wear.high.grunge_mix == (0.65, 0.35)
    assert look.edge_wear.low.grain_stretch == 6.0 and look.edge_wear.grunge_floor == 0.3
    assert look.walk.grunge_mix == (0.6, 0.25, 0.15) and look.walk.up_range == (0.5, 0.8)
    assert look.stairs.up_range == look.walk.up_range  # one range before the split
    assert look.dust.noise_range == (-0.5, 1.2) and look.usage.slope_samples == 3
    assert look.layer.micro_occlusion == 0.25
    assert look.materials.cement.color == (0.29, 0.28, 0.26)
    assert look.materials.cement.relief_depth == 0.0004 + 0.0003
    assert look.materials.wood.grain_stretch == 25.0 and look.materials.wood.ring_spacing == 0.035
    assert look.materials.paint.thickness == 0.0001
    grime = look.materials.grime
    assert grime.deposit.color == (0.055, 0.048, 0.04) and grime.dust.thickness == 0.00008
    assert {grime.layer(kind).clump_size for kind in (*DIRT_LEVELS, "dust")} == {0.05}


def test_look_is_hashable_json_and_reads_back():
    look = DEFAULT_LOOK.replace(walk={"edge_boost": 3.0})
    assert hash(look) == hash(DEFAULT_LOOK.replace(walk={"edge_boost": 3.0}))
    text = json.dumps(look.as_dict())
    assert Look.from_dict(json.loads(text)) == look  # lists become tuples again
    assert Look.from_dict({"walk": {"edge_boost": 3}}) == look  # the rest keeps its defaults
    leaf_types = {type(v) for _, v in leaves(look)}
    assert leaf_types == {float, int, tuple}
    # every part has defaults but the per-level ones, whose values are given where named
    required = {DirtLevelLook, GrimeLayerLook}
    assert all(isinstance(cls(), cls) for cls in part_types() if cls not in required)


def test_digest_is_stable_across_processes_and_spellings():
    digest = DEFAULT_LOOK.digest()
    assert len(digest) == 64 and set(digest) <= set("0123456789abcdef")  # sha256 hex
    assert Look.from_dict(json.loads(json.dumps(DEFAULT_LOOK.as_dict()))).digest() == digest
    assert DEFAULT_LOOK.replace(dirt={"edge_masking": 1}).digest() == digest  # 1 is 1.0
    code = "from usdwear.look import DEFAULT_LOOK; print(DEFAULT_LOOK.digest())"
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert out.stdout.strip() == digest


def test_every_leaf_field_changes_the_digest_and_the_pattern_key():
    assert len(LEAVES) > 100
    params = WearParameters()
    digests = {DEFAULT_LOOK.digest()}
    keys = {pattern_key("bake", params)}
    for path, value in LEAVES:
        look = changed_look(path, value)
        assert look != DEFAULT_LOOK, path
        digests.add(look.digest())
        keys.add(pattern_key("bake", dataclasses.replace(params, look=look)))
    assert len(digests) == len(keys) == len(LEAVES) + 1  # every change its own digest and key


def _exercising_maps(texel_size: float):
    """Maps on which every filter has work: AO, curvature and up_facing sweep their ranges in
    different directions, over the stairs' object-space positions; curvature stays below
    full convexity, so dirt and edge wear meet. ``texel_size`` 0 (unknown) keeps all material
    relief and skips the blurs measured in texels."""
    u, t = uv_grid(N)
    up = np.cos(2 * np.pi * (1.5 * u + 0.5 * t))
    curvature = 0.45 * np.sin(2 * np.pi * (2.0 * t + 0.25 * u))
    ao = 0.7 + 0.3 * np.cos(2 * np.pi * (3.0 * u - t))
    normal = np.zeros((N, N, 3))
    normal[..., 2] = 1.0
    return make_maps(
        N,
        ao=ao,
        curvature=curvature,
        world_normal=normal,
        up_facing=up,
        # a texel's neighbours lie one texel size away (the stairs shrink to fit fine texels)
        position=stair_maps(N).position * np.float32(texel_size * N if texel_size else 1.0),
        texel_size=texel_size,
    )


def _textures(maps, look: Look, under: str) -> dict[str, bytes]:
    params = WearParameters(under_material=under, stairs=True, seed=4, grain_axis=1, look=look)
    u, t = uv_grid(N)
    usage = np.clip(0.55 * u + 0.55 * t, 0, 1).astype(np.float32)
    patterns = precompute_patterns(maps, params)
    surface = story_channels(maps, usage, params, patterns=patterns)
    channels = {
        f.name: getattr(surface, f.name)
        for f in dataclasses.fields(surface)
        if getattr(surface, f.name) is not None
    }
    channels["normal"] = relief_normal(surface.height, maps, look)
    return {name: value.tobytes() for name, value in channels.items()}


#: thresholds a small move does not cross on these maps, each with its own test
SWITCHES_TESTED_ELSEWHERE = {
    "scratches.climb_slope": "test_scratches.py::test_climb_slope_decides_what_is_a_flight",
}


def test_every_look_field_changes_the_textures():
    """No field of the look is dead: moving any one of them changes the surface maps (on
    3 cm texels, where the blurs act, on texels of unknown size, where all relief shows, or on
    0.4 mm texels, where the relief filter acts)."""
    configurations = [_exercising_maps(1.0 / N), _exercising_maps(0.0), _exercising_maps(4e-4)]
    reference = {
        (k, under): _textures(maps, DEFAULT_LOOK, under)
        for k, maps in enumerate(configurations)
        for under in ("cement", "wood")
    }
    unchanged = []
    for path, value in LEAVES:
        if ".".join(path) in SWITCHES_TESTED_ELSEWHERE:
            continue
        wood_only = path[:2] == ("materials", "wood") or path[-1] == "grain_stretch"
        under = "wood" if wood_only else "cement"
        look = changed_look(path, value)
        if all(
            _textures(maps, look, under) == reference[k, under]
            for k, maps in enumerate(configurations)
        ):
            unchanged.append(".".join(path))
    assert not unchanged


def test_a_changed_look_changes_the_pattern_arrays():
    maps = stair_maps(N)
    params = WearParameters(seed=1)
    base = precompute_patterns(maps, params)
    look = DEFAULT_LOOK.replace(edge_wear={"high": {"level": 0.7}}, dust={"noise_size": 0.4})
    other = precompute_patterns(maps, dataclasses.replace(params, look=look))
    assert other.look == look and other.key != base.key
    assert not np.array_equal(other.edge.edge_filter_high, base.edge.edge_filter_high)
    assert not np.array_equal(other.dust.dust_base, base.dust.dust_base)
    # untouched by both
    assert np.array_equal(other.edge.edge_filter_low, base.edge.edge_filter_low)


def test_material_functions_read_their_look():
    position = stair_maps(N).position
    grime = DEFAULT_LOOK.materials.grime
    darker = grime.replace(stain={"color": (0.05, 0.05, 0.05)})
    plain = dirt(position, level="stain", pattern_scale=0.25, seed=0)
    dark = dirt(position, level="stain", pattern_scale=0.25, seed=0, look=darker)
    assert dark.base_color.mean() < plain.base_color.mean()
    assert np.array_equal(dark.roughness, plain.roughness)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"dirt": {"stain": {"amount": 1.4}}}, "Look.dirt.stain.amount"),
        ({"dirt": {"film": {"threshold": 0.5}}}, "Look.dirt.film.threshold"),
        ({"surface": {"exposure_ao_range": (0.9, 0.4)}}, "Look.surface.exposure_ao_range"),
        ({"surface": {"exposure_ao_range": (0.4, 1.2)}}, "Look.surface.exposure_ao_range"),
        ({"edge_wear": {"high": {"grunge_size": 0.0}}}, "Look.edge_wear.high.grunge_size"),
        ({"edge_wear": {"scan_contrast": float("nan")}}, "Look.edge_wear.scan_contrast"),
        ({"walk": {"grunge_mix": (0.6, 0.4)}}, "Look.walk.grunge_mix"),
        ({"usage": {"slope_samples": 0}}, "Look.usage.slope_samples"),
        ({"usage": {"slope_samples": 2.5}}, "Look.usage.slope_samples"),
        ({"materials": {"paint": {"thickness": -1e-4}}}, "Look.materials.paint.thickness"),
        ({"materials": {"grime": {"dust": {"color": (1.0, 0.5)}}}},
         "Look.materials.grime.dust.color"),
        ({"materials": {"cement": {"pore_depth": 0.0, "aggregate_height": 0.0}}},
         "Look.materials.cement.pore_depth"),
        ({"dust": {"sparkle": 1.0}}, "Look.dust.sparkle"),
        ({"layer": "thick"}, "Look.layer"),
    ],
)  # fmt: skip
def test_invalid_values_are_errors_naming_the_field(changes, field):
    with pytest.raises(UsageInputError) as error:
        DEFAULT_LOOK.replace(**changes)
    assert error.value.argument == field
    with pytest.raises(UsageInputError):
        Look.from_dict(changes)


def test_a_part_made_directly_names_its_class_and_parameters_need_a_look():
    with pytest.raises(UsageInputError) as error:
        HighWearLook(level=1.5)
    assert error.value.argument == "HighWearLook.level"
    with pytest.raises(UsageInputError) as error:
        WearParameters(look={"dirt": {}})
    assert error.value.argument == "look"


def test_the_three_dirt_levels_read_as_three():
    grime = DEFAULT_LOOK.materials.grime
    levels = [grime.layer(level) for level in DIRT_LEVELS]  # heavy to low use
    # what each level makes of a mid-grey paint at full strength: a level lets its
    # transmittance of the paint through, filtered by its hue, over its own colour
    paint = 0.4
    luminance = []
    for layer in levels:
        colour = np.asarray(layer.color)
        seen = layer.transmittance * paint * colour / colour.max()
        seen += (1 - layer.transmittance) * colour
        luminance.append(float(np.dot(seen, (0.2126, 0.7152, 0.0722))))
    stain, film, deposit = luminance
    # film: a veil that darkens the paint a little; stain: a stronger discolouration; deposit:
    # a dark crust (measured 0.32, 0.27, 0.05 over paint 0.4)
    assert paint > 1.15 * film and film > 1.1 * stain and stain > 2 * deposit, luminance
    for layer in levels:  # low saturation: brownish dirt over green paint reads as rust
        color = np.asarray(layer.color)
        assert (color.max() - color.min()) / color.max() < 0.3
    roughness = [layer.roughness for layer in levels]
    assert len({round(r, 2) for r in roughness}) == 3  # their sheens differ too
