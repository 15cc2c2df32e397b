"""The shipped worlds (DESIGN 4): they load, are closed and explorable, and each has what its name says.

Free space is checked on a raster of the scenario geometry (walls and obstacles, movers excluded) at 0.05 m:
cell ``[row, col]`` covers ``[col, col + 1) x [row, row + 1)`` cells from the world origin (row 0 at y = 0).
A cell where the robot's centre may stand is a free cell farther than the robot radius from every blocked
cell centre; "reachable" means 8-connected to the start cell through such cells.
"""

from __future__ import annotations

import itertools
import json
import math

import cv2
import numpy as np
import pytest

from spinoza import geometry
from spinoza.agent import Command
from spinoza.sim.scenario import (
    SCENARIO_DIR,
    AddEvent,
    BoxSpec,
    CircleSpec,
    MoveEvent,
    RemoveEvent,
    Scenario,
    load_scenario,
    obstacle_center,
    obstacle_polygon,
    overlaps_disc,
    parse_scenario,
    shipped_scenarios,
)
from spinoza.simulation import Simulation

REQUIRED = (
    "lab",
    "office",
    "corridor_loop",
    "maze",
    "clutter",
    "people",
    "crowd",
    "rearranged",
    "stripes",
    "calibration",
)
RESOLUTION = 0.05  # m per raster cell
START_CLEARANCE = 0.5  # m of free floor around the robot's disc at the start
REACHABLE_FRACTION = 0.9

SHIPPED = shipped_scenarios()
# The building-scale worlds are closed by their buildings' walls, not by walls along the world's edge
# (willow's frame lies just outside the world, campus's ground between its buildings is open), so
# the two checks of a world walled along its edge leave them out; tests/test_worlds_large.py checks
# their enclosure and reachable floor. Every other check here takes under a second on them.
WALLED_AT_THE_EDGE = [name for name in SHIPPED if not load_scenario(name).building_scale]


def _window(
    shape: tuple[int, int], lo: np.ndarray, hi: np.ndarray
) -> tuple[tuple[slice, slice], np.ndarray, np.ndarray]:
    """The cells whose centres may lie in the box [lo, hi] (m): their index window and centre x, y (m)."""
    first = np.maximum(np.floor(lo / RESOLUTION - 0.5).astype(int), 0)
    last = np.minimum(np.ceil(hi / RESOLUTION - 0.5).astype(int), np.array([shape[1], shape[0]]) - 1)
    xs = (np.arange(first[0], last[0] + 1) + 0.5) * RESOLUTION
    ys = (np.arange(first[1], last[1] + 1) + 0.5) * RESOLUTION
    x, y = np.meshgrid(xs, ys)
    return (slice(first[1], last[1] + 1), slice(first[0], last[0] + 1)), x, y


def _inside(polygon: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """bool mask of the points (x, y) inside the polygon (even-odd rule)."""
    inside = np.zeros(x.shape, bool)
    for (x1, y1), (x2, y2) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        if y1 == y2:
            continue
        crosses = (y1 > y) != (y2 > y)
        inside ^= crosses & (x < x1 + (y - y1) * (x2 - x1) / (y2 - y1))
    return inside


def _blocked(scenario: Scenario, walls: bool = True, obstacles: bool = True) -> np.ndarray:
    """uint8[rows, cols]: 1 where a wall or obstacle covers the cell centre (or holds a circle's centre)."""
    width, height = scenario.size
    raster = np.zeros((math.ceil(height / RESOLUTION), math.ceil(width / RESOLUTION)), np.uint8)
    polygons = []
    if walls:
        for wall in scenario.walls:
            polygons += geometry.wall_rectangles(wall.points, wall.thickness)
    for obstacle in scenario.obstacles if obstacles else []:
        if isinstance(obstacle, CircleSpec):
            centre, r = np.asarray(obstacle.center), obstacle.radius
            window, x, y = _window(raster.shape, centre - r, centre + r)
            raster[window] |= (x - centre[0]) ** 2 + (y - centre[1]) ** 2 <= r * r
            row, col = _cell(obstacle.center)
            raster[min(row, raster.shape[0] - 1), min(col, raster.shape[1] - 1)] = 1
        else:
            polygons.append(obstacle_polygon(obstacle))
    for polygon in polygons:
        window, x, y = _window(raster.shape, polygon.min(axis=0), polygon.max(axis=0))
        raster[window] |= _inside(polygon, x, y)
    return raster


def _clearance(blocked: np.ndarray) -> np.ndarray:
    """float32[rows, cols]: distance (m) from each cell centre to the nearest blocked cell centre."""
    free = cv2.copyMakeBorder(1 - blocked, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=1)
    return cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1] * RESOLUTION


def _outside(blocked: np.ndarray) -> np.ndarray:
    """bool[rows, cols]: free cells 4-connected to beyond the raster's edge (not enclosed by walls)."""
    padded = cv2.copyMakeBorder(1 - blocked, 1, 1, 1, 1, cv2.BORDER_CONSTANT, value=1)
    mask = np.zeros((padded.shape[0] + 2, padded.shape[1] + 2), np.uint8)
    cv2.floodFill(padded, mask, (0, 0), 2, flags=4)
    return padded[1:-1, 1:-1] == 2


def _cell(point: tuple[float, float]) -> tuple[int, int]:
    return int(point[1] / RESOLUTION), int(point[0] / RESOLUTION)


def _components(standable: np.ndarray) -> tuple[int, np.ndarray]:
    count, labels = cv2.connectedComponents(standable.astype(np.uint8), connectivity=8)
    return count, labels


def _standable(scenario: Scenario, margin: float, walls: bool = True, obstacles: bool = True) -> np.ndarray:
    """bool[rows, cols]: enclosed cells farther than ``margin`` from everything blocked."""
    blocked = _blocked(scenario, walls, obstacles)
    return (_clearance(blocked) > margin) & ~_outside(blocked)


@pytest.fixture(scope="module", params=SHIPPED)
def scenario(request: pytest.FixtureRequest) -> Scenario:
    return load_scenario(request.param)


@pytest.fixture(scope="module", params=WALLED_AT_THE_EDGE)
def walled_at_the_edge(request: pytest.FixtureRequest) -> Scenario:
    return load_scenario(request.param)


def test_the_required_worlds_are_shipped() -> None:
    assert set(REQUIRED) <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_file_parses_and_is_named_after_itself(name: str) -> None:
    data = json.loads((SCENARIO_DIR / f"{name}.json").read_text(encoding="utf-8"))
    scenario = parse_scenario(data, name)
    assert scenario.name == name
    assert scenario.description.strip()
    assert load_scenario(name) == scenario


def test_seeds_are_distinct() -> None:
    seeds = [load_scenario(name).seed for name in SHIPPED]
    assert len(set(seeds)) == len(seeds)


def test_outer_walls_run_along_the_boundary(walled_at_the_edge: Scenario) -> None:
    scenario = walled_at_the_edge
    blocked = _blocked(scenario, obstacles=False)
    ring = np.concatenate([blocked[0], blocked[-1], blocked[:, 0], blocked[:, -1]])
    assert ring.all(), f"{scenario.name}: the world's edge is not walled all round"
    assert not _outside(blocked)[_cell(scenario.robot.start[:2])]


def test_start_has_clear_floor_around_it(scenario: Scenario) -> None:
    x, y, _ = scenario.robot.start
    reach = scenario.robot.radius + START_CLEARANCE
    for i, wall in enumerate(scenario.walls):
        for rect in geometry.wall_rectangles(wall.points, wall.thickness):
            assert not geometry.circle_overlaps_polygon((x, y), reach, rect), f"walls[{i}] is near the start"
    for i, obstacle in enumerate(scenario.obstacles):
        assert not overlaps_disc(obstacle, (x, y), reach), f"obstacles[{i}] is near the start"


def test_free_space_is_reachable_from_the_start(walled_at_the_edge: Scenario) -> None:
    scenario = walled_at_the_edge
    standable = _standable(scenario, scenario.robot.radius)
    start = _cell(scenario.robot.start[:2])
    assert standable[start], f"{scenario.name}: the robot cannot stand at its start"
    _, labels = _components(standable)
    reachable = labels == labels[start]
    fraction = reachable.sum() / standable.sum()
    assert fraction >= REACHABLE_FRACTION, (
        f"{scenario.name}: only {fraction:.1%} of the free floor is reachable"
    )


def _is_desk(o: object) -> bool:
    return isinstance(o, BoxSpec) and 0.70 <= o.height <= 0.80 and max(o.size) >= 1.2


def _is_chair(o: object) -> bool:
    if isinstance(o, CircleSpec):
        return 0.85 <= o.height <= 0.95 and o.radius <= 0.3
    return isinstance(o, BoxSpec) and 0.85 <= o.height <= 0.95 and max(o.size) <= 0.6


def _is_shelf(o: object) -> bool:
    return isinstance(o, BoxSpec) and o.height >= 1.7 and max(o.size) >= 0.8 and min(o.size) <= 0.45


def test_lab_is_furnished() -> None:
    obstacles = load_scenario("lab").obstacles
    desks = sum(map(_is_desk, obstacles))
    chairs = sum(map(_is_chair, obstacles))
    shelves = sum(map(_is_shelf, obstacles))
    assert desks >= 4 and chairs >= 4 and shelves >= 2
    assert desks + chairs + shelves >= 8


def test_lab_has_a_partition_with_a_doorway() -> None:
    # Walls only: a 0.9 m wide robot passes everywhere (one region), but closing every gap narrower than
    # 1.24 m leaves two large rooms: the partition splits the lab and only its doorway joins them.
    lab = load_scenario("lab")
    wide = _standable(lab, 0.45, obstacles=False)
    count, _ = _components(wide)
    assert count - 1 == 1
    narrow = _standable(lab, 0.62, obstacles=False)
    count, labels = _components(narrow)
    areas = np.bincount(labels.ravel())[1:] * RESOLUTION**2
    assert (areas >= 4.0).sum() >= 2, f"room areas (m^2 of robot-centre floor): {sorted(areas)[-3:]}"


def test_corridor_loop_goes_round_a_block() -> None:
    loop = load_scenario("corridor_loop")
    standable = _standable(loop, loop.robot.radius)
    _, labels = _components(standable)
    unreachable = (labels != labels[_cell(loop.robot.start[:2])]).astype(np.uint8)
    count, _, stats, _ = cv2.connectedComponentsWithStats(unreachable, connectivity=4)
    rows, cols = unreachable.shape
    enclosed = [
        stats[i, cv2.CC_STAT_AREA] * RESOLUTION**2
        for i in range(1, count)
        if stats[i, cv2.CC_STAT_LEFT] > 0
        and stats[i, cv2.CC_STAT_TOP] > 0
        and stats[i, cv2.CC_STAT_LEFT] + stats[i, cv2.CC_STAT_WIDTH] < cols
        and stats[i, cv2.CC_STAT_TOP] + stats[i, cv2.CC_STAT_HEIGHT] < rows
    ]
    assert max(enclosed, default=0.0) >= 20.0


def test_clutter_has_many_thin_obstacles_with_passable_gaps() -> None:
    clutter = load_scenario("clutter")
    obstacles = clutter.obstacles
    assert len(obstacles) >= 25
    assert sum(isinstance(o, CircleSpec) and o.radius <= 0.06 for o in obstacles) >= 15

    def bound(o: object) -> float:
        if isinstance(o, CircleSpec):
            return o.radius
        assert isinstance(o, BoxSpec)
        return math.hypot(*o.size) / 2

    for i, a in enumerate(obstacles):
        for b in obstacles[:i]:
            gap = math.dist(obstacle_center(a), obstacle_center(b)) - bound(a) - bound(b)
            assert gap >= 0.8, f"obstacles at {obstacle_center(a)} and {obstacle_center(b)}: gap {gap:.2f} m"


def test_people_walk_in_free_space_away_from_the_start() -> None:
    people = load_scenario("people")
    assert len(people.movers) >= 3
    clearance = _clearance(_blocked(people))
    x, y, _ = people.robot.start
    for i, mover in enumerate(people.movers):
        shape = mover.shape
        assert shape.type == "circle" and shape.height >= 1.5
        assert 0.3 <= mover.speed <= 0.6
        path = np.asarray(mover.path + (mover.path[:1] if mover.loop else []), dtype=float)
        for a, b in itertools.pairwise(path):
            for t in np.linspace(0.0, 1.0, 50):
                p = a + t * (b - a)
                assert clearance[_cell((p[0], p[1]))] > shape.radius + 0.1, (
                    f"movers[{i}] brushes an obstacle at {p}"
                )
                gap = math.dist(p, (x, y)) - shape.radius - people.robot.radius
                assert gap >= 0.5, f"movers[{i}] passes {gap:.2f} m from the robot's start"


def _route_points(path: list[tuple[float, float]], loop: bool, step: float = 0.05) -> np.ndarray:
    """Points every ``step`` m or closer along a walker's route (closed when it loops)."""
    corners = np.asarray(path + (path[:1] if loop else []), dtype=float)
    points = [corners[:1]]
    for a, b in itertools.pairwise(corners):
        n = max(math.ceil(math.dist(a, b) / step), 1)
        points.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(points)


def test_crowd_has_a_corridor_of_2_4_m_and_a_hall() -> None:
    crowd = load_scenario("crowd")
    blocked = _blocked(crowd)
    # across the corridor at x = 3, 6 and 8 m: the run of free cells through y = 8.6 m is 2.4 m long
    middle = _cell((0.0, 8.6))[0]
    for x in (3.0, 6.0, 8.0):
        column = blocked[:, int(x / RESOLUTION)]
        below = np.flatnonzero(column[:middle])[-1]
        above = middle + np.flatnonzero(column[middle:])[0]
        assert (above - below - 1) * RESOLUTION == pytest.approx(2.4), x
    hall = _standable(crowd, 0.6)
    assert hall[_cell((6.0, 3.0))] and hall[_cell((6.0, 8.6))]  # both wide enough for 1.2 m across
    standable = _standable(crowd, crowd.robot.radius)
    _, labels = _components(standable)
    assert labels[_cell((6.0, 8.6))] == labels[_cell(crowd.robot.start[:2])]  # the doors join them


def test_the_crowd_walks_apart_in_free_space_and_some_stand_still_first() -> None:
    crowd = load_scenario("crowd")
    assert len(crowd.movers) >= 8
    clearance = _clearance(_blocked(crowd))
    x, y, _ = crowd.robot.start
    routes = []
    for i, mover in enumerate(crowd.movers):
        shape = mover.shape
        assert shape.type == "circle" and shape.height >= 1.5 and shape.texture.name == "cloth"
        assert 0.3 <= mover.speed <= 0.6
        points = _route_points(mover.path, mover.loop)
        for p in points:
            assert clearance[_cell((p[0], p[1]))] > shape.radius + 0.1, (
                f"movers[{i}] brushes something at {p}"
            )
        gap = float(np.min(np.hypot(points[:, 0] - x, points[:, 1] - y))) - shape.radius - crowd.robot.radius
        assert gap >= 0.5, f"movers[{i}] passes {gap:.2f} m from the robot's start"
        routes.append((points, shape.radius))
    # walkers walk through one another (kinematic bodies do not collide), so their routes never meet
    for (i, (a, ra)), (j, (b, rb)) in itertools.combinations(enumerate(routes), 2):
        distance = float(np.min(np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))))
        assert distance >= ra + rb, f"movers[{i}] and movers[{j}] come {distance:.2f} m apart"
    waiting = [m for m in crowd.movers if m.start_after >= 20.0]
    pausing = [m for m in crowd.movers if any(p.duration >= 5.0 for p in m.pauses)]
    assert len(waiting) >= 3 and len(pausing) >= 3
    in_corridor = [m for m in crowd.movers if min(p[1] for p in m.path) > 7.4]
    assert len(in_corridor) >= 3


def test_rearranged_moves_removes_and_adds_furniture_while_the_robot_explores() -> None:
    rearranged = load_scenario("rearranged")
    events = rearranged.events
    assert sum(isinstance(e, MoveEvent) for e in events) >= 2
    assert sum(isinstance(e, RemoveEvent) for e in events) >= 1
    assert sum(isinstance(e, AddEvent) for e in events) >= 1
    assert all(30.0 <= e.time <= 120.0 for e in events)
    moved = [rearranged.obstacles[e.obstacle] for e in events if not isinstance(e, AddEvent)]
    assert all(_is_chair(o) or _is_desk(o) or (isinstance(o, CircleSpec) and o.height < 0.8) for o in moved)
    assert not rearranged.movers
    # applied (the robot standing at its start), every event takes, and the world after them is
    # as closed and reachable as the shipped worlds are
    sim = Simulation()
    sim.reset(rearranged)
    while sim.time < events[-1].time:
        sim.advance(Command(0.0, 0.0))
    assert len(sim.event_log) == len(events) and all(r.skipped is None for r in sim.event_log)
    assert sim.world is not None
    after = rearranged.model_copy(update={"obstacles": list(sim.world.obstacles().values()), "events": []})
    standable = _standable(after, after.robot.radius)
    _, labels = _components(standable)
    reachable = labels == labels[_cell(after.robot.start[:2])]
    assert reachable.sum() / standable.sum() >= REACHABLE_FRACTION


def test_stripes_has_the_hard_walls() -> None:
    stripes = load_scenario("stripes")
    names = {wall.texture.name for wall in stripes.walls}
    assert {"stripes_h", "stripes_v", "blank"} <= names
    assert stripes.floor.texture.name == "linoleum"


def test_calibration_target_is_ahead_of_the_robot() -> None:
    calibration = load_scenario("calibration")
    x, y, heading = calibration.robot.start
    targets = [o for o in calibration.obstacles if o.texture.name == "checker"]
    assert targets
    target = targets[0]
    assert isinstance(target, BoxSpec)
    assert target.texture.scale == pytest.approx(0.2)
    cx, cy = target.center
    distance = math.hypot(cx - x, cy - y)
    bearing = math.atan2(cy - y, cx - x) - heading
    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
    assert distance <= 3.0
    assert abs(bearing) <= math.radians(30)
    # its broad face (normal along the box's short axis) looks back at the robot
    normal_angle = target.angle + (0.0 if target.size[0] < target.size[1] else math.pi / 2)
    to_robot = math.atan2(y - cy, x - cx)
    assert abs(math.cos(normal_angle - to_robot)) >= math.cos(math.radians(30))
    assert calibration.floor.reflectivity == 0.0
