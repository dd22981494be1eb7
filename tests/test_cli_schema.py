"""``usdwear apply``, ``info`` and ``plugin-path`` as a user runs them."""

from __future__ import annotations

import json
import os

from pxr import Usd, UsdGeom

from usdwear.cli import main
from usdwear.schema import PLUGIN_DIR


def _write_stage(path):
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.Xform.Define(stage, "/Asset")
    UsdGeom.Mesh.Define(stage, "/Asset/Mesh")
    stage.GetRootLayer().Save()
    return path


def test_plugin_path(capsys):
    assert main(["plugin-path"]) == 0
    assert capsys.readouterr().out.strip() == str(PLUGIN_DIR)


def test_apply_then_info_json(tmp_path, capsys):
    path = _write_stage(tmp_path / "asset.usda")
    assert (
        main(
            [
                "apply",
                "/Asset",
                str(path),
                "--under-material",
                "wood",
                "--stairs",
                "on",
                "--story",
                "busy",
                "--usage-map",
                "maps/busy.png",
                "--usage-scale",
                "0.5",
            ]
        )
        == 0
    )
    capsys.readouterr()
    assert main(["info", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    (root,) = report["wear_roots"]
    assert root["path"] == "/Asset" and root["stories"] == ["busy"]
    (mesh,) = root["meshes"]
    assert mesh["settings"]["under_material"] == "wood"
    assert mesh["settings"]["stairs"] is True
    assert mesh["stories"]["busy"]["usage_scale"] == 0.5


def test_apply_refuses_bad_values_and_keeps_the_file(tmp_path, capsys):
    path = _write_stage(tmp_path / "asset.usda")
    before = path.read_bytes()
    assert main(["apply", "/Asset", str(path), "--min-usage", "1.4"]) == 2
    err = capsys.readouterr().err
    assert "wear:minUsage" in err and "1.4" in err and "Traceback" not in err
    assert main(["apply", "/Asset", str(path), "--story", "../x"]) == 2
    assert main(["apply", "/Asset", str(path), "--story", "none"]) == 2
    assert path.read_bytes() == before


def test_missing_stage_and_prim(tmp_path, capsys):
    assert main(["info", str(tmp_path / "nope.usda")]) == 2
    path = _write_stage(tmp_path / "asset.usda")
    assert main(["apply", "/Nope", str(path)]) == 2
    assert "/Nope" in capsys.readouterr().err


def test_info_text_lists_roots_meshes_stories(tmp_path, capsys):
    path = _write_stage(tmp_path / "asset.usda")
    main(["apply", "/Asset", str(path), "--story", "quiet"])
    capsys.readouterr()
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "wear root </Asset>" in out and "mesh </Asset/Mesh>" in out and "quiet" in out


def test_default_usage_map_and_story_map_are_separate(tmp_path, capsys, monkeypatch):
    # the README tour's first command, run beside the stage
    path = _write_stage(tmp_path / "asset.usda")
    monkeypatch.chdir(tmp_path)
    assert main(["apply", "/Asset", str(path), "--default-usage-map", "./maps/usage.png"]) == 0
    assert main(["apply", "/Asset", str(path), "--story", "busy",
                 "--usage-map", "./maps/busy.png"]) == 0  # fmt: skip
    capsys.readouterr()
    main(["info", str(path), "--json"])
    (mesh,) = json.loads(capsys.readouterr().out)["wear_roots"][0]["meshes"]
    assert mesh["settings"]["usage_map_authored"] == "./maps/usage.png"
    assert mesh["stories"]["busy"]["usage_map_authored"] == "./maps/busy.png"


def test_version_and_log_flags_after_the_command(tmp_path, capsys):
    import pytest

    import usdwear

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0 and usdwear.__version__ in capsys.readouterr().out
    missing = str(tmp_path / "nope.usda")
    assert main(["info", missing]) == 2  # one line, no traceback
    with pytest.raises(Exception, match="no such stage file"):
        main(["info", missing, "--debug"])  # --debug after the command raises: a traceback
    with pytest.raises(Exception, match="no such stage file"):
        main(["--debug", "info", missing])  # and before it (not reset by the subcommand)


def test_a_syntax_error_names_file_line_and_column(tmp_path, capsys):
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Xform "A" {\n  float x = \n')
    assert main(["info", str(bad)]) == 1  # the file is there, its content is broken
    err = capsys.readouterr().err
    assert f"{bad}:3:3:" in err and "Traceback" not in err


def test_apply_to_another_folder_keeps_relative_paths_pointing_at_the_same_files(
    tmp_path, monkeypatch
):
    path = _write_stage(tmp_path / "asset.usda")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "maps").mkdir()
    (tmp_path / "maps" / "used.png").write_bytes(b"")
    main(["apply", "/Asset", str(path), "--default-usage-map", "./maps/used.png"])
    out = tmp_path / "publish" / "v2" / "asset.usda"
    out.parent.mkdir(parents=True)
    assert main(["apply", "/Asset", str(path), "--seed", "4", "-o", str(out)]) == 0
    published = Usd.Stage.Open(str(out))
    value = published.GetAttributeAtPath("/Asset.wear:usageMap").Get()
    assert value.path == "../../maps/used.png"
    assert (out.parent / value.path).resolve() == (tmp_path / "maps" / "used.png").resolve()
    assert "./maps/used.png" in path.read_text()  # the source keeps its own


def test_apply_warns_about_a_missing_map_and_an_undeclared_default_story(tmp_path, caplog):
    path = _write_stage(tmp_path / "asset.usda")
    args = ["--default-usage-map", "./maps/later.png", "--default-story", "busy"]
    assert main(["apply", "/Asset", str(path), *args]) == 0  # valid, maybe painted later
    assert "maps/later.png" in caplog.text and "no such file" in caplog.text
    assert "--default-story busy" in caplog.text


def test_apply_to_another_folder_re_anchors_search_paths_and_keeps_symlinked_folders(
    tmp_path, monkeypatch
):
    src = tmp_path / "src"
    src.mkdir()
    monkeypatch.chdir(src)
    path = _write_stage(src / "asset.usda")
    (src / "maps").mkdir()
    (src / "maps" / "used.png").write_bytes(b"")
    main(["apply", "/Asset", str(path), "--default-usage-map", "maps/used.png"])  # from the cwd
    real = tmp_path / "real" / "deep" / "out"
    real.mkdir(parents=True)
    (tmp_path / "link").symlink_to(real, target_is_directory=True)
    out = tmp_path / "link" / "asset.usda"
    assert main(["apply", "/Asset", str(path), "--seed", "4", "-o", str(out)]) == 0
    published = Usd.Stage.Open(str(out))
    value = published.GetAttributeAtPath("/Asset.wear:usageMap").Get()
    assert value.path == "../src/maps/used.png"  # as USD anchors it: by the folder as written
    assert value.resolvedPath and os.path.samefile(value.resolvedPath, src / "maps" / "used.png")
