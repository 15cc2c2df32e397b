"""Path following and the safety stop (DESIGN 3, "Control and odometry").

* :func:`follow`: pure pursuit on the planned path (a lookahead point on the path, the curvature
  that reaches it), turning in place when the heading error is large, slowing near obstacles seen
  in the newest planar map, and stopping (turning still allowed) when the planar map shows an
  obstacle inside the stopping distance in the robot's swept corridor ahead; within the stopping
  distance of a goal it must reach it needs only the way left to arrive plus ``corridor_margin``.

Units: metres, seconds, radians; poses in the world frame, planar-map bearings in the robot frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spinoza.geometry import Pose2, wrap_angle


@dataclass(frozen=True)
class ControlConfig:
    """Follower parameters.

    lookahead (m) along the path; max_speed (m/s); max_turn (rad/s); turn_in_place (rad): heading
    errors above it are turned out on the spot; goal_tolerance (m): within it the path is done;
    robot_radius (m); stop_distance (m): an obstacle this far ahead of the robot's front, inside its
    swept corridor (radius + corridor_margin either side), stops forward motion; slow_distance (m):
    below it the speed scales down linearly; turn_gain (1/s): w = gain x heading error when turning.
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


def lookahead_point(pose: Pose2, path: np.ndarray, lookahead: float) -> tuple[float, float]:
    """The first point of ``path`` (float[N, 2], world m) at least ``lookahead`` from the robot,
    searching from the path point nearest the robot; the path's end if none."""
    p = np.array([pose.x, pose.y])
    distances = np.hypot(*(path - p).T)
    nearest = int(np.argmin(distances))
    beyond = np.flatnonzero(distances[nearest:] >= lookahead)
    index = nearest + int(beyond[0]) if beyond.size else len(path) - 1
    return float(path[index, 0]), float(path[index, 1])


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
) -> Command:
    """The command that follows ``path`` (float[N, 2] world points from near the robot to the goal).

    ``free_ahead`` (m) is :func:`obstacle_ahead` of the newest planar map. ``to_goal``: the path ends
    at a goal that must be reached (not at an exploration frontier, which the robot may look at from
    where it stops); near it the stop needs only the way left to arrive (to within the goal
    tolerance) plus the corridor margin. ``unseen_ahead`` (m): the free distance before space the map
    has never seen (:func:`points_ahead` of unknown cells); it stops the robot as an obstacle does,
    without slowing it before (a wall no stereo can see leaves the floor before it unknown).
    """
    if len(path) == 0:
        return Command(0.0, 0.0, arrived=True)
    goal = path[-1]
    if math.hypot(goal[0] - pose.x, goal[1] - pose.y) <= config.goal_tolerance:
        return Command(0.0, 0.0, arrived=True)
    tx, ty = lookahead_point(pose, path, config.lookahead)
    heading_error = wrap_angle(math.atan2(ty - pose.y, tx - pose.x) - pose.theta)
    if abs(heading_error) > config.turn_in_place:
        w = max(-config.max_turn, min(config.max_turn, config.turn_gain * heading_error))
        return Command(0.0, w)
    # slow down near obstacles, stop inside the stopping distance; near the path's end the robot needs
    # only the way that is left plus the corridor margin (else a goal near a wall is never reached)
    needed = config.stop_distance
    if to_goal:  # the way left to arrive (within the goal tolerance), and the margin
        to_arrive = math.hypot(goal[0] - pose.x, goal[1] - pose.y) - config.goal_tolerance
        needed = min(needed, to_arrive + config.corridor_margin)
    if min(free_ahead, unseen_ahead) <= needed:
        w = max(-config.max_turn, min(config.max_turn, config.turn_gain * heading_error))
        return Command(0.0, w, blocked=True, unseen=free_ahead > needed)
    scale = min(
        1.0, (free_ahead - config.stop_distance) / max(config.slow_distance - config.stop_distance, 1e-9)
    )
    v = config.max_speed * max(scale, 0.2) * max(math.cos(heading_error), 0.0)
    distance = math.hypot(tx - pose.x, ty - pose.y)
    curvature = 2.0 * math.sin(heading_error) / max(distance, 1e-6)
    w = max(-config.max_turn, min(config.max_turn, v * curvature))
    return Command(v, w)
