"""Where a ``process`` run spends its time, on every thread: a sampling profile.

    python benchmarks/profile_threads.py [--resolution 4096] [--only PRIM] [--story-change]

cProfile sees only the thread that calls it, and a run's work happens on its mesh, noise,
ray and writer threads. This samples every thread's stack every ``--interval`` seconds
(``sys._current_frames``) and counts, for each busy thread (one not waiting on a lock or a
queue), its innermost usdwear function and its phase (the outermost bake, wear, cache, files
or pipeline/derive-write function on its stack). Printed: wall and CPU seconds,
(user + sys) / wall, peak memory, busy samples per thread, then both tables as shares of all
busy samples with the thread-seconds they stand for, the user and system CPU seconds charged
to each phase (per-thread clock ticks from /proc) and the peak resident memory seen while each
phase ran. ``--focus PHASE`` adds the innermost functions inside that phase. Time inside
native code (embree, numpy, OpenImageIO) counts against the usdwear function that called it.

Works on a copy of the stairwell sample (``--stage`` for another) in a temp folder with its
own bake and pattern cache: a cold run (bake, patterns, every story), then with
``--story-change`` one story's usageScale raised and the run repeated (bakes and patterns from
the caches: the story work alone).
"""

from __future__ import annotations

import argparse
import collections
import os
import resource
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from machine import describe

REPO = Path(__file__).resolve().parents[1]
DEFAULT_STAGE = REPO / "sample_stages" / "stairwell" / "stairwell.usda"
#: the outermost frames on a stack that name a phase
PHASE_PREFIXES = ("bake/", "wear/", "files/", "cache/", "pipeline/derive", "pipeline/write")
#: innermost non-usdwear frames of a thread that is waiting, not working
WAITING = {"wait", "acquire", "_worker", "get", "result", "select", "poll"}


class Sampler:
    """Counts every other thread's innermost usdwear frame and phase every ``interval`` s."""

    def __init__(self, interval: float, focus: str | None = None):
        self.interval = interval
        self.focus = focus
        self.focus_inner = collections.Counter()
        self.cpu = collections.defaultdict(lambda: [0.0, 0.0])
        self.focus_cpu = collections.defaultdict(lambda: [0.0, 0.0])
        self._last_cpu: dict[int, tuple[float, float]] = {}
        self._ticks = os.sysconf("SC_CLK_TCK")
        self._page = os.sysconf("SC_PAGE_SIZE")
        self.peak_rss: dict[str, int] = {}
        self.inner = collections.Counter()
        self.phase = collections.Counter()
        self.per_thread = collections.Counter()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        me = threading.get_ident()
        while not self._stop.wait(self.interval):
            natives = {t.ident: t.native_id for t in threading.enumerate()}
            rss = self._rss()
            for ident, frame in sys._current_frames().items():
                if ident != me:
                    phase, inner = self._count(ident, frame)
                    self._charge(natives.get(ident), phase, inner)
                    if phase and rss > self.peak_rss.get(phase, 0):
                        self.peak_rss[phase] = rss

    def _rss(self) -> int:
        """Resident bytes of the process now (/proc/self/statm), 0 where unreadable."""
        try:
            with open("/proc/self/statm") as statm:
                return int(statm.read().split()[1]) * self._page
        except OSError:
            return 0

    def _charge(self, native_id, phase, inner=None) -> None:
        """The thread's user and sys CPU seconds since its last sample, to ``phase`` (from
        /proc/self/task/<tid>/stat, clock ticks: coarse per sample, right over a run)."""
        if native_id is None:
            return
        try:
            with open(f"/proc/self/task/{native_id}/stat") as stat:
                fields = stat.read().rsplit(")", 1)[1].split()
        except OSError:
            return
        now = (int(fields[11]) / self._ticks, int(fields[12]) / self._ticks)
        last = self._last_cpu.get(native_id, now)
        self._last_cpu[native_id] = now
        key = phase or "(waiting)"
        self.cpu[key][0] += now[0] - last[0]
        self.cpu[key][1] += now[1] - last[1]
        if self.focus and phase == self.focus:
            self.focus_cpu[inner][0] += now[0] - last[0]
            self.focus_cpu[inner][1] += now[1] - last[1]

    def _count(self, ident: int, frame):
        names = []
        top = frame
        while frame is not None:
            code = frame.f_code
            if "/usdwear/" in code.co_filename:
                names.append(f"{code.co_filename.split('/usdwear/')[1]}:{code.co_name}")
            frame = frame.f_back
        if not names or (
            "/usdwear/" not in top.f_code.co_filename and top.f_code.co_name in WAITING
        ):
            return None, None
        self.inner[names[0]] += 1
        self.per_thread[ident] += 1
        phases = [n for n in names if n.startswith(PHASE_PREFIXES)]
        phase = phases[-1] if phases else names[-1]
        self.phase[phase] += 1
        if self.focus and phase == self.focus:
            self.focus_inner[names[0]] += 1
        return phase, names[0]

    def report(self, rows: int) -> None:
        total = sum(self.inner.values()) or 1
        busy = sorted(self.per_thread.values(), reverse=True)
        print(f"busy samples per thread: {busy}")
        tables = [("phase", self.phase), ("innermost usdwear function", self.inner)]
        if self.focus:
            tables.append((f"innermost function inside {self.focus}", self.focus_inner))
        for title, counter in tables:
            print(f"--- by {title} (share of busy samples, ~thread-seconds) ---")
            for name, count in counter.most_common(rows):
                print(f"{100 * count / total:5.1f}%  {count * self.interval:7.1f} s  {name}")
        print("--- CPU seconds by phase (user, sys; /proc per-thread clock ticks) ---")
        ranked = sorted(self.cpu.items(), key=lambda item: -sum(item[1]))
        for name, (user, system) in ranked[:rows]:
            print(f"{user:7.1f} s user {system:7.1f} s sys  {name}")
        if self.focus:
            print(f"--- CPU seconds by innermost function inside {self.focus} ---")
            ranked = sorted(self.focus_cpu.items(), key=lambda item: -sum(item[1]))
            for name, (user, system) in ranked[:rows]:
                print(f"{user:7.1f} s user {system:7.1f} s sys  {name}")
        print("--- peak resident memory while a phase ran (GB; the process, any thread) ---")
        for name, rss in sorted(self.peak_rss.items(), key=lambda item: -item[1])[:rows]:
            print(f"{rss / 1e9:6.2f} GB  {name}")


def _raise_one_story(stage_path: Path) -> str:
    from pxr import Usd

    stage = Usd.Stage.Open(str(stage_path))
    scales = [
        attr
        for prim in stage.Traverse()
        for attr in prim.GetAttributes()
        if attr.GetName().endswith(":usageScale") and attr.HasAuthoredValue()
    ]
    if not scales:
        raise SystemExit("no usageScale authored: nothing to change")
    attr = scales[0]
    attr.Set(float(attr.Get()) * 1.1)
    stage.GetRootLayer().Save()
    return str(attr.GetPath())


def _profiled_run(
    stage: Path, options, interval: float, rows: int, title: str, focus: str | None = None
) -> None:
    from usdwear.pipeline import process

    before = resource.getrusage(resource.RUSAGE_SELF)
    started = time.perf_counter()
    with Sampler(interval, focus) as sampler:
        result = process(stage, options)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_SELF)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(
        f"\n== {title}: wall {wall:.1f} s, CPU {cpu:.1f} s, (user + sys) / wall "
        f"{cpu / wall:.2f}, peak {after.ru_maxrss / 1e6:.2f} GB, {len(result.errors)} errors"
    )
    sampler.report(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--stage", type=Path, default=DEFAULT_STAGE)
    parser.add_argument("--only", default="/Stairwell/Flight_1/Stairs")
    parser.add_argument("--resolution", type=int, default=4096)
    parser.add_argument("--story-change", action="store_true")
    parser.add_argument("--interval", type=float, default=0.005)
    parser.add_argument("--rows", type=int, default=20)
    parser.add_argument(
        "--focus", help="a phase (e.g. wear/stack.py:layers): its innermost functions too"
    )
    args = parser.parse_args()
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        copy = Path(tmp) / "stage"
        shutil.copytree(args.stage.parent, copy)
        os.environ["USDWEAR_CACHE"] = str(Path(tmp) / "cache")
        import usdwear  # noqa: F401  (registers the schema)
        from usdwear.pipeline import ProcessOptions

        stage = copy / args.stage.name
        options = ProcessOptions(resolution=args.resolution, only=[args.only])
        where = f"{args.only} at {args.resolution}^2"
        _profiled_run(stage, options, args.interval, args.rows, f"cold, {where}", args.focus)
        if args.story_change:
            changed = _raise_one_story(stage)
            title = f"story change ({changed})"
            _profiled_run(stage, options, args.interval, args.rows, title, args.focus)


if __name__ == "__main__":
    main()
