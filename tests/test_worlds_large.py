"""The building-scale shipped worlds ``willow`` and ``campus`` (spinoza.sim.worlds): shipped exactly as
generated, closed by their walls, and explorable from their starts.

The rasters are tests/test_scenarios_shipped.py's (its helpers, 0.05 m cells), drawn over the world
grown by :data:`MARGIN` on every side so that walls just outside the world count (willow's closing
frame). A free cell is *outside* when it is 4-connected to the grown raster's edge, *enclosed*
otherwise; the robot's centre may stand on a free cell farther than its radius from every blocked
cell, and *reaches* the cells 8-connected to its start through such cells. The *reachable floor* is
what its disc covers from there (:func:`spinoza.metrics.reachable_free`), in m^2.
"""

from __future__ import annotations

import functools
import hashlib
import math
import re
import subprocess
import sys
from dataclasses import dataclass

import cv2
import numpy as np
import pytest
from test_scenarios_shipped import (
    REACHABLE_FRACTION,
    RESOLUTION,
    START_CLEARANCE,
    _blocked,
    _cell,
    _clearance,
    _components,
    _outside,
)

from spinoza import metrics
from spinoza.sim import mapfiles, worlds
from spinoza.sim.scenario import (
    BUILDING_SCALE_AREA,
    SCENARIO_DIR,
    Scenario,
    load_scenario,
    moved_obstacle,
    obstacle_center,
    shipped_scenarios,
)

LARGE = ("campus", "willow")
MARGIN = 0.5  # m of ground drawn around the world: more than willow's 0.2 m frame
# m^2 of reachable floor: campus's is built for about 2300, willow's is its whole 54 x 58.7 m floor
# (the map's grey outside the building is floor inside the frame) less walls and cut-off pockets
REACHABLE_FLOOR = {"campus": (2000.0, 3000.0), "willow": (2800.0, 3100.0)}
ROOMS_AT_LEAST = 4 * 8  # rooms of campus: four buildings of eight rooms or more
ROOM_AREA = 4.0  # m^2 of robot-centre floor with the doors closed: a room, not a pocket behind a desk
DOOR_CLOSING_MARGIN = 0.62  # m: robot centres this far from walls pass 2.4 m corridors, not 1.2 m doors
DOOR_PASSING_MARGIN = 0.48  # m: ... and pass every door at least 1.0 m wide
CORRIDOR_MARGIN = 1.1  # m: ... and only corridors wider than 2.2 m
CAMPUS_SPAN = 70.0  # m the corridors reach across the 100 m square, each way
SOURCE = SCENARIO_DIR / "maps" / "SOURCE.md"


def _grown(scenario: Scenario, margin: float) -> Scenario:
    """The scenario's walls and obstacles shifted by ``margin`` m along x and y, in a world ``2 margin``
    m larger each way (unvalidated: only rasters read it)."""

    def shift(point: tuple[float, float]) -> tuple[float, float]:
        return point[0] + margin, point[1] + margin

    walls = [w.model_copy(update={"points": [shift(p) for p in w.points]}) for w in scenario.walls]
    obstacles = [moved_obstacle(o, shift(obstacle_center(o)), None) for o in scenario.obstacles]
    x, y, heading = scenario.robot.start
    return scenario.model_copy(
        update={
            "size": (scenario.size[0] + 2 * margin, scenario.size[1] + 2 * margin),
            "walls": walls,
            "obstacles": obstacles,
            "robot": scenario.robot.model_copy(update={"start": (*shift((x, y)), heading)}),
        }
    )


@dataclass(frozen=True)
class Rasters:
    """One world's rasters over the grown world (module docstring)."""

    scenario: Scenario
    blocked: np.ndarray  # uint8[rows, cols], 1 where a wall or obstacle is
    outside: np.ndarray  # bool, free and 4-connected to the edge
    standable: np.ndarray  # bool, where the robot's centre may stand, inside or outside
    start: tuple[int, int]  # the start's cell
    reach: np.ndarray  # bool, standable cells 8-connected to the start

    @property
    def clearance(self) -> np.ndarray:
        return _clearance(self.blocked)


@functools.cache
def rasters(name: str) -> Rasters:
    """The world's rasters, computed once per test run."""
    scenario = _grown(load_scenario(name), MARGIN)
    blocked = _blocked(scenario)
    standable = _clearance(blocked) > scenario.robot.radius
    start = _cell(scenario.robot.start[:2])
    _, labels = _components(standable)
    reach = (labels == labels[start]) & standable
    return Rasters(scenario, blocked, _outside(blocked), standable, start, reach)


@pytest.mark.parametrize("name", LARGE)
def test_the_generator_makes_the_shipped_file_byte_for_byte(name: str) -> None:
    text = worlds.scenario_json(worlds.WORLDS[name]())
    assert text.encode("utf-8") == (SCENARIO_DIR / f"{name}.json").read_bytes(), (
        f"scenarios/{name}.json is not what spinoza.sim.worlds makes: "
        f"python -m spinoza.sim.worlds {name} > scenarios/{name}.json"
    )


def test_the_module_prints_the_file() -> None:
    printed = subprocess.run(
        [sys.executable, "-m", "spinoza.sim.worlds", "campus"],
        cwd=SCENARIO_DIR.parent,
        capture_output=True,
        check=True,
        timeout=120,
    ).stdout
    assert printed == (SCENARIO_DIR / "campus.json").read_bytes()


def test_the_building_scale_worlds_are_these_two() -> None:
    shipped = {name: load_scenario(name) for name in shipped_scenarios()}
    assert sorted(name for name, s in shipped.items() if s.building_scale) == sorted(LARGE)
    # the flag is the area's: campus is 10,000 m^2, willow 3,170, the largest lab-scale world 160
    areas = {name: s.size[0] * s.size[1] for name, s in shipped.items()}
    lab_scale = [a for name, a in areas.items() if name not in LARGE]
    assert max(lab_scale) <= BUILDING_SCALE_AREA < min(areas[name] for name in LARGE)


@pytest.mark.parametrize("name", LARGE)
def test_each_loads_by_bare_name_and_is_static(name: str) -> None:
    scenario = load_scenario(name)
    assert scenario.name == name
    assert scenario.static and not scenario.movers and not scenario.events
    assert scenario.building_scale
    assert f"python -m spinoza.sim.worlds {name}" in scenario.description


@pytest.mark.parametrize("name", LARGE)
def test_the_start_has_room(name: str) -> None:
    r = rasters(name)
    assert r.standable[r.start] and not r.outside[r.start]
    assert r.clearance[r.start] >= r.scenario.robot.radius + START_CLEARANCE


@pytest.mark.parametrize("name", LARGE)
def test_almost_all_enclosed_floor_is_reachable_and_nothing_outside_is(name: str) -> None:
    r = rasters(name)
    enclosed = r.standable & ~r.outside
    fraction = (r.reach & enclosed).sum() / enclosed.sum()
    assert fraction >= REACHABLE_FRACTION, f"{name}: {fraction:.1%} of the enclosed floor is reachable"
    assert not (r.reach & r.outside).any(), f"{name}: the robot can get out of the walls"


@pytest.mark.parametrize("name", LARGE)
def test_the_reachable_floor_is_of_the_chosen_size(name: str) -> None:
    r = rasters(name)
    floor = metrics.reachable_free(r.blocked.astype(bool), r.start, r.scenario.robot.radius, RESOLUTION)
    area = floor.sum() * RESOLUTION**2
    low, high = REACHABLE_FLOOR[name]
    assert low <= area <= high, f"{name}: {area:.0f} m^2 of reachable floor"


def test_campus_is_a_100_m_square_with_its_ground_outside_the_walls() -> None:
    r = rasters("campus")
    width, height = r.scenario.size[0] - 2 * MARGIN, r.scenario.size[1] - 2 * MARGIN
    assert 90.0 <= width <= 110.0 and 90.0 <= height <= 110.0
    # most of the square is open ground between the buildings, which the robot never reaches
    assert r.outside.sum() * RESOLUTION**2 >= 0.5 * width * height
    rows, cols = np.nonzero(r.reach)
    assert (cols.max() - cols.min()) * RESOLUTION >= CAMPUS_SPAN
    assert (rows.max() - rows.min()) * RESOLUTION >= CAMPUS_SPAN


def _walls_only(name: str, margin: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """Components of the cells farther than ``margin`` m from any wall (obstacles left out): labels,
    areas (m^2) by label, and the start's label and cell."""
    scenario = rasters(name).scenario
    blocked = _blocked(scenario, obstacles=False)
    standable = (_clearance(blocked) > margin) & ~_outside(blocked)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(standable.astype(np.uint8), connectivity=8)
    return labels, stats[:, cv2.CC_STAT_AREA] * RESOLUTION**2, _cell(scenario.robot.start[:2])


def test_campus_has_four_buildings_worth_of_rooms_behind_doors_off_wide_corridors() -> None:
    # doors closed: every room is a component of its own, the corridors between buildings another
    labels, areas, start = _walls_only("campus", DOOR_CLOSING_MARGIN)
    corridors = labels[start]
    assert corridors != 0
    rooms = [k for k in range(1, len(areas)) if k != corridors and areas[k] >= ROOM_AREA]
    assert len(rooms) >= ROOMS_AT_LEAST
    # doors of 1.0 m or more: one component holds (nearly) all the floor
    labels, areas, start = _walls_only("campus", DOOR_PASSING_MARGIN)
    assert areas[labels[start]] >= 0.98 * areas[1:].sum()
    # corridors wider than 2.2 m join the buildings across the square
    labels, _, start = _walls_only("campus", CORRIDOR_MARGIN)
    rows, cols = np.nonzero(labels == labels[start])
    assert labels[start] != 0
    assert (cols.max() - cols.min()) * RESOLUTION >= CAMPUS_SPAN
    assert (rows.max() - rows.min()) * RESOLUTION >= CAMPUS_SPAN


def test_campus_walls_are_textured_for_stereo_and_its_rooms_furnished() -> None:
    campus = load_scenario("campus")
    names = {wall.texture.name for wall in campus.walls}
    assert {"brick", "plaster", "poster"} <= names and "blank" not in names
    assert all(0.1 <= wall.thickness <= 0.2 and wall.height == 2.5 for wall in campus.walls)
    desks = [o for o in campus.obstacles if o.type == "box" and 0.7 <= o.height <= 0.8]
    assert len(desks) >= ROOMS_AT_LEAST


def test_willow_is_the_stage_map_started_at_stage_s_pose() -> None:
    willow = load_scenario("willow")
    base = mapfiles.load_map_scenario(worlds.WILLOW_MAP, resolution=worlds.WILLOW_RESOLUTION)
    assert willow.size == base.size == (54.0, 58.7)
    assert len(willow.walls) == len(base.walls)
    ours = np.array([p for w in willow.walls for p in w.points])
    theirs = np.array([p for w in base.walls for p in w.points])
    assert np.abs(ours - theirs).max() < 1e-6
    # Stage's (-11.277, 23.266) heading 180 degrees, with the floorplan centred on (-29.35, 27.0) and
    # turned 90 degrees: (18.073, -3.734) from the centre, turned back (-3.734, -18.073), from the
    # map's lower-left corner (27 - 3.734, 29.35 - 18.073), heading 90 degrees
    assert willow.robot.start == pytest.approx((23.266, 11.277, math.pi / 2), abs=1e-4)
    omap = mapfiles.read_ros_map(worlds.WILLOW_MAP, worlds.WILLOW_RESOLUTION)
    row, col = int(11.277 / worlds.WILLOW_RESOLUTION), int(23.266 / worlds.WILLOW_RESOLUTION)
    assert omap.free[row, col]  # on the bitmap's white floor, not in its grey outside


def test_willow_map_has_its_source_and_licence() -> None:
    text = SOURCE.read_text(encoding="utf-8")
    assert "BSD" in text and "ros-simulation/stage_ros" in text
    recorded = re.search(r"SHA-1 `([0-9a-f]{40})`", text)
    assert recorded is not None
    assert hashlib.sha1(worlds.WILLOW_MAP.read_bytes()).hexdigest() == recorded.group(1)
    assert "BSD" in load_scenario("willow").description
