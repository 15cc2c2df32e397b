"""Planning (spinoza.navigation.planning): chamfer distance, alpha, wavefront, descent, plan,
exploration, errors.

Hand-made 10x10 grids with exact values (Nav2's costmap tests are the model); ``[row, col]`` cells.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from spinoza.bench.plan import random_rectangles, scipy_graph, scipy_wave
from spinoza.navigation import planning
from spinoza.navigation.planning import SQRT2, DescentRule, PlannerConfig

S = SQRT2
OCTILE = PlannerConfig(resolution=1.0, robot_radius=0.0, safe_distance=1.0, alpha_max=1.0)
N = 10


def grid(*cells: tuple[int, int], shape: tuple[int, int] = (N, N)) -> np.ndarray:
    blocked = np.zeros(shape, dtype=bool)
    for cell in cells:
        blocked[cell] = True
    return blocked


def octile(dr: int, dc: int) -> float:
    a, b = sorted((abs(dr), abs(dc)))
    return (b - a) + a * S


def cell(values: Any) -> tuple[int, int]:
    """A (row, col) of Python ints from any pair of integers (numpy rows, unravel_index results)."""
    return int(values[0]), int(values[1])


def random_grid(seed: int, shape: tuple[int, int] = (N, N), fraction: float = 0.25) -> np.ndarray:
    return np.random.default_rng(seed).random(shape) < fraction


# -- obstacle distance -----------------------------------------------------------------------------


def test_distance_around_one_blocked_cell_is_octile_in_metres() -> None:
    o = planning.obstacle_distance(grid((4, 5)), 0.05)
    expected = np.array([[octile(r - 4, c - 5) for c in range(N)] for r in range(N)]) * 0.05
    np.testing.assert_allclose(o, expected, rtol=0, atol=1e-15)
    assert o[4, 5] == 0.0
    assert o[4, 6] == 0.05 and o[4, 1] == 4 * 0.05 == 0.2  # whole cells are exact
    assert o[5, 6] == pytest.approx(S * 0.05, abs=1e-15)
    assert o[6, 8] == pytest.approx((1 + 2 * S) * 0.05, abs=1e-15)
    assert o[9, 0] == pytest.approx((5 * S) * 0.05, abs=1e-15)  # the grid's corner: the border is no obstacle


def test_distance_around_a_wall() -> None:
    # a wall along col 3 over rows 0..4; beyond its end the distance goes round the end cell (4, 3)
    o = planning.obstacle_distance(grid(*[(r, 3) for r in range(5)]), 1.0)
    assert o[0].tolist() == [3.0, 2.0, 1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert o[4].tolist() == [3.0, 2.0, 1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert o[5, 3] == 1.0 and o[7, 3] == 3.0
    assert o[5, 4] == pytest.approx(S, abs=1e-15)
    assert o[7, 5] == pytest.approx(1 + 2 * S, abs=1e-15)
    assert o[9, 9] == pytest.approx(1 + 5 * S, abs=1e-15)


def test_distance_with_nothing_blocked_is_inf_and_all_blocked_is_zero() -> None:
    assert np.isposinf(planning.obstacle_distance(grid(), 0.05)).all()
    assert (planning.obstacle_distance(np.ones((N, N), dtype=bool), 0.05) == 0).all()


@pytest.mark.parametrize("seed", range(5))
def test_distance_equals_the_shortest_8_connected_chain(seed: int) -> None:
    # the two-sweep transform equals a Dijkstra from every blocked cell over an all-passable grid
    blocked = random_grid(seed, (23, 31), 0.08)
    o = planning.obstacle_distance(blocked, 0.05)
    reference = planning.wavefront(np.ones(blocked.shape), blocked, 0.05)
    np.testing.assert_allclose(o, reference, rtol=1e-14, atol=0)


# -- alpha -----------------------------------------------------------------------------------------


def test_alpha_at_radius_half_way_and_safe_distance() -> None:
    config = PlannerConfig()  # radius 0.2, safe 0.6, alpha_max 8
    a = planning.alpha(np.array([0.0, 0.1, 0.199, 0.2, 0.4, 0.6, 1.0, np.inf]), config)
    assert np.isposinf(a[:3]).all()
    assert a[3] == 8.0
    assert a[4] == pytest.approx(4.5, abs=1e-12)
    assert a[5:].tolist() == [1.0, 1.0, 1.0]


def test_alpha_on_a_grid_in_cells() -> None:
    # at 0.05 m: closer than 4 cells impassable, 4 cells alpha_max, 8 cells half way, 12 cells 1
    o = planning.obstacle_distance(grid((0, 0), shape=(1, 14)), 0.05)
    a = planning.alpha(o, PlannerConfig())
    assert np.isposinf(a[0, :4]).all()
    assert a[0, 4] == 8.0
    assert a[0, 8] == pytest.approx(4.5, abs=1e-12)
    assert a[0, 6] == pytest.approx(8 - 7 * 0.5 / 2, abs=1e-12)
    assert a[0, 12:].tolist() == [1.0, 1.0]


def test_alpha_with_radius_zero_and_alpha_max_one_is_one_except_blocked() -> None:
    o = planning.obstacle_distance(grid((2, 2)), 0.05)
    a = planning.alpha(o, OCTILE)
    assert a[2, 2] == np.inf
    assert (np.delete(a.ravel(), 2 * N + 2) == 1.0).all()


# -- wavefront -------------------------------------------------------------------------------------


def test_wavefront_in_open_space_is_octile_distance() -> None:
    d = planning.wavefront(np.ones((N, N)), [(3, 4)], 0.5)
    expected = np.array([[octile(r - 3, c - 4) for c in range(N)] for r in range(N)]) * 0.5
    np.testing.assert_allclose(d, expected, rtol=0, atol=1e-13)


def test_wavefront_around_an_obstacle() -> None:
    # a wall in row 2 over cols 0..2, goal (0, 0): the wave goes round the wall's end at col 3
    mult = np.ones((N, N))
    mult[2, 0:3] = np.inf
    d = planning.wavefront(mult, [(0, 0)], 1.0)
    assert np.isposinf(d[2, 0:3]).all()
    assert d[0].tolist() == [float(c) for c in range(N)]
    assert d[1, 2] == pytest.approx(1 + S, abs=1e-12)
    assert d[2, 3] == pytest.approx(3 + S, abs=1e-12)  # (1, 2) -> (2, 3) would cut the corner (2, 2)
    assert d[3, 3] == pytest.approx(4 + S, abs=1e-12)
    assert d[3, 2] == pytest.approx(5 + S, abs=1e-12)  # not 3 + 2 sqrt 2: (2, 3) -> (3, 2) cuts (2, 2)
    assert d[3, 0] == pytest.approx(7 + S, abs=1e-12)
    assert d[4, 0] == pytest.approx(6 + 2 * S, abs=1e-12)


def test_a_step_costs_the_multiplier_of_the_cell_entered() -> None:
    mult = np.ones((N, N))
    mult[:, 5] = 3.0
    d = planning.wavefront(mult, [(0, 0)], 1.0)
    assert d[0].tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 7.0, 8.0, 9.0, 10.0, 11.0]


def test_the_whole_chain_on_a_one_row_grid() -> None:
    # radius 1, safe 5, alpha_max 5 at 1 m per cell: alpha(o = 1, 2, 3, 4, >= 5) = 5, 4, 3, 2, 1
    config = PlannerConfig(resolution=1.0, robot_radius=1.0, safe_distance=5.0, alpha_max=5.0)
    result = planning.plan(grid((0, 0), shape=(1, N)), (0, 1), (0, 9), config, full_field=True)
    assert result is not None
    assert result.multiplier[0].tolist() == [np.inf, 5.0, 4.0, 3.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    assert result.wave[0].tolist() == [np.inf, 18.0, 13.0, 9.0, 6.0, 4.0, 3.0, 2.0, 1.0, 0.0]
    assert (result.cost, result.length) == (18.0, 8.0)
    assert result.path == [(0, c) for c in range(1, N)]


def test_corner_cutting_is_forbidden() -> None:
    # (5, 4) -> (4, 5) passes between the blocked (4, 4) and (5, 5): forbidden, so the robot goes round
    blocked = grid((4, 4), (5, 5))
    result = planning.plan(blocked, (5, 4), (4, 5), OCTILE)
    assert result is not None
    assert result.cost == 6.0 and result.length == 6.0  # not sqrt 2: every diagonal by a corner is shut
    assert result.path == [(5, 4), (6, 4), (6, 5), (6, 6), (5, 6), (4, 6), (4, 5)]


def test_a_diagonal_line_of_blocked_cells_is_a_closed_wall() -> None:
    blocked = grid(*[(r, N - 1 - r) for r in range(N)])
    assert planning.plan(blocked, (0, 0), (N - 1, N - 1), OCTILE) is None
    d = planning.wavefront(planning.alpha(planning.obstacle_distance(blocked, 1.0), OCTILE), [(0, 0)], 1.0)
    assert np.isfinite(d[0, 8]) and np.isposinf(d[1, 9])


def test_an_unreachable_goal() -> None:
    ring = [(r, c) for r in range(2, 7) for c in range(2, 7) if r in (2, 6) or c in (2, 6)]
    blocked = grid(*ring)
    assert planning.plan(blocked, (0, 0), (4, 4), OCTILE) is None
    d = planning.wavefront(planning.alpha(planning.obstacle_distance(blocked, 1.0), OCTILE), [(4, 4)], 1.0)
    assert np.isfinite(d[3:6, 3:6]).all()
    assert np.isposinf(d[0, 0]) and np.isposinf(d[2, 2])
    assert planning.descend(d, (0, 0)) is None


def test_goal_or_start_closer_to_an_obstacle_than_the_radius_has_no_plan() -> None:
    config = PlannerConfig(resolution=1.0, robot_radius=2.0, safe_distance=3.0, alpha_max=8.0)
    blocked = grid((5, 5))
    assert planning.plan(blocked, (0, 0), (9, 9), config) is not None
    assert planning.plan(blocked, (0, 0), (5, 6), config) is None  # the goal is 1 cell from (5, 5)
    assert planning.plan(blocked, (6, 6), (9, 9), config) is None  # the start: sqrt 2 cells


@pytest.mark.parametrize("seed", range(4))
def test_multi_source_wave_is_the_min_of_single_source_waves(seed: int) -> None:
    blocked = random_grid(seed)
    mult = planning.alpha(planning.obstacle_distance(blocked, 0.05), PlannerConfig(robot_radius=0.0))
    goals = [cell(c) for c in np.argwhere(~blocked)[[0, 17, -1]]]
    single = np.min([planning.wavefront(mult, [g], 0.05) for g in goals], axis=0)
    both = planning.wavefront(mult, goals, 0.05)
    mask = np.zeros((N, N), dtype=bool)
    mask[tuple(np.array(goals).T)] = True
    assert np.array_equal(np.isinf(both), np.isinf(single))
    np.testing.assert_allclose(both, single, rtol=1e-14, atol=0)
    assert np.array_equal(planning.wavefront(mult, mask, 0.05), both)


def test_stop_at_leaves_the_far_side_unsettled() -> None:
    mult = np.ones((N, N))
    d = planning.wavefront(mult, [(0, 0)], 1.0, stop_at=(0, 1))
    assert d[0, 1] == 1.0 and d[1, 1] == pytest.approx(S, abs=1e-15)  # (1, 1) was relaxed, not settled
    assert np.isposinf(d[9, 9]) and np.isposinf(d[0, 5])
    full = planning.wavefront(mult, [(0, 0)], 1.0)
    assert np.isfinite(full).all()


def test_goals_as_cells_as_an_int_array_and_as_a_mask_agree() -> None:
    mult = np.ones((N, N))
    cells = [(1, 2), (7, 8)]
    mask = grid(*cells)
    by_list = planning.wavefront(mult, cells, 1.0)
    assert np.array_equal(by_list, planning.wavefront(mult, np.array(cells), 1.0))
    assert np.array_equal(by_list, planning.wavefront(mult, mask, 1.0))


def test_impassable_goals_are_not_sources() -> None:
    mult = np.ones((N, N))
    mult[0, 0] = np.inf
    assert np.isposinf(planning.wavefront(mult, [(0, 0)], 1.0)).all()
    assert np.isposinf(planning.wavefront(mult, [], 1.0)).all()


@pytest.mark.parametrize("seed", range(3))
def test_wavefront_equals_scipy_dijkstra_on_the_same_graph(seed: int) -> None:
    blocked = random_rectangles(64, np.random.default_rng(seed))
    mult = planning.alpha(planning.obstacle_distance(blocked, 0.05), PlannerConfig())
    goal = cell(np.argwhere(np.isfinite(mult))[0])
    ours = planning.wavefront(mult, [goal], 0.05)
    theirs = scipy_wave(scipy_graph(mult, 0.05), mult.shape, goal)
    assert np.array_equal(ours, theirs)


# -- descent and stop_at ---------------------------------------------------------------------------


def test_descend_reaches_the_goal_and_its_length_is_the_cost_with_alpha_one() -> None:
    blocked = np.zeros((N, N), dtype=bool)
    blocked[2, 0:3] = True
    result = planning.plan(blocked, (4, 0), (0, 0), OCTILE)
    assert result is not None
    assert result.path[0] == (4, 0) and result.path[-1] == (0, 0)
    assert result.wave[result.path[-1]] == 0.0
    assert result.cost == pytest.approx(6 + 2 * S, abs=1e-12)
    assert result.length == pytest.approx(result.cost, abs=1e-12)
    steps = np.diff(np.array(result.path), axis=0)
    assert (np.abs(steps).max(axis=1) == 1).all()
    assert not any(blocked[c] for c in result.path)


def test_descend_at_a_goal_and_from_an_unreachable_cell() -> None:
    d = planning.wavefront(np.ones((N, N)), [(2, 2)], 1.0)
    assert planning.descend(d, (2, 2)) == [(2, 2)]
    d[9, 9] = np.inf
    assert planning.descend(d, (9, 9)) is None


def test_paper_descent_can_be_longer_than_the_wave_cost_and_exact_descent_is_not() -> None:
    # The wave reaches (1, 0) at 6 by straight steps; the least-d neighbour (2, 1) is a diagonal
    # away, so the paper's rule walks 2 + 3 sqrt 2. Following the wave back walks 6.
    blocked = grid((0, 0), (1, 2))
    paper = planning.plan(blocked, (1, 0), (0, 5), OCTILE, descent="paper")
    exact = planning.plan(blocked, (1, 0), (0, 5), OCTILE, descent="exact")
    assert paper is not None and exact is not None
    assert paper.cost == exact.cost == 6.0
    assert paper.path == [(1, 0), (2, 1), (2, 2), (2, 3), (1, 4), (0, 5)]
    assert paper.length == pytest.approx(2 + 3 * S, abs=1e-12)
    assert exact.path == [(1, 0), (1, 1), (0, 1), (0, 2), (0, 3), (0, 4), (0, 5)]
    assert exact.length == 6.0


@pytest.mark.parametrize("seed", range(6))
def test_exact_descent_walks_the_wave_cost_with_alpha(seed: int) -> None:
    blocked = random_rectangles(60, np.random.default_rng(seed), 0.15)
    config = PlannerConfig(resolution=0.05, robot_radius=0.05, safe_distance=0.3, alpha_max=8.0)
    o = planning.obstacle_distance(blocked, 0.05)
    mult = planning.alpha(o, config)
    goal = cell(np.unravel_index(np.argmax(np.where(np.isfinite(mult), o, -1.0)), o.shape))
    d = planning.wavefront(mult, [goal], 0.05)
    start = cell(np.unravel_index(np.argmax(np.where(np.isfinite(d), d, -1.0)), d.shape))  # the farthest
    assert d[start] > 1.0  # a long way round, metres weighted
    path = planning.descend(d, start, mult, 0.05)
    assert path is not None and path[0] == start and path[-1] == goal
    assert planning.path_cost(path, mult, 0.05) == pytest.approx(d[start], rel=1e-12)
    paper = planning.descend(d, start)
    assert paper is not None and paper[-1] == goal
    assert planning.path_cost(paper, mult, 0.05) >= d[start] * (1 - 1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("descent", ["paper", "exact"])
def test_stop_at_gives_the_same_cost_and_path_as_the_full_wave(seed: int, descent: DescentRule) -> None:
    blocked = random_rectangles(48, np.random.default_rng(seed), 0.15)
    config = PlannerConfig(resolution=0.05, robot_radius=0.05, safe_distance=0.3, alpha_max=8.0)
    free = np.argwhere(~blocked)
    rng = np.random.default_rng(100 + seed)
    start, goal = (cell(free[k]) for k in rng.choice(len(free), 2, replace=False))
    stopped = planning.plan(blocked, start, goal, config, descent=descent)
    full = planning.plan(blocked, start, goal, config, full_field=True, descent=descent)
    assert stopped is not None and full is not None
    assert stopped.cost == full.cost and stopped.path == full.path and stopped.length == full.length
    settled = full.wave < full.cost
    assert np.array_equal(stopped.wave[settled], full.wave[settled])
    assert (stopped.wave >= full.wave).all()  # the rest are upper bounds (tentative or inf)


def test_path_length_and_cost_helpers() -> None:
    path = [(0, 0), (1, 1), (1, 2), (2, 3)]
    assert planning.path_length(path, 0.5) == pytest.approx((1 + 2 * S) * 0.5, abs=1e-15)
    mult = np.full((3, 4), 2.0)
    mult[0, 0] = 3.0
    assert planning.path_cost(path, mult, 1.0) == pytest.approx(3 * S + 2 + 2 * S, abs=1e-12)
    assert planning.path_length([(0, 0)], 1.0) == 0.0


# -- plan and exploration --------------------------------------------------------------------------


def test_plan_start_equals_goal() -> None:
    result = planning.plan(grid((0, 0)), (5, 5), (5, 5), PlannerConfig())
    assert result is not None
    assert (result.cost, result.length, result.path) == (0.0, 0.0, [(5, 5)])


def test_unknown_cells_are_passable_when_planning() -> None:
    blocked = np.zeros((N, N), dtype=bool)
    blocked[:, 5] = True
    unknown = np.zeros((N, N), dtype=bool)
    blocked[4, 5], unknown[4, 5] = False, True  # the only door is unknown
    result = planning.plan(blocked, (4, 0), (4, 9), OCTILE, unknown=unknown)
    assert result is not None
    assert result.cost == 9.0 and (4, 5) in result.path


def test_explore_field_starts_at_every_standable_unknown_cell() -> None:
    config = PlannerConfig(resolution=1.0, robot_radius=2.0, safe_distance=3.0, alpha_max=1.0)
    blocked = grid((0, 9))
    unknown = np.zeros((N, N), dtype=bool)
    unknown[0:2, 6:9] = True  # (0, 8) and (1, 8) are within 2 cells of (0, 9): not sources
    d = planning.explore_field(blocked, unknown, config)
    sources = unknown & (planning.obstacle_distance(blocked, 1.0) >= 2.0)
    assert sources.sum() == 4  # (0, 6), (0, 7), (1, 6), (1, 7)
    assert (d[sources] == 0).all() and (d[~sources] > 0).all()
    assert d[0, 0] == 6.0 and d[5, 7] == 4.0
    assert np.array_equal(
        d, planning.wavefront(planning.alpha(planning.obstacle_distance(blocked, 1.0), config), sources, 1.0)
    )
    path = planning.descend(d, (9, 0))
    assert path is not None and sources[path[-1]]


def test_explore_field_without_reachable_unknown_cells_is_inf() -> None:
    blocked = np.zeros((N, N), dtype=bool)
    assert np.isposinf(planning.explore_field(blocked, np.zeros((N, N), dtype=bool), OCTILE)).all()
    ring = [(r, c) for r in range(2, 7) for c in range(2, 7) if r in (2, 6) or c in (2, 6)]
    blocked = grid(*ring)
    unknown = np.zeros((N, N), dtype=bool)
    unknown[3:6, 3:6] = True  # walled in
    d = planning.explore_field(blocked, unknown, OCTILE)
    assert (d[3:6, 3:6] == 0).all() and np.isposinf(d[0, 0])


# -- bad input -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"resolution": 0.0}, "resolution must be a positive number of metres per cell, not 0.0"),
        ({"resolution": -0.05}, "not -0.05"),
        ({"resolution": math.nan}, "not nan"),
        ({"robot_radius": -0.1}, "robot_radius must be a finite number of metres >= 0, not -0.1"),
        ({"safe_distance": 0.2}, "safe_distance 0.2 m must be greater than robot_radius 0.2 m"),
        ({"safe_distance": 0.1}, "safe_distance 0.1 m must be greater than robot_radius 0.2 m"),
        ({"alpha_max": 0.5}, "alpha_max must be a finite number >= 1, not 0.5"),
        ({"alpha_max": math.inf}, "alpha_max must be a finite number >= 1, not inf"),
    ],
)
def test_bad_config(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        PlannerConfig(**kwargs)


def test_bad_resolution_in_functions() -> None:
    with pytest.raises(ValueError, match="resolution must be a positive number of metres per cell, not 0"):
        planning.obstacle_distance(grid(), 0)
    with pytest.raises(ValueError, match="resolution must be a positive number of metres per cell, not 'a'"):
        planning.obstacle_distance(grid(), "a")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"not -1\.0"):
        planning.wavefront(np.ones((N, N)), [(0, 0)], -1.0)


def test_mismatched_shapes() -> None:
    with pytest.raises(ValueError, match=r"unknown has shape \(10, 9\) but blocked has shape \(10, 10\)"):
        planning.plan(grid(), (0, 0), (1, 1), OCTILE, unknown=np.zeros((N, N - 1), dtype=bool))
    with pytest.raises(
        ValueError, match=r"goals has shape \(9, 10\) but cost_multiplier has shape \(10, 10\)"
    ):
        planning.wavefront(np.ones((N, N)), np.zeros((N - 1, N), dtype=bool), 1.0)
    with pytest.raises(ValueError, match=r"unknown has shape \(3, 3\)"):
        planning.explore_field(grid(), np.zeros((3, 3), dtype=bool), OCTILE)
    with pytest.raises(ValueError, match=r"cost_multiplier has shape \(2, 2\) but d has shape \(10, 10\)"):
        planning.descend(np.zeros((N, N)), (0, 0), np.ones((2, 2)), 1.0)


@pytest.mark.parametrize(
    ("start", "goal", "message"),
    [
        ((10, 0), (1, 1), r"start \(10, 0\) is outside the grid of 10 rows x 10 cols"),
        ((0, 0), (1, -1), r"goal \(1, -1\) is outside the grid of 10 rows x 10 cols"),
        ((5, 5), (1, 1), r"start \(5, 5\) is inside a blocked cell"),
        ((0, 0), (5, 5), r"goal \(5, 5\) is inside a blocked cell"),
        ((0.5, 0), (1, 1), r"start must be a \(row, col\) pair of ints, not \(0.5, 0\)"),
        ((0, 0), (1, 1, 1), r"goal must be a \(row, col\) pair of ints, not \(1, 1, 1\)"),
    ],
)
def test_bad_start_or_goal(start: tuple[int, int], goal: tuple[int, int], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        planning.plan(grid((5, 5)), start, goal, OCTILE)


def test_bad_grids_and_fields() -> None:
    with pytest.raises(ValueError, match="blocked must be a bool array, got dtype uint8"):
        planning.obstacle_distance(np.zeros((N, N), dtype=np.uint8), 0.05)
    with pytest.raises(
        ValueError, match=r"blocked must be a non-empty 2-D grid \[rows, cols\], got shape \(10,\)"
    ):
        planning.obstacle_distance(np.zeros(N, dtype=bool), 0.05)
    with pytest.raises(ValueError, match=r"cell \(0, 1\) is both blocked and unknown"):
        planning.plan(grid((0, 1)), (0, 0), (1, 1), OCTILE, unknown=grid((0, 1)))
    mult = np.ones((N, N))
    mult[3, 4] = -2.0
    with pytest.raises(
        ValueError, match=r"cost_multiplier must be > 0 or inf everywhere; cell \(3, 4\) holds -2.0"
    ):
        planning.wavefront(mult, [(0, 0)], 1.0)
    mult[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"cell \(3, 4\) holds nan"):
        planning.wavefront(mult, [(0, 0)], 1.0)
    with pytest.raises(ValueError, match=r"goal 1 \(0, 10\) is outside the grid"):
        planning.wavefront(np.ones((N, N)), [(0, 0), (0, 10)], 1.0)
    with pytest.raises(ValueError, match="o must hold obstacle distances >= 0"):
        planning.alpha(np.array([0.1, -1.0]), PlannerConfig())
    with pytest.raises(ValueError, match="descent must be one of paper, exact, not 'fast'"):
        planning.plan(grid(), (0, 0), (1, 1), OCTILE, descent="fast")  # type: ignore[arg-type]


def test_descend_on_a_field_that_is_not_a_wave() -> None:
    d = np.ones((N, N))
    d[0, 0] = 0.0
    with pytest.raises(ValueError, match=r"d is not a wave field: the descent from \(5, 5\) reached"):
        planning.descend(d, (5, 5))
    with pytest.raises(ValueError, match="d must not hold NaN"):
        planning.descend(np.full((N, N), np.nan), (0, 0))
    with pytest.raises(ValueError, match="the exact descent rule needs the resolution"):
        planning.descend(d, (0, 0), np.ones((N, N)))
