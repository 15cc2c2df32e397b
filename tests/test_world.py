"""Facts about the pymunk world: driving, collisions, edits, the truth raster, rays, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.sim.scenario import BoxSpec, CircleSpec, PolygonSpec, parse_scenario
from spinoza.sim.world import DT_DEFAULT, EditError, UnknownObstacleError, World

ROOM = [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]


def room(**extra: object) -> World:
    data: dict[str, object] = {
        "name": "room",
        "size": [6.0, 4.0],
        "robot": {"start": [1.0, 2.0, 0.0]},
        "walls": [{"points": ROOM, "thickness": 0.1}],
    }
    data.update(extra)
    return World(parse_scenario(data))


def drive(world: World, v: float, w: float, seconds: float) -> None:
    for _ in range(round(seconds / DT_DEFAULT)):
        world.step(v, w, DT_DEFAULT)


def test_driving_straight_covers_speed_times_time_after_the_ramp() -> None:
    world = room()
    drive(world, 0.5, 0.0, 4.0)
    # 0.5 s ramp at 1 m/s^2 loses 0.125 m against a constant 0.5 m/s
    assert world.robot_pose().x == pytest.approx(1.0 + 0.5 * 4.0 - 0.125, abs=0.01)
    assert world.collisions == 0


def test_commands_are_clamped_to_the_robot_limits() -> None:
    world = room()
    drive(world, 5.0, 9.0, 2.0)
    v, w = world.robot_velocity()
    assert v == pytest.approx(0.5)
    assert w == pytest.approx(1.5)


def test_driving_into_a_wall_counts_one_collision_and_stops_at_the_surface() -> None:
    world = room()
    drive(world, 0.5, 0.0, 14.0)
    # the inner face of the east wall is at x = 5.95; the robot's radius is 0.2
    assert world.robot_pose().x == pytest.approx(5.75, abs=0.005)
    assert world.collisions == 1
    assert world.collisions_static == 1


def test_turning_and_driving_in_free_space_counts_no_collision() -> None:
    world = room()
    drive(world, 0.3, 0.6, 10.0)  # a circle of radius 0.5 m around (1, 2.5)
    assert world.collisions == 0


def test_a_mover_walks_its_loop_at_its_speed() -> None:
    world = room(
        movers=[
            {
                "shape": {"type": "circle", "radius": 0.25},
                "path": [[3.0, 1.0], [5.0, 1.0]],
                "speed": 0.5,
                "loop": False,
            }
        ]
    )
    drive(world, 0.0, 0.0, 2.0)
    (mover,) = world.mover_solids()
    assert mover.center[0] == pytest.approx(4.0, abs=1e-6)
    drive(world, 0.0, 0.0, 4.0)  # 2 m out, 1 m back
    (mover,) = world.mover_solids()
    assert mover.center[0] == pytest.approx(4.0, abs=1e-6)


def test_add_move_delete_obstacle_by_id() -> None:
    world = room()
    box_id = world.add_obstacle(BoxSpec(type="box", center=(4.0, 2.0), size=(0.4, 0.4)))
    assert world.obstacles()[box_id].center == (4.0, 2.0)
    assert world.ray_distances((1.0, 2.0), np.array([0.0]), 10.0)[0] == pytest.approx(2.8)
    world.move_obstacle(box_id, (3.0, 2.0), angle=math.pi / 4)
    assert world.ray_distances((1.0, 2.0), np.array([0.0]), 10.0)[0] == pytest.approx(
        2.0 - 0.2 * math.sqrt(2)
    )
    world.delete_obstacle(box_id)
    assert box_id not in world.obstacles()
    assert world.ray_distances((1.0, 2.0), np.array([0.0]), 10.0)[0] == pytest.approx(4.95)


def test_moving_a_polygon_translates_its_vertex_mean() -> None:
    world = room()
    tri = PolygonSpec(type="polygon", points=[(3.0, 1.0), (4.0, 1.0), (3.5, 2.0)])
    poly_id = world.add_obstacle(tri)
    moved = world.move_obstacle(poly_id, (4.5, 3.0))
    assert isinstance(moved, PolygonSpec)
    assert np.asarray(moved.points).mean(axis=0) == pytest.approx([4.5, 3.0])


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        (BoxSpec(type="box", center=(7.0, 2.0), size=(0.4, 0.4)), "outside the world"),
        (CircleSpec(type="circle", center=(1.1, 2.0), radius=0.3), "overlap the robot"),
    ],
)
def test_a_refused_edit_says_why_and_changes_nothing(spec: BoxSpec | CircleSpec, message: str) -> None:
    world = room()
    before = (world.obstacles(), world.static_version)
    with pytest.raises(EditError, match=message):
        world.add_obstacle(spec)
    assert (world.obstacles(), world.static_version) == before


def test_moving_onto_the_robot_is_refused_and_the_obstacle_stays() -> None:
    world = room()
    box_id = world.add_obstacle(BoxSpec(type="box", center=(4.0, 2.0), size=(0.4, 0.4)))
    with pytest.raises(EditError, match="overlap the robot"):
        world.move_obstacle(box_id, (1.0, 2.0))
    assert world.obstacles()[box_id].center == (4.0, 2.0)


def test_unknown_obstacle_ids_raise() -> None:
    world = room()
    with pytest.raises(UnknownObstacleError, match="no obstacle with id 99"):
        world.delete_obstacle(99)
    with pytest.raises(UnknownObstacleError):
        world.move_obstacle(99, (2.0, 2.0))


def test_non_finite_edit_is_refused() -> None:
    world = room()
    box_id = world.add_obstacle(BoxSpec(type="box", center=(4.0, 2.0), size=(0.4, 0.4)))
    with pytest.raises(EditError, match="finite"):
        world.move_obstacle(box_id, (math.nan, 2.0))


def test_raster_of_a_hand_made_world() -> None:
    world = World(
        parse_scenario(
            {
                "name": "cells",
                "size": [2.0, 1.0],
                "robot": {"start": [0.3, 0.3, 0.0]},
                "obstacles": [
                    # exactly covers cells (row 1, cols 2..3) at 0.25 m: touching edges block nothing more
                    {"type": "box", "center": [0.75, 0.375], "size": [0.5, 0.25]},
                    # a disc of radius 0.1 at (1.6, 0.8) reaches into cells (3, 6) and (2, 6)
                    {"type": "circle", "center": [1.6, 0.8], "radius": 0.1},
                ],
            }
        )
    )
    expected = np.zeros((4, 8), dtype=bool)
    expected[1, 2:4] = True
    expected[3, 6] = True
    expected[2, 6] = True
    np.testing.assert_array_equal(world.raster(0.25), expected)


def test_raster_marks_a_cell_that_an_obstacle_only_partly_covers() -> None:
    world = World(
        parse_scenario(
            {
                "name": "corner",
                "size": [1.0, 1.0],
                "robot": {"start": [0.25, 0.25, 0.0]},
                "obstacles": [{"type": "polygon", "points": [[0.49, 0.49], [0.6, 0.49], [0.49, 0.6]]}],
            }
        )
    )
    blocked = world.raster(0.5)
    assert blocked.tolist() == [[True, True], [True, True]]
    assert world.raster(0.1).sum() == 4  # cells (4..5, 4..5)


def test_rays_hit_walls_and_obstacles_but_not_the_robot() -> None:
    world = room(obstacles=[{"type": "circle", "center": [3.0, 2.0], "radius": 0.5}])
    angles = np.array([0.0, math.pi, math.pi / 2, -math.pi / 2])
    np.testing.assert_allclose(
        world.ray_distances((1.0, 2.0), angles, 20.0), [1.5, 0.95, 1.95, 1.95], atol=1e-9
    )
    assert np.isinf(world.ray_distances((1.0, 2.0), np.array([0.0]), 1.0)[0])


def test_same_scenario_and_commands_give_the_same_trajectory() -> None:
    def trajectory() -> list[tuple[float, float, float]]:
        world = room(
            movers=[
                {"shape": {"type": "circle", "radius": 0.25}, "path": [[2.0, 1.0], [2.0, 3.0]], "speed": 0.6}
            ]
        )
        poses = []
        for k in range(300):
            world.step(0.5, 0.8 * math.sin(k / 20), DT_DEFAULT)
            p = world.robot_pose()
            poses.append((p.x, p.y, p.theta))
        return poses

    assert trajectory() == trajectory()


def test_a_mover_walking_into_a_standing_robot_is_not_the_robots_fault() -> None:
    world = room(
        movers=[{"shape": {"type": "circle", "radius": 0.25}, "path": [[3.0, 2.0], [1.0, 2.0]], "speed": 0.5}]
    )
    drive(world, 0.0, 0.0, 4.0)
    assert world.collisions_movers >= 1
    assert world.collisions_caused_by_robot == 0


def test_driving_into_a_standing_mover_is_the_robots_fault() -> None:
    world = room(movers=[{"shape": {"type": "circle", "radius": 0.25}, "path": [[3.0, 2.0]], "speed": 0.0}])
    drive(world, 0.5, 0.0, 5.0)
    assert world.collisions_movers == 1
    assert world.collisions_caused_by_robot == 1


def test_a_walker_shoving_a_standing_robot_into_another_is_not_the_robots_fault() -> None:
    # the first walker pushes the robot (start (1, 2), radius 0.2) west into the second, who stands:
    # the robot's body then closes in on the second at the walker's speed, its drive does not
    pusher = {"shape": {"type": "circle", "radius": 0.25}, "path": [[2.0, 2.0], [0.9, 2.0]], "speed": 0.5}
    stander = {"shape": {"type": "circle", "radius": 0.25}, "path": [[0.45, 2.0]], "speed": 0.0}
    world = room(robot={"start": [1.2, 2.0, 0.0]}, movers=[pusher, stander])
    drive(world, 0.0, 0.0, 3.0)
    assert world.collisions_movers >= 2  # (the squeezed robot's contacts may begin more than once)
    assert world.collisions_caused_by_robot == 0


def test_a_walker_shoving_a_standing_robot_into_a_wall_is_not_the_robots_fault() -> None:
    pusher = {"shape": {"type": "circle", "radius": 0.25}, "path": [[1.2, 2.0], [0.1, 2.0]], "speed": 0.5}
    world = room(robot={"start": [0.5, 2.0, 0.0]}, movers=[pusher])
    drive(world, 0.0, 0.0, 3.0)
    assert world.collisions_static == 1
    assert world.collisions_caused_by_robot == 0


def test_driving_into_a_wall_is_the_robots_fault() -> None:
    world = room()
    drive(world, 0.5, 0.0, 14.0)
    assert world.collisions_static == 1
    assert world.collisions_caused_by_robot == 1


def _walker(**fields: object) -> dict[str, object]:
    return {
        "shape": {"type": "circle", "radius": 0.25},
        "path": [[3.0, 1.0], [5.0, 1.0]],
        "speed": 0.5,
    } | fields


def _track(world: World, seconds: float) -> list[tuple[float, float, float]]:
    """(time, x, y) of the first mover after every step for ``seconds``."""
    out = []
    for _ in range(round(seconds / DT_DEFAULT)):
        world.step(0.0, 0.0, DT_DEFAULT)
        out.append((world.time, *world.mover_solids()[0].center))
    return out


def test_a_walker_with_a_start_delay_stands_at_its_first_waypoint_then_walks() -> None:
    world = room(movers=[_walker(start_after=3.0, loop=False)])
    track = _track(world, 5.0)
    standing = [(x, y) for t, x, y in track if t <= 3.0 + 1e-9]
    assert len(standing) == 60 and set(standing) == {(3.0, 1.0)}
    t, x, _ = track[-1]  # 2 s of walking at 0.5 m/s
    assert t == pytest.approx(5.0) and x == pytest.approx(4.0, abs=1e-9)


def test_a_paused_walker_stands_still_for_exactly_its_pause_at_each_arrival() -> None:
    # out 2 m (4 s), 1.5 s at the far end, back 2 m (4 s), 1 s at the start: a round of 10.5 s
    world = room(
        movers=[_walker(loop=False, pauses=[{"at": 1, "duration": 1.5}, {"at": 0, "duration": 1.0}])]
    )
    track = _track(world, 21.0)
    still = [
        t
        for (t, x, y), (_, x0, y0) in zip(track[1:], track, strict=False)
        if math.dist((x, y), (x0, y0)) < 1e-9
    ]
    # the steps that end where the one before ended: in the pauses (4, 5.5], (9.5, 10.5], (14.5, 16], (20, 21]
    spans = [(4.0, 5.5), (9.5, 10.5), (14.5, 16.0), (20.0, 21.0)]
    expected = [t for t, _, _ in track[1:] if any(a + 1e-9 < t <= b + 1e-9 for a, b in spans)]
    assert still == pytest.approx(expected)
    by_time = {round(t, 3): (x, y) for t, x, y in track}
    assert by_time[5.0] == pytest.approx((5.0, 1.0)) and by_time[7.5] == pytest.approx((4.0, 1.0))
    assert by_time[10.0] == pytest.approx((3.0, 1.0)) and by_time[12.5] == pytest.approx((4.0, 1.0))


def test_a_paused_walker_on_a_loop_pauses_where_it_is_told() -> None:
    # a square loop of 4 m at 1 m/s with 2 s at its second corner: a round of 6 s
    square = [[2.0, 1.0], [3.0, 1.0], [3.0, 2.0], [2.0, 2.0]]
    world = room(movers=[_walker(path=square, speed=1.0, pauses=[{"at": 1, "duration": 2.0}])])
    by_time = {round(t, 3): (x, y) for t, x, y in _track(world, 12.0)}
    for t in (1.0, 2.0, 3.0, 7.0, 9.0):
        assert by_time[t] == pytest.approx((3.0, 1.0)), t
    assert by_time[4.0] == pytest.approx((3.0, 2.0)) and by_time[6.0] == pytest.approx((2.0, 1.0))


def test_a_walker_without_a_schedule_walks_speed_times_time_along_its_route() -> None:
    world = room(movers=[_walker(loop=False)])
    for t, x, y in _track(world, 9.0):
        s = (0.5 * t) % 4.0  # 2 m out and 2 m back
        assert (x, y) == pytest.approx((3.0 + min(s, 4.0 - s), 1.0), abs=1e-9)


def test_every_applied_edit_is_logged_with_its_time_and_id() -> None:
    world = room(obstacles=[{"type": "circle", "center": [4.0, 3.0], "radius": 0.2}])
    (first,) = world.scenario_obstacle_ids
    drive(world, 0.0, 0.0, 1.0)
    added = world.add_obstacle(BoxSpec(type="box", center=(4.0, 1.0), size=(0.4, 0.4)))
    world.move_obstacle(first, (5.0, 3.0))
    with pytest.raises(EditError):
        world.move_obstacle(first, (1.0, 2.0))  # onto the robot: refused, not logged
    world.delete_obstacle(added)
    assert [(e.action, e.obstacle_id) for e in world.edits] == [
        ("add", added),
        ("move", first),
        ("remove", added),
    ]
    assert all(e.time == pytest.approx(1.0) for e in world.edits)


# -- tables: one obstacle, five solids, a footprint the robot cannot pass under ---------------------

TABLE = {"type": "table", "center": [3.0, 2.0], "size": [1.2, 0.7], "height": 0.72, "texture": "wood"}


def test_a_table_is_four_legs_and_a_raised_top_of_one_obstacle() -> None:
    world = room(obstacles=[TABLE])
    (table_id,) = world.scenario_obstacle_ids
    solids = [s for s in world.snapshot().static_solids if s.kind == "obstacle"]
    assert len(solids) == 5 and {s.key for s in solids} == {table_id}
    *legs, top = solids
    for leg in legs:
        assert (leg.base, leg.height) == (0.0, pytest.approx(0.68))
        assert leg.outline is not None
        side = leg.outline.max(axis=0) - leg.outline.min(axis=0)
        np.testing.assert_allclose(side, [0.05, 0.05], atol=1e-12)
    # the legs stand in the top's corners, flush with its edges
    corners = sorted(tuple(np.round(leg.outline.mean(axis=0), 9)) for leg in legs if leg.outline is not None)
    assert corners == [(2.425, 1.675), (2.425, 2.325), (3.575, 1.675), (3.575, 2.325)]
    assert (top.base, top.height) == (pytest.approx(0.68), 0.72)
    assert top.outline is not None
    np.testing.assert_allclose(top.outline.min(axis=0), [2.4, 1.65])
    np.testing.assert_allclose(top.outline.max(axis=0), [3.6, 2.35])
    assert all(s.texture.name == "wood" for s in solids)


def test_a_tables_truth_raster_rays_and_clearance_are_its_footprint_as_a_box() -> None:
    table = room(obstacles=[TABLE | {"angle": 0.4}])
    box = room(obstacles=[{"type": "box", "center": [3.0, 2.0], "size": [1.2, 0.7], "angle": 0.4}])
    np.testing.assert_array_equal(table.raster(0.05), box.raster(0.05))
    angles = np.linspace(-0.5, 0.5, 41)
    np.testing.assert_array_equal(
        table.ray_distances((1.0, 2.0), angles, 10.0), box.ray_distances((1.0, 2.0), angles, 10.0)
    )
    # under the top, between the legs, is inside the obstacle
    assert table.clearance((3.0, 2.0)) == box.clearance((3.0, 2.0)) < 0.0  # pymunk: negative inside


def test_the_robot_cannot_drive_under_a_table() -> None:
    world = room(obstacles=[TABLE])
    drive(world, 0.5, 0.0, 8.0)
    # the top's near edge is at x = 2.4; the robot's radius is 0.2
    assert world.robot_pose().x == pytest.approx(2.2, abs=0.005)
    assert world.collisions_static == 1


def test_a_table_moves_turns_and_is_deleted_whole() -> None:
    world = room(obstacles=[TABLE])
    (table_id,) = world.scenario_obstacle_ids
    world.move_obstacle(table_id, (4.0, 2.5), angle=math.pi / 2)
    solids = [s for s in world.snapshot().static_solids if s.kind == "obstacle"]
    assert len(solids) == 5 and {s.key for s in solids} == {table_id}
    top = solids[-1].outline
    assert top is not None
    np.testing.assert_allclose(top.min(axis=0), [3.65, 1.9], atol=1e-12)  # turned: 0.7 along x
    np.testing.assert_allclose(top.max(axis=0), [4.35, 3.1], atol=1e-12)
    world.delete_obstacle(table_id)
    assert not [s for s in world.snapshot().static_solids if s.kind == "obstacle"]
    assert world.ray_distances((1.0, 2.0), np.array([0.0]), 10.0)[0] == pytest.approx(4.95)
