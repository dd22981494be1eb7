"""``--json``: the one machine-readable document every reporting command prints.

One JSON object on stdout (human lines and progress go to stderr): ``schemaVersion`` (this
module's :data:`SCHEMA_VERSION`, raised when a key changes meaning or goes), ``command``,
``usdwear`` (the version that wrote it), ``exit_code`` and the command's own payload, nested
objects throughout (no JSON inside strings). A failed command prints one too, with ``error``
(``kind``, ``message``) instead of the payload, so a farm always parses something. Each
command's document is described by ``docs/schemas/<command>.schema.json`` (JSON Schema 2020-12,
checked against real output in ``tests/test_json_output.py``).
"""

from __future__ import annotations

import json
import sys

from usdwear.errors import EXIT_OK
from usdwear.version import __version__

#: version of every command's JSON document
SCHEMA_VERSION = 1

#: the commands with ``--json`` (each has docs/schemas/<name>.schema.json)
COMMANDS = ("process", "bake", "validate", "apply", "info", "package", "preview", "traffic")


def document(command: str, payload: dict, exit_code: int = EXIT_OK) -> dict:
    """The command's document: the common header and ``payload``'s keys."""
    header = {
        "schemaVersion": SCHEMA_VERSION,
        "command": command,
        "usdwear": __version__,
        "exit_code": int(exit_code),
    }
    clash = header.keys() & payload.keys()
    if clash:
        raise ValueError(f"payload keys {sorted(clash)} are the header's")
    return {**header, **payload}


def emit(command: str, payload: dict, exit_code: int = EXIT_OK) -> int:
    """Print the document on stdout; returns ``exit_code``."""
    text = json.dumps(document(command, payload, exit_code), indent=2, sort_keys=True)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()
    return exit_code


def emit_error(command: str, kind: str, message: str, exit_code: int) -> int:
    """The document of a command that failed (the error line also goes to stderr)."""
    return emit(command, {"error": {"kind": kind, "message": message}}, exit_code)


def add_json_flag(parser, what: str = "the result") -> None:
    parser.add_argument(
        "--json",
        action="store_true",
        help=f"print {what} as one JSON document on stdout (schemaVersion {SCHEMA_VERSION}; "
        "docs/schemas/); other lines go to stderr",
    )
