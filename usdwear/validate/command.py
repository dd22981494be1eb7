"""``usdwear validate``: argument parsing and the run function (registered by usdwear.cli).

Exit codes (:mod:`usdwear.cli.codes`): 0 clean, 1 failures (errors; warnings too with
``--strict``; a stage USD cannot open), 2 usage errors (no such stage, bad flags), 3 the report
or the environment failed (a report that cannot be written, I/O).
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from pathlib import Path

from usdwear.errors import EXIT_CONTENT, EXIT_ENVIRONMENT, EXIT_OK, EXIT_USAGE, StageError
from usdwear.files.atomic import replacing


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Add the ``validate`` command to the ``usdwear`` sub-command parsers."""
    parser = subparsers.add_parser(
        "validate",
        help="check wear inputs and process output (for CI)",
        description="Run usdwear's rules and every built-in UsdValidation validator on STAGE, "
        "as opened and with every wearStory variant of every wear root selected. A source "
        "stage is checked as input; if the overlay process writes for it exists beside it "
        "(shot.wear.usda for shot.usda, cube.wear.usd for cube.usd), that overlay is checked "
        "too (present, complete, fresh). Exit 0 clean, 1 failures (or a stage USD cannot "
        "open), 2 usage errors (no such stage), 3 a report that cannot be written or another "
        "environment failure.",
    )
    parser.add_argument("stage", metavar="STAGE", nargs="?", help="source or overlay stage")
    parser.add_argument(
        "--format", choices=("text", "json", "junit"), default="text", help="report format"
    )
    parser.add_argument(
        "--json",
        action="store_const",
        const="json",
        dest="format",
        help="the same as --format json: one JSON document (schemaVersion; docs/schemas/)",
    )
    parser.add_argument(
        "--output",
        metavar="FILE",
        help="write the report here (atomically; the folder must exist) and print only the "
        "summary line",
    )
    parser.add_argument("--strict", action="store_true", help="warnings fail too (exit 1)")
    parser.add_argument(
        "--list-rules", action="store_true", help="list usdwear rules and built-in validators"
    )
    parser.add_argument(
        "--rule",
        action="append",
        metavar="CODE",
        dest="rules",
        help="run only this rule (usdwear code or built-in validator name); repeatable",
    )
    parser.add_argument("--no-builtins", action="store_true", help="run only usdwear's rules")
    parser.set_defaults(run=run)
    return parser


def _list_rules() -> str:
    from usdwear.validate.registry import builtin_validator_names
    from usdwear.validate.rules import RULES

    lines = []
    for rule in RULES.values():
        lines.append(f"{rule.code} ({rule.severity})")
        lines.extend(textwrap.wrap(rule.description, 88, initial_indent="    ",
                                   subsequent_indent="    "))  # fmt: skip
    lines.append("")
    lines.append("built-in UsdValidation validators (run too unless --rule/--no-builtins):")
    lines.extend(f"    {name}" for name in builtin_validator_names())
    return "\n".join(lines)


def _output_problem(output: str) -> str | None:
    """Why ``--output FILE`` cannot be written, checked before any work; None if it can."""
    path = Path(output)
    folder = path.parent
    if not folder.is_dir():
        return (
            f"--output {output}: the folder {folder} does not exist; create it first "
            f"(mkdir -p {folder})"
        )
    if path.is_dir():
        return f"--output {output}: is a folder; name a file to write the report to"
    return None


def _write(text: str, output: str | None) -> str | None:
    """Print ``text`` or write it to ``output`` atomically; an error line if writing failed."""
    if output is None:
        print(text)
        return None
    try:
        with replacing(output) as temporary:
            temporary.write_text(text + "\n", encoding="utf-8")
    except OSError as error:
        # the temp file beside it is ours: name the file the user asked for
        reason = error.strerror or str(error)
        return f"--output {output}: cannot write the report: {reason}"
    return None


def _usage(message: str) -> int:
    print(f"usdwear validate: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run(args) -> int:
    """Run ``usdwear validate`` for parsed ``args``; the exit code (the rules are loaded here:
    building the command line imports none of them)."""
    from usdwear.validate.registry import builtin_validator_names, register_validators
    from usdwear.validate.report import FORMATTERS
    from usdwear.validate.rules import RULES
    from usdwear.validate.stage_file import validate_file

    register_validators()
    if args.output:
        problem = _output_problem(args.output)
        if problem:
            return _usage(problem)
    if args.list_rules:
        failed = _write(_list_rules(), args.output)
        if failed:
            print(f"usdwear validate: error: {failed}", file=sys.stderr)
            return EXIT_ENVIRONMENT
        return EXIT_OK
    if not args.stage:
        return _usage("STAGE is required (or use --list-rules)")
    if args.rules:
        known = set(RULES) | set(builtin_validator_names())
        unknown = [code for code in args.rules if code not in known]
        if unknown:
            return _usage(
                f"unknown rule {unknown[0]!r}; 'usdwear validate --list-rules' lists them"
            )
    try:
        report = validate_file(
            args.stage,
            codes=args.rules,
            builtins=not args.no_builtins,
            strict=args.strict,
        )
    except StageError as error:
        print(f"usdwear validate: error: {error}", file=sys.stderr)
        return error.exit_code
    failed = _write(FORMATTERS[args.format](report), args.output)
    if failed:  # the folder was checked before the run: what failed now is the storage
        print(f"usdwear validate: error: {failed}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    if args.output:
        # keep a one-line summary on the console when the report goes to a file
        counts = report.counts()
        print(
            f"usdwear validate: {'passed' if report.passed else 'FAILED'}: "
            f"{counts['error']} error(s), {counts['warning']} warning(s) -> {args.output}"
        )
    return EXIT_OK if report.passed else EXIT_CONTENT


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry (``python -m usdwear.validate.command``) (usdwear.cli registers it too).

    Importing this module imported ``usdwear`` first, which registered the schema before any
    stage opens."""
    parser = argparse.ArgumentParser(prog="usdwear")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    try:
        args = parser.parse_args(["validate", *(sys.argv[1:] if argv is None else argv)])
    except SystemExit as exit_:
        return int(exit_.code or 0)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
