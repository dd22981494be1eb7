"""Walkers on a route: lateral offsets, strides, feet on stair treads, hands on handrails.

Everything is in metres, world space, with ``up`` the stage's up axis. A route is resampled
every :data:`SAMPLE_SPACING`; the ground under it is found by casting down (``cast``, see
:class:`usdwear.traffic.surfaces.WalkedSurfaces`), and a jump in that ground of more than
:data:`MIN_RISE` is a stair nosing (located to a fraction of a millimetre by bisection).

Each walker keeps one lateral place in the lane, drawn from a normal distribution of
``width / 4`` that tightens and moves to the inside where the route turns (people cut the
inside of corners). Walkers stride about :data:`STEP_LENGTH` (left and right feet
alternating, :data:`STEP_WIDTH` apart, toes out). On a tread (a stretch between two nosings)
a walker places one foot with the ball of the foot :data:`NOSING_INSET` inside the nosing,
climbing and descending alike; the first step onto a landing does the same. All walkers of
a route are vectorised: arrays of shape ``(walkers, ...)``, no loop over walkers.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usdwear.kernels.fixedmath import arctan2, dot3, gaussian_filter1d, hypot
from usdwear.traffic.routes import Route

#: route resampling for the ground profile and the nosings, metres
SAMPLE_SPACING = 0.01
#: walker paths are resampled this coarsely (their offsets vary slowly), metres
WALKER_SPACING = 0.05
#: a jump of the ground under a route higher than this is a step (a nosing), metres
MIN_RISE = 0.04
#: a stretch between two nosings shorter than this is a tread (one foot on it), metres
MAX_TREAD = 0.6
#: bisection steps that locate a nosing between two samples (1 cm / 2**8 = 0.04 mm)
NOSING_BISECTIONS = 8
#: distance between successive footfalls (left, right, left ...): mean and spread, metres
STEP_LENGTH = (0.7, 0.06)
#: distance between the left and right foot's lines, metres
STEP_WIDTH = 0.1
#: the toes turn out from the walking direction by this much, degrees; plus a random yaw
TOE_OUT_DEGREES = 7.0
YAW_JITTER_DEGREES = 4.0
#: a footfall's lateral wobble about the walker's line, metres
LATERAL_JITTER = 0.02
#: on a tread, the ball of the foot sits this far inside the nosing: mean, spread, metres
NOSING_INSET = (0.07, 0.015)
NOSING_INSET_RANGE = (0.03, 0.12)
#: after stepping down onto a long flat stretch, the ball lands this far past the riser
LANDING_REACH = 0.3
#: foot frame (x forward, from the foot's centre): where the ball and the heel are, metres
BALL_OFFSET = 0.055
HEEL_OFFSET = -0.085
#: walkers' places in the lane: spread as a fraction of the lane width on a straight,
#: how much a turn tightens it, how far the place moves to the inside (fraction of width)
LANE_SPREAD = 0.25
TURN_TIGHTENING = 0.5
TURN_INSIDE_SHIFT = 0.25
#: a turn of this many radians per metre times the lane width counts as a full turn
TURN_GAIN = 1.5
#: the turn rate is smoothed over this length, metres
TURN_SMOOTHING = 0.3
#: grips of a hand along a handrail: mean spacing, spread, metres; wobble about the rail
GRIP_SPACING = (0.6, 0.1)
GRIP_JITTER = 0.01
#: walkers simulated per route at most; more walkers weigh each simulated one more
MAX_SIMULATED_WALKERS = 10_000

#: ``cast(points (k, 3) metres) -> (k,) height along up of the surface below, NaN: none``
Cast = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class Footsteps:
    """Footsteps of all walkers of a route.

    Attributes
    ----------
    centre : (k, 3) float64
        The foot's centre on the sole plane, world metres.
    forward : (k, 3) float64
        Unit horizontal direction the foot points to.
    weight : (k,) float64
        People each simulated footstep stands for.
    ball : (k, 3) float64
        The ball of the foot on the sole plane (``centre + BALL_OFFSET * forward``).
    missed : int
        Footsteps that found no surface below them (dropped).
    """

    centre: np.ndarray
    forward: np.ndarray
    weight: np.ndarray
    ball: np.ndarray
    missed: int


@dataclass(frozen=True, eq=False)
class HandContacts:
    """Grips of hands along a handrail: ``position`` (k, 3) metres, ``weight`` (k,)."""

    position: np.ndarray
    weight: np.ndarray


def walker_weights(total: float, cap: int = MAX_SIMULATED_WALKERS) -> np.ndarray:
    """(n,) people each simulated walker stands for, for ``total`` people (walkers x days).

    Up to ``cap`` people each one is simulated (the last one weighs the fraction); beyond,
    ``cap`` walkers share the total evenly. The simulated walkers are always the first ones
    of the route's seeded stream, so more people never lowers a texel's contacts.
    """
    if total <= 0:
        return np.zeros(0)
    if total > cap:
        return np.full(cap, total / cap)
    count = math.ceil(total)
    weights = np.ones(count)
    weights[-1] = total - (count - 1)
    return weights


def route_rng(seed: int, route_path: str) -> np.random.Generator:
    """The route's own random stream: adding a route does not change the others."""
    return np.random.default_rng([int(seed) & 0xFFFFFFFF, zlib.crc32(route_path.encode())])


def horizontal_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit horizontal axes ``(e1, e2)`` with ``e1 x e2 = up``."""
    up = np.asarray(up, dtype=np.float64)
    helper = np.eye(3)[int(np.argmin(np.abs(up)))]
    e1 = np.cross(helper, up)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(up, e1)


def _horizontal(vectors: np.ndarray, up: np.ndarray) -> np.ndarray:
    return vectors - dot3(vectors, up)[..., None] * up


def _unit(vectors: np.ndarray) -> np.ndarray:
    length = np.linalg.norm(vectors, axis=-1, keepdims=True)
    return vectors / np.maximum(length, 1e-12)


@dataclass(frozen=True, eq=False)
class _Track:
    """A route resampled: ``s`` (m,) horizontal arc length, ``centre`` (m, 3), ``width``
    (m,), ``forward`` and ``left`` (m, 3) unit horizontal vectors."""

    s: np.ndarray
    centre: np.ndarray
    width: np.ndarray
    forward: np.ndarray
    left: np.ndarray

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Centre, forward and left at arc lengths ``s`` (any shape)."""
        flat = np.ravel(s)
        centre = np.stack([np.interp(flat, self.s, self.centre[:, a]) for a in range(3)], -1)
        forward = np.stack([np.interp(flat, self.s, self.forward[:, a]) for a in range(3)], -1)
        left = np.stack([np.interp(flat, self.s, self.left[:, a]) for a in range(3)], -1)
        shape = np.shape(s) + (3,)
        return centre.reshape(shape), _unit(forward).reshape(shape), _unit(left).reshape(shape)


def resample(route: Route, up: np.ndarray, spacing: float = SAMPLE_SPACING) -> _Track:
    """The route every ``spacing`` metres of horizontal length (its ends included)."""
    points = route.points
    steps = _horizontal(np.diff(points, axis=0), up)
    lengths = np.linalg.norm(steps, axis=1)
    if not lengths.sum() > 0:
        # a vertical route has no walking direction
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    knots = np.concatenate([[0.0], np.cumsum(lengths)])
    count = max(2, int(math.ceil(knots[-1] / spacing)) + 1)
    s = np.linspace(0.0, knots[-1], count)
    centre = np.stack([np.interp(s, knots, points[:, a]) for a in range(3)], -1)
    width = np.interp(s, knots, route.widths)
    forward = _unit(_horizontal(np.gradient(centre, s, axis=0), up))
    left = _unit(np.cross(up, forward))
    return _Track(s, centre, width, forward, left)


def find_nosings(track: _Track, up: np.ndarray, cast: Cast) -> tuple[np.ndarray, np.ndarray]:
    """``(s, direction)`` of every step of the ground under the route: arc length (j,) of
    the nosing and +1 where the ground rises along the route, -1 where it drops."""
    ground = cast(track.centre)
    rise = np.diff(ground)
    jump = np.flatnonzero(np.abs(rise) > MIN_RISE)  # NaN compares False: gaps are no step
    if len(jump) == 0:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    low, high = track.s[jump], track.s[jump + 1]
    before, after = ground[jump], ground[jump + 1]
    for _ in range(NOSING_BISECTIONS):
        middle = 0.5 * (low + high)
        height = cast(track.at(middle)[0])
        # NaN (a gap at the nosing): keep the lower half, the nosing is past it
        near_before = ~(np.abs(height - before) > np.abs(height - after))
        low = np.where(near_before, middle, low)
        high = np.where(near_before, high, middle)
    return 0.5 * (low + high), np.sign(after - before).astype(np.int64)


def lane_profile(track: _Track, up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean, spread)`` (m,) of walkers' lateral places (metres, + = left of the route).

    A straight gives mean 0 and spread ``LANE_SPREAD * width``; a turn moves the mean to
    the inside and tightens the spread, in proportion to how sharp the turn is for the lane.
    """
    e1, e2 = horizontal_basis(up)
    heading = np.unwrap(arctan2(dot3(track.forward, e2), dot3(track.forward, e1)))
    rate = np.gradient(heading, track.s) if len(track.s) > 1 else np.zeros(1)
    spacing = track.s[1] - track.s[0] if len(track.s) > 1 else 1.0
    rate = gaussian_filter1d(rate, TURN_SMOOTHING / max(spacing, 1e-9), mode="nearest")
    turn = np.clip(np.abs(rate) * track.width * TURN_GAIN, 0.0, 1.0)
    mean = np.sign(rate) * turn * TURN_INSIDE_SHIFT * track.width
    spread = LANE_SPREAD * track.width * (1.0 - TURN_TIGHTENING * turn)
    return mean, spread


def _row_interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """Row-wise ``np.interp``: ``x`` (n, k), ``xp`` (n, m) non-decreasing rows, ``fp`` (m,)
    shared values or (n, m)."""
    n, m = xp.shape
    shift = (np.nanmax(xp) + 1.0) * np.arange(n)[:, None]
    values = np.broadcast_to(fp, (n, m)).ravel()
    return np.interp((x + shift).ravel(), (xp + shift).ravel(), values).reshape(x.shape)


def _run_footfalls(start, end, before, after, tread, step, inset, rng):
    """Ball positions (n, k) along each walker's path in one stretch ``[start, end]`` (n,),
    NaN where a walker has fewer footfalls. ``before``/``after``: the step at either end
    (+1 up, -1 down, 0 none)."""
    n = len(start)
    if tread:
        if before > 0:
            ball = start + inset
        elif after < 0:
            ball = end - inset
        else:
            ball = 0.5 * (start + end)
        return np.where(ball <= end, ball, np.nan)[:, None]
    backwards = before == 0 and after < 0
    if before > 0:
        first = start + inset
    elif before < 0:
        first = start + LANDING_REACH
    elif backwards:
        first = end - inset
    else:
        first = start + rng.uniform(0.0, 1.0, n) * step
    span = (first - start) if backwards else (end - first)
    count = int(np.max(np.floor(np.maximum(span, -1.0) / step), initial=-1.0)) + 1
    if count <= 0:
        return np.full((n, 0), np.nan)
    index = np.arange(count)[None, :]
    ball = first[:, None] + (-1 if backwards else 1) * index * step[:, None]
    inside = (ball >= start[:, None] - 1e-9) & (ball <= end[:, None] + 1e-9)
    ball = np.where(inside, ball, np.nan)
    return ball[:, ::-1] if backwards else ball


def plan_footsteps(route: Route, weights: np.ndarray, up, cast: Cast, rng) -> Footsteps:
    """Footsteps of ``len(weights)`` walkers on ``route`` (see the module docstring)."""
    up = np.asarray(up, dtype=np.float64)
    n = len(weights)
    track = resample(route, up)
    nosing_s, nosing_dir = find_nosings(track, up, cast)
    mean, spread = lane_profile(track, up)
    # each walker's place in the lane and its path, on a coarse grid of the route
    coarse = np.unique(np.concatenate([np.arange(0.0, track.s[-1], WALKER_SPACING), track.s[-1:]]))
    place = rng.standard_normal(n)
    step = np.clip(rng.normal(STEP_LENGTH[0], STEP_LENGTH[1], n), 0.45, 1.0)
    first_side = rng.integers(0, 2, n)
    half_width = 0.5 * np.interp(coarse, track.s, track.width)
    offset = np.interp(coarse, track.s, mean) + np.interp(coarse, track.s, spread) * place[:, None]
    offset = np.clip(offset, -half_width, half_width)  # (n, m)
    centre, _, left = track.at(coarse)
    # each walker's path in the horizontal plane, (e1, e2) coordinates: (n, m) each
    e1, e2 = horizontal_basis(up)
    path_1 = dot3(centre, e1)[None] + offset * dot3(left, e1)[None]
    path_2 = dot3(centre, e2)[None] + offset * dot3(left, e2)[None]
    length = hypot(np.diff(path_1, axis=1), np.diff(path_2, axis=1))
    walked = np.concatenate([np.zeros((n, 1)), np.cumsum(length, axis=1)], axis=1)  # (n, m)
    del path_1, path_2, length
    # stretch ends in each walker's own walked length
    ends_s = np.concatenate([[0.0], nosing_s, [track.s[-1]]])
    ends = np.stack([np.interp(e, coarse, np.arange(len(coarse))) for e in ends_s], -1)
    low = np.floor(ends).astype(np.int64).clip(0, len(coarse) - 1)
    high = np.minimum(low + 1, len(coarse) - 1)
    frac = ends - low
    ends_walked = walked[:, low] * (1 - frac) + walked[:, high] * frac  # (n, j + 2)
    steps_dir = np.concatenate([[0], nosing_dir, [0]])
    balls = []
    for r in range(len(ends_s) - 1):
        inset = np.clip(rng.normal(*NOSING_INSET, n), *NOSING_INSET_RANGE)
        tread = (0 < r < len(ends_s) - 2) and (ends_s[r + 1] - ends_s[r] < MAX_TREAD)
        balls.append(
            _run_footfalls(
                ends_walked[:, r],
                ends_walked[:, r + 1],
                steps_dir[r],
                steps_dir[r + 1],
                tread,
                step,
                inset,
                rng,
            )  # fmt: skip
        )
    ball_walked = np.concatenate(balls, axis=1)
    valid = np.isfinite(ball_walked)
    side = np.where((np.cumsum(valid, axis=1) + first_side[:, None]) % 2 == 0, 1.0, -1.0)
    ball_s = _row_interp(np.where(valid, ball_walked, 0.0), walked, coarse)
    walker_offset = _row_interp(ball_s, np.broadcast_to(coarse, walked.shape), offset)
    ball_s, walker_offset, side = ball_s[valid], walker_offset[valid], side[valid]
    weight = np.broadcast_to(weights[:, None], valid.shape)[valid]
    count = len(ball_s)
    at_centre, forward, left = track.at(ball_s)
    lateral = walker_offset + side * 0.5 * STEP_WIDTH + rng.normal(0, LATERAL_JITTER, count)
    yaw = np.radians(side * TOE_OUT_DEGREES + rng.normal(0.0, YAW_JITTER_DEGREES, count))
    forward = np.cos(yaw)[:, None] * forward + np.sin(yaw)[:, None] * left
    ball = at_centre + lateral[:, None] * left
    heel = ball + (HEEL_OFFSET - BALL_OFFSET) * forward
    sole = np.fmax(cast(ball), cast(heel))  # the foot rests on the higher support
    hit = np.isfinite(sole)
    ball = ball[hit] + (sole[hit] - dot3(ball[hit], up))[:, None] * up
    forward = forward[hit]
    return Footsteps(
        centre=ball - BALL_OFFSET * forward,
        forward=forward,
        weight=weight[hit],
        ball=ball,
        missed=int((~hit).sum()),
    )


def plan_grips(route: Route, weights: np.ndarray, up, rng) -> HandContacts:
    """Hand grips of ``len(weights)`` walkers along a handrail ``route``."""
    up = np.asarray(up, dtype=np.float64)
    n = len(weights)
    points = route.points
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    spacing = np.clip(rng.normal(*GRIP_SPACING, n), 0.2, 1.5)
    count = int(np.ceil(knots[-1] / spacing.min())) + 1
    along = (rng.uniform(0, 1, n)[:, None] + np.arange(count)[None, :]) * spacing[:, None]
    valid = along <= knots[-1]
    along = along[valid]
    weight = np.broadcast_to(weights[:, None], valid.shape)[valid]
    position = np.stack([np.interp(along, knots, points[:, a]) for a in range(3)], -1)
    position += rng.normal(0.0, GRIP_JITTER, position.shape)
    return HandContacts(position=position, weight=weight)
