"""usdwear's whole job on one mesh at production resolution, side by side with Cycles baking
only that mesh's AO (issue 22).

    python benchmarks/bench_speed.py [--resolution 4096] [--prim /Stairwell/Flight_1/Stairs]
        [--before TREE] [--cycles-python PATH | --cycles-seconds S | --no-cycles]

In one run, on a copy of the stairwell sample with its own cache:

* **cold**: ``usdwear process stairwell.usda --only PRIM --resolution R`` in a fresh process
  (bake, patterns, both stories, every texture written);
* **story change**: one story's usageScale raised 10 %, the same command again (bake and
  patterns from their caches: that story's textures re-derived and written);
* **Cycles AO bake**: ``benchmarks/cycles_ao_bake.py`` under a Python with ``bpy`` (the
  ``[render]`` extra in its own environment; ``--cycles-python``, else ``$USDWEAR_BPY_PYTHON``,
  else ``.venv-render/bin/python``), same mesh, same resolution, ``--cycles-samples`` (64)
  samples on the CPU, AO distance = usdwear's resolved AO reach. The bake call alone is timed.

``--before TREE`` runs cold and story change with ``PYTHONPATH=TREE`` first (e.g. a
``git worktree`` of an older commit), so before and after come from one run. Every child's
wall seconds, CPU seconds (user + sys, all threads, from ``wait4``), (user + sys) / wall and
peak RSS are printed, then the ratios to the Cycles bake.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

from machine import describe, run_child

REPO = Path(__file__).resolve().parents[1]
STAIRWELL = REPO / "sample_stages" / "stairwell" / "stairwell.usda"


def raise_story(stage: Path, python: str, env: dict) -> str:
    script = (
        "import sys; from pxr import Usd; s = Usd.Stage.Open(sys.argv[1]); "
        "a = [x for p in s.Traverse() for x in p.GetAttributes() "
        "if x.GetName().endswith(':usageScale') and x.HasAuthoredValue()][0]; "
        "a.Set(float(a.Get()) * 1.1); s.GetRootLayer().Save(); print(a.GetPath())"
    )
    return (
        run_child([python, "-c", script, str(stage)], env, cwd=stage.parent)["output"]
        .strip()
        .splitlines()[-1]
    )


def usdwear_runs(tree: Path, args, label: str) -> dict:
    """Cold run and story change of ``args.prim`` with ``PYTHONPATH=tree``."""
    with tempfile.TemporaryDirectory(prefix=f"bench_speed_{label}_") as tmp:
        copy = Path(tmp) / "stage"
        shutil.copytree(args.stage.parent, copy)
        stage = copy / args.stage.name
        env = dict(os.environ, PYTHONPATH=str(tree), USDWEAR_CACHE=str(Path(tmp) / "cache"))
        command = [sys.executable, "-m", "usdwear", "process", str(stage), "--only", args.prim]
        command += ["--resolution", str(args.resolution)]
        # run from the temp folder: ``python -m`` puts the working folder first on sys.path,
        # and from the repository that would be this tree whatever PYTHONPATH says
        cold = run_child(command, env, cwd=Path(tmp))
        changed = raise_story(stage, sys.executable, env)
        story = run_child(command, env, cwd=Path(tmp))
    return {"cold": cold, "story": story, "changed": changed}


def ao_reach(args) -> float:
    """usdwear's resolved AO distance of the mesh (stage units)."""
    sys.path.insert(0, str(REPO))
    from pxr import Usd

    from usdwear.bake import BakeSettings, resolve_settings
    from usdwear.usd.geometry import extract_mesh

    stage = Usd.Stage.Open(str(args.stage))
    geometry = extract_mesh(stage.GetPrimAtPath(args.prim))
    return resolve_settings(geometry, BakeSettings(resolution=args.resolution)).ao_distance


def cycles_python(args) -> str | None:
    for candidate in (
        args.cycles_python,
        os.environ.get("USDWEAR_BPY_PYTHON"),
        str(REPO / ".venv-render" / "bin" / "python"),
    ):
        if candidate and Path(candidate).exists():
            return candidate
    return None


def cycles_bake(args) -> dict | None:
    python = cycles_python(args)
    if python is None:
        print("Cycles: no Python with bpy (--cycles-python, $USDWEAR_BPY_PYTHON): not run")
        return None
    command = [python, str(REPO / "benchmarks" / "cycles_ao_bake.py"), str(args.stage)]
    command += ["--prim", args.prim, "--resolution", str(args.resolution)]
    command += ["--samples", str(args.cycles_samples), "--distance", repr(ao_reach(args))]
    result = run_child(command, dict(os.environ))
    found = re.search(r"cycles_ao_seconds ([0-9.]+)", result["output"])
    result["bake"] = float(found.group(1))
    return result


def line(name: str, run: dict) -> str:
    return (
        f"| {name} | {run['wall']:.1f} s | {run['cpu']:.1f} s | {run['cpu'] / run['wall']:.2f} "
        f"| {run['peak'] / 2**30:.2f} GB |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stage", type=Path, default=STAIRWELL)
    parser.add_argument("--prim", default="/Stairwell/Flight_1/Stairs")
    parser.add_argument("--resolution", type=int, default=4096)
    parser.add_argument("--before", type=Path, help="a source tree to run first (PYTHONPATH)")
    parser.add_argument("--cycles-python")
    parser.add_argument("--cycles-samples", type=int, default=64)
    parser.add_argument("--cycles-seconds", type=float, help="reuse a measured Cycles bake")
    parser.add_argument("--no-cycles", action="store_true")
    args = parser.parse_args()
    print(describe())
    print(f"{args.prim} of {args.stage.name} at {args.resolution}^2")
    trees = ([("before", args.before)] if args.before else []) + [("after", REPO)]
    results = {label: usdwear_runs(tree, args, label) for label, tree in trees}
    cycles = None
    if args.cycles_seconds:
        cycles = {"bake": args.cycles_seconds}
    elif not args.no_cycles:
        cycles = cycles_bake(args)
    print("\n| run | wall | CPU (user + sys) | (user + sys) / wall | peak RSS |")
    print("|---|---|---|---|---|")
    for label, runs in results.items():
        print(line(f"{label}: cold", runs["cold"]))
        print(line(f"{label}: story change ({runs['changed']})", runs["story"]))
    if cycles is not None:
        if "wall" in cycles:
            print(line(f"Cycles AO bake process ({args.cycles_samples} samples)", cycles))
        print(f"\nCycles AO bake call alone: {cycles['bake']:.1f} s")
        for label, runs in results.items():
            cold, story = runs["cold"]["wall"], runs["story"]["wall"]
            print(
                f"{label}: cold / Cycles AO = {cold / cycles['bake']:.3f} (goal <= 0.06), "
                f"story change / Cycles AO = {story / cycles['bake']:.4f} (goal <= 0.008)"
            )


if __name__ == "__main__":
    main()
