"""Contacts per square metre at surface points: footprints and hand grips, in world units.

A footstep is a shoe-sized footprint (about 0.1 x 0.28 m) weighted by pressure: a sum of
:data:`FOOT_BLOBS`, Gaussians placed in the footstep's own frame (heel, arch, ball, toes),
whose weights add up to one contact. A grip is one rounder Gaussian. Each Gaussian is
horizontal (spread ``sigma`` along the ground) times a vertical falloff from the plane it
presses on (``sigma_up``): a tread under a foot takes it whole, the riser a few centimetres
above or below takes a little (toe and heel scuffs), a tread 17 cm lower nothing.

The sum over every contact is not evaluated pair by pair (that grows with walkers x texels
per footprint). Contacts that press on one plane, a *level* (heights within
:data:`LEVEL_STEP`), are splatted bilinearly into a horizontal grid of :data:`GRID_CELL`
metres and blurred with the Gaussian (scipy.ndimage, separable); a surface point reads every
level within reach bilinearly, times the vertical falloff. The cost grows with the walked
area, not with the walkers; a grid cell is a third of the Gaussian's sigma (and the blur
makes up for the bilinear steps), so the result matches the pair-by-pair sum to about one
per cent.

Usage is ``1 - exp(-contacts / CONTACTS_SCALE)``: monotonic in contacts, so more walkers or
days always mean more usage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdwear.kernels import fixedmath
from usdwear.traffic.defaults import CONTACTS_SCALE
from usdwear.traffic.walkers import horizontal_basis

#: footprint Gaussians in the foot frame: (forward, left, weight); forward from the foot's
#: centre (the heel is at -0.085 m, the ball at +0.055 m), weights sum to 1 (pressure)
FOOT_BLOBS = (
    (-0.085, 0.0, 0.38),  # heel
    (-0.02, -0.01, 0.07),  # outer arch
    (0.055, 0.005, 0.42),  # ball
    (0.11, 0.0, 0.13),  # toes
)
#: horizontal and vertical spread of a footprint Gaussian, metres
FOOT_SIGMA = 0.028
FOOT_SIGMA_UP = 0.015
#: horizontal and vertical spread of a hand grip, metres
HAND_SIGMA = 0.035
HAND_SIGMA_UP = 0.035
#: contacts whose planes are closer than this share a level, metres
LEVEL_STEP = 0.01
#: grid cell of a level, as a fraction of its Gaussian's sigma
GRID_CELL = 1.0 / 3.0
#: Gaussians are cut at this many sigma (horizontally and vertically)
TRUNCATE = 4.0


@dataclass(frozen=True, eq=False)
class Contacts:
    """Gaussian contacts of one kind: centres (k, 3) metres, weights (k,), spreads (m)."""

    centre: np.ndarray
    weight: np.ndarray
    sigma: float
    sigma_up: float


def footprint_contacts(centre, forward, weight, up) -> Contacts:
    """The footprint Gaussians of footsteps: ``centre`` (k, 3) on the sole plane, unit
    horizontal ``forward`` (k, 3), ``weight`` (k,) people per footstep."""
    centre = np.asarray(centre, dtype=np.float64).reshape(-1, 3)
    forward = np.asarray(forward, dtype=np.float64).reshape(-1, 3)
    left = np.cross(np.asarray(up, dtype=np.float64), forward)
    points, weights = [], []
    for along, across, share in FOOT_BLOBS:
        points.append(centre + along * forward + across * left)
        weights.append(np.asarray(weight, dtype=np.float64) * share)
    return Contacts(np.concatenate(points), np.concatenate(weights), FOOT_SIGMA, FOOT_SIGMA_UP)


def grip_contacts(position, weight) -> Contacts:
    """Hand grips: ``position`` (k, 3) metres on the rail, ``weight`` (k,)."""
    position = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    return Contacts(position, np.asarray(weight, np.float64), HAND_SIGMA, HAND_SIGMA_UP)


@dataclass(frozen=True, eq=False)
class _Level:
    height: float
    origin: np.ndarray  # (2,) grid corner (a, b) metres
    cell: float
    density: np.ndarray  # (na, nb) contacts per m^2 on the level's plane
    sigma_up: float


class ContactField:
    """Contacts per square metre anywhere, from any number of :class:`Contacts`.

    Parameters
    ----------
    contacts : iterable of Contacts
    up : (3,) unit world up
    """

    def __init__(self, contacts, up):
        self.up = np.asarray(up, dtype=np.float64)
        self._e1, self._e2 = horizontal_basis(self.up)
        self.levels: list[_Level] = []
        for group in contacts:
            if len(group.weight):
                self._add(group)
        self.levels.sort(key=lambda level: level.height)

    def _coordinates(self, points: np.ndarray):
        dot = fixedmath.dot3
        return dot(points, self._e1), dot(points, self._e2), dot(points, self.up)

    def _add(self, group: Contacts) -> None:
        a, b, h = self._coordinates(group.centre)
        key = np.round(h / LEVEL_STEP).astype(np.int64)
        key -= key.min(initial=0)
        if key.max(initial=0) < np.iinfo(np.int16).max:
            key = key.astype(np.int16)  # numpy sorts small integers stably by radix
        order = np.argsort(key, kind="stable")
        sorted_keys = key[order]
        bounds = np.concatenate([[0], np.flatnonzero(np.diff(sorted_keys)) + 1, [len(order)]])
        cell = group.sigma * GRID_CELL
        margin = TRUNCATE * group.sigma
        # the bilinear splat and the bilinear read each blur by a variance of cell^2 / 6:
        # the grid's own Gaussian is narrower by as much, so the sum keeps ``sigma``
        blur = np.sqrt(group.sigma**2 - cell**2 / 3.0)
        for index in range(len(bounds) - 1):
            members = order[bounds[index] : bounds[index + 1]]
            weight = group.weight[members]
            if not weight.sum() > 0:
                continue
            la, lb = a[members], b[members]
            origin = np.array([la.min() - margin, lb.min() - margin])
            shape = (
                int(np.ceil((la.max() + margin - origin[0]) / cell)) + 2,
                int(np.ceil((lb.max() + margin - origin[1]) / cell)) + 2,
            )
            grid = _bilinear_splat((la - origin[0]) / cell, (lb - origin[1]) / cell, weight, shape)
            grid = fixedmath.gaussian_filter(grid, blur / cell, mode="constant", truncate=TRUNCATE)
            self.levels.append(
                _Level(
                    height=float(np.mean(h[members])),
                    origin=origin,
                    cell=cell,
                    density=grid / cell**2,
                    sigma_up=group.sigma_up,
                )
            )

    def density(self, points: np.ndarray) -> np.ndarray:
        """(k,) float64 contacts per square metre at surface ``points`` (k, 3), metres."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        out = np.zeros(len(points))
        if not self.levels or not len(points):
            return out
        a, b, h = self._coordinates(points)
        order = np.argsort(h, kind="stable")
        sorted_h = h[order]
        for level in self.levels:
            reach = TRUNCATE * level.sigma_up
            first, last = np.searchsorted(sorted_h, [level.height - reach, level.height + reach])
            if first == last:
                continue
            candidates = order[first:last]
            ga = (a[candidates] - level.origin[0]) / level.cell
            gb = (b[candidates] - level.origin[1]) / level.cell
            na, nb = level.density.shape
            inside = (ga >= 0) & (ga < na - 1) & (gb >= 0) & (gb < nb - 1)
            if not inside.any():
                continue
            candidates, ga, gb = candidates[inside], ga[inside], gb[inside]
            falloff = fixedmath.exp(-0.5 * ((h[candidates] - level.height) / level.sigma_up) ** 2)
            out[candidates] += _bilinear_sample(level.density, ga, gb) * falloff
        return out


def _bilinear_splat(ga, gb, weight, shape) -> np.ndarray:
    """(na, nb) grid of ``weight`` spread bilinearly at fractional cells ``(ga, gb)``."""
    ia, ib = np.floor(ga).astype(np.int64), np.floor(gb).astype(np.int64)
    fa, fb = ga - ia, gb - ib
    grid = np.zeros(shape[0] * shape[1])
    for da, db, share in (
        (0, 0, (1 - fa) * (1 - fb)),
        (1, 0, fa * (1 - fb)),
        (0, 1, (1 - fa) * fb),
        (1, 1, fa * fb),
    ):
        flat = (ia + da) * shape[1] + (ib + db)
        grid += np.bincount(flat, weights=weight * share, minlength=grid.size)
    return grid.reshape(shape)


def _bilinear_sample(grid, ga, gb) -> np.ndarray:
    ia, ib = np.floor(ga).astype(np.int64), np.floor(gb).astype(np.int64)
    fa, fb = ga - ia, gb - ib
    return (
        grid[ia, ib] * (1 - fa) * (1 - fb)
        + grid[ia + 1, ib] * fa * (1 - fb)
        + grid[ia, ib + 1] * (1 - fa) * fb
        + grid[ia + 1, ib + 1] * fa * fb
    )


def usage_from_contacts(contacts: np.ndarray, scale: float = CONTACTS_SCALE) -> np.ndarray:
    """Usage in [0, 1): ``1 - exp(-contacts / scale)``, contacts per square metre."""
    return -fixedmath.expm1(-np.maximum(np.asarray(contacts, dtype=np.float64), 0.0) / scale)
