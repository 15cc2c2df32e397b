"""Facts about exploration on tiny hand-made grids."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import new_sim

from spinoza.agent import Mode, Status
from spinoza.mapping import costmap as costmaps
from spinoza.navigation import explore, planning
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import SimulationConfig

CONFIG = planning.PlannerConfig(resolution=1.0, robot_radius=0.0, safe_distance=1.0, alpha_max=1.0)


def test_the_target_is_the_nearest_unknown_cell_and_the_path_leads_there() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    unknown = np.zeros((10, 10), dtype=bool)
    unknown[0, 9] = True  # 9 diagonal-and-straight cells away: cost 9
    unknown[9, 3] = True  # cost 3 + 6 * ... from (6, 0): 3 rows down, 3 cols right = 3 sqrt 2
    step = explore.explore(blocked, unknown, (6, 0), CONFIG)
    assert not step.done
    assert step.target == (9, 3)
    assert step.cost == pytest.approx(3 * np.sqrt(2))
    # the path stops at the frontier, the last known cell before the target
    assert step.path == [(6, 0), (7, 1), (8, 2)]


def test_exploration_ends_when_no_unknown_cell_is_reachable_and_says_why() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[:, 5] = True  # a wall splits the grid
    unknown = np.zeros((10, 10), dtype=bool)
    unknown[2, 8] = unknown[7, 7] = True  # behind the wall: enclosed
    config = planning.PlannerConfig(resolution=1.0, robot_radius=1.5, safe_distance=2.0, alpha_max=1.0)
    unknown[3, 4] = True  # next to the wall: within the robot radius
    step = explore.explore(blocked, unknown, (5, 1), config)
    assert step.done and step.path == [] and step.target is None
    assert step.report == explore.UnknownReport(unknown_cells=3, too_close_to_obstacles=1, enclosed=2)


def test_the_robot_body_stays_in_known_space_on_the_way_to_the_frontier() -> None:
    blocked = np.zeros((7, 14), dtype=bool)
    unknown = np.zeros((7, 14), dtype=bool)
    unknown[:, 10:] = True
    config = planning.PlannerConfig(resolution=1.0, robot_radius=2.0, safe_distance=3.0, alpha_max=1.0)
    step = explore.explore(blocked, unknown, (3, 0), config)
    assert step.target == (3, 10)
    assert step.cost == pytest.approx(10.0)
    # a robot of radius 2 cells stops with its footprint two cells short of the unknown columns
    assert step.path[-1] == (3, 7)


def test_excluded_cells_are_no_longer_targets() -> None:
    blocked = np.zeros((5, 10), dtype=bool)
    unknown = np.zeros((5, 10), dtype=bool)
    unknown[2, 4] = unknown[2, 8] = True
    excluded = np.zeros_like(unknown)
    excluded[2, 4] = True  # looked at, still unknown
    step = explore.explore(blocked, unknown, (2, 0), CONFIG, excluded=excluded)
    assert step.target == (2, 8)
    done = explore.explore(blocked, unknown, (2, 0), CONFIG, excluded=unknown)
    assert done.done and done.report is not None and done.report.unobservable == 2


def test_start_outside_the_grid_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the grid"):
        explore.explore(np.zeros((3, 3), bool), np.zeros((3, 3), bool), (5, 5), CONFIG)


def _multiplier(blocked: np.ndarray) -> np.ndarray:
    return planning.alpha(planning.obstacle_distance(blocked, CONFIG.resolution), CONFIG)


def test_a_region_smaller_than_min_region_is_no_source_and_is_reported_too_small() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    unknown = np.zeros((10, 10), dtype=bool)
    unknown[6, 3:5] = True  # two cells, 3 from the robot
    unknown[0:3, 7:10] = True  # nine cells, farther
    multiplier = _multiplier(blocked)
    every = explore.explore_on(multiplier, unknown, (6, 0), CONFIG)
    assert every.target == (6, 3)
    big = explore.explore_on(multiplier, unknown, (6, 0), CONFIG, min_region=3)
    assert big.target == (2, 7)  # the nearest cell of the nine: 4 rows up, 7 cols right
    unknown[0:3, 7:10] = False
    done = explore.explore_on(multiplier, unknown, (6, 0), CONFIG, min_region=3)
    assert done.done and done.target is None
    assert done.report == explore.UnknownReport(
        unknown_cells=2, too_close_to_obstacles=0, enclosed=0, unobservable=0, too_small=2
    )
    # a region of exactly min_region cells is a source; regions join diagonally (8-connected)
    unknown[7, 5] = True
    assert explore.explore_on(multiplier, unknown, (6, 0), CONFIG, min_region=3).target == (6, 3)


@pytest.mark.parametrize("min_region", [0, -1, 2.5, True])
def test_min_region_must_be_a_whole_number_of_cells_at_least_1(min_region: object) -> None:
    with pytest.raises(ValueError, match="min_region"):
        explore.Explorer((10, 10), CONFIG, min_region)  # type: ignore[arg-type]


def test_the_agent_takes_min_unknown_region_and_refuses_a_bad_one_changing_nothing() -> None:
    sim, agent = new_sim(min_unknown_region=5)
    sim.reset(load_scenario("maze"), seed=1)
    assert agent.explorer.min_region == 5
    before = agent.config
    with pytest.raises(ValueError, match="min_region"):
        agent.configure(dataclasses.replace(before, min_unknown_region=0))
    assert agent.config is before and agent.explorer.min_region == 5
    agent.configure(dataclasses.replace(before, min_unknown_region=1))
    assert agent.explorer.min_region == 1


def _walled_off(
    open_wall: bool, shape: tuple[int, int] = (5, 10), wall: int = 5, unknown_cols: slice = slice(7, None)
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A grid of ``shape`` split by a wall at column ``wall`` (with a gap at the middle row when
    ``open_wall``), the ``unknown_cols`` beyond it unknown: (multiplier, travel, unknown) for
    :meth:`Explorer.replan`."""
    blocked = np.zeros(shape, dtype=bool)
    blocked[:, wall] = True
    if open_wall:
        blocked[shape[0] // 2, wall] = False
    unknown = np.zeros(shape, dtype=bool)
    unknown[:, unknown_cols] = True
    multiplier = planning.alpha(planning.obstacle_distance(blocked, CONFIG.resolution), CONFIG)
    return multiplier, multiplier, unknown


def test_exploration_ends_only_after_patience_frames_without_a_source_and_a_source_resets_the_count() -> None:
    explorer = explore.Explorer((5, 10), CONFIG, patience_frames=3)
    shut = _walled_off(open_wall=False)
    checking, done = explore.ExplorerState.CHECKING, explore.ExplorerState.DONE
    states = [explorer.replan(*shut, (2, 0)).done and explorer.state for _ in range(2)]
    assert states == [checking] * 2 and not explorer.done
    # the passage opens again (a frame's stray mark cleared): the count starts afresh
    step = explorer.replan(*_walled_off(open_wall=True), (2, 0))
    assert step.target == (2, 7) and explorer.state == explore.ExplorerState.TRAVELLING
    assert explorer.fruitless == 0
    # shut again: the last step is held while its target is unknown, until the patience runs out
    assert explorer.replan(*shut, (2, 0)) is step and explorer.fruitless == 1
    assert explorer.replan(*shut, (2, 0)) is step and explorer.fruitless == 2
    assert explorer.replan(*shut, (2, 0)).done and explorer.state == done and explorer.done
    explorer.restart()
    assert not explorer.done and explorer.fruitless == 0


def test_a_step_whose_target_was_looked_at_or_became_known_is_not_held() -> None:
    multiplier, travel, unknown = _walled_off(open_wall=True)
    explorer = explore.Explorer((5, 10), CONFIG, patience_frames=5)
    step = explorer.replan(multiplier, travel, unknown, (2, 0))
    explorer.look_heading_error(0.0, 0.0)  # faced for a frame: the look is made
    shut = _walled_off(open_wall=False)
    assert explorer.replan(*shut, (2, 0)).done and explorer.state == explore.ExplorerState.CHECKING
    assert explorer.excluded[step.target]  # still unknown after the look: excluded
    explorer = explore.Explorer((5, 10), CONFIG, patience_frames=5)
    step = explorer.replan(multiplier, travel, unknown, (2, 0))
    seen = shut[2].copy()
    seen[step.target] = False  # the target became known on the way
    assert explorer.replan(shut[0], shut[1], seen, (2, 0)).done
    assert explorer.state == explore.ExplorerState.CHECKING


@pytest.mark.parametrize("patience", [0, -2, 1.5, True])
def test_patience_frames_must_be_a_whole_number_of_frames_at_least_1(patience: object) -> None:
    with pytest.raises(ValueError, match="patience_frames"):
        explore.Explorer((10, 10), CONFIG, patience_frames=patience)  # type: ignore[arg-type]


def test_the_agent_turns_on_the_spot_while_checking_then_ends_the_exploration() -> None:
    # the ideal range sensor: the exploration's end does not hang on stereo noise
    sim, agent = new_sim(SimulationConfig(carried="ideal"), explore_patience_frames=4)
    sim.reset(load_scenario("maze"), seed=1)
    agent.start_exploring()
    frames: list[tuple[explore.ExplorerState, float, float, float]] = []
    seen = agent.frames
    while agent.mode == Mode.EXPLORE and sim.time < 900:
        sim.step()
        if agent.frames != seen:
            seen, pose = agent.frames, sim.T_world_robot
            frames.append((agent.explorer.state, pose.x, pose.y, pose.theta))
    assert agent.status == Status.EXPLORED and agent.explorer.fruitless == 4
    states = [state for state, *_ in frames]
    assert states[-4:] == [explore.ExplorerState.CHECKING] * 3 + [explore.ExplorerState.DONE]
    assert states[-5] != explore.ExplorerState.CHECKING  # three fruitless frames, then the fourth ends it
    # from the frame after the first fruitless one (the robot had to stop from the path's speed)
    (_, x0, y0, th0), (_, x1, y1, th1) = frames[-3], frames[-1]
    assert math.hypot(x1 - x0, y1 - y0) < 0.01, (x0, y0, x1, y1)  # on the spot
    turned = (th1 - th0) % (2 * math.pi)
    assert turned == pytest.approx(2 * 0.5 * explore.LOOK_AROUND_TURN, abs=0.1)
    with pytest.raises(ValueError, match="explore_patience_frames"):
        agent.configure(dataclasses.replace(agent.config, explore_patience_frames=0))
    assert agent.explorer.patience_frames == 4


# -- the search through disputed cells ---------------------------------------------------------------


def _refuse() -> tuple[np.ndarray, np.ndarray]:
    """A second search that must not be asked for."""
    raise AssertionError("asked for")


def _room_behind_a_wall(open_wall: bool, room_cols: int = 48) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 40 x 60 grid split by a wall at column 10 (open at row 20 when ``open_wall``), ``room_cols``
    columns of unknown cells from column 12 (:func:`_walled_off`)."""
    return _walled_off(open_wall, (40, 60), 10, slice(12, 12 + room_cols))


def test_with_no_source_the_explorer_searches_through_disputed_cells_and_stops_before_them() -> None:
    explorer = explore.Explorer((40, 60), CONFIG)
    shut_multiplier, shut_travel, unknown = _room_behind_a_wall(open_wall=False)
    opened, opened_travel, _ = _room_behind_a_wall(open_wall=True)
    step = explorer.replan(shut_multiplier, shut_travel, unknown, (20, 0), lambda: (opened, opened_travel))
    assert not step.done and step.target == (20, 12)  # through the disputed cell (20, 10)
    # the frame's own costmap refuses (20, 10): the robot goes as near as it may, and looks
    assert step.path == [(20, c) for c in range(10)]
    assert explorer.state == explore.ExplorerState.TRAVELLING and explorer.fruitless == 0
    # without the second search the same frame finds nothing
    alone = explore.Explorer((40, 60), CONFIG)
    assert alone.replan(shut_multiplier, shut_travel, unknown, (20, 0)).done

    # on its way the step stands, the second search not made again, and no frame counts as fruitless
    assert explorer.replan(shut_multiplier, shut_travel, unknown, (20, 5), _refuse) is step
    assert explorer.fruitless == 0
    # looked at and still unknown: excluded, and the next frame searches through the cells again
    explorer.look_heading_error(0.0, 0.0)
    again = explorer.replan(shut_multiplier, shut_travel, unknown, (20, 9), lambda: (opened, opened_travel))
    assert explorer.excluded[20, 12] and again.target not in (None, (20, 12)) and not again.done


def test_a_region_behind_disputed_cells_smaller_than_the_minimum_is_no_source() -> None:
    cols = explore.DISPUTED_MIN_REGION // 40 - 1  # 40 rows of them: under the minimum
    shut_multiplier, shut_travel, unknown = _room_behind_a_wall(open_wall=False, room_cols=cols)
    opened, opened_travel, _ = _room_behind_a_wall(open_wall=True, room_cols=cols)
    explorer = explore.Explorer((40, 60), CONFIG)
    step = explorer.replan(shut_multiplier, shut_travel, unknown, (20, 0), lambda: (opened, opened_travel))
    assert step.done and explorer.state == explore.ExplorerState.CHECKING
    big_multiplier, big_travel, big_unknown = _room_behind_a_wall(open_wall=False, room_cols=cols + 1)
    big_open, big_open_travel, _ = _room_behind_a_wall(open_wall=True, room_cols=cols + 1)
    fresh = explore.Explorer((40, 60), CONFIG)
    assert not fresh.replan(
        big_multiplier, big_travel, big_unknown, (20, 0), lambda: (big_open, big_open_travel)
    ).done


def test_cells_looked_at_do_not_shrink_a_region_behind_disputed_cells_under_the_minimum() -> None:
    cols = explore.DISPUTED_MIN_REGION // 40  # exactly the minimum
    shut_multiplier, shut_travel, unknown = _room_behind_a_wall(open_wall=False, room_cols=cols)
    opened, opened_travel, _ = _room_behind_a_wall(open_wall=True, room_cols=cols)
    explorer = explore.Explorer((40, 60), CONFIG)
    explorer.excluded[15:26, 12:20] = True  # looked at before, round the nearest cells
    step = explorer.replan(shut_multiplier, shut_travel, unknown, (20, 0), lambda: (opened, opened_travel))
    assert not step.done and step.target is not None and not explorer.excluded[step.target]


def test_the_second_search_is_not_made_while_the_frames_own_finds_a_source() -> None:
    explorer = explore.Explorer((40, 60), CONFIG)
    step = explorer.replan(*_room_behind_a_wall(open_wall=True), (20, 0), _refuse)
    assert step.target == (20, 12) and step.path[-1] == (20, 11)


def test_disputed_cells_are_blocked_by_one_net_mark_and_seen_free_in_two_frames() -> None:
    values = np.array([[158, 187, 188, 158, 128, 98]], dtype=np.uint8)
    seen_free = np.array([[2, 9, 9, 1, 9, 9]], dtype=np.uint8)
    disputed = explore.disputed_cells(values, seen_free, 158, 30)
    np.testing.assert_array_equal(disputed, [[True, True, False, False, False, False]])


def test_the_agent_counts_the_frames_each_cell_was_seen_free_for_the_second_search_without_the_tracker() -> (
    None
):
    sim, agent = new_sim(tracker=None, explore_disputed=True)
    sim.reset(load_scenario("lab"), seed=1)
    for _ in range(20):
        sim.step()
    assert agent.frames >= 2 and int(agent.seen_free.max()) >= 2


def test_the_agents_second_search_opens_only_its_disputed_cells_and_is_off_by_default() -> None:
    sim, agent = new_sim(explore_disputed=True)
    sim.reset(load_scenario("lab"), seed=1)
    for _ in range(20):
        sim.step()
    cm, start = agent.costmap, agent._start_cell()
    blocked = np.argwhere(cm.blocked & (agent.grid.values < 188))
    assert len(blocked) >= 2
    (r1, c1), (r2, c2) = blocked[0], blocked[-1]
    agent.seen_free[r1, c1], agent.seen_free[r2, c2] = 2, 1  # disputed, and seen free once only
    multiplier, travel = agent._disputed_search(start)()
    cells = explore.disputed_cells(agent.grid.values, agent.seen_free, 158, 30)
    cells &= ~costmaps.short_term_cells(cm.short_term, cm.shape, cm.resolution, cm.origin)  # readings now
    relaxed = cm.without_blocked(cells)
    np.testing.assert_array_equal(multiplier, relaxed.multiplier)
    assert (
        relaxed.blocked.sum() < cm.blocked.sum() and not relaxed.blocked[r1, c1] and relaxed.blocked[r2, c2]
    )
    assert travel.shape == multiplier.shape
    assert new_sim()[1].config.explore_disputed is False
