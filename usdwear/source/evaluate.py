"""Evaluate a :class:`~usdwear.source.graph.Network` at a set of wear texels.

Values flowing through the network are ``(k, C)`` float64 arrays over the ``k`` texels being
evaluated (constants as ``(1, C)``, broadcast), or :class:`Coords` for texture coordinates:
the coordinate of each texel plus its derivatives over one wear texel step, which is what
makes texture lookups filtered (:func:`usdwear.source.filtering.sample`).

Supported nodes (anything else is a named warning, and the input it feeds falls back to the
constant authored on it, else the shader's documented default):

* UsdPreviewSurface family: ``UsdUVTexture`` (``file``, ``st``, ``wrapS``/``wrapT``
  repeat / clamp / mirror / black / useMetadata (read as black, as the spec says, with a warning
  when coordinates leave [0, 1]), ``scale``, ``bias``, ``fallback``, ``sourceColorSpace``,
  outputs ``r g b a rgb rgba``); ``UsdTransform2d`` (``in * scale``, rotated by ``rotation``
  degrees counter-clockwise, plus ``translation``); ``UsdPrimvarReader_float2`` (the texture's
  UV set) and ``UsdPrimvarReader_float/float3/float4/int/normal/point/vector`` (any primvar, any
  interpolation, e.g. ``displayColor``; a missing primvar gives ``fallback`` and a warning).
* MaterialX: ``ND_image_*``, ``ND_tiledimage_*`` (``uvtiling``, ``uvoffset``; address modes
  periodic / clamp / mirror / constant (outside [0, 1] reads ``default``)), ``ND_texcoord_*``,
  ``ND_geompropvalue_*``, ``ND_constant_*``, ``ND_multiply_*``, ``ND_add_*``,
  ``ND_subtract_*``, ``ND_mix_*`` (``bg·(1 − mix) + fg·mix``), ``ND_normalmap*`` (tangent
  space: ``2·in − 1``, x and y times ``scale``, normalised), ``ND_dot_*``,
  ``ND_extract_*``, ``ND_separate3_*``, ``ND_convert_*``.

A texture that cannot be read (missing file, unreadable image, unknown colour space) uses the
texture's own ``fallback`` (``UsdUVTexture``) or ``default`` (MaterialX images) when one is
authored, else the surface input falls back as for an unsupported node; either way a warning
names the shader and the file.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.errors import UsdwearError
from usdwear.source.filtering import sample
from usdwear.source.graph import AssetFile, Link, Node
from usdwear.source.images import TextureCache, colour_channels, known_colour_space
from usdwear.source.texels import MeshSamples

#: channel count of MaterialX value types (the node definition's suffix)
_TYPE_WIDTHS = {
    "float": 1,
    "integer": 1,
    "boolean": 1,
    "vector2": 2,
    "vector3": 3,
    "color3": 3,
    "vector4": 4,
    "color4": 4,
}
_USD_WRAPS = {"repeat": "repeat", "clamp": "clamp", "mirror": "mirror", "black": "black"}
_MTLX_WRAPS = {"periodic": "repeat", "clamp": "clamp", "mirror": "mirror", "constant": "clamp"}
_UDIM_MARKERS = ("<UDIM>", "<UVTILE>")


class NodeFailure(Exception):
    """A node cannot be evaluated; the message says why (the label is added by the caller)."""


@dataclass
class Coords:
    """Texture coordinates of ``k`` texels: ``st`` (k, 2) and their change ``dx``, ``dy``
    (k, 2) over one wear texel step along columns / rows."""

    st: np.ndarray
    dx: np.ndarray
    dy: np.ndarray

    def affine(self, linear: np.ndarray, offset: np.ndarray) -> Coords:
        """``st @ linear.T + offset``; derivatives by ``linear`` only."""

        def apply(values):  # (k, 2) x (2, 2): spelled out, numpy's matmul is slow for 2 x 2
            return values[:, :1] * linear[:, 0] + values[:, 1:] * linear[:, 1]

        return Coords(apply(self.st) + offset, apply(self.dx), apply(self.dy))


def _width(node_id: str) -> int:
    for suffix, width in _TYPE_WIDTHS.items():
        if node_id.endswith("_" + suffix):
            return width
    return 3


def fit(value, width: int) -> np.ndarray:
    """A constant or (k, c) array as (k, width): one channel is repeated, extra ones dropped,
    a missing alpha is 1."""
    if isinstance(value, Coords):
        value = value.st
    array = np.asarray(value, dtype=np.float64)
    array = array.reshape(1, -1) if array.ndim < 2 else array
    channels = array.shape[1]
    if channels == width:
        return array
    if channels == 1:
        return np.repeat(array, width, axis=1)
    if channels > width:
        return array[:, :width]
    pad = (
        np.ones((array.shape[0], width - channels))
        if width == 4 and channels == 3
        else (np.zeros((array.shape[0], width - channels)))
    )
    return np.concatenate([array, pad], axis=1)


class Evaluator:
    """Evaluates nodes at the texels ``rows`` (indices into ``samples``' texels)."""

    def __init__(self, samples: MeshSamples, rows: np.ndarray, textures: TextureCache, warnings):
        self.samples = samples
        self.rows = rows
        self.textures = textures
        self.warnings = warnings
        self._memo: dict = {}

    # ---------------------------------------------------------------------------- inputs
    def warn(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)

    def constant(self, node: Node, name: str, width: int | None = None):
        """The input's authored constant, else its documented default (None if neither)."""
        value = node.authored(name)
        if value is None:
            value = node.default(name)
        if width is None or value is None or isinstance(value, str | AssetFile):
            return value
        return fit(value, width)

    def value(self, node: Node, name: str, width: int, *, coords: bool = False):
        """Input ``name`` of ``node`` as (k or 1, width), or Coords when ``coords`` and linked to
        a coordinate. A failing connection falls back to :meth:`constant` with a warning."""
        entry = node.inputs.get(name)
        if isinstance(entry, Link):
            try:
                result = self.output(entry)
            except NodeFailure as failure:
                fallback = self.constant(node, name, width)
                if fallback is None:
                    fallback = np.zeros((1, width))
                shown = ", ".join(f"{v:.4g}" for v in fallback[0])
                self.warn(f"{node.label} input {name!r}: {failure}; using ({shown})")
                return fallback
            if isinstance(result, Coords):
                return result if coords else fit(result.st, width)
            return fit(result, width)
        fallback = self.constant(node, name, width)
        return np.zeros((1, width)) if fallback is None else fallback

    def text(self, node: Node, name: str) -> str:
        value = self.constant(node, name)
        return "" if value is None else str(value)

    # ---------------------------------------------------------------------------- nodes
    def output(self, link: Link):
        key = (id(link.node), link.output)
        if key not in self._memo:
            self._memo[key] = self._evaluate(link.node, link.output)
        return self._memo[key]

    def _evaluate(self, node: Node, output: str):
        node_id = node.node_id
        try:
            if node_id == "UsdUVTexture":
                return self._usd_texture(node, output)
            if node_id == "UsdTransform2d":
                return self._transform2d(node)
            if node_id == "UsdPrimvarReader_float2":
                return self._uv_set_coords(node, self.text(node, "varname"), "varname")
            if node_id.startswith("UsdPrimvarReader_"):
                return self._primvar(node, self.text(node, "varname"), node_id.rsplit("_", 1)[1])
            if node_id.startswith(("ND_image_", "ND_tiledimage_")):
                return self._mtlx_image(node)
            if node_id.startswith("ND_texcoord_"):
                index = int(float(self.constant(node, "index") or 0.0))
                return self._uv_set_coords(node, None if index == 0 else f"st{index}", "index")
            if node_id == "ND_geompropvalue_vector2":
                return self._uv_set_coords(node, self.text(node, "geomprop"), "geomprop")
            if node_id.startswith("ND_geompropvalue_"):
                width = _width(node_id)
                kind = {1: "float", 2: "float2", 3: "float3", 4: "float4"}[width]
                return self._primvar(node, self.text(node, "geomprop"), kind, "default")
            if node_id.startswith("ND_constant_"):
                return self.value(node, "value", _width(node_id))
            if node_id.startswith(("ND_multiply_", "ND_add_", "ND_subtract_")):
                return self._arithmetic(node)
            if node_id.startswith("ND_mix_"):
                parts = node_id.split("_")
                width = _TYPE_WIDTHS.get(parts[2], 3)
                fg, bg = self.value(node, "fg", width), self.value(node, "bg", width)
                mix = self.value(node, "mix", width if len(parts) > 3 else 1)
                return bg * (1.0 - mix) + fg * mix
            if node_id.startswith("ND_normalmap"):
                return self._normalmap(node)
            if node_id.startswith(("ND_dot_", "ND_convert_")):
                return self.value(node, "in", 4)
            if node_id.startswith("ND_extract_"):
                index = int(float(self.constant(node, "index") or 0.0))
                return self.value(node, "in", 4)[:, index : index + 1]
            if node_id.startswith("ND_separate3_"):
                values = self.value(node, "in", 3)
                index = {"outr": 0, "outg": 1, "outb": 2, "outx": 0, "outy": 1, "outz": 2}
                if output not in index:
                    raise NodeFailure(f"{node.label} output {output!r} is not read")
                return values[:, index[output] : index[output] + 1]
        except UsdwearError as error:  # unusable primvar, unreadable texture
            raise NodeFailure(f"{node.label} ({node_id}): {error}") from None
        raise NodeFailure(f"{node.label} node {node_id!r} is not supported")

    def _arithmetic(self, node: Node):
        node_id = node.node_id
        parts = node_id.split("_")
        width = _TYPE_WIDTHS.get(parts[2].removesuffix("FA"), 3)
        second_width = 1 if parts[2].endswith("FA") else width
        first = self.value(node, "in1", width, coords=width == 2)
        second = self.value(node, "in2", second_width)
        operation = parts[1]
        if isinstance(first, Coords):  # a texture coordinate tiled or offset
            if second.shape[0] != 1:
                raise NodeFailure(f"{node.label} ({node_id}): per-texel coordinate maths")
            factor = fit(second, 2)[0]
            if operation == "multiply":
                return first.affine(np.diag(factor), np.zeros(2))
            sign = 1.0 if operation == "add" else -1.0
            return first.affine(np.eye(2), sign * factor)
        if operation == "multiply":
            return first * second
        return first + second if operation == "add" else first - second

    def _normalmap(self, node: Node) -> np.ndarray:
        encoded = self.value(node, "in", 3)
        scale = self.value(node, "scale", 2 if node.node_id.endswith("_vector2") else 1)
        normal = 2.0 * encoded - 1.0
        normal[:, :2] = normal[:, :2] * fit(scale, 2)
        return normalise(normal)

    # ------------------------------------------------------------------ coordinates, primvars
    def _uv_set_coords(self, node: Node, name: str | None, input_name: str) -> Coords:
        samples, rows = self.samples, self.rows
        name = name or samples.default_uv_set()
        corners = samples.corner_values(name, 2) if name else None
        if corners is None:
            fallback = self.constant(node, "fallback", 2)
            if fallback is None:
                fallback = self.constant(node, "default", 2)
            fallback = np.zeros((1, 2)) if fallback is None else fallback
            self.warn(
                f"{node.label} {input_name} {name!r}: primvar not found on "
                f"<{samples.geometry.prim_path}>; using its fallback ({fallback[0, 0]:.4g}, "
                f"{fallback[0, 1]:.4g})"
            )
            zeros = np.zeros((len(rows), 2))
            return Coords(np.repeat(fallback, len(rows), axis=0), zeros, zeros)
        st = samples.interpolate(corners, rows)
        jacobian = samples.uv_jacobian(name)[samples.triangle[rows]]
        step = 1.0 / samples.resolution
        # one column right: wear u + 1/N; one row down: wear v - 1/N
        return Coords(st, jacobian[:, :, 0] * step, -jacobian[:, :, 1] * step)

    def _primvar(self, node: Node, name: str, kind: str, fallback_input: str = "fallback"):
        width = {"float": 1, "int": 1, "float2": 2, "float4": 4}.get(kind, 3)
        corners = self.samples.corner_values(name, None if width == 1 else width) if name else None
        if corners is None:
            fallback = self.constant(node, fallback_input, width)
            fallback = np.zeros((1, width)) if fallback is None else fallback
            shown = ", ".join(f"{v:.4g}" for v in fallback[0])
            self.warn(
                f"{node.label} varname {name!r}: primvar not found on "
                f"<{self.samples.geometry.prim_path}>; using its fallback ({shown})"
            )
            return fallback
        values = self.samples.interpolate(corners, self.rows)
        return values.reshape(len(self.rows), -1)

    def _transform2d(self, node: Node) -> Coords:
        coords = self.value(node, "in", 2, coords=True)
        if not isinstance(coords, Coords):
            zeros = np.zeros((len(self.rows), 2))
            coords = Coords(np.broadcast_to(coords, (len(self.rows), 2)).copy(), zeros, zeros)
        scale = self.constant(node, "scale", 2)[0]
        angle = np.radians(float(self.constant(node, "rotation", 1)[0, 0]))
        translation = self.constant(node, "translation", 2)[0]
        rotation = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        return coords.affine(rotation @ np.diag(scale), translation)

    def _coords_input(self, node: Node, name: str) -> Coords:
        if not isinstance(node.inputs.get(name), Link):
            # unconnected: the mesh's default UV set (MaterialX's texcoord 0, and what a
            # UsdUVTexture without st would need to show anything at all)
            if node.node_id == "UsdUVTexture":
                self.warn(f"{node.label} input 'st' is not connected; reading the mesh's st")
            return self._uv_set_coords(node, None, name)
        coords = self.value(node, name, 2, coords=True)
        if isinstance(coords, Coords):
            return coords
        zeros = np.zeros((len(self.rows), 2))
        return Coords(np.broadcast_to(coords, (len(self.rows), 2)).copy(), zeros, zeros)

    # ---------------------------------------------------------------------------- textures
    def _file(self, node: Node) -> str:
        asset = self.constant(node, "file")
        authored = asset.authored if isinstance(asset, AssetFile) else str(asset or "")
        if not authored:
            raise NodeFailure(f"{node.label} input 'file' is empty")
        if any(marker in authored for marker in _UDIM_MARKERS):
            raise NodeFailure(f"{node.label} file {authored!r}: UDIM textures are not supported")
        if not isinstance(asset, AssetFile) or not asset.resolved:
            raise NodeFailure(f"{node.label} file {authored!r} does not resolve (missing file)")
        return asset.resolved

    def _lookup(self, node: Node, coords: Coords, wrap, colour_space: str) -> np.ndarray:
        path = self._file(node)
        try:
            texture = self.textures.get(path, colour_space)
        except UsdwearError as error:
            raise NodeFailure(f"{node.label} file {path!r}: {error}") from None
        return sample(texture, coords.st, coords.dx, coords.dy, wrap=wrap).astype(np.float64)

    def _usd_texture(self, node: Node, output: str):
        channels = {"r": [0], "g": [1], "b": [2], "a": [3], "rgb": [0, 1, 2], "rgba": [0, 1, 2, 3]}
        if output not in channels:
            raise NodeFailure(f"{node.label} output {output!r} is not a UsdUVTexture output")
        key = (id(node), None)  # one lookup serves every output of the texture
        if key not in self._memo:
            self._memo[key] = self._usd_texture_rgba(node)
        return self._memo[key][:, channels[output]]

    def _usd_texture_rgba(self, node: Node) -> np.ndarray:
        coords = self._coords_input(node, "st")
        wraps = []
        for axis, name in enumerate(("wrapS", "wrapT")):
            mode = self.text(node, name)
            if mode not in _USD_WRAPS:
                outside = np.any((coords.st[:, axis] < 0.0) | (coords.st[:, axis] > 1.0))
                if outside:
                    self.warn(f"{node.label} {name} = {mode!r}: read as 'black' (UsdUVTexture)")
            wraps.append(_USD_WRAPS.get(mode, "black"))
        space = self.text(node, "sourceColorSpace") or "auto"
        if space == "auto" and node.colour_spaces.get("file"):
            space = node.colour_spaces["file"]
        if space not in ("raw", "sRGB", "auto") and not known_colour_space(space):
            self.warn(f"{node.label} sourceColorSpace {space!r} is unknown; read as 'auto'")
            space = "auto"
        try:
            stored = self._lookup(node, coords, tuple(wraps), space)
        except NodeFailure as failure:
            if node.authored("fallback") is None:
                raise
            fallback = fit(node.authored("fallback"), 4)
            shown = ", ".join(f"{v:.4g}" for v in fallback[0])
            self.warn(f"{failure}; using its fallback ({shown})")
            rgba = fallback
        else:
            rgba = _rgba(stored)
            rgba = rgba * self.constant(node, "scale", 4) + self.constant(node, "bias", 4)
        return rgba

    def _mtlx_image(self, node: Node) -> np.ndarray:
        width = _width(node.node_id)
        coords = self._coords_input(node, "texcoord")
        if node.node_id.startswith("ND_tiledimage_"):
            tiling = self.constant(node, "uvtiling", 2)[0]
            offset = self.constant(node, "uvoffset", 2)[0]
            coords = coords.affine(np.diag(tiling), -offset)
        modes = [self.text(node, name) or "periodic" for name in ("uaddressmode", "vaddressmode")]
        if node.node_id.startswith("ND_tiledimage_"):
            modes = ["periodic", "periodic"]
        wrap = tuple(_MTLX_WRAPS.get(mode, "repeat") for mode in modes)
        space = node.colour_spaces.get("file", "") if width >= 3 and "color" in node.node_id else ""
        if space and not known_colour_space(space):
            self.warn(f"{node.label} colorspace {space!r} is unknown to OpenColorIO; read as raw")
            space = ""
        try:
            stored = self._lookup(node, coords, wrap, space or "raw")
        except NodeFailure as failure:
            default = node.authored("default")
            if default is None:
                raise
            self.warn(f"{failure}; using its default")
            return fit(default, width)
        values = fit(stored if stored.shape[1] != 2 else stored[:, :1], width)
        outside = np.zeros(len(values), dtype=bool)
        for axis, mode in enumerate(modes):
            if mode == "constant":
                outside |= (coords.st[:, axis] < 0.0) | (coords.st[:, axis] > 1.0)
        if outside.any():
            values = np.where(outside[:, None], self.constant(node, "default", width), values)
        return values


def _rgba(stored: np.ndarray) -> np.ndarray:
    """(k, C) texture values as (k, 4) RGBA the way UsdUVTexture defines it: grey fills
    r, g and b; a missing alpha is 1."""
    channels = stored.shape[1]
    colour = colour_channels(channels)
    rgb = np.repeat(stored[:, :1], 3, axis=1) if colour == 1 else stored[:, :3]
    has_alpha = channels in (2, 4)
    alpha = stored[:, -1:] if has_alpha else np.ones((stored.shape[0], 1))
    return np.concatenate([rgb, alpha], axis=1)


def normalise(normal: np.ndarray) -> np.ndarray:
    """Unit vectors; zero or non-finite ones become (0, 0, 1)."""
    normal = np.where(np.isfinite(normal), normal, 0.0)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    flat = length[:, 0] <= 1e-12
    result = normal / np.where(length > 1e-12, length, 1.0)
    result[flat] = (0.0, 0.0, 1.0)
    return result
