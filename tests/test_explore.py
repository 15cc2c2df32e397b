"""Facts about exploration on tiny hand-made grids."""

from __future__ import annotations

import numpy as np
import pytest

from spinoza import explore, planning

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
    assert step.path[0] == (6, 0) and step.path[-1] == (9, 3)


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


def test_unknown_cells_are_passable_on_the_way() -> None:
    blocked = np.zeros((5, 10), dtype=bool)
    unknown = np.zeros((5, 10), dtype=bool)
    unknown[:, 4:] = True
    step = explore.explore(blocked, unknown, (2, 0), CONFIG)
    assert step.target == (2, 4)
    assert step.cost == pytest.approx(4.0)


def test_start_outside_the_grid_is_refused() -> None:
    with pytest.raises(ValueError, match="outside the grid"):
        explore.explore(np.zeros((3, 3), bool), np.zeros((3, 3), bool), (5, 5), CONFIG)
