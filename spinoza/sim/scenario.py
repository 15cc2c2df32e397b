"""The scenario format (DESIGN section 4): pydantic models, validation and loading.

A scenario is a JSON file ``scenarios/NAME.json``. Everything is metres, radians and seconds in the
world frame: the world spans ``[0, size[0]] x [0, size[1]]``. Loading goes through
:func:`load_scenario`, which takes a shipped name, a ``.json`` path, or a map file (ROS map_server
``.yaml``/``.pgm``, Moving AI ``.map``; see :mod:`spinoza.sim.mapfiles`). Any problem raises
:class:`ScenarioError` whose message names the source, the field and the reason.

Decisions beyond DESIGN 4, written down here:

* A texture object may also carry ``brightness`` (0..1, the mean grey as a fraction of 255) so two
  ``blank`` surfaces can differ; ``scale`` is the side of the texture's tile in metres (each texture
  has a natural default).
* ``ceiling`` (height, texture) and ``rig`` (the camera rig, :class:`RigSpec`) are optional sections.
* ``sensors`` (optional) holds the range sensors' parameters, used when the robot carries them
  (``--sensor laser`` or ``sonar``): ``laser`` (:class:`LaserSpec`: ``fov_deg`` 180, ``step_deg``
  0.5, ``max_range`` 8 m, ``range_sigma`` 0.01 m, ``mount_height`` 0.30 m, ``forward_offset``
  0.10 m) and ``sonar`` (:class:`SonarSpec`: ``count`` 16, ``beam_width_deg`` 25, ``min_range``
  0.15 m, ``max_range`` 10 m, ``range_noise`` 0.01 of the range, ``mount_height`` 0.30 m,
  ``ring_radius`` 0.20 m, ``critical_angle_deg`` 30, ``echo_threshold`` 0.10, ``range_gate``
  0.05 m, ``sub_rays`` 25, ``bounces`` 1); what each means is :mod:`spinoza.sim.sensors`'.
* A fourth obstacle type, ``table`` (:class:`TableSpec`): ``{"type": "table", "center": [x, y],
  "size": [width, depth], "angle": 0.0, "height": 0.72, "top_thickness": 0.04, "leg_size": 0.05,
  "texture": "wood"}``, a top of ``size`` whose upper surface is ``height`` m high, on four square
  legs at its corners. Refused: a ``top_thickness`` not less than ``height``, a ``leg_size`` not less
  than half the top's smaller side (the legs would meet), sides beyond :data:`MAX_OBSTACLE_SIDE`. It
  is one obstacle (one id; it moves, turns and is deleted whole); its footprint is its top's, for
  the physics, the truth raster and placement checks alike.
* ``movers[].loop``: true walks the waypoints as a closed loop, false walks back and forth.
  ``movers[].start_after`` (s, default 0) keeps the mover standing at ``path[0]`` before it sets off;
  ``movers[].pauses`` (``[{"at": i, "duration": s}]``, one per waypoint at most) makes it stand
  ``duration`` s each time it arrives at ``path[i]``: on a loop, arriving back at ``path[0]`` ends a
  round (its pause, if any, then comes before the next round); walking back and forth, the far end
  and the waypoints between are arrived at on the way out and on the way back.
* ``events``: timed edits of the obstacles while the robot runs (:class:`MoveEvent`,
  :class:`RemoveEvent`, :class:`AddEvent`, told apart by ``action``: ``"move"``, ``"remove"``,
  ``"add"``), and jolts of the robot (:class:`JoltEvent`, ``"jolt"``: its true pose moves by an
  offset of at most :data:`MAX_JOLT` m and 180 degrees, its odometry does not), truth only: the
  robot learns of them only by seeing the world change. An event addresses a scenario obstacle by
  its index in ``obstacles`` (the file's own order, which a reader can count; the world's ids are an
  implementation detail, and REST-added obstacles have none in the file); an obstacle added by an
  event is not addressed by later events. Events are listed in time order (a file out of order is
  refused, not sorted, so the file reads as what happens); equal times are applied in list order.
  Refused: a time that is negative or not finite, an index out of range, an obstacle moved or
  removed after an earlier event removed it, a new centre outside the world, an event at time 0 that
  would land on the robot's start, more than :data:`MAX_EVENTS` events, or adds beyond
  :data:`MAX_OBSTACLES`. How they are applied (and what happens to a later one that would land on
  the robot wherever it then is) is :mod:`spinoza.simulation`'s.
* ``robot.odometry`` is the wheel odometry's error model (:class:`OdometrySpec`; ``"ideal"``, the
  default, or ``"realistic"``, :data:`REALISTIC_ODOMETRY`); ``robot.odometry_noise``
  ``[sigma_translation per metre, sigma_rotation per radian]`` its older spelling (one or the other).
* Limits: :data:`MAX_WORLD_SIDE` metres per side, coordinates within :data:`MAX_COORDINATE` m of
  the origin, :data:`MAX_GRID_CELLS` grid cells,
  :data:`MAX_OBSTACLES` obstacles, :data:`MAX_MOVERS` movers, :data:`MAX_WALL_SEGMENTS` wall segments,
  :data:`MAX_EVENTS` events, :data:`MAX_PAUSE` s for a start delay or a pause;
  a scenario file is a regular file of at most :data:`MAX_SCENARIO_BYTES` bytes, nested at most
  :data:`MAX_SCENARIO_DEPTH` deep (a device, a FIFO or a deeper file is refused with a message).
* Scale: a world of more than :data:`BUILDING_SCALE_AREA` m^2 (``size[0] * size[1]``) is
  *building-scale* (:attr:`Scenario.building_scale`: ``willow``, ``campus``). Nothing in the format
  depends on it; the lab-scale test loops and benches (every static world explored to the end, the
  rendered stereo accuracy of every world, the goal sets) skip such worlds, whose exploration takes
  thousands of simulated seconds instead of hundreds.
* Names and files: a *bare name* (no path separator, no suffix, such as ``lab``) always means the
  shipped scenario of that name, whatever the working directory holds; anything else is a file. A
  file without a suffix is named by a path (``./myworld``).
"""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from spinoza import geometry
from spinoza.validation import format_validation_error

MAX_WORLD_SIDE = 250.0
# m: the most any coordinate may be from the origin, far beyond any world's side, so that the
# validators' areas and cross products (squares of coordinates) stay finite
MAX_COORDINATE = 1e4
MAX_GRID_CELLS = 4096 * 4096
MAX_OBSTACLES = 2000
MAX_MOVERS = 100
MAX_WALL_SEGMENTS = 50_000
MAX_OBSTACLE_SIDE = 50.0
MAX_HEIGHT = 10.0
MAX_POLYGON_POINTS = 64
MAX_EVENTS = 1000
MAX_PAUSE = 3600.0  # s: a mover's start delay or one pause
MAX_SCENARIO_BYTES = 64 << 20  # a scenario at every count limit is a few MB
MAX_SCENARIO_DEPTH = 16  # the format nests 6 deep (events[].obstacle.points[])
# above it a world is building-scale: the largest lab-scale world is 16 x 10 m, Willow 54 x 58.7 m
BUILDING_SCALE_AREA = 1000.0  # m^2

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"

# pydantic needs a Literal; spinoza.sim.textures.TEXTURE_NAMES owns the list (atlas order). They are not
# tied here because importing spinoza.sim.textures pulls in numba; tests/test_scenario.py checks they agree.
TextureName = Literal[
    "plaster",
    "brick",
    "wood",
    "noise",
    "checker",
    "linoleum",
    "cloth",
    "poster",
    "stripes_h",
    "stripes_v",
    "blank",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
Unit = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE, allow_inf_nan=False)]
Point2 = tuple[Coordinate, Coordinate]
Height = Annotated[float, Field(gt=0, le=MAX_HEIGHT, allow_inf_nan=False)]
Side = Annotated[float, Field(gt=0, le=MAX_OBSTACLE_SIDE, allow_inf_nan=False)]


class ScenarioError(ValueError):
    """A scenario could not be loaded; the message names the source, the field and the reason."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TextureSpec(_Model):
    """A texture by name, with optional tile side (m), contrast and mean brightness."""

    name: TextureName
    scale: Positive | None = None
    contrast: Unit = 1.0
    brightness: Unit | None = None


def _texture(value: Any) -> Any:
    return {"name": value} if isinstance(value, str) else value


class _Textured(_Model):
    texture: TextureSpec = TextureSpec(name="plaster")

    @field_validator("texture", mode="before")
    @classmethod
    def _named_texture(cls, value: Any) -> Any:
        return _texture(value)


# a random error's sigma after one metre driven or one radian turned (its variance grows with the
# distance or the angle); at most 1 m or rad
PerUnit = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
# a systematic error, a fraction (UMBmark's E_d - 1 and E_b - 1): at most 10 %
Systematic = Annotated[float, Field(ge=-0.1, le=0.1, allow_inf_nan=False)]


class OdometrySpec(_Model):
    """``robot.odometry``: the wheel odometry's errors (:mod:`spinoza.sim.odometry`).

    ``model``: ``"ideal"`` reports the true motion (the paper's assumption; every other field must
    then be 0) or ``"drift"``. Random errors, their variance proportional to the distance driven
    (or the angle turned), so the sigma after ``d`` metres is ``sigma * sqrt(d)`` whatever the
    control rate: ``translation`` (m along the way after 1 m), ``lateral`` (m across it after 1 m),
    ``rotation_per_metre`` (rad of heading after 1 m driven), ``rotation_per_radian`` (rad after
    1 rad turned). Systematic errors (Borenstein and Feng's UMBmark terms): ``wheel_mismatch``, the
    right wheel's diameter over the left's less 1 (E_d - 1), and ``wheelbase_error``, the true
    wheelbase over the nominal ``wheelbase`` (m) less 1 (E_b - 1). ``slip``: while the robot touches
    something its wheels report the motion the drive gave them, not the body's.
    """

    model: Literal["ideal", "drift"] = "ideal"
    translation: PerUnit = 0.0
    lateral: PerUnit = 0.0
    rotation_per_metre: PerUnit = 0.0
    rotation_per_radian: PerUnit = 0.0
    wheel_mismatch: Systematic = 0.0
    wheelbase_error: Systematic = 0.0
    wheelbase: Annotated[float, Field(gt=0, le=4.0, allow_inf_nan=False)] = 0.34
    slip: bool = False

    @model_validator(mode="after")
    def _ideal_has_no_errors(self) -> OdometrySpec:
        if self.model == "ideal":
            errors = [name for name in _ODOMETRY_ERRORS if getattr(self, name)]
            if errors:
                raise ValueError(
                    f"an ideal odometry has no errors, but {', '.join(errors)} given (use model 'drift')"
                )
        return self

    @property
    def ideal(self) -> bool:
        return self.model == "ideal"


_ODOMETRY_ERRORS = (
    "translation",
    "lateral",
    "rotation_per_metre",
    "rotation_per_radian",
    "wheel_mismatch",
    "wheelbase_error",
    "slip",
)

# `"odometry": "realistic"`: a well-kept indoor differential-drive base: 2 % of the distance and
# 2 degrees per metre random (sigma after 1 m), 1 % lateral, 1 % of the angle turned, and a 0.5 %
# wheel mismatch with a 0.5 % wheelbase error (UMBmark's systematic terms; README, "Odometry")
REALISTIC_ODOMETRY = OdometrySpec(
    model="drift",
    translation=0.02,
    lateral=0.01,
    rotation_per_metre=math.radians(2.0),
    rotation_per_radian=0.01,
    wheel_mismatch=0.005,
    wheelbase_error=0.005,
    slip=True,
)


def _odometry(value: Any) -> Any:
    if value == "ideal":
        return OdometrySpec()
    if value == "realistic":
        return REALISTIC_ODOMETRY
    if isinstance(value, str):
        raise ValueError(f"odometry must be 'ideal', 'realistic' or an object, not {value!r}")
    return value


class RobotSpec(_Model):
    """``odometry``: the wheel odometry's error model (:class:`OdometrySpec`, or ``"ideal"`` /
    ``"realistic"``); ``odometry_noise`` ``[sigma per metre, sigma per radian]`` is its older
    spelling, the model ``drift`` with ``translation`` and ``rotation_per_radian`` (give one of the
    two, not both)."""

    start: tuple[Finite, Finite, Finite] = (1.0, 1.0, 0.0)
    radius: Annotated[float, Field(gt=0, le=2.0, allow_inf_nan=False)] = 0.2
    max_speed: Annotated[float, Field(gt=0, le=2.0, allow_inf_nan=False)] = 0.5
    odometry_noise: tuple[
        Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)],
        Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)],
    ] = (0.0, 0.0)
    odometry: OdometrySpec = OdometrySpec()

    @field_validator("odometry", mode="before")
    @classmethod
    def _named_odometry(cls, value: Any) -> Any:
        return _odometry(value)

    @model_validator(mode="after")
    def _one_odometry(self) -> RobotSpec:
        if any(self.odometry_noise) and not self.odometry.ideal:
            raise ValueError("give robot.odometry or robot.odometry_noise, not both")
        return self

    @property
    def odometry_model(self) -> OdometrySpec:
        """The odometry's error model, ``odometry_noise`` read as its ``drift`` equivalent."""
        translation, rotation = self.odometry_noise
        if translation or rotation:
            return OdometrySpec(model="drift", translation=translation, rotation_per_radian=rotation)
        return self.odometry


class FloorSpec(_Textured):
    texture: TextureSpec = TextureSpec(name="linoleum")
    reflectivity: Unit = 0.3


class CeilingSpec(_Textured):
    height: Height = 2.5


class RigSpec(_Model):
    """The trinocular rig (DESIGN 3); see :class:`spinoza.sim.render.RigConfig` for the meaning.

    ``model``: ``"ideal"`` (the default) renders the ideal rectified rig directly; ``"raw"`` renders
    raw, distorted, slightly misaligned cameras that the robot sees through a calibration
    (:mod:`spinoza.perception.calibration`); a rig file given to the robot (``--rig``) implies
    ``"raw"``. Raw is
    not the default yet: in ``people`` the loop causes collisions with walkers on most seeds with
    either rig (README, Calibration), and the raw rig's different frames turn the one seed the
    tests use from lucky to unlucky. ``rig_seed`` draws the misalignment: one physical rig,
    whatever the run's seed.
    """

    baseline: Annotated[float, Field(gt=0, le=1.0, allow_inf_nan=False)] = 0.10
    camera_height: Annotated[float, Field(gt=0, le=3.0, allow_inf_nan=False)] = 0.80
    tilt: Annotated[float, Field(ge=-0.6, le=0.6, allow_inf_nan=False)] = 0.0
    hfov_deg: Annotated[float, Field(ge=20, le=120, allow_inf_nan=False)] = 80.0
    image_size: tuple[Annotated[int, Field(ge=16, le=1024)], Annotated[int, Field(ge=16, le=1024)]] = (
        128,
        120,
    )
    noise_sigma: Annotated[float, Field(ge=0, le=50, allow_inf_nan=False)] = 1.5
    gains: tuple[Positive, Positive, Positive] = (1.0, 0.96, 1.04)
    forward_offset: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)] = 0.0
    supersample: Literal[1, 3, 5] = 3
    raw_supersample: Literal[1, 3, 5] = 1
    model: Literal["raw", "ideal"] = "ideal"
    raw_size: tuple[Annotated[int, Field(ge=64, le=2048)], Annotated[int, Field(ge=48, le=2048)]] = (320, 240)
    raw_focal: Annotated[float, Field(gt=10, le=5000, allow_inf_nan=False)] = 165.0
    distortion: tuple[
        Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)],
        Annotated[float, Field(ge=-0.05, le=0.05, allow_inf_nan=False)],
        Annotated[float, Field(ge=-0.05, le=0.05, allow_inf_nan=False)],
        Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)],
    ] = (-0.30, 0.09, 0.0008, -0.0006, 0.0)
    misalignment_deg: Annotated[float, Field(ge=0, le=5, allow_inf_nan=False)] = 1.0
    offset_mm: Annotated[float, Field(ge=0, le=20, allow_inf_nan=False)] = 2.0
    principal_offset_px: Annotated[float, Field(ge=0, le=20, allow_inf_nan=False)] = 4.0
    rig_seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 1


class LaserSpec(_Model):
    """``sensors.laser``: a planar laser scanner (:class:`spinoza.sim.sensors.LaserConfig`); degrees
    for the angles, metres for the rest."""

    fov_deg: Annotated[float, Field(gt=0, le=360, allow_inf_nan=False)] = 180.0
    step_deg: Annotated[float, Field(gt=0, le=45, allow_inf_nan=False)] = 0.5
    max_range: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 8.0
    range_sigma: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)] = 0.01
    mount_height: Annotated[float, Field(ge=0, le=MAX_HEIGHT, allow_inf_nan=False)] = 0.30
    forward_offset: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)] = 0.10

    @model_validator(mode="after")
    def _whole_steps(self) -> LaserSpec:
        beams = self.fov_deg / self.step_deg
        if abs(beams - round(beams)) > 1e-9:
            raise ValueError(
                f"step_deg: {self.step_deg:g} does not divide fov_deg {self.fov_deg:g} into whole steps"
            )
        return self


class SonarSpec(_Model):
    """``sensors.sonar``: a ring of sonar transducers (:class:`spinoza.sim.sensors.SonarConfig`);
    degrees for the angles, metres for the lengths, ``range_noise`` a fraction of the range."""

    count: Annotated[int, Field(ge=1, le=64)] = 16
    beam_width_deg: Annotated[float, Field(gt=0, le=90, allow_inf_nan=False)] = 25.0
    min_range: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.15
    max_range: Annotated[float, Field(gt=0, le=100, allow_inf_nan=False)] = 10.0
    range_noise: Annotated[float, Field(ge=0, le=0.5, allow_inf_nan=False)] = 0.01
    mount_height: Annotated[float, Field(ge=0, le=MAX_HEIGHT, allow_inf_nan=False)] = 0.30
    ring_radius: Annotated[float, Field(ge=0, le=2, allow_inf_nan=False)] = 0.20
    critical_angle_deg: Annotated[float, Field(ge=0, le=90, allow_inf_nan=False)] = 30.0
    echo_threshold: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.10
    range_gate: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = 0.05
    sub_rays: Annotated[int, Field(ge=1, le=201)] = 25
    bounces: Annotated[int, Field(ge=0, le=1)] = 1

    @model_validator(mode="after")
    def _consistent(self) -> SonarSpec:
        if not self.min_range < self.max_range:
            raise ValueError(f"min_range: {self.min_range:g} m must be under max_range {self.max_range:g} m")
        if self.sub_rays % 2 == 0:
            raise ValueError(f"sub_rays: must be odd (one ray on the axis), not {self.sub_rays}")
        return self


class SensorsSpec(_Model):
    """``sensors``: the range sensors' parameters (each section optional, its defaults the real
    sensor's)."""

    laser: LaserSpec = LaserSpec()
    sonar: SonarSpec = SonarSpec()


class WallSpec(_Textured):
    points: Annotated[list[Point2], Field(min_length=2)]
    thickness: Side = 0.1
    height: Height = 2.5


class BoxSpec(_Textured):
    type: Literal["box"]
    center: Point2
    size: tuple[Side, Side]
    angle: Finite = 0.0
    height: Height = 1.0


class CircleSpec(_Textured):
    type: Literal["circle"]
    center: Point2
    radius: Annotated[float, Field(gt=0, le=MAX_OBSTACLE_SIDE / 2, allow_inf_nan=False)]
    height: Height = 1.0


class PolygonSpec(_Textured):
    type: Literal["polygon"]
    points: Annotated[list[Point2], Field(min_length=3, max_length=MAX_POLYGON_POINTS)]
    height: Height = 1.0

    @field_validator("points", mode="before")
    @classmethod
    def _not_too_many(cls, points: Any) -> Any:
        # before each point is validated: a body of 45,000 points took 0.1 s to be refused
        if isinstance(points, list | tuple) and len(points) > MAX_POLYGON_POINTS:
            raise ValueError(f"a polygon has at most {MAX_POLYGON_POINTS} points, not {len(points)}")
        return points

    @field_validator("points")
    @classmethod
    def _simple(cls, points: list[Point2]) -> list[Point2]:
        poly = np.asarray(points, dtype=float)
        if not geometry.polygon_is_simple(poly):
            raise ValueError("the polygon crosses itself or has no area")
        span = poly.max(axis=0) - poly.min(axis=0)
        if float(span.max()) > MAX_OBSTACLE_SIDE:
            raise ValueError(f"the polygon is wider than {MAX_OBSTACLE_SIDE} m")
        return points


class TableSpec(_Textured):
    """A table: a top of ``size`` (width along its own x, depth along its y, m) centred on ``center``
    and turned by ``angle`` (rad, as a box), its upper surface ``height`` m above the floor and
    ``top_thickness`` m thick, on four square legs of side ``leg_size`` m standing at the top's
    corners (their outer faces flush with the top's edges) from the floor to the top's underside.
    One texture covers legs and top. :mod:`spinoza.sim.world` builds its solids and its collision
    shape (the whole footprint)."""

    type: Literal["table"]
    center: Point2
    size: tuple[Side, Side]
    angle: Finite = 0.0
    height: Height = 0.72
    top_thickness: Annotated[float, Field(gt=0, le=MAX_HEIGHT, allow_inf_nan=False)] = 0.04
    leg_size: Side = 0.05

    @model_validator(mode="after")
    def _legs_fit(self) -> TableSpec:
        if self.top_thickness >= self.height:
            raise ValueError(
                f"top_thickness: {self.top_thickness:g} m leaves no legs under a top {self.height:g} m "
                "high (it must be less than height)"
            )
        if self.leg_size >= min(self.size) / 2:
            raise ValueError(
                f"leg_size: legs of {self.leg_size:g} m at the corners of a {self.size[0]:g} x "
                f"{self.size[1]:g} m top would meet (it must be less than half the top's smaller side)"
            )
        return self


ObstacleSpec = Annotated[BoxSpec | CircleSpec | PolygonSpec | TableSpec, Field(discriminator="type")]


class MoverCircle(_Textured):
    type: Literal["circle"]
    radius: Annotated[float, Field(gt=0, le=2.0, allow_inf_nan=False)]
    height: Height = 1.7


class MoverBox(_Textured):
    type: Literal["box"]
    size: tuple[Annotated[float, Field(gt=0, le=4.0)], Annotated[float, Field(gt=0, le=4.0)]]
    height: Height = 1.0


class PauseSpec(_Model):
    """A mover stands ``duration`` s each time it arrives at ``path[at]``."""

    at: Annotated[int, Field(ge=0)]
    duration: Annotated[float, Field(gt=0, le=MAX_PAUSE, allow_inf_nan=False)]


class MoverSpec(_Model):
    """A walker: ``path`` walked at ``speed`` (``loop`` closes it, otherwise back and forth), standing
    ``start_after`` s at ``path[0]`` first and ``pauses[k].duration`` s at ``path[pauses[k].at]`` on
    every arrival there (module docstring)."""

    shape: Annotated[MoverCircle | MoverBox, Field(discriminator="type")]
    path: Annotated[list[Point2], Field(min_length=1, max_length=256)]
    speed: Annotated[float, Field(ge=0, le=3.0, allow_inf_nan=False)] = 0.4
    loop: bool = True
    start_after: Annotated[float, Field(ge=0, le=MAX_PAUSE, allow_inf_nan=False)] = 0.0
    pauses: Annotated[list[PauseSpec], Field(max_length=256)] = []

    @property
    def scheduled(self) -> bool:
        """Whether the mover ever stands still on its route (a start delay or a pause)."""
        return self.start_after > 0 or bool(self.pauses)


def obstacle_polygon(obstacle: BoxSpec | PolygonSpec | TableSpec) -> np.ndarray:
    """The obstacle's outline, counter-clockwise: float64[N, 2] (m); a table's is its top's footprint."""
    if isinstance(obstacle, BoxSpec | TableSpec):
        return geometry.box_corners(obstacle.center, obstacle.size, obstacle.angle)
    return geometry.counter_clockwise(np.asarray(obstacle.points, dtype=float))


def obstacle_center(obstacle: ObstacleSpec) -> tuple[float, float]:
    """The reference point an edit moves: a box's, table's or circle's centre, a polygon's vertex mean."""
    if isinstance(obstacle, PolygonSpec):
        c = np.asarray(obstacle.points, dtype=float).mean(axis=0)
        return float(c[0]), float(c[1])
    return obstacle.center


def moved_obstacle(spec: ObstacleSpec, center: tuple[float, float], angle: float | None) -> ObstacleSpec:
    """The obstacle moved to ``center`` (its :func:`obstacle_center`); a box or table turned to
    ``angle``, a polygon turned by it about its vertex mean, a circle unturned; None keeps the
    orientation."""
    if isinstance(spec, PolygonSpec):
        points = np.asarray(spec.points, dtype=float)
        old = points.mean(axis=0)
        local = points - old
        if angle is not None:
            c, s = math.cos(angle), math.sin(angle)
            local = local @ np.array([[c, -s], [s, c]]).T
        moved = local + np.asarray(center)
        return spec.model_copy(update={"points": [(float(x), float(y)) for x, y in moved]})
    update: dict[str, object] = {"center": (float(center[0]), float(center[1]))}
    if angle is not None and isinstance(spec, BoxSpec | TableSpec):
        update["angle"] = float(angle)
    return spec.model_copy(update=update)


def overlaps_disc(obstacle: ObstacleSpec, center: tuple[float, float], radius: float) -> bool:
    """True when the obstacle and a disc share area (a table: its footprint and the disc)."""
    if isinstance(obstacle, CircleSpec):
        return math.dist(obstacle.center, center) < obstacle.radius + radius
    return geometry.circle_overlaps_polygon(center, radius, obstacle_polygon(obstacle))


EventTime = Annotated[float, Field(ge=0, allow_inf_nan=False)]
MAX_JOLT = 2.0  # m a jolt event may move the robot along each of its axes
ObstacleIndex = Annotated[int, Field(ge=0, lt=MAX_OBSTACLES)]


class MoveEvent(_Model):
    """At ``time`` s, ``obstacles[obstacle]`` moves to ``center``; ``angle`` as ``PATCH
    /api/obstacles/{id}``: a box or table turns to it, a polygon is turned by it about its vertex
    mean, a circle ignores it; None keeps the orientation."""

    time: EventTime
    action: Literal["move"]
    obstacle: ObstacleIndex
    center: Point2
    angle: Finite | None = None


class RemoveEvent(_Model):
    """At ``time`` s, ``obstacles[obstacle]`` is taken out of the world."""

    time: EventTime
    action: Literal["remove"]
    obstacle: ObstacleIndex


class AddEvent(_Model):
    """At ``time`` s, a new obstacle (the form of ``obstacles[]``) is put into the world."""

    time: EventTime
    action: Literal["add"]
    obstacle: ObstacleSpec


class JoltEvent(_Model):
    """At ``time`` s, a kidnap-like jolt: the robot's true pose moves by ``offset`` (forward m, left m,
    counter-clockwise degrees, in its own frame then), as if knocked or carried; its wheels feel none
    of it, so its odometry does not either (issue 13's test of localisation)."""

    time: EventTime
    action: Literal["jolt"]
    offset: tuple[
        Annotated[float, Field(ge=-MAX_JOLT, le=MAX_JOLT, allow_inf_nan=False)],
        Annotated[float, Field(ge=-MAX_JOLT, le=MAX_JOLT, allow_inf_nan=False)],
        Annotated[float, Field(ge=-180.0, le=180.0, allow_inf_nan=False)],
    ]


EventSpec = Annotated[MoveEvent | RemoveEvent | AddEvent | JoltEvent, Field(discriminator="action")]


class Scenario(_Model):
    """A whole world: geometry, robot, rig. Validated as a unit (see the module docstring for limits)."""

    name: Annotated[str, Field(min_length=1, max_length=100)]
    description: str = ""
    size: tuple[
        Annotated[float, Field(gt=0, le=MAX_WORLD_SIDE, allow_inf_nan=False)],
        Annotated[float, Field(gt=0, le=MAX_WORLD_SIDE, allow_inf_nan=False)],
    ]
    grid_resolution: Annotated[float, Field(ge=0.01, le=1.0, allow_inf_nan=False)] = 0.05
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    robot: RobotSpec = RobotSpec()
    floor: FloorSpec = FloorSpec()
    ceiling: CeilingSpec = CeilingSpec()
    rig: RigSpec = RigSpec()
    sensors: SensorsSpec = SensorsSpec()
    walls: Annotated[list[WallSpec], Field(max_length=MAX_WALL_SEGMENTS)] = []
    obstacles: Annotated[list[ObstacleSpec], Field(max_length=MAX_OBSTACLES)] = []
    movers: Annotated[list[MoverSpec], Field(max_length=MAX_MOVERS)] = []
    events: Annotated[list[EventSpec], Field(max_length=MAX_EVENTS)] = []

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        width, height = self.size
        cells = math.ceil(width / self.grid_resolution) * math.ceil(height / self.grid_resolution)
        if cells > MAX_GRID_CELLS:
            raise ValueError(
                f"size: the world needs {cells} grid cells at {self.grid_resolution} m, "
                f"more than the limit of {MAX_GRID_CELLS}"
            )
        segments = sum(len(w.points) - 1 for w in self.walls)
        if segments > MAX_WALL_SEGMENTS:
            raise ValueError(f"walls: {segments} wall segments, more than the limit of {MAX_WALL_SEGMENTS}")
        x, y, _ = self.robot.start
        r = self.robot.radius
        if not (r <= x <= width - r and r <= y <= height - r):
            raise ValueError(
                f"robot.start: ({x}, {y}) with radius {r} m is outside the world [0, {width}] x [0, {height}]"
            )
        for i, wall in enumerate(self.walls):
            # bounding-box pre-filter: a segment's rectangle lies within thickness / sqrt(2) of its
            # points' bbox (square caps), so a wall whose bbox grown by that is farther than r is skipped
            pts = wall.points
            reach = r + wall.thickness * 0.7072
            if (
                min(p[0] for p in pts) - reach > x
                or max(p[0] for p in pts) + reach < x
                or min(p[1] for p in pts) - reach > y
                or max(p[1] for p in pts) + reach < y
            ):
                continue
            for rect in geometry.wall_rectangles(wall.points, wall.thickness):
                if geometry.circle_overlaps_polygon((x, y), r, rect):
                    raise ValueError(f"robot.start: the robot at ({x}, {y}) overlaps walls[{i}]")
        for i, obstacle in enumerate(self.obstacles):
            cx, cy = obstacle_center(obstacle)
            if not (0 <= cx <= width and 0 <= cy <= height):
                raise ValueError(f"obstacles[{i}]: its centre ({cx}, {cy}) is outside the world")
            if overlaps_disc(obstacle, (x, y), r):
                raise ValueError(
                    f"robot.start: the robot at ({x}, {y}) overlaps obstacles[{i}] ({obstacle.type})"
                )
        for i, mover in enumerate(self.movers):
            for px, py in mover.path:
                if not (0 <= px <= width and 0 <= py <= height):
                    raise ValueError(f"movers[{i}].path: waypoint ({px}, {py}) is outside the world")
            paused: set[int] = set()
            for k, pause in enumerate(mover.pauses):
                if pause.at >= len(mover.path):
                    raise ValueError(
                        f"movers[{i}].pauses[{k}].at: the path has {len(mover.path)} waypoints "
                        f"(0 to {len(mover.path) - 1}), not {pause.at}"
                    )
                if pause.at in paused:
                    raise ValueError(f"movers[{i}].pauses[{k}].at: waypoint {pause.at} already has a pause")
                paused.add(pause.at)
        self._check_events()
        return self

    @property
    def building_scale(self) -> bool:
        """Whether the world is building-scale: its area ``size[0] * size[1]`` exceeds
        :data:`BUILDING_SCALE_AREA` m^2 (module docstring)."""
        return self.size[0] * self.size[1] > BUILDING_SCALE_AREA

    @property
    def static(self) -> bool:
        """Whether nothing in the world moves: no movers and no events that edit the obstacles."""
        return not self.movers and all(isinstance(event, JoltEvent) for event in self.events)

    def _check_events(self) -> None:
        width, height = self.size
        removed: dict[int, int] = {}  # obstacle index -> the event that removed it
        added = 0
        for k, event in enumerate(self.events):
            if k and event.time < (before := self.events[k - 1].time):
                raise ValueError(
                    f"events[{k}].time: {event.time:g} s is before events[{k - 1}]'s {before:g} s "
                    "(list the events in time order)"
                )
            if isinstance(event, JoltEvent):
                continue  # where the robot then is, the simulation sees (it skips a jolt into something)
            if isinstance(event, AddEvent):
                added += 1
                if len(self.obstacles) + added > MAX_OBSTACLES:
                    raise ValueError(
                        f"events[{k}].obstacle: the world would hold more than {MAX_OBSTACLES} obstacles"
                    )
                cx, cy = obstacle_center(event.obstacle)
                if not (0 <= cx <= width and 0 <= cy <= height):
                    raise ValueError(f"events[{k}].obstacle: its centre ({cx}, {cy}) is outside the world")
                self._clear_of_the_start(k, event, event.obstacle)
                continue
            index = event.obstacle
            if index >= len(self.obstacles):
                raise ValueError(
                    f"events[{k}].obstacle: no obstacles[{index}] (the scenario has {len(self.obstacles)} "
                    f"obstacles: 0 to {len(self.obstacles) - 1})"
                    if self.obstacles
                    else f"events[{k}].obstacle: no obstacles[{index}] (the scenario has no obstacles)"
                )
            if index in removed:
                raise ValueError(
                    f"events[{k}].obstacle: obstacles[{index}] was removed by events[{removed[index]}]"
                )
            if isinstance(event, RemoveEvent):
                removed[index] = k
                continue
            cx, cy = event.center
            if not (0 <= cx <= width and 0 <= cy <= height):
                raise ValueError(f"events[{k}].center: ({cx}, {cy}) is outside the world")
            self._clear_of_the_start(
                k, event, moved_obstacle(self.obstacles[index], event.center, event.angle)
            )

    def _clear_of_the_start(self, k: int, event: EventSpec, placed: ObstacleSpec) -> None:
        """An event at time 0 applies before the robot moves: refuse one that lands on its start (a later
        one meets the robot wherever the run has taken it, and the simulation skips it then)."""
        x, y, _ = self.robot.start
        if event.time == 0 and overlaps_disc(placed, (x, y), self.robot.radius):
            raise ValueError(
                f"events[{k}]: at time 0 the obstacle would overlap the robot at its start ({x}, {y})"
            )


def parse_scenario(data: Any, source: str = "scenario") -> Scenario:
    """Validate a decoded JSON object as a scenario; :class:`ScenarioError` on any problem."""
    try:
        return Scenario.model_validate(data)
    except ValidationError as error:
        raise ScenarioError(format_validation_error(source, error)) from None


def shipped_scenarios() -> list[str]:
    """Names of the scenarios in ``scenarios/``, sorted."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.json"))


def is_bare_name(text: str) -> bool:
    """Whether ``text`` names a shipped scenario rather than a file: no path separator, no suffix."""
    has_separator = "/" in text or os.sep in text
    return bool(text) and not has_separator and not Path(text).suffix and text not in (".", "..")


def _read_file(path: Path) -> bytes:
    """The bytes of a regular file of at most :data:`MAX_SCENARIO_BYTES`; ScenarioError otherwise.

    Opened non-blocking, so that a FIFO answers at once (refused) instead of waiting for a writer, and
    read with a bound, so that ``/dev/zero`` cannot fill the memory."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read: {error.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise ScenarioError(f"{path}: cannot read: Is a directory")
        if not stat.S_ISREG(mode):
            raise ScenarioError(f"{path}: not a regular file")
        with os.fdopen(os.dup(fd), "rb") as file:
            data = file.read(MAX_SCENARIO_BYTES + 1)
    finally:
        os.close(fd)
    if len(data) > MAX_SCENARIO_BYTES:
        raise ScenarioError(f"{path}: larger than the limit of {MAX_SCENARIO_BYTES} bytes")
    return data


def _depth(value: Any) -> int:
    """The nesting depth of decoded JSON, counted without recursion."""
    deepest = 0
    stack: list[tuple[Any, int]] = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            deepest = max(deepest, depth + 1)
            stack.extend((child, depth + 1) for child in (item.values() if isinstance(item, dict) else item))
    return deepest


def load_scenario(name_or_path: str | Path, resolution: float | None = None) -> Scenario:
    """Load a shipped scenario by name, a ``.json`` file, or a map file.

    A bare name (:func:`is_bare_name`: ``lab``) is always the shipped scenario, never a file or folder
    of the working directory that happens to share its name; a path (``./lab``, ``worlds/lab.json``)
    is a file. ``resolution`` (m per map pixel or cell) overrides or supplies the scale of a map file:
    it is required for a ``.pgm`` without its ``.yaml`` and defaults to 0.5 m for Moving AI ``.map``
    files.
    """
    from spinoza.sim import mapfiles  # map files build scenarios; imported lazily to keep the cycle one-way

    text = str(name_or_path)
    path = Path(text)
    suffix = path.suffix.lower()
    if is_bare_name(text):
        path = SCENARIO_DIR / f"{text}.json"
        if not path.is_file():
            names = ", ".join(shipped_scenarios())
            raise ScenarioError(
                f"{text}: no such scenario (shipped: {names}); name a file by its path: ./{text}"
            )
    elif suffix in mapfiles.MAP_SUFFIXES:  # it refuses what is not a regular file itself
        return mapfiles.load_map_scenario(path, resolution=resolution)
    data = _read_file(path)
    try:
        raw = data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {error.start} cannot be decoded)") from None
    try:
        decoded = json.loads(raw)
    except json.JSONDecodeError as error:
        raise ScenarioError(f"{path}: not valid JSON: {error.msg} at line {error.lineno}") from None
    except RecursionError:
        raise ScenarioError(f"{path}: nested deeper than {MAX_SCENARIO_DEPTH} levels") from None
    if _depth(decoded) > MAX_SCENARIO_DEPTH:
        raise ScenarioError(f"{path}: nested deeper than {MAX_SCENARIO_DEPTH} levels")
    return parse_scenario(decoded, str(path))
