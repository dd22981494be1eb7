"""Where a ``usdwear validate`` run spends its time, rule by rule and on every thread.

    PYTHONPATH=TREE python benchmarks/profile_validate.py STAGE [--interval 0.01] [--rows 15]
        [--findings OUT.json]

USD runs a pass's validators on several threads, so cProfile (one thread) misses most of the
work. This runs :func:`usdwear.validate.validate_file` in this process and prints: wall and
CPU seconds; each usdwear rule's thread-CPU seconds summed over its passes (``Rule.run`` timed
with ``time.thread_time``: native code that releases the GIL counts, other threads' do not);
and a sampling profile of every busy thread (``sys._current_frames`` every ``--interval``):
its innermost usdwear function. ``--findings`` writes the findings (sorted JSON), to diff
two trees' findings on the same layout. Run it with ``PYTHONPATH`` set to the tree to
measure (the imports below are that tree's).
"""

from __future__ import annotations

import argparse
import collections
import json
import resource
import time

from machine import describe
from profile_threads import Sampler  # its innermost-function count is what this prints


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage")
    parser.add_argument("--interval", type=float, default=0.01)
    parser.add_argument("--rows", type=int, default=15)
    parser.add_argument("--findings")
    args = parser.parse_args()
    from usdwear.validate import findings, register_validators, validate_file

    spent, runs = collections.Counter(), collections.Counter()
    run = findings.Rule.run

    def timed(rule, facts):
        started = time.thread_time()
        try:
            return run(rule, facts)
        finally:
            spent[rule.code] += time.thread_time() - started
            runs[rule.code] += 1

    findings.Rule.run = timed
    register_validators()
    print(describe())
    before = resource.getrusage(resource.RUSAGE_SELF)
    started = time.perf_counter()
    with Sampler(args.interval) as sampler:
        report = validate_file(args.stage)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_SELF)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    print(f"validate_file {args.stage}: wall {wall:.1f} s, CPU {cpu:.1f} s, {report.counts()}")
    print(f"--- rules: thread-CPU seconds over their passes (sum {sum(spent.values()):.1f} s) ---")
    for code, seconds in spent.most_common(args.rows):
        print(f"{seconds:7.2f} s  x{runs[code]}  {code}")
    print("--- innermost usdwear function of busy threads (~thread-seconds) ---")
    for name, count in sampler.inner.most_common(args.rows):
        print(f"{count * args.interval:7.1f} s  {name}")
    if args.findings:
        rows = sorted((f.as_dict() for f in report.findings), key=lambda f: json.dumps(f))
        with open(args.findings, "w", encoding="utf-8") as stream:
            json.dump(rows, stream, indent=1, sort_keys=True)


if __name__ == "__main__":
    main()
