"""The look's probe criteria (issue 23) at the default texel density, on a painted 1 m box.

    python benchmarks/bench_look_probes.py [--resolution N] [--out DIR]

The box is ``tests/test_look_probes.py``'s ramp box (a 1 m painted-cement box, usage ramping
0 -> 1 along each face's own u axis) beside the same box at usage 0, processed by
``usdwear.process`` at ``--resolution`` (default: what ``wear:texelDensity`` gives, 512 texels
a metre) with the default number of AO rays. Judged on the textures it writes (and, for the
worn-through islands, on the ``edge_wear`` mask of the debug view):

1. *every face wears with use*: per face, the share of texels at usage >= 0.8 (and <= 0.05)
   whose sRGB base colour moved by > 0.08 or roughness by > 0.1 from the clean box
   (goal: >= 1/3 at heavy use, <= 1/10 at light use);
2. *a coat that covers*: the normal map's tilt, p90, on the clean box's faces (goal <= 1.5
   degrees) and on worn-through texels and their rim (edge_wear > 0.5 dilated by 2 texels,
   goal >= 3 degrees);
3. *wear across scales*: areas of the connected worn-through islands (edge_wear > 0.5) on the
   top face: how many decades p5..p95 span (goal >= 2) and the largest share of the worn area
   any one octave of island area holds (no dominant single scale).

Prints every figure; ``--out`` also writes the textures there for looking at.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy import ndimage

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from stages import BOX_FACE_NAMES  # noqa: E402
from test_look_probes import (  # noqa: E402
    box_ramp,
    face_texels,
    tilt_degrees,
    write_box,
)

from usdwear.files.textures import read_image  # noqa: E402
from usdwear.pipeline import ProcessOptions, process  # noqa: E402
from usdwear.pipeline.inspect import debug_maps  # noqa: E402

#: the issue's thresholds: sRGB base colour, roughness
COLOUR_STEP, ROUGH_STEP = 0.08, 0.1


def _textures(path: Path, resolution: int | None) -> tuple[dict, int]:
    result = process(path, ProcessOptions(resolution=resolution))
    assert not result.errors, result.errors
    (record,) = result.results
    images = {c: read_image(path.parent / n) for c, n in record.textures.items()}
    return images, images["baseColor"].shape[0]


def wears_with_use(used: dict, clean: dict, n: int) -> dict[str, tuple[float, float]]:
    """Per face: (share changed at usage <= 0.05, share changed at usage >= 0.8)."""
    colour = np.abs(used["baseColor"][..., :3] - clean["baseColor"][..., :3]).max(-1)
    rough = np.abs(used["roughness"][..., 0] - clean["roughness"][..., 0])
    changed = (colour > COLOUR_STEP) | (rough > ROUGH_STEP)
    out = {}
    for face, name in enumerate(BOX_FACE_NAMES):
        inside, usage = face_texels(face, n, inset=2)
        light, heavy = inside & (usage <= 0.05), inside & (usage >= 0.8)
        out[name] = (float(changed[light].mean()), float(changed[heavy].mean()))
    return out


def island_scales(worn: np.ndarray) -> tuple[float, float, int]:
    """(decades p5..p95 of island areas, largest share of worn area in one octave, islands)."""
    labels, count = ndimage.label(worn)
    if count < 2:
        return 0.0, 1.0, count
    areas = np.bincount(labels.ravel())[1:].astype(float)
    p5, p95 = np.percentile(areas, [5, 95])
    octave = np.floor(np.log2(areas)).astype(int)
    share = np.bincount(octave, weights=areas) / areas.sum()
    return float(np.log10(p95 / p5)), float(share.max()), int(count)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--resolution", type=int, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="look_probes_"))
    try:
        # the usage map's size sets nothing: it is resampled into the mesh's own resolution
        ramp = box_ramp(2048)
        started = time.perf_counter()
        used_path = write_box(work / "ramp", ramp)
        used, n = _textures(used_path, args.resolution)
        clean, _ = _textures(write_box(work / "clean", np.zeros_like(ramp)), args.resolution)
        seconds = time.perf_counter() - started
        masks = debug_maps(used_path, "/Probe/Box", resolution=n)
        print(f"ramp box: {n}^2 per box, two boxes processed in {seconds:.1f} s")
        print("1. share of texels changed (sRGB colour > 0.08 or roughness > 0.1):")
        for name, (light, heavy) in wears_with_use(used, clean, n).items():
            print(f"   {name:>6}: usage <= 0.05 {light:6.1%}   usage >= 0.8 {heavy:6.1%}")
        faces = np.logical_or.reduce([face_texels(f, n, inset=2)[0] for f in range(6)])
        worn = masks["edge_wear"] > 0.5
        rim = ndimage.binary_dilation(worn, iterations=2) & faces
        clean_tilt = np.percentile(tilt_degrees(clean)[faces], 90)
        worn_tilt = np.percentile(tilt_degrees(used)[rim], 90) if rim.any() else float("nan")
        print(f"2. normal tilt p90: clean paint {clean_tilt:.2f} deg (goal <= 1.5); worn-through")
        print(f"   texels and rim {worn_tilt:.2f} deg (goal >= 3); worn texels {worn.mean():.1%}")
        top, _ = face_texels(BOX_FACE_NAMES.index("top"), n, inset=2)
        decades, share, count = island_scales(worn & top)
        print(f"3. top face: {count} worn-through islands, areas p5..p95 span {decades:.2f}")
        print(f"   decades (goal >= 2); largest share of worn area in one octave {share:.0%}")
        if args.out:
            args.out.mkdir(parents=True, exist_ok=True)
            for folder in ("ramp", "clean"):
                for png in (work / folder).rglob("*.png"):
                    shutil.copy(png, args.out / f"{folder}_{png.name}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
