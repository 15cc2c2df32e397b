"""The robot's calibration and rectification (paper section 3.1; DESIGN 3, "Calibration").

What the robot knows of its raw cameras, recovered from images of a checkerboard by
:mod:`spinoza.calibrate`: :class:`RigCalibration` (intrinsics, distortion, extrinsics, the shared
rectifying rotation), the warp tables that turn the raw 320x240 images into the 128x120 rectified
images the stereo stage matches (:func:`warp_tables`, :func:`rectify`), the stereo geometry of the
rectified reference camera, and the JSON rig file it is saved in (:func:`save_rig`, :func:`load_rig`),
checked by pydantic; a bad file raises :class:`RigFileError` naming the field. :data:`DEFAULT_RIG_FILE`
is the shipped calibration of the default rig (``rig_seed`` 1), produced by ``spinoza calibrate``.

One rectifying rotation is shared by the three cameras: x along the left baseline (ref minus left),
y along the top baseline made orthogonal to x, z = x cross y. Both baselines then lie in the image
plane, the left pair's epipolar lines are rows exactly and the top pair's are columns up to the
baselines' non-orthogonality, which :attr:`RigCalibration.top_offset` records.

Part of the agent: it imports nothing of the simulation.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from spinoza.conventions import CAMERA_NAMES
from spinoza.perception.stereo import RigGeometry
from spinoza.validation import format_validation_error

DEFAULT_RIG_FILE = Path(__file__).resolve().parents[2] / "scenarios" / "rigs" / "default.json"
RIG_FORMAT: Literal["spinoza-rig/1"] = "spinoza-rig/1"
WARP_FACTOR = 3  # rectified sub-samples per pixel side before area averaging (odd: one sits on the centre)
ROTATION_TOLERANCE = 1e-6  # |R^T R - I| allowed in a rig file's rotations


class RigFileError(ValueError):
    """A rig file is missing, unreadable, malformed or does not fit the scenario's rig."""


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
    :data:`~spinoza.sim.render.CAMERA_NAMES`; ``R_robot_rect`` float64[3, 3] the shared rectified axes in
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


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def rectifying_rotation(ref: ArrayLike, left: ArrayLike, top: ArrayLike) -> np.ndarray:
    """R_robot_rect float64[3, 3] from the optical centres (m, robot frame): x along ref - left,
    y along ref - top made orthogonal to x, z = x cross y (forward, for Spinoza's layout)."""
    x = _unit(np.subtract(ref, left))
    v = np.subtract(ref, top)
    y = _unit(v - (v @ x) * x)
    return np.column_stack([x, y, np.cross(x, y)])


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
    (:class:`spinoza.sim.render.Renderer`). ``size`` is the rectified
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


def rectify(images: dict[str, np.ndarray], tables: WarpTables) -> dict[str, np.ndarray]:
    """The raw uint8 images, warped and area-averaged to the rectified size."""
    out = {}
    for name, image in images.items():
        m1, m2 = tables.maps[name]
        big = cv2.remap(image, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        out[name] = cv2.resize(big, tables.size, interpolation=cv2.INTER_AREA)
    return out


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


def load_rig(path: str | Path) -> RigCalibration:
    """Load a rig file; RigFileError naming the problem."""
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
    return from_json(data, str(p))


def check_fits(
    calib: RigCalibration,
    raw_size: tuple[int, int],
    rectified_size: tuple[int, int],
    rig_seed: int,
    source: str,
) -> None:
    """RigFileError when the calibration is of another rig than the one described (sizes in px as
    (width, height), and the rig's serial number)."""
    if calib.raw_size != tuple(raw_size):
        raise RigFileError(
            f"{source}: raw_size {list(calib.raw_size)} differs from the rig's raw_size {list(raw_size)}"
        )
    if calib.rectified_size != tuple(rectified_size):
        raise RigFileError(
            f"{source}: rectified_size {list(calib.rectified_size)} differs from the rig's "
            f"image_size {list(rectified_size)}"
        )
    if calib.rig_seed != rig_seed:
        raise RigFileError(
            f"{source}: calibrates the rig of rig_seed {calib.rig_seed}, the scenario's rig has "
            f"rig_seed {rig_seed}: run spinoza calibrate"
        )
