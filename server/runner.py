"""The runner: one :class:`~spinoza.simulation.Simulation` and its agent stepped in one background thread
at real time x speed.

Everything that changes the simulation (REST, later viser) goes through :meth:`Runner.submit`: a small
command object on one queue, applied by the thread between steps, answered through the command's
``Future``. Readers never touch the robot: they read :meth:`Runner.snapshot`, plain data copied under a
lock after every step, and :meth:`Runner.image_png` / :meth:`Runner.map_grid`, built from the
immutable outputs (grid, frame, wave) the thread last published.

An expected refusal (a goal outside the world, an edit the world refuses, an unknown obstacle or
scenario, parameters out of bounds) is answered to its caller and changes nothing. A command whose
future was cancelled before the thread took it (its caller gave up: REST answered 503) is skipped:
taking and cancelling go through the future's lock, so exactly one of them happens. Anything else
that raises, in a command or in a step, is caught: its message goes into the state's ``error`` and
the simulation pauses; the thread and the server go on.
"""

from __future__ import annotations

import collections
import dataclasses
import json
import math
import queue
import threading
import time
import traceback
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from server import figures, tracks
from spinoza import imageio
from spinoza.agent import AgentConfig, AgentState, Mode
from spinoza.geometry import Pose2
from spinoza.mapping.costmap import Costmap
from spinoza.mapping.grid import GridConfig, OccupancyGrid
from spinoza.metrics import Monitor
from spinoza.navigation.planning import PlannerConfig
from spinoza.perception.frames import Perception
from spinoza.sim.render import Rig
from spinoza.sim.scenario import ObstacleSpec, Scenario, ScenarioError, load_scenario, shipped_scenarios
from spinoza.sim.world import EditError, UnknownObstacleError, WorldSnapshot
from spinoza.simulation import FrameTruth, Simulation, SimulationConfig

METRICS_PERIOD = 0.5  # wall s between Monitor.summary calls (it rasterises the truth)
SPEED_WINDOW = 5.0  # wall s over which the achieved real-time factor is measured
MAX_LAG = 0.25  # wall s the loop may fall behind real time before it gives up catching up
IDLE_WAIT = 0.1  # wall s a paused loop waits for a command
IMAGE_NAMES = ("ref", "left", "top", "depth", "planar", "distance", "cost")
FIGURE_NAMES = ("depth", "distance", "cost")  # shown as figures with a colour bar (server.figures)
REFUSALS = (ValueError, EditError, UnknownObstacleError, ScenarioError)  # answered, nothing changes


# -- commands ----------------------------------------------------------------------------------------
@dataclass
class Command:
    """Base of the commands; ``future`` gets the answer (or the refusal)."""

    future: Future[Any] = field(default_factory=Future, init=False, repr=False, compare=False)


@dataclass
class SetGoal(Command):
    x: float
    y: float


@dataclass
class ClearGoal(Command):
    """Forget the goal (stops a goto; an exploration goes on)."""


@dataclass
class Explore(Command):
    pass


@dataclass
class Stop(Command):
    pass


@dataclass
class SetSim(Command):
    running: bool | None = None
    speed: float | None = None


@dataclass
class Reset(Command):
    scenario: str | Scenario
    seed: int | None = None


@dataclass
class AddObstacle(Command):
    spec: ObstacleSpec


@dataclass
class MoveObstacle(Command):
    obstacle_id: int
    center: tuple[float, float]
    angle: float | None = None


@dataclass
class DeleteObstacle(Command):
    obstacle_id: int


@dataclass
class SetParams(Command):
    """New values of some :data:`PARAMS` (by name); the others are unchanged."""

    values: dict[str, float]


@dataclass
class _Close(Command):
    pass


# -- the tunable parameters ----------------------------------------------------------------------
@dataclass(frozen=True)
class Param:
    """One parameter of the loop that REST and viser may change mid-run, with its bounds and units."""

    name: str
    low: float
    high: float
    step: float
    unit: str
    doc: str


PARAMS = {
    p.name: p
    for p in (
        # the planner takes alpha_max >= 1 (1: shortest paths, no repulsion)
        Param("alpha_max", 1.0, 30.0, 0.5, "", "planner: weight of the obstacle term (the paper's alpha)"),
        Param("safe_distance", 0.2, 2.0, 0.05, "m", "planner: distance beyond which obstacles cost nothing"),
        Param("confidence_threshold", 0.0, 1.0, 0.05, "", "stereo: minimum 1 - S_min / S_blank"),
        Param("max_range", 0.5, 6.0, 0.1, "m", "grid: ranges beyond this update nothing"),
    )
}


def params_of(config: AgentConfig) -> dict[str, float]:
    """The current values of :data:`PARAMS` in ``config``."""
    return {
        "alpha_max": config.alpha_max,
        "safe_distance": config.safe_distance,
        "confidence_threshold": config.stereo.confidence_threshold,
        "max_range": config.grid.max_range,
    }


def with_params(config: AgentConfig, values: dict[str, float]) -> AgentConfig:
    """``config`` with some :data:`PARAMS` changed; ValueError naming a parameter that is unknown or
    out of its bounds (nothing is changed then)."""
    for name, value in values.items():
        param = PARAMS.get(name)
        if param is None:
            raise ValueError(f"{name}: no such parameter (known: {', '.join(PARAMS)})")
        if not (math.isfinite(value) and param.low <= value <= param.high):
            raise ValueError(f"{name} must lie in [{param.low}, {param.high}], not {value!r}")
    merged = {**params_of(config), **values}
    return dataclasses.replace(
        config,
        alpha_max=merged["alpha_max"],
        safe_distance=merged["safe_distance"],
        stereo=dataclasses.replace(config.stereo, confidence_threshold=merged["confidence_threshold"]),
        grid=dataclasses.replace(config.grid, max_range=merged["max_range"]),
    )


@dataclass(frozen=True)
class Published:
    """The immutable outputs of the agent and the simulation the readers may use (never the objects
    themselves)."""

    grid: OccupancyGrid
    grid_config: GridConfig
    resolution: float
    costmap: Costmap  # the agent's costmap of this frame (the distance field is its clearance)
    perception: Perception | None
    wave: np.ndarray | None
    fx_baseline: float  # f b (px m): depth = f b / disparity
    rig: Rig  # the robot's cameras (robot frame)
    world: WorldSnapshot  # the truth, for display only
    truth: FrameTruth | None  # the truth of the agent's last frame, for display only
    planner_config: PlannerConfig
    wave_kind: str | None  # "goal" (the planner's wave), "explore" (the explorer's) or None (no wave)
    scenario: str  # the scenario's name


def plain(value: Any) -> Any:
    """JSON-ready copy: tuples to lists, numpy scalars to Python, non-finite floats to None."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def pose_json(pose: Pose2) -> dict[str, float]:
    """A pose as plain JSON ``{"x", "y", "theta"}`` (m, m, rad), its heading wrapped to (-pi, pi]."""
    wrapped = pose.wrapped()
    return {"x": float(wrapped.x), "y": float(wrapped.y), "theta": float(wrapped.theta)}


def localisation_json(state: AgentState) -> dict[str, Any]:
    """The ``localisation`` of the state (:class:`server.schemas.LocalisationOut`): the robot's belief
    of where it is, never the truth, in ROS REP-105's frames (map, odom, base_link).

    ``odometry_pose`` is ``T_odom_robot`` (the odometry integrated), ``corrected_pose`` is
    ``T_map_robot`` (where the robot believes it is and maps), ``T_map_odom`` the correction between
    them. With the localiser off the agent reports ``T_map_robot`` as ``T_odom_robot`` and
    ``T_map_odom`` as the identity, so the poses are equal and the correction zeros; ``status`` is
    ``"off"`` and the match's figures are zero. The covariance (x m, y m, theta rad) is None unless
    all of its entries are finite (it is NaN before any search ran).
    """
    report = state.localisation
    poses = {
        "odometry_pose": pose_json(state.T_odom_robot),
        "corrected_pose": pose_json(state.T_map_robot),
        "T_map_odom": pose_json(state.T_map_odom),
    }
    if report is None:
        off = {"status": "off", "lost": False, "score": 0.0, "covariance": None}
        counts = {"readings": 0, "matched_frames": 0, "frames": 0, "failures": 0}
        return {"enabled": False, **poses, **off, **counts}
    covariance = np.asarray(report.covariance, dtype=np.float64)
    finite = covariance.shape == (3, 3) and bool(np.isfinite(covariance).all())
    return {
        "enabled": True,
        **poses,
        "status": str(report.status),
        "lost": bool(report.lost),
        "score": float(report.score),
        "covariance": covariance.tolist() if finite else None,
        "readings": int(report.readings),
        "matched_frames": int(report.matched_frames),
        "frames": int(report.frames),
        "failures": int(report.failures),
    }


class Runner:
    """Owns one robot and its thread. ``scenario`` is a shipped name, a file, or a Scenario."""

    def __init__(
        self,
        scenario: str | Scenario = "lab",
        seed: int | None = None,
        speed: float = 1.0,
        config: AgentConfig | None = None,
        sim_config: SimulationConfig | None = None,
    ) -> None:
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be a positive number, not {speed!r}")
        self.sim = Simulation.with_agent(sim_config, config)
        self.agent = self.sim.agent
        assert self.agent is not None
        self._scenarios: dict[str, Scenario] = {}
        self._scenario = self._resolve(scenario)  # fails here, before any thread, on a bad scenario
        self._seed = seed
        self.speed = float(speed)
        self.running = True
        self.error: str | None = None
        self._queue: queue.Queue[Command] = queue.Queue()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._closed = False
        self._deadline = 0.0
        self._monitor = Monitor()
        self._metrics: dict[str, Any] = {}
        self._metrics_at = -math.inf
        self._outcome: tuple[Any, ...] | None = None  # (mode, status, goal) the metrics were taken at
        self._speed_samples: collections.deque[tuple[float, float]] = collections.deque()
        self._snapshot: dict[str, Any] = {}
        self._snapshot_json: bytes | None = None
        self._published: Published | None = None
        self._obstacles: dict[int, ObstacleSpec] = {}
        self._params = params_of(self.agent.config)

    # -- life cycle ----------------------------------------------------------------------------------
    def start(self) -> None:
        """Reset the robot on the scenario (in the caller, so the state is valid at once) and start the
        thread."""
        if self._thread is not None:
            raise RuntimeError("the runner is already started")
        self._reset(self._scenario, self._seed)
        self._deadline = time.monotonic()
        self._thread = threading.Thread(target=self._loop, name="spinoza-runner", daemon=True)
        self._thread.start()

    def close(self, timeout: float = 5.0) -> None:
        """Stop the thread and wait for it; commands still queued are cancelled."""
        if self._closed:
            return
        self._closed = True
        self._queue.put(_Close())
        if self._thread is not None:
            self._thread.join(timeout)
        while True:
            try:
                self._queue.get_nowait().future.cancel()
            except queue.Empty:
                break

    def submit(self, cmd: Command) -> Future[Any]:
        """Queue ``cmd`` for the thread; its future gets the answer or the refusal."""
        if self._closed or self._thread is None:
            cmd.future.set_exception(RuntimeError("the simulation is not running"))
        else:
            self._queue.put(cmd)
        return cmd.future

    # -- readers (any thread) ------------------------------------------------------------------------
    def snapshot(self) -> dict[str, Any]:
        """The latest state as plain JSON-ready data (a copy)."""
        with self._lock:
            return dict(self._snapshot)

    def snapshot_json(self) -> bytes:
        """:meth:`snapshot` as JSON bytes, encoded once per published state however many clients
        poll it (the hot path of ``GET /api/state``)."""
        with self._lock:
            if self._snapshot_json is None:
                self._snapshot_json = json.dumps(self._snapshot, separators=(",", ":")).encode()
            return self._snapshot_json

    def metrics(self) -> dict[str, Any]:
        with self._lock:
            return dict(self._metrics)

    def obstacles(self) -> dict[int, ObstacleSpec]:
        with self._lock:
            return dict(self._obstacles)

    def params(self) -> dict[str, float]:
        """The current values of :data:`PARAMS`."""
        with self._lock:
            return dict(self._params)

    def published(self) -> Published:
        with self._lock:
            assert self._published is not None, "start() the runner first"
            return self._published

    def image(self, name: str) -> np.ndarray:
        """One image of the last frame (:data:`IMAGE_NAMES`), uint8 grey; KeyError for another name."""
        if name not in IMAGE_NAMES:
            raise KeyError(name)
        return _image(name, self.published())

    def image_png(self, name: str) -> bytes:
        """PNG bytes of what the dashboard shows (:func:`display_image`): the fields as figures with a
        colour bar, the other images as :meth:`image`."""
        if name not in IMAGE_NAMES:
            raise KeyError(name)
        image = display_image(name, self.published())
        ok, encoded = cv2.imencode(".png", image)
        if not ok:
            raise RuntimeError(f"cannot encode the {name} image")
        return encoded.tobytes()

    # -- the thread ----------------------------------------------------------------------------------
    def _loop(self) -> None:
        while True:
            # never wait longer than IDLE_WAIT, so that commands are taken even at a crawling speed
            wait = min(max(0.0, self._deadline - time.monotonic()), IDLE_WAIT) if self.running else IDLE_WAIT
            try:
                cmd: Command | None = self._queue.get(timeout=wait)
            except queue.Empty:
                cmd = None
            if isinstance(cmd, _Close):
                cmd.future.set_result(None)
                return
            try:
                if cmd is not None:
                    self._apply(cmd)
                    continue  # every queued command before the next step
                if self.running and time.monotonic() >= self._deadline:
                    self._step()
            except Exception as error:  # never let the thread die
                self._fail("runner", error)

    def _step(self) -> None:
        try:
            self.sim.step()
            self._monitor.observe(self.sim)
        except Exception as error:
            self._fail("step", error)
            return
        now = time.monotonic()
        self._deadline = max(self._deadline + self.sim.config.dt / self.speed, now - MAX_LAG)
        self._publish()

    def _apply(self, cmd: Command) -> None:
        if not cmd.future.set_running_or_notify_cancel():
            return
        result: Any = None
        failure: BaseException | None = None
        try:
            result = self._execute(cmd)
        except REFUSALS as refusal:
            failure = refusal
        except Exception as error:
            self._fail(type(cmd).__name__, error)
            failure = error
        try:
            # publish before answering: the caller reads the snapshot as soon as it has its answer
            self._publish(force_metrics=isinstance(cmd, Reset))
        finally:
            if failure is None:
                cmd.future.set_result(result)
            else:
                cmd.future.set_exception(failure)

    def _execute(self, cmd: Command) -> Any:
        agent = self.agent
        world = self.sim.world
        assert world is not None and agent is not None
        match cmd:
            case SetGoal(x=x, y=y):
                self.sim.set_goal(x, y)
            case ClearGoal():
                if agent.mode == Mode.GOTO:
                    agent.stop()
            case Explore():
                agent.start_exploring()
            case Stop():
                agent.stop()
            case SetSim(running=running, speed=speed):
                if speed is not None:
                    if not (math.isfinite(speed) and speed > 0):
                        raise ValueError(f"speed must be a positive number, not {speed!r}")
                    self.speed = float(speed)
                if running is not None:
                    if running and not self.running:
                        self.error = None
                        self._deadline = time.monotonic()
                    self.running = bool(running)
            case Reset(scenario=scenario, seed=seed):
                self._reset(self._resolve(scenario), seed)
            case AddObstacle(spec=spec):
                return world.add_obstacle(spec)
            case MoveObstacle(obstacle_id=obstacle_id, center=center, angle=angle):
                return world.move_obstacle(obstacle_id, center, angle)
            case DeleteObstacle(obstacle_id=obstacle_id):
                return world.delete_obstacle(obstacle_id)
            case SetParams(values=values):
                self._configure(with_params(agent.config, values))
                return params_of(agent.config)
            case _:
                raise TypeError(f"unknown command {cmd!r}")
        return None

    def _configure(self, config: AgentConfig) -> None:
        """Give the robot ``config`` whole or not at all: when the robot refuses it (it may have taken
        part of it by then), the previous config is put back and the refusal is a ValueError, so the
        caller gets a 422 and the simulation goes on as before."""
        agent = self.agent
        assert agent is not None
        previous = agent.config
        try:
            agent.configure(config)
        except Exception as error:
            agent.configure(previous)
            raise ValueError(str(error) or type(error).__name__) from error

    def _resolve(self, scenario: str | Scenario) -> Scenario:
        """A Scenario from a name: one seen before, a shipped one, or (first call only) a file."""
        if isinstance(scenario, Scenario):
            self._scenarios.setdefault(scenario.name, scenario)
            return scenario
        if scenario in self._scenarios:
            return self._scenarios[scenario]
        if self._scenarios and scenario not in shipped_scenarios():
            # later resets take names only: a REST client must not make the server read files
            names = ", ".join(sorted({*self._scenarios, *shipped_scenarios()}))
            raise ScenarioError(f"{scenario}: no such scenario (available: {names})")
        loaded = load_scenario(scenario)
        self._scenarios[scenario] = loaded
        self._scenarios.setdefault(loaded.name, loaded)
        return loaded

    def _reset(self, scenario: Scenario, seed: int | None) -> None:
        """A fresh start on ``scenario``: time 0, mode idle, no error, and running (at the current
        speed), as when the service starts, whether it was paused, by a user or by a failed step."""
        self.sim.reset(scenario, seed)
        self._scenario = scenario
        self._monitor = Monitor()
        self._monitor.observe(self.sim)
        self.error = None
        self.running = True
        self._deadline = time.monotonic()
        self._publish(force_metrics=True)

    def _fail(self, where: str, error: BaseException) -> None:
        self.error = f"{where} failed: {type(error).__name__}: {error}"
        self.running = False
        traceback.print_exception(error)
        try:
            self._publish()
        except Exception:  # the robot may be half-updated; keep the last good snapshot
            with self._lock:
                self._snapshot = {**self._snapshot, "running": False, "error": self.error}
                self._snapshot_json = None

    def _publish(self, force_metrics: bool = False) -> None:
        """Copy the robot's state into plain data for the readers (runner thread only)."""
        sim, agent = self.sim, self.agent
        world = sim.world
        assert world is not None and sim.scenario is not None and agent is not None
        now = time.monotonic()
        s = agent.state()
        sim_time = world.time
        samples = self._speed_samples
        if samples and sim_time < samples[-1][1]:
            samples.clear()  # a reset: the simulated clock started again
        samples.append((now, sim_time))
        while len(samples) > 2 and now - samples[0][0] > SPEED_WINDOW:
            samples.popleft()
        metrics = None
        # the metrics (they say what is left unknown when exploring ends) follow every change of mode
        # or status at once, so that a state never reports an outcome with the metrics of before it
        outcome = (s.mode, s.status, s.goal)
        if force_metrics or outcome != self._outcome or now - self._metrics_at >= METRICS_PERIOD:
            self._outcome = outcome
            metrics = plain(self._monitor.summary(sim, fresh=False))
            # the robot's own figure is simulated time over compute time; here what matters is the
            # speed achieved against the wall clock, over the last SPEED_WINDOW seconds
            metrics["compute_real_time_factor"] = metrics.get("real_time_factor")
            (w0, t0), (w1, t1) = samples[0], samples[-1]
            metrics["real_time_factor"] = round((t1 - t0) / (w1 - w0), 3) if w1 > w0 else None
            self._metrics_at = now
        pose = world.robot_pose().wrapped()  # the truth, for display
        velocity = world.robot_velocity()
        snapshot = {
            "scenario": sim.scenario.name,
            "seed": int(sim.seed),
            "time": round(sim_time, 4),
            "running": self.running,
            "speed": self.speed,
            "mode": str(s.mode),
            "status": str(s.status),
            "unreachable": None if s.unreachable is None else str(s.unreachable),
            "pose": {"x": pose.x, "y": pose.y, "theta": pose.theta},
            # the robot's belief of its pose (odometry, corrected), beside the true one above
            "localisation": localisation_json(s),
            "velocity": {"v": velocity[0], "w": velocity[1]},
            "goal": None if s.goal is None else list(s.goal),
            "distance_remaining": s.distance_remaining,
            "path": [[round(x, 3), round(y, 3)] for x, y in s.path],
            "collisions": world.collisions,
            "frames": s.frames,
            # the robot's belief (its tracker's), not the truth: the true walkers are /api/world/movers
            "tracks": tracks.tracks_json(agent.tracks, agent.time),
            "error": self.error,
        }
        geometry = sim.spec.rig.geometry
        wave = agent.cost_field()
        published = Published(
            grid=agent.grid,
            grid_config=agent.stages.grid,
            resolution=agent.stages.planner.resolution,
            costmap=agent.costmap,
            perception=agent.last,
            wave=wave,
            fx_baseline=geometry.fx * geometry.baseline,
            rig=sim.rig,
            world=world.snapshot(),
            truth=sim.truth,
            planner_config=agent.stages.planner,
            wave_kind=None if wave is None else ("explore" if agent.mode == Mode.EXPLORE else "goal"),
            scenario=sim.scenario.name,
        )
        obstacles = world.obstacles()
        with self._lock:
            if metrics is not None:
                self._metrics = metrics
            self._snapshot = plain({**snapshot, "metrics": self._metrics})
            self._snapshot_json = None
            self._published = published
            self._obstacles = obstacles
            self._params = params_of(agent.config)


# -- images (reader side, from immutable published data) ------------------------------------------
DEPTH_RANGE = 6.0  # m: the depth image's colour bar spans 0 .. this (farther is clipped to its end)


def distance_field(data: Published) -> np.ndarray:
    """o: metres from each cell to the nearest blocked cell of the published costmap (float64[R, C])."""
    return data.costmap.clearance


def field_to_grey(field_: np.ndarray) -> np.ndarray:
    """A field normalised to uint8 grey over its finite values, north up; black where not finite."""
    finite = np.isfinite(field_)
    out = np.zeros(field_.shape, dtype=np.uint8)
    if finite.any():
        lo, hi = float(field_[finite].min()), float(field_[finite].max())
        scale = 255.0 / (hi - lo) if hi > lo else 0.0
        out[finite] = np.clip((field_[finite] - lo) * scale + 0.5, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(out[::-1])


def _planar_plot(perception: Perception | None) -> np.ndarray:
    """Top-down plot of the planar map in the robot frame (:func:`server.figures.planar_plot`)."""
    if perception is None:
        return figures.planar_plot(np.zeros(0), np.zeros(0))
    planar = perception.planar
    ok = planar.valid & np.isfinite(planar.range) & np.isfinite(planar.bearing)
    forward = planar.range[ok] * np.cos(planar.bearing[ok])
    left = planar.range[ok] * np.sin(planar.bearing[ok])
    return figures.planar_plot(forward, left)


def _depth(data: Published) -> tuple[np.ndarray, str]:
    """The reference camera's depth (m, NaN where unknown) and its title."""
    perception = data.perception
    assert perception is not None
    if perception.stereo is None:  # the truth sensor: show the true depth
        if data.truth is None:
            return np.full((1, 1), np.nan), "true depth (m)"
        return data.truth.depth["ref"], "true depth (m)"
    disparity = perception.stereo.disparity.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(disparity > 0, data.fx_baseline / disparity, np.nan)
    return depth, "stereo depth (m)"


def seen_images(data: Published) -> dict[str, np.ndarray]:
    """The images of the agent's last frame as the stereo stage saw them; with a range scan, the
    rendered ones (for display)."""
    if data.perception is not None and data.perception.images:
        return dict(data.perception.images)
    return {} if data.truth is None else data.truth.frame.images


def _image(name: str, data: Published) -> np.ndarray:
    """The raw images: cameras and depth as uint8 grey (depth lighter nearer, as the paper's Figure 5),
    the planar plot, and the fields normalised to grey (north up)."""
    perception = data.perception
    if name in ("ref", "left", "top"):
        images = seen_images(data)
        return images[name] if name in images else np.zeros((1, 1), dtype=np.uint8)
    if name == "depth":
        if perception is None:
            return np.zeros((1, 1), dtype=np.uint8)
        return imageio.depth_to_grey(_depth(data)[0])
    if name == "planar":
        return _planar_plot(perception)
    if name == "distance":
        return field_to_grey(distance_field(data))
    if name == "cost":
        if data.wave is None:
            return np.zeros(data.grid.shape, dtype=np.uint8)
        return field_to_grey(data.wave)
    raise KeyError(name)


def field_figure(name: str, data: Published) -> tuple[np.ndarray, figures.ColourScale, str | None]:
    """What the figure of ``depth``, ``distance`` or ``cost`` shows: the values (row 0 at the top),
    their colour scale (quantity, unit, range, what black means) and a note.

    Depth runs from 0 to :data:`DEPTH_RANGE` m, nearer lighter; distance from 0 to its largest value
    (the costmap's clearance reach, 2 m, where nothing is nearer); the cost is the planner's wave to
    the goal, or the explorer's search from the robot out to the nearest unknown cell (weighted m;
    black beyond: not searched). With no plan the cost figure shows
    what a plan would pay per metre of travel in each cell, ``alpha(o)`` of the distance to
    obstacles, from 1 to ``alpha_max`` (black: impassable), titled "no plan".
    """
    if name == "depth":
        if data.perception is None:
            return np.full((1, 1), np.nan), figures.ColourScale("depth (m)", 0.0, DEPTH_RANGE), "no frame yet"
        depth, title = _depth(data)
        return depth, figures.ColourScale(title, 0.0, DEPTH_RANGE, reverse=True, none_label="no depth"), None
    if name == "distance":
        distance = distance_field(data)[::-1]
        finite = distance[np.isfinite(distance)]
        high = float(finite.max()) if finite.size else 1.0
        reach = data.costmap.config.clearance_reach
        title = (
            "distance to obstacles (m)"
            if math.isinf(reach)
            else f"distance to obstacles within {reach:g} m (m)"
        )
        scale = figures.ColourScale(title, 0.0, high, none_label="no obstacle mapped")
        return distance, scale, None
    if name == "cost":
        if data.wave is not None:
            wave = data.wave[::-1]
            finite = wave[np.isfinite(wave)]
            high = float(finite.max()) if finite.size else 1.0
            if data.wave_kind == "goal":
                scale = figures.ColourScale(
                    "cost to the goal (weighted m)", 0.0, high, none_label="unreachable"
                )
            else:
                title = "cost from the robot to unknown space (weighted m)"
                scale = figures.ColourScale(title, 0.0, high, none_label="not searched")
            return wave, scale, None
        multiplier = data.costmap.multiplier[::-1]
        alpha_max = max(data.planner_config.alpha_max, 1.0)
        scale = figures.ColourScale("no plan: cost per metre (x)", 1.0, alpha_max, none_label="impassable")
        return multiplier, scale, "set a goal or explore"
    raise KeyError(name)


def display_image(name: str, data: Published) -> np.ndarray:
    """The image the dashboard shows: the figure of a field (:func:`field_figure`), else the raw one."""
    if name in FIGURE_NAMES:
        values, scale, note = field_figure(name, data)
        return figures.figure(values, scale, note).image
    return _image(name, data)
