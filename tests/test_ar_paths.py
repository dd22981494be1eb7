"""Every input through Ar (issue 14, part 3): usage maps and look files inside a ``.usdz``,
no current-directory fallback, apply anchoring to the edited layer, process / validate of a
package, ``usdwear package`` and ``--format tx``."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import OpenImageIO as oiio
import PyOpenColorIO
import pytest
from pxr import Sdf, Usd, UsdShade, UsdUtils
from stages import write_floor_and_block, write_usage_map

from usdwear.cli import main
from usdwear.files import textures
from usdwear.output import contract
from usdwear.schema import look_files, settings
from usdwear.validate import validate_file


def _packaged_shot(tmp_path: Path, *, look: bool = False) -> tuple[Path, bytes]:
    """``pkg/shot.usdz`` holding the floor-and-block stage, its usage maps (and a look file);
    the folder it was packaged from is deleted. Returns the package and the busy map's bytes."""
    source = write_floor_and_block(tmp_path / "src")
    if look:
        (source.parent / "worn.toml").write_text("[dust]\namount = 0.2\n")
        stage = Usd.Stage.Open(str(source))
        settings.apply_wear(stage.GetPrimAtPath("/Asset"), look="./worn.toml")
        stage.Save()
    busy = (source.parent / "maps" / "busy.png").read_bytes()
    package = tmp_path / "pkg" / "shot.usdz"
    package.parent.mkdir()
    assert UsdUtils.CreateNewUsdzPackage(str(source), str(package))
    shutil.rmtree(source.parent)  # only the package can give the maps now
    return package, busy


def _records(overlay: Path) -> dict:
    stage = Usd.Stage.Open(str(overlay))
    found = {}
    for prim in stage.Traverse():
        data = prim.GetCustomDataByKey(contract.PROVENANCE_KEY)
        if prim.IsA(UsdShade.Material) and data:
            found[str(prim.GetPath())] = json.loads(data[contract.INPUTS_RECORD_KEY])
    return found


def test_a_usdz_holding_a_stage_and_its_usage_map_processes_and_validates(
    tmp_path, monkeypatch, capsys
):
    package, busy = _packaged_shot(tmp_path)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")  # neither the package's folder nor the source's

    opened = Usd.Stage.Open(str(package))
    chosen = settings.story_settings(opened.GetPrimAtPath("/Asset/Block"), "busy")
    assert chosen.usage_map == f"{package}[maps/busy.png]"

    capsys.readouterr()
    assert main(["info", str(package)]) == 0
    assert "(missing)" not in capsys.readouterr().out
    assert main(["process", str(package), "--rays", "4"]) == 0
    overlay = package.with_name("shot.wear.usda")
    assert overlay.is_file() and not package.with_name("shot.wear.usdz").exists()
    assert Sdf.Layer.FindOrOpen(str(overlay)).subLayerPaths == ["./shot.usdz"]
    records = _records(overlay)
    assert set(records) >= {"/Asset/WearMaterials/busy/Block", "/Asset/WearMaterials/busy/Floor"}
    # the digest is of the bytes read from inside the package
    assert (
        records["/Asset/WearMaterials/busy/Block"]["usage_map"] == hashlib.sha256(busy).hexdigest()
    )

    capsys.readouterr()
    report = validate_file(package, builtins=False)
    assert str(overlay) in report.stages  # validate found the overlay beside the package
    codes = {f.code for f in report.findings}
    assert not codes & {"WearUsageMapMissing", "WearUsageMapUnreadable", "WearOutputStale"}
    assert not [f for f in report.findings if f.severity == "error"], report.findings
    assert main(["validate", str(package)]) == 0


def test_a_look_file_inside_a_usdz_is_read_from_the_package(tmp_path, monkeypatch):
    package, _ = _packaged_shot(tmp_path, look=True)
    monkeypatch.chdir(tmp_path)
    opened = Usd.Stage.Open(str(package))
    chosen = look_files.mesh_look(opened.GetPrimAtPath("/Asset/Block"))
    assert chosen.file[0] == f"{package}[worn.toml]" and chosen.look.dust.amount == 0.2
    assert main(["process", str(package), "--rays", "4"]) == 0
    # USD's own usdz rules know no .toml: the built-in validator says so (an error)
    codes = {f.code for f in validate_file(package).findings}
    assert any("UnsupportedFileExtensionInPackage" in c for c in codes), codes


def test_process_refuses_to_write_a_usdz_overlay_before_writing_anything(tmp_path, capsys):
    package, _ = _packaged_shot(tmp_path)
    before = sorted(p.name for p in package.parent.iterdir())
    assert main(["process", str(package), "-o", str(package.with_name("x.wear.usdz"))]) == 2
    err = capsys.readouterr().err
    assert "usdwear package" in err and "Traceback" not in err and "ErrorException" not in err
    assert sorted(p.name for p in package.parent.iterdir()) == before


def test_the_same_stage_processed_from_two_folders_gives_the_same_overlay(tmp_path, monkeypatch):
    shot = write_floor_and_block(tmp_path / "shot")
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset").GetAttribute("wear:story:busy:usageMap").Set(
        Sdf.AssetPath("maps/busy.png")  # search-style: Ar looks in the current folder first
    )
    stage.Save()
    overlays = []
    for name in ("one", "two"):
        folder = tmp_path / name
        (folder / "maps").mkdir(parents=True)
        if name == "two":  # a decoy of the same relative name where the command runs
            write_usage_map(folder / "maps" / "busy.png", centre=(0.9, 0.1))
        monkeypatch.chdir(folder)
        assert main(["process", str(shot), "--rays", "4", "--force"]) == 0
        overlays.append(shot.with_name("shot.wear.usda").read_bytes())
    assert overlays[0] == overlays[1]


def test_apply_stores_a_path_relative_to_the_edited_layer_from_another_folder(
    tmp_path, monkeypatch
):
    shot = write_floor_and_block(tmp_path / "shot")
    work = tmp_path / "work"
    (work / "paint").mkdir(parents=True)
    write_usage_map(work / "paint" / "busy.png")
    (work / "worn.toml").write_text("[dust]\namount = 0.1\n")
    monkeypatch.chdir(work)
    absolute = str(shot.parent / "maps" / "default.png")
    assert main(["apply", "/Asset", str(shot), "--story", "busy",
                 "--usage-map", "paint/busy.png", "--look", "./worn.toml",
                 "--default-usage-map", absolute]) == 0  # fmt: skip
    opened = Usd.Stage.Open(str(shot))
    root = opened.GetPrimAtPath("/Asset")
    assert root.GetAttribute("wear:story:busy:usageMap").Get().path == "../work/paint/busy.png"
    assert root.GetAttribute("wear:look").Get().path == "../work/worn.toml"
    assert root.GetAttribute("wear:usageMap").Get().path == absolute  # kept as given
    chosen = settings.story_settings(root.GetChild("Block"), "busy")
    assert Path(chosen.usage_map).samefile(work / "paint" / "busy.png")


def test_package_delivers_overlay_textures_and_source_in_one_usdz(
    tmp_path, monkeypatch, capsys, caplog
):
    shot = write_floor_and_block(tmp_path / "shot")
    assert main(["process", str(shot), "--rays", "4"]) == 0
    overlay = shot.with_name("shot.wear.usda")
    delivery = tmp_path / "out" / "shot_delivery.usdz"
    monkeypatch.chdir(tmp_path)
    assert main(["package", str(overlay), "-o", str(delivery)]) == 0
    shutil.rmtree(tmp_path / "shot")  # the package alone must hold everything

    stage = Usd.Stage.Open(str(delivery))
    root = stage.GetPrimAtPath("/Asset")
    assert root.GetVariantSet("wearStory").GetVariantSelection() in ("busy", "quiet")
    material = UsdShade.Material(stage.GetPrimAtPath("/Asset/WearMaterials/busy/Block"))
    assert material
    bound, _ = UsdShade.MaterialBindingAPI(
        stage.GetPrimAtPath("/Asset/Block")
    ).ComputeBoundMaterial()
    assert bound.GetPath() == material.GetPath()
    files = []
    for wiring in contract.WIRING.values():
        shader = UsdShade.Shader(material.GetPrim().GetChild(wiring.shader))
        value = shader.GetInput("file").Get()
        assert value.resolvedPath.startswith(f"{delivery}[") and value.path.endswith(".png")
        files.append(value.resolvedPath)
    # the CPU preview reads the packaged textures through Ar too (no fallback colours)
    image = tmp_path / "delivery.png"
    with caplog.at_level("WARNING"):
        assert main(["preview", str(delivery), "--story", "busy", "-o", str(image),
                     "--size", "24", "24", "--samples", "1"]) == 0  # fmt: skip
    assert image.is_file() and "fallback is used" not in caplog.text
    names = Sdf.ZipFile.Open(str(delivery)).GetFileNames()
    assert names[0] == "shot.wear.usda" and "shot.usda" in names  # the overlay first, the source
    assert any(n.endswith("busy.png") for n in names) and len(set(files)) == 4


def test_package_refuses_an_output_that_is_one_of_its_inputs(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path / "shot")
    assert main(["process", str(shot), "--rays", "4"]) == 0
    overlay = shot.with_name("shot.wear.usda")
    texture = next((shot.parent / "shot_wear").rglob("*.baseColor.png"))
    before = {p: p.read_bytes() for p in (overlay, shot, texture)}
    for target in (overlay, shot, texture, shot.parent / "maps" / "busy.png"):
        capsys.readouterr()
        assert main(["package", str(overlay), "-o", str(target)]) == 2
        err = capsys.readouterr().err
        assert "is an input of the package" in err and "Traceback" not in err
    assert {p: p.read_bytes() for p in before} == before
    assert main(["package", str(overlay), "-o", str(tmp_path / "x.zip")]) == 2
    assert not list(tmp_path.rglob("*.tmp-*"))


def test_package_refuses_textures_a_usdz_does_not_hold(tmp_path, capsys):
    shot = write_floor_and_block(tmp_path / "shot")
    assert main(["process", str(shot), "--rays", "4", "--format", "exr"]) == 0
    capsys.readouterr()
    out = tmp_path / "delivery.usdz"
    assert main(["package", str(shot.with_name("shot.wear.usda")), "-o", str(out)]) == 2
    assert "--format png" in capsys.readouterr().err and not out.exists()


def test_format_tx_writes_mipmapped_tiled_textures_that_validate(tmp_path):
    shot = write_floor_and_block(tmp_path / "shot")
    assert main(["process", str(shot), "--rays", "4", "--format", "tx"]) == 0
    overlay = shot.with_name("shot.wear.usda")
    written = sorted((shot.parent / "shot_wear").rglob("*.tx"))
    assert len(written) == 16 and not list((shot.parent / "shot_wear").rglob("*.png"))
    image = oiio.ImageInput.open(str(written[0]))
    try:
        spec = image.spec()
        assert spec.tile_width > 0 and image.format_name() == "tiff"
        levels = 0
        while image.seek_subimage(0, levels):
            levels += 1
        assert levels > 1  # mipmapped
        assert spec.get_string_attribute("wrapmodes") == "clamp,clamp"
    finally:
        image.close()
    records = _records(overlay)
    assert {r["texture_format"] for r in records.values()} == {"tx"}
    first = {p: p.read_bytes() for p in written}
    assert main(["process", str(shot), "--rays", "4", "--format", "tx", "--force"]) == 0
    assert {p: p.read_bytes() for p in written} == first  # the same pixels, the same bytes
    report = validate_file(shot, builtins=False)
    assert not [f for f in report.findings if f.severity == "error"], report.findings


@pytest.mark.parametrize("authored", ["./maps/nope.png", "maps/nope.png"])
def test_a_map_missing_from_the_package_is_reported_alike_by_process_and_validate(
    tmp_path, capsys, authored
):
    package, _ = _packaged_shot(tmp_path)
    over = package.with_name("over.usda")
    over.write_text(
        f'#usda 1.0\n(\n    subLayers = [@./shot.usdz@]\n)\nover "Asset"\n{{\n'
        f"    asset wear:story:busy:usageMap = @{authored}@\n}}\n"
    )
    assert main(["process", str(over), "--rays", "4"]) == 1
    err = capsys.readouterr().err
    assert f"@{authored}@: file not found (looked for {package.parent / 'maps/nope.png'})" in err
    missing = [f for f in validate_file(over, builtins=False).findings
               if f.code == "WearUsageMapMissing"]  # fmt: skip
    assert missing


# --- portability (issue 14, part 6; import on Windows: tests/test_portability.py) ----------------


def test_the_declared_opencolorio_floor_has_the_colour_spaces_textures_use():
    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert '"opencolorio>=2.4"' in text  # 2.3's ocio://default lacks lin_rec709_scene
    config = PyOpenColorIO.Config.CreateFromFile(textures.OCIO_CONFIG_URI)
    for name in (textures.LINEAR_REC709, textures.SRGB_REC709):
        assert config.getColorSpace(name) is not None, name
