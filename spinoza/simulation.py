"""One episode (DESIGN 1): the world, the renderer, the physics and the truth, stepping an agent.

:class:`Simulation` owns everything that knows the truth: the pymunk world, the renderer of the rig
(the ideal rectified rig, or raw distorted cameras seen through a rig file), the wheel odometry
sensor, the bump ring, the range sensors (the reference one, a laser, a sonar ring), and the run's
truth counters (distance travelled, least clearance to anything and to the walkers, wall time).
Each control period (:meth:`Simulation.step`) it asks its agent for a command, applies it to the
physics for ``dt``, and hands the agent the :class:`~spinoza.agent.Observation` of the new state:
the odometry increment, the bump ring's contacts and, every ``frame_every`` periods (2 Hz), the
rig's images rendered at the true pose (or the carried range sensor's scan). The order is the
paper's loop: the map update and re-plan follow each frame at once, and the next command follows
the new plan.

:meth:`Simulation.advance` is the same step with the command given from outside: the Gymnasium
environment (:mod:`spinoza.env`) drives it so, with no agent inside.

The scenario's timed ``events`` (move, remove or add an obstacle; jolt the robot) are truth and are
applied here, to the world, as its clock reaches them: an event of time ``T`` is applied at the end
of the first control period whose end time reaches ``T`` (within :data:`EVENT_TIME_TOLERANCE`), after that
period's physics and before its observation is rendered, so the next frame already shows the
change; an event at time 0 is applied by :meth:`Simulation.reset`, before the first frame. Events
due together are applied in list order. The agent is not told: it sees the change, or not, in its
images. An event the world refuses when its time comes (the obstacle would overlap the robot where
the robot now stands, or a REST client already deleted it) is skipped, not retried: the run goes on
and :attr:`Simulation.event_log` records it with the world's reason, as it records every applied one
(with the world's obstacle id). A skip cannot be ruled out when the file is loaded, since where the
robot will be at ``T`` depends on the run. A jolt moves the robot's true pose after the period's
odometry increment is taken, so the wheels report none of it (a jolt onto something is skipped).

The agent never sees the truth: it is given a :class:`~spinoza.agent.RobotSpec` at the start and an
observation per step, nothing else. What the simulation knows of the agent's last frame
(:attr:`Simulation.truth`) is for the metrics and the displays only.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from spinoza import calibrate
from spinoza.agent import Agent, AgentConfig, AgentState, Command, Observation, RobotSpec
from spinoza.conventions import VIEW_OFFSETS
from spinoza.geometry import Pose2, wrap_angle
from spinoza.mapping import grid
from spinoza.perception import calibration
from spinoza.perception.frames import CameraRig, RangeScan, Views
from spinoza.perception.stereo import RigGeometry
from spinoza.sim import sensors
from spinoza.sim.odometry import WheelOdometry, unicycle_increment
from spinoza.sim.render import Renderer, Rig, RigConfig, RigFrame, make_rig
from spinoza.sim.scenario import AddEvent, EventSpec, JoltEvent, MoveEvent, Scenario
from spinoza.sim.world import DT_DEFAULT, EditError, UnknownObstacleError, World

SCAN_MAX_RANGE = 20.0  # m: the reference range sensor's reach
Carried = Literal["cameras", "laser", "sonar", "ideal"]
"""What the robot carries: the trinocular rig's ``cameras``, a planar ``laser`` scanner, a ``sonar``
ring (:mod:`spinoza.sim.sensors`), or the ``ideal`` reference range sensor."""
Sensor = Literal["stereo", "binocular", "laser", "sonar", "ideal"]
"""A sensing set-up by the name ``--sensor`` takes: what the robot carries and how the agent uses it."""
SENSORS: tuple[str, ...] = get_args(Sensor)
_SENSOR_SETUPS: dict[str, tuple[Carried, Views]] = {
    "stereo": ("cameras", "trinocular"),
    "binocular": ("cameras", "binocular"),
    "laser": ("laser", "trinocular"),
    "sonar": ("sonar", "trinocular"),
    "ideal": ("ideal", "trinocular"),
}
EVENT_TIME_TOLERANCE = 1e-9  # s: the world's clock sums 25 ms substeps, so 40.0 may read 39.999999999
IDENTITY = Pose2(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SimulationConfig:
    """``dt`` (s) the physics and control period (20 Hz); ``frame_every`` control periods per stereo
    frame (2 Hz); ``carried``: what the robot senses with: ``"cameras"`` (the rig's images),
    ``"laser"`` or ``"sonar"`` (a scan of the range sensor of :mod:`spinoza.sim.sensors`, with the
    parameters of the scenario's ``sensors`` section) or ``"ideal"``, the reference range sensor's
    scan along the reference camera's columns (a reference for comparison only); with a range
    sensor the rig is still rendered, for the metrics and the displays, but the robot gets only
    the scan; ``rig_file``: the
    calibration of a raw rig (implies raw cameras; None: the shipped calibration when the scenario's
    rig is raw)."""

    dt: float = DT_DEFAULT
    frame_every: int = 10
    carried: Carried = "cameras"
    rig_file: str | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, not {self.dt!r}")
        if not (isinstance(self.frame_every, int) and self.frame_every >= 1):
            raise ValueError(f"frame_every must be an integer >= 1, not {self.frame_every!r}")
        if self.carried not in get_args(Carried):
            raise ValueError(f"carried must be one of {list(get_args(Carried))}, not {self.carried!r}")


def sensor_setup(sensor: str) -> tuple[Carried, Views]:
    """What the robot carries and the stereo views the agent matches, for a ``--sensor`` name
    (:data:`SENSORS`); a name not among them is refused, naming them."""
    if sensor not in _SENSOR_SETUPS:
        raise ValueError(f"sensor must be one of {list(SENSORS)}, not {sensor!r}")
    return _SENSOR_SETUPS[sensor]


def sensor_name(carried: str, views: str) -> str:
    """The ``--sensor`` name of what the robot carries and the views it matches."""
    if carried != "cameras":
        return carried
    return "stereo" if views == "trinocular" else "binocular"


@dataclass(frozen=True)
class EventRecord:
    """What became of ``events[index]`` of the scenario: applied (or skipped) at ``time`` (s, the
    world's clock) on the world's obstacle ``obstacle_id`` (an add's new id; None when an add was
    skipped); ``skipped`` is the world's reason when it refused the event, None when applied."""

    index: int
    time: float
    action: str
    obstacle_id: int | None
    skipped: str | None = None

    def as_dict(self) -> dict[str, object]:
        return {
            "index": self.index,
            "time": round(self.time, 3),
            "action": self.action,
            "obstacle_id": self.obstacle_id,
            "skipped": self.skipped,
        }


@dataclass(frozen=True)
class FrameTruth:
    """The truth of the frame the agent saw last, as the stereo stage saw it (rectified): the true
    depth per camera (float32[H, W], m), the reference's true disparity (float32[H, W], px, NaN
    where no surface), the true pose it was rendered from; and the rendered ``frame`` itself (raw
    images for a raw rig)."""

    depth: dict[str, np.ndarray]
    disparity: np.ndarray
    T_world_robot: Pose2
    frame: RigFrame


def rig_geometry(rig: Rig) -> RigGeometry:
    """The reference camera of the ideal ``rig`` as the stereo stage needs it."""
    ref = rig.camera("ref")
    return RigGeometry(
        fx=ref.fx,
        fy=ref.fy,
        cx=ref.cx,
        cy=ref.cy,
        baseline=rig.config.baseline,
        camera_height=ref.position[2],
        tilt=rig.config.tilt,
        camera_position=(ref.position[0], ref.position[1]),
    )


def ideal_scan(world: World, rig: Rig, T_world_robot: Pose2, resolution: float) -> RangeScan:
    """The reference range sensor: the true nearest surface along each of the reference camera's
    columns, as bearing and range from the robot's centre (robot frame)."""
    layout = ideal_layout(rig)
    pose = T_world_robot
    ox, oy = pose.apply(layout.origin[0])
    azimuth = pose.theta + layout.bearing
    distance = world.ray_distances((float(ox), float(oy)), azimuth, layout.max_range)
    valid = np.isfinite(distance)
    hits = np.column_stack([ox + distance * np.cos(azimuth), oy + distance * np.sin(azimuth)])
    bearing, rng = sensors.to_robot(pose, hits, valid)
    return RangeScan(bearing=bearing, range=rng, resolution=resolution)


def ideal_layout(rig: Rig) -> sensors.BeamLayout:
    """The ideal sensor's beams: one along each of the reference camera's columns, from the camera."""
    cam = rig.camera("ref")
    bearing = -np.arctan((np.arange(cam.width) - cam.cx) / cam.fx)
    origin = np.tile(np.asarray(cam.position[:2], dtype=np.float64), (cam.width, 1))
    return sensors.BeamLayout(bearing, origin, SCAN_MAX_RANGE)


def scan_layout(carried: str, scenario: Scenario | None) -> sensors.BeamLayout | None:
    """The beams (robot frame) of the range sensor ``carried`` with ``scenario``'s parameters (its
    ``sensors`` section, its rig for the ideal sensor); None for the cameras or without a scenario."""
    if scenario is None or carried == "cameras":
        return None
    if carried == "laser":
        return sensors.LaserConfig.from_spec(scenario.sensors.laser).layout()
    if carried == "sonar":
        return sensors.SonarConfig.from_spec(scenario.sensors.sonar).layout()
    return ideal_layout(make_rig(RigConfig.from_spec(scenario.rig)))


def require_in_world(size: tuple[float, float], x: float, y: float) -> None:
    """ValueError unless the goal (x, y) (m) lies in the world ``[0, size[0]] x [0, size[1]]``."""
    width, height = size
    if not (math.isfinite(x) and math.isfinite(y) and 0 <= x <= width and 0 <= y <= height):
        raise ValueError(f"goal ({x}, {y}) is outside the world [0, {width:g}] x [0, {height:g}]")


class Simulation:
    """One episode over a scenario (module docstring). Deterministic: the same scenario and seed, the
    same run. ``agent`` None: the commands come from outside through :meth:`advance`."""

    def __init__(
        self,
        config: SimulationConfig | None = None,
        agent: Agent | None = None,
    ) -> None:
        self.config = SimulationConfig() if config is None else config
        self.agent = agent
        self.world: World | None = None
        self.scenario: Scenario | None = None

    @classmethod
    def with_agent(
        cls, config: SimulationConfig | None = None, agent_config: AgentConfig | None = None
    ) -> Simulation:
        """A simulation stepping its own :class:`~spinoza.agent.Agent`."""
        return cls(config, Agent(agent_config))

    # -- Gymnasium-style API -------------------------------------------------------------------------
    def reset(self, scenario: Scenario, seed: int | None = None) -> Observation:
        """Start the scenario afresh; ``seed`` (default the scenario's) drives every random draw. The
        agent, if any, is reset and sees the first frame."""
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.rng = np.random.default_rng(self.seed)
        self.world = World(scenario)
        rig_config = RigConfig.from_spec(scenario.rig)
        self.rig = make_rig(rig_config)  # the ideal rig: the reference sensor's columns
        self.tables: calibration.WarpTables | None = None
        self.calibration: calibration.RigCalibration | None = None
        if scenario.rig.model == "raw" or self.config.rig_file is not None:  # a rig file implies raw cameras
            # the renderer draws the physical rig; the robot knows only its calibration (a rig file)
            rig_file = calibration.DEFAULT_RIG_FILE if self.config.rig_file is None else self.config.rig_file
            self.calibration = calibrate.load_rig(rig_file, scenario.rig)
            self.tables = calibration.warp_tables(self.calibration)
            self.renderer = calibrate.raw_renderer(rig_config, self.tables)
            camera_rig = CameraRig.from_calibration(self.calibration)
        else:
            self.renderer = Renderer(self.rig)
            camera_rig = CameraRig(rig_geometry(self.rig), dict(VIEW_OFFSETS))
        start = self.world.robot_pose()
        self.spec = RobotSpec(
            resolution=scenario.grid_resolution,
            T_odom_start=start,
            radius=scenario.robot.radius,
            max_speed=scenario.robot.max_speed,
            rig=camera_rig,
        )
        self.odometry = WheelOdometry(scenario.robot.odometry_model, self.rng)
        self.laser = sensors.LaserConfig.from_spec(scenario.sensors.laser)
        self.sonar = sensors.SonarConfig.from_spec(scenario.sensors.sonar)
        self._T_prev = start
        self.steps = 0
        self.distance_travelled = 0.0
        self.min_clearance = math.inf
        self.min_mover_clearance = math.inf  # m between the robot's disc and the nearest walker's outline
        self.wall_time = 0.0
        self.truth: FrameTruth | None = None
        self._pending_truth: FrameTruth | None = None
        self.event_log: list[EventRecord] = []
        self._next_event = 0
        self._apply_due_events()
        self._T_prev = self.world.robot_pose()  # a jolt at time 0 is not motion the wheels felt
        observation = self._observe(IDENTITY, frame=True)
        if self.agent is not None:
            self.agent.reset(self.spec)
            self._hand_over(observation)
        return observation

    def step(self) -> Observation:
        """One control period of the agent's loop: its command, the physics, its observation."""
        agent = self._require_agent()
        t0 = time.perf_counter()
        observation = self.advance(agent.command(), timed=False)
        self._hand_over(observation)
        self.wall_time += time.perf_counter() - t0
        return observation

    def _slipping_drive(self, world: World) -> Pose2 | None:
        """The motion the drive gave the wheels over the last period (robot frame) while the robot
        touches something, for the odometry's slip; None when it touches nothing (or the model has
        no slip: the contact query is skipped)."""
        if not self.odometry.model.slip or not world.contact_bearings():
            return None
        v, w = world.robot_velocity()
        return unicycle_increment(v, w, self.config.dt)

    def advance(self, command: Command, timed: bool = True) -> Observation:
        """Apply ``command`` for one control period; the observation of the new state."""
        world = self._require_world()
        t0 = time.perf_counter()
        world.step(command.v, command.w, self.config.dt)
        driven = world.robot_pose()  # before the events: the wheels feel no jolt
        self.distance_travelled += math.hypot(driven.x - self._T_prev.x, driven.y - self._T_prev.y)
        increment = self.odometry.increment(self._T_prev, driven, self._slipping_drive(world))
        self._apply_due_events()
        true_pose = world.robot_pose()
        self._T_prev = true_pose
        self.min_clearance = min(
            self.min_clearance, world.clearance((true_pose.x, true_pose.y)) - world.robot_radius
        )
        self.min_mover_clearance = min(
            self.min_mover_clearance, world.mover_clearance((true_pose.x, true_pose.y)) - world.robot_radius
        )
        self.steps += 1
        observation = self._observe(increment, frame=self.steps % self.config.frame_every == 0)
        if timed:
            self.wall_time += time.perf_counter() - t0
        return observation

    # -- views ---------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return self._require_world().time

    @property
    def T_world_robot(self) -> Pose2:  # noqa: N802 (the frame names are the point)
        return self._require_world().robot_pose()

    def agent_state(self) -> AgentState:
        return self._require_agent().state()

    def set_goal(self, x: float, y: float) -> None:
        """Send the agent to (x, y) (world m). ValueError, and nothing changes, when the point is not
        inside the world: its bounds are the simulation's to check, the robot does not know them."""
        require_in_world(self._require_world().size, x, y)
        self._require_agent().set_goal(x, y)

    def on_world(self, array: np.ndarray, fill: float | int | bool) -> np.ndarray:
        """A per-cell array of the agent's map (its grid's cells) laid over the world's truth raster
        at the grid's resolution (cell (0, 0) at the world's origin, :meth:`World.raster`), ``fill``
        where the map has no cell: how the map is compared with the truth."""
        world = self._require_world()
        occupancy = self._require_agent().grid
        res = occupancy.resolution
        width, height = world.size
        shape = (math.ceil(height / res - 1e-9), math.ceil(width / res - 1e-9))
        return grid.placed(array, occupancy.origin, res, shape, fill)

    def agent_classes(self) -> np.ndarray:
        """int8[R, C]: the agent's grid classes on the world's truth raster (:meth:`on_world`),
        unknown where its map has no cell."""
        return self.on_world(self._require_agent().classes(), grid.UNKNOWN)

    def frames(self) -> int:
        return 0 if self.agent is None else self.agent.frames

    # -- internals -----------------------------------------------------------------------------------
    def _require_world(self) -> World:
        if self.world is None:
            raise RuntimeError("call reset(scenario) first")
        return self.world

    def _require_agent(self) -> Agent:
        if self.agent is None:
            raise RuntimeError("this simulation has no agent: drive it with advance(command)")
        return self.agent

    def _apply_due_events(self) -> None:
        """Apply every scenario event whose time the world's clock has reached (module docstring)."""
        world, scenario = self._require_world(), self.scenario
        assert scenario is not None
        events = scenario.events
        due = world.time + EVENT_TIME_TOLERANCE
        while self._next_event < len(events) and events[self._next_event].time <= due:
            index = self._next_event
            self._next_event += 1
            self.event_log.append(self._apply_event(index, events[index]))

    def _apply_event(self, index: int, event: EventSpec) -> EventRecord:
        world = self._require_world()
        if isinstance(event, JoltEvent):
            forward, left, degrees = event.offset
            try:
                world.jolt_robot(forward, left, math.radians(degrees))
            except EditError as refusal:
                return EventRecord(index, world.time, event.action, None, skipped=str(refusal))
            return EventRecord(index, world.time, event.action, None)
        obstacle_id = None if isinstance(event, AddEvent) else world.scenario_obstacle_ids[event.obstacle]
        try:
            if isinstance(event, AddEvent):
                obstacle_id = world.add_obstacle(event.obstacle)
            elif isinstance(event, MoveEvent):
                assert obstacle_id is not None
                world.move_obstacle(obstacle_id, event.center, event.angle)
            else:
                assert obstacle_id is not None
                world.delete_obstacle(obstacle_id)
        except (EditError, UnknownObstacleError) as refusal:
            return EventRecord(index, world.time, event.action, obstacle_id, skipped=str(refusal))
        return EventRecord(index, world.time, event.action, obstacle_id)

    def _hand_over(self, observation: Observation) -> None:
        assert self.agent is not None
        if observation.is_frame:
            self.truth = self._pending_truth
        self.agent.observe(observation)

    def _observe(self, increment: Pose2, frame: bool) -> Observation:
        world = self._require_world()
        theta = world.robot_pose().theta
        bumps = tuple(wrap_angle(b - theta) for b in world.contact_bearings())
        if not frame:
            return Observation(world.time, increment, bumps=bumps)
        snapshot = world.snapshot()
        rendered = self.renderer.render(snapshot, self.rng)
        if self.tables is not None and self.calibration is not None:
            depth, disparity = calibrate.rectified_truth(rendered, self.tables, self.calibration)
        else:
            depth, disparity = rendered.depth, rendered.disparity
        self._pending_truth = FrameTruth(depth, disparity, rendered.T_world_robot, rendered)
        carried = self.config.carried
        if carried != "cameras":
            pose, resolution = rendered.T_world_robot, self.spec.resolution
            if carried == "laser":
                scan = sensors.laser_scan(snapshot, pose, self.laser, self.rng, resolution)
            elif carried == "sonar":
                scan = sensors.sonar_scan(snapshot, pose, self.sonar, self.rng, resolution)
            else:
                scan = ideal_scan(world, self.rig, pose, resolution)
            return Observation(world.time, increment, scan=scan, bumps=bumps)
        return Observation(world.time, increment, images=dict(rendered.images), bumps=bumps)
