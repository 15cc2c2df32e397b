"""The scenario format (spinoza.sim.scenario, DESIGN 4): defaults, and one refusal per kind of bad input.

Every refusal is a :class:`ScenarioError` whose message names the source, the field path (as
``walls[0].points``) and the reason.
"""

from __future__ import annotations

import json
import math
import os
import re
import warnings
from pathlib import Path
from typing import Any, get_args

import numpy as np
import pytest

from spinoza import geometry
from spinoza.sim import textures
from spinoza.sim.scenario import (
    MAX_EVENTS,
    MAX_GRID_CELLS,
    MAX_OBSTACLES,
    MAX_SCENARIO_DEPTH,
    SCENARIO_DIR,
    AddEvent,
    BoxSpec,
    MoveEvent,
    ScenarioError,
    TableSpec,
    TextureName,
    TextureSpec,
    load_scenario,
    moved_obstacle,
    obstacle_center,
    obstacle_polygon,
    overlaps_disc,
    parse_scenario,
    shipped_scenarios,
)


def world(**fields: Any) -> dict[str, Any]:
    """A minimal valid scenario (10 m x 8 m, robot at the default (1, 1)) with ``fields`` added."""
    return {"name": "t", "size": [10.0, 8.0]} | fields


def refused(data: Any) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "bad.json")
    return str(info.value)


def circle(x: float, y: float, radius: float = 0.3) -> dict[str, Any]:
    return {"type": "circle", "center": [x, y], "radius": radius}


# -- happy paths -----------------------------------------------------------------------------------


def test_minimal_scenario_gets_the_design_defaults() -> None:
    s = parse_scenario({"name": "t", "size": [10, 8]})
    assert s.size == (10.0, 8.0)
    assert s.robot.radius == 0.2
    assert s.grid_resolution == 0.05
    assert s.floor.texture == TextureSpec(name="linoleum") and s.floor.reflectivity == 0.3
    assert s.rig.baseline == 0.10 and s.rig.camera_height == 0.80
    assert s.rig.hfov_deg == 80.0 and s.rig.image_size == (128, 120)
    assert s.walls == [] and s.obstacles == [] and s.movers == []


def test_texture_as_a_string_equals_the_object_form() -> None:
    wall = {"points": [[0, 5], [10, 5]]}
    by_name = parse_scenario(world(walls=[wall | {"texture": "brick"}]))
    by_object = parse_scenario(world(walls=[wall | {"texture": {"name": "brick"}}]))
    assert by_name == by_object
    assert by_name.walls[0].texture == TextureSpec(name="brick", scale=None, contrast=1.0, brightness=None)


def test_lab_by_name_and_by_path_are_the_same_scenario() -> None:
    assert "lab" in shipped_scenarios()
    assert load_scenario("lab") == load_scenario(SCENARIO_DIR / "lab.json")
    assert load_scenario("lab") == load_scenario(str(SCENARIO_DIR / "lab.json"))


def test_texture_literal_names_the_same_textures_as_the_atlas() -> None:
    assert set(get_args(TextureName)) == set(textures.TEXTURE_NAMES)
    assert len(get_args(TextureName)) == len(textures.TEXTURE_NAMES)


# -- one refusal per kind --------------------------------------------------------------------------


@pytest.mark.parametrize("field", ["name", "size"])
def test_missing_required_field(field: str) -> None:
    data = world()
    del data[field]
    assert refused(data) == f"bad.json: {field}: Field required"


def test_mistyped_size() -> None:
    assert refused(world(size="big")) == "bad.json: size: Input should be a valid tuple (got 'big')"


def test_mistyped_wall_points() -> None:
    message = refused(world(walls=[{"points": 3}]))
    assert message == "bad.json: walls[0].points: Input should be a valid list (got 3)"


def test_negative_size() -> None:
    assert refused(world(size=[-1, 8])) == "bad.json: size[0]: Input should be greater than 0 (got -1)"


def test_zero_size() -> None:
    assert refused(world(size=[10, 0])) == "bad.json: size[1]: Input should be greater than 0 (got 0)"


def test_nan_coordinate() -> None:
    message = refused(world(obstacles=[circle(math.nan, 2.0)]))
    assert message == "bad.json: obstacles[0].center[0]: Input should be a finite number (got nan)"


def test_infinite_coordinate() -> None:
    message = refused(world(walls=[{"points": [[0, 0], [math.inf, 0]]}]))
    assert message == "bad.json: walls[0].points[1][0]: Input should be a finite number (got inf)"


def test_unknown_texture_names_the_bad_value_and_the_known_ones() -> None:
    message = refused(world(walls=[{"points": [[0, 5], [10, 5]], "texture": "marble"}]))
    assert message.startswith("bad.json: walls[0].texture.name: Input should be ")
    assert "(got 'marble')" in message
    assert all(f"'{name}'" in message for name in textures.TEXTURE_NAMES)


@pytest.mark.parametrize(
    ("fields", "path"),
    [
        ({"wals": []}, "wals"),
        ({"robot": {"strat": [1, 1, 0]}}, "robot.strat"),
        (
            {"obstacles": [{"type": "box", "center": [5, 5], "size": [1, 1], "hieght": 1}]},
            "obstacles[0].hieght",
        ),
        ({"floor": {"texture": {"name": "wood", "scael": 1}}}, "floor.texture.scael"),
        (
            {"movers": [{"shape": {"type": "circle", "radius": 0.2, "colour": 1}, "path": [[3, 3]]}]},
            "movers[0].shape.colour",
        ),
    ],
    ids=["top", "robot", "obstacle", "texture", "mover-shape"],
)
def test_unknown_key_anywhere(fields: dict[str, Any], path: str) -> None:
    assert refused(world(**fields)) == f"bad.json: {path}: Extra inputs are not permitted"


@pytest.mark.parametrize(
    ("obstacle", "kind"),
    [
        ({"type": "box", "center": [5.25, 5.0], "size": [0.2, 0.2]}, "box"),
        (circle(5.3, 5.0, 0.15), "circle"),
        ({"type": "polygon", "points": [[4, 4], [6, 4], [5, 6]]}, "polygon"),
        # between a table's legs, under its top: the robot is taller than a table
        ({"type": "table", "center": [5.0, 5.0], "size": [1.2, 0.7]}, "table"),
    ],
)
def test_start_inside_an_obstacle(obstacle: dict[str, Any], kind: str) -> None:
    message = refused(world(robot={"start": [5, 5, 0]}, obstacles=[circle(8, 6), obstacle]))
    assert message == f"bad.json: robot.start: the robot at (5.0, 5.0) overlaps obstacles[1] ({kind})"


def test_start_inside_a_wall() -> None:
    walls = [{"points": [[0, 7], [10, 7]]}, {"points": [[0, 5.2], [10, 5.2]], "thickness": 0.1}]
    message = refused(world(robot={"start": [5, 5, 0]}, walls=walls))
    assert message == "bad.json: robot.start: the robot at (5.0, 5.0) overlaps walls[1]"


@pytest.mark.parametrize(
    ("thickness", "gap", "overlaps"),
    [(1.0, -1e-6, True), (1.0, 1e-6, False), (0.05, -1e-6, True), (0.05, 1e-6, False)],
)
def test_start_against_a_diagonal_walls_cap_corner(thickness: float, gap: float, overlaps: bool) -> None:
    # a 45-degree wall's square cap puts a corner thickness / sqrt(2) straight below its first point,
    # as far from the points' bounding box as a wall reaches: the robot just above or below that corner
    corner_y = 3.0 - thickness / math.sqrt(2)
    (rect,) = geometry.wall_rectangles([(3, 3), (5, 5)], thickness)
    assert rect[:, 1].min() == pytest.approx(corner_y)
    data = world(
        robot={"start": [3.0, corner_y - 0.2 - gap, 0]},
        walls=[{"points": [[3, 3], [5, 5]], "thickness": thickness}],
    )
    if overlaps:
        assert "overlaps walls[0]" in refused(data)
    else:
        parse_scenario(data)


@pytest.mark.parametrize("start", [[0.1, 5, 0], [20, 5, 0], [5, 7.9, 0]])
def test_start_outside_the_world(start: list[float]) -> None:
    x, y = float(start[0]), float(start[1])
    assert refused(world(robot={"start": start})) == (
        f"bad.json: robot.start: ({x}, {y}) with radius 0.2 m is outside the world [0, 10.0] x [0, 8.0]"
    )


def test_world_side_too_large() -> None:
    message = refused(world(size=[300, 8]))
    assert message == "bad.json: size[0]: Input should be less than or equal to 250 (got 300)"


def test_world_with_too_many_grid_cells() -> None:
    message = refused(world(size=[250, 250], grid_resolution=0.01))
    assert message == (
        "bad.json: size: the world needs 625000000 grid cells at 0.01 m, "
        f"more than the limit of {MAX_GRID_CELLS}"
    )


def test_a_coordinate_beyond_the_bound_is_refused_before_any_geometry() -> None:
    # 1e300 squared overflows: the polygon's area and crossing tests must never see it
    huge = {"type": "polygon", "points": [[4, 4], [1e300, 4], [5, 6]]}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        message = refused(world(obstacles=[huge]))
    assert message == (
        "bad.json: obstacles[0].points[1][0]: Input should be less than or equal to 10000 (got 1e+300)"
    )


def test_self_crossing_polygon() -> None:
    bowtie = {"type": "polygon", "points": [[4, 4], [6, 6], [6, 4], [4, 6]]}
    message = refused(world(obstacles=[bowtie]))
    assert message == "bad.json: obstacles[0].points: the polygon crosses itself or has no area"


@pytest.mark.parametrize(
    ("obstacle", "message"),
    [
        (
            {"type": "box", "center": [5, 5], "size": [60, 1]},
            "size[0]: Input should be less than or equal to 50",
        ),
        (circle(5, 5, 30), "radius: Input should be less than or equal to 25"),
        (
            {"type": "polygon", "points": [[0, 0], [60, 0], [0, 1]]},
            "points: the polygon is wider than 50.0 m",
        ),
        (
            {"type": "table", "center": [5, 5], "size": [1, 60]},
            "size[1]: Input should be less than or equal to 50",
        ),
    ],
    ids=["box", "circle", "polygon", "table"],
)
def test_too_large_obstacle(obstacle: dict[str, Any], message: str) -> None:
    assert refused(world(obstacles=[obstacle])).startswith(f"bad.json: obstacles[0].{message}")


def table(**fields: Any) -> dict[str, Any]:
    return {"type": "table", "center": [5.0, 5.0], "size": [1.2, 0.7]} | fields


def test_a_table_gets_its_defaults() -> None:
    (spec,) = parse_scenario(world(obstacles=[table()])).obstacles
    assert isinstance(spec, TableSpec)
    assert (spec.height, spec.top_thickness, spec.leg_size, spec.angle) == (0.72, 0.04, 0.05, 0.0)
    assert spec.texture == TextureSpec(name="plaster")


def test_a_table_outline_is_its_tops_footprint_and_it_moves_and_turns_as_a_box() -> None:
    spec = parse_scenario(world(obstacles=[table(angle=0.3)])).obstacles[0]
    assert isinstance(spec, TableSpec)
    np.testing.assert_array_equal(obstacle_polygon(spec), geometry.box_corners((5.0, 5.0), (1.2, 0.7), 0.3))
    moved = moved_obstacle(spec, (6.0, 4.0), 1.0)
    assert isinstance(moved, TableSpec)
    assert (moved.center, moved.angle, moved.size, moved.height) == ((6.0, 4.0), 1.0, (1.2, 0.7), 0.72)
    assert obstacle_center(moved) == (6.0, 4.0)
    assert overlaps_disc(spec, (5.0, 5.0), 0.2)  # under the top, between the legs
    assert not overlaps_disc(spec, (5.0, 5.8), 0.2)


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        (
            {"top_thickness": 0.72},
            "top_thickness: 0.72 m leaves no legs under a top 0.72 m high (it must be less than height)",
        ),
        (
            {"height": 0.3, "top_thickness": 0.5},
            "top_thickness: 0.5 m leaves no legs under a top 0.3 m high (it must be less than height)",
        ),
        (
            {"leg_size": 0.35},
            "leg_size: legs of 0.35 m at the corners of a 1.2 x 0.7 m top would meet (it must be less "
            "than half the top's smaller side)",
        ),
        ({"leg_size": 0.0}, "leg_size: Input should be greater than 0"),
        ({"top_thickness": -0.01}, "top_thickness: Input should be greater than 0"),
        ({"height": 11.0}, "height: Input should be less than or equal to 10"),
    ],
    ids=["thick-as-high", "thicker", "legs-meet", "no-legs", "negative-top", "too-high"],
)
def test_a_bad_table_is_refused_naming_the_field(fields: dict[str, Any], message: str) -> None:
    got = refused(world(obstacles=[circle(8, 6), table(**fields)]))
    assert got.startswith("bad.json: obstacles[1]") and message in got


def test_a_table_comes_in_an_add_event_and_turns_in_a_move_event() -> None:
    s = parse_scenario(
        world(
            obstacles=[table()],
            events=[
                move(5, 0, [6, 3]) | {"angle": 0.5},
                {"time": 9, "action": "add", "obstacle": table(center=[3.0, 6.0], height=0.9)},
            ],
        )
    )
    moved, added = s.events
    assert isinstance(moved, MoveEvent) and moved.angle == 0.5
    assert isinstance(added, AddEvent) and isinstance(added.obstacle, TableSpec)
    assert added.obstacle.height == 0.9


def test_a_table_added_at_time_zero_over_the_start_is_refused() -> None:
    add = {"time": 0, "action": "add", "obstacle": table(center=[1.2, 1.2])}
    message = refused(world(events=[add]))
    assert (
        message
        == "bad.json: events[0]: at time 0 the obstacle would overlap the robot at its start (1.0, 1.0)"
    )


def test_too_many_obstacles() -> None:
    message = refused(world(obstacles=[circle(8, 6, 0.1)] * (MAX_OBSTACLES + 1)))
    assert message == (
        f"bad.json: obstacles: List should have at most {MAX_OBSTACLES} items after validation, "
        f"not {MAX_OBSTACLES + 1}"
    )


def test_mover_waypoint_outside_the_world() -> None:
    mover = {"shape": {"type": "circle", "radius": 0.25}, "path": [[3, 3], [11, 3]]}
    message = refused(world(movers=[mover]))
    assert message == "bad.json: movers[0].path: waypoint (11.0, 3.0) is outside the world"


def test_obstacle_centre_outside_the_world() -> None:
    message = refused(world(obstacles=[circle(5, 5), circle(10.5, 3)]))
    assert message == "bad.json: obstacles[1]: its centre (10.5, 3.0) is outside the world"


# -- timed events and mover pauses --------------------------------------------------------------------

FURNISHED = {"obstacles": [circle(5, 5), {"type": "box", "center": [3, 3], "size": [1, 1]}]}


def move(time: float, obstacle: int, center: list[float]) -> dict[str, Any]:
    return {"time": time, "action": "move", "obstacle": obstacle, "center": center}


def remove(time: float, obstacle: int) -> dict[str, Any]:
    return {"time": time, "action": "remove", "obstacle": obstacle}


def test_events_of_each_kind_are_read_in_their_order() -> None:
    box = {"type": "box", "center": [7, 2], "size": [0.5, 0.5], "height": 0.9}
    s = parse_scenario(
        world(
            **FURNISHED,
            events=[
                move(0, 1, [3, 5]) | {"angle": 0.5},
                remove(40, 0),
                {"time": 40, "action": "add", "obstacle": box},
            ],
        )
    )
    assert [(e.action, e.time) for e in s.events] == [("move", 0.0), ("remove", 40.0), ("add", 40.0)]
    moved, _, added = s.events
    assert isinstance(moved, MoveEvent) and moved.center == (3.0, 5.0) and moved.angle == 0.5
    assert (
        isinstance(added, AddEvent) and isinstance(added.obstacle, BoxSpec) and added.obstacle.height == 0.9
    )
    assert parse_scenario(world()).events == []


@pytest.mark.parametrize(
    ("events", "message"),
    [
        ([move(-1, 0, [2, 2])], "events[0].time: Input should be greater than or equal to 0 (got -1)"),
        ([remove(5, 0), remove(math.inf, 1)], "events[1].time: Input should be a finite number (got inf)"),
        (
            [remove(30, 0), remove(20, 1)],
            "events[1].time: 20 s is before events[0]'s 30 s (list the events in time order)",
        ),
        ([move(1, 2, [2, 2])], "events[0].obstacle: no obstacles[2] (the scenario has 2 obstacles: 0 to 1)"),
        ([remove(1, -1)], "events[0].obstacle: Input should be greater than or equal to 0 (got -1)"),
        ([move(1, 0, [2, 2]), move(2, 1, [10.5, 2])], "events[1].center: (10.5, 2.0) is outside the world"),
        (
            [remove(1, 1), move(2, 0, [2, 2]), move(3, 1, [2, 2])],
            "events[2].obstacle: obstacles[1] was removed by events[0]",
        ),
        ([remove(1, 1), remove(2, 1)], "events[1].obstacle: obstacles[1] was removed by events[0]"),
        (
            [{"time": 1, "action": "add", "obstacle": circle(5, 9)}],
            "events[0].obstacle: its centre (5.0, 9.0) is outside the world",
        ),
        (
            [{"time": 1, "action": "add", "obstacle": circle(5, 5, -0.3)}],
            "events[0].obstacle.radius: Input should be greater than 0 (got -0.3)",
        ),
        ([move(1, 0, [2, 2]) | {"colour": 1}], "events[0].colour: Extra inputs are not permitted"),
        (
            [remove(1, 0) | {"action": "teleport"}],
            "events[0].action: Input tag 'teleport' found using 'action'",
        ),
        ([{"time": 1, "action": "move", "obstacle": 0}], "events[0].center: Field required"),
    ],
    ids=[
        "negative-time",
        "infinite-time",
        "out-of-order",
        "index-out-of-range",
        "negative-index",
        "centre-outside",
        "moved-after-removal",
        "removed-twice",
        "added-outside",
        "bad-added-obstacle",
        "unknown-key",
        "unknown-action",
        "move-without-centre",
    ],
)
def test_a_bad_event_is_refused_naming_it(events: list[dict[str, Any]], message: str) -> None:
    assert refused(world(**FURNISHED, events=events)).startswith(f"bad.json: {message}")


def test_an_event_at_time_zero_onto_the_robots_start_is_refused() -> None:
    # the robot starts at (1, 1); at a later time it may be anywhere, and the simulation skips such an event
    assert refused(world(**FURNISHED, events=[move(0, 0, [1.2, 1.0])])) == (
        "bad.json: events[0]: at time 0 the obstacle would overlap the robot at its start (1.0, 1.0)"
    )
    add = {"time": 0, "action": "add", "obstacle": {"type": "box", "center": [1, 1.5], "size": [0.5, 0.8]}}
    assert refused(world(events=[add])).startswith(
        "bad.json: events[0]: at time 0 the obstacle would overlap"
    )
    assert parse_scenario(world(**FURNISHED, events=[move(0.5, 0, [1.2, 1.0])])).events[0].time == 0.5


def test_an_event_in_a_world_without_obstacles_says_so() -> None:
    assert refused(world(events=[remove(1, 0)])) == (
        "bad.json: events[0].obstacle: no obstacles[0] (the scenario has no obstacles)"
    )


def test_too_many_events() -> None:
    message = refused(world(**FURNISHED, events=[move(1, 0, [2, 2])] * (MAX_EVENTS + 1)))
    assert message.startswith(f"bad.json: events: List should have at most {MAX_EVENTS} items")


def test_adds_beyond_the_obstacle_limit_are_refused() -> None:
    full = [circle(8, 6, 0.1)] * MAX_OBSTACLES
    message = refused(world(obstacles=full, events=[{"time": 1, "action": "add", "obstacle": circle(2, 6)}]))
    assert (
        message == f"bad.json: events[0].obstacle: the world would hold more than {MAX_OBSTACLES} obstacles"
    )


WALKER = {"shape": {"type": "circle", "radius": 0.25}, "path": [[3, 3], [5, 3], [5, 5]]}


def test_mover_pauses_and_start_delay_are_read() -> None:
    s = parse_scenario(world(movers=[WALKER | {"start_after": 20, "pauses": [{"at": 2, "duration": 4.5}]}]))
    (mover,) = s.movers
    assert mover.start_after == 20.0 and mover.pauses[0].at == 2 and mover.pauses[0].duration == 4.5
    assert mover.scheduled
    assert not parse_scenario(world(movers=[WALKER])).movers[0].scheduled


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"start_after": -1}, "movers[0].start_after: Input should be greater than or equal to 0 (got -1)"),
        ({"start_after": math.nan}, "movers[0].start_after: Input should be a finite number"),
        (
            {"pauses": [{"at": 3, "duration": 1}]},
            "movers[0].pauses[0].at: the path has 3 waypoints (0 to 2), not 3",
        ),
        (
            {"pauses": [{"at": 1, "duration": 1}, {"at": 1, "duration": 2}]},
            "movers[0].pauses[1].at: waypoint 1 already has a pause",
        ),
        (
            {"pauses": [{"at": 1, "duration": 0}]},
            "movers[0].pauses[0].duration: Input should be greater than 0",
        ),
        ({"pauses": [{"at": 1}]}, "movers[0].pauses[0].duration: Field required"),
    ],
    ids=[
        "negative-delay",
        "nan-delay",
        "waypoint-out-of-range",
        "two-pauses-at-one",
        "zero-pause",
        "no-duration",
    ],
)
def test_a_bad_mover_schedule_is_refused_naming_it(fields: dict[str, Any], message: str) -> None:
    assert refused(world(movers=[WALKER | fields])).startswith(f"bad.json: {message}")


# -- files and names -------------------------------------------------------------------------------


def test_unreadable_file(tmp_path: Path) -> None:
    folder = tmp_path / "folder.json"
    folder.mkdir()
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(folder))}: cannot read: Is a directory$"):
        load_scenario(folder)
    missing = tmp_path / "missing.json"
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(missing))}: cannot read: No such file"):
        load_scenario(missing)


def test_file_that_is_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin.json"
    path.write_bytes(b'{"name": "caf\xe9", "size": [3, 3]}')
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: not UTF-8 text"):
        load_scenario(path)


def test_invalid_json_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text('{\n  "name": "t",\n  "size": [1, 2,]\n}\n', encoding="utf-8")
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: not valid JSON: .* at line 3$"):
        load_scenario(path)


def test_bad_field_in_a_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "typo.json"
    path.write_text(json.dumps(world(sise=[1, 2])), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"{path}: sise: Extra inputs are not permitted"


def test_unknown_scenario_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("no_such_world")
    names = ", ".join(shipped_scenarios())
    assert str(info.value) == (
        f"no_such_world: no such scenario (shipped: {names}); name a file by its path: ./no_such_world"
    )
    assert "lab" in names


def test_a_bare_name_is_the_shipped_scenario_whatever_the_working_directory_holds(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "lab").mkdir()  # a folder and a file named as shipped scenarios
    (tmp_path / "maze").write_text('{"name": "impostor", "size": [5.0, 5.0]}')
    assert load_scenario("lab").name == "lab"
    assert load_scenario("maze").name == "maze"
    assert load_scenario("./maze").name == "impostor"  # a path is a file


def test_a_device_a_fifo_and_a_deep_file_are_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "world.json"
    os.mkfifo(fifo)  # reading it would wait for a writer for ever
    for path in (Path("/dev/zero"), fifo):
        with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: not a regular file$"):
            load_scenario(path)
    deep = tmp_path / "deep.json"
    deep.write_text('{"name": "deep", "size": [5, 5], "walls": ' + "[" * 20 + "]" * 20 + "}")
    with pytest.raises(ScenarioError, match=f"nested deeper than {MAX_SCENARIO_DEPTH} levels"):
        load_scenario(deep)
