"""The nearest source searched from the start (spinoza.navigation.planning.nearest_source): exact
values on tiny grids, and the many-source wave's answer on random ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.bench.plan import random_rectangles
from spinoza.navigation import planning
from spinoza.navigation.planning import SQRT2, PlannerConfig

CONFIG = PlannerConfig(resolution=0.05, robot_radius=0.05, safe_distance=0.3, alpha_max=8.0)


def test_a_step_costs_the_multiplier_of_the_cell_it_enters_towards_the_start() -> None:
    # one row: source at col 0, start at col 3; the wave from the source enters cols 1, 2 and 3
    mult = np.array([[1.0, 2.0, 3.0, 5.0]])
    sources = np.array([[True, False, False, False]])
    found = planning.nearest_source(mult, sources, (0, 3), 1.0)
    assert found.cost == 2.0 + 3.0 + 5.0
    assert found.path == [(0, 3), (0, 2), (0, 1), (0, 0)]
    assert found.source == (0, 0)
    # the search settled the start (0), then col 2 (5), col 1 (5 + 3) and the source (5 + 3 + 2)
    assert found.reach.tolist() == [[10.0, 8.0, 5.0, 0.0]]


def test_the_nearer_of_two_sources_and_a_diagonal_step() -> None:
    mult = np.ones((3, 5))
    sources = np.zeros((3, 5), dtype=bool)
    sources[0, 0] = sources[2, 4] = True
    found = planning.nearest_source(mult, sources, (1, 1), 1.0)
    assert found.source == (0, 0) and found.cost == SQRT2 and found.path == [(1, 1), (0, 0)]


def test_no_corner_cutting_and_the_start_as_a_source() -> None:
    mult = np.ones((2, 2))
    mult[0, 1] = math.inf
    sources = np.array([[False, False], [False, True]])
    # the diagonal (0, 0) -> (1, 1) passes beside the impassable (0, 1): two straight steps instead
    found = planning.nearest_source(mult, sources, (0, 0), 1.0)
    assert found.cost == 2.0 and found.path == [(0, 0), (1, 0), (1, 1)]
    at_source = planning.nearest_source(mult, sources, (1, 1), 1.0)
    assert at_source.cost == 0.0 and at_source.path == [(1, 1)]


def test_no_reachable_source_gives_the_reachable_cells() -> None:
    mult = np.ones((3, 5))
    mult[:, 2] = math.inf  # a wall down the middle
    sources = np.zeros((3, 5), dtype=bool)
    sources[1, 4] = True
    found = planning.nearest_source(mult, sources, (1, 0), 1.0)
    assert found.cost == math.inf and found.path == [] and found.source is None
    assert np.array_equal(np.isfinite(found.reach), np.isfinite(planning.wavefront(mult, [(1, 0)], 1.0)))
    impassable_start = planning.nearest_source(mult, sources, (0, 2), 1.0)
    assert impassable_start.path == [] and np.isposinf(impassable_start.reach).all()
    impassable_source = planning.nearest_source(mult, ~np.isfinite(mult), (1, 0), 1.0)
    assert impassable_source.path == []  # a source the robot cannot stand on is none


@pytest.mark.parametrize("seed", range(8))
def test_the_many_source_waves_cost_and_its_descent_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    blocked = random_rectangles(64, rng, 0.15)
    mult = planning.alpha(planning.obstacle_distance(blocked, 0.05), CONFIG)
    sources = (rng.random(blocked.shape) < 0.01) & np.isfinite(mult)
    free = np.argwhere(np.isfinite(mult) & ~sources)
    start = tuple(int(v) for v in free[rng.integers(len(free))])
    wave = planning.wavefront(mult, sources, 0.05)
    found = planning.nearest_source(mult, sources, start, 0.05)
    assert math.isfinite(wave[start])
    assert found.cost == pytest.approx(wave[start], rel=1e-12)
    assert found.path[0] == start and sources[found.path[-1]]
    assert wave[found.path[-1]] == 0.0
    assert planning.path_cost(found.path, mult, 0.05) == pytest.approx(found.cost, rel=1e-12)
    assert found.path == planning.descend(wave, start, mult, 0.05)  # cell for cell
    settled = found.reach <= found.cost  # each such cell is no farther from the start than the source
    assert settled.sum() < np.isfinite(mult).sum()  # the search stopped before it covered the grid


@pytest.mark.parametrize("seed", range(4))
def test_ties_go_the_way_the_waves_descent_goes(seed: int) -> None:
    # multiplier 1 and few sources: many sources equally near, many paths of equal cost
    rng = np.random.default_rng(50 + seed)
    mult = np.ones((40, 40))
    mult[rng.random(mult.shape) < 0.15] = math.inf
    sources = (rng.random(mult.shape) < 0.01) & np.isfinite(mult)
    wave = planning.wavefront(mult, sources, 1.0)
    for start in map(tuple, np.argwhere(np.isfinite(wave) & ~sources)[::37]):
        found = planning.nearest_source(mult, sources, start, 1.0)
        assert found.path == planning.descend(wave, start, mult, 1.0)
        assert found.cost == pytest.approx(wave[start], rel=1e-12)


def test_bad_input() -> None:
    wrong_shape = r"sources has shape \(2, 3\) but cost_multiplier has shape \(3, 3\)"
    with pytest.raises(ValueError, match=wrong_shape):
        planning.nearest_source(np.ones((3, 3)), np.zeros((2, 3), dtype=bool), (0, 0), 1.0)
    with pytest.raises(ValueError, match="start"):
        planning.nearest_source(np.ones((3, 3)), np.zeros((3, 3), dtype=bool), (3, 0), 1.0)
    with pytest.raises(ValueError, match="resolution"):
        planning.nearest_source(np.ones((3, 3)), np.zeros((3, 3), dtype=bool), (0, 0), 0.0)


def test_searches_in_a_row_leave_nothing_behind() -> None:
    # the search's scratch is kept between calls: a second search on another grid of the same size
    # must see none of the first's distances
    mult = np.ones((6, 6))
    sources = np.zeros((6, 6), dtype=bool)
    sources[5, 5] = True
    far = planning.nearest_source(mult, sources, (0, 0), 1.0)
    assert far.cost == 5 * SQRT2 and len(far.cells) > 25
    sources2 = np.zeros((6, 6), dtype=bool)
    sources2[0, 2] = True
    near = planning.nearest_source(mult, sources2, (0, 0), 1.0)
    assert near.cost == 2.0 and near.path == [(0, 0), (0, 1), (0, 2)]
    assert np.isposinf(near.reach[5, 5])  # never reached by this one
    assert far.reach[5, 5] == far.cost  # the first result keeps its own distances
