"""A map that grows with what is seen (spinoza.mapping.grid: covering, grown_to_cover, placed,
known_extent; the agent's map and its per-cell arrays grow together)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.agent import MAP_MARGIN, Mode
from spinoza.geometry import Pose2
from spinoza.mapping import grid
from spinoza.mapping.grid import GridConfig, Growth, OccupancyGrid
from spinoza.navigation.explore import Explorer
from spinoza.navigation.goto import GoalNavigator, GotoConfig
from spinoza.navigation.looking import NEVER, LastInView, LookConfig, Lookout
from spinoza.navigation.planning import PlannerConfig
from spinoza.sim.scenario import load_scenario
from spinoza.simulation import Simulation

CONFIG = GridConfig(resolution=0.5)
CHUNK = 4  # cells: 2 m chunks at 0.5 m, small enough to count by hand


def test_chunk_span_covers_the_interval_with_whole_chunks_from_zero() -> None:
    assert grid.chunk_span(0.0, 0.0, 0.5, CHUNK) == (0, 4)
    assert grid.chunk_span(0.1, 1.9, 0.5, CHUNK) == (0, 4)
    assert grid.chunk_span(-0.1, 2.0, 0.5, CHUNK) == (-4, 8)  # 2.0 m starts the next chunk
    assert grid.chunk_span(-4.0, -2.01, 0.5, CHUNK) == (-8, -4)


def test_covering_gives_an_unknown_grid_of_whole_chunks_on_the_lattice() -> None:
    covered = grid.covering((-0.3, 1.0), (2.5, 1.5), CONFIG, CHUNK)
    assert covered.shape == (4, 12)  # rows: 1 chunk (0..2 m); cols: -2..6 m
    assert covered.origin == (-2.0, 0.0)
    assert (covered.values == grid.INITIAL_VALUE).all() and not covered.values.flags.writeable


def test_growing_keeps_every_cell_where_it_was_in_the_map_frame() -> None:
    values = np.arange(16, dtype=np.uint8).reshape(4, 4)
    start = OccupancyGrid(values, 0.5, (0.0, 0.0))
    grown, growth = grid.grown_to_cover(start, (-0.5, 0.5), (1.0, 2.2), CONFIG, CHUNK)
    assert growth == Growth(below=0, above=4, left=4, right=0)
    assert grown.shape == (8, 8) and grown.origin == (-2.0, 0.0)
    assert grown.values[:4, 4:].tolist() == values.tolist()
    assert (grown.values[4:, :] == grid.INITIAL_VALUE).all() and (
        grown.values[:, :4] == grid.INITIAL_VALUE
    ).all()
    for row, col in [(0, 0), (3, 2), (1, 3)]:  # the same place, a new index
        assert grown.cell_to_world(*growth.shift((row, col))) == start.cell_to_world(row, col)
    same, none = grid.grown_to_cover(grown, (-2.0, 0.0), (1.9, 3.9), CONFIG, CHUNK)
    assert same is grown and not none.grew


def test_a_growth_pads_any_per_cell_array_with_its_fill() -> None:
    growth = Growth(below=1, above=0, left=0, right=2)
    padded = growth.pad(np.ones((2, 2, 3)), 0.0)
    assert padded.shape == (3, 4, 3)
    assert padded[1:, :2].tolist() == np.ones((2, 2, 3)).tolist()
    assert padded[0].sum() == 0 and padded[:, 2:].sum() == 0
    with pytest.raises(ValueError, match=r"Growth\.left"):
        Growth(left=-1)


def test_an_origin_off_the_lattice_is_refused_naming_it() -> None:
    odd = OccupancyGrid(np.zeros((2, 2), np.uint8), 0.5, (0.2, 0.0))
    with pytest.raises(ValueError, match=r"0\.2"):
        grid.grown_to_cover(odd, (0.0, 0.0), (3.0, 3.0), CONFIG, CHUNK)


def test_placed_lays_a_map_over_a_raster_cropping_and_filling() -> None:
    values = np.array([[1, 2, 3], [4, 5, 6]], dtype=np.int8)
    # the map starts one cell left of and one cell below the raster's origin
    out = grid.placed(values, (-0.5, -0.5), 0.5, (2, 3), -1)
    assert out.tolist() == [[5, 6, -1], [-1, -1, -1]]
    out = grid.placed(values, (1.0, 0.5), 0.5, (3, 4), -1)
    assert out.tolist() == [[-1, -1, -1, -1], [-1, -1, 1, 2], [-1, -1, 4, 5]]
    assert (grid.placed(values, (10.0, 10.0), 0.5, (2, 2), -1) == -1).all()


def test_the_known_extent_is_the_bounding_box_of_the_known_cells() -> None:
    values = np.full((5, 6), grid.INITIAL_VALUE, np.uint8)
    values[1, 2] = 0  # clear
    values[3, 4] = 255  # blocked
    known = grid.known_extent(OccupancyGrid(values, 0.5, (-1.0, 2.0)))
    assert known.shape == (3, 3) and known.origin == (0.0, 2.5)
    assert known.values[0, 0] == 0 and known.values[2, 2] == 255
    nothing = grid.known_extent(OccupancyGrid(np.full((2, 2), grid.INITIAL_VALUE, np.uint8), 0.5))
    assert nothing.shape == (1, 1)


def test_the_agents_map_starts_about_the_robot_and_grows_as_it_explores() -> None:
    sim = Simulation.with_agent()
    sim.reset(load_scenario("corridor_loop"))
    agent = sim.agent
    assert agent is not None and sim.world is not None
    first = agent.grid
    start = sim.world.robot_pose()
    reach = agent.stages.grid.max_range + MAP_MARGIN
    # the first map holds the frame's reach about the start, and little more (whole chunks)
    chunk = grid.CHUNK_CELLS * first.resolution
    assert first.origin[0] <= start.x - reach and first.origin[0] > start.x - reach - chunk
    assert first.size[0] < 2 * reach + 2 * chunk
    agent.start_exploring()
    grew = 0
    while agent.mode == Mode.EXPLORE and sim.world.time < 60.0:
        shape, frames = agent.grid.shape, agent.frames
        sim.step()
        if agent.grid.shape != shape:
            grew += 1
            # every per-cell array grew with the map
            assert agent.costmap.shape == agent.grid.shape == agent.seen_free.shape
            assert agent.explorer.excluded.shape == agent.grid.shape
        if agent.frames != frames and agent.last is not None:  # the map holds the frame's reach
            pose = agent.last.T_map_robot
            x0, y0 = agent.grid.origin
            width, height = agent.grid.size
            assert x0 <= pose.x - reach and pose.x + reach < x0 + width
            assert y0 <= pose.y - reach and pose.y + reach < y0 + height
    assert grew >= 1 and sim.world.collisions == 0
    # the map's cells lie on the world raster's lattice: laid over it, the classes keep their place
    classes = sim.agent_classes()
    x, y = start.x, start.y
    row, col = agent.grid.world_to_cell(x, y)
    assert (
        classes[math.floor(y / agent.grid.resolution), math.floor(x / agent.grid.resolution)]
        == (agent.classes()[row, col])
    )


def test_the_navigator_explorer_and_lookout_move_their_cells_with_a_growth() -> None:
    growth = Growth(below=2, above=0, left=3, right=1)
    navigator = GoalNavigator((4, 5), GotoConfig())
    navigator.excluded = np.zeros((6, 8), dtype=bool)
    navigator.excluded[1, 1] = True
    navigator.held_at, navigator.progress_at = (2, 2), (0, 7)
    navigator.grown(growth)
    assert navigator.goal == (6, 8) and navigator.held_at == (4, 5) and navigator.progress_at == (2, 10)
    assert navigator.excluded.shape == (8, 12) and np.argwhere(navigator.excluded).tolist() == [[3, 4]]
    explorer = Explorer((6, 8), PlannerConfig(resolution=0.5))
    explorer.excluded[0, 0] = True
    explorer.grown(growth)
    assert np.argwhere(explorer.excluded).tolist() == [[2, 3]] and explorer.step is None
    lookout = Lookout(LookConfig(), LastInView(np.zeros((6, 8)), 0.5, (0.0, 0.0)))
    lookout.grown(growth, (-1.5, -1.0))
    last = lookout.last_in_view
    assert last.time.shape == (8, 12) and last.origin == (-1.5, -1.0)
    assert (last.time[2:, 3:11] == 0.0).all() and (last.time[:2] == NEVER).all()


def test_a_goal_beyond_the_map_grows_it_to_hold_the_goal() -> None:
    sim = Simulation.with_agent()
    sim.reset(load_scenario("lab"))
    agent = sim.agent
    assert agent is not None
    agent.set_goal(-20.0, 3.0)  # the robot does not know the world's bounds; the simulation does
    navigator = agent.navigator
    assert navigator is not None
    assert agent.grid.cell_to_world(*navigator.goal) == pytest.approx((-19.975, 3.025))
    assert agent.grid.origin[0] <= -20.0 - MAP_MARGIN and agent.costmap.shape == agent.grid.shape


def test_pose_helpers_stay_exact_for_a_map_that_grew() -> None:
    grown, growth = grid.grown_to_cover(
        grid.covering((0.0, 0.0), (1.0, 1.0), CONFIG, CHUNK), (-5.0, -5.0), (1.0, 1.0), CONFIG, CHUNK
    )
    assert growth.below == growth.left == 12
    pose = Pose2(0.25, 0.25, 0.0)
    assert grown.world_to_cell(pose.x, pose.y) == (12, 12)
