"""Look before driving into space the cameras have not seen for a while (issue "A dynamic world").

The rig sees 80 degrees ahead. A walker that came up beside the robot while it stood or turned on
the spot was never in view, and a robot that then drives off on a curve closes in on it. The
agent keeps, per map cell, the time the cell was last inside the view (:func:`mark_in_view`);
before a command drives forward, :func:`stale_closing` finds the cells its arc closes in on and
comes within ``margin`` of that were not in view for ``max_age``. Then the robot turns until they
are (:func:`look_command`) and only drives once a frame has seen them.

A cell counts as in view when it lies within the rig's horizontal field of view and within
``reach`` of the robot's centre, whatever stands before it: a surface nearer than the cell is a
reading the arc check keeps the robot from, and a body nearer than stereo ranges hides the floor
(:func:`spinoza.perception.stereo.blind_columns`).

Units: metres, seconds, radians; points in the odometry frame, bearings in the robot frame.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from spinoza.geometry import Pose2, unicycle_arc, wrap_angles
from spinoza.mapping.grid import Growth, axis_index, axis_position
from spinoza.mapping.tracking import Track
from spinoza.navigation.control import ARC_TIMES, Command, ControlConfig, turn_rate
from spinoza.validation import require_positive

NEVER = -math.inf  # the last-in-view time of a cell never in view
# rad inside the view's edge at which a looked-for cell counts as brought into view
VIEW_EDGE_MARGIN = math.radians(5.0)
# a look turns this many times faster than the follower's turn gain, up to its turn limit: a look
# that takes as long as max_age never ends
LOOK_GAIN = 3.0
# a lost track (one not seen lately) may since have walked at this speed (m/s, a brisk walk) with a
# body this large (m, its radius) to this far at most (m) from where it was seen
WALKER_SPEED = 1.0
WALKER_BODY = 0.3
LOST_REACH_MAX = 2.0
# m: a cell the arc brings no nearer than this closer than it is now is not closed in on
CLOSING_EPSILON = 0.02


@dataclass(frozen=True)
class LookConfig:
    """``max_age`` (s): a cell not in view for longer is stale; ``margin`` (m) beyond the robot's
    radius within which the arc must not pass a stale cell; ``reach`` (m): how far from the robot's
    centre a cell inside the view counts as seen; ``mover_memory`` (s) and ``mover_reach`` (m): the
    robot looks only within ``mover_memory`` of having seen a confirmed track (something where the
    map had seen free space) within ``mover_reach`` of where it is now (a look costs time: where
    nothing moves, nothing comes up unseen)."""

    max_age: float = 4.0
    margin: float = 0.10
    reach: float = 1.0
    mover_memory: float = 10.0
    mover_reach: float = 4.0

    def __post_init__(self) -> None:
        require_positive(
            {
                "max_age": self.max_age,
                "margin": self.margin,
                "reach": self.reach,
                "mover_memory": self.mover_memory,
                "mover_reach": self.mover_reach,
            },
            "number",
        )

    def wary(self, pose: Pose2, now: float, mover: tuple[float, float, float] | None) -> bool:
        """Whether to look at all: ``mover`` is (time s, x m, y m) of the last confirmed track seen."""
        if mover is None:
            return False
        time, x, y = mover
        return now - time <= self.mover_memory and math.hypot(x - pose.x, y - pose.y) <= self.mover_reach


@dataclass(frozen=True)
class LastInView:
    """When each map cell was last inside the view: ``time`` float64[R, C] (s, the agent's clock;
    :data:`NEVER` for never), ``resolution`` (m per cell) and ``origin`` (m, cell (0, 0)'s lower-left
    corner), the occupancy grid's."""

    time: np.ndarray
    resolution: float
    origin: tuple[float, float]

    @classmethod
    def never(cls, shape: tuple[int, int], resolution: float, origin: tuple[float, float]) -> LastInView:
        return cls(np.full(shape, NEVER), resolution, origin)

    def window(self, x: float, y: float, reach: float) -> tuple[slice, slice, np.ndarray, np.ndarray]:
        """The cells within ``reach`` (m) of (x, y) in x and y: their row and column slices and the
        centres' x (float64[C']) and y (float64[R']) (m)."""
        rows, cols = self.time.shape
        (ox, oy), res = self.origin, self.resolution
        c0 = max(0, int(axis_index(x - reach, ox, res)))
        c1 = min(cols, int(axis_index(x + reach, ox, res)) + 1)
        r0 = max(0, int(axis_index(y - reach, oy, res)))
        r1 = min(rows, int(axis_index(y + reach, oy, res)) + 1)
        xs = axis_position(np.arange(c0, max(c0, c1)), ox, res)
        ys = axis_position(np.arange(r0, max(r0, r1)), oy, res)
        return slice(r0, max(r0, r1)), slice(c0, max(c0, c1)), xs, ys


def _relative(pose: Pose2, xs: np.ndarray, ys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (m) and bearing (rad, robot frame) of the cell centres of a window, float64[R', C']."""
    dx, dy = xs[None, :] - pose.x, ys[:, None] - pose.y
    return np.hypot(dx, dy), wrap_angles(np.arctan2(dy, dx) - pose.theta)


def in_view(points: np.ndarray, pose: Pose2, view: tuple[float, float]) -> np.ndarray:
    """bool[N]: which of ``points`` (float[N, 2], m) lie at a bearing from ``pose`` within ``view``
    (rad, robot frame)."""
    local = pose.inverse().apply(np.asarray(points, dtype=float).reshape(-1, 2))
    bearing = np.arctan2(local[:, 1], local[:, 0])
    return (bearing >= view[0]) & (bearing <= view[1])


def mark_in_view(
    last: LastInView, pose: Pose2, view: tuple[float, float], time: float, config: LookConfig
) -> LastInView:
    """``last`` with the cells inside the view from ``pose`` set to ``time``: within ``config.reach``
    of the robot's centre and at a bearing within ``view`` (the rig's (rightmost, leftmost)
    bearings, rad, robot frame)."""
    rows, cols, xs, ys = last.window(pose.x, pose.y, config.reach)
    distance, bearing = _relative(pose, xs, ys)
    inside = (distance <= config.reach) & (bearing >= view[0]) & (bearing <= view[1])
    out = last.time.copy()
    out[rows, cols][inside] = time
    return LastInView(out, last.resolution, last.origin)


def stale_closing(
    last: LastInView,
    pose: Pose2,
    command: Command,
    now: float,
    radius: float,
    blocked: np.ndarray,
    config: LookConfig,
    lost: np.ndarray | None = None,
) -> np.ndarray:
    """float64[K] (rad, robot frame): the bearings of the cells ``command``'s arc over
    :data:`~spinoza.navigation.control.ARC_TIMES` closes in on (by more than
    :data:`CLOSING_EPSILON`) and comes within ``radius + config.margin`` of, that were not in view
    for longer than ``config.max_age``, or not since a ``lost`` track could have come there, and are
    not ``blocked`` (bool[R, C], the costmap's obstacle layer: the arc check keeps to those). ``lost``
    float[K, 3]: per track last seen, the (x, y) m it was at and the time (s); it may since have
    come within its :func:`lost_reach`. Empty when the command does not drive forward."""
    if command.v <= 0.0:
        return np.zeros(0)
    arc = unicycle_arc(pose, command.v, command.w, ARC_TIMES)
    near = radius + config.margin
    rows, cols, xs, ys = last.window(pose.x, pose.y, near + command.v * float(ARC_TIMES[-1]))
    distance, bearing = _relative(pose, xs, ys)
    dx = xs[None, :, None] - arc[None, None, :, 0]
    dy = ys[:, None, None] - arc[None, None, :, 1]
    nearest = np.hypot(dx, dy).min(axis=2)
    closes = (nearest < near) & (nearest < distance - CLOSING_EPSILON) & (distance > radius)
    seen_at = last.time[rows, cols]
    stale = now - seen_at > config.max_age
    if lost is not None:
        for x, y, since in lost:
            reach = lost_reach(now - since)
            stale |= (np.hypot(xs[None, :] - x, ys[:, None] - y) <= reach) & (seen_at < since)
    return bearing[closes & stale & ~blocked[rows, cols]]


def lost_reach(unseen: float) -> float:
    """m from where a track was last seen that it may have reached ``unseen`` s later: a walker's
    body and its walk at :data:`WALKER_SPEED`, at most :data:`LOST_REACH_MAX`."""
    return min(WALKER_BODY + WALKER_SPEED * max(unseen, 0.0), LOST_REACH_MAX)


def look_command(
    bearings: np.ndarray, view: tuple[float, float], heading_error: float, control: ControlConfig
) -> Command:
    """What the robot does instead of driving into stale cells at ``bearings``: it stands and turns
    (:data:`LOOK_GAIN` times :func:`~spinoza.navigation.control.turn_rate`) towards the side more of
    them are on, the path's side (``heading_error``, rad) on a tie,
    until every one of ``bearings`` (rad, robot frame; not empty) lies
    :data:`VIEW_EDGE_MARGIN` inside ``view``; then stand still for the next frame to see them."""
    lo, hi = view[0] + VIEW_EDGE_MARGIN, view[1] - VIEW_EDGE_MARGIN
    left, right = bearings > hi, bearings < lo
    if not left.any() and not right.any():
        return Command(0.0, 0.0)
    n_left, n_right = int(left.sum()), int(right.sum())
    if n_left > n_right or (n_left == n_right and heading_error >= 0.0):
        return Command(
            0.0, turn_rate(LOOK_GAIN * (float(bearings[left].max() - hi) + VIEW_EDGE_MARGIN), control)
        )
    return Command(
        0.0, turn_rate(LOOK_GAIN * (float(bearings[right].min() - lo) - VIEW_EDGE_MARGIN), control)
    )


@dataclass
class Lookout:
    """The looking stage over one run: when each cell was last in view, the tracks' last sightings,
    and the time spent looking. :meth:`see` takes each frame, :meth:`guard` each command."""

    config: LookConfig
    last_in_view: LastInView
    view: tuple[float, float] = (0.0, 0.0)  # the rig's (rightmost, leftmost) column bearings, rad
    last_track: tuple[float, float, float] | None = None  # (s, x m, y m): the last confirmed track seen
    # per track id, (x m, y m, s) where and when it was last seen, within max_age
    sightings: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    frame_time: float = -math.inf  # s, the newest frame's
    looking_time: float = 0.0  # s spent looking
    looked_at: float | None = None  # s, the last command's time if it looked

    def see(self, pose: Pose2, view: tuple[float, float], time: float, tracks: Iterable[Track]) -> None:
        """A frame at ``time`` from ``pose`` with the rig's ``view`` and the tracks after it."""
        self.view, self.frame_time = view, time
        self.last_in_view = mark_in_view(self.last_in_view, pose, view, time, self.config)
        for track in tracks:
            if track.confirmed:  # it stood where the map had seen free space: it moves, or moved
                self.sightings[track.id] = (*track.position, track.last_seen)
                if track.last_seen == time:
                    self.last_track = (time, *track.position)
        horizon = time - self.config.max_age
        self.sightings = {k: v for k, v in self.sightings.items() if v[2] >= horizon}

    def wary(self, pose: Pose2, now: float) -> bool:
        return self.config.wary(pose, now, self.last_track)

    def grown(self, growth: Growth, origin: tuple[float, float]) -> None:
        """The map grew (:func:`spinoza.mapping.grid.grown_to_cover`) and now starts at ``origin``
        (m): its new cells were never in view."""
        last = self.last_in_view
        self.last_in_view = LastInView(growth.pad(last.time, NEVER), last.resolution, origin)

    def lost(self) -> np.ndarray:
        """float64[K, 3]: (x m, y m, s) of the tracks' last sightings before the newest frame (those
        it saw are in view)."""
        lost = [v for v in self.sightings.values() if v[2] < self.frame_time]
        return np.array(lost, dtype=float).reshape(-1, 3)

    def guard(
        self,
        command: Command,
        pose: Pose2,
        now: float,
        radius: float,
        blocked: np.ndarray,
        heading_error: float,
        control: ControlConfig,
    ) -> Command:
        """``command``, or the look (:func:`look_command`) when the robot is wary and the command's
        arc closes in on stale cells (:func:`stale_closing`)."""
        stale = np.zeros(0)
        if self.wary(pose, now):
            stale = stale_closing(
                self.last_in_view, pose, command, now, radius, blocked, self.config, self.lost()
            )
        if stale.size == 0:
            self.looked_at = None
            return command
        if self.looked_at is not None:
            self.looking_time += now - self.looked_at
        self.looked_at = now
        return look_command(stale, self.view, heading_error, control)
