"""Record (or check) the decoded pixels of every sample stage's textures at 256².

    python tests/golden/record_pixels.py          # rewrite pixels_256.json
    python tests/golden/record_pixels.py --check  # compare against it, exit 1 on a change

The table keys textures by (root, story, mesh id, channel), not by file name: names carry
the inputs hash, which may change when what enters it changes, but the pixels must not.
``tests/test_pixel_identity.py`` runs the same comparison.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

import usdwear  # noqa: F401  (registers the schema)
from usdwear.pipeline import ProcessOptions, process

SAMPLES = Path(__file__).resolve().parents[2] / "sample_stages"
TABLE = Path(__file__).with_name("pixels_256.json")
RESOLUTION = 256
AO_RAYS = 16
STAGES = ("kitchen", "stairwell", "test_cube", "test_sphere")


def pixel_md5(path: Path) -> str:
    image = oiio.ImageInput.open(str(path))
    try:
        spec = image.spec()
        pixels = image.read_image(0, 0, 0, spec.nchannels, spec.format)
    finally:
        image.close()
    pixels = np.ascontiguousarray(pixels)
    return hashlib.md5(pixels.tobytes() + str(pixels.shape).encode()).hexdigest()


def stage_pixels(name: str, workdir: Path) -> dict[str, str]:
    copy = workdir / name
    shutil.copytree(SAMPLES / name, copy)
    stage = copy / f"{name}.usda"
    result = process(stage, ProcessOptions(resolution=RESOLUTION, ao_rays=AO_RAYS))
    assert not result.errors, result.errors
    table = {}
    for record in result.results:
        for channel, relative in record.textures.items():
            mesh = record.mesh_path
            key = f"{name}:{mesh}:{record.story}:{channel}"
            table[key] = pixel_md5(copy / relative)
    return table


def current_table(names=STAGES) -> dict[str, str]:
    table: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            table.update(stage_pixels(name, Path(tmp)))
    return dict(sorted(table.items()))


def main(argv: list[str]) -> int:
    table = current_table()
    if "--check" in argv:
        recorded = json.loads(TABLE.read_text())
        keys = recorded.keys() | table.keys()
        changed = sorted(k for k in keys if recorded.get(k) != table.get(k))
        for key in changed:
            print(f"changed: {key}")
        print(f"{len(table) - len(changed)} of {len(table)} textures identical")
        return 1 if changed else 0
    TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"{len(table)} textures recorded in {TABLE}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
