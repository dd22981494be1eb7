"""Rules on the wear meshes themselves: what extraction for a bake says of each (the codes of
:data:`usdwear.usd.geometry.GEOMETRY_CODES`, shared with ``usdwear process``), overlapping UV
triangles and edge topology curvature cannot rely on."""

from __future__ import annotations

from usdwear.bake import uv_raster
from usdwear.pipeline import auto_uv
from usdwear.schema import targets
from usdwear.usd.geometry import CREASE_ANGLE_DEGREES, FALLBACK_UV_SETS, GEOMETRY_CODES
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, WARNING, Finding, Rule

#: fraction of covered UV texels shared by two triangles above which UVs overlap (process's
#: automatic UVs use the same)
UV_OVERLAP_TOLERANCE = auto_uv.OVERLAP_TOLERANCE
#: an occluder-only issue of process, not of a wear mesh
_OCCLUDER_ONLY_CODES = {"WearOccluderSkipped"}


def _geometry_check(code: str, severity: str):
    def check(facts: StageFacts):
        for root in facts.wear_roots():
            for mesh in facts.meshes(root):
                result = facts.mesh(mesh)
                auto = result.error is not None and facts.auto_uv(root, mesh) is not None
                if result.error is not None and result.error.code == code and not auto:
                    message = str(result.error).split(f"{code}: ", 1)[-1]
                    yield Finding(str(mesh.GetPath()), code, message, severity, code)
                for warned, message in result.warnings:
                    if warned == code:
                        yield Finding(str(mesh.GetPath()), code, message, severity, code)

    return check


def _check_uv_overlap(facts: StageFacts):
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            result = facts.mesh(mesh)
            if facts.auto_uv(root, mesh) is not None:
                continue  # WearAutoUV: process unwraps it
            if result.overlap is not None and result.overlap > UV_OVERLAP_TOLERANCE:
                yield (
                    mesh.GetPath(),
                    f"{result.overlap:.1%} of the UV-covered texels are shared by two or more "
                    "triangles: those surfaces get the same wear; lay the islands out without "
                    "overlap (no stacked or mirrored islands)",
                )


def _check_auto_uv(facts: StageFacts):
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            reason = facts.auto_uv(root, mesh)
            if reason is not None:
                yield mesh.GetPath(), auto_uv.message(reason)


def _check_topology(facts: StageFacts):
    for root in facts.wear_roots():
        for mesh in facts.meshes(root):
            topology = facts.mesh(mesh).topology
            if topology is None:
                continue
            if topology.non_manifold_edges:
                yield (
                    mesh.GetPath(),
                    f"{topology.non_manifold_edges} edges are shared by three or more triangles "
                    "(non-manifold): curvature there is unreliable, so edge wear may land on the "
                    "wrong side; split the mesh or remove the extra faces",
                )
            elif not topology.winding_consistent:
                yield (
                    mesh.GetPath(),
                    "neighbouring triangles disagree on their winding (some faces are flipped): "
                    "normals and curvature flip with them; make the face orientation consistent",
                )


#: what ``process`` does instead for each geometry warning (usdwear.usd.geometry): a warning
#: never stops the bake, so its description must not say the mesh cannot be baked
_FALLBACKS = {
    "WearTimeSampledPoints": (
        "The points of a wear mesh vary over time (two or more time samples). process "
        "still bakes it at one instant: the points' default value when one is authored, "
        "else their earliest time sample (the finding names the time used), so the wear "
        "fits that pose only. Fix: author a default (rest) value for points in the pose "
        "to wear (process has no time option)."
    ),
    "WearDegenerateTriangles": (
        "Some faces of a wear mesh have fewer than three vertices, or triangles have "
        "(near) zero area in world space. process drops them and bakes the remaining "
        "triangles; the dropped ones cover no texels (they show nothing anyway)."
    ),
    "WearUVSetFallback": (
        "The UV primvar wear:uvSet names is missing on a wear mesh. process uses the "
        "first UV set it finds instead, in this order: the varname of the bound "
        "material's UsdPrimvarReader_float2 shaders, then "
        + ", ".join(FALLBACK_UV_SETS)
        + " (the finding names it); the wear material reads that set, so wear follows "
        "its layout."
    ),
    "WearBadNormals": (
        "Authored normals of a wear mesh are unusable. process computes normals "
        "instead (area-weighted over welded vertices, split at creases sharper than "
        f"{CREASE_ANGLE_DEGREES:g} degrees): for every corner when the normals have the "
        "wrong count, interpolation or element size, only at the corners whose normal is "
        "zero or not finite otherwise."
    ),
}


def _geometry_description(entry) -> str:
    if entry.severity == ERROR:
        return f"A wear mesh cannot be baked as it is: {entry.description}. Fix: {entry.fix}."
    what = _FALLBACKS.get(entry.code) or (
        f"process bakes the wear mesh anyway, with a fallback: {entry.description}."
    )
    return what if " Fix: " in what else f"{what} Fix: {entry.fix}."


def _check_skipped(facts: StageFacts):
    for root in facts.wear_roots():
        for path, reason in facts.skipped(root).items():
            yield path, targets.skipped_message(path, reason).split(": ", 1)[1]


#: UV layout and edge topology, in report order (before the extraction codes)
MESH_RULES = [
    Rule(
        targets.SKIPPED_CODE,
        WARNING,
        "A mesh under a wear root is a helper of the scene that cannot carry a wear texture "
        "(no UV set, UVs that cover no area, or UVs that tile across tile borders, such as "
        "a ground grid or a light backplane), and nobody targeted it (it is not the wear root, "
        "carries no WearAPI of its own, process --only does not name it). process skips it "
        "with this warning and shows it as authored; when every mesh of a root is such a mesh, "
        "they get automatic UVs instead (WearAutoUV; with wear:autoUV = false, their errors). "
        "Fix: to wear it, lay its UVs out in the 0-1 square or in UDIM tiles, or target it "
        "(WearAPI on the mesh) to give it automatic UVs.",
        _check_skipped,
    ),
    Rule(
        auto_uv.AUTO_UV_CODE,
        WARNING,
        "A wear mesh's own UVs cannot carry a wear texture (no UV set, no UV area, UVs that "
        "tile or wrap across UDIM tile borders) or overlap in the 0-1 square, and "
        "wear:autoUV is on (the default): process unwraps it with xatlas, authors the "
        "layout as primvars:wear:st in the overlay (the mesh's own UVs untouched) and its "
        "wear material reads it. Usage maps are still looked up through the mesh's own UVs "
        "where it has them; a mesh without UVs takes primvars:wear:usage or usageScale alone. "
        "Helper meshes nobody targeted stay skipped (WearMeshSkipped). Fix: lay out UVs of "
        "your own, or set wear:autoUV = false to make unusable UVs an error.",
        _check_auto_uv,
    ),
    Rule(
        "WearUVOverlap",
        WARNING,
        "UV triangles of a wear mesh overlap (checked by rasterising the UV set on a grid "
        f"of {uv_raster.MIN_RESOLUTION}^2 to {uv_raster.DEFAULT_RESOLUTION}^2 texels, finer "
        "for meshes with more triangles): the overlapping "
        "surfaces share texels, so wear painted or baked for one shows on the other and "
        "AO mixes. Reported where process keeps them: with wear:autoUV = false, or in a "
        "UDIM layout (otherwise WearAutoUV: process unwraps the mesh). Lay the islands out "
        "without overlap.",
        _check_uv_overlap,
    ),
    Rule(
        "WearBadEdgeTopology",
        WARNING,
        "A wear mesh has edges shared by three or more triangles (non-manifold) or "
        "neighbouring triangles with opposite winding (checked with trimesh after welding "
        "coincident points). Curvature, which places edge wear and keeps dirt off edges, "
        "assumes a consistently wound 2-manifold; fix the topology in the DCC.",
        _check_topology,
    ),
]

#: one rule per code of usdwear.usd.geometry.GEOMETRY_CODES, in its order
EXTRACTION_RULES = [
    Rule(
        entry.code,
        entry.severity,
        _geometry_description(entry),
        _geometry_check(entry.code, entry.severity),
    )
    for entry in GEOMETRY_CODES.values()
    if entry.code not in _OCCLUDER_ONLY_CODES
]
