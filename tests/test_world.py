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
