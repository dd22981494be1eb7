"""Look tests on process outputs (textures), not on internal masks: what an artist sees."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom
from scipy import ndimage
from stages import define_box, write_usage_map

from usdwear.files.textures import read_image
from usdwear.look import DEFAULT_LOOK
from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.derive import pattern_seed
from usdwear.schema import settings

FAST = dict(ao_rays=4)


def _two_copies(folder, seed=0):
    """Two boxes, the same in object space, moved apart: a prop duplicated in layout."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "copies.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    root = UsdGeom.Xform.Define(stage, "/Set").GetPrim()
    for name, x in (("Left", -3.0), ("Right", 3.0)):
        xform = UsdGeom.Xform.Define(stage, f"/Set/{name}")
        xform.AddTranslateOp().Set(Gf.Vec3d(x, 0, 0))
        define_box(stage, f"/Set/{name}/Box", (1, 1, 1), (0, 0, 0.5))
    write_usage_map(folder / "usage.png")
    settings.apply_wear(root, usage_map="./usage.png", resolution=64, seed=seed, bake_alone=True)
    stage.Save()
    return path


def _detail(colour: np.ndarray) -> np.ndarray:
    """The fine pattern of a base colour: luminance less its 3-texel blur (what the shared
    usage map and AO put there is broad and cancels out)."""
    luminance = colour.mean(axis=-1)
    return (luminance - ndimage.gaussian_filter(luminance, 3)).ravel()


def _correlation(a, b) -> float:
    """Pearson correlation of two base colours' fine detail: 1.0 for a stamped copy."""
    return float(np.corrcoef(_detail(a), _detail(b))[0, 1])


def _base_colours(result, folder):
    return {
        r.mesh_path: read_image(folder / r.textures["baseColor"])[..., :3] for r in result.results
    }


def test_copies_of_one_mesh_get_their_own_patterns(tmp_path):
    path = _two_copies(tmp_path / "a")
    result = process(path, ProcessOptions(**FAST))
    assert not result.errors
    colours = _base_colours(result, path.parent)
    left, right = colours["/Set/Left/Box"], colours["/Set/Right/Box"]
    # same geometry, same usage, same authored seed: stamped copies before (correlation 1.0
    # measured with one seed for both); 0.21 with a seed of their own
    assert _correlation(left, right) < 0.5
    # but the same overall look: the mean colour of the copies agrees closely
    assert np.abs(left.mean(axis=(0, 1)) - right.mean(axis=(0, 1))).max() < 0.03


def test_wear_seed_still_changes_every_copy(tmp_path):
    first = _two_copies(tmp_path / "a", seed=0)
    second = _two_copies(tmp_path / "b", seed=1)
    a = _base_colours(process(first, ProcessOptions(**FAST)), first.parent)
    b = _base_colours(process(second, ProcessOptions(**FAST)), second.parent)
    for mesh in a:
        assert _correlation(a[mesh], b[mesh]) < 0.5  # measured 0.15 and 0.39


def test_the_pattern_seed_is_stable_and_in_range():
    assert pattern_seed(0, "/Set/Left/Box", "/Set") == pattern_seed(0, "/Set/Left/Box", "/Set")
    seeds = {pattern_seed(s, f"/R/M{i}", "/R") for s in range(4) for i in range(50)}
    assert len(seeds) == 200 and all(0 <= s < 2**31 - 1024 for s in seeds)
    # relative to the root: the same asset referenced under two roots gets the same patterns
    assert pattern_seed(3, "/A/Chair/Mesh", "/A") == pattern_seed(3, "/B/Chair/Mesh", "/B")


def _floor_top(base_colour: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The floor slab's top chart (stages.define_box: face 4, the atlas's middle top cell) as
    (colour, x, y): world x, y of each texel of the 4 x 4 m top face."""
    n = base_colour.shape[0]
    pad = 0.03
    u0, u1, v0, v1 = 1 / 3 + pad, 2 / 3 - pad, 0.5 + pad, 1 - pad
    rows = np.arange(n)[:, None] + 0.5
    cols = np.arange(n)[None, :] + 0.5
    v, u = 1 - rows / n, cols / n
    inside = (u > u0) & (u < u1) & (v > v0) & (v < v1)
    x = (u - u0) / (u1 - u0) * 4 - 2
    y = (v - v0) / (v1 - v0) * 4 - 2
    picked = np.broadcast_to(inside, (n, n))
    return (
        base_colour[picked],
        np.broadcast_to(x, (n, n))[picked],
        np.broadcast_to(y, (n, n))[picked],
    )


def test_dust_gathers_in_corners_more_than_on_open_floor(tmp_path):
    from stages import write_floor_and_block

    shot = write_floor_and_block(tmp_path / "shot")
    for name in ("default.png", "busy.png"):  # nobody walks here: usage 0 everywhere
        write_usage_map(shot.parent / "maps" / name, centre=(5.0, 5.0))
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:resolution").Set(256)
    stage.Save()
    result = process(shot, ProcessOptions(stories=["busy"], **FAST))
    assert not result.errors
    (floor,) = [r for r in result.results if r.mesh_path == "/Asset/Floor"]
    colour, x, y = _floor_top(read_image(shot.parent / floor.textures["baseColor"])[..., :3])
    # against the block's walls (the 1 m block stands in the middle): within 8 cm of its foot
    gap = np.maximum(np.abs(x), np.abs(y)) - 0.5
    corner, open_floor = (gap > 0.0) & (gap < 0.08), gap > 1.0
    luminance = colour.mean(axis=-1)  # dust is paler than the paint: it raises luminance
    paint = np.percentile(luminance[open_floor], 5)  # nearly bare paint
    dust_corner = float(np.mean(luminance[corner] - paint))
    dust_open = float(np.mean(luminance[open_floor] - paint))
    assert dust_corner > 1.5 * dust_open > 0


def _door(folder: Path) -> Path:
    """A painted-wood door panel (0.6 x 0.8 m, 2 cm thick) whose usage ramps 0 -> 1 along u of
    the UV atlas: its front (+y) chart reads usage 0.70-0.97, its back (-y) 0.03-0.30."""
    import OpenImageIO as oiio

    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "door.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Z")
    root = UsdGeom.Xform.Define(stage, "/Door").GetPrim()
    define_box(stage, "/Door/Panel", (0.6, 0.02, 0.8), (0, 0, 0.4))
    ramp = np.broadcast_to(np.linspace(0, 1, 256, dtype=np.float32), (256, 256))
    assert oiio.ImageBuf(np.ascontiguousarray(ramp)[..., None]).write(
        str(folder / "usage.png"), oiio.UINT8
    )
    settings.apply_wear(
        root, usage_map="./usage.png", resolution=128, bake_alone=True, under_material="wood"
    )
    stage.Save()
    return path


def test_hands_leave_grime_on_used_steep_faces(tmp_path):
    clean_walls = DEFAULT_LOOK.replace(dirt={"wall_contact": 0.0})
    luminance = {}
    for name, look in (("default", DEFAULT_LOOK), ("no contact", clean_walls)):
        path = _door(tmp_path / name.replace(" ", "_"))
        result = process(path, ProcessOptions(look=look, **FAST))
        assert not result.errors
        (record,) = result.results
        luminance[name] = read_image(path.parent / record.textures["baseColor"])[..., :3].mean(-1)
    n = luminance["default"].shape[0]
    u = (np.arange(n) + 0.5) / n
    v = 1 - (np.arange(n) + 0.5) / n
    front = ((v > 0.04) & (v < 0.46))[:, None] & ((u > 2 / 3 + 0.04) & (u < 1 - 0.04))[None, :]
    back = ((v > 0.54) & (v < 0.96))[:, None] & ((u > 0.04) & (u < 1 / 3 - 0.04))[None, :]
    darker = luminance["no contact"] - luminance["default"]
    # the much-used front is soiled (before: 0 % of a door's texels held dirt where usage >
    # 0.5, all dirt needed an up-facing surface); the barely used back stays nearly clean
    assert darker[front].mean() > 0.015  # measured 0.022 (the stain is a mid grey-brown)
    assert darker[back].mean() < 0.25 * darker[front].mean()
