"""The README stays a five-minute read and the documentation's links stay whole.

README.md is at most 250 lines and holds the two set-up commands character for character (the
test command is read from `.ci/run`, which runs exactly it); every relative link and image in
README.md and docs/ names a file that exists, and every `#anchor` names a heading of its page.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MAX_README_LINES = 250
PROCESS_COMMAND = (
    "python -m pip install -e . && python -m usdwear process "
    "sample_stages/stairwell/stairwell.usda --jobs 2"
)

_FENCE = re.compile(r"^(```|~~~).*?^\1[ \t]*$", re.MULTILINE | re.DOTALL)
_CODE_SPAN = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[[^\]\n]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_HEADING = re.compile(r"^#{1,6}[ \t]+(.+?)[ \t]*#*[ \t]*$", re.MULTILINE)


def _markdown_files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


def _prose(text: str) -> str:
    """The text without fenced code blocks and code spans (paths in code are not links)."""
    return _CODE_SPAN.sub("", _FENCE.sub("", text))


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, code marks and punctuation dropped, spaces
    to hyphens."""
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", heading).lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    anchors = set()
    for heading in _HEADING.findall(_FENCE.sub("", path.read_text(encoding="utf-8"))):
        slug = _slug(heading)
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        anchors.add(slug if count == 0 else f"{slug}-{count}")
    return anchors


def _links(path: Path) -> list[str]:
    return _LINK.findall(_prose(path.read_text(encoding="utf-8")))


def _broken_links(path: Path) -> list[str]:
    broken = []
    for target in _links(path):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE):
            continue  # https:, mailto:: not a file of the repository
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        if not linked.exists():
            broken.append(f"{target}: no such file")
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
            broken.append(f"{target}: no heading with anchor #{anchor} in {linked.name}")
    return broken


def test_readme_is_a_five_minute_read():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= MAX_README_LINES, (
        f"README.md has {len(lines)} lines (at most {MAX_README_LINES}): move detail to docs/"
    )


def test_readme_holds_both_setup_commands_verbatim():
    ci_lines = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    test_commands = [line for line in ci_lines if "pytest" in line and not line.startswith("#")]
    assert len(test_commands) == 1, test_commands
    readme_lines = README.read_text(encoding="utf-8").splitlines()
    assert PROCESS_COMMAND in readme_lines
    assert test_commands[0] in readme_lines


def test_relative_links_resolve():
    files = _markdown_files()
    assert len(files) > 2  # README.md, docs/README.md and the pages
    broken = [f"{p.relative_to(ROOT)}: {b}" for p in files for b in _broken_links(p)]
    assert broken == []


def test_link_checker_sees_links_and_skips_code(tmp_path):
    page = tmp_path / "page.md"
    (tmp_path / "there.md").write_text("# A `code` heading: yes\n", encoding="utf-8")
    page.write_text(
        "# Top\n[ok](there.md#a-code-heading-yes) ![img](missing.png) [web](https://x.org)\n"
        "[top](#top) [bad anchor](there.md#nope) `[not](a-link.md)`\n"
        "```\n[in code](also-not.md)\n```\n",
        encoding="utf-8",
    )
    assert _broken_links(page) == [
        "missing.png: no such file",
        "there.md#nope: no heading with anchor #nope in there.md",
    ]
