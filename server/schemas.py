"""Request and response bodies of the REST API (DESIGN 5), apart from the core types.

Validation happens here, at the edge: every number is finite (JSON's ``NaN`` / ``Infinity`` and
overflowing literals are refused with 422), booleans are strict, sizes are bounded. What only the
world can judge (a goal outside it, an obstacle over the robot) is refused by the runner's answer.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, RootModel, StrictBool

from server.runner import PARAMS
from server.tracks import PREDICTION_TIMES, TRACKS_DESCRIPTION
from server.truth import TRUTH_DESCRIPTION
from spinoza.mapping.scan_match import MATCH_STATUSES
from spinoza.sim.scenario import ObstacleSpec

MAX_SPEED = 50.0  # simulated seconds per real second, at most
MIN_SPEED = 0.01  # and at least: slower than that is a pause
MAX_SEED = 2**32 - 1

Finite = Annotated[float, Field(allow_inf_nan=False)]


class _Request(BaseModel):
    model_config = ConfigDict(extra="forbid")


class GoalRequest(_Request):
    """A goal in world metres."""

    x: Finite
    y: Finite


class SimRequest(_Request):
    """Pause / resume the simulation and set its speed (x real time); an absent field is unchanged."""

    running: StrictBool | None = None
    speed: Annotated[float, Field(ge=MIN_SPEED, le=MAX_SPEED, allow_inf_nan=False)] | None = None


class ResetRequest(_Request):
    """Restart on a shipped scenario (by name); ``seed`` None takes the scenario's."""

    scenario: Annotated[str, Field(min_length=1, max_length=200)]
    seed: Annotated[int, Field(ge=0, le=MAX_SEED)] | None = None


class ObstacleCreate(RootModel[ObstacleSpec]):
    """An obstacle as in a scenario file: ``{"type": "box" | "circle" | "polygon" | "table", ...}``
    (README, "Scenario format"). A table is a top of ``size`` (width, depth m) whose upper surface is
    ``height`` m high (default 0.72), ``top_thickness`` m thick (0.04), on four square legs of side
    ``leg_size`` m (0.05) at its corners; the robot cannot pass under it."""


class ObstaclePatch(_Request):
    """Move an obstacle to ``center`` (m); boxes and tables also turn to ``angle`` (rad), polygons
    turn by it about their vertex mean, circles ignore it."""

    center: tuple[Finite, Finite]
    angle: Finite | None = None


def _limits(name: str) -> Any:
    """The bounds and doc of one of :data:`server.runner.PARAMS`, as a pydantic Field."""
    param = PARAMS[name]
    unit = f" ({param.unit})" if param.unit else ""
    return Field(ge=param.low, le=param.high, allow_inf_nan=False, description=param.doc + unit)


class ParamsPatch(_Request):
    """New values of the loop's tunable parameters (bounds in the schema); an absent field is unchanged."""

    alpha_max: Annotated[float, _limits("alpha_max")] | None = None
    safe_distance: Annotated[float, _limits("safe_distance")] | None = None
    confidence_threshold: Annotated[float, _limits("confidence_threshold")] | None = None
    max_range: Annotated[float, _limits("max_range")] | None = None


class Params(BaseModel):
    alpha_max: float
    safe_distance: float  # m
    confidence_threshold: float
    max_range: float  # m


class Viewer(BaseModel):
    """Where the viser view listens (its port on this host), None when the server runs without it."""

    viser_port: int | None


class Pose(BaseModel):
    x: float  # m
    y: float  # m
    theta: float  # rad, wrapped to (-pi, pi]


class Velocity(BaseModel):
    v: float  # m/s
    w: float  # rad/s


class TrackOut(BaseModel):
    """One moving thing as the ROBOT believes it is (its tracker's estimate, not the truth; the true
    walkers are ``GET /api/world/movers``). Map frame, as the map and the path (the odometry frame
    while the localiser is off)."""

    id: int = Field(description="unique in the run")
    x: float = Field(description="m, its filtered centre at `stamp`")
    y: float = Field(description="m, its filtered centre at `stamp`")
    vx: float  # m/s
    vy: float  # m/s
    radius: float  # m
    moving: bool = Field(description="it moved over its last frames (its readings mark no cell)")
    settled: bool = Field(description="seen standing for a few frames (it is predicted to stay)")
    stamp: float = Field(description="simulated s of the frame that last updated it")
    predicted: list[tuple[float, float]] = Field(
        description=f"m, its predicted centre {', '.join(f'{t:g}' for t in PREDICTION_TIMES)} s after the "
        "state's `time`"
    )


# "off": no localiser; "none": it has seen no frame yet; then the last match's (scan_match.MATCH_STATUSES)
LOCALISATION_STATUSES = ("off", "none", *MATCH_STATUSES)

LOCALISATION_DESCRIPTION = (
    "The robot's belief of where it is, not the truth (the state's `pose` is the true pose, for display): "
    "its odometry and, when its localiser runs, the odometry corrected by matching each frame's readings "
    "against the surfaces it has mapped. Frames as ROS REP-105's: map, odom and base_link (the robot). "
    "With the localiser off, `enabled` is false, the corrected pose is the odometry pose, `T_map_odom` "
    "is zeros, `status` is `off` and the match's figures are zero."
)


class LocalisationOut(BaseModel):
    """The robot's belief of its pose (not the truth), in ROS REP-105's frames map, odom and
    base_link; ``GET /api/state``'s ``localisation``."""

    enabled: bool = Field(description="whether the robot's localiser runs (false: odometry alone)")
    odometry_pose: Pose = Field(
        description="T_odom_base_link: the robot's pose as its odometry integrates it (the robot's belief)"
    )
    corrected_pose: Pose = Field(
        description="T_map_base_link = T_map_odom * T_odom_base_link: the pose the robot believes it has "
        "and maps, plans and drives at (the robot's belief); the odometry pose when the localiser is off"
    )
    T_map_odom: Pose = Field(
        description="the localiser's correction from the odom frame to the map frame (zeros when off)"
    )
    status: str = Field(
        description="the last frame's match: " + ", ".join(LOCALISATION_STATUSES) + " (off: no localiser; "
        "none: no frame seen yet; matched: the correction was updated; few_readings, no_map, poor: it was "
        "kept)"
    )
    lost: bool = Field(
        description="after poor matches in a row: the localiser searches without its odometry prior"
    )
    score: float = Field(description="the last match's mean likelihood of the readings, 0..1 (0 when off)")
    covariance: list[list[float]] | None = Field(
        description="3x3 covariance of the last match's search over (x m, y m, theta rad); null when off, "
        "before any search, or when an entry is not finite"
    )
    readings: int = Field(description="readings that took part in the last match")
    matched_frames: int = Field(description="frames whose match updated the correction")
    frames: int = Field(
        description="frames the localiser has seen since the reset: the state's `frames` (0 when off)"
    )
    failures: int = Field(
        description="times the localiser gave a search up, lost, and let the odometry's pose stand "
        "(0 when off)"
    )


class StateResponse(BaseModel):
    """The simulation as ``GET /api/state`` and ``WS /api/stream`` report it."""

    scenario: str
    seed: int
    time: float  # simulated s
    running: bool
    speed: float
    mode: str  # idle | goto | explore | done
    status: str  # moving | reached | unreachable | explored | stopped
    # why a goal was given up: goal_blocked | goal_enclosed | robot_enclosed | goal_unseen (None otherwise)
    unreachable: str | None = None
    pose: Pose  # true pose (display), heading wrapped to (-pi, pi]
    localisation: LocalisationOut = Field(description=LOCALISATION_DESCRIPTION)
    velocity: Velocity
    goal: tuple[float, float] | None
    distance_remaining: float
    path: list[tuple[float, float]]
    collisions: int
    frames: int
    tracks: list[TrackOut] = Field(description=TRACKS_DESCRIPTION)
    metrics: dict[str, Any]
    error: str | None


class ObstacleOut(BaseModel):
    id: int
    spec: dict[str, Any]


class MapResponse(BaseModel):
    """The occupancy grid's classes: ``occupancy[row][col]`` in 1 (blocked), 0 (clear), -1 (unknown);
    row 0 lies at the world's minimum y (``origin`` is cell (0, 0)'s lower-left corner, m)."""

    resolution: float
    origin: tuple[float, float]
    width: int  # columns
    height: int  # rows
    occupancy: list[list[int]]


class Message(BaseModel):
    detail: str


class TrueSolid(BaseModel):
    """One true solid seen from above: a polygon ``outline`` (m, counter-clockwise) or a circle
    (``center`` and ``radius``, m); the other fields are null. It fills the heights ``base`` to
    ``height``; a table is five solids with its obstacle id, four legs and its top."""

    kind: Literal["wall", "obstacle", "mover"]
    key: int = Field(
        description="the wall's index, the obstacle's id (as in /api/obstacles) or the mover's index"
    )
    base: float = Field(description="m: its bottom's height, 0 but for a table's top (on its legs)")
    height: float  # m
    outline: list[tuple[float, float]] | None
    center: tuple[float, float] | None
    radius: float | None


class _Truth(BaseModel):
    truth: Literal[True] = Field(
        description="Always true: this is the simulation's ground truth, for display; the robot never gets it"
    )
    description: str = Field(examples=[TRUTH_DESCRIPTION])
    scenario: str
    time: float  # simulated s
    static_key: str = Field(
        description="names this version of the walls and obstacles: it changes with every edit and reset"
    )


class TrueMovers(_Truth):
    """TRUTH, for display only: the walkers where they are now."""

    movers: list[TrueSolid]


class TrueWorld(_Truth):
    """TRUTH, for display only: the simulation's walls, static obstacles and walkers (where they are
    now). The robot never gets it: it maps from its own cameras alone."""

    size: tuple[float, float]  # m: the world spans [0, size[0]] x [0, size[1]]
    walls: list[TrueSolid]  # one rectangle per wall segment, square caps
    obstacles: list[TrueSolid]
    movers: list[TrueSolid]
