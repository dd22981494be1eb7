"""Command line: thin wrappers that parse arguments, call the library and format results."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="usdwear")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("plugin-path", help="print the schema plugin folder for PXR_PLUGINPATH_NAME")
    args = parser.parse_args(argv)
    if args.command == "plugin-path":
        from usdwear.schema import PLUGIN_DIR

        print(PLUGIN_DIR)
        return 0
    return 2


if __name__ == "__main__":
    sys.exit(main())
