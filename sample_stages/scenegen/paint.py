"""Paint usage maps in a mesh's UV space, as an artist would in a 3D paint tool.

The usage of a texel is a function of the surface point it shows: each mesh's charts are
rasterised, every covered texel is mapped to its 3D point and normal, a scene-specific
function gives the intended usage there (white = heavily used) and a brush texture breaks
up the soft falloff (thesis figure 3.5 a/b). Texels between charts take the value of the
nearest covered texel so filtering at chart borders never pulls in black.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import OpenImageIO as oiio
from scipy import ndimage

from .meshbuild import BuiltMesh

#: Lattice period of the value noise, in cells (a power of two).
NOISE_PERIOD = 256
#: Texels around each chart filled with the nearest chart value (beyond: 0, untouched).
DILATION_TEXELS = 6
#: Barycentric slack (texel units) so texels on shared edges are covered.
_COVER_SLACK = 1e-6


def _noise_tables(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Permutation and lattice values of one seed (numpy PCG64 stream of the installed numpy)."""
    rng = np.random.default_rng(seed)
    return rng.permutation(NOISE_PERIOD), rng.random(NOISE_PERIOD)


def value_noise(points: np.ndarray, seed: int) -> np.ndarray:
    """Smooth 3D value noise.

    Parameters
    ----------
    points : (n, 3) float64
        Sample positions in noise cells (one lattice cell per unit).
    seed : int

    Returns
    -------
    (n,) float64 in [0, 1], smooth (C1) in space, the same for the same seed.
    """
    perm, values = _noise_tables(seed)
    mask = NOISE_PERIOD - 1
    base = np.floor(points)
    frac = points - base
    weight = frac * frac * (3.0 - 2.0 * frac)
    cells = base.astype(np.int64) & mask
    total = np.zeros(len(points))
    for dx in (0, 1):
        hx = perm[(cells[:, 0] + dx) & mask]
        wx = weight[:, 0] if dx else 1.0 - weight[:, 0]
        for dy in (0, 1):
            hxy = perm[(hx + cells[:, 1] + dy) & mask]
            wxy = wx * (weight[:, 1] if dy else 1.0 - weight[:, 1])
            for dz in (0, 1):
                lattice = values[perm[(hxy + cells[:, 2] + dz) & mask]]
                total += wxy * (weight[:, 2] if dz else 1.0 - weight[:, 2]) * lattice
    return total


def fbm(points: np.ndarray, seed: int, *, octaves: int = 3, gain: float = 0.5) -> np.ndarray:
    """Fractal sum of :func:`value_noise`, normalised to [0, 1]. points : (n, 3) float64."""
    total, amplitude, norm = np.zeros(len(points)), 1.0, 0.0
    for octave in range(octaves):
        total += amplitude * value_noise(points * (2.0**octave), seed + 7919 * octave)
        norm += amplitude
        amplitude *= gain
    return total / norm


def gauss(x: np.ndarray, centre, width) -> np.ndarray:
    """Soft bump ``exp(-((x - centre) / width)^2)``, elementwise; 1 at the centre."""
    return np.exp(-(((x - centre) / width) ** 2))


def smoothstep(edge0: float, edge1: float, x: np.ndarray) -> np.ndarray:
    """Hermite step from 0 at ``edge0`` to 1 at ``edge1``, elementwise."""
    t = np.clip((x - edge0) / (edge1 - edge0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def brush(
    strength: np.ndarray,
    points_m: np.ndarray,
    *,
    seed: int,
    stroke_size: float = 0.08,
    breakup: float = 0.35,
    stretch: np.ndarray | None = None,
) -> np.ndarray:
    """Turn a soft usage field into painted strokes.

    Parameters
    ----------
    strength : (n,) float64
        Intended usage, soft falloff, roughly in [0, 1].
    points_m : (n, 3) float64
        Surface points in metres (object space), so the texture is seam-free.
    seed : int
    stroke_size : float
        Size of the brush texture blobs, metres.
    breakup : float
        How far the texture pushes the falloff edge (0 = plain airbrush, thesis fig. 3.5a;
        larger = textured brush, fig. 3.5b).
    stretch : (3,) float64, optional
        Per-axis frequency multipliers, for streaky strokes along an axis.

    Returns
    -------
    (n,) float64 in [0, 1].
    """
    coords = points_m / stroke_size
    if stretch is not None:
        coords = coords * stretch
    texture = fbm(coords, seed)
    grain = value_noise(points_m / (stroke_size * 0.15), seed + 101)
    strength = np.clip(strength, 0.0, 1.0)
    # The texture moves the falloff most halfway down it and leaves 0 and 1 alone: patterning
    # around the white, untouched black stays black.
    painted = strength + breakup * (texture - 0.5) * 8.0 * strength * (1.0 - strength)
    return np.clip(painted * (0.9 + 0.1 * grain), 0.0, 1.0)


@dataclass(frozen=True)
class SurfaceSamples:
    """The surface point shown by every covered texel of a mesh's UV map.

    Attributes
    ----------
    covered : (N, N) bool
        Texels whose centre lies in a triangle; row 0 is the top of the image (t = 1).
    points : (k, 3) float64
        Object-space position of each covered texel (row-major order), stage units.
    normals : (k, 3) float64
        Unit geometric normal there.
    tags : (k,) int32
        Surface kind of the triangle there.
    """

    covered: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    tags: np.ndarray


def sample_surface(mesh: BuiltMesh, resolution: int) -> SurfaceSamples:
    """Rasterise the mesh's UV triangles at ``resolution``^2 texel centres."""
    owner = np.full((resolution, resolution), -1, dtype=np.int64)
    bary = np.zeros((resolution, resolution, 3))
    # Pixel coordinates: x = s N, y = (1 - t) N (row 0 at the top).
    pixel = np.empty_like(mesh.triangle_uvs)
    pixel[..., 0] = mesh.triangle_uvs[..., 0] * resolution
    pixel[..., 1] = (1.0 - mesh.triangle_uvs[..., 1]) * resolution
    for index, (a, b, c) in enumerate(pixel):
        lo = np.floor(np.minimum(np.minimum(a, b), c) - 0.5).astype(int)
        hi = np.ceil(np.maximum(np.maximum(a, b), c) - 0.5).astype(int)
        lo, hi = np.clip(lo, 0, resolution - 1), np.clip(hi, 0, resolution - 1)
        xs, ys = np.meshgrid(np.arange(lo[0], hi[0] + 1) + 0.5, np.arange(lo[1], hi[1] + 1) + 0.5)
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        w1 = ((xs - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (ys - a[1])) / det
        w2 = ((b[0] - a[0]) * (ys - a[1]) - (xs - a[0]) * (b[1] - a[1])) / det
        w0 = 1.0 - w1 - w2
        inside = (w0 >= -_COVER_SLACK) & (w1 >= -_COVER_SLACK) & (w2 >= -_COVER_SLACK)
        rows, cols = ys[inside].astype(int), xs[inside].astype(int)
        free = owner[rows, cols] < 0
        rows, cols = rows[free], cols[free]
        owner[rows, cols] = index
        bary[rows, cols] = np.stack([w0[inside][free], w1[inside][free], w2[inside][free]], 1)
    covered = owner >= 0
    tri = owner[covered]
    corners = mesh.points[mesh.triangles[tri]]
    points = np.einsum("kc,kcd->kd", bary[covered], corners)
    return SurfaceSamples(
        covered=covered,
        points=points,
        normals=mesh.triangle_normals[tri],
        tags=mesh.triangle_tags[tri],
    )


def fill_map(samples: SurfaceSamples, values: np.ndarray) -> np.ndarray:
    """(N, N) float64 image: ``values`` (k,) on covered texels, dilated a few texels.

    Texels within :data:`DILATION_TEXELS` of a chart take the nearest chart value (so
    bilinear filtering at chart borders stays clean); the rest of the image is 0.
    """
    image = np.zeros(samples.covered.shape)
    image[samples.covered] = np.clip(values, 0.0, 1.0)
    distance, (rows, cols) = ndimage.distance_transform_edt(~samples.covered, return_indices=True)
    return np.where(distance <= DILATION_TEXELS, image[rows, cols], 0.0)


def write_grey_png(path, image: np.ndarray, *, bits: int = 8) -> None:
    """Write a (N, N) float image in [0, 1] as a 1-channel 8- or 16-bit PNG tagged raw."""
    if bits not in (8, 16):
        raise ValueError(f"bits = {bits}: must be 8 or 16")
    kind, top, dtype = (oiio.UINT8, 255, np.uint8) if bits == 8 else (oiio.UINT16, 65535, np.uint16)
    pixels = np.round(np.clip(image, 0.0, 1.0) * top).astype(dtype)
    spec = oiio.ImageSpec(image.shape[1], image.shape[0], 1, kind)
    spec.attribute("oiio:ColorSpace", "raw")
    output = oiio.ImageOutput.create(str(path))
    if output is None or not output.open(str(path), spec):
        raise OSError(f"{path}: cannot write PNG: {oiio.geterror()}")
    ok = output.write_image(pixels[:, :, None])  # (height, width, channels), row 0 on top
    output.close()
    if not ok:
        raise OSError(f"{path}: cannot write PNG: {oiio.geterror()}")


def paint_mesh_maps(mesh: BuiltMesh, resolution: int, maps: dict) -> None:
    """Paint and write several usage maps of one mesh, rasterising its UVs once.

    Parameters
    ----------
    mesh : BuiltMesh
    resolution : int
        Width and height of every map, texels.
    maps : dict
        ``path -> (usage, bits)`` where ``usage(samples) -> (k,) float64`` gives the painted
        value of every covered texel and ``bits`` is 8 or 16.
    """
    samples = sample_surface(mesh, resolution)
    for path, (usage, bits) in maps.items():
        write_grey_png(path, fill_map(samples, usage(samples)), bits=bits)
