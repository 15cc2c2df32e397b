"""Gymnasium environments over the simulation (DESIGN 10: the simulation is the env, the agent a policy).

``import spinoza.env`` registers them (or name the module in the id, as Gymnasium allows)::

    env = gymnasium.make("spinoza.env:spinoza/Explore-v0")            # lab by default
    env = gymnasium.make("spinoza.env:spinoza/Goto-v0", scenario="office")
    obs, info = env.reset(seed=3, options={"goal": (4.0, 1.5)})     # Goto: the goal in the options

One step is one control period (``dt``, 20 Hz). The **action** is the unicycle command ``(v, w)``
normalised to [-1, 1] by the robot's limits (``v / max_speed``, ``w / 1.5 rad/s``), as Gymnasium's
checker asks. The **observation** is the agent's, with no truth:
``images`` the rig's newest frame (uint8, raw for a raw rig; zeros before the first: ``ref``,
``left`` and ``top``, or ``ref`` and ``left`` for ``sensor="binocular"``), or for a range sensor
(``sensor="laser"``, ``"sonar"`` or ``"ideal"``) ``scan`` instead: its newest ranges (float32[N],
m from each beam's origin along the beam's fixed axis, :attr:`SpinozaEnv.scan_layout` giving both in
the robot's frame; :data:`NO_RETURN` where a beam brought nothing back, since a Box holds no NaN);
``new_frame`` 1 on the steps a frame was taken (every ``frame_every`` periods, 2 Hz), ``odometry`` the
wheel odometry's increment ``(dx, dy, dtheta)`` (m, rad) in the robot's frame at the previous step,
and ``time`` (s). The truth goes only into ``info``: the true pose, contacts, distance travelled,
least clearance and the coverage. The sensor is a ``--sensor`` name (``gymnasium.make(...,
sensor="laser")``; default ``stereo``), or the ``carried`` of the ``config`` given.

Rewards are the environment's business and may read the truth:

* ``Explore-v0``: the floor area (m^2) newly covered this step by a reference range sensor on the
  robot (the ideal sensor along the reference camera's columns, mapped into its own occupancy grid),
  minus :data:`CONTACT_PENALTY` per contact the robot causes; terminated when the coverage reaches
  :data:`EXPLORED` of the free cells reachable from the start, or on a contact the robot causes.
* ``Goto-v0``: the decrease of the true distance to the goal (m) minus the contact penalty;
  terminated when the robot is within :data:`GOAL_TOLERANCE` of the goal, or on a contact it causes.

Both are truncated after ``max_episode_steps`` (a TimeLimit). The same seed gives the same episode,
bit for bit. Walkers and scenario events run as in any simulation.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
from gymnasium import spaces

from spinoza import metrics
from spinoza.agent import Command, Observation
from spinoza.geometry import Pose2
from spinoza.mapping import grid
from spinoza.mapping.grid import GridConfig, OccupancyGrid
from spinoza.perception.frames import RangeScan, planar_from_scan
from spinoza.sim.scenario import Scenario, load_scenario
from spinoza.simulation import (
    Simulation,
    SimulationConfig,
    ideal_scan,
    require_in_world,
    scan_layout,
    sensor_setup,
)

CONTACT_PENALTY = 10.0  # reward lost per contact the robot causes
EXPLORED = 0.95  # Explore-v0 ends when this share of the reachable free cells is covered
GOAL_TOLERANCE = 0.10  # m: Goto-v0 ends within this of the goal
MAX_EPISODE_STEPS = 18000  # 900 s of simulated time at 20 Hz
DEFAULT_GOAL = (4.0, 1.5)  # m: lab's goal when reset gives none
# bounds of the observation's numbers, far beyond what one step can give (a step moves 2.5 cm at most)
ODOMETRY_BOUND = np.array([1.0, 1.0, math.pi])  # m, m, rad per step
TIME_BOUND = 1e9  # s
MAX_TURN = 1.5  # rad/s: the robot's turn rate at action w = 1 (DESIGN 3's limit)
NO_RETURN = -1.0  # m: a range sensor's beam that brought nothing back, in the observation's scan


class SpinozaEnv(gymnasium.Env[dict[str, Any], np.ndarray]):
    """The shared core of the two environments (module docstring): ``scenario`` a shipped name, a
    file or a :class:`~spinoza.sim.scenario.Scenario`; ``config`` the simulation's; ``sensor`` what
    the robot senses with, a ``--sensor`` name (:data:`~spinoza.simulation.SENSORS`; None: the
    config's ``carried``, the trinocular images for the cameras); a name it does not know is
    refused with ValueError."""

    metadata = {"render_modes": []}  # noqa: RUF012 (Gymnasium declares it so)

    def __init__(
        self,
        scenario: str | Scenario = "lab",
        config: SimulationConfig | None = None,
        sensor: str | None = None,
    ) -> None:
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        config = SimulationConfig() if config is None else config
        cameras: tuple[str, ...] = ("ref", "left", "top")
        if sensor is not None:
            carried, views = sensor_setup(sensor)
            config = dataclasses.replace(config, carried=carried)
            cameras = ("ref", "left") if views == "binocular" else cameras
        self.sim = Simulation(config)  # no agent inside: the policy acts through step()
        rig = self.scenario.rig
        width, height = rig.raw_size if rig.model == "raw" or self.sim.config.rig_file else rig.image_size
        image = spaces.Box(0, 255, shape=(height, width), dtype=np.uint8)
        self.scan_layout = scan_layout(self.sim.config.carried, self.scenario)
        """The range sensor's beams (robot frame: each one's axis and origin), None for the cameras."""
        sensed: dict[str, spaces.Space[Any]] = {}
        if self.scan_layout is None:
            sensed["images"] = spaces.Dict({name: image for name in cameras})
        else:
            beams, reach = len(self.scan_layout.bearing), self.scan_layout.max_range
            sensed["scan"] = spaces.Box(NO_RETURN, reach, shape=(beams,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                **sensed,
                "new_frame": spaces.Discrete(2),
                "odometry": spaces.Box(-ODOMETRY_BOUND, ODOMETRY_BOUND, shape=(3,), dtype=np.float64),
                "time": spaces.Box(0.0, TIME_BOUND, shape=(1,), dtype=np.float64),
            }
        )
        # normalised, as Gymnasium's checker asks: (1, 1) is full speed ahead, turning left at full rate
        self.limits = np.array([self.scenario.robot.max_speed, MAX_TURN])
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._images = {name: np.zeros((height, width), dtype=np.uint8) for name in cameras}
        self._scan = self._no_scan()

    def _no_scan(self) -> np.ndarray:
        beams = 0 if self.scan_layout is None else len(self.scan_layout.bearing)
        return np.full(beams, NO_RETURN, dtype=np.float32)

    def _ranges(self, scan: RangeScan) -> np.ndarray:
        """The scan's readings as the observation holds them: m from each beam's origin (the scan
        gives the point seen as bearing and range from the robot's centre), :data:`NO_RETURN` for
        none."""
        layout = self.scan_layout
        assert layout is not None
        seen = np.isfinite(scan.range)
        rng = np.where(seen, scan.range, 0.0)
        points = np.column_stack([rng * np.cos(scan.bearing), rng * np.sin(scan.bearing)])
        distance = np.hypot(*(np.where(seen[:, None], points, 0.0) - layout.origin).T)
        out = np.where(seen, np.clip(distance, 0.0, layout.max_range), NO_RETURN)
        return out.astype(np.float32)

    # -- Gymnasium API -------------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(2**31 - 1))
        observation = self.sim.reset(self.scenario, episode_seed)
        for name in self._images:
            self._images[name] = np.zeros_like(self._images[name])
        self._scan = self._no_scan()
        self._caused = 0
        self._start_task(options or {})
        return self._obs(observation), self._info()

    def step(self, action: np.ndarray) -> tuple[dict[str, Any], SupportsFloat, bool, bool, dict[str, Any]]:
        v, w = np.clip(np.asarray(action, dtype=np.float64).reshape(2), -1.0, 1.0) * self.limits
        observation = self.sim.advance(Command(float(v), float(w)))
        world = self.sim.world
        assert world is not None
        caused = world.collisions_caused_by_robot - self._caused
        self._caused = world.collisions_caused_by_robot
        reward, done = self._progress(observation)
        return (
            self._obs(observation),
            float(reward - CONTACT_PENALTY * caused),
            bool(done or caused > 0),
            False,
            self._info(),
        )

    # -- the task (overridden) -----------------------------------------------------------------------
    def _start_task(self, options: dict[str, Any]) -> None:
        raise NotImplementedError

    def _progress(self, observation: Observation) -> tuple[float, bool]:
        raise NotImplementedError

    def _task_info(self) -> dict[str, Any]:
        return {}

    # -- internals -----------------------------------------------------------------------------------
    def _obs(self, observation: Observation) -> dict[str, Any]:
        if observation.images is not None:
            for name in self._images:
                self._images[name] = np.asarray(observation.images[name], dtype=np.uint8).copy()
        if observation.scan is not None and self.scan_layout is not None:
            self._scan = self._ranges(observation.scan)
        step = observation.odometry
        sensed: dict[str, Any] = (
            {"images": {name: image.copy() for name, image in self._images.items()}}
            if self.scan_layout is None
            else {"scan": self._scan.copy()}
        )
        return {
            **sensed,
            "new_frame": int(observation.is_frame),
            "odometry": np.array([step.x, step.y, step.theta], dtype=np.float64),
            "time": np.array([observation.time], dtype=np.float64),
        }

    def _info(self) -> dict[str, Any]:
        """The truth: for logging and scoring, never for the policy."""
        pose = self.sim.T_world_robot.wrapped()
        world = self.sim.world
        assert world is not None
        return {
            "T_world_robot": (pose.x, pose.y, pose.theta),
            "collisions": world.collisions,
            "collisions_caused_by_robot": world.collisions_caused_by_robot,
            "distance_travelled": self.sim.distance_travelled,
            "min_clearance": self.sim.min_clearance,
            **self._task_info(),
        }


class ExploreEnv(SpinozaEnv):
    """``spinoza/Explore-v0``: cover the reachable floor (module docstring)."""

    def _start_task(self, options: dict[str, Any]) -> None:
        world, scenario = self.sim.world, self.scenario
        assert world is not None
        self._grid_config = GridConfig(
            resolution=scenario.grid_resolution, footprint_radius=scenario.robot.radius
        )
        self._coverage = OccupancyGrid.empty(scenario.size, self._grid_config)
        truth = world.raster(scenario.grid_resolution)
        start = self._coverage.world_to_cell(scenario.robot.start[0], scenario.robot.start[1])
        self._reachable = metrics.reachable_free(
            truth, start, scenario.robot.radius, scenario.grid_resolution
        )
        self._covered = self._count_covered()

    def _count_covered(self) -> int:
        known = grid.classify(self._coverage.values, self._grid_config) != grid.UNKNOWN
        return int((known & self._reachable).sum())

    def _progress(self, observation: Observation) -> tuple[float, bool]:
        world = self.sim.world
        if not observation.is_frame or world is None:
            return 0.0, False
        pose = self.sim.T_world_robot
        scan = ideal_scan(world, self.sim.rig, pose, self.scenario.grid_resolution)
        planar = planar_from_scan(scan, self.sim.spec.rig.geometry)
        self._coverage = grid.update(
            self._coverage, pose, planar.bearing, planar.range_near, planar.range_far, planar.valid,
            self._grid_config,
        )  # fmt: skip
        covered = self._count_covered()
        gained, self._covered = covered - self._covered, covered
        res = self.scenario.grid_resolution
        return gained * res * res, covered >= EXPLORED * max(int(self._reachable.sum()), 1)

    def _task_info(self) -> dict[str, Any]:
        return {"coverage": self._covered / max(int(self._reachable.sum()), 1)}


class GotoEnv(SpinozaEnv):
    """``spinoza/Goto-v0``: reach the goal given in ``reset(options={"goal": (x, y)})``."""

    def _start_task(self, options: dict[str, Any]) -> None:
        goal = options.get("goal", DEFAULT_GOAL)
        x, y = float(goal[0]), float(goal[1])
        require_in_world(self.scenario.size, x, y)
        self.goal = (x, y)
        self._distance = self._true_distance()

    def _true_distance(self) -> float:
        pose: Pose2 = self.sim.T_world_robot
        return math.hypot(self.goal[0] - pose.x, self.goal[1] - pose.y)

    def _progress(self, observation: Observation) -> tuple[float, bool]:
        distance = self._true_distance()
        gained, self._distance = self._distance - distance, distance
        return gained, distance <= GOAL_TOLERANCE

    def _task_info(self) -> dict[str, Any]:
        return {"goal": self.goal, "distance_to_goal": self._distance}


def register_envs() -> None:
    """Register ``spinoza/Explore-v0`` and ``spinoza/Goto-v0`` (once)."""
    for name, entry in (("spinoza/Explore-v0", "ExploreEnv"), ("spinoza/Goto-v0", "GotoEnv")):
        if name not in gymnasium.registry:
            gymnasium.register(
                id=name, entry_point=f"spinoza.env:{entry}", max_episode_steps=MAX_EPISODE_STEPS
            )


register_envs()
