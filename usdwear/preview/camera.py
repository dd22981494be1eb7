"""Preview cameras: a pinhole (or orthographic) camera as arrays, and the rays it shoots.

A :class:`ViewCamera` comes either from a ``UsdGeom.Camera`` prim (:func:`camera_from_prim`,
through ``GetCamera().frustum`` so film back, focal length, projection and the world
transform are read the way USD defines them) or from :func:`frame_bounds`, which looks at a
box from a three-quarter view above it, with "up" taken from the stage (Y or Z).

Ray generation (:func:`primary_rays`) is a pure array kernel: pixel ``(row, col)`` with row 0
at the top of the image, ``samples`` stratified positions per pixel, deterministic for a seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usdwear.errors import UsdwearError

#: vertical field of view of the automatic camera, degrees
AUTO_VERTICAL_FOV_DEGREES = 30.0
#: three-quarter view: azimuth from the stage's front axis towards its right axis, degrees
AUTO_AZIMUTH_DEGREES = 35.0
#: three-quarter view: elevation above the horizon, degrees
AUTO_ELEVATION_DEGREES = 25.0
#: margin around the framed box (1 = its corners touch the frame)
AUTO_FRAME_MARGIN = 1.08


class CameraError(UsdwearError):
    """A camera prim cannot be used for the preview."""

    exit_code = 2


@dataclass(frozen=True)
class ViewCamera:
    """A camera in world space.

    Attributes
    ----------
    position : (3,) float64
        Eye point, world space, stage units.
    basis : (3, 3) float64
        Columns are the camera's right, up and backward axes in world space (it looks along
        ``-basis[:, 2]``), orthonormal.
    window : (4,) float64
        ``(left, right, bottom, top)`` of the image on the plane one unit in front of the eye
        (perspective), or in stage units (orthographic), as ``Gf.Frustum`` defines it.
    orthographic : bool
    """

    position: np.ndarray
    basis: np.ndarray
    window: np.ndarray
    orthographic: bool = False

    @property
    def forward(self) -> np.ndarray:
        """(3,) float64 unit viewing direction."""
        return -self.basis[:, 2]

    def fitted(self, aspect: float) -> ViewCamera:
        """The camera with its window widened (never cropped) to ``aspect`` = width / height."""
        left, right, bottom, top = (float(x) for x in self.window)
        width, height = right - left, top - bottom
        cx, cy = (left + right) / 2, (bottom + top) / 2
        if width / height < aspect:
            width = height * aspect
        else:
            height = width / aspect
        window = np.array([cx - width / 2, cx + width / 2, cy - height / 2, cy + height / 2])
        return ViewCamera(self.position, self.basis, window, self.orthographic)


def look_at(position, target, up, *, vertical_fov_degrees: float, aspect: float) -> ViewCamera:
    """Perspective camera at ``position`` looking at ``target`` with ``up`` roughly upwards.

    ``position``, ``target``, ``up`` : (3,) float; ``aspect`` = width / height.
    """
    position = np.asarray(position, np.float64)
    back = position - np.asarray(target, np.float64)
    back /= np.linalg.norm(back)
    right = np.cross(np.asarray(up, np.float64), back)
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: any horizontal right will do
        right = np.cross(_any_perpendicular(back), back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    half_height = math.tan(math.radians(vertical_fov_degrees) / 2)
    half_width = half_height * aspect
    window = np.array([-half_width, half_width, -half_height, half_height])
    return ViewCamera(position, np.stack([right, true_up, back], axis=1), window)


def _any_perpendicular(vector: np.ndarray) -> np.ndarray:
    axis = np.eye(3)[int(np.argmin(np.abs(vector)))]
    perpendicular = np.cross(vector, axis)
    return perpendicular / np.linalg.norm(perpendicular)


def stage_axes(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(front, right)`` unit axes of a stage whose up is ``up`` (3,).

    Right is +X (as in USD's front views); front = right x up: +Z for Y-up, -Y for Z-up.
    """
    up = np.asarray(up, np.float64) / np.linalg.norm(up)
    right = np.array([1.0, 0.0, 0.0])
    right = right - up * np.dot(right, up)
    if np.linalg.norm(right) < 1e-9:
        right = _any_perpendicular(up)
    right /= np.linalg.norm(right)
    front = np.cross(right, up)
    return front, right


def frame_bounds(
    lower,
    upper,
    up,
    *,
    aspect: float,
    vertical_fov_degrees: float = AUTO_VERTICAL_FOV_DEGREES,
    azimuth_degrees: float = AUTO_AZIMUTH_DEGREES,
    elevation_degrees: float = AUTO_ELEVATION_DEGREES,
) -> ViewCamera:
    """A three-quarter-view camera whose frame holds the box ``[lower, upper]``.

    Parameters
    ----------
    lower, upper : (3,) float
        World-space box, stage units (any unit: framing is scale-invariant).
    up : (3,) float
        The stage's up vector (``usdwear.usd.stage.stage_up_axis``).
    aspect : float
        Image width / height.

    The eye looks at the box centre from ``azimuth`` (from the stage's front axis towards its
    right axis) and ``elevation`` (above the horizon), at the smallest distance at which all
    eight corners of the box project inside the frame shrunk by :data:`AUTO_FRAME_MARGIN`.
    """
    lower, upper = np.asarray(lower, np.float64), np.asarray(upper, np.float64)
    centre = (lower + upper) / 2
    front, right = stage_axes(up)
    up = np.asarray(up, np.float64) / np.linalg.norm(up)
    azimuth, elevation = math.radians(azimuth_degrees), math.radians(elevation_degrees)
    direction = (
        math.cos(elevation) * (math.cos(azimuth) * front + math.sin(azimuth) * right)
        + math.sin(elevation) * up
    )
    oriented = look_at(
        centre + direction, centre, up, vertical_fov_degrees=vertical_fov_degrees, aspect=aspect
    )
    corners = np.array(np.meshgrid(*zip(lower, upper, strict=True))).reshape(3, -1).T
    local = (corners - centre) @ oriented.basis  # camera axes: right, up, back
    tan_v = math.tan(math.radians(vertical_fov_degrees) / 2) / AUTO_FRAME_MARGIN
    tan_h = tan_v * aspect
    needed = local[:, 2] + np.maximum(np.abs(local[:, 0]) / tan_h, np.abs(local[:, 1]) / tan_v)
    extent = max(float(np.linalg.norm(upper - lower)), 1e-12)
    # never inside the box: keep the eye past its nearest corner
    distance = max(float(needed.max()), float(local[:, 2].max()) + 1e-3 * extent)
    return ViewCamera(centre + direction * distance, oriented.basis, oriented.window)


def camera_from_prim(prim, *, aspect: float, time=None) -> ViewCamera:
    """The preview camera of a ``UsdGeom.Camera`` prim, window widened to ``aspect``.

    Raises
    ------
    CameraError
        If ``prim`` is not a valid Camera prim.
    """
    from pxr import Gf, Usd, UsdGeom

    if not prim or not prim.IsA(UsdGeom.Camera):
        kind = prim.GetTypeName() if prim else "nothing"
        path = prim.GetPath() if prim else "?"
        raise CameraError(
            f"<{path}> is {kind or 'an untyped prim'}, not a Camera; pass a UsdGeom.Camera "
            "prim to --camera or omit it for automatic framing"
        )
    frustum = UsdGeom.Camera(prim).GetCamera(time or Usd.TimeCode.Default()).frustum
    # Gf uses row vectors: world = camera * matrix; rows of the rotation are camera axes
    matrix = Gf.Matrix4d().SetRotate(frustum.GetRotation())
    basis = np.array([[matrix[i][j] for j in range(3)] for i in range(3)], np.float64).T
    window = frustum.GetWindow()
    lo, hi = window.GetMin(), window.GetMax()
    camera = ViewCamera(
        position=np.array(frustum.GetPosition(), np.float64),
        basis=basis,
        window=np.array([lo[0], hi[0], lo[1], hi[1]], np.float64),
        orthographic=frustum.GetProjectionType() == Gf.Frustum.Orthographic,
    )
    return camera.fitted(aspect)


def pixel_offsets(samples: int, count: int, rng: np.random.Generator) -> np.ndarray:
    """Stratified sub-pixel positions: (count, samples, 2) float64 in [0, 1).

    One sample is the pixel centre. More use n-rooks stratification: sample ``i`` lies in
    stratum ``i`` of x and in stratum ``perm[i]`` of y (a random permutation per pixel), jittered
    inside its cell, so each axis is evenly covered.
    """
    if samples == 1:
        return np.full((count, 1, 2), 0.5)
    strata = np.arange(samples, dtype=np.float64)
    perm = np.argsort(rng.random((count, samples)), axis=1)
    jitter = rng.random((count, samples, 2))
    x = (strata[None, :] + jitter[:, :, 0]) / samples
    y = (perm + jitter[:, :, 1]) / samples
    return np.stack([x, y], axis=2)


def primary_rays(
    camera: ViewCamera,
    width: int,
    height: int,
    rows: range,
    offsets: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Camera rays through the pixels of ``rows``.

    Parameters
    ----------
    camera : ViewCamera
        Its window must already match ``width / height`` (:meth:`ViewCamera.fitted`).
    width, height : int
        Image size in pixels.
    rows : range
        Image rows (0 = top) to shoot, contiguous.
    offsets : (len(rows) * width, samples, 2) float
        Sub-pixel positions in [0, 1) (x right, y down), from :func:`pixel_offsets`.

    Returns
    -------
    origins, directions : (len(rows) * width * samples, 3) float32
        Pixel-major then sample order. Directions are unit length.
    """
    row_index, col_index = np.meshgrid(
        np.arange(rows.start, rows.stop, dtype=np.float64),
        np.arange(width, dtype=np.float64),
        indexing="ij",
    )
    px = (col_index.reshape(-1, 1) + offsets[:, :, 0]).reshape(-1) / width
    py = (row_index.reshape(-1, 1) + offsets[:, :, 1]).reshape(-1) / height
    left, right, bottom, top = camera.window
    x = left + px * (right - left)
    y = top - py * (top - bottom)
    count = len(x)
    basis = camera.basis
    if camera.orthographic:
        origins = camera.position[None, :] + x[:, None] * basis[:, 0] + y[:, None] * basis[:, 1]
        directions = np.broadcast_to(-basis[:, 2], (count, 3))
    else:
        origins = np.broadcast_to(camera.position, (count, 3))
        directions = x[:, None] * basis[:, 0] + y[:, None] * basis[:, 1] - basis[:, 2]
        directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return (
        np.ascontiguousarray(origins, np.float32),
        np.ascontiguousarray(directions, np.float32),
    )
