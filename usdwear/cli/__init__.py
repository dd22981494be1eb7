"""The ``usdwear`` command line.

Thin by design: each command parses its arguments, calls the library (``usdwear.pipeline``,
``usdwear.schema.settings``, ...), formats the result and returns an exit code:
0 success, 1 content problems (validation failures, processing errors), 2 usage errors or
tool failures. Errors print as one line naming prim, attribute and fix; ``--debug`` shows
the traceback.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys

from pxr import Tf

from usdwear.cli.apply import add_apply, add_info
from usdwear.cli.codes import EXIT_CONTENT, EXIT_OK, EXIT_USAGE  # noqa: F401 - re-exported
from usdwear.cli.process import add_bake, add_package, add_process
from usdwear.errors import UsdwearError

log = logging.getLogger("usdwear")


# --- plugin-path ---------------------------------------------------------------------------


def _add_plugin_path(sub):
    p = sub.add_parser(
        "plugin-path",
        help="print the schema plugin folder for PXR_PLUGINPATH_NAME",
        description="Print the folder holding usdwear's plugInfo.json. DCC launchers that "
        "start USD before Python can import usdwear set PXR_PLUGINPATH_NAME to it.",
    )
    p.set_defaults(run=_run_plugin_path)


def _run_plugin_path(args) -> int:
    from usdwear.schema import PLUGIN_DIR

    print(PLUGIN_DIR)
    return EXIT_OK


# --- commands that live with their own package ---------------------------------------------


def _add_validate(sub):
    from usdwear.validate import command

    command.add_parser(sub)


def _add_preview(sub):
    from usdwear.preview import command

    command.add_parser(sub)


def _add_traffic(sub):
    from usdwear.traffic import command

    command.add_parser(sub)


# --- main ----------------------------------------------------------------------------------


_COMMANDS = (
    add_process,
    add_bake,
    _add_validate,
    add_apply,
    add_info,
    add_package,
    _add_preview,
    _add_traffic,
    _add_plugin_path,
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usdwear",
        description="Usage-based wear for OpenUSD: bake geometry maps, simulate worn paint, "
        "dirt and dust from painted usage maps, and write UsdPreviewSurface story variants.",
        epilog="exit codes: 0 success, 1 content problems (validation failures, processing "
        "errors), 2 usage errors or tool failures. Environment: USDWEAR_CACHE (bake and "
        "pattern cache folder), USDWEAR_RAY_THREADS (default: the cores this process may use), "
        "USDWEAR_NOISE_THREADS (default: 2), PXR_PLUGINPATH_NAME (see plugin-path).",
    )
    from usdwear.version import __version__

    parser.add_argument("--version", action="version", version=f"usdwear {__version__}")
    _add_log_flags(parser, False)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in _COMMANDS:
        add(sub)
    for command in sub.choices.values():
        # also after the command (usdwear process shot.usda --debug); SUPPRESS keeps a flag
        # given before the command from being reset by the subcommand's default
        _add_log_flags(command, argparse.SUPPRESS)
    return parser


def _add_log_flags(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument(
        "--debug", action="store_true", default=default, help="show tracebacks and debug logs"
    )
    parser.add_argument(
        "-v", "--verbose", action="store_true", default=default, help="show info logs"
    )


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    level = logging.DEBUG if args.debug else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="usdwear: %(levelname)s: %(message)s")
    try:
        return args.run(args)
    except UsdwearError as error:
        if args.debug:
            raise
        print(f"usdwear {args.command}: error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        print(f"usdwear {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (usdwear info STAGE | head): not an error of ours
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return EXIT_OK
    except (OSError, MemoryError, Tf.ErrorException) as error:
        # the file system, the machine or USD itself failed: a tool failure (exit 2), told in
        # one line like every other error (--debug shows the traceback)
        if args.debug:
            raise
        if isinstance(error, Tf.ErrorException):
            from usdwear.usd.stage_io import tf_error_reason  # its text may not even decode

            reason = tf_error_reason(error)
        else:
            reason = " ".join(str(error).split()) or type(error).__name__
        hint = ""
        if isinstance(error, PermissionError):
            hint = "; check the folder's permissions" + (
                " or write the output elsewhere with -o" if args.command == "process" else ""
            )
        print(
            f"usdwear {args.command}: error: {type(error).__name__}: {reason}{hint}",
            file=sys.stderr,
        )
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
