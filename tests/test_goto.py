"""Goals that do not give up (spinoza.navigation.goto, spinoza.navigation.escape): the way out of an
inflated zone, the approach, the patience and the reasons, on small hand-made maps; and in the loop,
a robot beside a spurious blocked cell."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from spinoza.agent import Mode
from spinoza.mapping import costmap as costmaps
from spinoza.mapping.costmap import CostmapConfig, ShortTermLayer
from spinoza.mapping.grid import GridConfig, OccupancyGrid
from spinoza.navigation import goto, planning
from spinoza.navigation.goto import GoalNavigator, GotoConfig, Unreachable, approach, why_unreachable
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import Simulation

RES = 0.05
PLANNER = planning.PlannerConfig(resolution=RES, robot_radius=0.25, safe_distance=0.6)
CONFIG = CostmapConfig(planner=PLANNER)
GRID = GridConfig(resolution=RES, footprint_radius=0.0)
GOTO = GotoConfig(patience_frames=3, body_radius=0.2)


def costmap(blocked: np.ndarray) -> costmaps.Costmap:
    values = np.where(blocked, 255, 0).astype(np.uint8)
    return costmaps.build(OccupancyGrid(values=values, resolution=RES), GRID, ShortTermLayer(), CONFIG)


def test_a_robot_in_the_inflated_zone_leaves_it_down_the_distance_gradient() -> None:
    blocked = np.zeros((40, 60), dtype=bool)
    blocked[20, 20] = True
    cm = costmap(blocked)
    start = (20, 24)  # 0.20 m from the blocked cell: inside the 0.25 m the planner keeps
    assert not cm.standable[start]
    assert planning.plan_on(cm.clearance, cm.multiplier, start, (20, 50), RES) is None
    step = GoalNavigator((20, 50), GOTO).replan(cm, start)
    assert step.plan is not None and step.unreachable is None
    path = step.plan.path
    assert path[0] == start and path[-1] == (20, 50)
    # out of the zone first: the clearance grows along the way until the robot may stand
    first_standable = next(i for i, cell in enumerate(path) if cm.standable[cell])
    o = [cm.clearance[cell] for cell in path[: first_standable + 1]]
    assert all(b >= a for a, b in itertools.pairwise(o)) and first_standable <= 2


def test_a_goal_beyond_a_wall_is_approached_then_given_up_after_the_patience() -> None:
    blocked = np.zeros((40, 60), dtype=bool)
    blocked[10:30, 30] = True
    blocked[10, 30:50] = blocked[30, 30:50] = True
    blocked[10:31, 50] = True  # a closed box: the goal inside it is enclosed
    cm = costmap(blocked)
    goal, far = (20, 40), (20, 5)
    navigator = GoalNavigator(goal, GOTO)
    step = navigator.replan(cm, far)
    assert step.approaching and step.plan is not None and step.failures == 0
    nearest = step.plan.path[-1]
    assert abs(nearest[1] - 30) <= 6  # beside the box's wall, as near the goal as the robot may stand
    # standing there, every new frame without a way in counts; the goal is given up after the patience
    for frame in range(1, GOTO.patience_frames):
        step = navigator.replan(cm, nearest)
        assert step.failures == frame and step.unreachable is None
    assert navigator.replan(cm, nearest, new_frame=False).failures == GOTO.patience_frames - 1
    step = navigator.replan(cm, nearest)
    assert step.unreachable == Unreachable.GOAL_ENCLOSED


def test_a_robot_that_moves_is_not_stuck_and_one_that_stands_short_of_the_goal_is() -> None:
    blocked = np.zeros((40, 60), dtype=bool)
    blocked[10:30, 30] = True
    blocked[10, 30:50] = blocked[30, 30:50] = True
    blocked[10:31, 50] = True  # the goal is enclosed: every frame is an approach
    cm = costmap(blocked)
    goal, far, other = (20, 40), (20, 5), (20, 17)  # other: 0.6 m east of far, no nearer by the way
    config = dataclasses.replace(GOTO, progress_frames=4, progress=10.0)  # never "nearer" after frame 1
    navigator = GoalNavigator(goal, config)
    for frame in range(12):  # back and forth 0.6 m (>= movement 0.5 m) every frame: progress
        step = navigator.replan(cm, other if frame % 2 else far)
        assert step.approaching and step.failures == 0 and navigator.since_progress == 0
    # standing still 1.2 m short of the goal's box: stuck once progress_frames frames went by
    standing = GoalNavigator(goal, config)
    failures = [standing.replan(cm, far).failures for _ in range(8)]
    assert failures == [0, 0, 0, 0, 1, 2, 3, 4]
    moved_less = GoalNavigator(goal, dataclasses.replace(config, movement=0.7))  # 0.6 m is too little
    assert [moved_less.replan(cm, other if f % 2 else far).failures for f in range(6)] == [0, 0, 0, 0, 1, 2]


def test_the_reasons_goal_blocked_and_robot_enclosed() -> None:
    blocked = np.zeros((40, 60), dtype=bool)
    blocked[5:16, 5] = blocked[5:16, 15] = blocked[5, 5:16] = blocked[15, 5:16] = True  # a small pen
    blocked[30, 40] = True
    cm = costmap(blocked)
    assert why_unreachable(cm, cm.multiplier, (20, 20), (30, 40), 0.2) == Unreachable.GOAL_BLOCKED
    assert why_unreachable(cm, cm.multiplier, (20, 20), (30, 42), 0.2) == Unreachable.GOAL_BLOCKED  # 0.1 m
    assert why_unreachable(cm, cm.multiplier, (10, 10), (30, 20), 0.2) == Unreachable.ROBOT_ENCLOSED


def test_approach_goes_to_the_reachable_cell_nearest_the_goal() -> None:
    blocked = np.zeros((20, 40), dtype=bool)
    blocked[:, 20] = True  # a wall across the map
    cm = costmap(blocked)
    plan = approach(cm.multiplier, (10, 2), (10, 30), RES)
    assert plan is not None and plan.path[0] == (10, 2)
    assert plan.path[-1] == (10, 15)  # 0.25 m from the wall's cells, the radius kept: the last standable
    assert approach(cm.multiplier, (10, 15), (10, 30), RES) is None  # already there


def test_bad_patience_is_refused() -> None:
    with pytest.raises(ValueError, match="patience_frames"):
        GotoConfig(patience_frames=0)
    for count in ("patience_frames", "progress_frames", "unknown_region_cells", "unseen_patience_frames"):
        for bad in (0, 2.5, True):
            with pytest.raises(ValueError, match=count):
                GotoConfig(**{count: bad})
    for name, value in (("movement", -0.5), ("progress", float("nan")), ("body_radius", True)):
        with pytest.raises(ValueError, match=name):
            GotoConfig(**{name: value})


def spurious_cell_beside_the_robot() -> Simulation:
    """lab from its start, with one spurious blocked cell in the map 0.22 m to the robot's left,
    outside the cameras' view (the robot cannot see it clear)."""
    sim = Simulation.with_agent()
    sim.reset(load_scenario("lab"))
    agent = sim.agent
    assert agent is not None
    pose = agent.T_odom_robot
    x, y = pose.apply(np.array([0.0, 0.22]))
    values = agent.grid.values.copy()
    values[agent.grid.world_to_cell(float(x), float(y))] = 255
    agent.grid = dataclasses.replace(agent.grid, values=values)
    stages = agent.stages
    agent.costmap = costmaps.build(agent.grid, stages.grid, agent.costmap.short_term, stages.costmap)
    assert not agent.costmap.standable[agent.costmap.world_to_cell(pose.x, pose.y)]
    return sim


def test_beside_a_spurious_blocked_cell_a_goto_reaches_a_goal_2_m_away() -> None:
    sim = spurious_cell_beside_the_robot()
    agent, world = sim.agent, sim.world
    assert agent is not None and world is not None
    pose = agent.T_odom_robot
    goal = pose.apply(np.array([2.0, 0.0]))
    agent.set_goal(float(goal[0]), float(goal[1]))
    assert agent.plan is not None  # a plan at once, out of the inflated zone first
    while agent.mode == Mode.GOTO and world.time < 60.0:
        sim.step()
    assert agent.status == "reached" and world.collisions == 0


def test_beside_a_spurious_blocked_cell_an_exploration_does_not_end_at_once() -> None:
    sim = spurious_cell_beside_the_robot()
    agent, world = sim.agent, sim.world
    assert agent is not None and world is not None
    agent.start_exploring()
    assert agent.mode == Mode.EXPLORE and len(agent.path_world) > 0
    for _ in range(200):
        sim.step()
    assert agent.mode == Mode.EXPLORE and world.collisions == 0


def test_unknown_regions_keep_only_regions_of_the_stated_size() -> None:
    unknown = np.zeros((10, 10), dtype=bool)
    unknown[1:3, 1:3] = True  # 4 cells
    unknown[5:10, 5] = True  # 5 cells, one region (8-connected with the next)
    unknown[9, 6] = True
    kept = goto.unknown_regions(unknown, 5)
    assert kept.sum() == 6 and not kept[1:3, 1:3].any()
    assert (goto.unknown_regions(unknown, 1) == unknown).all()


def test_unseen_space_that_holds_the_robot_for_the_patience_becomes_an_obstacle() -> None:
    values = np.zeros((60, 60), dtype=np.uint8)
    values[0:45, 30:34] = 128  # an unknown band across the straight way (a blank wall's floor)
    cm = costmaps.build(OccupancyGrid(values=values, resolution=RES), GRID, ShortTermLayer(), CONFIG)
    assert cm.unknown[20, 30] and not cm.blocked.any()
    start, goal = (20, 25), (20, 50)
    navigator = goto.GoalNavigator(goal, GOTO)
    step = navigator.replan(cm, start)
    assert step.plan is not None and (20, 30) in step.plan.path  # straight through the unknown band
    assert navigator.unseen is not None and navigator.unseen[20, 30]
    # held by the band: one frame is not enough (GOTO.unseen_patience_frames = 2), two are
    for _ in range(GOTO.unseen_patience_frames):
        assert navigator.excluded is not None and not navigator.excluded.any()
        navigator.held_by_unseen((20, 30))
        step = navigator.replan(cm, start)
    excluded = navigator.excluded
    assert excluded is not None and excluded[20, 30] and excluded[12, 30] and not excluded[11, 30]
    assert step.plan is not None and step.plan.path[-1] == goal
    assert not any(excluded[cell] for cell in step.plan.path)
    # the excluded cells are inflated as obstacles: the plan keeps the robot's radius from them
    res = CONFIG.planner.resolution
    gaps = [np.hypot(*(np.argwhere(excluded) - np.array(cell)).T).min() * res for cell in step.plan.path]
    assert min(gaps) >= CONFIG.planner.robot_radius - 1e-9
    # the excluded cells no longer stop the robot (they are obstacles now, not unseen space)
    assert navigator.unseen is not None and not (navigator.unseen & excluded).any()
    # a frame in which unseen space held the robot counts; one in which nothing did resets the count
    navigator.held_by_unseen((30, 30))
    navigator.replan(cm, start)
    assert navigator.held_frames == 1
    navigator.replan(cm, start)
    assert navigator.held_frames == 0


def test_a_goal_in_unseen_space_that_held_the_robot_is_given_up_as_goal_unseen() -> None:
    values = np.zeros((60, 60), dtype=np.uint8)
    values[0:45, 30:34] = 128  # the unknown band before a blank wall; the goal lies in it
    cm = costmaps.build(OccupancyGrid(values=values, resolution=RES), GRID, ShortTermLayer(), CONFIG)
    goal = (20, 31)
    navigator = goto.GoalNavigator(goal, GOTO)
    step = navigator.replan(cm, (20, 15))
    assert step.plan is not None and step.plan.path[-1] == goal
    for _ in range(GOTO.unseen_patience_frames):
        navigator.held_by_unseen((20, 30))
        step = navigator.replan(cm, (20, 15))
    assert step.approaching and step.plan is not None  # the goal is an obstacle now: go near it
    nearest = step.plan.path[-1]
    for _ in range(GOTO.patience_frames):
        step = navigator.replan(cm, nearest)
    assert step.unreachable == goto.Unreachable.GOAL_UNSEEN
    # a goal blocked by what the robot saw keeps its reason
    seen = values.copy()
    seen[20, 31] = 255
    cm_seen = costmaps.build(OccupancyGrid(values=seen, resolution=RES), GRID, ShortTermLayer(), CONFIG)
    plain = goto.GoalNavigator(goal, GOTO)
    step = plain.replan(cm_seen, (20, 15))
    assert step.approaching and step.plan is not None
    nearest = step.plan.path[-1]
    for _ in range(GOTO.patience_frames):
        step = plain.replan(cm_seen, nearest)
    assert step.unreachable == goto.Unreachable.GOAL_BLOCKED
