"""Facts about stereo on rendered frames, measured against the renderer's truth (issue: stereo)."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from spinoza import metrics
from spinoza.agent import AgentConfig
from spinoza.conventions import VIEW_OFFSETS
from spinoza.geometry import Pose2
from spinoza.perception import stereo
from spinoza.perception.frames import stereo_views
from spinoza.sim.render import Renderer, RigConfig, RigFrame, make_rig
from spinoza.sim.scenario import load_scenario
from spinoza.sim.world import World
from spinoza.simulation import rig_geometry

RIG = make_rig(RigConfig())
GEOMETRY = rig_geometry(RIG)
CAM = RIG.camera("ref")


def render_at(world: World, pose: Pose2, seed: int = 0) -> RigFrame:
    snapshot = dataclasses.replace(world.snapshot(), T_world_robot=pose)
    return Renderer(RIG).render(snapshot, np.random.default_rng(seed))


def true_points(frame: RigFrame) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World x, y and height (m) of every reference pixel's true surface point (level rig)."""
    depth = frame.depth["ref"]
    h, w = depth.shape
    xn = (np.arange(w)[None, :] - CAM.cx) / CAM.fx
    yn = (np.arange(h)[:, None] - CAM.cy) / CAM.fy
    forward = depth + CAM.position[0]
    left = -xn * depth + CAM.position[1]
    pose = frame.T_world_robot
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    return pose.x + c * forward - s * left, pose.y + s * forward + c * left, CAM.position[2] - yn * depth


LOOP_STEREO = AgentConfig().stereo  # the stereo configuration the robot's loop runs with


def match(frame: RigFrame, views: str = "trinocular", **changes: object) -> stereo.StereoResult:
    ref, others = stereo_views(frame.images, views, VIEW_OFFSETS)  # type: ignore[arg-type]
    config = dataclasses.replace(LOOP_STEREO, **changes)  # type: ignore[arg-type]
    return stereo.match(ref, others, config, GEOMETRY)


@pytest.fixture(scope="module")
def lab_frames() -> list[RigFrame]:
    world = World(load_scenario("lab"))
    poses = metrics.free_poses(world, 12, np.random.default_rng(11))
    return [render_at(world, pose, seed) for seed, pose in enumerate(poses)]


def test_lab_frames_have_few_bad_pixels_and_dense_obstacles(lab_frames: list[RigFrame]) -> None:
    total = None
    for frame in lab_frames:
        mask = metrics.obstacle_pixels(frame.depth["ref"], GEOMETRY)
        accuracy = metrics.stereo_accuracy(match(frame).disparity, frame.disparity, mask)
        total = accuracy if total is None else total + accuracy
    assert total is not None and total.pixels > 20000
    assert total.bad_pixel_rate <= 0.03
    assert total.density >= 0.5


def stripes_frames(theta: float) -> list[RigFrame]:
    world = World(load_scenario("stripes"))
    return [render_at(world, Pose2(x, 3.0, theta), seed) for seed, x in enumerate((2.5, 4.0, 5.5))]


def test_trinocular_halves_the_bad_pixels_of_binocular_on_the_horizontal_stripes() -> None:
    rates = {}
    for views in ("binocular", "trinocular"):
        total = None
        for frame in stripes_frames(-math.pi / 2):  # facing the south wall, textured stripes_h
            _, y, height = true_points(frame)
            on_wall = (y < 0.25) & (height > 0.1) & (height < 1.8) & np.isfinite(frame.depth["ref"])
            accuracy = metrics.stereo_accuracy(match(frame, views).disparity, frame.disparity, on_wall)
            total = accuracy if total is None else total + accuracy
        assert total is not None and total.valid > 500
        rates[views] = total.bad_pixel_rate
    assert rates["binocular"] > 0.02  # the horizontal pair really is fooled here
    assert rates["trinocular"] <= 0.5 * rates["binocular"]


def test_a_blank_wall_gives_no_valid_pixel_away_from_its_edges() -> None:
    world = World(load_scenario("stripes"))
    frame = render_at(world, Pose2(2.0, 3.0, math.pi))  # facing the blank west wall
    x, _, height = true_points(frame)
    on_wall = (x < 0.25) & (height > 0.0) & np.isfinite(frame.depth["ref"])
    interior = cv2.erode(on_wall.astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
    assert interior.sum() > 3000
    result = match(frame)
    assert not np.any(np.isfinite(result.disparity[interior]))


def floor_readings(frame: RigFrame, planar: stereo.PlanarMap) -> int:
    """Planar-map columns whose reading is the floor: the pixel's true surface is the floor and the
    reading's disparity agrees with the floor's there (a reading at an obstacle's foot whose window
    reaches onto the floor measures the obstacle, not the floor)."""
    _, _, height = true_points(frame)
    cols = np.flatnonzero(planar.valid)
    rows = planar.row[cols]
    on_floor = height[rows, cols] < 0.02
    agrees = np.abs(planar.disparity[cols] - frame.disparity[rows, cols]) <= 1.0
    return int(np.sum(on_floor & agrees))


def test_floor_rejection_keeps_the_floor_out_of_the_planar_map(lab_frames: list[RigFrame]) -> None:
    floor_points_off = floor_points_on = 0
    for frame in lab_frames:
        off = stereo.planar_map(match(frame, floor_rejection=False), GEOMETRY)
        on = stereo.planar_map(match(frame), GEOMETRY)
        floor_points_off += floor_readings(frame, off)
        floor_points_on += floor_readings(frame, on)
    assert floor_points_off > 50  # without the rule the floor's texture and reflections come through
    assert floor_points_on == 0


@pytest.mark.parametrize("edge_columns", [False, True])
def test_planar_map_ranges_bracket_the_true_nearest_obstacle(
    lab_frames: list[RigFrame], edge_columns: bool
) -> None:
    inside = considered = read = 0
    for frame in lab_frames:
        planar = stereo.planar_map(match(frame, edge_columns=edge_columns), GEOMETRY)
        x, y, _ = true_points(frame)
        pose = frame.T_world_robot
        horizontal = np.hypot(x - pose.x, y - pose.y)
        obstacle = metrics.obstacle_pixels(frame.depth["ref"], GEOMETRY)
        nearest = np.where(obstacle, horizontal, np.inf).min(axis=0)
        for col in np.flatnonzero(nearest < 4.0):
            considered += 1
            read += bool(planar.valid[col])
            near, far = planar.range_near[col], planar.range_far[col]
            inside += bool(planar.valid[col] and near <= nearest[col] <= far)
    assert considered > 600
    # Of the columns with a reading, the interval brackets the truth in >= 95 % (0.959 measured with edge
    # columns, 0.960 without).
    assert inside / read >= 0.95
    # Counting the columns without a reading as misses too: 0.957 with edge_columns (the loop's
    # setting), 0.932 without (31 of the misses are then the four edge columns the window cannot
    # reach). The misses left: the lower parts of desk and chair fronts at 2.5-3.5 m (floor rule, low
    # confidence) with the wall behind read instead, and foreground fattening.
    assert inside / considered >= (0.95 if edge_columns else 0.92)
