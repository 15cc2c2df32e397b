"""The sonar's cone update (spinoza.mapping.grid.update_cones): exact values on a tiny grid.

The grid is 20 x 20 cells of 0.1 m (Nav2's costmap tests work so: cells small enough to count by
hand), the robot at the centre of cell (row 10, col 0), facing +x, footprint clearing off. A cell's
centre lies at dx = 0.1 col, dy = 0.1 (row - 10) from the robot. A 30-degree cone of range 1 m holds
the cells within 15 degrees of the axis: the arc (|rho - 1| <= half a cell) and the inside (rho <
0.95) are, row by row:

* row 10 (dy = 0): inside cols 0-9, arc col 10 (rho 1.0);
* rows 9 and 11 (dy = -+0.1, within 15 degrees from dx >= 0.373): inside cols 4-9, arc col 10
  (rho 1.005);
* rows 8 and 12 (dy = -+0.2, from dx >= 0.746): inside cols 8-9, arc col 10 (rho 1.020);
* rows 7 and 13 (from dx >= 1.12): no cell within 1.05 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.geometry import Pose2
from spinoza.mapping import grid

CFG = grid.GridConfig(resolution=0.1, max_range=5.0, footprint_radius=0.0)
POSE = Pose2(0.05, 1.05, 0.0)
WIDTH = math.radians(30.0)
ARC = [(8, 10), (9, 10), (10, 10), (11, 10), (12, 10)]
INSIDE = (
    [(10, c) for c in range(10)]
    + [(r, c) for r in (9, 11) for c in range(4, 10)]
    + [(r, c) for r in (8, 12) for c in (8, 9)]
)


def empty(config: grid.GridConfig = CFG) -> grid.OccupancyGrid:
    return grid.OccupancyGrid.empty((2.0, 2.0), config)


def cones(
    bearings: list[float],
    ranges: list[float],
    config: grid.GridConfig = CFG,
    start: grid.OccupancyGrid | None = None,
    width: float = WIDTH,
    origin: float = 0.0,
    pose: Pose2 = POSE,
) -> np.ndarray:
    g = empty(config) if start is None else start
    return grid.update_cones(
        g, pose, np.array(bearings, dtype=float), np.array(ranges, dtype=float), width, origin, config
    ).values


def expected(marked: list[tuple[int, int]], cleared: list[tuple[int, int]], up: int = 158) -> np.ndarray:
    values = np.full((20, 20), 128, dtype=np.uint8)
    for cell in cleared:
        values[cell] = 98
    for cell in marked:
        values[cell] = up
    return values


def test_one_cone_marks_its_arc_and_clears_its_inside_by_one_step() -> None:
    np.testing.assert_array_equal(cones([0.0], [1.0]), expected(ARC, INSIDE))


def test_a_reading_without_an_echo_changes_nothing() -> None:
    np.testing.assert_array_equal(cones([0.0, 0.5], [math.nan, math.nan]), np.full((20, 20), 128))


def test_a_reading_beyond_the_mapping_range_marks_nothing_and_clears_its_cone_within_it() -> None:
    config = grid.GridConfig(resolution=0.1, max_range=1.01, footprint_radius=0.0)
    values = cones([0.0], [3.0], config)
    # the cells within 15 degrees whose centre lies within 1.01 m: the inside above and three cells
    # of the 1 m arc (rho 1.0 and 1.005; the outer two lie 1.020 m away)
    cleared = [*INSIDE, (9, 10), (10, 10), (11, 10)]
    np.testing.assert_array_equal(values, expected([], cleared))


def test_marking_wins_and_each_cell_moves_once_per_frame() -> None:
    # the same cone twice and a longer one over it: the arc of the short one lies inside the long one
    values = cones([0.0, 0.0, 0.0], [1.0, 1.0, 1.5])
    assert values[10, 10] == 158  # marked once, though a cone of the same frame clears it
    assert values[10, 5] == 98  # cleared once by three cones
    assert values[10, 15] == 158  # the long cone's arc


def test_the_arc_step_is_its_own_field_and_the_inside_steps_by_the_grids_step() -> None:
    config = grid.GridConfig(resolution=0.1, max_range=5.0, footprint_radius=0.0, arc_step=10)
    np.testing.assert_array_equal(cones([0.0], [1.0], config), expected(ARC, INSIDE, up=138))
    guarded = grid.GridConfig(resolution=0.1, max_range=5.0, footprint_radius=0.0, update="guarded")
    values = cones([0.0], [1.0], guarded)
    assert values[10, 5] == 128 - grid.GUARDED_MISS_STEP and values[10, 10] == 158


def test_values_are_clamped_to_the_uint8_range() -> None:
    full = grid.OccupancyGrid(np.full((20, 20), 250, dtype=np.uint8), 0.1)
    values = cones([0.0], [1.0], start=full)
    assert values[10, 10] == 255 and values[10, 5] == 220
    low = grid.OccupancyGrid(np.full((20, 20), 10, dtype=np.uint8), 0.1)
    assert cones([0.0], [1.0], start=low)[10, 5] == 0


def test_the_cone_starts_at_its_apex_beam_origin_along_the_bearing() -> None:
    # apex 0.2 m ahead (the centre of cell (10, 2)), 1.2 m from the centre: the same cone moved 2 cells
    values = cones([0.0], [1.2], origin=0.2)
    shifted = [(r, c + 2) for r, c in ARC], [(r, c + 2) for r, c in INSIDE]
    np.testing.assert_array_equal(values, expected(*shifted))


def test_a_cone_looking_up_the_grid_marks_its_arc_there() -> None:
    # from the centre of cell (0, 10) facing +y: the same cells with rows and columns swapped
    pose = Pose2(1.05, 0.05, math.pi / 2)
    values = cones([0.0], [1.0], pose=pose)
    swapped = [(c, r) for r, c in ARC], [(c, r) for r, c in INSIDE]
    np.testing.assert_array_equal(values, expected(*swapped))


def test_a_narrow_cone_still_marks_the_cell_of_its_axis_point() -> None:
    # from a cell boundary (y = 1.0), 2 degrees wide: every cell centre lies 0.05 m off the axis,
    # outside the cone within 2.8 m, so only the cell holding the axis point at (1.02, 1.0) moves
    values = cones([0.0], [0.97], width=math.radians(2.0), pose=Pose2(0.05, 1.0, 0.0))
    np.testing.assert_array_equal(values, expected([(10, 10)], []))


def test_the_footprint_is_set_free_after_the_cones() -> None:
    config = grid.GridConfig(resolution=0.1, max_range=5.0, footprint_radius=0.2)
    values = cones([0.0], [0.5], config, pose=Pose2(1.0, 1.0, 0.0))
    assert values[10, 10] == 0 and values[9, 9] == 0  # the four cells about the centre
    assert values[10, 13] == 98 and values[10, 14] == 158  # the cone beyond the body


def test_bad_input_is_refused_naming_the_field() -> None:
    g = empty()
    with pytest.raises(ValueError, match="beam_width"):
        grid.update_cones(g, POSE, np.array([0.0]), np.array([1.0]), 0.0)
    with pytest.raises(ValueError, match="beam_origin"):
        grid.update_cones(g, POSE, np.array([0.0]), np.array([1.0]), WIDTH, -0.1)
    with pytest.raises(ValueError, match=r"range_\[1\]"):
        grid.update_cones(g, POSE, np.array([0.0, 0.0]), np.array([1.0, 0.1]), WIDTH, 0.2)
    with pytest.raises(ValueError, match="one shape"):
        grid.update_cones(g, POSE, np.array([0.0]), np.array([1.0, 2.0]), WIDTH)
    with pytest.raises(ValueError, match="arc_step"):
        grid.GridConfig(arc_step=0)
