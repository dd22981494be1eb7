"""validate on a processed layout of public textured assets, against process (issue 24, part 3).

    python benchmarks/bench_validate_layout.py OPENCHESSSET_FOLDER [--resolution 512]
        [--before TREE]

The layout is usd-wg/assets' ``full_assets/OpenChessSet`` (get it with the library's ``fetch
github:usd-wg/assets``, then ``git archive HEAD full_assets/OpenChessSet | tar -x``): a board
and 32 pieces referenced from their own assets, pawns through a PointInstancer, every look a
MaterialX document with 2048^2 textures. In a temp copy: WearAPI on ``/ChessSet`` with the
artist's materials as the finish (``--finish bound``) and two stories (``calm``: usage 0;
``busy``: a usage map worn on its right half), then, each in a fresh process: a cold
``process`` (``--resolution`` for every mesh, to keep the bench short), a warm one (nothing
changed), and ``validate``. ``--before TREE`` runs the same with ``PYTHONPATH=TREE`` first.
Prints wall seconds of each and validate / (warm process + one pass of USD's own validators).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from machine import describe, run_child

REPO = Path(__file__).resolve().parents[1]


def timed(command: list[str], env: dict, cwd: Path, allowed=(0,)) -> tuple[float, str]:
    """(wall seconds, output) of ``command`` (:func:`machine.run_child`)."""
    run = run_child(command, env, cwd, allowed)
    return run["wall"], run["output"]


def builtin_pass(stage: Path, env: dict, cwd: Path) -> float:
    """Seconds of one pass of USD's own validators on the composed stage (no usdwear rule)."""
    script = (
        "import sys, time\n"
        "from pxr import Usd, UsdValidation\n"
        "stage = Usd.Stage.Open(sys.argv[1])\n"
        "registry = UsdValidation.ValidationRegistry()\n"
        "names = [m.name for m in registry.GetAllValidatorMetadata() if not m.isSuite\n"
        "         and not str(m.name).startswith('usdwear:')]\n"
        "context = UsdValidation.ValidationContext(registry.GetOrLoadValidatorsByName(names))\n"
        "started = time.perf_counter(); context.Validate(stage)\n"
        "print('usd_pass_seconds', time.perf_counter() - started)\n"
    )
    _, out = timed([sys.executable, "-c", script, str(stage)], env, cwd)
    found = [line for line in out.splitlines() if line.startswith("usd_pass_seconds")]
    return float(found[-1].split()[1])


def run_tree(tree: Path, source: Path, resolution: int, label: str) -> dict:
    with tempfile.TemporaryDirectory(prefix=f"chess_{label}_") as tmp:
        folder = Path(tmp) / "OpenChessSet"
        shutil.copytree(source, folder)
        env = dict(os.environ, PYTHONPATH=str(tree), USDWEAR_CACHE=str(Path(tmp) / "cache"))
        sys.path.insert(0, str(tree))
        from usdwear.files.textures import write_texture

        usage = np.zeros((256, 256), np.float32)
        usage[:, 128:] = 1.0
        write_texture(folder / "busy_usage.png", usage, kind="data")
        stage = folder / "chess_set.usda"
        cli = [sys.executable, "-m", "usdwear"]
        timed(cli + ["apply", "/ChessSet", str(stage), "--finish", "bound", "--story", "calm",
                     "--usage-scale", "0"], env, folder)  # fmt: skip
        timed(cli + ["apply", "/ChessSet", str(stage), "--story", "busy", "--usage-map",
                     "./busy_usage.png"], env, folder)  # fmt: skip
        process = cli + ["process", str(stage), "--resolution", str(resolution)]
        cold, cold_out = timed(process, env, folder)
        warm, _ = timed(process, env, folder)
        validate, out = timed(cli + ["validate", str(stage)], env, folder, allowed=(0, 1))
        usd_pass = builtin_pass(folder / "chess_set.wear.usda", env, folder)
        summary = [line for line in cold_out.splitlines() if "textures written" in line]
        verdict = [line for line in out.splitlines() if line.startswith("usdwear validate")]
        return {
            "cold": cold,
            "warm": warm,
            "validate": validate,
            "usd_pass": usd_pass,
            "summary": summary[-1] if summary else "",
            "verdict": verdict[-1] if verdict else out.strip().splitlines()[-1],
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("chess_set", type=Path, help="the OpenChessSet folder")
    parser.add_argument("--resolution", type=int, default=512)
    parser.add_argument("--before", type=Path)
    args = parser.parse_args()
    print(describe())
    trees = ([("before", args.before)] if args.before else []) + [("after", REPO)]
    print(f"OpenChessSet, WearAPI on /ChessSet, --finish bound, 2 stories, {args.resolution}^2")
    print("| tree | cold process | warm process | validate | USD's validators, one pass | "
          "validate / (warm + USD pass) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for label, tree in trees:
        r = run_tree(tree, args.chess_set, args.resolution, label)
        ratio = r["validate"] / (r["warm"] + r["usd_pass"])
        print(f"| {label} | {r['cold']:.1f} s | {r['warm']:.1f} s | {r['validate']:.1f} s | "
              f"{r['usd_pass']:.2f} s | {ratio:.1f} |")  # fmt: skip
        print(f"|   | {r['summary']} | | {r['verdict']} | | |")


if __name__ == "__main__":
    main()
