"""The one shading-network form both USD shaders and MaterialX documents are read into.

A :class:`Node` is a shader with an identifier (``UsdUVTexture``, ``ND_image_color3``, ...), a
label naming where it came from (``</Asset/Looks/Wood/Diffuse>``, or a ``.mtlx`` file and the
node's name path in it), and inputs that are constants or :class:`Link` s to another node's
output. File inputs hold an :class:`AssetFile` (the authored path and what it resolved to) and
carry their colour space, if any, in ``colour_spaces``.

Defaults come from the shaders' own definitions, never from a copy here: ``Sdr`` (the
``usdShaders`` plugin of usd-core) for the UsdPreviewSurface family, the MaterialX standard
library (shipped with the ``materialx`` package) for ``ND_*`` nodes.

MaterialX documents name UsdPreviewSurface nodes with their own node definitions
(``ND_UsdUVTexture``, ``ND_UsdPrimvarReader_vector2``, ...): :func:`canonical_id` maps them to
the USD identifiers so that one evaluator serves both.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import MaterialX as mx
import numpy as np
from pxr import Sdf, Sdr

#: MaterialX node definitions of the UsdPreviewSurface family -> the USD shader identifiers
_MTLX_PREVIEW_IDS = {
    "ND_UsdPreviewSurface_surfaceshader": "UsdPreviewSurface",
    "ND_UsdUVTexture": "UsdUVTexture",
    "ND_UsdUVTexture_23": "UsdUVTexture",
    "ND_UsdTransform2d": "UsdTransform2d",
    "ND_UsdPrimvarReader_vector2": "UsdPrimvarReader_float2",
    "ND_UsdPrimvarReader_float": "UsdPrimvarReader_float",
    "ND_UsdPrimvarReader_vector3": "UsdPrimvarReader_float3",
    "ND_UsdPrimvarReader_color3": "UsdPrimvarReader_float3",
    "ND_UsdPrimvarReader_vector4": "UsdPrimvarReader_float4",
    "ND_UsdPrimvarReader_integer": "UsdPrimvarReader_int",
}


def canonical_id(shader_id: str) -> str:
    return _MTLX_PREVIEW_IDS.get(shader_id, shader_id)


@dataclass(frozen=True)
class AssetFile:
    """A file input: ``authored`` as written, ``resolved`` an absolute path or '' if it did
    not resolve."""

    authored: str
    resolved: str


@dataclass(eq=False)
class Link:
    """A connection to ``node``'s output ``output``; ``value`` is the constant authored on the
    connected input itself (used when the connection cannot be evaluated), if any."""

    node: Node
    output: str
    value: object = None


@dataclass(eq=False)
class Node:
    label: str
    node_id: str
    inputs: dict = field(default_factory=dict)
    colour_spaces: dict = field(default_factory=dict)

    def authored(self, name: str):
        """The constant authored on input ``name`` (the value beside a link too), or None."""
        value = self.inputs.get(name)
        return value.value if isinstance(value, Link) else value

    def default(self, name: str):
        return default_value(self.node_id, name)


@dataclass(eq=False)
class Network:
    """The surface shader of one material and what was read to get it.

    Attributes
    ----------
    material_path : str
        The bound Material prim (it may not exist on the stage: a ``.mtlx`` reference).
    context : str
        ``"mtlx"``, ``""`` (universal: UsdPreviewSurface) or ``"mtlx-document"``.
    surface : Node or None
        None when nothing readable was found (then ``warnings`` says why).
    documents : list of str
        ``.mtlx`` files read (absolute paths), for the inputs digest.
    warnings : list of str
    """

    material_path: str
    context: str
    surface: Node | None
    documents: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def as_constant(value):
    """A USD or MaterialX value as a float64 array (vectors/colours), float, or str."""
    if value is None:
        return None
    if isinstance(value, Sdf.AssetPath):
        return AssetFile(value.path, value.resolvedPath)
    if isinstance(value, bool | int | float | np.floating | np.integer):
        return float(value)
    if isinstance(value, str):
        return value
    if hasattr(value, "asTuple"):  # MaterialX Color3 / Vector2 / ...
        return np.array(value.asTuple(), dtype=np.float64)
    try:
        return np.array(list(value), dtype=np.float64)
    except (TypeError, ValueError):
        return str(value)


@functools.cache
def mtlx_library() -> mx.Document:
    """The MaterialX standard data libraries (node definitions with their defaults)."""
    library = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), library)
    return library


@functools.cache
def default_value(node_id: str, name: str):
    """The documented default of input ``name`` of shader ``node_id``, or None if unknown."""
    if node_id.startswith("ND_"):
        nodedef = mtlx_library().getNodeDef(node_id)
        if nodedef is None:
            return None
        entry = nodedef.getActiveInput(name)
        if entry is None or not entry.hasValueString():
            return None
        return as_constant(entry.getValue())
    shader = Sdr.Registry().GetShaderNodeByIdentifier(node_id)
    if shader is None:
        return None
    entry = shader.GetShaderInput(name)
    return None if entry is None else as_constant(entry.GetDefaultValue())


def walk(node: Node):
    """Every node reachable from ``node`` (itself first), each once, in a stable order."""
    seen: dict[int, Node] = {}
    stack = [node]
    while stack:
        current = stack.pop()
        if id(current) in seen:
            continue
        seen[id(current)] = current
        for name in sorted(current.inputs, reverse=True):
            value = current.inputs[name]
            if isinstance(value, Link):
                stack.append(value.node)
    return list(seen.values())
