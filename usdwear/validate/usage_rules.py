"""Rules on the usage maps a bake would read: each resolves to a file, its header reads, its
channels reduce to one usage value, and it is square (it is stretched over the UV square)."""

from __future__ import annotations

from collections.abc import Iterator

from pxr import Usd

from usdwear.arrays import udim
from usdwear.errors import SettingError, TextureError
from usdwear.files import assets, textures
from usdwear.schema import settings as wear_settings
from usdwear.schema.applied import settings_chain
from usdwear.validate.facts import StageFacts
from usdwear.validate.findings import ERROR, WARNING, Rule


def _usage_sites(facts: StageFacts) -> list[tuple[Usd.Prim, str, str, str]]:
    """(mesh, attribute, authored path, resolved path) of every usage map a bake would read
    (found once per pass for the four rules)."""
    return facts.per_pass("usage_sites", lambda: list(_find_usage_sites(facts)))


def _asset_problem(facts: StageFacts, resolved: str) -> str | None:
    """:func:`usdwear.files.assets.asset_problem` of ``resolved``, once per pass."""
    return facts.per_pass(("asset_problem", resolved), lambda: assets.asset_problem(resolved))


def _find_usage_sites(facts: StageFacts) -> Iterator[tuple[Usd.Prim, str, str, str]]:
    seen = set()
    chains: dict = {}  # mesh path -> its settings chain, found once for every story
    for root in facts.wear_roots():
        for story in facts.stories(root):
            for mesh in facts.meshes(root):
                path = mesh.GetPath()
                if path not in chains:
                    chains[path] = settings_chain(mesh)
                try:
                    base = facts.settings(mesh)
                except SettingError:
                    base = None  # a story with its own map reads none of them
                try:
                    chosen = wear_settings.story_settings(mesh, story, base, chain=chains[path])
                except SettingError:
                    continue  # reported by WearParameterOutOfRange
                if chosen.usage_map_authored is None:
                    continue
                attribute = (
                    f"<{chosen.usage_map_owner}>.{chosen.usage_map_attribute}"
                    if chosen.usage_map_owner
                    else chosen.usage_map_attribute
                )
                tiles = facts.mesh(mesh).tiles if udim.is_tiled(chosen.usage_map) else ()
                for tile in tiles or (udim.FIRST_TILE,):
                    # a tiled map (<UDIM>): one file per tile the mesh's UVs use
                    resolved = udim.tile_path(chosen.usage_map, tile)
                    key = (str(mesh.GetPath()), attribute, resolved)
                    if key in seen:
                        continue
                    seen.add(key)
                    yield mesh, attribute, chosen.usage_map_authored, resolved


def _check_usage_missing(facts: StageFacts):
    # as process: the asset Ar resolves beside the authoring layer (inside its usdz, on the
    # search paths), or where it was looked for, never one in the current directory
    # (schema.asset_paths)
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        tiles = facts.mesh(mesh).tiles
        if tiles and not udim.is_tiled(authored):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@: the mesh's UVs are laid out in UDIM tiles "
                f"({', '.join(map(str, tiles))}), one map cannot cover them; paint one map per "
                f"tile and name them with {udim.UDIM_TOKEN} in the path",
            )
        elif _missing(facts, resolved):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ does not resolve to a file (looked for "
                f"{resolved}); paint the map there or fix the asset path (relative paths "
                "resolve against the authoring layer)",
            )


def _missing(facts: StageFacts, resolved: str) -> bool:
    """No asset there (a FIFO or a device is there, and unreadable: not missing)."""
    return assets.is_missing(_asset_problem(facts, resolved))


def _check_usage_unreadable(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if _missing(facts, resolved):
            continue
        info = facts.asset_image(resolved)
        if isinstance(info, TextureError):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ is not a readable image ({info}); re-export it "
                "as an 8/16-bit PNG or an EXR",
            )


def _usage_channels_supported(info) -> bool:
    """The channel layouts textures.read_usage_map reads: grey, grey+alpha, RGB(A)."""
    colour = info.channels - (1 if info.alpha_channel >= 0 else 0)
    if info.channels == 2 and info.alpha_channel < 0:
        colour = 1
    return colour == 1 or colour >= 3


def _check_usage_type(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if _asset_problem(facts, resolved):
            continue
        info = facts.asset_image(resolved)
        if isinstance(info, TextureError):
            continue
        if info.width < 1 or info.height < 1:
            yield mesh.GetPath(), f"{attribute} = @{authored}@ is an empty image; repaint it"
        elif max(info.width, info.height) > textures.MAX_USAGE_MAP_SIZE:
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ is {info.width}x{info.height} px: larger than "
                f"{textures.MAX_USAGE_MAP_SIZE} px a side; downsize it (it is resampled to "
                "wear:resolution anyway)",
            )
        elif not _usage_channels_supported(info):
            yield (
                mesh.GetPath(),
                f"{attribute} = @{authored}@ has {info.channels} channels (alpha channel "
                f"{info.alpha_channel}): not grey, grey+alpha, RGB or RGBA; re-export it",
            )


def _check_usage_aspect(facts: StageFacts):
    for mesh, attribute, authored, resolved in _usage_sites(facts):
        if _asset_problem(facts, resolved):
            continue
        info = facts.asset_image(resolved)
        if isinstance(info, TextureError) or info.width == info.height:
            continue
        yield (
            mesh.GetPath(),
            f"{attribute} = @{authored}@ is {info.width}x{info.height}: not square, so it is "
            "stretched to the square UV space; paint it square",
        )


#: in report order
RULES = [
    Rule(
        "WearUsageMapMissing",
        ERROR,
        "A usage map (wear:usageMap or wear:story:<story>:usageMap) that a bake would "
        "read does not resolve to a file, or, for a tiled map (<UDIM> in its path), a tile "
        "the mesh's UDIM layout uses has no file; or a map without <UDIM> is authored for a "
        "mesh laid out in UDIM tiles. Relative asset paths resolve against the layer that "
        "authors them.",
        _check_usage_missing,
    ),
    Rule(
        "WearUsageMapUnreadable",
        ERROR,
        "A usage map file exists but its header cannot be read as an image (corrupt, "
        "truncated or of a format OpenImageIO does not know), or it is not a regular file "
        "(a FIFO, a device, a folder).",
        _check_usage_unreadable,
    ),
    Rule(
        "WearUsageMapType",
        ERROR,
        "A usage map has a channel layout usdwear cannot reduce to one usage value (not "
        "grey, grey+alpha, RGB or RGBA), is empty or is larger than "
        f"{textures.MAX_USAGE_MAP_SIZE} px a side. Any smaller size and 8/16-bit or float "
        "pixels are fine (resampled; alpha ignored).",
        _check_usage_type,
    ),
    Rule(
        "WearUsageMapNotSquare",
        WARNING,
        "A usage map is not square. It is stretched to the square UV space, so painted "
        "strokes come out distorted; paint usage maps square.",
        _check_usage_aspect,
    ),
]
