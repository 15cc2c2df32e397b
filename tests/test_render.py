"""Facts about the rendered rig: geometry against pymunk, projection of marked points, textures, seeds."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from spinoza.geometry import box_corners
from spinoza.sim.render import Renderer, Rig, RigConfig, RigFrame, make_rig
from spinoza.sim.scenario import TextureSpec, parse_scenario
from spinoza.sim.world import Solid, World, WorldSnapshot

RIG = make_rig(RigConfig())


def box_room(
    texture: object, extra: list[dict[str, object]] | None = None, start: tuple = (1.0, 2.0, 0.0)
) -> World:
    """A 6 x 4 m room; the robot looks east at the east wall (inner face x = 5.9) unless told otherwise."""
    return World(
        parse_scenario(
            {
                "name": "probe",
                "size": [6.0, 4.0],
                "robot": {"start": list(start)},
                "floor": {"texture": "linoleum", "reflectivity": 0.0},
                "walls": [
                    {"points": [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], "thickness": 0.2, "texture": texture}
                ],
                "obstacles": extra or [],
            }
        )
    )


def render(world: World, rng: np.random.Generator | None = None) -> RigFrame:
    return Renderer(RIG).render(world.snapshot(), rng)


def test_images_depth_and_disparity_have_the_stereo_stage_shapes() -> None:
    frame = render(box_room("noise"), np.random.default_rng(1))
    for name in ("ref", "left", "top"):
        assert frame.images[name].shape == (120, 128)
        assert frame.images[name].dtype == np.uint8
        assert frame.depth[name].shape == (120, 128)
    assert frame.disparity.dtype == np.float32
    finite = np.isfinite(frame.depth["ref"])
    np.testing.assert_allclose(
        frame.disparity[finite], RIG.focal * 0.10 / frame.depth["ref"][finite], rtol=1e-6
    )


def test_a_level_rigs_cameras_render_in_one_call_as_they_do_one_by_one() -> None:
    world = box_room(
        "noise", [{"type": "box", "center": [3.0, 2.3], "size": [0.4, 0.6], "angle": 0.5, "texture": "wood"}]
    )
    together = Renderer(RIG)
    assert [[cam.name for cam in group] for group in together._groups] == [["ref", "left", "top"]]
    alone = Renderer(RIG)
    alone._groups = [[cam] for cam in RIG.cameras]
    a = together.render(world.snapshot(), np.random.default_rng(3))
    b = alone.render(world.snapshot(), np.random.default_rng(3))
    for name in ("ref", "left", "top"):
        np.testing.assert_array_equal(a.images[name], b.images[name])
        np.testing.assert_array_equal(a.depth[name], b.depth[name])
    # the edges the supersampling found are each camera's own: the images differ between cameras
    assert not np.array_equal(a.images["ref"], a.images["left"])


def test_true_depth_on_the_central_rows_equals_pymunk_ray_distance() -> None:
    world = box_room(
        "plaster",
        [
            {"type": "circle", "center": [3.0, 2.5], "radius": 0.3, "height": 2.5},
            {"type": "box", "center": [4.0, 1.2], "size": [0.5, 0.8], "angle": 0.4, "height": 2.0},
        ],
        start=(1.0, 2.0, 0.1),
    )
    frame = render(world)
    cam = RIG.camera("ref")
    pose = world.robot_pose()
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    px, py, _ = cam.position
    origin = (pose.x + c * px - s * py, pose.y + s * px + c * py)
    xn = (np.arange(cam.width) - cam.cx) / cam.fx
    azimuth = pose.theta - np.arctan(xn)  # image x grows to the right, headings grow to the left
    ray = world.ray_distances(origin, azimuth, 20.0)
    for row in (59, 60):  # the two rows either side of the horizon (cy = 59.5)
        horizontal = frame.depth["ref"][row] * np.sqrt(1.0 + xn**2)
        np.testing.assert_allclose(horizontal, ray, atol=1e-3)


def checker_corners(world: World) -> np.ndarray:
    """World points (m) of the inner checker corners on the target built by :func:`target_world`."""
    # The target's face at x = 3.0 runs from y = 2.8 down to 1.2 along its outline, starting at arc
    # length 1.64 m: u = 4.44 - y; squares are 0.2 m, so corners sit at u = 0.2 k and z = 0.2 j.
    ys = [2.24, 2.04, 1.84, 1.64]
    zs = [0.6, 1.0, 1.2]
    return np.array([[3.0, y, z] for y in ys for z in zs])


def target_world() -> World:
    return box_room(
        "blank",
        [
            {
                "type": "box",
                "center": [3.01, 2.0],
                "size": [0.02, 1.6],
                "height": 1.6,
                "texture": {"name": "checker", "scale": 0.4},
            }
        ],
    )


def test_a_marked_point_appears_at_the_predicted_pixel_and_disparity_in_all_three_cameras() -> None:
    world = target_world()
    frame = render(world)
    pose = world.robot_pose()
    corners_robot = checker_corners(world) - np.array([pose.x, pose.y, 0.0])  # heading 0
    found = {}
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-4)
    for name in ("ref", "left", "top"):
        predicted = RIG.camera(name).project(corners_robot)
        start = (predicted + 0.6).astype(np.float32).reshape(-1, 1, 2)  # a wrong start, to be refined
        refined = cv2.cornerSubPix(frame.images[name], start, (3, 3), (-1, -1), criteria).reshape(-1, 2)
        np.testing.assert_allclose(refined, predicted, atol=0.25)
        found[name] = refined
    expected_disparity = RIG.focal * 0.10 / corners_robot[:, 0]  # Z = the forward distance
    np.testing.assert_allclose(found["left"][:, 0] - found["ref"][:, 0], expected_disparity, atol=0.25)
    np.testing.assert_allclose(found["top"][:, 1] - found["ref"][:, 1], expected_disparity, atol=0.25)
    np.testing.assert_allclose(found["left"][:, 1], found["ref"][:, 1], atol=0.1)  # rows are epipolar lines
    np.testing.assert_allclose(found["top"][:, 0], found["ref"][:, 0], atol=0.1)


def wall_region(frame: RigFrame, distance: float) -> np.ndarray:
    """Pixels of the reference image that see the east wall, eroded away from its edges."""
    on_wall = np.abs(frame.depth["ref"] - distance) < 1e-3
    return cv2.erode(on_wall.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)


def test_a_blank_wall_renders_uniform_up_to_the_camera_noise() -> None:
    world = box_room("blank", start=(3.5, 2.0, 0.0))
    clean = render(world)
    region = wall_region(clean, 5.9 - 3.5)
    assert region.sum() > 2000
    values = clean.images["ref"][region].astype(int)
    assert values.max() - values.min() <= 1
    noisy = render(world, np.random.default_rng(3)).images["ref"][region]
    assert np.std(noisy) < 1.5 * RIG.cameras[0].noise_sigma + 0.5


def test_stripes_h_have_no_horizontal_gradient() -> None:
    world = box_room("stripes_h", start=(3.5, 2.0, 0.0))
    frame = render(world)
    region = wall_region(frame, 5.9 - 3.5)
    image = frame.images["ref"].astype(float)
    dx = np.abs(np.diff(image, axis=1))[region[:, 1:] & region[:, :-1]]
    dy = np.abs(np.diff(image, axis=0))[region[1:, :] & region[:-1, :]]
    assert dy.mean() > 5.0  # the stripes are there, vertically
    assert dx.max() <= 1.0  # and nothing changes along a row but rounding


def test_a_low_box_in_front_of_a_tall_wall_shows_both() -> None:
    # a 0.4 m box 1 m ahead hides the lower wall; the wall is seen above the box
    world = box_room("noise", [{"type": "box", "center": [2.2, 2.0], "size": [0.4, 1.0], "height": 0.4}])
    depth = render(world).depth["ref"]
    column = depth[:, 64]
    assert np.any(np.abs(column - 1.0) < 1e-6)  # the box's front face at x = 2.0
    assert np.any(np.abs(column - 4.9) < 1e-6)  # the wall at x = 5.9
    assert np.any(np.abs(column - 1.0) < 1e-6) and np.argmax(np.abs(column - 4.9) < 1e-6) < np.argmax(
        np.abs(column - 1.0) < 1e-6
    )  # the wall is above the box in the image


def test_the_same_seed_gives_identical_images_and_another_seed_different_noise() -> None:
    world = box_room("brick")
    a = render(world, np.random.default_rng(7))
    b = render(world, np.random.default_rng(7))
    c = render(world, np.random.default_rng(8))
    for name in ("ref", "left", "top"):
        np.testing.assert_array_equal(a.images[name], b.images[name])
    assert not np.array_equal(a.images["ref"], c.images["ref"])


def test_adaptive_supersampling_matches_full_supersampling_at_edges() -> None:
    world = box_room("noise", [{"type": "circle", "center": [3.0, 2.3], "radius": 0.3, "height": 1.0}])
    adaptive = Renderer(RIG).render(world.snapshot())
    full = Renderer(RIG, supersample_all=True).render(world.snapshot())
    np.testing.assert_array_equal(adaptive.depth["ref"], full.depth["ref"])
    difference = np.abs(adaptive.images["ref"].astype(int) - full.images["ref"].astype(int))
    assert np.median(difference) <= 4


def test_a_tilted_rig_sees_the_floor_nearer_the_image_centre() -> None:
    world = box_room("noise", start=(1.0, 2.0, 0.0))
    level = render(world)
    rig = make_rig(RigConfig(tilt=0.3))
    tilted = Renderer(rig).render(world.snapshot())
    # looking down, the central pixel sees the floor: with d = R (x, y, 1), Z = h / -d_z
    cam = rig.camera("ref")
    direction = cam.R_robot_camera @ np.array([(64 - cam.cx) / cam.fx, (60 - cam.cy) / cam.fy, 1.0])
    assert tilted.depth["ref"][60, 64] == pytest.approx(0.8 / -direction[2], rel=0.005)
    assert level.depth["ref"][60, 64] == pytest.approx(4.9, rel=1e-3)


def test_reflective_floor_mirrors_the_walls_below_the_horizon() -> None:
    def floor_rows(reflectivity: float) -> np.ndarray:
        world = World(
            parse_scenario(
                {
                    "name": "mirror",
                    "size": [6.0, 4.0],
                    "robot": {"start": [1.0, 2.0, 0.0]},
                    "floor": {"texture": {"name": "blank", "brightness": 0.5}, "reflectivity": reflectivity},
                    "walls": [{"points": [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], "texture": "stripes_h"}],
                }
            )
        )
        return render(world).images["ref"][100:].astype(float)

    assert floor_rows(0.0).std() < 1.0  # a blank floor
    assert floor_rows(0.5).std() > 5.0  # with the stripes mirrored in it


def test_movers_are_rendered_where_the_world_has_walked_them() -> None:
    world = World(
        parse_scenario(
            {
                "name": "walker",
                "size": [6.0, 4.0],
                "robot": {"start": [1.0, 2.0, 0.0]},
                "walls": [{"points": [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], "texture": "noise"}],
                "obstacles": [{"type": "circle", "center": [4.5, 3.2], "radius": 0.2, "height": 2.5}],
                "movers": [
                    {
                        "shape": {"type": "circle", "radius": 0.25, "height": 1.7},
                        "path": [[3.0, 0.5], [3.0, 3.5]],
                    },
                    {"shape": {"type": "box", "size": [0.4, 0.4]}, "path": [[5.0, 0.6]]},
                ],
            }
        )
    )
    for _ in range(50):  # 2.5 s at 0.4 m/s: the walker is at (3.0, 1.5)
        world.step(0.0, 0.0, 0.05)
    depth = render(world).depth["ref"]
    pose = world.robot_pose()
    cam = RIG.camera("ref")
    point = np.array([[3.0 - 0.25 - pose.x, 1.5 - pose.y, 0.8]])  # the walker's front, robot frame
    col = round(float(cam.project(point)[0, 0]))
    assert depth[60, col] == pytest.approx(1.75, abs=0.02)  # the walker's front, not the wall at 4.9


# -- solids that do not start at the floor (a table's top) ------------------------------------------


def with_raised_slab(world: World, base: float, height: float) -> WorldSnapshot:
    """The world's snapshot with a slab over x in [2.0, 2.4], y in [1.5, 2.5] from ``base`` to
    ``height`` m: 1 m ahead of the reference camera (at x = 1.0), which looks east along y = 1.95."""
    snapshot = world.snapshot()
    slab = Solid(
        "obstacle", 99, height, TextureSpec(name="wood"), outline=box_corners((2.2, 2.0), (0.4, 1.0), 0.0),
        base=base,
    )  # fmt: skip
    return dataclasses.replace(snapshot, static_solids=(*snapshot.static_solids, slab))


def central_column_rows(rig: Rig = RIG) -> np.ndarray:
    """yn of every row of the reference camera (the pixel's height below the axis per metre of Z)."""
    cam = rig.camera("ref")
    return (np.arange(cam.height) - cam.cy) / cam.fy


@pytest.mark.parametrize("height", [0.6, 2.5], ids=["low", "to-the-ceiling"])
def test_rays_below_a_raised_slab_see_the_floor_and_its_face_has_its_true_depth(height: float) -> None:
    # the camera is 0.80 m up; the slab spans 0.5 m .. height, its face at Z = 1.0 m; at Z the pixel
    # row yn sees the height 0.8 - yn Z; below the slab the floor is at Z = 0.8 / yn
    depth = Renderer(RIG).render(with_raised_slab(box_room("noise"), 0.5, height)).depth["ref"][:, 64]
    yn = central_column_rows()
    face = (0.8 - yn * 1.0 > 0.5) & (0.8 - yn * 1.0 < height)
    np.testing.assert_allclose(depth[face], 1.0, rtol=1e-6)
    below = 0.8 - yn * 1.0 < 0.5
    assert below.sum() >= 30
    floor = np.minimum(0.8 / yn[below], 4.9)  # the floor, or the east wall at Z = 4.9 beyond it
    np.testing.assert_allclose(depth[below], floor, rtol=1e-5)
    assert (depth[below] > 1.4).sum() >= 10  # some of it under the slab, behind its face
    if height < 0.8:  # seen from above, the slab's top at its true depth
        top = ~face & (yn > 0) & (0.2 / np.maximum(yn, 1e-9) >= 1.0) & (0.2 / np.maximum(yn, 1e-9) <= 1.4)
        assert top.sum() >= 3
        np.testing.assert_allclose(depth[top], 0.2 / yn[top], rtol=1e-5)


def test_a_camera_below_a_raised_slab_sees_its_underside_at_its_true_depth() -> None:
    rig = make_rig(RigConfig(camera_height=0.3))
    world = box_room("noise")
    frame = Renderer(rig).render(with_raised_slab(world, 0.5, 0.6))
    depth, image = frame.depth["ref"][:, 64], frame.images["ref"][:, 64]
    yn = central_column_rows(rig)
    z_at_face = 0.3 - yn * 1.0
    face = (z_at_face > 0.5) & (z_at_face < 0.6)
    np.testing.assert_allclose(depth[face], 1.0, rtol=1e-6)
    under = (yn < 0) & (0.2 / np.maximum(-yn, 1e-9) > 1.0) & (0.2 / np.maximum(-yn, 1e-9) < 1.4)
    assert under.sum() >= 3
    np.testing.assert_allclose(depth[under], 0.2 / -yn[under], rtol=1e-5)
    # the underside is in shadow: darker than the lit face of the same wood
    assert image[under].mean() < image[face].mean()


def test_a_table_seen_from_the_rig_shows_its_legs_top_and_the_floor_between_the_legs() -> None:
    world = box_room(
        "noise",
        [{"type": "table", "center": [3.0, 2.0], "size": [1.2, 0.7], "height": 0.72, "texture": "wood"}],
    )
    depth = render(world).depth["ref"]
    cam = RIG.camera("ref")
    yn = central_column_rows()
    # the top spans x 2.4 .. 3.6 and y 1.65 .. 2.35, 0.68 .. 0.72 m high; the legs are 0.05 m
    # squares in its corners; the robot stands at (1, 2) looking east (Z = x - 1)

    def column(x: float, y: float) -> int:
        return round(float(cam.project(np.array([[x - 1.0, y - 2.0, 0.4]]))[0, 0]))

    centre = depth[:, column(2.4, 1.95)]
    edge = (0.8 - yn * 1.4 > 0.68) & (0.8 - yn * 1.4 < 0.72)
    assert edge.sum() >= 2
    np.testing.assert_allclose(centre[edge], 1.4, rtol=1e-6)  # the top's front edge
    seen_from_above = (yn > 0) & (0.08 / np.maximum(yn, 1e-9) > 1.4) & (0.08 / np.maximum(yn, 1e-9) < 2.6)
    np.testing.assert_allclose(centre[seen_from_above], 0.08 / yn[seen_from_above], rtol=1e-5)
    between = (yn > 0) & (0.8 / np.maximum(yn, 1e-9) > 1.45) & (0.8 / np.maximum(yn, 1e-9) < 2.55)
    assert between.sum() >= 15
    np.testing.assert_allclose(centre[between], 0.8 / yn[between], rtol=1e-5)  # the floor under it
    for x, y, z_far in ((2.4, 1.675, 0.66), (2.4, 2.325, 0.66), (3.55, 1.675, 0.5), (3.55, 2.325, 0.5)):
        leg = depth[:, column(x, y)]
        z = 0.8 - yn * (x - 1.0)
        # a leg's face below the top (and, for a back leg, with the ray passing under the top's edge)
        on_leg = (z > 0.02) & (z < z_far)
        assert on_leg.sum() >= 10, (x, y)
        np.testing.assert_allclose(leg[on_leg], x - 1.0, rtol=1e-6, err_msg=f"leg at ({x}, {y})")
