"""``--json`` on every reporting command (issue 25): one document on stdout with
``schemaVersion``, nested objects (no JSON inside strings), valid against its
``docs/schemas/<command>.schema.json``; a failed command prints one too, with ``error``."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import jsonschema
import pytest
from stages import write_floor_and_block
from test_traffic import floor_stage

from usdwear.cli import main
from usdwear.json_output import COMMANDS, SCHEMA_VERSION

SCHEMAS = Path(__file__).resolve().parents[1] / "docs" / "schemas"


def _schema(command: str) -> dict:
    schema = json.loads((SCHEMAS / f"{command}.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def _run(argv: list[str]) -> tuple[int, dict]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, json.loads(out.getvalue())  # the whole of stdout is one document


@pytest.fixture(scope="module")
def documents(tmp_path_factory) -> dict[str, tuple[int, dict]]:
    folder = tmp_path_factory.mktemp("json")
    shot = write_floor_and_block(folder / "shot")
    overlay = str(shot.with_name("shot.wear.usda"))
    fast = ["--resolution", "32", "--rays", "2"]
    runs = {
        "apply": ["apply", "/Asset", str(shot), "--seed", "3"],
        "info": ["info", str(shot)],
        "process": ["process", str(shot), *fast],
        "validate": ["validate", str(shot)],
        "bake": ["bake", str(shot), "--out", str(folder / "maps"), *fast],
        "package": ["package", overlay, "-o", str(folder / "delivery.usdz")],
        "preview": [
            "preview",
            overlay,
            "--story",
            "busy",
            "-o",
            str(folder / "p.png"),
            "--size",
            "16",
            "16",
            "--samples",
            "1",
        ],  # fmt: skip
        "preview --maps": [
            "preview",
            str(shot),
            "--maps",
            "/Asset/Floor",
            "-o",
            str(folder / "m.png"),
            "--resolution",
            "32",
        ],  # fmt: skip
        "traffic": [
            "traffic",
            str(floor_stage(folder / "floor.usda")),
            "--paths",
            "/Set/Routes",
            "--resolution",
            "32",
            "--story",
            "busy",
            "--days",
            "1",
        ],  # fmt: skip
        "failed info": ["info", str(folder / "nope.usda")],
        "failed process": ["process", str(shot), "--story", "nosuchstory", *fast],
    }
    return {name: _run([*argv, "--json"]) for name, argv in runs.items()}


def _strings(value, where=""):
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _strings(item, f"{where}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _strings(item, f"{where}[{index}]")
    elif isinstance(value, str):
        yield where, value


def test_every_reporting_command_has_a_schema_and_a_document(documents):
    assert sorted(p.name for p in SCHEMAS.glob("*.schema.json")) == sorted(
        f"{c}.schema.json" for c in COMMANDS
    )
    assert {doc["command"] for _, doc in documents.values()} == set(COMMANDS)


@pytest.mark.parametrize(
    "name",
    [
        "apply",
        "info",
        "process",
        "validate",
        "bake",
        "package",
        "preview",
        "preview --maps",
        "traffic",
        "failed info",
        "failed process",
    ],  # fmt: skip
)
def test_the_document_is_valid_against_its_schema(documents, name):
    code, doc = documents[name]
    jsonschema.validate(doc, _schema(doc["command"]))
    assert doc["schemaVersion"] == SCHEMA_VERSION and doc["exit_code"] == code
    assert (code != 0) == name.startswith("failed") and ("error" in doc) == (code != 0)
    for where, text in _strings(doc):
        if text.startswith(("{", "[")):  # JSON inside a string: a reader would parse twice
            with contextlib.suppress(ValueError):
                json.loads(text)
                pytest.fail(f"{name}: {where} holds JSON text")
    if name == "process":
        (material, *_) = doc["materials"]
        assert isinstance(material["record"], dict) and "settings" in material["record"]


def test_a_document_that_breaks_its_schema_is_refused(documents):
    _, doc = documents["process"]
    broken = {k: v for k, v in doc.items() if k != "materials"}
    with pytest.raises(jsonschema.ValidationError, match="materials"):
        jsonschema.validate(broken, _schema("process"))
    wrong = dict(doc, schemaVersion=SCHEMA_VERSION + 1)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(wrong, _schema("process"))


def test_the_error_document_names_the_kind_and_the_exit_code(documents):
    code, doc = documents["failed info"]
    assert code == 2 and doc["error"]["kind"] == "StageError"
    assert "no such stage file" in doc["error"]["message"]


# --- a command line argparse refuses (issue 25) ------------------------------------------------


def _refused(argv: list[str], capsys) -> tuple[str, str]:
    """stdout and stderr of a command line argparse refuses (exit 2, as argparse exits)."""
    with pytest.raises(SystemExit) as refused:
        main(argv)
    assert refused.value.code == 2
    out, err = capsys.readouterr()
    assert err.startswith("usage: usdwear"), err  # argparse's own usage, as without --json
    return out, err


#: (command line, its command, words argparse's message holds)
REFUSED = {
    "unknown option": (["process", "x.usda", "--bogus"], "process", "--bogus"),
    "bad value": (["process", "x.usda", "--resolution", "abc"], "process", "'abc'"),
    "missing argument": (["info"], "info", "STAGE"),
    "value missing": (["apply", "/A", "x.usda", "--seed"], "apply", "--seed"),
    "bad choice": (["validate", "x.usda", "--format", "xml"], "validate", "'xml'"),
    "validate's unknown option": (["validate", "x.usda", "--bogus"], "validate", "--bogus"),
}
JSON_FLAGS = {"validate": (["--json"], ["--format", "json"], ["--format=json"])}


@pytest.mark.parametrize(
    ("name", "flag"),
    [(n, f) for n, (_, c, _) in REFUSED.items() for f in JSON_FLAGS.get(c, (["--json"],))],
)
def test_a_refused_command_line_prints_the_error_document(capsys, name, flag):
    argv, command, words = REFUSED[name]
    out, err = _refused([*argv, *flag], capsys)
    doc = json.loads(out)  # the whole of stdout is one document
    jsonschema.validate(doc, _schema(command))
    assert doc["command"] == command and doc["exit_code"] == 2 and doc["schemaVersion"] == 1
    assert doc["error"]["kind"] == "ArgumentError"
    assert words in doc["error"]["message"] and f"error: {doc['error']['message']}" in err


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_tells_a_refused_command_line_in_its_document(capsys, command):
    out, err = _refused([command, "--json", "--no-such-option"], capsys)
    doc = json.loads(out)
    jsonschema.validate(doc, _schema(command))
    assert doc["command"] == command and doc["exit_code"] == 2
    assert doc["error"]["message"] and f"error: {doc['error']['message']}\n" in err


@pytest.mark.parametrize(
    "argv",
    [
        ["process", "x.usda", "--bogus"],  # no --json: argparse alone, as ever
        ["--json"],  # no command to name
        ["nosuch", "--json"],
        ["plugin-path", "--json"],  # plugin-path has no document
        ["process", "x.usda", "--bogus", "--", "--json"],  # after "--", an operand
    ],
)
def test_no_document_without_json_or_a_command_to_name(capsys, argv):
    out, err = _refused(argv, capsys)
    assert out == "" and "error:" in err
