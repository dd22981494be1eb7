"""Regenerate the codeless schema plugin from ``schemas/usdWear/schema.usda``.

Run ``python -m usdwear.schema.generate`` after editing the schema source. It runs USD's own
``usdGenSchema`` (needs ``jinja2``, a test dependency) and writes ``generatedSchema.usda`` and
a ``plugInfo.json`` with its placeholders filled for a codeless, resource-only plugin.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
SCHEMA_SOURCE = REPO_ROOT / "schemas" / "usdWear" / "schema.usda"
PLUGIN_DIR = Path(__file__).resolve().parent / "plugin" / "usdWear"

# A codeless plugin has no library; resources sit beside plugInfo.json.
_PLACEHOLDERS = {
    "@PLUG_INFO_LIBRARY_PATH@": "",
    "@PLUG_INFO_RESOURCE_PATH@": ".",
    "@PLUG_INFO_ROOT@": ".",
}


def generate(source: Path = SCHEMA_SOURCE, out_dir: Path = PLUGIN_DIR) -> list[Path]:
    """Generate ``generatedSchema.usda`` and ``plugInfo.json`` from ``source`` into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        # usdGenSchema warns on stderr that C++ build files are missing: irrelevant for a
        # codeless schema, so its output is kept only to explain a failure.
        result = subprocess.run(
            [sys.executable, "-m", "pxr.Usd.usdGenSchema", "-q", str(source), tmp],
            capture_output=True,
            text=True,
        )
        if result.returncode != 0:
            raise RuntimeError(f"usdGenSchema failed on {source}:\n{result.stderr}")
        generated = (Path(tmp) / "generatedSchema.usda").read_text()
        plug_text = (Path(tmp) / "plugInfo.json").read_text()
    # usdGenSchema writes leading '#' comment lines that json.load rejects; drop them so the
    # file is plain JSON that any tool can read.
    plug_text = "\n".join(line for line in plug_text.splitlines() if not line.startswith("#"))
    for placeholder, value in _PLACEHOLDERS.items():
        plug_text = plug_text.replace(placeholder, value)
    plug_info = json.loads(plug_text)
    written = []
    for name, text in (
        ("generatedSchema.usda", generated),
        ("plugInfo.json", json.dumps(plug_info, indent=4, sort_keys=True) + "\n"),
    ):
        path = out_dir / name
        path.write_text(text)
        written.append(path)
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, default=SCHEMA_SOURCE)
    parser.add_argument("--out", type=Path, default=PLUGIN_DIR)
    args = parser.parse_args(argv)
    for path in generate(args.source, args.out):
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
