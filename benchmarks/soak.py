"""Soak: many consecutive ``usdwear process`` runs on a copy of a small sample, with story
edits between them, kills at random moments and now and then two runs at once.

    PYTHONPATH=. python benchmarks/soak.py --runs 200 --seed 0

Each step (seeded: the same ``--seed`` makes the same edits, kills and pairs):

- maybe an edit of the source between runs: a story's ``usageScale`` set through pxr (from a
  small set of values, so old textures come back too);
- one of: a normal run; a run killed (SIGKILL, SIGTERM or SIGINT) at a random moment after
  it started, then a normal run; two runs started together.

After a killed run the overlay on disk (if any) must still be whole: it opens and every
texture it references exists and decodes. After every completed run: the overlay opens with
Usd; every texture it references exists and decodes whole; ``usdwear validate`` passes; no
journal, texture temp file, staged map or overlay temp file is left; no texture of usdwear's
shape is left that the overlay does not reference (an orphan); the overlay was not taken for a
hand-edited or corrupt one (no ``.edited``/``.corrupt`` copy); the source is unchanged by
process. Prints the counts: runs, kills by signal, concurrent pairs, failures by kind. Exit 1
if any failure.
"""

from __future__ import annotations

import argparse
import collections
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from benchmarks.machine import describe  # noqa: E402

KILLS = (signal.SIGKILL, signal.SIGTERM, signal.SIGINT)
SCALES = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 2.0)


def _env() -> dict:
    return dict(os.environ, PYTHONPATH=str(REPO))


class Soak:
    def __init__(self, args):
        self.args = args
        self.random = random.Random(args.seed)
        self.work = Path(tempfile.mkdtemp(prefix="usdwear-soak-"))
        sample = Path(args.sample)
        shutil.copytree(sample, self.work / sample.name)
        self.source = self.work / sample.name / f"{sample.name}.usda"
        self.overlay = self.source.with_name(f"{sample.name}.wear.usda")
        self.folder = self.source.with_name(f"{sample.name}_wear")
        self.cache = self.work / "cache"
        self.counts = collections.Counter()
        self.failures = collections.Counter()
        self.examples: dict[str, str] = {}
        self.source_bytes = self.source.read_bytes()
        self.run_seconds = 3.0

    # --- running ---------------------------------------------------------------------------

    def command(self) -> list[str]:
        a = self.args
        return [
            sys.executable, "-m", "usdwear", "process", str(self.source),
            "--resolution", str(a.resolution), "--rays", str(a.rays),
            "--cache-dir", str(self.cache),
        ]  # fmt: skip

    def start(self) -> subprocess.Popen:
        return subprocess.Popen(
            self.command(), env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )

    def normal(self, why: str = "normal") -> bool:
        started = time.monotonic()
        child = self.start()
        out, err = child.communicate()
        self.counts["runs"] += 1
        self.counts[f"runs: {why}"] += 1
        if child.returncode != 0:
            self.fail("process exit != 0", f"{child.returncode}: {err.strip()[-400:]}")
            return False
        self.run_seconds = 0.8 * self.run_seconds + 0.2 * (time.monotonic() - started)
        return True

    def killed(self) -> None:
        number = self.random.choice(KILLS)
        delay = self.random.uniform(0.05, 1.1) * self.run_seconds
        child = self.start()
        time.sleep(delay)
        alive = child.poll() is None
        if alive:
            child.send_signal(number)
        _, err = child.communicate()
        self.counts["runs"] += 1
        self.counts["runs: killed"] += 1
        if alive:
            self.counts[f"kills: {signal.Signals(number).name}"] += 1
        expected = {0, 128 + number, -number}
        before_usdwear = (  # Python's own start-up (site, runpy), before any usdwear code
            number == signal.SIGINT
            and child.returncode == 1
            and err.rstrip().endswith("KeyboardInterrupt")
            and "usdwear" not in err
        )
        if before_usdwear:
            self.counts["SIGINT during Python's own start-up (exit 1, nothing run)"] += 1
        elif child.returncode not in expected:
            self.fail(
                f"exit after {signal.Signals(number).name}", f"{child.returncode}: {err[-400:]}"
            )
        self.check_overlay_whole("after a kill")
        self.check_source()
        if self.normal("after a kill"):
            self.check_completed()

    def pair(self) -> None:
        children = [self.start(), self.start()]
        self.counts["concurrent pairs"] += 1
        ok = True
        for child in children:
            _, err = child.communicate()
            self.counts["runs"] += 1
            self.counts["runs: in a pair"] += 1
            if child.returncode != 0:
                ok = False
                self.fail("pair run exit != 0", f"{child.returncode}: {err.strip()[-400:]}")
        if ok:
            self.check_completed()
        elif self.normal("after a failed pair"):
            self.check_completed()

    def edit(self) -> None:
        from pxr import Sdf

        layer = Sdf.Layer.OpenAsAnonymous(str(self.source))
        scale = self.random.choice(SCALES)
        root = layer.GetPrimAtPath(layer.defaultPrim and f"/{layer.defaultPrim}")
        attribute = root.attributes.get("wear:story:used:usageScale")
        attribute.default = scale
        layer.Export(str(self.source))
        self.source_bytes = self.source.read_bytes()
        self.counts["story edits"] += 1

    # --- checks ------------------------------------------------------------------------------

    def fail(self, kind: str, detail: str) -> None:
        self.failures[kind] += 1
        self.examples.setdefault(kind, detail)
        print(f"  FAIL {kind}: {detail}", flush=True)

    def referenced(self) -> set[Path] | None:
        from pxr import Sdf

        from usdwear.output.author import previous_records

        layer = Sdf.Layer.OpenAsAnonymous(str(self.overlay))
        if layer is None:
            return None
        records = previous_records(layer).values()
        return {self.overlay.parent / p for r in records for p in r.texture_files()}

    def check_overlay_whole(self, when: str) -> bool:
        from pxr import Usd

        from usdwear.files.image_check import decode_problem

        if not self.overlay.exists():
            return True
        try:
            stage = Usd.Stage.Open(str(self.overlay))
        except Exception as error:  # noqa: BLE001 - reported as a failure
            stage, problem = None, str(error)
        else:
            problem = "Usd.Stage.Open returned None"
        if stage is None:
            self.fail(f"overlay does not open ({when})", problem)
            return False
        del stage
        good = True
        for texture in sorted(self.referenced() or ()):
            if not texture.is_file():
                self.fail(f"referenced texture missing ({when})", str(texture))
                good = False
            elif problem := decode_problem(texture):
                self.fail(f"referenced texture does not decode ({when})", f"{texture}: {problem}")
                good = False
        return good

    def check_source(self) -> None:
        if self.source.read_bytes() != self.source_bytes:
            self.fail("source modified by process", str(self.source))
            self.source_bytes = self.source.read_bytes()

    def leftovers(self) -> tuple[list[str], list[str]]:
        """(bookkeeping left: journals, temp files, staged maps, overlay temps; orphans)."""
        from usdwear.output import contract

        left = []
        for path in self.source.parent.iterdir():  # overlay temp files beside it
            if path.name.startswith(f".{self.overlay.name}."):
                left.append(path.name)
        referenced = {p.resolve() for p in self.referenced() or ()}
        orphans = []
        if self.folder.is_dir():
            for path in self.folder.rglob("*"):
                name = path.name
                if not path.is_file() or name in (".active.lock", f".{self.overlay.name}.lock"):
                    continue
                relative = path.relative_to(self.folder).as_posix()
                if name.endswith(".journal") or ".tmp-" in name or ".staged-" in name:
                    left.append(relative)
                elif contract.is_texture_path(relative) and path.resolve() not in referenced:
                    orphans.append(relative)
                elif path.resolve() not in referenced:
                    left.append(relative)
        return sorted(left), sorted(orphans)

    def validate(self) -> None:
        done = subprocess.run(
            [sys.executable, "-m", "usdwear", "validate", str(self.overlay)],
            env=_env(), capture_output=True, text=True,
        )  # fmt: skip
        self.counts["validate runs"] += 1
        if done.returncode != 0:
            errors = [line for line in done.stdout.splitlines() if "(warning)" not in line]
            self.fail("validate fails", " | ".join(errors[-3:]) or done.stderr[-400:])

    def check_completed(self) -> None:
        if not self.overlay.exists():
            self.fail("no overlay after a completed run", str(self.overlay))
            return
        self.check_overlay_whole("after a completed run")
        left, orphans = self.leftovers()
        if left:
            self.fail("bookkeeping left after a completed run", ", ".join(left[:5]))
        if orphans:
            self.fail("orphan textures after a completed run", f"{len(orphans)}: {orphans[0]}")
        for suffix in (".edited", ".corrupt"):  # usdwear's own overlay taken for another's
            kept = self.overlay.with_name(self.overlay.name + suffix)
            if kept.exists():
                self.fail(f"overlay kept aside as {suffix}", str(kept))
                kept.unlink()
        self.check_source()
        self.validate()
        cache_temps = [p.name for p in self.cache.rglob("*.tmp")] if self.cache.exists() else []
        self.counts["cache temp files seen (swept after 6 h by contract)"] = len(cache_temps)

    # --- the soak ----------------------------------------------------------------------------

    def step(self, index: int) -> None:
        if index and self.random.random() < self.args.edit_rate:
            self.edit()
        roll = self.random.random()
        if index == 0 or roll >= self.args.kill_rate + self.args.pair_rate:
            if self.normal():
                self.check_completed()
        elif roll < self.args.kill_rate:
            self.killed()
        else:
            self.pair()

    def report(self, seconds: float) -> None:
        print(f"\nsoak: {describe()}")
        print(
            f"sample {self.args.sample}, --resolution {self.args.resolution} --rays "
            f"{self.args.rays}, {self.args.runs} steps, seed {self.args.seed}, {seconds:.0f} s"
        )
        for key in sorted(self.counts):
            print(f"  {key}: {self.counts[key]}")
        total = sum(self.failures.values())
        print(f"  failures: {total}")
        for kind in sorted(self.failures):
            print(f"    {kind}: {self.failures[kind]} (e.g. {self.examples[kind][:300]})")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=200, help="steps (default 200)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sample", default=str(REPO / "sample_stages" / "test_cube"))
    parser.add_argument("--resolution", type=int, default=32)
    parser.add_argument("--rays", type=int, default=2)
    parser.add_argument("--edit-rate", type=float, default=0.5, help="story edit before a step")
    parser.add_argument("--kill-rate", type=float, default=0.3, help="steps that are killed")
    parser.add_argument("--pair-rate", type=float, default=0.15, help="steps that are pairs")
    parser.add_argument("--keep", action="store_true", help="keep the work folder")
    args = parser.parse_args(argv)
    soak = Soak(args)
    started = time.monotonic()
    print(f"soak in {soak.work}", flush=True)
    try:
        for index in range(args.runs):
            soak.step(index)
            if (index + 1) % 10 == 0:
                failed = sum(soak.failures.values())
                print(f"  step {index + 1}/{args.runs}, {failed} failure(s)", flush=True)
    except KeyboardInterrupt:
        print("soak interrupted", flush=True)
    soak.report(time.monotonic() - started)
    if not args.keep:
        shutil.rmtree(soak.work, ignore_errors=True)
    return 1 if soak.failures else 0


if __name__ == "__main__":
    sys.exit(main())
