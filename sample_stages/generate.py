"""Regenerate the bundled sample stages (thesis 3.1.1, figures 3.1-3.5).

Usage::

    python sample_stages/generate.py            # rewrite the committed samples in place
    python sample_stages/generate.py -o DIR     # write them somewhere else

Deterministic: running it again gives byte-identical files.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from scenegen import kitchen, stairwell, step_stool, test_cube, test_sphere  # noqa: E402

import usdwear  # noqa: E402, F401  (registers the WearAPI schemas before any stage opens)

SCENES = {
    "stairwell": stairwell.generate,
    "kitchen": kitchen.generate,
    "test_cube": test_cube.generate,
    "test_sphere": test_sphere.generate,
    "step_stool": step_stool.generate,
}

log = logging.getLogger("sample_stages")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--output", type=Path, default=HERE, help="output folder")
    choices = ", ".join(SCENES)
    parser.add_argument("scenes", nargs="*", help=f"scenes among {choices} (default: all)")
    args = parser.parse_args(argv)
    unknown = [name for name in args.scenes if name not in SCENES]
    if unknown:
        parser.error(f"unknown scene {unknown[0]!r}; choose from {', '.join(SCENES)}")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in args.scenes or SCENES:
        SCENES[name](args.output)
        log.info("wrote %s", args.output / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
