"""Look tests on process outputs (textures), not on internal masks: what an artist sees."""

from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom
from scipy import ndimage
from stages import define_box, write_usage_map

from usdwear.pipeline import ProcessOptions, process
from usdwear.pipeline.derive import pattern_seed
from usdwear.schema import settings
from usdwear.textures import read_image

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
