"""Path following and the safety stop (DESIGN 3, "Control and odometry").

* :func:`follow`: pure pursuit on the planned path (a lookahead point on the path, the curvature
  that reaches it), turning in place when the heading error is large, slowing near obstacles seen
  in the newest planar map, and stopping (turning still allowed) when the planar map shows an
  obstacle inside the stopping distance in the robot's swept corridor ahead; within the stopping
  distance of a goal it must reach it needs only the way left to arrive plus ``corridor_margin``.
  Given the map's clearance, the arc the command drives over :data:`ARC_TIMES` (the time to brake
  and as long again) must keep the robot's centre ``robot_radius + arc_margin`` from obstacles (or,
  nearer already, come no nearer); else the same curve slower (:data:`ARC_SLOWDOWNS`); else, more
  than ``straight_error`` off the path's heading, it turns on the spot, and along it creeps at the
  slowest. Pure pursuit's arc starts along the old heading and cuts the corner of a turn (`office`
  seed 1 touched a box's corner so, 60 degrees off its path), and a curve passes obstacles beside
  the straight corridor the stop watches (`people` seed 13 braked too late on one).

Units: metres, seconds, radians; poses in the world frame, planar-map bearings in the robot frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spinoza.geometry import Pose2, unicycle_arc, wrap_angle

# points (float[T, 2], m) -> their distance (float[T], m) from the nearest obstacle
Clearance = Callable[[np.ndarray], np.ndarray]
# s ahead over which a turning robot's arc must keep clear of obstacles (see follow): the time to
# brake from full speed (0.5 s at the base's 1 m/s^2) and as long again, to turn away
ARC_TIMES = np.arange(0.0, 1.2 + 1e-9, 0.1)
# the fractions of the follower's speed tried, fastest first, for an arc that keeps clear
ARC_SLOWDOWNS = (1.0, 0.5, 0.25)


@dataclass(frozen=True)
class ControlConfig:
    """Follower parameters.

    lookahead (m) along the path; max_speed (m/s); max_turn (rad/s); turn_in_place (rad): heading
    errors above it are turned out on the spot; goal_tolerance (m): within it the path is done;
    robot_radius (m); stop_distance (m): an obstacle this far ahead of the robot's front, inside its
    swept corridor (radius + corridor_margin either side), stops forward motion; slow_distance (m):
    below it the speed scales down linearly; turn_gain (1/s): w = gain x heading error when turning;
    arc_margin (m) and straight_error (rad): the arc check of :func:`follow` (module docstring).
    """

    lookahead: float = 0.45
    max_speed: float = 0.5
    max_turn: float = 1.5
    turn_in_place: float = 0.7
    goal_tolerance: float = 0.10
    robot_radius: float = 0.20
    stop_distance: float = 0.25
    slow_distance: float = 0.8
    corridor_margin: float = 0.05
    turn_gain: float = 2.0
    straight_error: float = 0.2
    arc_margin: float = 0.02


@dataclass(frozen=True)
class Command:
    """A unicycle command: v (m/s), w (rad/s); ``blocked`` when the safety stop held v at 0, with
    ``unseen`` when only unseen space held it; ``arrived`` when the robot is within the goal tolerance
    of the path's end."""

    v: float
    w: float
    blocked: bool = False
    arrived: bool = False
    unseen: bool = False


def arc_keeps_clear(
    pose: Pose2, v: float, w: float, clearance_at: Clearance, minimum: float, times: np.ndarray
) -> bool:
    """Whether the robot's centre along the arc of ``(v, w)`` over ``times`` (s from now) stays at
    least ``minimum`` (m) from obstacles, or, where it is nearer now, comes no nearer.
    ``clearance_at`` maps points (float[T, 2], m) to their distance (m) from the nearest obstacle."""
    arc = unicycle_arc(pose, v, w, times)
    clearance = clearance_at(arc)
    return bool(np.all(clearance >= min(minimum, float(clearance[0]))))


def turn_rate(heading_error: float, config: ControlConfig) -> float:
    """The turn rate (rad/s) that turns out ``heading_error`` (rad) on the spot: ``turn_gain`` times
    it, within ``max_turn``."""
    return max(-config.max_turn, min(config.max_turn, config.turn_gain * heading_error))


def lookahead_point(pose: Pose2, path: np.ndarray, lookahead: float) -> tuple[float, float]:
    """The first point of ``path`` (float[N, 2], world m) at least ``lookahead`` from the robot,
    searching from the path point nearest the robot; the path's end if none."""
    p = np.array([pose.x, pose.y])
    distances = np.hypot(*(path - p).T)
    nearest = int(np.argmin(distances))
    beyond = np.flatnonzero(distances[nearest:] >= lookahead)
    index = nearest + int(beyond[0]) if beyond.size else len(path) - 1
    return float(path[index, 0]), float(path[index, 1])


def path_heading_error(pose: Pose2, path: np.ndarray, config: ControlConfig) -> float:
    """The heading error (rad, (-pi, pi]) to the lookahead point of ``path`` (float[N, 2], not empty)."""
    return heading_error_to(pose, *lookahead_point(pose, path, config.lookahead))


def heading_error_to(pose: Pose2, x: float, y: float) -> float:
    """The heading error (rad, (-pi, pi]) from ``pose`` to the point ``(x, y)`` (m)."""
    return wrap_angle(math.atan2(y - pose.y, x - pose.x) - pose.theta)


def obstacle_ahead(
    bearing: np.ndarray, distance: np.ndarray, valid: np.ndarray, config: ControlConfig
) -> float:
    """Free distance (m) ahead of the robot's front inside its swept corridor, from planar-map
    readings (bearing rad and horizontal range m in the robot frame); inf when nothing is there."""
    return _nearest_in_corridor(bearing, distance, valid, config)[0]


def points_ahead(pose: Pose2, points: np.ndarray, config: ControlConfig) -> tuple[float, int | None]:
    """Free distance (m) ahead of the robot's front inside its swept corridor before any of
    ``points`` (float[N, 2], world m: short-term readings, the centres of unknown cells), and the
    index of the point that bounds it; (inf, None) when none is there."""
    local = pose.inverse().apply(points)
    return _nearest_in_corridor(
        np.arctan2(local[:, 1], local[:, 0]),
        np.hypot(local[:, 0], local[:, 1]),
        np.ones(len(local), bool),
        config,
    )


def _nearest_in_corridor(
    bearing: np.ndarray, distance: np.ndarray, valid: np.ndarray, config: ControlConfig
) -> tuple[float, int | None]:
    """:func:`obstacle_ahead` and the index (into the inputs) of the reading that bounds it."""
    ok = np.flatnonzero(valid & np.isfinite(distance))
    forward = distance[ok] * np.cos(bearing[ok])
    lateral = distance[ok] * np.sin(bearing[ok])
    inside = np.flatnonzero((forward > 0) & (np.abs(lateral) <= config.robot_radius + config.corridor_margin))
    if inside.size == 0:
        return math.inf, None
    nearest = inside[np.argmin(forward[inside])]
    return float(forward[nearest] - config.robot_radius), int(ok[nearest])


def follow(
    pose: Pose2,
    path: np.ndarray,
    config: ControlConfig,
    free_ahead: float = math.inf,
    to_goal: bool = False,
    unseen_ahead: float = math.inf,
    clearance_at: Clearance | None = None,
) -> Command:
    """The command that follows ``path`` (float[N, 2] world points from near the robot to the goal).

    ``free_ahead`` (m) is :func:`obstacle_ahead` of the newest planar map. ``to_goal``: the path ends
    at a goal that must be reached (not at an exploration frontier, which the robot may look at from
    where it stops); near it the stop needs only the way left to arrive (to within the goal
    tolerance) plus the corridor margin. ``unseen_ahead`` (m): the free distance before space the map
    has never seen (:func:`points_ahead` of unknown cells); it stops the robot as an obstacle does,
    without slowing it before (a wall no stereo can see leaves the floor before it unknown).
    ``clearance_at``: the map's distance from obstacles, for the arc check (module docstring; None:
    no check).
    """
    if len(path) == 0:
        return Command(0.0, 0.0, arrived=True)
    goal = path[-1]
    to_end = math.hypot(goal[0] - pose.x, goal[1] - pose.y)
    if to_end <= config.goal_tolerance:
        return Command(0.0, 0.0, arrived=True)
    tx, ty = lookahead_point(pose, path, config.lookahead)
    heading_error = heading_error_to(pose, tx, ty)
    if abs(heading_error) > config.turn_in_place:
        return Command(0.0, turn_rate(heading_error, config))
    # slow down near obstacles, stop inside the stopping distance; near the path's end the robot needs
    # only the way that is left plus the corridor margin (else a goal near a wall is never reached)
    needed = config.stop_distance
    if to_goal:  # the way left to arrive (within the goal tolerance), and the margin
        needed = min(needed, to_end - config.goal_tolerance + config.corridor_margin)
    if min(free_ahead, unseen_ahead) <= needed:
        if not to_goal and to_end <= needed + config.goal_tolerance:
            # a frontier's end the stop keeps the robot from is as good as reached: it looks from here
            # (else it stood for ever 0.13 m from one before a wall, `office` seed 1)
            return Command(0.0, 0.0, arrived=True)
        return Command(0.0, turn_rate(heading_error, config), blocked=True, unseen=free_ahead > needed)
    scale = min(
        1.0, (free_ahead - config.stop_distance) / max(config.slow_distance - config.stop_distance, 1e-9)
    )
    v = config.max_speed * max(scale, 0.2) * max(math.cos(heading_error), 0.0)
    distance = math.hypot(tx - pose.x, ty - pose.y)
    curvature = 2.0 * math.sin(heading_error) / max(distance, 1e-6)
    w = max(-config.max_turn, min(config.max_turn, v * curvature))
    if clearance_at is None:
        return Command(v, w)
    # the arc's clearance: the same curve, slower, until it keeps clear (module docstring)
    minimum = config.robot_radius + config.arc_margin
    for slower in ARC_SLOWDOWNS:
        if arc_keeps_clear(pose, v * slower, w * slower, clearance_at, minimum, ARC_TIMES):
            return Command(v * slower, w * slower)
    if abs(heading_error) <= config.straight_error:
        slowest = ARC_SLOWDOWNS[-1]  # along the path: the planner's clearance holds, creep on
        return Command(v * slowest, w * slowest)
    return Command(0.0, turn_rate(heading_error, config))
