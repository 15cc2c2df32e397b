"""Looking before driving (spinoza.navigation.looking) and blind columns (stereo.blind_columns), on tiny
inputs with exact values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.agent import AgentConfig
from spinoza.geometry import Pose2
from spinoza.navigation.control import Command, ControlConfig, points_ahead
from spinoza.navigation.looking import (
    NEVER,
    VIEW_EDGE_MARGIN,
    LastInView,
    LookConfig,
    Lookout,
    in_view,
    look_command,
    mark_in_view,
    stale_closing,
)
from spinoza.perception.stereo import PlanarMap, blind_columns
from spinoza.sim.scenario import Scenario, parse_scenario
from spinoza.simulation import Simulation

VIEW = (-math.radians(40.0), math.radians(40.0))
CONFIG = LookConfig(max_age=4.0, margin=0.10, reach=1.0)
BLIND_RUN = 25  # columns, the run measured (README, "Moving things")


def planar(valid: list[bool], floor_seen: list[float]) -> PlanarMap:
    n = len(valid)
    nan = np.full(n, np.nan)
    return PlanarMap(
        disparity=nan.astype(np.float32),
        row=np.full(n, -1),
        bearing=nan,
        range=nan,
        range_near=nan,
        range_far=nan,
        valid=np.array(valid),
        support_height=np.zeros(n),
        floor_range=np.full(n, np.inf),
        floor_seen=np.array(floor_seen, dtype=np.float64),
        floor_bearing=nan,
        floor_edge=nan,
    )


def test_blind_columns_are_runs_that_see_neither_a_surface_nor_the_floor() -> None:
    # columns 1-3 see nothing, 5 sees nothing alone, 6 has a reading, 7-8 see the floor
    p = planar(
        [True, False, False, False, True, False, True, False, False],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.2, 1.5],
    )
    assert blind_columns(p, 3).tolist() == [False, True, True, True, False, False, False, False, False]
    assert blind_columns(p, 1).tolist() == [False, True, True, True, False, True, False, False, False]
    assert not blind_columns(p, 4).any()
    with pytest.raises(ValueError, match="min_run"):
        blind_columns(p, 0)


def grid() -> LastInView:
    # 1 m x 1 m at 0.1 m, the robot at its centre
    return LastInView.never((10, 10), 0.1, (0.0, 0.0))


def test_cells_inside_the_view_and_the_reach_are_marked_with_the_frames_time() -> None:
    pose = Pose2(0.5, 0.5, 0.0)
    last = mark_in_view(grid(), pose, VIEW, 7.0, LookConfig(reach=0.3))
    marked = last.time == 7.0
    # cell centres within 0.3 m and 40 degrees: (0.65, 0.55) at 18 degrees, (0.75, 0.55), (0.75, 0.45)
    assert marked[5, 6] and marked[5, 7] and marked[4, 7]
    assert not marked[5, 5]  # (0.55, 0.55): 45 degrees, outside the view
    assert not marked[5, 8]  # 0.35 m ahead: beyond the reach
    assert not marked[5, 4]  # behind the robot's centre
    assert not marked[7, 5]  # (0.55, 0.75): 78 degrees to the left
    assert np.all(last.time[~marked] == NEVER)
    assert np.all(grid().time == NEVER)  # a new value, the old one unchanged


def test_a_forward_arc_past_a_cell_never_in_view_finds_it() -> None:
    pose = Pose2(0.5, 0.5, 0.0)
    blocked = np.zeros((10, 10), bool)
    drive = Command(0.3, 0.0)
    # the cell centred 0.15 m ahead and 0.25 m to the left (59 degrees, 0.29 m): the body (0.2 m)
    # passes within 0.05 m of it; the one 0.05 m ahead comes only 0.005 m nearer
    stale = stale_closing(grid(), pose, drive, 10.0, 0.2, blocked, CONFIG)
    bearings = set(np.round(np.degrees(stale)).astype(int).tolist())
    left = round(math.degrees(math.atan2(0.25, 0.15)))
    assert left in bearings and -left in bearings
    assert round(math.degrees(math.atan2(0.25, 0.05))) not in bearings
    assert all(abs(b) < 90 for b in bearings)  # the arc closes in on nothing behind it
    # seen within max_age: not stale
    fresh = LastInView(np.full((10, 10), 7.0), 0.1, (0.0, 0.0))
    assert stale_closing(fresh, pose, drive, 10.0, 0.2, blocked, CONFIG).size == 0
    assert stale_closing(fresh, pose, drive, 11.5, 0.2, blocked, CONFIG).size > 0
    # a blocked cell is the arc check's; standing or turning on the spot closes in on nothing
    assert stale_closing(grid(), pose, drive, 10.0, 0.2, np.ones((10, 10), bool), CONFIG).size == 0
    assert stale_closing(grid(), pose, Command(0.0, 1.0), 10.0, 0.2, blocked, CONFIG).size == 0


def test_the_look_turns_towards_the_side_with_more_stale_cells_until_they_are_in_view() -> None:
    control = ControlConfig()
    left = math.radians(60.0)
    turn = look_command(np.array([left, left - 0.1, -1.0]), VIEW, 0.0, control)
    assert turn.v == 0.0 and turn.w > 0.0
    assert look_command(np.array([-1.0, -1.1, left]), VIEW, 0.0, control).w < 0.0
    # a tie: the path's side
    assert look_command(np.array([left, -left]), VIEW, -0.1, control).w < 0.0
    assert look_command(np.array([left, -left]), VIEW, 0.1, control).w > 0.0
    # inside the view by the margin: stand for the next frame to see them
    inside = VIEW[1] - VIEW_EDGE_MARGIN - 0.01
    assert look_command(np.array([inside, 0.0]), VIEW, 0.0, control) == Command(0.0, 0.0)


def test_the_robot_is_wary_only_soon_after_and_near_where_something_moved() -> None:
    pose = Pose2(1.0, 1.0, 0.0)
    config = LookConfig(mover_memory=10.0, mover_reach=4.0)
    assert not config.wary(pose, 5.0, None)
    assert config.wary(pose, 5.0, (0.0, 3.0, 1.0))
    assert not config.wary(pose, 10.5, (0.0, 3.0, 1.0))
    assert not config.wary(pose, 5.0, (0.0, 6.0, 1.0))


def test_look_parameters_are_checked() -> None:
    with pytest.raises(ValueError, match="max_age"):
        LookConfig(max_age=0.0)
    with pytest.raises(ValueError, match="mover_reach"):
        LookConfig(mover_reach=math.inf)


def near_box_room(box: bool) -> Scenario:
    """4 x 4 m, the robot at (1, 2) facing east; with ``box``, a tall cloth box whose face is 0.30 m
    from the robot's centre (0.10 m from its body), nearer than stereo's 0.39 m."""
    obstacles = [
        {"type": "box", "center": [1.45, 2.0], "size": [0.3, 0.8], "height": 1.7, "texture": "cloth"}
    ]
    return parse_scenario(
        {
            "name": "near_box",
            "size": [4.0, 4.0],
            "robot": {"start": [1.0, 2.0, 0.0]},
            "walls": [
                {"points": [[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]], "thickness": 0.1, "texture": "brick"}
            ],
            "obstacles": obstacles if box else [],
        }
    )


def short_term_after_a_frame(box: bool, **config: object) -> np.ndarray:
    sim = Simulation.with_agent(None, AgentConfig(**config))  # type: ignore[arg-type]
    assert sim.agent is not None
    sim.reset(near_box_room(box), seed=1)
    while sim.agent.frames < 1:
        sim.step()
    return sim.agent.costmap.short_term.points


def test_a_body_nearer_than_stereo_ranges_is_remembered_where_it_hides_the_floor() -> None:
    nearest = AgentConfig().stereo
    points = short_term_after_a_frame(True, blind_run=BLIND_RUN)
    ahead = np.hypot(points[:, 0] - 1.0, points[:, 1] - 2.0)
    # readings at the rig's nearest range (f b / 19.5 px = 0.39 m) along the blind columns
    at_reach = np.abs(ahead - 0.391) < 0.02
    assert at_reach.sum() >= BLIND_RUN
    assert nearest.disparities == 20
    # the safety stop sees them: no room to drive ahead
    free, _ = points_ahead(Pose2(1.0, 2.0, 0.0), points, ControlConfig())
    assert free <= ControlConfig().stop_distance
    # without the cue, stereo alone leaves the view ahead free within 0.39 m
    off = short_term_after_a_frame(True, blind_run=0)
    assert not (np.abs(np.hypot(off[:, 0] - 1.0, off[:, 1] - 2.0) - 0.391) < 0.02).any()
    # an empty room shows the floor in every column: nothing is blind
    empty = short_term_after_a_frame(False, blind_run=BLIND_RUN)
    assert not (np.hypot(empty[:, 0] - 1.0, empty[:, 1] - 2.0) < 0.6).any()


def test_points_in_view_are_those_within_its_bearings() -> None:
    pose = Pose2(1.0, 1.0, math.pi / 2)  # facing +y
    points = np.array([[1.0, 2.0], [2.0, 1.1], [0.5, 2.0], [1.0, 0.0]])
    assert in_view(points, pose, VIEW).tolist() == [True, False, True, False]


def test_the_lookout_looks_only_when_wary_and_counts_the_time() -> None:
    lookout = Lookout(CONFIG, grid())
    pose, drive, blocked = Pose2(0.5, 0.5, 0.0), Command(0.3, 0.0), np.zeros((10, 10), bool)
    control = ControlConfig()
    lookout.see(pose, VIEW, 1.0, ())
    assert lookout.guard(drive, pose, 1.0, 0.2, blocked, 0.0, control) == drive  # nothing seen move
    lookout.last_track = (1.0, 1.0, 0.5)  # a track 0.5 m away, just now
    look = lookout.guard(drive, pose, 1.05, 0.2, blocked, 0.0, control)
    assert look.v == 0.0 and look.w != 0.0  # the cells beside, never in view: turn to see them
    lookout.guard(drive, pose, 1.10, 0.2, blocked, 0.0, control)
    assert lookout.looking_time == pytest.approx(0.05)
    # a track last seen before the newest frame may have walked to cells seen before it: stale again
    fresh = Lookout(CONFIG, LastInView(np.full((10, 10), 2.0), 0.1, (0.0, 0.0)))
    fresh.last_track = (2.0, 1.0, 0.5)
    fresh.frame_time = 2.5
    assert fresh.guard(drive, pose, 2.5, 0.2, blocked, 0.0, control) == drive
    fresh.sightings[7] = (0.5, 0.9, 2.2)  # seen at 2.2 s, 0.4 m to the left; the cells at 2.0 s
    assert fresh.guard(drive, pose, 2.5, 0.2, blocked, 0.0, control).v == 0.0
