"""Camera calibration and rectification (paper section 3.1; DESIGN 3, "Calibration").

Spinoza's cameras are raw: 320x240, an 80-degree class lens with strong barrel distortion, each
camera slightly misaligned (:func:`spinoza.sim.render.make_raw_rig`). This module recovers what the robot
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
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from spinoza import geometry
from spinoza.conventions import CAMERA_NAMES
from spinoza.geometry import Pose2
from spinoza.perception.calibration import (
    CameraCalibration,
    RigCalibration,
    WarpTables,
    check_fits,
    optical_yaw,
    rectify,
    rectify_points,
    rectifying_rotation,
    stereo_geometry,
)
from spinoza.perception.calibration import load_rig as load_rig_file
from spinoza.sim.render import Renderer, Rig, RigConfig, RigFrame, make_raw_rig, make_rig
from spinoza.sim.scenario import BoxSpec, RigSpec, Scenario
from spinoza.sim.world import World

SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-4)


class CalibrationError(ValueError):
    """Calibration could not be done (no target, target out of view, a degenerate fit)."""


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


def raw_renderer(rig_config: RigConfig, tables: WarpTables) -> Renderer:
    """The renderer of the physical (raw) cameras of ``rig_config`` that draws only the raw pixels
    ``tables`` read: the loop's renderer when it sees through a calibration."""
    return Renderer(make_raw_rig(dataclasses.replace(rig_config, model="raw")), needed=tables.needed)


def rectified_truth(
    raw: RigFrame, tables: WarpTables, calib: RigCalibration
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The true depth of a raw frame as the stereo stage sees it, for the metrics: the raw depth at
    each rectified pixel's centre (nearest raw pixel) times the ray's depth ratio, per camera
    (float32[H, W], m), and the reference's true disparity ``f b / Z`` (float32[H, W], px, NaN where
    no surface; b: the calibrated left baseline)."""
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
    return depth, disparity


def rectify_frame(raw: RigFrame, tables: WarpTables, calib: RigCalibration) -> RigFrame:
    """A raw frame as the stereo stage sees it: rectified images and :func:`rectified_truth`."""
    depth, disparity = rectified_truth(raw, tables, calib)
    return RigFrame(rectify(raw.images, tables), depth, disparity, raw.T_world_robot)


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


def load_rig(path: str | Path, spec: RigSpec | None = None) -> RigCalibration:
    """Load a rig file; with ``spec``, also check that it calibrates that rig (sizes and rig seed)."""
    calib = load_rig_file(path)
    if spec is not None:
        raw, rectified = spec.raw_size, spec.image_size
        check_fits(calib, (raw[0], raw[1]), (rectified[0], rectified[1]), spec.rig_seed, str(path))
    return calib
