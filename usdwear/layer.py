"""Layer the materials through the masks into PBR channels (thesis 4.1 box D).

Order, bottom to top: under-material ▸ paint ▸ exposed under-surface where the paint wore
through ▸ dirt stain, film, deposit (on paint and exposed areas alike) ▸ dust. Pure arrays in,
arrays out.

The look's numbers of the layering (``look.layer``) come with the patterns (``patterns.look``).

Normal maps are tangent space, OpenGL convention: +X towards increasing ``u`` (increasing
column), +Y towards increasing ``t`` (decreasing row, row 0 is the top), +Z towards the viewer.
They come from the gradient of the combined height (metres) in texture space, divided by
``maps.texel_size`` (metres per texel), i.e. from the UV layout itself, after the height is
filtered with a width in world units and exaggerated by ``look.layer.normal_strength``
(:func:`relief_normal`). The height holds the coat's step and lip where paint is worn through,
the under-material's relief where it shows (and softened through the coat), scratch grooves and
the thickness of dirt and dust.

The asset's own material (``wear:finish = bound`` / ``wear:underMaterial = bound``) enters as
:class:`BoundLayers`: an :class:`ArtistSurface` replaces the paint coat (its colour and
roughness; the coat's height stays the under-material's plus the paint's thickness) or the
under-material (colour and roughness; no height of its own: its relief is its normal map).
The artist's normal map (the finish's where the finish holds, the under-material's where it is
worn through, flattened under dust) is combined with the wear relief by reoriented normal
mapping (:func:`reoriented_normal`) rather than replaced.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.arrays.baked import BakedMaps
from usdwear.kernels import noise, ops
from usdwear.kernels.noise import DEFAULT_WORKERS
from usdwear.look import DIRT_LEVELS, Look
from usdwear.materials import MaterialSample
from usdwear.wear.masks import WearMasks, check_usage, compute_masks, story_masks
from usdwear.wear.parameters import WearParameters
from usdwear.wear.patterns import PatternCache, check_patterns, precompute_patterns
from usdwear.wear.texels import rows_per_block, texels_per_metre

#: smallest texel size used for the normal map, metres (guards empty texels)
MIN_TEXEL_SIZE = 1e-6


@dataclass(frozen=True, eq=False)
class PBRChannels:
    """UsdPreviewSurface inputs of one mesh in one story.

    Attributes
    ----------
    base_color : (N, N, 3) float32
        Linear Rec.709 albedo in [0, 1] (the texture writer converts to sRGB).
    roughness : (N, N) float32 in [0, 1].
    normal : (N, N, 3) float32
        Unit tangent-space normals, +Y = towards increasing t (OpenGL), z > 0.
    occlusion : (N, N) float32 in [0, 1].
    height : (N, N) float32
        Combined relief in metres (what the normal map was derived from).
    metallic : float or (N, N) float32
        0 where every layer is usdwear's own (dielectrics); a map where the asset's own
        material wears (``BoundLayers``).
    opacity : float or (N, N) float32
        1 where every layer is opaque; a map where the asset's own material is not.
    """

    base_color: np.ndarray
    roughness: np.ndarray
    normal: np.ndarray
    occlusion: np.ndarray
    height: np.ndarray
    metallic: float = 0.0
    opacity: float = 1.0


@dataclass(frozen=True, eq=False)
class ArtistSurface:
    """A material of the asset read at every wear texel (``usdwear.source.SourceLook``'s maps).

    base_color : (N, N, 3) float32 linear Rec.709; roughness, metallic, opacity, occlusion :
    (N, N) float32 (metallic None: 0, opacity None: 1, occlusion None: the wear's own);
    normal : (N, N, 3) float32 unit tangent-space (+Y up) or None (flat).
    """

    base_color: np.ndarray
    roughness: np.ndarray
    normal: np.ndarray | None = None
    metallic: np.ndarray | None = None
    opacity: np.ndarray | None = None
    occlusion: np.ndarray | None = None

    def channel_rows(self, channel: str, rows: slice, default: float) -> np.ndarray | float:
        """Rows ``rows`` of the map ``channel`` (``metallic``, ``opacity``) in [0, 1];
        ``default`` where the material has none."""
        values = getattr(self, channel)
        if values is None:
            return np.float32(default)
        return np.clip(np.asarray(values[rows], dtype=np.float32), 0.0, 1.0)

    def sample(self, rows: slice, height: np.ndarray, relief_depth: float) -> MaterialSample:
        """Rows ``rows`` as a MaterialSample of the given height (metres)."""
        return MaterialSample(
            base_color=np.clip(np.asarray(self.base_color[rows], dtype=np.float32), 0.0, 1.0),
            roughness=np.clip(np.asarray(self.roughness[rows], dtype=np.float32), 0.0, 1.0),
            height=np.asarray(height, dtype=np.float32),
            relief_depth=relief_depth,
        )

    def normal_rows(self, rows: slice) -> np.ndarray | None:
        return None if self.normal is None else np.asarray(self.normal[rows], dtype=np.float32)


@dataclass(frozen=True, eq=False)
class BoundLayers:
    """The asset's materials in the layering: ``finish`` replaces the paint coat, ``under``
    the procedural under-material (either may be None). ``opacity``: the story has an opacity
    channel (a material of the mesh is not opaque; paint, cement and wood are)."""

    finish: ArtistSurface | None = None
    under: ArtistSurface | None = None
    opacity: bool = False

    @property
    def has_normal(self) -> bool:
        return any(s is not None and s.normal is not None for s in (self.finish, self.under))


#: lowest tangent-space z of an artist normal the reoriented blend takes (about 87 degrees)
MIN_BASE_Z = np.float32(0.05)


def reoriented_normal(base: np.ndarray, detail: np.ndarray) -> np.ndarray:
    """``detail`` (..., 3) unit tangent-space normals rotated onto ``base`` (..., 3): reoriented
    normal mapping (Barre-Brisebois and Hill, 2012).

    Chosen over the UDN blend (``normalize(base.xy + detail.xy, base.z)``), which drops the
    detail's z and so flattens a strong wear relief on a tilted artist normal; this is the
    rotation that takes +Z to ``base`` applied to ``detail``: a flat base returns the detail, a
    flat detail returns the base, and both slopes add on a gently curved one.
    """
    base = np.asarray(base, dtype=np.float32)
    detail = np.asarray(detail, dtype=np.float32)
    t = base.copy()
    # a tangent-space normal faces out of the surface: one turned below the horizon (a broken
    # texel, a wrongly packed map) is lifted to MIN_BASE_Z, where the rotation stays defined
    # (at z = -1 it divides by 0)
    low = t[..., 2] < MIN_BASE_Z
    if low.any():
        t[low, 2] = MIN_BASE_Z
        t[low] /= np.sqrt(np.einsum("...i,...i->...", t[low], t[low]))[..., None]
    t[..., 2] += np.float32(1.0)
    u = detail * np.float32([-1.0, -1.0, 1.0])
    scale = np.einsum("...i,...i->...", t, u) / np.maximum(t[..., 2], np.float32(1e-6))
    out = t * scale[..., None] - u
    # a steep artist normal and a relief leaning the other way can turn below the surface:
    # kept at the horizon's MIN_BASE_Z (tangent-space normals face out: z > 0)
    np.maximum(out[..., 2], MIN_BASE_Z * np.sqrt(np.einsum("...i,...i->...", out, out)),
               out=out[..., 2])  # fmt: skip
    out /= np.maximum(np.sqrt(np.einsum("...i,...i->...", out, out)), np.float32(1e-12))[..., None]
    return out.astype(np.float32)


#: a neighbour texel farther than this many texel sizes in 3D lies on another UV island
ISLAND_JUMP_TEXELS = 3.0


def _axis_slope(height, valid_prev, valid_next, axis: int) -> np.ndarray:
    """dh per texel along ``axis``: central difference where both neighbours are on the same
    surface, one-sided where only one is, 0 where neither (an isolated texel)."""
    prev = np.roll(height, 1, axis=axis)
    nxt = np.roll(height, -1, axis=axis)
    central = (nxt - prev) * np.float32(0.5)
    forward = nxt - height
    backward = height - prev
    return np.where(
        valid_prev & valid_next,
        central,
        np.where(valid_next, forward, np.where(valid_prev, backward, np.float32(0.0))),
    ).astype(np.float32)


def _same_surface(position, texel_size, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """(valid_prev, valid_next) (N, N) bool: is the neighbour along ``axis`` a continuation
    of this texel's surface (not across a UV island border, not past the map edge)."""
    limit = np.float32(ISLAND_JUMP_TEXELS) * texel_size
    valid = []
    for shift in (1, -1):
        # |roll(p) - p| as np.linalg.norm computes it, with one (N, N, 3) temporary
        step = np.roll(position, shift, axis=axis)
        step -= position
        step *= step
        ok = np.sqrt(step.sum(axis=-1)) <= limit
        del step
        edge = [slice(None)] * 2
        edge[axis] = 0 if shift == 1 else -1
        ok[tuple(edge)] = False  # np.roll wrapped around the map
        valid.append(ok)
    return valid[0], valid[1]


def normal_from_height(
    height: np.ndarray, texel_size: np.ndarray, position: np.ndarray | None = None
) -> np.ndarray:
    """Tangent-space unit normals (N, N, 3) float32 from a height map.

    Parameters
    ----------
    height : (N, N) float32, metres.
    texel_size : (N, N) float32, metres per texel.
    position : (N, N, 3) float32, metres, optional
        Surface position of each texel (``BakedMaps.position``). Neighbours more than
        :data:`ISLAND_JUMP_TEXELS` texels away in 3D belong to another UV island and are not
        differenced across, so island borders get no false slopes (seam lines in the normal map).

    ``n = normalize(-dh/dx, -dh/dy, 1)`` with ``x`` along increasing column and ``y`` along
    increasing ``t`` = decreasing row (so ``-dh/dy = +dh/drow / texel_size``).
    """
    height = np.asarray(height, dtype=np.float32)
    size = np.maximum(np.asarray(texel_size, dtype=np.float32), np.float32(MIN_TEXEL_SIZE))
    inv = np.float32(1.0) / size
    if min(height.shape) > 1:
        if position is None:
            d_row, d_col = np.gradient(height)
        else:
            position = np.asarray(position, dtype=np.float32)
            d_row = _axis_slope(height, *_same_surface(position, size, 0), axis=0)
            d_col = _axis_slope(height, *_same_surface(position, size, 1), axis=1)
    else:
        d_row = d_col = np.zeros_like(height)
    normal = np.empty(height.shape + (3,), dtype=np.float32)
    normal[..., 0] = -d_col * inv
    normal[..., 1] = d_row * inv
    normal[..., 2] = 1.0
    length = np.sqrt(np.einsum("...i,...i->...", normal, normal))
    normal /= length[..., None]
    return normal


#: the relief filter's sigma is never below this many texels: what is finer than about two
#: texels is removed instead of aliasing into texel noise
MIN_FILTER_TEXELS = 0.75


def relief_normal(height: np.ndarray, maps: BakedMaps, look: Look) -> np.ndarray:
    """The normal map of a combined height (metres): filtered with a Gaussian of
    ``look.layer.relief_filter`` metres (at least :data:`MIN_FILTER_TEXELS` texels), scaled by
    ``look.layer.normal_strength``, then :func:`normal_from_height` (no slope across UV islands);
    flat on texels no triangle samples.
    """
    layer_look = look.layer
    per_metre = texels_per_metre(maps)
    sigma = max(layer_look.relief_filter * per_metre, MIN_FILTER_TEXELS)
    relief = ops.gaussian_blur(np.asarray(height, dtype=np.float32), sigma)
    relief *= np.float32(layer_look.normal_strength)
    normal = normal_from_height(relief, maps.texel_size, maps.position)
    # texels no triangle samples have no size: the blur's tails there would be cliffs
    normal[np.asarray(maps.triangle) < 0] = (0.0, 0.0, 1.0)
    return normal


def layer(
    maps: BakedMaps,
    masks: WearMasks,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> PBRChannels:
    """Composite under-material, paint, exposed under-surface, dirt and dust (box D).

    Parameters
    ----------
    maps : BakedMaps
    masks : WearMasks
        From :func:`usdwear.wear.masks.compute_masks` for the same maps and parameters.
    params : WearParameters
    patterns : PatternCache, optional
        The one the masks were computed with (its materials are reused); built if omitted
        (on ``workers`` noise threads).
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    else:
        check_patterns(patterns, maps, params)
    surface = _allocate_surface(maps.resolution, bound)
    _layer_rows(maps, masks, patterns, slice(None), surface, bound)
    height = surface.pop("height")
    normal = wear_normal(surface, height, maps, patterns.look)
    return PBRChannels(**surface, normal=normal, height=height)


def wear_normal(surface: dict, height: np.ndarray, maps: BakedMaps, look: Look) -> np.ndarray:
    """The story's normal map: the relief's (:func:`relief_normal`), combined with the
    artist's normal map when ``surface`` holds one (``artist_normal``, popped) by
    :func:`reoriented_normal`."""
    normal = relief_normal(height, maps, look)
    artist = surface.pop("artist_normal", None)
    return normal if artist is None else reoriented_normal(artist, normal)


def _allocate_surface(n: int, bound: BoundLayers | None = None) -> dict[str, np.ndarray]:
    surface = {
        "base_color": np.empty((n, n, 3), dtype=np.float32),
        "roughness": np.empty((n, n), dtype=np.float32),
        "occlusion": np.empty((n, n), dtype=np.float32),
        "height": np.empty((n, n), dtype=np.float32),
    }
    if bound is not None:
        surface["metallic"] = np.empty((n, n), dtype=np.float32)
    if bound is not None and bound.opacity:
        surface["opacity"] = np.empty((n, n), dtype=np.float32)
    if bound is not None and bound.has_normal:
        surface["artist_normal"] = np.empty((n, n, 3), dtype=np.float32)
    return surface


def _scalar_rows(bound: BoundLayers, channel: str, rows: slice, masks: WearMasks, out) -> None:
    """``metallic`` or ``opacity`` at rows ``rows``: the finish's (paint: 0 metallic, opaque),
    the under-material's where worn through (cement and wood likewise), and grime's under dirt
    and dust: dielectric (metallic 0) and opaque (it covers glass)."""
    own = {"metallic": 0.0, "opacity": 1.0}[channel]  # paint, cement, wood and grime alike
    value = out[channel][rows]
    finish, under = bound.finish, bound.under
    value[...] = finish.channel_rows(channel, rows, own) if finish is not None else own
    below = under.channel_rows(channel, rows, own) if under is not None else np.float32(own)
    _blend(value, np.broadcast_to(below, value.shape), masks.edge_wear)
    grime = np.full_like(value, own)
    for level in DIRT_LEVELS:
        _blend(value, grime, masks.dirt(level))
    _blend(value, grime, masks.dust)


_FLAT = np.float32([0.0, 0.0, 1.0])


def _bound_samples(patterns: PatternCache, rows: slice, bound: BoundLayers | None):
    """(under, coat) MaterialSamples of rows ``rows``: the patterns', with the asset's
    materials in place of the procedural ones where ``bound`` says so."""
    under, coat = patterns.under.rows(rows), patterns.paint.rows(rows)
    if bound is None:
        return under, coat
    procedural_height = under.height
    if bound.under is not None:
        # the paint's height (from the procedural stand-in) keeps the coat's step; the
        # asset's own relief is in its normal map
        under = bound.under.sample(rows, np.zeros_like(under.height), under.relief_depth)
    if bound.finish is not None:
        # the coat's height: the under-material's plus a thickness, as for paint
        thick = coat.height - procedural_height
        coat = bound.finish.sample(rows, under.height + thick, coat.relief_depth)
    return under, coat


def _artist_normal_rows(bound: BoundLayers, rows: slice, masks: WearMasks, out) -> None:
    """The asset's normal at rows ``rows``: the finish's, the under-material's where the
    finish is worn through, flattened under dust."""
    n = out["artist_normal"][rows]
    top = bound.finish.normal_rows(rows) if bound.finish is not None else None
    below = bound.under.normal_rows(rows) if bound.under is not None else None
    n[...] = _FLAT if top is None else top
    _blend(n, _FLAT if below is None else below, masks.edge_wear)
    _blend(n, _FLAT, masks.dust)
    n /= np.maximum(np.sqrt(np.einsum("...i,...i->...", n, n)), np.float32(1e-12))[..., None]


def _blend(into: np.ndarray, top: np.ndarray, mask: np.ndarray) -> None:
    """``into = lerp(into, top, mask)`` in place (same float32 arithmetic as ops.lerp)."""
    step = np.subtract(top, into, dtype=np.float32)
    step *= mask[..., None] if into.ndim == mask.ndim + 1 else mask
    into += step


def _layer_rows(
    maps: BakedMaps,
    masks: WearMasks,
    patterns: PatternCache,
    rows: slice,
    out,
    bound: BoundLayers | None = None,
):
    """Composite rows ``rows`` into ``out`` (base_color, roughness, occlusion, height arrays
    of the whole map, and artist_normal with a bound normal); ``masks`` hold those rows only.
    Per texel, so blocks give the same bytes as the whole map."""
    under, coat = _bound_samples(patterns, rows, bound)
    if "artist_normal" in out:
        _artist_normal_rows(bound, rows, masks, out)
    for channel in ("metallic", "opacity"):
        if channel in out:
            _scalar_rows(bound, channel, rows, masks, out)
    layer_look = patterns.look.layer
    wear = masks.edge_wear
    color = out["base_color"][rows]
    roughness = out["roughness"][rows]
    height = out["height"][rows]
    color[...] = coat.base_color
    roughness[...] = coat.roughness
    height[...] = coat.height
    # the exposed under-surface where the coat is worn through, then the dirt on paint and
    # exposed areas alike: what wears the paint off does not clean it (a walked lane of
    # bare cement is as grimy as the paint beside it), then dust
    _blend(color, under.base_color, wear)
    _blend(roughness, under.roughness, wear)
    _blend(height, under.height, wear)
    # a chipped coat lifts into a lip along the edge of the worn patch (a rim in close-up)
    rim = wear * (np.float32(1.0) - wear)
    rim *= np.float32(4.0 * layer_look.chip_rim)
    height += rim
    del rim
    for level in DIRT_LEVELS:
        sample = patterns.dirt[level].rows(rows)
        mask = masks.dirt(level)
        _blend(color, sample.base_color, mask)
        _blend(roughness, sample.roughness, mask)
        height += sample.height * mask
        del sample
    # walked flats polish (stains included), then scratches roughen and groove them (2.1.1)
    roughness *= np.float32(1.0) - np.float32(layer_look.polish) * masks.polish
    roughness += np.float32(patterns.look.scratches.roughness) * masks.scratches
    height -= np.float32(patterns.scratch_depth) * masks.scratches
    dust = patterns.dust.rows(rows)
    _blend(color, dust.base_color, masks.dust)
    _blend(roughness, dust.roughness, masks.dust)
    height += dust.height * masks.dust
    np.clip(color, 0.0, 1.0, out=color)
    np.clip(roughness, 0.0, 1.0, out=roughness)

    relief = coat.relief()
    _blend(relief, under.relief(), wear)
    cavity = ops.clamp01((np.float32(0.5) - relief) * np.float32(2.0))
    occlusion = np.clip(np.asarray(maps.ao[rows], dtype=np.float32), 0.0, 1.0)
    occlusion *= np.float32(1.0) - np.float32(patterns.look.layer.micro_occlusion) * cavity
    for surface in (bound.finish, bound.under) if bound is not None else ():
        if surface is not None and surface.occlusion is not None:
            # the artist's occlusion is of the same geometry (often baked from a finer one):
            # the darker of the two, never their product (that would darken crevices twice)
            np.minimum(occlusion, surface.occlusion[rows], out=occlusion)
    np.clip(occlusion, 0.0, 1.0, out=out["occlusion"][rows])


def story_channels(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache,
    block_rows: int | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> dict[str, np.ndarray]:
    """Base colour, roughness, occlusion and height of one story, masks never held whole.

    The same bytes as ``layer(maps, compute_masks(maps, usage, ...), ...)`` but the masks and
    the layering run in row blocks of ``block_rows`` rows (default about
    :data:`usdwear.wear.texels.BLOCK_TEXELS` texels) on ``workers`` threads, so only the four
    result maps are full-size (a 4096^2 story needs ~0.4 GB for them instead of ~3 GB of masks
    and temporaries). Derive the normal map with :func:`wear_normal` from ``height`` (it
    needs the neighbours). No byte depends on ``block_rows`` or ``workers``.

    Returns ``{"base_color": (N, N, 3), "roughness", "occlusion", "height": (N, N)}`` float32,
    plus ``"artist_normal"`` (N, N, 3) when ``bound`` has a normal map (:func:`wear_normal`
    combines it with the relief's).
    """
    check_patterns(patterns, maps, params)
    n = maps.resolution
    step = rows_per_block(n, block_rows)
    used = patterns.usage_warp.apply(check_usage(usage, n), workers=workers)
    surface = _allocate_surface(n, bound)

    def work(first: int, last: int) -> None:
        rows = slice(first, last)
        masks = story_masks(used[rows], patterns, stairs=params.stairs, rows=rows, extras=False)
        _layer_rows(maps, masks, patterns, rows, surface, bound)

    noise.for_each_chunk(n, work, step=step, workers=workers)
    return surface


def derive(
    maps: BakedMaps,
    usage: np.ndarray,
    params: WearParameters,
    *,
    patterns: PatternCache | None = None,
    workers: int = DEFAULT_WORKERS,
    bound: BoundLayers | None = None,
) -> tuple[WearMasks, PBRChannels]:
    """Masks and PBR channels of one mesh in one story (the pipeline's facade).

    Pass the same ``patterns`` (from :func:`usdwear.wear.patterns.precompute_patterns`) for
    every story of a mesh so the noise and materials are evaluated once. ``workers``: noise
    threads (no byte depends on it).
    """
    if patterns is None:
        patterns = precompute_patterns(maps, params, workers=workers)
    masks = compute_masks(maps, usage, params, patterns=patterns, workers=workers)
    return masks, layer(maps, masks, params, patterns=patterns, bound=bound)
