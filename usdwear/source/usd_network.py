"""A bound USD Material's surface network read into a :class:`~usdwear.source.graph.Network`.

Which surface is read, in order (``contexts``, default ``("mtlx", "")``):

1. ``outputs:mtlx:surface``: MaterialX shaders authored inline as USD prims
   (``info:id = "ND_standard_surface_surfaceshader"`` ...). A shader whose implementation is
   a source asset (``info:mtlx:sourceAsset = @look.mtlx@`` and
   ``info:mtlx:sourceAsset:subIdentifier = "M_name"``) is read from that document.
2. ``outputs:surface`` (the universal context): UsdPreviewSurface.
3. A Material that composes no shaders because it comes from a ``.mtlx`` reference (on the
   Material itself or an ancestor, e.g. ``def Scope "MaterialX" (references =
   @look.mtlx@</MaterialX>)`` and a binding to ``</MaterialX/Materials/M_name>``): the document
   is read with :mod:`usdwear.source.mtlx_document`. The material name is the last element of
   the bound path.

Connections are followed through node graphs and material interface inputs
(``GetValueProducingAttributes``); asset paths are resolved through Ar by USD itself
(``Sdf.AssetPath.resolvedPath``), the ``.mtlx`` reference paths by :func:`resolve_asset`
(a small helper of this package: the layer that authors the path anchors it).
"""

from __future__ import annotations

from pxr import Ar, Sdf, Usd, UsdShade

from usdwear.files.assets import exists
from usdwear.source.graph import Link, Network, Node, as_constant, canonical_id
from usdwear.source.mtlx_document import read_document

#: render contexts read, first found wins ("" is the universal one: UsdPreviewSurface)
DEFAULT_CONTEXTS = ("mtlx", "")
MTLX_EXTENSION = ".mtlx"


def resolve_asset(layer: Sdf.Layer, asset: str) -> str:
    """Absolute path of ``asset`` as authored in ``layer`` ('' if it does not resolve)."""
    if not asset:
        return ""
    anchored = layer.ComputeAbsolutePath(asset) if layer is not None else asset
    resolved = str(Ar.GetResolver().Resolve(anchored))
    return resolved if exists(resolved) else ""


def read_material_network(
    stage: Usd.Stage, material_path: Sdf.Path, *, contexts=DEFAULT_CONTEXTS
) -> Network:
    """The network of the material at ``material_path`` (which may not exist on the stage)."""
    prim = stage.GetPrimAtPath(material_path)
    material = UsdShade.Material(prim) if prim else UsdShade.Material()
    if material:
        for context in contexts:
            output = material.GetSurfaceOutput(context)
            if context and not (output and output.HasConnectedSource()):
                continue  # ComputeSurfaceSource would fall back to the universal context
            shader, _, _ = material.ComputeSurfaceSource(context)
            if not shader:
                continue
            network = Network(str(material_path), context, None)
            source_file, sub_identifier = _mtlx_source_asset(shader)
            if source_file is not None:
                if not source_file:
                    network.warnings.append(
                        f"<{shader.GetPath()}> info:mtlx:sourceAsset: the .mtlx file does not "
                        "resolve"
                    )
                    return network
                name = sub_identifier or material_path.name
                return read_document(source_file, name, str(material_path))
            network.surface = _Converter(network).node(shader.GetPrim())
            return network
    reference = _mtlx_reference(stage, material_path)
    if reference is not None:
        path, name = reference
        if not path:
            return Network(
                str(material_path),
                "mtlx-document",
                None,
                warnings=[f"<{material_path}> the referenced .mtlx document does not resolve"],
            )
        return read_document(path, name, str(material_path))
    why = "does not exist" if not prim else "has no surface shader in any context read"
    return Network(str(material_path), "", None, warnings=[f"<{material_path}> {why}"])


def _mtlx_source_asset(shader: UsdShade.Shader):
    """(resolved path or '', sub-identifier) of a shader implemented by a .mtlx source asset,
    or (None, None)."""
    if shader.GetImplementationSource() != UsdShade.Tokens.sourceAsset:
        return None, None
    attribute = shader.GetPrim().GetAttribute("info:mtlx:sourceAsset")
    asset = attribute.Get() if attribute else None
    if asset is None:
        return None, None
    resolved = asset.resolvedPath or ""
    if not resolved:
        for spec in attribute.GetPropertyStack(Usd.TimeCode.Default()):
            resolved = resolve_asset(spec.layer, asset.path)
            if resolved:
                break
    return resolved, shader.GetSourceAssetSubIdentifier("mtlx") or None


def _mtlx_reference(stage: Usd.Stage, material_path: Sdf.Path):
    """(document path or '', material name) if the material path sits at or under a prim that
    references a .mtlx document, else None."""
    path = material_path
    while path != Sdf.Path.absoluteRootPath and not path.isEmpty:
        prim = stage.GetPrimAtPath(path)
        if prim:
            for spec in prim.GetPrimStack():
                if not spec.HasInfo("references"):
                    continue
                for reference in spec.GetInfo("references").ApplyOperations([]):
                    if reference.assetPath.lower().endswith(MTLX_EXTENSION):
                        return resolve_asset(spec.layer, reference.assetPath), material_path.name
        path = path.GetParentPath()
    return None


class _Converter:
    """USD shader prims -> Nodes, each prim once."""

    def __init__(self, network: Network):
        self.network = network
        self.nodes: dict[str, Node] = {}

    def node(self, prim: Usd.Prim) -> Node:
        key = str(prim.GetPath())
        if key in self.nodes:
            return self.nodes[key]
        shader = UsdShade.Shader(prim)
        shader_id = canonical_id(str(shader.GetShaderId() or "")) if shader else ""
        node = Node(f"<{key}>", shader_id or f"{prim.GetTypeName() or 'typeless'} prim")
        self.nodes[key] = node
        if not shader:
            return node
        for shader_input in shader.GetInputs():
            self._input(node, shader_input)
        return node

    def _input(self, node: Node, shader_input: UsdShade.Input) -> None:
        name = shader_input.GetBaseName()
        space = shader_input.GetAttr().GetColorSpace()
        if space:
            node.colour_spaces[name] = str(space)
        own_value = as_constant(shader_input.Get())
        for attribute in shader_input.GetValueProducingAttributes():
            if UsdShade.Output.IsOutput(attribute):
                upstream = self.node(attribute.GetPrim())
                output = attribute.GetName().split(":", 1)[1]
                node.inputs[name] = Link(upstream, output, own_value)
                return
            value = as_constant(attribute.Get())
            if value is not None:
                node.inputs[name] = value
                interface_space = attribute.GetColorSpace()
                if interface_space and name not in node.colour_spaces:
                    node.colour_spaces[name] = str(interface_space)
                return
        if own_value is not None:
            node.inputs[name] = own_value
