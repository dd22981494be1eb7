"""Rules on how each generated ``UsdUVTexture`` decodes its file: whether it decodes at all
(every row), the colour space and, for normal maps, the scale/bias that the file's stored pixel
type needs (:func:`usdwear.files.textures.reader_settings`, read from the file's header, not
from its name)."""

from __future__ import annotations

import os

from pxr import UsdShade

from usdwear.errors import TextureError

# usdwear.files.textures as a module, not its names: the validators USD's registry keeps until exit
# reach this module's globals, and a function or class of textures held there keeps
# OpenImageIO's objects alive past shutdown (nanobind then prints "leaked instances")
from usdwear.files import image_check, textures
from usdwear.output import contract
from usdwear.validate.facts import StageFacts, file_samples
from usdwear.validate.findings import ERROR, Rule
from usdwear.validate.output_rules import _at, generated_materials

#: OIIO pixel type -> bit depth accepted by textures.reader_settings
_BIT_DEPTHS = {"uint8": 8, "uint16": 16, "half": "half", "float": "float"}
#: texture shader of a generated material -> its texture kind (for textures.reader_settings)
_TEXTURE_KINDS = {
    contract.ALL_WIRING[channel].shader: kind
    for channel, (kind, _bits) in contract.CHANNEL_KINDS.items()
}


def _texture_expectations(
    facts: StageFacts, shader: UsdShade.Shader, kind: str
) -> textures.ReaderSettings | None:
    """textures.ReaderSettings the files of ``shader`` need (its default's and, for an aging
    story, every time sample's: the one that needs other settings than the default's wins),
    or None if unknown."""
    found = []
    for _time, _value, files in file_samples(shader):
        if not files:
            continue
        info = facts.image(files[0])  # a <UDIM> path's tiles are written alike
        if isinstance(info, TextureError) or info.format not in _BIT_DEPTHS:
            continue
        found.append(textures.reader_settings(kind, _BIT_DEPTHS[info.format]))
    if not found:
        return None
    return next((expected for expected in found if expected != found[0]), found[0])


def _texture_shaders(facts: StageFacts):
    for _root, _story, _mesh, material in generated_materials(facts):
        for name, kind in _TEXTURE_KINDS.items():
            shader = UsdShade.Shader(
                facts.stage.GetPrimAtPath(material.GetPath().AppendChild(name))
            )
            if shader:
                yield shader, kind


def _check_color_space(facts: StageFacts):
    yield from _check_mtlx_color_space(facts)
    for shader, kind in _texture_shaders(facts):
        expected = _texture_expectations(facts, shader, kind)
        if expected is None:
            continue
        attr = shader.GetInput("sourceColorSpace")
        value = attr.Get() if attr else None
        if value != expected.source_color_space:
            yield (
                shader.GetPath(),
                f"inputs:sourceColorSpace = {value!r}: a {kind} texture stored like this file "
                f"must say {expected.source_color_space!r} (an unset value means 'auto', read "
                "differently by each renderer)",
            )


def _mtlx_images(facts: StageFacts):
    """(image shader, wiring, stored pixel type) of each MaterialX image node with a file
    (each pixel type its files have: an aging story's time samples too)."""
    for _root, _story, _mesh, material in generated_materials(facts):
        for wiring in contract.ALL_MTLX_WIRING.values():
            prim = facts.stage.GetPrimAtPath(material.GetPath().AppendChild(wiring.shader))
            shader = UsdShade.Shader(prim)
            pixel_types = {}
            for _time, _value, files in file_samples(shader):  # a <UDIM> path's tiles alike
                info = facts.image(files[0]) if files else None
                if info is not None and not isinstance(info, TextureError):
                    if info.format in _BIT_DEPTHS:
                        pixel_types.setdefault(info.format, None)
            for pixel_type in pixel_types:
                yield shader, wiring, pixel_type


def _check_mtlx_color_space(facts: StageFacts):
    for shader, wiring, pixel_type in _mtlx_images(facts):
        integer = pixel_type in ("uint8", "uint16")
        expected = wiring.color_space_png if integer else wiring.color_space_exr
        attr = shader.GetInput("file").GetAttr()
        value = attr.GetColorSpace() if attr.HasColorSpace() else ""
        if value != expected:
            yield (
                attr.GetPath(),
                f"colorSpace = {value!r}: the MaterialX image node of a file stored like this "
                f"must say {expected!r}" + ("" if expected else " (nothing: data)"),
            )


def _vector(shader: UsdShade.Shader, name: str, default):
    attr = shader.GetInput(name)
    value = attr.Get() if attr else None
    return tuple(round(float(v), 6) for v in value) if value is not None else default


def _check_normal_encoding(facts: StageFacts):
    for shader, kind in _texture_shaders(facts):
        if kind != "normal":
            continue
        expected = _texture_expectations(facts, shader, kind)
        if expected is None:
            continue
        for name, wanted in (("scale", expected.scale), ("bias", expected.bias)):
            value = _vector(shader, name, (1.0, 1.0, 1.0, 1.0) if name == "scale" else (0.0,) * 4)
            if value != tuple(wanted):
                yield (
                    shader.GetPath(),
                    f"inputs:{name} = {value}: this normal map's file needs {tuple(wanted)} to "
                    "decode tangent-space normals to [-1, 1]",
                )


# --------------------------------------------------------------------------------------------
# WearOutputUnreadable


def _check_output_unreadable(facts: StageFacts):
    """Every file WearOutputMissing finds (each shader's, each time sample's, each tile's)
    decoded whole (:func:`usdwear.files.image_check.decode_problem`): a truncated texture
    resolves but renders as garbage or not at all. Each file is decoded once per pass (both
    render contexts read it) per run, keyed by its real path, size and modification time."""
    decoded = facts.per_run("decoded", dict)
    names = [
        w.shader
        for table in (contract.ALL_WIRING, contract.ALL_MTLX_WIRING)
        for w in table.values()
    ]
    for _root, _story, _mesh, material in generated_materials(facts):
        for name in names:
            prim = facts.stage.GetPrimAtPath(material.GetPath().AppendChild(name))
            for time, value, files in file_samples(UsdShade.Shader(prim)):
                for file in files:
                    problem = _decode_once(decoded, file)
                    if problem:
                        yield (
                            prim.GetPath(),
                            f"inputs:file{_at(time)} = @{value.path}@: {file} does not "
                            f"decode ({problem}); run usdwear process --force again",
                        )


def _decode_once(decoded: dict, file: str) -> str | None:
    try:
        info = os.stat(file)
    except OSError as error:
        return error.strerror or "cannot be read"
    key = (os.path.realpath(file), info.st_size, info.st_mtime_ns)
    if key not in decoded:
        decoded[key] = image_check.decode_problem(file)
    return decoded[key]


#: in report order
RULES = [
    Rule(
        "WearOutputUnreadable",
        ERROR,
        "A texture file of a generated material (of either render context, any time sample "
        "or UDIM tile) exists but does not decode whole: truncated, empty or not an image "
        "(a full disk, a copy cut short). Every row is decoded once per validate pass.",
        _check_output_unreadable,
    ),
    Rule(
        "WearMaterialColorSpace",
        ERROR,
        "A generated UsdUVTexture's sourceColorSpace does not match its file: 8/16-bit "
        "base colour must be 'sRGB', data maps, normals and EXR colour 'raw'. Unset means "
        "'auto', which Storm and Blender read differently. Likewise the colorSpace of a "
        "MaterialX image node's file: 'srgb_texture' for 8/16-bit base colour, 'lin_rec709' "
        "for EXR, none for data.",
        _check_color_space,
    ),
    Rule(
        "WearNormalMapEncoding",
        ERROR,
        "A generated normal map's scale/bias does not decode its file: PNG and EXR normals "
        "alike store n * 0.5 + 0.5 and need scale (2, 2, 2, 1) and bias (-1, -1, -1, 0).",
        _check_normal_encoding,
    ),
]
