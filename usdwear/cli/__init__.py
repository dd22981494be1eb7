"""The ``usdwear`` command line.

Thin by design: each command parses its arguments, calls the library (``usdwear.pipeline``,
``usdwear.schema.settings``, ...), formats the result and returns an exit code
(:mod:`usdwear.cli.codes`): 0 success, 1 content problems (validate findings, meshes that
cannot be processed), 2 usage errors, 3 environment and tool failures (I/O, a full disk, a
USD runtime error). Errors print as one line naming prim, attribute and fix; ``--debug`` shows
the traceback. SIGTERM and SIGHUP end a run as Ctrl-C does (the same clean-up, one line
``interrupted (SIGTERM)``), with exit code 128 + the signal's number (SIGINT 130, SIGHUP
129, SIGTERM 143). Windows has no SIGHUP: there only Ctrl-C and SIGTERM are handled.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import logging
import os
import signal
import sys
import threading

from usdwear import startup

with startup.held():  # loaded now: a signal inside an extension's set-up would break it
    import numpy  # noqa: F401 - loaded now, with the signals held
    import OpenImageIO  # noqa: F401
    from pxr import Sdf, Tf, Usd, UsdGeom, UsdShade, UsdUtils  # noqa: F401

    from usdwear.cli.apply import add_apply, add_info
    from usdwear.cli.codes import (  # noqa: F401 - re-exported
        EXIT_CODES_HELP,
        EXIT_CONTENT,
        EXIT_ENVIRONMENT,
        EXIT_INTERRUPTED,
        EXIT_OK,
        EXIT_USAGE,
    )
    from usdwear.cli.process import add_bake, add_package, add_process
    from usdwear.errors import UsdwearError
    from usdwear.files.atomic import os_error_reason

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


class CommandLineError(SystemExit):
    """argparse refused the command line (an unknown option, a bad value, a missing argument):
    it has printed the usage and its ``error:`` line on stderr; exit code 2, as always.

    Attributes
    ----------
    prog : str
        The parser that refused it: ``usdwear`` or ``usdwear <command>``.
    message : str
        argparse's words (``unrecognized arguments: --bogus``).
    """

    def __init__(self, prog: str, message: str, code):
        super().__init__(code)
        self.prog = prog
        self.message = message


class _Parser(argparse.ArgumentParser):
    """argparse's parser (its subcommands' parsers are of this class too), whose refusal is
    raised as :class:`CommandLineError`, so that ``--json`` can tell it in a document."""

    def error(self, message: str):
        try:
            super().error(message)  # the usage and "usdwear X: error: ..." on stderr, exit 2
        except SystemExit as refused:
            raise CommandLineError(self.prog, message, refused.code) from None


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="usdwear",
        description="Usage-based wear for OpenUSD: bake geometry maps, simulate worn paint, "
        "dirt and dust from painted usage maps, and write UsdPreviewSurface story variants.",
        epilog=EXIT_CODES_HELP + " Environment: USDWEAR_CACHE "
        "(bake and pattern cache folder), USDWEAR_RAY_THREADS (default: the cores this process "
        "may use), USDWEAR_NOISE_THREADS (default: 2), PXR_PLUGINPATH_NAME (see plugin-path).",
    )
    from usdwear.version import __version__

    parser.add_argument("--version", action="version", version=f"usdwear {__version__}")
    _add_log_flags(parser, False)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in _COMMANDS:
        add(sub)
    for command in sub.choices.values():
        if not command.epilog:
            command.epilog = EXIT_CODES_HELP
        # also after the command (usdwear process shot.usda --debug); SUPPRESS keeps a flag
        # given before the command from being reset by the subcommand's default
        _add_log_flags(command, argparse.SUPPRESS)
    return parser


def _add_log_flags(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument(
        "--debug",
        action="store_true",
        default=default,
        help="show tracebacks and debug logs",
    )
    parser.add_argument(
        "-v", "--verbose", action="store_true", default=default, help="show info logs"
    )
    parser.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=default,
        help="no progress (bars on a terminal, a line per finished step in a log otherwise)",
    )


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised where the main thread is, so a run unwinds as for Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _terminate(signum, frame):
    raise Terminated(signum)


#: the signals that end a run the way Ctrl-C does (SIGHUP where the platform has it: Windows
#: has none; its console close and Ctrl-Break are not handled)
ENDING_SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


@contextlib.contextmanager
def _signals_as_interrupts():
    """SIGTERM and SIGHUP raise :class:`Terminated` while a command runs (main thread only:
    Python runs handlers there); the previous handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {number: signal.signal(number, _terminate) for number in ENDING_SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


#: errors of the file system that have a named line and a fix (os_error_reason)
_NAMED_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EPERM, errno.EACCES, errno.EROFS}
_NAMED_ERRNOS.add(errno.ENAMETOOLONG)


def _os_error_line(error: OSError, command: str) -> str:
    """``<file>: <what happened>; <what to do>`` for a full disk, a refused write or a name
    too long; else the error's own words."""
    if error.errno in _NAMED_ERRNOS:
        name = error.filename
        folder = os.path.dirname(os.path.abspath(name)) if name else None
        where = f"{name}: " if name else ""
        return f"{where}{os_error_reason(error, folder)}"
    reason = " ".join(str(error).split()) or type(error).__name__
    hint = ""
    if isinstance(error, PermissionError):
        hint = "; check the folder's permissions" + (
            " or write the output elsewhere with -o" if command == "process" else ""
        )
    return f"{type(error).__name__}: {reason}{hint}"


def main(argv: list[str] | None = None) -> int:
    with startup.held():  # build_parser imports the commands' modules (validate: MaterialX)
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except CommandLineError as refused:
            _tell_refused(parser, refused, sys.argv[1:] if argv is None else argv)
            raise  # exit 2, as argparse does
    number = startup.pop_arrived()
    if number is not None:  # while usdwear was starting: nothing was done
        print(
            f"usdwear: interrupted ({signal.Signals(number).name}) while starting",
            file=sys.stderr,
        )
        return 128 + number
    level = logging.DEBUG if args.debug else logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="usdwear: %(levelname)s: %(message)s")
    try:
        with _signals_as_interrupts():
            return args.run(args)
    except UsdwearError as error:
        if args.debug:
            raise
        return _fail(args, error, str(error), error.exit_code)
    except Terminated as ended:
        return _fail(args, ended, f"interrupted ({ended})", 128 + ended.signum, "")
    except KeyboardInterrupt as ended:
        return _fail(args, ended, "interrupted", EXIT_INTERRUPTED, "")
    except BrokenPipeError:
        # the reader went away (usdwear info STAGE | head): not an error of ours
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return EXIT_OK
    except (OSError, MemoryError, Tf.ErrorException) as error:
        # the file system, the machine or USD itself failed: a tool failure (exit 3), told in
        # one line like every other error (--debug shows the traceback)
        if args.debug:
            raise
        if isinstance(error, Tf.ErrorException):
            from usdwear.usd.stage_io import tf_error_reason  # its text may not even decode

            line = f"{type(error).__name__}: {tf_error_reason(error)}"
        elif isinstance(error, OSError):
            line = _os_error_line(error, args.command)
        else:
            line = f"{type(error).__name__}: {' '.join(str(error).split()) or 'out of memory'}"
        return _fail(args, error, line, EXIT_ENVIRONMENT)


def _tell_refused(parser, refused: CommandLineError, argv: list[str]) -> None:
    """Under ``--json`` (``--format json`` for validate), the error document of a command line
    argparse refused, on stdout (its usage and error line are on stderr already). None when the
    command itself is missing or unknown, or has no JSON document: there is no command to name.
    """
    words = list(argv)
    if "--" in words:
        words = words[: words.index("--")]  # after it, --json would be an operand
    command = refused.prog.rpartition(" ")[2] if refused.prog != parser.prog else None
    if command is None:  # the top parser: extra arguments are refused there, after the command
        command = next((w for w in words if not w.startswith("-")), None)
    from usdwear.json_output import COMMANDS, emit_error

    if command not in COMMANDS or not _asks_for_json(words):
        return
    emit_error(command, "ArgumentError", refused.message, EXIT_USAGE)


def _asks_for_json(words: list[str]) -> bool:
    """Whether the command line has ``--json``, ``--format json`` or ``--format=json``."""
    pairs = zip(words, [*words[1:], None], strict=True)
    return any(w in ("--json", "--format=json") or (w, n) == ("--format", "json") for w, n in pairs)


def _fail(args, error: BaseException, line: str, code: int, label: str = "error: ") -> int:
    """Tell a failed command in one stderr line and, under ``--json``, in its document too."""
    print(f"usdwear {args.command}: {label}{line}", file=sys.stderr)
    if getattr(args, "json", False) or getattr(args, "format", None) == "json":
        from usdwear.json_output import emit_error

        emit_error(args.command, type(error).__name__, line, code)
    return code


if __name__ == "__main__":
    sys.exit(main())
