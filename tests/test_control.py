"""Facts about the path follower and the safety stop (spinoza.navigation.control)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.geometry import Pose2, unicycle_arc
from spinoza.navigation import control

CONFIG = control.ControlConfig()
STRAIGHT = np.array([[x, 0.0] for x in np.arange(0.0, 3.01, 0.05)])


def test_on_a_straight_path_the_robot_drives_at_full_speed_without_turning() -> None:
    command = control.follow(Pose2(0.0, 0.0, 0.0), STRAIGHT, CONFIG)
    assert command.v == pytest.approx(CONFIG.max_speed)
    assert command.w == pytest.approx(0.0, abs=1e-9)


def test_a_large_heading_error_is_turned_out_in_place() -> None:
    command = control.follow(Pose2(0.0, 0.0, math.pi / 2), STRAIGHT, CONFIG)
    assert command.v == 0.0
    assert command.w < 0  # turn right, towards +x


def test_a_small_offset_steers_back_towards_the_path() -> None:
    command = control.follow(Pose2(0.5, 0.2, 0.0), STRAIGHT, CONFIG)
    assert command.v > 0 and command.w < 0


def test_an_obstacle_inside_the_stopping_distance_stops_forward_motion() -> None:
    bearing, distance = np.array([0.0]), np.array([CONFIG.robot_radius + 0.1])
    free = control.obstacle_ahead(bearing, distance, np.array([True]), CONFIG)
    assert free == pytest.approx(0.1)
    command = control.follow(Pose2(0.0, 0.0, 0.0), STRAIGHT, CONFIG, free)
    assert command.blocked and command.v == 0.0


def test_obstacles_beside_the_corridor_do_not_stop_the_robot() -> None:
    # 0.5 m ahead but 0.4 m to the side: outside the swept corridor (radius 0.2 + margin 0.05)
    bearing = np.array([math.atan2(0.4, 0.5)])
    distance = np.array([math.hypot(0.4, 0.5)])
    assert control.obstacle_ahead(bearing, distance, np.array([True]), CONFIG) == math.inf


def test_near_obstacles_slow_the_robot_down() -> None:
    fast = control.follow(Pose2(0.0, 0.0, 0.0), STRAIGHT, CONFIG, 2.0)
    slow = control.follow(Pose2(0.0, 0.0, 0.0), STRAIGHT, CONFIG, 0.5)
    assert 0 < slow.v < fast.v


def test_arrival_within_the_goal_tolerance() -> None:
    command = control.follow(Pose2(2.96, 0.0, 0.0), STRAIGHT, CONFIG)
    assert command.arrived and command.v == 0.0


def test_near_a_goal_the_stop_needs_only_the_way_left_to_arrive_and_the_margin() -> None:
    # the goal 0.15 m ahead (0.05 m to arrive within the tolerance), an obstacle 0.23 m ahead of the
    # front: 0.05 + 0.05 < 0.23, go on slowly
    short = np.array([[0.0, 0.0], [0.075, 0.0], [0.15, 0.0]])
    command = control.follow(Pose2(0.0, 0.0, 0.0), short, CONFIG, 0.23, to_goal=True)
    assert not command.blocked and 0 < command.v <= 0.2 * CONFIG.max_speed + 1e-12
    # an exploration frontier there, which the full stopping distance keeps the robot from, counts as
    # reached: the robot looks at it from where it stands
    frontier = control.follow(Pose2(0.0, 0.0, 0.0), short, CONFIG, 0.23)
    assert frontier.arrived and frontier.v == 0.0 and not frontier.blocked
    # the goal 0.2 m ahead (0.1 m to arrive) and an obstacle 0.12 m ahead: 0.1 + 0.05 > 0.12, stop
    longer = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    assert control.follow(Pose2(0.0, 0.0, 0.0), longer, CONFIG, 0.12, to_goal=True).blocked
    assert not control.follow(Pose2(0.0, 0.0, 0.0), longer, CONFIG, 0.16, to_goal=True).blocked
    # far from the goal, the full stopping distance holds
    assert control.follow(Pose2(0.0, 0.0, 0.0), STRAIGHT, CONFIG, 0.23, to_goal=True).blocked


def test_unseen_space_in_the_corridor_stops_the_robot_without_slowing_it_before() -> None:
    pose = Pose2(1.0, 2.0, math.pi / 2)  # facing +y
    # unknown cell centres: one 0.35 m ahead (0.15 m before the front), one 0.5 m to the side
    points = np.array([[1.0, 2.35], [1.5, 2.2]])
    unseen, nearest = control.points_ahead(pose, points, CONFIG)
    assert unseen == pytest.approx(0.35 - CONFIG.robot_radius) and nearest == 0
    path = np.array([[1.0, 2.0 + y] for y in np.arange(0.0, 3.01, 0.05)])
    held = control.follow(pose, path, CONFIG, unseen_ahead=unseen)
    assert held.blocked and held.unseen and held.v == 0.0
    # an obstacle reading as near holds it too, and then it is not the unseen space that held it
    both = control.follow(pose, path, CONFIG, free_ahead=0.1, unseen_ahead=unseen)
    assert both.blocked and not both.unseen
    # unseen space 0.6 m ahead (inside slow_distance) does not slow the robot, a reading there does
    far, _ = control.points_ahead(pose, np.array([[1.0, 2.8]]), CONFIG)
    assert control.follow(pose, path, CONFIG, unseen_ahead=far).v == pytest.approx(CONFIG.max_speed)
    assert control.follow(pose, path, CONFIG, free_ahead=far).v < CONFIG.max_speed


def clearance_beyond(x_wall: float) -> control.Clearance:
    """The distance (m) from a wall x = ``x_wall`` (everything beyond it blocked)."""
    return lambda points: np.maximum(x_wall - points[:, 0], 0.0)


def test_an_arc_that_cuts_towards_an_obstacle_is_driven_slower_or_not_at_all() -> None:
    # facing +x, a wall at x = 0.7, the path turning left 0.3 rad: at full speed the arc's first 1.2 s
    # reach x = 0.52 m (0.18 m from the wall, under the 0.22 m the robot keeps), at half speed 0.28 m
    pose = Pose2(0.0, 0.0, 0.0)
    path = np.array([[0.45 * t * math.cos(0.3), 0.45 * t * math.sin(0.3)] for t in np.arange(0.0, 1.01, 0.1)])
    free = control.follow(pose, path, CONFIG)
    checked = control.follow(pose, path, CONFIG, clearance_at=clearance_beyond(0.7))
    assert checked.v == pytest.approx(free.v / 2) and checked.w == pytest.approx(free.w / 2)
    arc = unicycle_arc(pose, checked.v, checked.w, control.ARC_TIMES)
    assert np.all(0.7 - arc[:, 0] >= CONFIG.robot_radius + CONFIG.arc_margin)
    # the wall at 0.3 m: no speed keeps clear, and 0.3 rad off the path's heading the robot turns
    # on the spot
    near = control.follow(pose, path, CONFIG, clearance_at=clearance_beyond(0.3))
    assert near.v == 0.0 and near.w > 0.0
    # heading along the path it creeps on at the slowest speed
    straight = np.array([[0.1 * k, 0.0] for k in range(11)])
    creep = control.follow(pose, straight, CONFIG, clearance_at=clearance_beyond(0.5))
    assert creep.v == pytest.approx(control.follow(pose, straight, CONFIG).v * control.ARC_SLOWDOWNS[-1])


def test_an_arc_already_nearer_than_the_margin_may_move_but_not_come_nearer() -> None:
    pose = Pose2(0.0, 0.0, 0.0)
    times = control.ARC_TIMES
    # 0.1 m from a wall at x = 0.1: backing away keeps clear, going on does not
    assert control.arc_keeps_clear(pose, -0.2, 0.0, clearance_beyond(0.1), 0.22, times)
    assert not control.arc_keeps_clear(pose, 0.2, 0.0, clearance_beyond(0.1), 0.22, times)
