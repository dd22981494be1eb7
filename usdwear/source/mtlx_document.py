"""MaterialX documents (``.mtlx``) read with the ``materialx`` package into a :class:`Network`.

usd-core ships no ``usdMtlx`` file-format plugin, so a stage that references a ``.mtlx``
document (``references = @./look.mtlx@</MaterialX>`` with a binding to
``</MaterialX/Materials/M_knight>``, the layout usdMtlx gives documents) or names one on a
shader (``info:mtlx:sourceAsset``) composes nothing there. This module reads the document
itself: it finds the ``surfacematerial`` node by name, follows its ``surfaceshader`` input and
turns every upstream node (through node graphs and their interface inputs) into
:class:`~usdwear.source.graph.Node` s whose identifiers are the MaterialX node definitions
(``ND_standard_surface_surfaceshader``, ``ND_image_color3``, ...).

File inputs are resolved as MaterialX does: ``fileprefix`` (inherited from enclosing elements)
is prepended, and a relative result is taken relative to the document's folder. Their colour
space is the input's active ``colorspace`` (inherited from the node, graph or document).
"""

from __future__ import annotations

import os

import MaterialX as mx

from usdwear.files.assets import beside, exists, outer_file, read_asset
from usdwear.source import memo
from usdwear.source.graph import AssetFile, Link, Network, Node, as_constant, mtlx_library


def read_document(path: str, material_name: str, material_path: str) -> Network:
    """The network of ``material_name`` in the document at ``path`` (absolute).

    ``material_path`` is the USD path the stage binds (for messages). An unreadable document
    or a material that is not in it gives a Network without surface and a warning; a document
    with a single material is used whatever its name (with a warning if the name differs).
    """
    network = Network(material_path, "mtlx-document", None, documents=[path])
    label = f"<{material_path}> ({os.path.basename(path)}"
    identity = memo.file_identity(path) if outer_file(path) == path else None
    try:
        if identity is None:
            document = _parsed(path)
        else:  # parsed once in a run that reads it many times (usdwear.source.memo)
            document = memo.remember(("mtlx document", identity), lambda: _parsed(path))
    except Exception as error:  # noqa: BLE001 - MaterialX raises its own exception types
        network.warnings.append(f"{label}): cannot read the MaterialX document ({error})")
        return network
    materials = [m for m in document.getMaterialNodes() if not m.hasSourceUri()]
    chosen = next((m for m in materials if m.getName() == material_name), None)
    if chosen is None and len(materials) == 1:
        chosen = materials[0]
        network.warnings.append(
            f"{label}): no material {material_name!r}; using its only material {chosen.getName()!r}"
        )
    if chosen is None:
        names = ", ".join(sorted(m.getName() for m in materials)) or "none"
        network.warnings.append(
            f"{label}): no material {material_name!r} in the document (it has {names})"
        )
        return network
    shader_input = chosen.getInput("surfaceshader")
    shader = shader_input.getConnectedNode() if shader_input is not None else None
    if shader is None:
        network.warnings.append(f"{label} {chosen.getNamePath()}): no surfaceshader connected")
        return network
    converter = _Converter(path, label)
    network.surface = converter.node(shader)
    return network


def _parsed(path: str) -> mx.Document:
    """The document at ``path`` with the standard libraries imported (MaterialX raises what
    it cannot read)."""
    document = mx.createDocument()
    if outer_file(path) == path:  # a plain file: includes are found beside it
        mx.readFromXmlFile(document, path, mx.FileSearchPath(os.path.dirname(path)))
    else:  # inside a package or behind a resolver: its bytes through Ar (no xi:include)
        mx.readFromXmlString(document, read_asset(path).data.decode("utf-8"))
    document.importLibrary(mtlx_library())
    return document


class _Converter:
    def __init__(self, document: str, label: str):
        self.document = document  # resolved path: relative file inputs are beside it
        self.label = label
        self.nodes: dict[str, Node] = {}

    def node(self, element: mx.Node) -> Node:
        key = element.getNamePath()
        if key in self.nodes:
            return self.nodes[key]
        nodedef = element.getNodeDef()
        node_id = (
            nodedef.getName()
            if nodedef is not None
            else (f"{element.getCategory()}({element.getType()})")
        )
        node = Node(f"{self.label} node {key})", node_id)
        self.nodes[key] = node
        for entry in element.getInputs():
            self._input(node, element, entry)
        return node

    def _input(self, node: Node, element: mx.Node, entry: mx.Input) -> None:
        name = entry.getName()
        source = entry
        interface = entry.getInterfaceInput() if entry.hasInterfaceName() else None
        if interface is not None:
            source = interface
        upstream, output = self._upstream(source)
        value = self._value(source)
        if upstream is not None:
            node.inputs[name] = Link(self.node(upstream), output, value)
        elif value is not None:
            node.inputs[name] = value
        if source.getType() == "filename" or entry.getType() == "filename":
            space = source.getActiveColorSpace() or entry.getActiveColorSpace()
            if space:
                node.colour_spaces[name] = space

    def _upstream(self, entry: mx.Input):
        """(node, output name) an input is connected to, through node-graph outputs."""
        if entry.hasNodeGraphString():
            graph = entry.getDocument().getNodeGraph(entry.getNodeGraphString())
            if graph is None:
                return None, ""
            outputs = graph.getOutputs()
            output = (
                graph.getOutput(entry.getOutputString())
                if entry.hasOutputString()
                else (outputs[0] if outputs else None)
            )
            if output is None:
                return None, ""
            upstream = output.getConnectedNode()
            return upstream, output.getOutputString() or "out"
        if entry.getNodeName():
            upstream = entry.getConnectedNode()
            return upstream, entry.getOutputString() or "out"
        return None, ""

    def _value(self, entry: mx.Input):
        if not entry.hasValueString():
            return None
        if entry.getType() == "filename":
            authored = entry.getValueString()
            resolved = entry.getResolvedValueString()
            if resolved:
                resolved = beside(self.document, resolved)
            return AssetFile(authored, resolved if exists(resolved) else "")
        return as_constant(entry.getValue())
