"""``usdwear-checker``: usdwear's rules and USD's built-in validators, the way ``usdchecker``
is run.

Why a command of its own: USD declares validators to its registry in a plugin's
``plugInfo.json`` ("Validators"), and the registry then loads the plugin's *library* to find
their code. usdwear's rules are Python, and a Python function can only be registered at run
time (``UsdValidation.ValidationRegistry`` from a process that imported usdwear): a stock
``usdchecker`` never imports it, so it cannot run them. ``usdwear-checker`` takes
``usdchecker``'s flags where they mean something here and the same output shape: one line per
failed check, then ``Success!`` or ``Failed!``; exit 0 or 1 (``--strict``: warnings fail too),
2 for a usage error, 3 when the report cannot be written.
"""

from __future__ import annotations

import argparse
import sys

from usdwear.errors import EXIT_CONTENT, EXIT_ENVIRONMENT, EXIT_OK, EXIT_USAGE, StageError

#: usdchecker flags that check things usdwear does not (ARKit, package layout): refused
#: with a pointer, instead of being accepted and silently ignored
_NOT_HERE = {
    "--arkit": "RealityKit rules",
    "--rootPackageOnly": "the root package only",
    "--noAssetChecks": "skipping asset checks",
    "--variantSets": "other variant sets",
    "--variants": "other variant selections",
    "--disableVariantValidationLimit": "a variant validation limit",
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usdwear-checker",
        description="Validate STAGE with usdwear's rules and every built-in UsdValidation "
        "validator, with usdchecker's flags and output (as usdwear validate, which has the "
        "JSON and JUnit reports). Every wearStory variant of every wear root is checked too, "
        "unless --skipVariants.",
        epilog="exit codes: 0 success, 1 failed checks, 2 usage errors, 3 the report could "
        "not be written. usdchecker's --arkit, --rootPackageOnly, --noAssetChecks, "
        "--variantSets, --variants and --disableVariantValidationLimit do not apply here "
        "(run usdchecker for them).",
    )
    parser.add_argument("inputFile", nargs="?", help="the stage (source or overlay) to check")
    parser.add_argument(
        "-s",
        "--skipVariants",
        action="store_true",
        help="check only the variant selections as authored (not every wearStory variant)",
    )
    parser.add_argument(
        "-o", "--out", default="stdout", help="write the failed checks here (stdout, stderr, FILE)"
    )
    parser.add_argument(
        "-d", "--dumpRules", action="store_true", help="print the rules that would run"
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="name every rule run")
    parser.add_argument("-t", "--strict", action="store_true", help="warnings fail too")
    for flag in _NOT_HERE:
        parser.add_argument(flag, nargs="*", help=argparse.SUPPRESS)
    return parser


def _line(finding) -> str:
    kind = {"error": "Error", "warning": "Warning"}.get(finding.severity, "Note")
    return f"{kind}: <{finding.prim_path}> {finding.code}: {finding.message}"


def main(argv: list[str] | None = None) -> int:
    # importing this module imported the package usdwear first: the schema is registered
    from usdwear.validate import validate_file
    from usdwear.validate.command import _list_rules
    from usdwear.validate.registry import register_validators

    args = build_parser().parse_args(argv)
    given = [flag for flag in _NOT_HERE if getattr(args, flag.lstrip("-")) is not None]
    if given:
        flag = given[0]
        print(f"usdwear-checker: {flag}: {_NOT_HERE[flag]} is usdchecker's, not usdwear's: "
              "run usdchecker with it", file=sys.stderr)  # fmt: skip
        return EXIT_USAGE
    register_validators()
    if args.dumpRules:
        print(_list_rules())
        return EXIT_OK
    if not args.inputFile:
        print("usdwear-checker: error: inputFile is required (or --dumpRules)", file=sys.stderr)
        return EXIT_USAGE
    try:
        report = validate_file(args.inputFile, strict=args.strict, variants=not args.skipVariants)
    except StageError as error:
        print(f"usdwear-checker: error: {error}", file=sys.stderr)
        return error.exit_code
    if args.verbose:
        for rule in report.rules:
            print(f"Checking rule {rule}.", file=sys.stderr)
    failing = ("error", "warning") if args.strict else ("error",)
    passed = not any(f.severity in failing for f in report.findings)
    lines = [_line(f) for f in report.findings if f.severity in ("error", "warning")]
    try:
        if lines and args.out in ("stdout", "-", "stderr"):
            stream = sys.stderr if args.out == "stderr" else sys.stdout
            stream.write("\n".join(lines) + "\n")
        elif args.out not in ("stdout", "-", "stderr"):
            with open(args.out, "w", encoding="utf-8") as stream:
                stream.write("".join(line + "\n" for line in lines))
    except OSError as error:
        print(f"usdwear-checker: error: -o {args.out}: {error.strerror or error}", file=sys.stderr)
        return EXIT_ENVIRONMENT
    print("Success!" if passed else "Failed!")
    return EXIT_OK if passed else EXIT_CONTENT


if __name__ == "__main__":
    sys.exit(main())
