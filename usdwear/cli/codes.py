"""Exit codes of every ``usdwear`` command."""

EXIT_OK, EXIT_CONTENT, EXIT_USAGE = 0, 1, 2
