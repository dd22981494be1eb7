"""Which material each face reads, the look at every wear texel, and the inputs digest.

Bindings are resolved as USD composes them: ``UsdShade.MaterialBindingAPI.ComputeBoundMaterial``
for ``purpose`` (``full`` falls back to ``allPurpose`` by itself) on the mesh, and on each
GeomSubset of family ``materialBind`` (whose faces then read the subset's material; a subset
without its own binding inherits the mesh's). A binding whose target does not exist on the
stage (a ``.mtlx`` reference usd-core cannot compose) is still followed by its path.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdShade

from usdwear.arrays.baked import BakedMaps
from usdwear.arrays.mesh import MeshGeometry
from usdwear.errors import UsdwearError
from usdwear.files.assets import asset_digest
from usdwear.source.evaluate import Evaluator
from usdwear.source.graph import AssetFile, Link, Network, walk
from usdwear.source.images import TextureCache
from usdwear.source.look import SourceLook
from usdwear.source.surfaces import not_opaque, preview_defaults, surface_channels
from usdwear.source.texels import FALLBACK_UV_SETS, MeshSamples
from usdwear.source.usd_network import DEFAULT_CONTEXTS, read_material_network

#: shader inputs that name primvars (their values enter the digest)
_PRIMVAR_INPUTS = ("varname", "geomprop")


def _bound_path(prim: Usd.Prim, purpose: str, ignore: str | None = None) -> Sdf.Path | None:
    """The material ``prim`` binds for ``purpose``; ``ignore``: a prim path whose materials
    do not count (usdwear's own wear materials, once an overlay binds them): then only direct
    bindings to other materials are followed."""
    skip = Sdf.Path(ignore) if ignore else None
    material, _ = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(purpose)
    if material and not (skip and material.GetPath().HasPrefix(skip)):
        return material.GetPath()
    # a target usd-core cannot compose (a .mtlx reference): follow the direct binding's path
    current = prim
    while current and not current.IsPseudoRoot():
        binding = UsdShade.MaterialBindingAPI(current)
        for which in dict.fromkeys((purpose, UsdShade.Tokens.allPurpose)):
            path = binding.GetDirectBinding(which).GetMaterialPath()
            if not path.isEmpty and not (skip and path.HasPrefix(skip)):
                return path
        current = current.GetParent()
    return None


def face_materials(
    prim: Usd.Prim, *, purpose: str = "full", ignore: str | None = None
) -> tuple[np.ndarray, list[str]]:
    """The material of every face of the mesh ``prim`` (``ignore``: as for
    :func:`read_source_look`).

    Returns
    -------
    face_material : (f,) int64
        Index into ``paths`` per face (``faceVertexCounts`` order), -1 where none is bound.
    paths : list of str
        Material paths, the mesh's own binding first (when faces use it), then subsets'.
    """
    counts = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get() or []
    face_material = np.full(len(counts), -1, dtype=np.int64)
    paths: list[str] = []

    def index(path):
        if path is None:
            return -1
        if str(path) not in paths:
            paths.append(str(path))
        return paths.index(str(path))

    assigned = np.zeros(len(counts), dtype=bool)
    subsets = UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()
    subset_indices = []
    for subset in subsets:
        faces = np.asarray(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        faces = faces[(faces >= 0) & (faces < len(counts))]
        subset_indices.append((subset, faces[~assigned[faces]]))
        assigned[faces] = True
    if (~assigned).any():
        face_material[~assigned] = index(_bound_path(prim, purpose, ignore))
    for subset, faces in subset_indices:
        face_material[faces] = index(_bound_path(subset.GetPrim(), purpose, ignore))
    return face_material, paths


def _face_materials(prim, purpose: str, material: str | None, ignore: str | None = None):
    """:func:`face_materials`, or every face reading ``material`` when one is named."""
    if material is None:
        return face_materials(prim, purpose=purpose, ignore=ignore)
    counts = UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Get() or []
    return np.zeros(len(counts), dtype=np.int64), [str(material)]


def read_source_look(
    mesh_prim: Usd.Prim,
    geometry: MeshGeometry,
    maps: BakedMaps,
    *,
    purpose: str = "full",
    contexts: tuple[str, ...] = DEFAULT_CONTEXTS,
    material: str | None = None,
    ignore: str | None = None,
) -> SourceLook:
    """The mesh's bound material(s), read into its wear UV space at the wear resolution.

    Parameters
    ----------
    mesh_prim : Usd.Prim
        The Mesh prim ``geometry`` was extracted from (its stage resolves the materials).
    geometry : MeshGeometry
        From :func:`usdwear.usd.geometry.extract_mesh` (``uvs`` = the wear UV set).
    maps : BakedMaps
        The mesh's wear bake (``triangle``, ``barycentric`` per texel, ``resolution`` N).
    purpose : str
        Material purpose: ``full`` (final render; falls back to ``allPurpose``), ``preview``
        or ``allPurpose`` (``""``).
    contexts : tuple of str
        Render contexts read, first found wins (``"mtlx"``, then ``""``: UsdPreviewSurface).
    material : str, optional
        A Material prim path every face reads instead of its binding (``wear:finish:material``).
    ignore : str, optional
        A prim path whose materials are not the asset's (usdwear's wear materials scope: on a
        stage with the overlay they are bound); bindings to them are passed over.

    Returns
    -------
    SourceLook
    """
    size = int(maps.resolution)
    samples = MeshSamples(mesh_prim, geometry, maps)
    face_material, paths = _face_materials(mesh_prim, purpose, material, ignore)
    texel_material = np.full(size * size, -1, dtype=np.int16)
    faces = samples.face
    inside = faces < face_material.size
    texel_material[samples.texels[inside]] = face_material[faces[inside]]

    defaults = preview_defaults()
    flat = {
        name: np.broadcast_to(value, (size * size, value.shape[1])).astype(np.float32)
        for name, value in defaults.items()
        if value is not None
    }
    normal = occlusion = None
    warnings: list[str] = []
    textures = TextureCache()
    networks: dict[str, Network] = {}
    if (texel_material[samples.texels] < 0).any():
        warnings.append(
            f"<{geometry.prim_path}> some faces bind no material; using UsdPreviewSurface "
            "defaults there"
        )
    for index, path in enumerate(paths):
        in_material = texel_material[samples.texels] == index
        rows = np.nonzero(in_material)[0]
        if rows.size == 0:
            continue
        network = read_material_network(mesh_prim.GetStage(), Sdf.Path(path), contexts=contexts)
        networks[path] = network
        for message in network.warnings:
            unread = network.surface is None
            warnings.append(f"{message}; using UsdPreviewSurface defaults" if unread else message)
        evaluator = Evaluator(samples, rows, textures, warnings)
        channels = surface_channels(evaluator, network.surface)
        targets = samples.texels[rows]
        for name in ("base_color", "roughness", "metallic", "opacity"):
            flat[name][targets] = channels[name]
        if channels["normal"] is not None:
            if normal is None:
                normal = np.tile(np.float32([0.0, 0.0, 1.0]), (size * size, 1))
            normal[targets] = channels["normal"]
        if channels["occlusion"] is not None:
            if occlusion is None:
                occlusion = np.ones((size * size, 1), dtype=np.float32)
            occlusion[targets] = channels["occlusion"]

    files = dict(textures.digests)
    for network in networks.values():
        for document in network.documents:
            files.setdefault(document, _digest(document))
    return SourceLook(
        base_color=flat["base_color"].reshape(size, size, 3),
        roughness=flat["roughness"].reshape(size, size),
        metallic=flat["metallic"].reshape(size, size),
        normal=None if normal is None else normal.reshape(size, size, 3),
        occlusion=None if occlusion is None else occlusion.reshape(size, size),
        opacity=flat["opacity"].reshape(size, size),
        material=texel_material.reshape(size, size),
        materials=list(paths),
        warnings=list(dict.fromkeys(warnings)),
        files=files,
    )


def source_inputs_digest(
    mesh_prim: Usd.Prim,
    *,
    purpose: str = "full",
    contexts: tuple[str, ...] = DEFAULT_CONTEXTS,
    material: str | None = None,
    ignore: str | None = None,
) -> str:
    """sha256 hex of everything :func:`read_source_look` reads besides the geometry and bake
    (:func:`source_inputs`' digest)."""
    digest, _ = source_inputs(
        mesh_prim, purpose=purpose, contexts=contexts, material=material, ignore=ignore
    )
    return digest


def source_inputs(
    mesh_prim: Usd.Prim,
    *,
    purpose: str = "full",
    contexts: tuple[str, ...] = DEFAULT_CONTEXTS,
    material: str | None = None,
    ignore: str | None = None,
) -> tuple[str, bool]:
    """``(digest, translucent)``: the sha256 hex of everything :func:`read_source_look` reads
    besides the geometry and bake, and whether a material it reads is not opaque (its
    surface's opacity input is connected, or a constant below 1).

    Covers: which material each face binds; each network's nodes (identifier, every authored
    input value, connections, colour spaces); the sha256 of every texture and ``.mtlx`` file
    it names (a missing file enters as missing, so adding it changes the digest); and the
    values and interpolation of every primvar a reader names (``displayColor``, UV sets).
    Moving a file without changing its bytes changes nothing but its path. ``material`` and
    ``ignore``: as for :func:`read_source_look`.
    """
    face_material, paths = _face_materials(mesh_prim, purpose, material, ignore)
    record: dict = {
        "purpose": purpose,
        "contexts": list(contexts),
        "faces": hashlib.sha256(face_material.tobytes()).hexdigest(),
        "materials": [],
    }
    primvar_names: set[str] = set()
    stage = mesh_prim.GetStage()
    translucent = False
    for path in paths:
        network = read_material_network(stage, Sdf.Path(path), contexts=contexts)
        entry = {
            "path": path,
            "context": network.context,
            "documents": {d: _digest(d) for d in network.documents},
            "warnings": network.warnings,
            "nodes": [],
        }
        translucent = translucent or not_opaque(network.surface)
        for node in walk(network.surface) if network.surface else []:
            inputs = {}
            for name in sorted(node.inputs):
                value = node.inputs[name]
                inputs[name] = _describe(value)
                if name in _PRIMVAR_INPUTS and isinstance(value, str):
                    primvar_names.add(value)
            spaces = dict(sorted(node.colour_spaces.items()))
            entry["nodes"].append([node.label, node.node_id, inputs, spaces])
        record["materials"].append(entry)
    primvars = UsdGeom.PrimvarsAPI(mesh_prim)
    record["primvars"] = {
        name: _primvar_digest(primvars, name) for name in sorted(primvar_names | {"st"})
    }
    text = json.dumps(record, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest(), translucent


def texture_uv_sets(
    mesh_prim: Usd.Prim,
    *,
    purpose: str = "full",
    contexts: tuple[str, ...] = DEFAULT_CONTEXTS,
    material: str | None = None,
    ignore: str | None = None,
    wear_uv_set: str = "st",
) -> dict[str, list[str]]:
    """``{material path: UV sets its networks read}``: the primvars of every
    ``UsdPrimvarReader_float2`` (``varname``), ``ND_geompropvalue_vector2`` (``geomprop``) and
    ``ND_texcoord_*`` (``st<index>``; index 0 and a texture whose coordinates are not
    connected read the mesh's default set, as the read does: the first of
    :data:`~usdwear.source.texels.FALLBACK_UV_SETS` it has, else ``wear_uv_set``), sorted; a
    set the mesh does not have is still named (the read warns about it)."""
    _, paths = _face_materials(mesh_prim, purpose, material, ignore)
    primvars = UsdGeom.PrimvarsAPI(mesh_prim)
    default = next((n for n in FALLBACK_UV_SETS if primvars.HasPrimvar(n)), wear_uv_set)
    found: dict[str, list[str]] = {}
    for path in paths:
        network = read_material_network(mesh_prim.GetStage(), Sdf.Path(path), contexts=contexts)
        names = set()
        for node in walk(network.surface) if network.surface else []:
            if node.node_id == "UsdPrimvarReader_float2":
                names.add(str(node.authored("varname") or ""))
            elif node.node_id == "ND_geompropvalue_vector2":
                names.add(str(node.authored("geomprop") or ""))
            elif node.node_id.startswith("ND_texcoord_"):
                index = int(float(np.asarray(node.authored("index") or 0.0).reshape(-1)[0]))
                names.add(default if index == 0 else f"st{index}")
            elif node.node_id == "UsdUVTexture" and not isinstance(node.inputs.get("st"), Link):
                names.add(default)
            elif node.node_id.startswith(("ND_image_", "ND_tiledimage_")) and not isinstance(
                node.inputs.get("texcoord"), Link
            ):
                names.add(default)
        found[path] = sorted(n for n in names if n)
    return found


def _digest(resolved: str) -> str:
    """sha256 of the asset's bytes read through Ar; ``unreadable`` when it cannot be read (the
    read names why)."""
    try:
        return asset_digest(resolved)
    except UsdwearError:
        return "unreadable"


def _describe(value):
    if isinstance(value, Link):
        return ["link", value.node.label, value.output, _describe(value.value)]
    if isinstance(value, AssetFile):
        digest = _digest(value.resolved) if value.resolved else "missing"
        return ["file", value.authored, digest]
    if isinstance(value, np.ndarray):
        return ["array", value.tolist()]
    return value if value is None or isinstance(value, str | float) else repr(value)


def _primvar_digest(primvars: UsdGeom.PrimvarsAPI, name: str):
    if not UsdGeom.Primvar.IsValidPrimvarName("primvars:" + name):
        return None
    primvar = primvars.FindPrimvarWithInheritance(name)
    if not primvar or not primvar.HasValue():
        return None
    values = np.asarray(primvar.ComputeFlattened(), dtype=np.float64)
    return [primvar.GetInterpolation(), hashlib.sha256(values.tobytes()).hexdigest()]
