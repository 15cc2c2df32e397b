"""The occupancy grid (spinoza.mapping.grid): exact values of ray updates on tiny hand-made grids,
classes, files.

Most grids here are 10 x 10 cells of 1 m (Nav2's costmap tests do the same), so the cells a ray crosses
can be worked out by hand: cell (row, col) covers x in [col, col + 1), y in [row, row + 1).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from spinoza.geometry import Pose2
from spinoza.mapping import grid
from spinoza.sim import mapfiles

# 1 m cells, footprint clearing off, a long mapping range: only what the rays do
CFG = grid.GridConfig(resolution=1.0, max_range=20.0, footprint_radius=0.0)


def empty10(config: grid.GridConfig = CFG) -> grid.OccupancyGrid:
    return grid.OccupancyGrid.empty((10.0, 10.0), config)


def readings(*rows: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(bearing, range_near, range_far, valid) arrays from (bearing, near, far) triples, all valid."""
    b, near, far = (np.array([r[i] for r in rows], dtype=float) for i in range(3))
    return b, near, far, np.ones(len(rows), dtype=bool)


def expected_row5(cleared: range, marked: range) -> np.ndarray:
    values = np.full((10, 10), 128, dtype=np.uint8)
    values[5, list(cleared)] = 98
    values[5, list(marked)] = 158
    return values


EAST = readings((0.0, 4.2, 6.3))  # from (2.5, 5.5): near point in col 6, far point in col 8


# -- the ray update --------------------------------------------------------------------------------


def test_a_single_reading_east_clears_up_to_the_near_cell_and_marks_the_interval() -> None:
    out = grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *EAST, CFG)
    # cols 2..5 are left (t_exit 0.5 .. 3.5) before the near point 4.2; cols 6..8 meet [4.2, 6.3]
    np.testing.assert_array_equal(out.values, expected_row5(range(2, 6), range(6, 9)))


def test_two_frames_of_the_same_reading_step_twice() -> None:
    once = grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *EAST, CFG)
    twice = grid.update(once, Pose2(2.5, 5.5, 0.0), *EAST, CFG)
    assert twice.values[5, 2:6].tolist() == [68] * 4
    assert twice.values[5, 6:9].tolist() == [188] * 3
    assert twice.values[5, 9] == 128 and twice.values[4, 5] == 128


def test_values_clamp_at_0_and_255() -> None:
    g = empty10()
    for _ in range(4):
        g = grid.update(g, Pose2(2.5, 5.5, 0.0), *EAST, CFG)
    assert (g.values[5, 2], g.values[5, 7]) == (8, 248)
    for _ in range(3):
        g = grid.update(g, Pose2(2.5, 5.5, 0.0), *EAST, CFG)
        assert (g.values[5, 2], g.values[5, 7]) == (0, 255)


def test_heading_is_pose_theta_plus_bearing_and_westward_rays_work() -> None:
    # theta pi/2 + bearing pi/2 = west, from (7.5, 5.5): cols 7..4 left before 4.2, cols 3..1 meet it
    out = grid.update(empty10(), Pose2(7.5, 5.5, math.pi / 2), *readings((math.pi / 2, 4.2, 6.3)), CFG)
    np.testing.assert_array_equal(out.values, expected_row5(range(4, 8), range(1, 4)))


def test_a_diagonal_ray_visits_exactly_the_cells_of_amanatides_woo() -> None:
    # slope 1/2 from (0.5, 0.5): y = x / 2 + 0.25 meets x = 1, 2, ... and y = 1 at x = 1.5, 3.5, 5.5,
    # 7.5, 9.5 and never passes a corner; beyond max_range, so it clears every cell to the grid's edge
    visited = [(0, 0), (0, 1), (1, 1), (1, 2), (1, 3), (2, 3), (2, 4), (2, 5)]
    visited += [(3, 5), (3, 6), (3, 7), (4, 7), (4, 8), (4, 9), (5, 9)]
    out = grid.update(empty10(), Pose2(0.5, 0.5, math.atan2(1.0, 2.0)), *readings((0.0, 50.0, 60.0)), CFG)
    expected = np.full((10, 10), 128, dtype=np.uint8)
    expected[tuple(np.array(visited).T)] = 98
    np.testing.assert_array_equal(out.values, expected)


def test_each_cell_changes_once_per_frame_when_rays_share_cells() -> None:
    # bearing 0.05 rad stays in row 5 over the grid and its interval lands in cols 6..8 as well
    pose = Pose2(2.5, 5.5, 0.0)
    out = grid.update(empty10(), pose, *readings((0.0, 4.2, 6.3), (0.05, 4.2, 6.3), (0.0, 4.2, 6.3)), CFG)
    np.testing.assert_array_equal(out.values, expected_row5(range(2, 6), range(6, 9)))


def test_marking_wins_over_clearing_in_the_same_frame_in_either_order() -> None:
    # from (0.5, 5.5): the short reading marks cols 3, 4 ([2.5, 4.5) meets [3.2, 3.8]); the long one
    # clears cols 0..6 and marks cols 7, 8; cols 3, 4 are both, and marked
    short, long_ = (0.0, 3.2, 3.8), (0.0, 7.2, 7.8)
    expected = np.full((10, 10), 128, dtype=np.uint8)
    expected[5, [0, 1, 2, 5, 6]] = 98
    expected[5, [3, 4, 7, 8]] = 158
    for order in ((short, long_), (long_, short)):
        out = grid.update(empty10(), Pose2(0.5, 5.5, 0.0), *readings(*order), CFG)
        np.testing.assert_array_equal(out.values, expected)


def test_a_reading_beyond_max_range_only_clears_the_cells_left_before_it() -> None:
    config = grid.GridConfig(resolution=1.0, max_range=5.0, footprint_radius=0.0)
    out = grid.update(empty10(config), Pose2(0.5, 5.5, 0.0), *readings((0.0, 7.2, 8.3)), config)
    # cols 0..4 are left by t = 4.5 <= 5; col 5 holds the 5 m point and is left alone
    np.testing.assert_array_equal(out.values, expected_row5(range(5), range(0)))


def test_the_interval_is_clipped_at_max_range_and_an_infinite_far_edge_is_allowed() -> None:
    config = grid.GridConfig(resolution=1.0, max_range=5.0, footprint_radius=0.0)
    out = grid.update(empty10(config), Pose2(0.5, 5.5, 0.0), *readings((0.0, 3.2, math.inf)), config)
    np.testing.assert_array_equal(out.values, expected_row5(range(3), range(3, 6)))


def test_invalid_readings_change_nothing() -> None:
    nan = np.full(3, np.nan)
    invalid = (nan, nan, nan, np.zeros(3, dtype=bool))
    g = empty10()
    assert np.array_equal(grid.update(g, Pose2(2.5, 5.5, 0.0), *invalid, CFG).values, g.values)
    # with footprint clearing on, exactly what a frame without readings does
    config = grid.GridConfig(resolution=1.0, footprint_radius=0.3)
    none = (np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool))
    a = grid.update(g, Pose2(2.5, 5.5, 0.0), *invalid, config)
    b = grid.update(g, Pose2(2.5, 5.5, 0.0), *none, config)
    assert np.array_equal(a.values, b.values)


def test_an_invalid_reading_among_valid_ones_is_ignored() -> None:
    b, near, far, _ = readings((0.0, 4.2, 6.3), (1.0, -1.0, np.nan))
    out = grid.update(empty10(), Pose2(2.5, 5.5, 0.0), b, near, far, np.array([True, False]), CFG)
    np.testing.assert_array_equal(out.values, expected_row5(range(2, 6), range(6, 9)))


def test_footprint_sets_the_cells_wholly_inside_the_disc_to_zero() -> None:
    config = grid.GridConfig(resolution=1.0, footprint_radius=2.3)
    # centred on a corner: the 4 cells round it (far corner at 1.41 m) and their 8 neighbours along the
    # axes (2.24 m); the diagonal ones (2.83 m) stick out of the disc
    cells = [(r, c) for r in (4, 5) for c in (4, 5)]
    cells += [(3, 4), (3, 5), (6, 4), (6, 5), (4, 3), (5, 3), (4, 6), (5, 6)]
    out = grid.update(empty10(config), Pose2(5.0, 5.0, 0.0), *readings(), config)
    expected = np.full((10, 10), 128, dtype=np.uint8)
    expected[tuple(np.array(cells).T)] = 0
    np.testing.assert_array_equal(out.values, expected)


def test_footprint_overrides_a_mark_of_the_same_frame() -> None:
    config = grid.GridConfig(resolution=1.0, footprint_radius=2.3)
    out = grid.update(empty10(config), Pose2(5.0, 5.0, 0.0), *readings((0.0, 0.2, 0.8)), config)
    assert out.values[5, 5] == 0  # the reading marks it, the robot stands on it


def test_a_footprint_smaller_than_a_cell_clears_only_the_cell_under_the_centre() -> None:
    config = grid.GridConfig(resolution=1.0, footprint_radius=0.3)
    out = grid.update(empty10(config), Pose2(5.5, 5.5, 0.0), *readings(), config)
    assert np.argwhere(out.values != 128).tolist() == [[5, 5]]
    assert out.values[5, 5] == 0


def test_a_robot_outside_the_grid_updates_the_cells_its_ray_crosses() -> None:
    # from (-2.5, 5.5) the ray enters at t = 2.5: col 0 is left at 3.5 < 4.2, cols 1..3 meet [4.2, 6.3]
    out = grid.update(empty10(), Pose2(-2.5, 5.5, 0.0), *EAST, CFG)
    np.testing.assert_array_equal(out.values, expected_row5(range(1), range(1, 4)))


def test_update_returns_a_new_read_only_grid_and_leaves_the_input_alone() -> None:
    g = empty10()
    before = g.values.copy()
    out = grid.update(g, Pose2(2.5, 5.5, 0.0), *EAST, CFG)
    assert out is not g and np.array_equal(g.values, before)
    assert (out.resolution, out.origin) == (g.resolution, g.origin)
    with pytest.raises(ValueError):
        out.values[0, 0] = 1


def test_the_default_config_is_the_papers_numbers() -> None:
    c = grid.GridConfig()
    assert (c.resolution, c.initial, c.step) == (0.05, 128, 30)
    assert (c.blocked_threshold, c.clear_threshold) == (158, 98)
    assert (c.max_range, c.footprint_radius) == (2.0, 0.20)  # max_range: measured, see grid.py


# -- the guarded rule (issue 17) ---------------------------------------------------------------------

# the guarded rule (guard "beyond_range") with the paper's steps and a 6 m mapping range
GUARDED = grid.GridConfig(resolution=1.0, max_range=6.0, footprint_radius=0.0, update="guarded", miss_step=30)
PAPER = dataclasses.replace(GUARDED, update="paper")
FRONT = readings((0.0, 3.6, 4.4))  # from (2.5, 5.5): clears cols 2..5, marks col 6 ([3.5, 4.5) meets it)
# the same bearing, a reading beyond max_range (a face the stereo did not see): clears cols 2..7, the
# cells it leaves by 6 m (col 8 holds the 6 m point)
THROUGH = readings((0.0, 7.2, 7.8))


def marked_three_times(config: grid.GridConfig) -> grid.OccupancyGrid:
    g = empty10(config)
    for _ in range(3):
        g = grid.update(g, Pose2(2.5, 5.5, 0.0), *FRONT, config)
    assert g.values[5, 2:7].tolist() == [38, 38, 38, 38, 218]
    return g


def test_the_default_rule_is_the_papers_and_the_guarded_one_misses_by_25() -> None:
    c = grid.GridConfig()
    assert (c.update, c.guard, c.miss_step, c.clear_margin) == ("paper", "beyond_range", 25, 0.0)


def test_with_a_miss_step_of_25_an_unknown_cell_takes_two_clearing_frames() -> None:
    config = dataclasses.replace(GUARDED, miss_step=25)
    once = grid.update(empty10(config), Pose2(2.5, 5.5, 0.0), *FRONT, config)
    assert once.values[5, 2:7].tolist() == [103, 103, 103, 103, 158]
    assert grid.classify(once.values, config)[5, 2:6].tolist() == [grid.UNKNOWN] * 4
    twice = grid.update(once, Pose2(2.5, 5.5, 0.0), *FRONT, config)
    assert twice.values[5, 2:7].tolist() == [78, 78, 78, 78, 188]
    assert grid.classify(twice.values, config)[5, 2:6].tolist() == [grid.CLEAR] * 4


def test_a_cell_marked_blocked_by_several_frames_is_not_cleared_by_one_ray_through_it() -> None:
    once = grid.update(marked_three_times(GUARDED), Pose2(2.5, 5.5, 0.0), *THROUGH, GUARDED)
    # col 6 (218, blocked) steps down to 188 and stays blocked; the ray clears nothing behind it, so
    # col 7 stays unknown
    assert once.values[5].tolist() == [128, 128, 8, 8, 8, 8, 188, 128, 128, 128]
    assert grid.classify(once.values, GUARDED)[5, 6:8].tolist() == [grid.BLOCKED, grid.UNKNOWN]
    # the paper's rule clears the cell behind the obstacle's face in one frame
    paper = grid.update(marked_three_times(PAPER), Pose2(2.5, 5.5, 0.0), *THROUGH, PAPER)
    assert paper.values[5].tolist() == [128, 128, 8, 8, 8, 8, 188, 98, 128, 128]


def test_a_cell_an_obstacle_left_is_cleared_after_the_stated_number_of_frames() -> None:
    # at 218 with miss_step 30 the cell is clear (<= 98) after ceil((218 - 98) / 30) = 4 frames of rays
    # through it; the cell behind it is cleared from the frame in which it starts below 158
    g = marked_three_times(GUARDED)
    rows = []
    for _ in range(4):
        g = grid.update(g, Pose2(2.5, 5.5, 0.0), *THROUGH, GUARDED)
        rows.append(g.values[5, 6:8].tolist())
    assert rows == [[188, 128], [158, 128], [128, 128], [98, 98]]
    assert grid.classify(g.values, GUARDED)[5, 2:8].tolist() == [grid.CLEAR] * 6


def test_beyond_range_guards_only_rays_that_only_clear_and_all_guards_every_ray() -> None:
    long_ = readings((0.0, 5.6, 5.8))  # within max_range: a marking ray through col 6, marks col 8
    out = grid.update(marked_three_times(GUARDED), Pose2(2.5, 5.5, 0.0), *long_, GUARDED)
    assert out.values[5, 6:9].tolist() == [188, 98, 158]
    every = dataclasses.replace(GUARDED, guard="all")
    out = grid.update(marked_three_times(every), Pose2(2.5, 5.5, 0.0), *long_, every)
    assert out.values[5, 6:9].tolist() == [188, 128, 158]
    off = dataclasses.replace(GUARDED, guard="off")
    out = grid.update(marked_three_times(off), Pose2(2.5, 5.5, 0.0), *THROUGH, off)
    assert out.values[5, 6:9].tolist() == [188, 98, 128]


def test_with_guard_frames_2_a_cell_blocked_by_one_frame_stops_no_ray() -> None:
    two = dataclasses.replace(GUARDED, guard_frames=2)
    once = grid.update(empty10(two), Pose2(2.5, 5.5, 0.0), *FRONT, two)  # col 6 marked once: 158
    out = grid.update(once, Pose2(2.5, 5.5, 0.0), *THROUGH, two)
    assert out.values[5, 6:8].tolist() == [128, 98]  # the ray clears col 6 and goes on to col 7
    out = grid.update(once, Pose2(2.5, 5.5, 0.0), *THROUGH, GUARDED)
    assert out.values[5, 6:8].tolist() == [128, 128]  # guard_frames 1: col 6 stops it
    # marked three times (218): both stop the ray
    for config in (two, GUARDED):
        out = grid.update(marked_three_times(config), Pose2(2.5, 5.5, 0.0), *THROUGH, config)
        assert out.values[5, 6:8].tolist() == [188, 128]


def test_a_guard_margin_lets_a_ray_clear_its_own_band_in_front_of_its_near_point() -> None:
    every = dataclasses.replace(GUARDED, guard="all")
    long_ = readings((0.0, 5.6, 5.8))  # within max_range: a marking ray through col 6 (left at 4.5)
    out = grid.update(marked_three_times(every), Pose2(2.5, 5.5, 0.0), *long_, every)
    assert out.values[5, 6:9].tolist() == [188, 128, 158]  # col 6 stops it: col 7 not cleared
    # col 6 lies 1.1 m before the near point: a margin of 1.0 m still guards it, 1.2 m does not
    for margin, col7 in ((1.0, 128), (1.2, 98)):
        config = dataclasses.replace(every, guard_margin=margin)
        out = grid.update(marked_three_times(config), Pose2(2.5, 5.5, 0.0), *long_, config)
        assert out.values[5, 6:9].tolist() == [188, col7, 158]


def test_the_paper_rule_ignores_the_guarded_fields() -> None:
    odd = dataclasses.replace(PAPER, guard="all", miss_step=7, clear_margin=2.0, floor_bound="all")
    for config in (PAPER, odd):
        out = grid.update(marked_three_times(config), Pose2(2.5, 5.5, 0.0), *THROUGH, config, np.ones(1))
        assert out.values[5].tolist() == [128, 128, 8, 8, 8, 8, 188, 98, 128, 128]


def test_a_clear_margin_keeps_the_cells_just_before_the_near_point() -> None:
    config = dataclasses.replace(CFG, update="guarded", miss_step=30, clear_margin=1.0)
    out = grid.update(empty10(config), Pose2(2.5, 5.5, 0.0), *EAST, config)
    # near 4.2, margin 1: clears the cells left by 3.2 (cols 2..4); col 5 (left at 3.5) is untouched
    np.testing.assert_array_equal(out.values, expected_row5(range(2, 5), range(6, 9)))


def test_an_asymmetric_miss_step_clears_by_less() -> None:
    config = dataclasses.replace(CFG, update="guarded", miss_step=10)
    out = grid.update(empty10(config), Pose2(2.5, 5.5, 0.0), *EAST, config)
    assert out.values[5, 2:9].tolist() == [118] * 4 + [158] * 3


# the floor step: a cell its ray leaves within the floor its column sees steps down by floor_step
SEEN = dataclasses.replace(GUARDED, miss_step=25, floor_step=30)


def test_a_cell_the_floor_was_seen_past_is_cleared_in_one_frame_and_one_only_inferred_in_two() -> None:
    floor_seen = np.array([2.6])  # the column sees the floor over the cells it leaves by 2.6 m
    once = grid.update(empty10(SEEN), Pose2(2.5, 5.5, 0.0), *THROUGH, SEEN, None, floor_seen)
    # cols 2..4 (left at 0.5, 1.5, 2.5) by 30 to clear (98); cols 5..7 by 25 (103, unknown); col 8
    # holds the 6 m point
    assert once.values[5].tolist() == [128, 128, 98, 98, 98, 103, 103, 103, 128, 128]
    assert grid.classify(once.values, SEEN)[5, 2:8].tolist() == [grid.CLEAR] * 3 + [grid.UNKNOWN] * 3
    twice = grid.update(once, Pose2(2.5, 5.5, 0.0), *THROUGH, SEEN, None, floor_seen)
    assert twice.values[5, 2:8].tolist() == [68, 68, 68, 78, 78, 78]
    # no floor seen (0, or not given), or floor_step 0: every cell by the miss step
    off = dataclasses.replace(SEEN, floor_step=0)
    for config, seen in ((SEEN, np.zeros(1)), (SEEN, None), (off, floor_seen)):
        out = grid.update(empty10(config), Pose2(2.5, 5.5, 0.0), *THROUGH, config, None, seen)
        assert out.values[5].tolist() == [128, 128] + [103] * 6 + [128, 128]
    # a range sensor sees its whole ray (inf): every cleared cell by the floor step
    laser = grid.update(empty10(SEEN), Pose2(2.5, 5.5, 0.0), *THROUGH, SEEN, None, np.full(1, np.inf))
    assert laser.values[5].tolist() == [128, 128] + [98] * 6 + [128, 128]


def test_the_floor_step_outweighs_a_ray_without_it_and_marking_outweighs_both() -> None:
    # two rays along row 5: one sees the floor to 4 m, the other none; cols 2..5 get the floor step
    both = readings((0.0, 7.2, 7.8), (0.0, 7.2, 7.8))
    out = grid.update(empty10(SEEN), Pose2(2.5, 5.5, 0.0), *both, SEEN, None, np.array([0.0, 4.0]))
    assert out.values[5].tolist() == [128, 128, 98, 98, 98, 98, 103, 103, 128, 128]
    # a reading whose interval meets col 4 marks it, whatever floor another ray saw there
    mark = readings((0.0, 7.2, 7.8), (0.0, 1.6, 2.4))
    out = grid.update(empty10(SEEN), Pose2(2.5, 5.5, 0.0), *mark, SEEN, None, np.array([4.0, 0.0]))
    assert out.values[5, 2:6].tolist() == [98, 98, 158, 98]
    # the paper's rule ignores it
    paper = dataclasses.replace(PAPER, floor_step=10)
    out = grid.update(empty10(paper), Pose2(2.5, 5.5, 0.0), *THROUGH, paper, None, np.array([2.6]))
    assert out.values[5].tolist() == [128, 128] + [98] * 6 + [128, 128]


@pytest.mark.parametrize("seen", [[-1.0], [math.nan]])
def test_a_bad_floor_seen_for_the_floor_step_is_refused_naming_it(seen: list[float]) -> None:
    with pytest.raises(ValueError, match="floor_seen"):
        grid.update(empty10(SEEN), Pose2(2.5, 5.5, 0.0), *THROUGH, SEEN, None, np.array(seen))


# the floor bound: a ray clears no cell beyond where its column sees the floor
FLOOR = dataclasses.replace(GUARDED, guard="off", floor_bound="beyond_range")


def test_a_reading_beyond_range_clears_only_as_far_as_its_column_sees_the_floor() -> None:
    floor = np.array([2.6])
    out = grid.update(empty10(FLOOR), Pose2(2.5, 5.5, 0.0), *THROUGH, FLOOR, floor)
    # the cells left by 2.6 m (cols 2..4, left at 0.5, 1.5, 2.5); col 5 (left at 3.5) is untouched
    assert out.values[5].tolist() == [128, 128, 98, 98, 98, 128, 128, 128, 128, 128]
    paper = grid.update(empty10(PAPER), Pose2(2.5, 5.5, 0.0), *THROUGH, PAPER, floor)
    assert paper.values[5].tolist() == [128, 128, 98, 98, 98, 98, 98, 98, 128, 128]  # to 6 m
    # a column that sees no floor (0) clears nothing; a range sensor's (inf) clears to max_range
    none = grid.update(empty10(FLOOR), Pose2(2.5, 5.5, 0.0), *THROUGH, FLOOR, np.zeros(1))
    assert none.values[5].tolist() == [128] * 10
    laser = grid.update(empty10(FLOOR), Pose2(2.5, 5.5, 0.0), *THROUGH, FLOOR, np.full(1, np.inf))
    np.testing.assert_array_equal(laser.values, paper.values)


def test_beyond_range_bounds_only_rays_that_only_clear_and_all_bounds_every_ray() -> None:
    floor = np.array([2.6])
    out = grid.update(empty10(FLOOR), Pose2(2.5, 5.5, 0.0), *FRONT, FLOOR, floor)
    assert out.values[5, 2:7].tolist() == [98, 98, 98, 98, 158]  # near 3.6: as the paper's rule
    every = dataclasses.replace(FLOOR, floor_bound="all")
    out = grid.update(empty10(every), Pose2(2.5, 5.5, 0.0), *FRONT, every, floor)
    assert out.values[5, 2:7].tolist() == [98, 98, 98, 128, 158]  # col 5 is left at 3.5 > 2.6


def row5(*values: int) -> grid.OccupancyGrid:
    """A 10 x 10 grid (1 m cells) at 128 but row 5's cols 2.. set to ``values``."""
    g = np.full((10, 10), 128, dtype=np.uint8)
    g[5, 2 : 2 + len(values)] = values
    return grid.OccupancyGrid(values=g, resolution=1.0)


def test_guarding_only_unknown_cells_still_steps_known_cells_behind_a_guard() -> None:
    # col 5 blocked (218) guards; behind it col 6 is unknown (128) and col 7 blocked (188)
    before = row5(128, 128, 128, 218, 128, 188)
    unknown = dataclasses.replace(GUARDED, guarded_cells="unknown")
    out = grid.update(before, Pose2(2.5, 5.5, 0.0), *THROUGH, unknown)
    assert out.values[5, 2:8].tolist() == [98, 98, 98, 188, 128, 158]  # col 7 stepped, col 6 kept
    out = grid.update(before, Pose2(2.5, 5.5, 0.0), *THROUGH, GUARDED)  # "all": nothing behind col 5
    assert out.values[5, 2:8].tolist() == [98, 98, 98, 188, 128, 188]
    out = grid.update(before, Pose2(2.5, 5.5, 0.0), *THROUGH, PAPER)
    assert out.values[5, 2:8].tolist() == [98, 98, 98, 188, 98, 158]


def test_guarding_only_unknown_cells_the_floor_bound_keeps_unknown_cells_beyond_it() -> None:
    floor = np.array([2.6])  # the FRONT ray leaves col 5 at 3.5 m, beyond the floor seen
    every = dataclasses.replace(FLOOR, floor_bound="all")
    unknown = dataclasses.replace(every, guarded_cells="unknown")
    for col5, expected in ((128, 128), (188, 158), (38, 8)):
        before = row5(128, 128, 128, col5)
        out = grid.update(before, Pose2(2.5, 5.5, 0.0), *FRONT, unknown, floor)
        assert out.values[5, 2:7].tolist() == [98, 98, 98, expected, 158]
        out = grid.update(before, Pose2(2.5, 5.5, 0.0), *FRONT, every, floor)
        assert out.values[5, 2:7].tolist() == [98, 98, 98, col5, 158]  # "all": bounded whatever it is


def test_guarded_cells_must_be_all_or_unknown() -> None:
    with pytest.raises(ValueError, match="guarded_cells"):
        grid.GridConfig(guarded_cells="known")  # type: ignore[arg-type]


def test_a_column_without_a_reading_clears_the_floor_it_sees_only_with_floor_clears() -> None:
    blank = (np.array([np.nan]), np.array([np.nan]), np.array([np.nan]), np.zeros(1, dtype=bool))
    seen, bearing = np.array([3.0]), np.array([0.0])
    for config in (PAPER, FLOOR):  # by default an invalid column changes nothing, whatever it sees
        out = grid.update(empty10(config), Pose2(2.5, 5.5, 0.0), *blank, config, None, seen, bearing)
        assert (out.values == 128).all()
    clears = dataclasses.replace(PAPER, floor_clears=True)
    out = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *blank, clears, None, seen, bearing)
    assert out.values[5].tolist() == [128, 128, 98, 98, 98, 128, 128, 128, 128, 128]  # left by 3.0 m
    assert (out.values[np.arange(10) != 5] == 128).all()
    # no floor seen (0), or no bearing: nothing
    for s, b in ((np.zeros(1), bearing), (seen, np.array([np.nan]))):
        out = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *blank, clears, None, s, b)
        assert (out.values == 128).all()


def test_where_the_floor_ends_at_something_unseen_the_column_marks_it_only_with_floor_clears() -> None:
    blank = (np.array([np.nan]), np.array([np.nan]), np.array([np.nan]), np.zeros(1, dtype=bool))
    seen, bearing, edge = np.array([2.6]), np.array([0.0]), np.array([3.6])
    clears = dataclasses.replace(PAPER, floor_clears=True)
    out = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *blank, clears, None, seen, bearing, edge)
    # a reading [2.6, 3.6]: cols 2..4 (left by 2.6) cleared, cols 5 and 6 (meeting the interval) marked
    assert out.values[5].tolist() == [128, 128, 98, 98, 98, 158, 158, 128, 128, 128]
    assert (out.values[np.arange(10) != 5] == 128).all()
    # no edge (NaN), one at infinity, or one nearer than the floor seen: the ray only clears, to 2.6
    for e in (np.nan, np.inf, 2.0):
        out = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *blank, clears, None, seen, bearing, [e])
        assert out.values[5].tolist() == [128, 128, 98, 98, 98, 128, 128, 128, 128, 128]
    # the paper's rule (floor_clears off): an invalid column changes nothing, edge or not
    out = grid.update(empty10(PAPER), Pose2(2.5, 5.5, 0.0), *blank, PAPER, None, seen, bearing, edge)
    assert (out.values == 128).all()
    # a valid reading in the column is what the column says: its edge is not read
    valid = readings((0.0, 3.6, 4.4))
    with_edge = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *valid, clears, None, seen, bearing, [1.0])
    plain = grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *valid, clears)
    np.testing.assert_array_equal(with_edge.values, plain.values)
    with pytest.raises(ValueError, match="floor_edge"):
        grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *blank, clears, None, seen, bearing, np.ones(2))


# -- grids and classes -----------------------------------------------------------------------------


def test_empty_grid_has_the_size_and_initial_value() -> None:
    g = grid.OccupancyGrid.empty((0.5, 0.3), grid.GridConfig(), origin=(1.0, -2.0))
    assert g.shape == (6, 10) and g.resolution == 0.05 and g.origin == (1.0, -2.0)
    assert np.all(g.values == 128) and g.values.dtype == np.uint8
    assert grid.OccupancyGrid.empty((0.52, 0.3)).shape == (6, 11)  # a part cell is a cell


def test_world_to_cell_and_cell_to_world() -> None:
    g = grid.OccupancyGrid.empty((1.0, 1.0), origin=(-0.5, 2.0))
    assert g.world_to_cell(-0.5, 2.0) == (0, 0)
    assert g.world_to_cell(-0.26, 2.11) == (2, 4)
    assert g.world_to_cell(-0.52, 2.0) == (0, -1) and not g.contains(0, -1)
    x, y = g.cell_to_world(2, 4)
    assert (x, y) == pytest.approx((-0.275, 2.125))
    assert g.world_to_cell(x, y) == (2, 4)


def test_classify_thresholds_at_158_and_98() -> None:
    values = np.array([[0, 98, 99, 128], [157, 158, 255, 97]], dtype=np.uint8)
    expected = [[grid.CLEAR, grid.CLEAR, grid.UNKNOWN, grid.UNKNOWN], [grid.UNKNOWN, grid.BLOCKED, 1, 0]]
    out = grid.classify(values)
    assert out.dtype == np.int8 and out.tolist() == expected
    assert grid.classify(values, grid.GridConfig(blocked_threshold=200, clear_threshold=50))[1].tolist() == [
        -1,
        -1,
        1,
        -1,
    ]


# -- files and pictures ----------------------------------------------------------------------------


def asymmetric() -> grid.OccupancyGrid:
    """3 rows x 4 cols: blocked in the south-west corner (row 0, col 0), clear in the north-east."""
    values = np.full((3, 4), 128, dtype=np.uint8)
    values[0, 0] = 255
    values[0, 1] = 158
    values[2, 3] = 0
    values[1, 2] = 98
    values[2, 0] = 157
    return grid.OccupancyGrid(values=values, resolution=0.25, origin=(-1.5, 2.0))


def read_pgm(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert image is not None, f"cannot read {path}"
    return image


def test_ros_trinary_round_trip_keeps_the_classes_and_flips_rows(tmp_path: Path) -> None:
    g = asymmetric()
    pgm, yml = grid.to_ros(g, tmp_path / "map")
    assert (pgm.name, yml.name) == ("map.pgm", "map.yaml")
    image = read_pgm(pgm)
    assert image.shape == (3, 4) and image.dtype == np.uint8
    assert image[2, 0] == 0 and image[0, 0] == 205 and image[0, 3] == 254  # north up: row 0 is on the bottom
    meta = yaml.safe_load(yml.read_text())
    assert meta["image"] == "map.pgm" and meta["mode"] == "trinary" and meta["negate"] == 0
    assert meta["resolution"] == 0.25 and meta["origin"] == [-1.5, 2.0, 0.0]
    back = mapfiles.grid_from_ros(yml)
    assert np.array_equal(grid.classify(back.values), grid.classify(g.values))
    assert (back.resolution, back.origin) == (0.25, (-1.5, 2.0))
    omap = mapfiles.read_ros_map(yml)  # the thresholds agree with map_server's reading of the pixels
    assert np.array_equal(omap.occupied, grid.classify(g.values) == grid.BLOCKED)
    assert np.array_equal(omap.unknown, grid.classify(g.values) == grid.UNKNOWN)


def test_ros_scale_round_trip_keeps_values_within_1(tmp_path: Path) -> None:
    values = np.random.default_rng(3).integers(0, 256, size=(7, 5), dtype=np.uint8)
    values[0, 0], values[6, 4] = 255, 0
    g = grid.OccupancyGrid(values=values, resolution=0.05, origin=(0.0, 0.0))
    pgm, yml = grid.to_ros(g, tmp_path / "scaled", mode="scale")
    image = read_pgm(pgm)
    assert image[6, 0] == 0 and image[0, 4] == 255  # 255 - value, rows flipped
    assert yaml.safe_load(yml.read_text())["mode"] == "scale"
    back = mapfiles.grid_from_ros(yml)
    assert np.max(np.abs(back.values.astype(int) - values.astype(int))) <= 1
    classes = grid.classify(values)
    assert np.array_equal(grid.classify(back.values), classes)
    omap = mapfiles.read_ros_map(yml)  # map_server's trinary reading of a scale map: our classes
    assert np.array_equal(omap.occupied, classes == grid.BLOCKED)
    assert np.array_equal(omap.unknown, classes == grid.UNKNOWN)


def test_to_png_is_north_up_white_free_black_blocked_grey_unknown() -> None:
    image = grid.to_png(asymmetric())
    assert image.dtype == np.uint8 and image.shape == (3, 4)
    assert image[2, 0] == 0 and image[0, 3] == 255 and image[1, 3] == 127


def test_to_ros_rejects_an_unknown_mode(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="mode"):
        grid.to_ros(asymmetric(), tmp_path / "m", mode="raw")  # type: ignore[arg-type]


def test_grid_from_ros_of_a_missing_file_names_it(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"nope\.yaml"):
        mapfiles.grid_from_ros(tmp_path / "nope.yaml")


# -- bad input -------------------------------------------------------------------------------------


def test_reading_arrays_of_different_shapes_are_refused() -> None:
    b, near, far, valid = readings((0.0, 1.0, 2.0), (0.1, 1.0, 2.0))
    with pytest.raises(ValueError, match="one shape"):
        grid.update(empty10(), Pose2(2.5, 5.5, 0.0), b, near[:1], far, valid, CFG)
    with pytest.raises(ValueError, match="1-D"):
        grid.update(empty10(), Pose2(2.5, 5.5, 0.0), b[None], near, far, valid, CFG)
    with pytest.raises(ValueError, match="bool"):
        grid.update(empty10(), Pose2(2.5, 5.5, 0.0), b, near, far, valid.astype(int), CFG)


@pytest.mark.parametrize(
    "pose", [Pose2(math.nan, 1.0, 0.0), Pose2(1.0, math.inf, 0.0), Pose2(1.0, 1.0, math.nan)]
)
def test_a_non_finite_pose_is_refused(pose: Pose2) -> None:
    with pytest.raises(ValueError, match="pose"):
        grid.update(empty10(), pose, *EAST, CFG)


@pytest.mark.parametrize(
    ("reading", "field"),
    [
        ((0.0, -0.5, 2.0), r"range_near\[1\]"),
        ((0.0, math.nan, 2.0), r"range_near\[1\]"),
        ((0.0, 2.0, 1.0), r"range_far\[1\]"),
        ((0.0, 1.0, -2.0), r"range_far\[1\]"),
        ((math.inf, 1.0, 2.0), r"bearing\[1\]"),
    ],
)
def test_bad_readings_are_refused_naming_the_field(reading: tuple[float, float, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *readings((0.0, 1.0, 2.0), reading), CFG)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"resolution": 0.0}, "resolution"),
        ({"max_range": math.inf}, "max_range"),
        ({"footprint_radius": -0.1}, "footprint_radius"),
        ({"step": 0}, "step"),
        ({"initial": 300}, "initial"),
        ({"blocked_threshold": 120}, "blocked_threshold"),
        ({"update": "octomap"}, "update"),
        ({"miss_step": 0}, "miss_step"),
        ({"floor_step": -1}, "floor_step"),
        ({"floor_step": 256}, "floor_step"),
        ({"clear_margin": -0.1}, "clear_margin"),
        ({"guard": "some"}, "guard"),
        ({"floor_bound": "some"}, "floor_bound"),
        ({"guard_frames": 0}, "guard_frames"),
        ({"guard_margin": -0.1}, "guard_margin"),
        ({"floor_clears": 1}, "floor_clears"),
    ],
)
def test_bad_config_is_refused_naming_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=field):
        grid.GridConfig(**kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("floor", [[-1.0], [math.nan], [1.0, 2.0]])
def test_a_bad_floor_range_is_refused_naming_it(floor: list[float]) -> None:
    with pytest.raises(ValueError, match="floor_range"):
        grid.update(empty10(FLOOR), Pose2(2.5, 5.5, 0.0), *THROUGH, FLOOR, np.array(floor))


def test_floor_seen_of_another_shape_is_refused_naming_it() -> None:
    clears = dataclasses.replace(PAPER, floor_clears=True)
    with pytest.raises(ValueError, match="floor_seen"):
        grid.update(empty10(clears), Pose2(2.5, 5.5, 0.0), *THROUGH, clears, None, np.ones(2), np.zeros(2))


def test_a_grid_of_the_wrong_type_is_refused() -> None:
    with pytest.raises(ValueError, match="uint8"):
        grid.OccupancyGrid(values=np.zeros((2, 2), dtype=np.int16), resolution=0.05)
    with pytest.raises(ValueError, match="2-D"):
        grid.OccupancyGrid(values=np.zeros(4, dtype=np.uint8), resolution=0.05)
    with pytest.raises(ValueError, match="resolution"):
        grid.OccupancyGrid(values=np.zeros((2, 2), dtype=np.uint8), resolution=-1.0)


def test_a_held_reading_of_a_mover_clears_up_to_its_near_cell_and_marks_nothing() -> None:
    held = grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *EAST, CFG, held=np.array([True]))
    # the same cells left before the near point 4.2 as an ordinary reading clears; no interval marked
    np.testing.assert_array_equal(held.values, expected_row5(range(2, 6), range(0)))
    not_held = grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *EAST, CFG, held=np.array([False]))
    np.testing.assert_array_equal(not_held.values, expected_row5(range(2, 6), range(6, 9)))
    with pytest.raises(ValueError, match="held must have the readings' shape"):
        grid.update(empty10(), Pose2(2.5, 5.5, 0.0), *EAST, CFG, held=np.array([True, False]))
