"""Signed curvature at the scale of a radius, independent of how the surface is triangulated.

Thesis 3.4: curvature finds the protruding edges where paint chips and the creases dirt avoids.
Vertex-based estimates depend on the tessellation (a flat panel split into slivers is not flat
to them, a cube with 8 vertices is "curved" across whole faces). Here the surface is sampled
as a point cloud with area-uniform density, so the result depends only on the shape. The
estimate is made at the cloud points and carried to the texels by nearest-neighbour blending.

For a cloud point ``p`` with unit normal ``n`` and cloud neighbours ``p_j, n_j`` within
``radius``, the normal curvature along the chord is
``k_j = dot(n - n_j, p - p_j) / |p - p_j|^2``: exactly ``1/R`` on a sphere of radius ``R``,
0 on a plane, positive where normals diverge (convex).
A weighted least-squares fit of ``dot(n - n_j, p - p_j) = H |p - p_j|^2`` over the
neighbourhood (weights ``1 - (d / radius)^2``) estimates the mean curvature ``H`` (1/stage
units) without the ``1/d`` noise of averaging the ``k_j`` themselves; the map stores
``tanh(radius * H)`` in [-1, 1]: a sphere of radius ``R`` gives ``tanh(radius / R)``, a sharp
90-degree edge gives about 0.5-0.8 within ``radius`` of it, a flat region exactly 0.

Neighbours whose normal faces away (``dot(n, n_j) <`` :data:`OPPOSITE_NORMAL_COS`) are the
other side of a thin plate, not part of the local surface, and are ignored.
"""

from __future__ import annotations

import numpy as np

from usdwear.kernels import fixedmath

#: target number of cloud points within ``radius`` of any surface point
NEIGHBOURS_TARGET = 96
#: the cloud never exceeds this many points (bounds time and memory on huge meshes)
MAX_CLOUD_POINTS = 200_000
#: ... nor more than this many per evaluated point
CLOUD_PER_QUERY = 8
#: ... and never has fewer (small meshes still get a dense enough cloud)
MIN_CLOUD_POINTS = 8_000
#: neighbours with normals more opposite than this (cosine) belong to another surface sheet
OPPOSITE_NORMAL_COS = -0.5
#: query points processed per KD-tree batch
QUERY_BATCH = 1 << 18
#: point pairs processed per batch (bounds memory)
PAIR_BATCH = 1 << 21
#: nearest cloud points blended into the value at a texel
INTERPOLATION_NEIGHBOURS = 4


def sample_surface(corner_positions, corner_normals, count: int, rng: np.random.Generator):
    """Area-uniform random points on a triangle soup.

    Parameters
    ----------
    corner_positions : (m, 3, 3) float
        Triangle corners.
    corner_normals : (m, 3, 3) float
        Unit shading normals per corner (interpolated and re-normalised at the samples).
    count : int
        Number of points.

    Returns
    -------
    points (count, 3) float64, normals (count, 3) float64
    """
    corners = np.asarray(corner_positions, dtype=np.float64)
    area = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    cumulative = np.cumsum(area)
    pick = np.searchsorted(cumulative, rng.random(count) * cumulative[-1], side="right")
    pick = np.minimum(pick, len(corners) - 1)
    s, t = rng.random(count), rng.random(count)
    root = np.sqrt(s)
    weights = np.stack([1.0 - root, root * (1.0 - t), root * t], axis=1)
    points = np.einsum("kc,kcd->kd", weights, corners[pick])
    normals = np.einsum("kc,kcd->kd", weights, np.asarray(corner_normals, np.float64)[pick])
    return points, _normalised(normals)


def _normalised(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.where(length > 0, length, 1.0)


def cloud_mean_curvature(cloud_points, cloud_normals, *, radius: float) -> np.ndarray:
    """(s,) float64 mean curvature estimate (1 / units) at every point of a surface cloud.

    ``cloud_points`` (s, 3) and unit ``cloud_normals`` (s, 3) sample the surface with
    area-uniform density (see module doc). Every pair closer than ``radius`` contributes to
    both its points (the fit terms are symmetric). Points with no usable neighbour get 0.
    """
    points = np.asarray(cloud_points, dtype=np.float64)
    from scipy.spatial import cKDTree  # imported when baking: a cached story change skips it

    pairs = cKDTree(points).query_pairs(radius, output_type="ndarray")
    # float32 relative to the centroid: half the bytes gathered, ample precision for a ratio
    local = (points - points.mean(axis=0)).astype(np.float32)
    normals = np.asarray(cloud_normals, dtype=np.float32)
    inverse_squared_radius = np.float32(1.0 / (radius * radius))
    numerator = np.zeros(len(points))
    denominator = np.zeros(len(points))
    for lo in range(0, len(pairs), PAIR_BATCH):
        a, b = pairs[lo : lo + PAIR_BATCH, 0], pairs[lo : lo + PAIR_BATCH, 1]
        chord = local[a] - local[b]
        normal_a, normal_b = normals[a], normals[b]
        squared = np.einsum("kd,kd->k", chord, chord)
        same_sheet = np.einsum("kd,kd->k", normal_a, normal_b) >= OPPOSITE_NORMAL_COS
        # smooth fall-off so points entering/leaving the ball do not make noise
        weight = np.where(same_sheet, 1.0 - squared * inverse_squared_radius, 0.0)
        along = np.einsum("kd,kd->k", normal_a - normal_b, chord)
        # least-squares fit of dot(dn, dp) = H |dp|^2 over the neighbourhood
        weighted_along, weighted_squared = weight * along, weight * squared
        for ends in (a, b):
            numerator += np.bincount(ends, weighted_along, minlength=len(points))
            denominator += np.bincount(ends, weighted_squared, minlength=len(points))
    return np.where(denominator > 0, numerator / np.maximum(denominator, 1e-300), 0.0)


def interpolate_cloud(points, normals, cloud_points, cloud_normals, values) -> np.ndarray:
    """(k,) float64 ``values`` of the cloud carried to ``points`` (k, 3) with normals (k, 3).

    Inverse-distance weights over the :data:`INTERPOLATION_NEIGHBOURS` nearest cloud points,
    times how much their normal agrees (the other face of a thin plate does not leak in).
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(cloud_points)
    count = min(INTERPOLATION_NEIGHBOURS, len(cloud_points))
    result = np.empty(len(points))
    for lo in range(0, len(points), QUERY_BATCH):
        hi = min(len(points), lo + QUERY_BATCH)
        query = np.asarray(points[lo:hi], dtype=np.float64)
        distance, index = tree.query(query, k=count, workers=-1)
        distance = distance.reshape(hi - lo, count)
        index = index.reshape(hi - lo, count)
        query_normals = np.asarray(normals[lo:hi], dtype=np.float64)
        agree = np.einsum("kd,kjd->kj", query_normals, cloud_normals[index])
        weight = np.clip(agree, 0.0, None) / (distance + 1e-12)
        total = weight.sum(axis=1)
        blended = (weight * values[index]).sum(axis=1) / np.maximum(total, 1e-300)
        result[lo:hi] = np.where(total > 0, blended, values[index[:, 0]])
    return result


class CurvatureCloud:
    """The mean curvature of a mesh, measured on a surface cloud once and then read at any
    surface points (:meth:`at`); arguments as :func:`surface_curvature`, ``query_count`` the
    number of points it will be read at (it caps the cloud's density)."""

    def __init__(
        self,
        corner_positions: np.ndarray,
        corner_normals: np.ndarray,
        query_count: int,
        *,
        radius: float,
        rng: np.random.Generator | int | None = 0,
    ):
        if not radius > 0:
            raise ValueError(f"radius = {radius!r}: must be a positive distance in stage units")
        self.radius = radius
        rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        corners = np.asarray(corner_positions, dtype=np.float64)
        area = (
            0.5
            * np.linalg.norm(
                np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
            ).sum()
        )
        self.collapsed = not area > 0
        if self.collapsed:
            # a collapsed mesh has no shape to measure (and every cloud point would pair up)
            return
        wanted = int(np.ceil(area * NEIGHBOURS_TARGET / (np.pi * radius * radius)))
        # no denser than the points asked for: a coarse map cannot show finer detail anyway
        ceiling = max(MIN_CLOUD_POINTS, min(MAX_CLOUD_POINTS, CLOUD_PER_QUERY * query_count))
        count = int(np.clip(wanted, MIN_CLOUD_POINTS, ceiling))
        self.points, self.normals = sample_surface(corners, corner_normals, count, rng)
        self.h = cloud_mean_curvature(self.points, self.normals, radius=radius)

    def at(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(k,) float32 ``tanh(radius * H)`` at ``points`` (k, 3) with unit ``normals``; each
        value depends on its own point only."""
        if self.collapsed:
            return np.zeros(len(points), dtype=np.float32)
        h = interpolate_cloud(points, normals, self.points, self.normals, self.h)
        return fixedmath.tanh(self.radius * h).astype(np.float32)


def surface_curvature(
    corner_positions: np.ndarray,
    corner_normals: np.ndarray,
    points: np.ndarray,
    normals: np.ndarray,
    *,
    radius: float,
    rng: np.random.Generator | int | None = 0,
) -> np.ndarray:
    """Signed, normalised curvature ``tanh(radius * H)`` at surface ``points``.

    Parameters
    ----------
    corner_positions : (m, 3, 3) float
        The mesh's triangle corners (stage units); any triangulation of the same surface gives
        the same result up to sampling noise.
    corner_normals : (m, 3, 3) float
        Unit shading normals per corner.
    points : (k, 3) float
        Where to evaluate (points on the surface, e.g. texel sample points).
    normals : (k, 3) float
        Unit shading normals at ``points``.
    radius : float
        Neighbourhood radius in stage units (> 0): features narrower than it are smoothed,
        edges show as bands about this wide.
    rng : numpy Generator or int seed
        Seeds the surface cloud.

    Returns
    -------
    (k,) float32 in [-1, 1]: > 0 convex, < 0 concave, 0 flat.
    """
    cloud = CurvatureCloud(corner_positions, corner_normals, len(points), radius=radius, rng=rng)
    return cloud.at(points, normals)
