"""The layered costmap (spinoza.mapping.costmap): exact values on tiny grids, as Nav2's costmap tests,
the short-term layer's expiry, and one costmap per frame in the loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.agent import Agent, AgentConfig
from spinoza.geometry import Pose2
from spinoza.mapping import costmap as costmaps
from spinoza.mapping import inflation
from spinoza.mapping.costmap import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
    CostmapConfig,
    ShortTermLayer,
)
from spinoza.mapping.grid import GridConfig, OccupancyGrid
from spinoza.navigation.planning import PlannerConfig
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import Simulation

# 1 m cells: radius 1 m, safe distance 3 m, alpha_max 5 (alpha falls by 2 per metre)
PLANNER = PlannerConfig(resolution=1.0, robot_radius=1.0, safe_distance=3.0, alpha_max=5.0)
CONFIG = CostmapConfig(planner=PLANNER)
GRID = GridConfig(resolution=1.0, footprint_radius=0.0)


def occupancy(rows: list[str]) -> OccupancyGrid:
    """'#' blocked, '.' clear, '?' unknown; the first string is the top row (largest y)."""
    value = {"#": 255, ".": 0, "?": 128}
    values = np.array([[value[c] for c in row] for row in reversed(rows)], dtype=np.uint8)
    return OccupancyGrid(values=values, resolution=1.0)


def test_the_layers_give_nav2_costs_cell_by_cell() -> None:
    cm = costmaps.build(occupancy([".....", "#....", ".....", "....?"]), GRID, ShortTermLayer(), CONFIG)
    cost = cm.cost()[::-1]  # top row first, as drawn above
    # the blocked cell is lethal; o < 1 m nowhere else, so no cell is merely inscribed; at o = 1 the
    # multiplier is alpha_max (252), at o = 2 it is 3 (126), at o >= 3 free; the unknown cell (o > 3)
    # carries no information
    s2 = math.sqrt(2.0)
    expected_o = np.array(
        [[1, s2, 1 + s2, 2 + s2, 3 + s2], [0, 1, 2, 3, 4], [1, s2, 1 + s2, 2 + s2, 3 + s2],
         [2, 1 + s2, 2 * s2, 1 + 2 * s2, 2 + 2 * s2]]
    )  # fmt: skip
    np.testing.assert_allclose(cm.clearance[::-1], expected_o)
    assert cost[1, 0] == LETHAL_OBSTACLE
    assert cost[1, 1] == 252 and cost[0, 0] == 252  # o = 1: alpha_max
    assert cost[1, 2] == 126  # o = 2: alpha 3, half way
    assert cost[1, 3] == FREE_SPACE and cost[1, 4] == FREE_SPACE
    assert cost[3, 4] == NO_INFORMATION
    assert INSCRIBED_INFLATED_OBSTACLE not in cost


def test_a_cell_nearer_than_the_radius_is_inscribed() -> None:
    config = CostmapConfig(planner=PlannerConfig(resolution=1.0, robot_radius=1.5, safe_distance=3.0))
    cm = costmaps.build(occupancy(["...", ".#.", "..."]), GRID, ShortTermLayer(), config)
    cost = cm.cost()
    assert cost[1, 1] == LETHAL_OBSTACLE
    assert (cost[[0, 1, 1, 2], [1, 0, 2, 1]] == INSCRIBED_INFLATED_OBSTACLE).all()  # o = 1 < 1.5
    assert cost[0, 0] == INSCRIBED_INFLATED_OBSTACLE  # o = sqrt 2 < 1.5: inscribed too
    assert not cm.standable[1, 0] and not cm.standable[0, 0]
    big = costmaps.build(occupancy(["....", ".#..", "....", "...."]), GRID, ShortTermLayer(), config)
    assert big.cost()[3, 3] != INSCRIBED_INFLATED_OBSTACLE  # o = 1 + sqrt 2 >= 1.5


def test_the_multiplier_is_the_inflation_layer_of_the_obstacle_layer() -> None:
    cm = costmaps.build(occupancy(["#...", "....", "..?."]), GRID, ShortTermLayer(), CONFIG)
    np.testing.assert_array_equal(cm.multiplier, inflation.alpha(cm.clearance, PLANNER))
    assert cm.blocked.sum() == 1 and cm.unknown.sum() == 1 and not (cm.blocked & cm.unknown).any()


def test_a_costmap_without_some_blocked_cells_is_the_one_built_without_them() -> None:
    rows = ["#.....#", "...#...", "......?", "##....."]
    cm = costmaps.build(occupancy(rows), GRID, ShortTermLayer(), CONFIG)
    cells = np.zeros(cm.shape, dtype=bool)
    cells[2, 3] = True  # the middle '#' (rows are drawn top first)
    relaxed = cm.without_blocked(cells)
    opened = costmaps.build(
        occupancy(["#.....#", ".......", "......?", "##....."]), GRID, ShortTermLayer(), CONFIG
    )
    np.testing.assert_array_equal(relaxed.blocked, opened.blocked)
    np.testing.assert_array_equal(relaxed.clearance, opened.clearance)
    np.testing.assert_array_equal(relaxed.multiplier, opened.multiplier)
    np.testing.assert_array_equal(relaxed.unknown, cm.unknown)
    assert cm.blocked[2, 3]  # the frame's own is unchanged


def test_short_term_readings_expire_after_their_keep_time() -> None:
    layer = ShortTermLayer().add(np.array([[1.5, 1.5]]), 0.0, keep=1.0)
    layer = layer.add(np.array([[2.5, 0.5]]), 0.5, keep=1.0)
    assert len(layer.points) == 2
    layer = layer.add(np.zeros((0, 2)), 1.2, keep=1.0)  # the first reading is now 1.2 s old
    np.testing.assert_array_equal(layer.points, [[2.5, 0.5]])
    newest_only = ShortTermLayer().add(np.array([[1.0, 1.0]]), 0.0, 0.0).add(np.zeros((0, 2)), 0.5, 0.0)
    assert newest_only.points.size == 0


def test_a_reading_out_of_view_lives_its_longer_keep_time() -> None:
    layer = ShortTermLayer().add(np.array([[1.5, 1.5], [2.5, 1.5]]), 0.0, keep=1.0)
    beside = np.array([True, False])  # the first is out of the view
    kept = layer.add(np.zeros((0, 2)), 3.0, 1.0, None, beside, 4.0)
    assert kept.points.tolist() == [[1.5, 1.5]]
    assert len(layer.add(np.zeros((0, 2)), 4.5, 1.0, None, beside, 4.0).points) == 0
    # a shorter keep out of view changes nothing
    assert len(layer.add(np.zeros((0, 2)), 3.0, 1.0, None, beside, 0.5).points) == 0


def test_marked_short_term_readings_block_their_cells() -> None:
    layer = ShortTermLayer().add(np.array([[3.5, 1.5]]), 0.0, keep=0.0)
    grid = occupancy(["....?", ".....", "....."])
    plain = costmaps.build(grid, GRID, layer, CONFIG)
    marked = costmaps.build(grid, GRID, layer, CostmapConfig(planner=PLANNER, mark_short_term=True))
    assert not plain.blocked[1, 3] and marked.blocked[1, 3]
    assert marked.clearance[1, 2] == 1.0 and math.isinf(plain.clearance[1, 2])


def test_predicted_discs_block_the_cells_whose_centre_they_cover_when_marked() -> None:
    # a disc of radius 1 m centred on cell (1, 2)'s centre covers it and its four neighbours' centres
    layer = ShortTermLayer().with_predicted(np.array([[2.5, 1.5, 1.0]]))
    grid = occupancy([".....", ".....", "....."])
    plain = costmaps.build(grid, GRID, layer, CONFIG)
    marked = costmaps.build(grid, GRID, layer, CostmapConfig(planner=PLANNER, mark_predicted=True))
    assert not plain.blocked.any()
    assert marked.blocked.astype(int).tolist() == [[0, 0, 1, 0, 0], [0, 1, 1, 1, 0], [0, 0, 1, 0, 0]]


def test_a_reading_seen_again_is_forgotten_and_one_out_of_view_or_hidden_is_kept() -> None:
    points = np.array([[1.0, 0.0], [0.3, 0.0], [1.0, 1.0], [2.0, 0.0], [1.0, -0.02]])
    bearing = np.array([-0.01, 0.0, 0.01])
    reach = np.array([1.5, 1.5, 1.5])
    seen = costmaps.seen_again(points, Pose2(0.0, 0.0, 0.0), bearing, reach, 0.03, 0.1)
    # seen through at 1 m and 0.3 m; 45 degrees off the view; beyond what the column saw (hidden by
    # the reading at 1.5 m); 1.15 degrees off, within the tolerance of the column at -0.57 degrees
    assert seen.tolist() == [True, True, False, False, True]
    nothing = costmaps.seen_again(points, Pose2(0.0, 0.0, 0.0), np.full(3, np.nan), reach, 0.03, 0.1)
    assert not nothing.any()


def test_a_held_reading_is_kept_and_restamped_and_new_readings_carry_when_they_were_made() -> None:
    layer = ShortTermLayer().add(np.array([[1.0, 0.0], [2.0, 0.0]]), 0.0, keep=1.0)
    assert layer.made.tolist() == [0.0, 0.0]
    held = layer.add(np.array([[3.0, 0.0]]), 2.0, 1.0, held=np.array([True, False]), made=np.array([np.nan]))
    # the held one lives on, stamped now, made when it was; the other expired; the new one's made NaN
    assert held.points.tolist() == [[1.0, 0.0], [3.0, 0.0]]
    assert held.stamps.tolist() == [2.0, 2.0]
    np.testing.assert_array_equal(held.made, [0.0, np.nan])
    # a layer built from points and stamps alone was made at its stamps
    assert ShortTermLayer(np.zeros((1, 2)), np.array([4.0])).made.tolist() == [4.0]


# a rig of five columns at -0.4 .. 0.4 rad; the robot at the origin facing +x
COLUMNS = np.array([-0.4, -0.2, 0.0, 0.2, 0.4])


def test_a_near_reading_is_hidden_while_its_column_sees_neither_floor_nor_surface_past_it() -> None:
    points = np.array([[0.5, 0.0], [0.5, 0.1], [0.5, 0.5], [1.0, 0.0], [0.4, -0.1], [0.3, 0.0]])
    layer = ShortTermLayer(points, np.zeros(6), made=np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.nan]))
    floor_seen = np.array([0.0, 0.0, 0.0, 1.2, 0.0])  # column 3 (0.2 rad) sees the floor
    valid = np.array([True, False, False, False, False])
    column_range = np.array([0.45, np.nan, np.nan, np.nan, np.nan])
    hidden, column = costmaps.hidden_near(
        layer, Pose2(0.0, 0.0, 0.0), COLUMNS, floor_seen, valid, column_range, 1.0, 0.8, 5.0, 0.1
    )
    # ahead at 0.5 m: column 2, blind; 0.2 rad left: column 3, which sees the floor; 45 degrees:
    # outside the view; 1 m: beyond reach; -0.24 rad at 0.41 m: column 1 (nearest), blind; a reading
    # put at the nearest range (made NaN) is never held
    assert hidden.tolist() == [True, False, False, False, True, False]
    assert column.tolist()[:2] == [2, 3] and column[4] == 1
    # a column that sees a surface as far as the reading (less 0.1 m) sees past it
    seen = costmaps.hidden_near(
        layer,
        Pose2(0.0, 0.0, 0.0),
        COLUMNS,
        floor_seen,
        np.ones(5, bool),
        np.full(5, 0.45),
        1.0,
        0.8,
        5.0,
        0.1,
    )[0]
    assert seen.tolist() == [False] * 6
    # made more than the hold before now: no longer held
    late = costmaps.hidden_near(
        layer, Pose2(0.0, 0.0, 0.0), COLUMNS, floor_seen, valid, column_range, 5.5, 0.8, 5.0, 0.1
    )[0]
    assert not late.any()


@pytest.mark.parametrize("hold", [-1.0, math.inf, True])
def test_a_bad_near_hold_is_refused_naming_it(hold: object) -> None:
    sim = Simulation.with_agent(None, AgentConfig(near_hold=hold))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="near_hold"):
        sim.reset(load_scenario("calibration"))


def test_bad_keep_time_is_refused() -> None:
    with pytest.raises(ValueError, match="short_term_keep"):
        CostmapConfig(short_term_keep=-1.0)


def test_the_loop_builds_one_costmap_per_frame(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"build": 0, "chamfer": 0, "update": 0}
    build, chamfer, update = costmaps.build, costmaps.obstacle_distance, costmaps.update_obstacle_distance

    def counted_build(*args: object, **kwargs: object) -> costmaps.Costmap:
        calls["build"] += 1
        return build(*args, **kwargs)  # type: ignore[arg-type]

    def counted_chamfer(*args: object, **kwargs: object) -> np.ndarray:
        calls["chamfer"] += 1
        return chamfer(*args, **kwargs)  # type: ignore[arg-type]

    def counted_update(*args: object, **kwargs: object) -> tuple[np.ndarray, object]:
        calls["update"] += 1
        return update(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(costmaps, "build", counted_build)
    monkeypatch.setattr(costmaps, "obstacle_distance", counted_chamfer)
    monkeypatch.setattr(costmaps, "update_obstacle_distance", counted_update)
    import spinoza.navigation.planning as planning

    planned = {"n": 0}
    monkeypatch.setattr(planning, "obstacle_distance", lambda *a, **k: planned.__setitem__("n", 1))
    sim = Simulation(agent=Agent())
    sim.reset(load_scenario("lab"))
    agent = sim.agent
    assert agent is not None
    agent.start_exploring()
    clearances_equal = []
    for _ in range(100):
        sim.step()
        if agent.frames != len(clearances_equal) + 1:
            continue
        cm = agent.costmap  # each frame's, updated from the last: the whole grid's floats
        full = chamfer(cm.blocked, cm.resolution, cm.config.clearance_reach)
        clearances_equal.append(np.array_equal(cm.clearance, full))
    # one at reset (the empty map) and one per frame (the first frame's at reset too), no more: the
    # empty map's over the whole grid, every later one updated from the last frame's
    assert calls["build"] == agent.frames + 1
    assert calls["chamfer"] == 1 and calls["update"] == calls["build"] - 1
    assert len(clearances_equal) >= 8 and all(clearances_equal)
    assert agent.costmap.config.clearance_reach == costmaps.CLEARANCE_REACH
    assert planned["n"] == 0  # the planner and the explorer never recompute the distance field
