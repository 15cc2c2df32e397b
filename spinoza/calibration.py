"""Camera calibration and rectification (paper section 3.1; DESIGN 3, "Calibration").

Spinoza's cameras are raw: 320x240, an 80-degree class lens with strong barrel distortion, each
camera slightly misaligned (:func:`spinoza.render.make_raw_rig`). This module recovers what the robot
needs from images of a checkerboard alone, and builds the warp tables that turn the raw images into
the 128x120 rectified images the stereo stage matches:

1. :func:`render_target_views` renders the ``calibration`` world's target from a sequence of robot
   poses (:data:`DEFAULT_POSES`): rotations in place at three distances along the robot's heading.
2. :func:`detect_corners`: ``cv2.findChessboardCorners`` and ``cv2.cornerSubPix``; a view where any
   camera misses the target is an error naming the camera and the pose.
3. :func:`fit`: each camera's intrinsics and 5 distortion coefficients (``cv2.calibrateCamera``),
   the rig's extrinsics (``cv2.stereoCalibrate`` of ref-left and ref-top, refining both cameras'
   intrinsics with them), and the
   robot frame: its vertical is the axis of the rotations in place, its centre of rotation the point
   on that axis about which the cameras' centres turn (a linear least-squares fit over every camera
   and rotation: ``C_i - A = R_i (C_0 - A)``), its forward direction the one along which the
   centres move between the three distances, its floor the target's surveyed floor line.
4. One rectifying rotation shared by the three cameras: x along the left baseline (ref minus left),
   y along the top baseline made orthogonal to x, z = x cross y. Both baselines then lie in the
   image plane, the left pair's epipolar lines are rows exactly and the top pair's are columns up to
   the baselines' non-orthogonality, which :attr:`RigCalibration.top_offset` records (the top view's
   pixel offset per unit disparity, normalised by the left baseline).
5. :func:`warp_tables` (``cv2.initUndistortRectifyMap``) map each raw camera to a ``factor`` x
   supersampled rectified image that :func:`rectify` area-averages (``cv2.INTER_AREA``) to 128x120,
   the ideal rig's intrinsics: f = 64 / tan(40 deg), principal point at the centre.

What the calibration is told, as a real calibration jig would be: the target's placement (its
squares and where they are in the world, :func:`find_target`) and the commanded poses (how far the
robot drove and turned). It never reads the rendered rig's parameters; :func:`truth_report` compares
with them afterwards, for the report and the tests.

The result is saved to and loaded from a JSON rig file (:func:`save_rig`, :func:`load_rig`), checked
by pydantic; a bad file raises :class:`RigFileError` naming the field. :data:`DEFAULT_RIG_FILE` is
the shipped calibration of the default rig (``rig_seed`` 1), produced by ``spinoza calibrate``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from spinoza import geometry
from spinoza.geometry import Pose2
from spinoza.render import (
    CAMERA_NAMES,
    Renderer,
    Rig,
    RigConfig,
    RigFrame,
    make_raw_rig,
    make_rig,
)
from spinoza.scenario import BoxSpec, RigSpec, Scenario, format_validation_error
from spinoza.stereo import RigGeometry
from spinoza.world import World

DEFAULT_RIG_FILE = Path(__file__).resolve().parent.parent / "scenarios" / "rigs" / "default.json"
RIG_FORMAT: Literal["spinoza-rig/1"] = "spinoza-rig/1"
WARP_FACTOR = 3  # rectified sub-samples per pixel side before area averaging (odd: one sits on the centre)
SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)
ROTATION_TOLERANCE = 1e-6  # |R^T R - I| allowed in a rig file's rotations


class CalibrationError(ValueError):
    """Calibration could not be done (no target, target out of view, a degenerate fit)."""


class RigFileError(ValueError):
    """A rig file is missing, unreadable, malformed or does not fit the scenario's rig."""


# -- the target -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Target:
    """The checkerboard as surveyed: ``pattern`` (columns, rows) of inner corners, ``square`` (m);
    ``object_points`` float32[N, 3] (m) in the target frame, row by row from the top-left inner
    corner as the robot sees it (x right along the board, y down, z into the board);
    ``R_world_target`` float64[3, 3], ``t_world_target`` float64[3] (m); ``floor_y`` (m): the target
    frame's y of the floor."""

    pattern: tuple[int, int]
    square: float
    object_points: np.ndarray
    R_world_target: np.ndarray
    t_world_target: np.ndarray
    floor_y: float


def find_target(scenario: Scenario) -> Target:
    """The first ``checker`` box of the scenario, by the face that looks at the robot's start.

    The squares must line up with the face's edges (whole squares only), or the detector would see
    a partial row; CalibrationError otherwise, or when there is no such box.
    """
    box = next(
        (o for o in scenario.obstacles if isinstance(o, BoxSpec) and o.texture.name == "checker"), None
    )
    if box is None:
        raise CalibrationError(
            f"scenario {scenario.name!r} has no checkerboard target (a box with texture checker)"
        )
    tile = box.texture.scale if box.texture.scale is not None else 0.2
    square = tile / 2.0
    corners = geometry.box_corners(box.center, box.size, box.angle)
    lengths = np.hypot(*(np.roll(corners, -1, axis=0) - corners).T)
    u0 = np.concatenate([[0.0], np.cumsum(lengths)[:-1]])
    start = np.asarray(scenario.robot.start[:2])
    best, facing = 0, -math.inf
    for k in range(4):
        a, b = corners[k], corners[(k + 1) % 4]
        d = (b - a) / lengths[k]
        normal = np.array([d[1], -d[0]])  # outward, for a counter-clockwise outline
        to_robot = start - (a + b) / 2
        cos = float(normal @ to_robot / np.linalg.norm(to_robot))
        if cos > facing:
            best, facing = k, cos
    k = best
    n_cols, n_rows = lengths[k] / square, box.height / square
    phase = u0[k] / square
    if (
        not all(abs(v - round(v)) < 1e-6 for v in (n_cols, n_rows, phase))
        or round(n_cols) < 3
        or round(n_rows) < 3
    ):
        raise CalibrationError(
            f"the target's {square:g} m squares do not fill its "
            f"{lengths[k]:g} x {box.height:g} m face exactly"
        )
    cols, rows = round(n_cols) - 1, round(n_rows) - 1
    a, b = corners[k], corners[(k + 1) % 4]
    d = (b - a) / lengths[k]
    # seen from outside, the outline runs left to right along a face
    x_axis = np.array([d[0], d[1], 0.0])
    y_axis = np.array([0.0, 0.0, -1.0])
    R = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
    top = rows * square
    origin = np.array([a[0] + d[0] * square, a[1] + d[1] * square, top])
    j, i = np.mgrid[0:rows, 0:cols]
    obj = np.stack([i.ravel() * square, j.ravel() * square, np.zeros(i.size)], axis=1).astype(np.float32)
    return Target((cols, rows), square, obj, R, origin, top)


# -- the pose sequence ----------------------------------------------------------------------------


@dataclass(frozen=True)
class CalibrationPose:
    """A commanded pose relative to the start: ``forward`` (m) along the start heading, then a
    rotation in place by ``yaw`` (rad)."""

    forward: float
    yaw: float


def _sweep(forward: float, angles_deg: Sequence[float]) -> list[CalibrationPose]:
    return [CalibrationPose(forward, math.radians(a)) for a in angles_deg]


# The paper rotates the robot through several angles; we do so at five distances from the target
# (1.15 to 1.95 m): the sweep at the start fits the centre of rotation, the views at yaw 0 the
# forward direction, and all of them together put the target across the image for the intrinsics.
# Every angle keeps the whole target in the three raw images.
DEFAULT_POSES: tuple[CalibrationPose, ...] = tuple(
    _sweep(0.0, (-30, -21, -12, -6, 0, 6, 12, 21, 30))
    + _sweep(0.2, (-27, -18, -9, 0, 9, 18, 27))
    + _sweep(0.4, (-24, -12, 0, 12, 24))
    + _sweep(0.6, (-18, -9, 0, 9, 18))
    + _sweep(-0.2, (-27, -18, -9, 0, 9, 18, 27))
)


def pose_in_world(scenario: Scenario, pose: CalibrationPose) -> Pose2:
    x, y, theta = scenario.robot.start
    return Pose2(x + pose.forward * math.cos(theta), y + pose.forward * math.sin(theta), theta + pose.yaw)


def render_target_views(
    scenario: Scenario,
    rig: Rig,
    poses: Sequence[CalibrationPose] = DEFAULT_POSES,
    progress: Callable[[str], None] | None = None,
) -> list[RigFrame]:
    """Render the rig at every pose (camera noise from the scenario's seed)."""
    world = World(scenario)
    renderer = Renderer(rig)
    rng = np.random.default_rng(scenario.seed)
    frames = []
    for i, pose in enumerate(poses):
        snapshot = dataclasses.replace(world.snapshot(), T_world_robot=pose_in_world(scenario, pose))
        frames.append(renderer.render(snapshot, rng))
        if progress is not None:
            progress(f"rendered view {i + 1}/{len(poses)}")
    return frames


def detect_corners(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """The target's inner corners float32[N, 2] (px) in the order of :attr:`Target.object_points`,
    or None when the whole pattern is not found."""
    # the detector's quad finder needs squares of more pixels than a raw 320x240 view gives at 2 m:
    # find the pattern in a 2x upsampled copy, refine the corners in the image itself
    big = cv2.resize(image, (image.shape[1] * 2, image.shape[0] * 2), interpolation=cv2.INTER_CUBIC)
    found, corners = cv2.findChessboardCorners(
        big, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found or corners is None:
        return None
    corners = (corners + 0.5) / 2.0 - 0.5
    cols, rows = pattern
    grid = corners.reshape(rows, cols, 2)
    if grid[0, 0, 1] + grid[0, 0, 0] > grid[-1, -1, 1] + grid[-1, -1, 0]:
        grid = grid[::-1, ::-1]  # the detector may start at either end of a symmetric board
    spacing = float(np.median(np.hypot(*(grid[:, 1:] - grid[:, :-1]).reshape(-1, 2).T)))
    half = int(np.clip(round(0.4 * spacing), 2, 5))  # the window must not reach the next corner
    refined = cv2.cornerSubPix(
        image, np.ascontiguousarray(grid.reshape(-1, 1, 2)), (half, half), (-1, -1), SUBPIX_CRITERIA
    )
    return np.asarray(refined, dtype=np.float32).reshape(-1, 2)


# -- the result -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class CameraCalibration:
    """One raw camera as calibrated: ``K`` float64[3, 3] (px), ``dist`` (k1, k2, p1, p2, k3),
    ``R_robot_camera`` float64[3, 3] (camera axes in the robot frame), ``position`` (m, robot frame),
    ``rms`` (px) its reprojection error."""

    name: str
    K: np.ndarray
    dist: tuple[float, float, float, float, float]
    R_robot_camera: np.ndarray
    position: tuple[float, float, float]
    rms: float


@dataclass(frozen=True)
class RigCalibration:
    """What the robot knows of its rig, all recovered from images.

    ``raw_size`` and ``rectified_size`` (width, height) px; ``rig_seed`` names the physical rig that
    was calibrated (its serial number; never used as geometry); ``cameras`` in the order of
    :data:`~spinoza.render.CAMERA_NAMES`; ``R_robot_rect`` float64[3, 3] the shared rectified axes in
    the robot frame; ``K_rect`` float64[3, 3] the rectified intrinsics; ``top_offset`` (ox, oy) the
    top view's pixel offset per unit disparity (the left view's is (1, 0) by construction);
    ``centre_of_rotation`` (x, y) (m) where the fit put it in the calibration world; ``rms`` (px) the
    reprojection error over every camera and view.
    """

    raw_size: tuple[int, int]
    rectified_size: tuple[int, int]
    rig_seed: int
    cameras: tuple[CameraCalibration, CameraCalibration, CameraCalibration]
    R_robot_rect: np.ndarray
    K_rect: np.ndarray
    top_offset: tuple[float, float]
    centre_of_rotation: tuple[float, float]
    rms: float

    def camera(self, name: str) -> CameraCalibration:
        return self.cameras[CAMERA_NAMES.index(name)]

    @property
    def baseline(self) -> float:
        """The left baseline (m): the ``b`` of ``d = f b / Z`` in the rectified images."""
        return float(np.linalg.norm(np.subtract(self.camera("ref").position, self.camera("left").position)))

    @property
    def view_offsets(self) -> dict[str, tuple[float, float]]:
        return {"left": (1.0, 0.0), "top": self.top_offset}


# -- fitting --------------------------------------------------------------------------------------


def _pose_of(rvec: np.ndarray, tvec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_target_camera, camera centre in the target frame) from OpenCV's target-to-camera pose."""
    R = np.asarray(cv2.Rodrigues(rvec)[0])
    return R.T, (-R.T @ np.asarray(tvec).reshape(3))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _rectified_intrinsics(config: RigConfig) -> np.ndarray:
    ideal = make_rig(config).camera("ref")
    return ideal.K


def fit(
    corners: dict[str, list[np.ndarray]],
    target: Target,
    poses: Sequence[CalibrationPose],
    spec: RigSpec,
) -> RigCalibration:
    """Fit the rig from the detected corners (per camera, one float32[N, 2] per pose).

    The poses are the commanded ones: the rotations in place at ``forward == 0`` fit the centre of
    rotation, the views at ``yaw == 0`` the forward direction.
    """
    size = tuple(spec.raw_size)
    obj = [target.object_points] * len(poses)
    K0 = {}
    dist0 = {}
    rms = {}
    R_tc: dict[str, list[np.ndarray]] = {}
    C_t: dict[str, list[np.ndarray]] = {}
    # the lens's nominal focal length and the image centre start the fit (as a datasheet would):
    # from the plain homography start, a camera can fall into a wrong minimum
    guess = np.array(
        [[spec.raw_focal, 0, (size[0] - 1) / 2], [0, spec.raw_focal, (size[1] - 1) / 2], [0, 0, 1]]
    )
    for name in CAMERA_NAMES:
        rms[name], K, dist, rvecs, tvecs = cv2.calibrateCamera(
            obj, corners[name], size, guess.copy(), np.zeros(5), flags=cv2.CALIB_USE_INTRINSIC_GUESS,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12),
        )  # fmt: skip
        K0[name], dist0[name] = np.asarray(K), np.asarray(dist).ravel()[:5]
        poses_t = [_pose_of(r, t) for r, t in zip(rvecs, tvecs, strict=True)]
        R_tc[name] = [p[0] for p in poses_t]
        C_t[name] = [p[1] for p in poses_t]
    # the rig's extrinsics: x_cam = R x_ref + T, refined jointly with both cameras' intrinsics. With
    # the intrinsics fixed, each camera's small focal error moves its distance to the target on its
    # own, and the baseline's component along the optical axis took it up: 1.4 degrees of yaw in the
    # rectifying rotation on the shipped rig (now 0.1-0.3). The ref camera keeps the left pair's
    # refinement (the pair whose rows the stereo stage matches along), the others their own pair's.
    extr = {}
    for name in ("left", "top"):
        _, K1, d1, K2, d2, R, T, _, _ = cv2.stereoCalibrate(
            obj, corners["ref"], corners[name], K0["ref"].copy(), dist0["ref"].copy(), K0[name].copy(),
            dist0[name].copy(), size, flags=cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K3,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12),
        )  # fmt: skip
        extr[name] = (np.asarray(R), np.asarray(T).reshape(3))
        K0[name], dist0[name] = np.asarray(K2), np.asarray(d2).ravel()[:5]
        if name == "left":
            K_ref, dist_ref = np.asarray(K1), np.asarray(d1).ravel()[:5]
    K0["ref"], dist0["ref"] = K_ref, dist_ref
    # the robot frame, in the target frame
    spin = [i for i, p in enumerate(poses) if p.forward == 0.0]
    if len(spin) < 3:
        raise CalibrationError("the pose sequence needs at least 3 rotations in place at forward 0")
    i0 = min(spin, key=lambda i: abs(poses[i].yaw))
    axes = []
    rows_a, rows_b = [], []
    for i in spin:
        if i == i0:
            continue
        R_rel = R_tc["ref"][i] @ R_tc["ref"][i0].T  # target-frame rotation from pose i0 to pose i
        rvec = np.asarray(cv2.Rodrigues(R_rel)[0]).reshape(3)
        axes.append(rvec / np.linalg.norm(rvec) * np.sign(poses[i].yaw - poses[i0].yaw))
        for name in CAMERA_NAMES:
            rows_a.append(np.eye(3) - R_rel)
            rows_b.append(C_t[name][i] - R_rel @ C_t[name][i0])
    up = _unit(np.mean(axes, axis=0))  # counter-clockwise turns: the rotation axis points up
    A = np.linalg.lstsq(np.vstack(rows_a), np.concatenate(rows_b), rcond=None)[0]
    # the axis meets the floor (target y = floor_y) here
    origin = A + up * (target.floor_y - A[1]) / up[1]
    straight = [i for i, p in enumerate(poses) if p.yaw == 0.0]
    if len({poses[i].forward for i in straight}) < 2:
        raise CalibrationError("the pose sequence needs views at yaw 0 from two distances at least")
    s = np.array([poses[i].forward for i in straight])
    C = np.array([C_t["ref"][i] for i in straight])
    slope = np.polyfit(s, C, 1)[0]
    forward = _unit(slope - (slope @ up) * up)
    R_target_robot = np.column_stack([forward, np.cross(up, forward), up])
    # the cameras in the robot frame, at pose i0 (relative to the pose it was commanded at)
    yaw0 = poses[i0].yaw
    Rz = np.array([[math.cos(yaw0), -math.sin(yaw0), 0], [math.sin(yaw0), math.cos(yaw0), 0], [0, 0, 1]])
    R_robot_target = Rz.T @ R_target_robot.T  # the robot frame at pose i0 is the start frame turned by yaw0
    R_robot_ref = R_robot_target @ R_tc["ref"][i0]
    p_ref = R_robot_target @ (C_t["ref"][i0] - origin)
    cams = [
        CameraCalibration(
            "ref", K0["ref"], _dist(dist0["ref"]), R_robot_ref, _tuple3(p_ref), float(rms["ref"])
        )
    ]
    for name in ("left", "top"):
        R, T = extr[name]
        R_robot_cam = R_robot_ref @ R.T
        position = p_ref - R_robot_cam @ T
        cams.append(
            CameraCalibration(
                name, K0[name], _dist(dist0[name]), R_robot_cam, _tuple3(position), float(rms[name])
            )
        )
    R_rect = rectifying_rotation(cams[0].position, cams[1].position, cams[2].position)
    K_rect = _rectified_intrinsics(RigConfig.from_spec(spec))
    b_left = float(np.linalg.norm(np.subtract(cams[0].position, cams[1].position)))
    t_top = R_rect.T @ np.subtract(cams[2].position, cams[0].position)
    centre_world = target.R_world_target @ origin + target.t_world_target
    n_points = len(target.object_points) * len(poses)
    total = math.sqrt(sum(rms[n] ** 2 for n in CAMERA_NAMES) / 3) if n_points else 0.0
    return RigCalibration(
        raw_size=(int(size[0]), int(size[1])),
        rectified_size=(int(spec.image_size[0]), int(spec.image_size[1])),
        rig_seed=spec.rig_seed,
        cameras=(cams[0], cams[1], cams[2]),
        R_robot_rect=R_rect,
        K_rect=K_rect,
        top_offset=(float(-t_top[0] / b_left), float(-t_top[1] / b_left)),
        centre_of_rotation=(float(centre_world[0]), float(centre_world[1])),
        rms=total,
    )


def _dist(d: np.ndarray) -> tuple[float, float, float, float, float]:
    return (float(d[0]), float(d[1]), float(d[2]), float(d[3]), float(d[4]))


def _tuple3(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def rectifying_rotation(ref: ArrayLike, left: ArrayLike, top: ArrayLike) -> np.ndarray:
    """R_robot_rect float64[3, 3] from the optical centres (m, robot frame): x along ref - left,
    y along ref - top made orthogonal to x, z = x cross y (forward, for Spinoza's layout)."""
    x = _unit(np.subtract(ref, left))
    v = np.subtract(ref, top)
    y = _unit(v - (v @ x) * x)
    return np.column_stack([x, y, np.cross(x, y)])


@dataclass(frozen=True)
class CalibrationRun:
    """A calibration and how it was made: the ``frames`` rendered, the ``corners`` found (per
    camera, per pose), the ``target`` and the ``poses``."""

    calibration: RigCalibration
    frames: list[RigFrame]
    corners: dict[str, list[np.ndarray]]
    target: Target
    poses: tuple[CalibrationPose, ...]


def calibrate(
    scenario: Scenario,
    poses: Sequence[CalibrationPose] = DEFAULT_POSES,
    progress: Callable[[str], None] | None = None,
) -> CalibrationRun:
    """Render the target from ``poses`` with the scenario's raw rig, find it, fit the rig.

    CalibrationError when the scenario has no target or a camera does not see all of it in a view.
    """
    if scenario.rig.model != "raw":
        raise CalibrationError(
            f"scenario {scenario.name!r} has an ideal rig (rig.model 'ideal'): nothing to calibrate"
        )
    target = find_target(scenario)
    rig = make_raw_rig(RigConfig.from_spec(scenario.rig))  # the physical rig, seen only through images
    frames = render_target_views(scenario, rig, poses, progress)
    corners: dict[str, list[np.ndarray]] = {name: [] for name in CAMERA_NAMES}
    for i, (frame, pose) in enumerate(zip(frames, poses, strict=True)):
        for name in CAMERA_NAMES:
            found = detect_corners(frame.images[name], target.pattern)
            if found is None:
                raise CalibrationError(
                    f"view {i + 1} (forward {pose.forward:+.2f} m, yaw {math.degrees(pose.yaw):+.1f} deg): "
                    f"the target is out of view of camera {name} (not all {target.pattern[0]}x"
                    f"{target.pattern[1]} corners found)"
                )
            corners[name].append(found)
        if progress is not None:
            progress(f"found the target in view {i + 1}/{len(poses)}")
    calibration = fit(corners, target, tuple(poses), scenario.rig)
    return CalibrationRun(calibration, frames, corners, target, tuple(poses))


# -- rectification --------------------------------------------------------------------------------


def rectification(calib: RigCalibration, name: str) -> np.ndarray:
    """R1 float64[3, 3] of camera ``name``: camera-frame directions to the rectified frame."""
    cam = calib.camera(name)
    return np.asarray(calib.R_robot_rect.T @ cam.R_robot_camera)


def rectify_points(calib: RigCalibration, name: str, pixels: np.ndarray) -> np.ndarray:
    """Raw pixel coordinates float[N, 2] of camera ``name`` to rectified pixels float64[N, 2]."""
    cam = calib.camera(name)
    out = cv2.undistortPoints(
        np.ascontiguousarray(pixels, dtype=np.float64).reshape(-1, 1, 2), cam.K, np.asarray(cam.dist),
        R=rectification(calib, name), P=calib.K_rect,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10),
    )  # fmt: skip
    return np.asarray(out, dtype=np.float64).reshape(-1, 2)


@dataclass(frozen=True)
class WarpTables:
    """Per camera: ``maps[name]`` the fixed-point remap tables (``cv2.convertMaps``) from the raw
    image to the ``factor`` x supersampled rectified image; ``centre[name]`` float32[H, W, 2] the
    raw coordinates (px) of each rectified pixel's centre; ``z_factor[name]`` float32[H, W] the
    rectified depth over the raw camera's depth along each rectified pixel's ray;
    ``needed[name]`` bool[raw H, raw W] the raw pixels the tables read: all a renderer needs to draw
    (:class:`spinoza.render.Renderer`). ``size`` is the rectified
    (width, height)."""

    size: tuple[int, int]
    factor: int
    maps: dict[str, tuple[np.ndarray, np.ndarray]]
    centre: dict[str, np.ndarray]
    z_factor: dict[str, np.ndarray]
    needed: dict[str, np.ndarray]


def _scaled_intrinsics(K: np.ndarray, factor: int) -> np.ndarray:
    """K of the same camera sampled ``factor`` x denser (pixel centres at integers in both)."""
    S = np.array([[factor, 0, (factor - 1) / 2], [0, factor, (factor - 1) / 2], [0, 0, 1.0]])
    return S @ K


def _read_pixels(mx: np.ndarray, my: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """bool[H, W]: the raw pixels a bilinear remap at (mx, my) (px) reads, and their neighbours (the
    nearest-pixel depth lookup, and rounding in the fixed-point tables)."""
    width, height = size
    out = np.zeros((height, width), dtype=bool)
    x = np.clip(np.floor(mx).astype(np.int64), 0, width - 1)
    y = np.clip(np.floor(my).astype(np.int64), 0, height - 1)
    out[y, x] = True
    # dilate by one pixel each way: floor(m) + 1, and a margin
    padded = np.pad(out, 1)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            out |= padded[1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
    return out


def warp_tables(calib: RigCalibration, factor: int = WARP_FACTOR) -> WarpTables:
    """The warp tables of the three cameras (``cv2.initUndistortRectifyMap``)."""
    if factor < 1 or factor % 2 == 0:
        raise ValueError(f"the warp factor must be odd and positive, got {factor}")
    width, height = calib.rectified_size
    big = _scaled_intrinsics(calib.K_rect, factor)
    maps, centre, z_factor, needed = {}, {}, {}, {}
    raw_w, raw_h = calib.raw_size
    X, Y = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    rays = np.stack([X, Y, np.ones_like(X)], axis=-1) @ np.linalg.inv(calib.K_rect).T
    for cam in calib.cameras:
        R1 = rectification(calib, cam.name)
        mx, my = cv2.initUndistortRectifyMap(
            cam.K, np.asarray(cam.dist), R1, big, (width * factor, height * factor), cv2.CV_32FC1
        )
        maps[cam.name] = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        mid = factor // 2
        centre[cam.name] = np.stack([mx[mid::factor, mid::factor], my[mid::factor, mid::factor]], axis=-1)
        z_factor[cam.name] = (1.0 / (rays @ R1)[..., 2]).astype(np.float32)  # (R1^T r).z per ray r
        needed[cam.name] = _read_pixels(mx, my, (raw_w, raw_h))
    return WarpTables((width, height), factor, maps, centre, z_factor, needed)


def raw_renderer(rig_config: RigConfig, tables: WarpTables) -> Renderer:
    """The renderer of the physical (raw) cameras of ``rig_config`` that draws only the raw pixels
    ``tables`` read: the loop's renderer when it sees through a calibration."""
    return Renderer(make_raw_rig(dataclasses.replace(rig_config, model="raw")), needed=tables.needed)


def rectify(images: dict[str, np.ndarray], tables: WarpTables) -> dict[str, np.ndarray]:
    """The raw uint8 images, warped and area-averaged to the rectified size."""
    out = {}
    for name, image in images.items():
        m1, m2 = tables.maps[name]
        big = cv2.remap(image, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        out[name] = cv2.resize(big, tables.size, interpolation=cv2.INTER_AREA)
    return out


def rectify_frame(raw: RigFrame, tables: WarpTables, calib: RigCalibration) -> RigFrame:
    """A raw frame as the stereo stage sees it: rectified images, and for the metrics the true depth
    warped through the same tables (the raw depth at each rectified pixel's centre, nearest raw
    pixel, times the ray's depth ratio) with the reference's true disparity ``f b / Z`` (b: the
    calibrated left baseline)."""
    depth = {}
    for name, raw_depth in raw.depth.items():
        c = tables.centre[name]
        depth[name] = (
            cv2.remap(raw_depth, c[..., 0], c[..., 1], cv2.INTER_NEAREST, borderValue=float("inf"))
            * tables.z_factor[name]
        ).astype(np.float32)
    with np.errstate(divide="ignore"):
        disparity = (calib.K_rect[0, 0] * calib.baseline / depth["ref"]).astype(np.float32)
    disparity[~np.isfinite(disparity) | ~np.isfinite(depth["ref"])] = np.nan
    return RigFrame(rectify(raw.images, tables), depth, disparity, raw.T_world_robot)


def stereo_geometry(calib: RigCalibration) -> RigGeometry:
    """The rectified reference camera as the stereo stage needs it: its pitch is the geometry's
    tilt; its yaw (:func:`optical_yaw`) the loop adds to the planar map's bearings."""
    K = calib.K_rect
    ref = calib.camera("ref")
    z = calib.R_robot_rect[:, 2]
    return RigGeometry(
        fx=float(K[0, 0]),
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        baseline=calib.baseline,
        camera_height=ref.position[2],
        tilt=float(math.asin(-z[2])),
        camera_position=(ref.position[0], ref.position[1]),
    )


def optical_yaw(calib: RigCalibration) -> float:
    """The rectified optical axis's heading in the robot frame (rad, counter-clockwise)."""
    z = calib.R_robot_rect[:, 2]
    return float(math.atan2(z[1], z[0]))


# -- measurements on the target -------------------------------------------------------------------


def rectified_residuals(run: CalibrationRun) -> dict[str, float]:
    """RMS (px) over every view of the target, in the rectified images: the left pair's vertical
    disparity ``left_vertical`` and the top pair's horizontal disparity ``top_horizontal``."""
    calib = run.calibration
    rect = {name: [rectify_points(calib, name, c) for c in run.corners[name]] for name in CAMERA_NAMES}
    dy = np.concatenate([lft[:, 1] - ref[:, 1] for lft, ref in zip(rect["left"], rect["ref"], strict=True)])
    dx = np.concatenate([top[:, 0] - ref[:, 0] for top, ref in zip(rect["top"], rect["ref"], strict=True)])
    return {"left_vertical": float(np.sqrt(np.mean(dy**2))), "top_horizontal": float(np.sqrt(np.mean(dx**2)))}


def truth_report(run: CalibrationRun, scenario: Scenario) -> dict[str, Any]:
    """The recovered parameters beside the rendered rig's (for the report and the tests only)."""
    calib = run.calibration
    truth = make_raw_rig(RigConfig.from_spec(scenario.rig))
    cameras = {}
    for cam in calib.cameras:
        true = truth.camera(cam.name)
        R_err = cam.R_robot_camera.T @ true.R_robot_camera
        cameras[cam.name] = {
            "fx": [round(float(cam.K[0, 0]), 3), round(true.fx, 3)],
            "fy": [round(float(cam.K[1, 1]), 3), round(true.fy, 3)],
            "cx": [round(float(cam.K[0, 2]), 3), round(true.cx, 3)],
            "cy": [round(float(cam.K[1, 2]), 3), round(true.cy, 3)],
            "focal_error_pct": round(
                100 * max(abs(cam.K[0, 0] / true.fx - 1), abs(cam.K[1, 1] / true.fy - 1)), 4
            ),
            "principal_error_px": round(float(np.hypot(cam.K[0, 2] - true.cx, cam.K[1, 2] - true.cy)), 4),
            "dist": [[round(v, 5) for v in cam.dist], [round(v, 5) for v in true.dist]],
            "position_mm": [
                [round(1000 * v, 2) for v in cam.position],
                [round(1000 * v, 2) for v in true.position],
            ],
            "rotation_error_deg": round(math.degrees(float(np.linalg.norm(cv2.Rodrigues(R_err)[0]))), 4),
            "rms_px": round(cam.rms, 4),
        }
    x, y, _ = scenario.robot.start
    cx, cy = calib.centre_of_rotation
    return {
        "views": len(run.poses),
        "rms_px": round(calib.rms, 4),
        "cameras": cameras,
        "centre_of_rotation": [[round(cx, 4), round(cy, 4)], [x, y]],
        "centre_of_rotation_error_mm": round(1000 * math.hypot(cx - x, cy - y), 3),
        "rectified_residual_px": {k: round(v, 4) for k, v in rectified_residuals(run).items()},
        "top_offset": [round(v, 5) for v in calib.top_offset],
        "optical_yaw_deg": round(math.degrees(optical_yaw(calib)), 4),
        "optical_pitch_deg": round(math.degrees(stereo_geometry(calib).tilt), 4),
    }


# -- the rig file ---------------------------------------------------------------------------------

Finite = Annotated[float, Field(allow_inf_nan=False)]
Vector3 = tuple[Finite, Finite, Finite]
Matrix3 = tuple[Vector3, Vector3, Vector3]
Size = tuple[Annotated[int, Field(ge=16, le=4096)], Annotated[int, Field(ge=16, le=4096)]]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_rotation(R: Matrix3, what: str) -> None:
    m = np.asarray(R, dtype=float)
    if np.abs(m.T @ m - np.eye(3)).max() > ROTATION_TOLERANCE or np.linalg.det(m) < 0:
        raise ValueError(f"{what} is not a rotation matrix")


def _check_intrinsics(K: Matrix3, size: tuple[int, int], what: str) -> None:
    m = np.asarray(K, dtype=float)
    if not (m[0, 0] > 0 and m[1, 1] > 0 and m[1, 0] == 0 and m[2, 0] == 0 and m[2, 1] == 0 and m[2, 2] == 1):
        raise ValueError(
            f"{what} is not an intrinsic matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
        )
    if not (0 <= m[0, 2] < size[0] and 0 <= m[1, 2] < size[1]):
        raise ValueError(
            f"{what}: the principal point ({m[0, 2]:g}, {m[1, 2]:g}) is outside the {size[0]}x{size[1]} image"
        )


class CameraFile(_Model):
    K: Matrix3
    dist: tuple[Finite, Finite, Finite, Finite, Finite]
    R_robot_camera: Matrix3
    position: Vector3
    rms: Annotated[float, Field(ge=0, allow_inf_nan=False)]


class RigFile(_Model):
    """The JSON rig file (``format`` ``spinoza-rig/1``); see :class:`RigCalibration` for the fields."""

    format: Literal["spinoza-rig/1"]
    raw_size: Size
    rectified_size: Size
    rig_seed: Annotated[int, Field(ge=0, le=2**63 - 1)]
    cameras: dict[Literal["ref", "left", "top"], CameraFile]
    R_robot_rect: Matrix3
    K_rect: Matrix3
    top_offset: tuple[Finite, Finite]
    centre_of_rotation: tuple[Finite, Finite]
    rms: Annotated[float, Field(ge=0, allow_inf_nan=False)]

    @model_validator(mode="after")
    def _consistent(self) -> RigFile:
        missing = [n for n in CAMERA_NAMES if n not in self.cameras]
        if missing:
            raise ValueError(f"cameras: missing {', '.join(missing)}")
        for name, cam in self.cameras.items():
            _check_intrinsics(cam.K, self.raw_size, f"cameras.{name}.K")
            _check_rotation(cam.R_robot_camera, f"cameras.{name}.R_robot_camera")
        _check_rotation(self.R_robot_rect, "R_robot_rect")
        _check_intrinsics(self.K_rect, self.rectified_size, "K_rect")
        ref = np.asarray(self.cameras["ref"].position)
        for name in ("left", "top"):
            b = float(np.linalg.norm(np.asarray(self.cameras[name].position) - ref))
            if not 0.01 <= b <= 2.0:
                raise ValueError(f"cameras.{name}.position: {b:.4f} m from ref, not a baseline of 0.01..2 m")
        expected = rectifying_rotation(ref, self.cameras["left"].position, self.cameras["top"].position)
        if np.abs(expected - np.asarray(self.R_robot_rect)).max() > 1e-6:
            raise ValueError("R_robot_rect does not align x and y with the cameras' baselines")
        if abs(self.top_offset[1]) < 0.5:
            raise ValueError(f"top_offset: {self.top_offset} does not shift the top view along y")
        return self


def _matrix(m: np.ndarray) -> Matrix3:
    return tuple(tuple(float(v) for v in row) for row in np.asarray(m))  # type: ignore[return-value]


def to_json(calib: RigCalibration) -> dict[str, Any]:
    model = RigFile(
        format=RIG_FORMAT,
        raw_size=calib.raw_size,
        rectified_size=calib.rectified_size,
        rig_seed=calib.rig_seed,
        cameras={
            cam.name: CameraFile(  # type: ignore[misc]
                K=_matrix(cam.K),
                dist=cam.dist,
                R_robot_camera=_matrix(cam.R_robot_camera),
                position=cam.position,
                rms=cam.rms,
            )
            for cam in calib.cameras
        },
        R_robot_rect=_matrix(calib.R_robot_rect),
        K_rect=_matrix(calib.K_rect),
        top_offset=calib.top_offset,
        centre_of_rotation=calib.centre_of_rotation,
        rms=calib.rms,
    )
    return model.model_dump(mode="json")


def from_json(data: Any, source: str = "rig file") -> RigCalibration:
    """Validate a decoded rig file; RigFileError naming the field on any problem."""
    try:
        model = RigFile.model_validate(data)
    except ValidationError as error:
        raise RigFileError(format_validation_error(source, error)) from None
    cams = tuple(
        CameraCalibration(name, np.array(c.K), c.dist, np.array(c.R_robot_camera), c.position, c.rms)
        for name in CAMERA_NAMES
        for c in [model.cameras[name]]  # type: ignore[index]
    )
    return RigCalibration(
        raw_size=model.raw_size,
        rectified_size=model.rectified_size,
        rig_seed=model.rig_seed,
        cameras=(cams[0], cams[1], cams[2]),
        R_robot_rect=np.array(model.R_robot_rect),
        K_rect=np.array(model.K_rect),
        top_offset=model.top_offset,
        centre_of_rotation=model.centre_of_rotation,
        rms=model.rms,
    )


def save_rig(path: str | Path, calib: RigCalibration) -> None:
    Path(path).write_text(json.dumps(to_json(calib), indent=2) + "\n", encoding="utf-8")


def load_rig(path: str | Path, spec: RigSpec | None = None) -> RigCalibration:
    """Load a rig file; with ``spec``, also check that it calibrates that rig (sizes and rig seed)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as error:
        raise RigFileError(f"{p}: cannot read the rig file: {error.strerror}") from None
    except UnicodeDecodeError:
        raise RigFileError(f"{p}: the rig file is not UTF-8 text") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise RigFileError(f"{p}: not valid JSON: {error.msg} at line {error.lineno}") from None
    calib = from_json(data, str(p))
    if spec is not None:
        check_fits(calib, spec, str(p))
    return calib


def check_fits(calib: RigCalibration, spec: RigSpec, source: str) -> None:
    """RigFileError when the calibration is of another rig than ``spec`` describes."""
    if calib.raw_size != tuple(spec.raw_size):
        raise RigFileError(
            f"{source}: raw_size {list(calib.raw_size)} differs from the scenario's "
            f"rig.raw_size {list(spec.raw_size)}"
        )
    if calib.rectified_size != tuple(spec.image_size):
        raise RigFileError(
            f"{source}: rectified_size {list(calib.rectified_size)} differs from the scenario's "
            f"rig.image_size {list(spec.image_size)}"
        )
    if calib.rig_seed != spec.rig_seed:
        raise RigFileError(
            f"{source}: calibrates the rig of rig_seed {calib.rig_seed}, the scenario's rig has "
            f"rig_seed {spec.rig_seed}: run spinoza calibrate"
        )
