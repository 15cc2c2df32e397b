"""The agent's floor bound holds only on a floor that shows texture (AgentConfig.floor_texture_rate)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import new_sim

from spinoza.mapping.grid import GridConfig
from spinoza.sim.scenario import load_scenario

FRAMES = 12
# the guarded rule with the floor bound, guarding the unknown cells (README, "False free cells")
BOUNDED = GridConfig(
    floor_clears=True, update="guarded", guard="all", floor_bound="all", guarded_cells="unknown"
)


def grid_after_frames(world: str, **config: object) -> tuple[np.ndarray, tuple[int, int]]:
    """The agent's grid values and foot counts after FRAMES frames of exploring ``world``."""
    sim, agent = new_sim(**config)
    sim.reset(load_scenario(world))
    agent.start_exploring()
    while agent.frames < FRAMES:
        sim.step()
    return agent.grid.values.copy(), agent.floor_foot


def test_on_a_blank_floor_the_floor_bound_is_off_and_on_a_textured_one_it_bounds() -> None:
    unbounded = dataclasses.replace(BOUNDED, floor_bound="off")
    blank, (floor, judged) = grid_after_frames("calibration", grid=BOUNDED)
    assert judged >= 2000 and floor < 0.075 * judged  # calibration's blank floor shows no texture
    np.testing.assert_array_equal(blank, grid_after_frames("calibration", grid=unbounded)[0])
    assert grid_after_frames("calibration")[1] == (0, 0)  # the paper's rule has no bound: nothing counted
    textured, (floor, judged) = grid_after_frames("lab", grid=BOUNDED)
    assert floor >= 0.075 * judged
    assert (textured != grid_after_frames("lab", grid=unbounded)[0]).any()


def test_a_floor_texture_rate_outside_0_1_is_refused_naming_it() -> None:
    sim, _ = new_sim(floor_texture_rate=1.5)
    with pytest.raises(ValueError, match="floor_texture_rate"):
        sim.reset(load_scenario("calibration"))
