"""Exit codes of every ``usdwear`` command (defined in :mod:`usdwear.errors`, beside the errors
that carry them): 0 ok, 1 content problems, 2 usage errors, 3 environment and tool failures,
130 interrupted (128 + N for signal N)."""

from usdwear.errors import (  # noqa: F401 - re-exported
    EXIT_CONTENT,
    EXIT_ENVIRONMENT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
)

#: the epilog of ``usdwear --help`` and of every command's ``--help``
EXIT_CODES_HELP = (
    "exit codes: 0 success; 1 content problems (validate findings, a mesh or stage that cannot "
    "be processed as authored); 2 usage errors (bad flags or values, paths that name nothing "
    "usable); 3 environment and tool failures (I/O, permissions, a full disk, a lock another "
    "run holds, a USD runtime error: worth a retry once fixed); 130 interrupted (Ctrl-C; "
    "SIGHUP 129, SIGTERM 143: the run cleans up as for Ctrl-C)."
)
