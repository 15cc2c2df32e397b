"""The robot: wires the stages in data-flow order (DESIGN 1 and 3), Gymnasium style.

Physics and control run at 20 Hz; every ``frame_every`` control steps (2 Hz, the paper's rate) the
rig is rendered at the true pose, the stereo stage turns the images into a planar map, the planar map
updates the occupancy grid at the robot's *odometry* pose, and the planner (goto) or the explorer
re-plans. :meth:`Robot.reset` and :meth:`Robot.step` drive it; every stage's output of the last frame
is kept in :attr:`Robot.last` for the server and the tests to inspect.

The robot never sees the truth: the world feeds only the renderer (images), the odometry (true
motion increments, with the scenario's noise) and the metrics. ``truth_sensor`` swaps stereo for an
ideal 2-D range sensor along the same columns, a reference for comparison only.

While exploring the robot drives only through cells its map calls clear: each re-plan leads to the
frontier before the nearest reachable unknown cell, where the robot turns to look at it; a target
still unknown after a look (a blank wall gives stereo nothing) is excluded with its surroundings, so
the robot never drives into what it cannot see.

Modes: ``idle`` (standing), ``goto`` (a goal), ``explore``, ``done`` (exploration finished). Status:
``moving``, ``reached``, ``unreachable``, ``explored``, ``stopped``. A goal whose cell the map calls
blocked, or that lies within the robot radius of a blocked cell, is unreachable; so is one the
planner cannot connect to the robot (unknown cells count as passable).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from spinoza import calibration, control, explore, grid, planning, stereo
from spinoza.control import ControlConfig
from spinoza.geometry import Pose2
from spinoza.grid import GridConfig
from spinoza.render import VIEW_OFFSETS, Renderer, Rig, RigConfig, RigFrame, make_rig
from spinoza.scenario import Scenario
from spinoza.stereo import PlanarMap, RigGeometry, StereoConfig, StereoResult, View
from spinoza.world import DT_DEFAULT, World

LOOK_HEADING_TOLERANCE = 0.2  # rad: facing an exploration target closely enough to look at it
LOOK_EXCLUDE_CELLS = 8  # cells (0.4 m at 0.05 m): what one fruitless look rules out around its target

Views = Literal["trinocular", "binocular"]
Mode = Literal["idle", "goto", "explore", "done"]
Status = Literal["moving", "reached", "unreachable", "explored", "stopped"]
VIEW_SETS: dict[str, tuple[str, ...]] = {"trinocular": ("left", "top"), "binocular": ("left",)}


def rig_geometry(rig: Rig) -> RigGeometry:
    """The reference camera of ``rig`` as the stereo stage needs it."""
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


def stereo_views(
    frame: RigFrame,
    views: Views = "trinocular",
    offsets: dict[str, tuple[float, float]] | None = None,
) -> tuple[np.ndarray, list[View]]:
    """The reference image and the views that the stereo stage matches it against; ``offsets`` per
    view (default the ideal rig's, :data:`~spinoza.render.VIEW_OFFSETS`; a calibrated rig's are
    :attr:`~spinoza.calibration.RigCalibration.view_offsets`)."""
    if views not in VIEW_SETS:
        raise ValueError(f"views must be one of {sorted(VIEW_SETS)}, got {views!r}")
    table = VIEW_OFFSETS if offsets is None else offsets
    return frame.images["ref"], [View(frame.images[name], table[name]) for name in VIEW_SETS[views]]


@dataclass(frozen=True)
class RobotConfig:
    """The loop's parameters; the stages' own configs are nested (defaults: DESIGN 3)."""

    dt: float = DT_DEFAULT  # s, physics and control period (20 Hz)
    frame_every: int = 10  # control steps per stereo frame (2 Hz)
    views: Views = "trinocular"
    truth_sensor: bool = False
    # sub-pixel disparities: the planar map's range needs them (see spinoza.stereo.planar_map); edge
    # columns: readings in the four columns the 5x5 window cannot otherwise reach (0.957 of the columns
    # that see an obstacle within 4 m are bracketed with them, 0.932 without)
    stereo: StereoConfig = field(default_factory=lambda: StereoConfig(subpixel=True, edge_columns=True))
    grid: GridConfig = field(default_factory=GridConfig)
    control: ControlConfig = field(default_factory=ControlConfig)
    alpha_max: float = 8.0
    safe_distance: float = 0.60
    # m the planner keeps beyond the robot's radius from blocked cells (Nav2's inflation): chamfer
    # distances run between cell centres, up to half a cell's diagonal from the obstacle's edge, and
    # the safety stop's corridor is control.corridor_margin wider than the robot (a path that passes
    # readings inside it stops the robot for good)
    clearance_margin: float = 0.05
    # the calibration of a raw rig (a rig file); None: the shipped calibration of the default rig
    rig_file: str | None = None


@dataclass(frozen=True)
class Perception:
    """One stereo frame: the images the stereo stage saw and their truth (rectified, for a raw rig),
    the stereo result (None with the truth sensor), the planar map, the odometry pose it was mapped
    at, and for a raw rig the raw frame it came from."""

    frame: RigFrame
    stereo: StereoResult | None
    planar: PlanarMap
    T_odom_robot: Pose2
    raw: RigFrame | None = None


@dataclass(frozen=True)
class RobotState:
    """What the loop reports after a step (everything plain)."""

    time: float
    mode: Mode
    status: Status
    goal: tuple[float, float] | None
    T_world_robot: Pose2  # truth, for display and metrics
    T_odom_robot: Pose2  # what the robot believes
    velocity: tuple[float, float]
    path: list[tuple[float, float]]
    distance_remaining: float
    collisions: int
    frames: int


class Robot:
    """The closed loop over one scenario. Deterministic: the same scenario and seed, the same run."""

    def __init__(self, config: RobotConfig | None = None) -> None:
        self.config = RobotConfig() if config is None else config
        self.world: World | None = None
        self.scenario: Scenario | None = None

    # -- Gymnasium-style API ---------------------------------------------------------------------
    def reset(self, scenario: Scenario, seed: int | None = None) -> RobotState:
        """Start the scenario afresh; ``seed`` (default the scenario's) drives every random draw."""
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.rng = np.random.default_rng(self.seed)
        self.world = World(scenario)
        rig_config = RigConfig.from_spec(scenario.rig)
        self.rig = make_rig(rig_config)  # the ideal rig: the truth sensor's columns
        self.calibration: calibration.RigCalibration | None = None
        self.tables: calibration.WarpTables | None = None
        self.view_offsets: dict[str, tuple[float, float]] | None = None
        self.optical_yaw = 0.0
        if scenario.rig.model == "raw" or self.config.rig_file is not None:  # a rig file implies raw cameras
            # the renderer draws the physical rig; the robot knows only its calibration (a rig file)
            rig_file = calibration.DEFAULT_RIG_FILE if self.config.rig_file is None else self.config.rig_file
            self.calibration = calibration.load_rig(rig_file, scenario.rig)
            self.tables = calibration.warp_tables(self.calibration)
            self.geometry = calibration.stereo_geometry(self.calibration)
            self.view_offsets = self.calibration.view_offsets
            self.optical_yaw = calibration.optical_yaw(self.calibration)
            self.renderer = calibration.raw_renderer(rig_config, self.tables)
        else:
            self.geometry = rig_geometry(self.rig)
            self.renderer = Renderer(self.rig)
        self._derive_configs()
        self.grid = grid.OccupancyGrid.empty(scenario.size, self.grid_config)
        start = self.world.robot_pose()
        self.odometry = control.Odometry(start, scenario.robot.odometry_noise, self.rng)
        self._T_prev_true = start
        self.mode: Mode = "idle"
        self.status: Status = "stopped"
        self.goal: tuple[float, float] | None = None
        self.path_cells: list[tuple[int, int]] = []
        self.path_world = np.zeros((0, 2))
        self.plan: planning.Plan | None = None
        self.exploration: explore.ExplorationStep | None = None
        self.unobservable = np.zeros(self.grid.shape, dtype=bool)  # looked at, still unknown
        self._looking = False
        self.last: Perception | None = None
        self._obstacles_world = np.zeros((0, 2))  # newest planar map in the odometry frame
        self.steps = 0
        self.frames = 0
        self.distance_travelled = 0.0
        self.min_clearance = math.inf
        self.wall_time = 0.0
        self._perceive()
        return self.state()

    def step(self) -> RobotState:
        """One control period: command, physics, odometry; a stereo frame and re-plan every
        ``frame_every`` steps."""
        world = self._require_world()
        t0 = time.perf_counter()
        command = self._command()
        world.step(command.v, command.w, self.config.dt)
        true_pose = world.robot_pose()
        self.distance_travelled += math.hypot(
            true_pose.x - self._T_prev_true.x, true_pose.y - self._T_prev_true.y
        )
        self.odometry.update(self._T_prev_true, true_pose)
        self._T_prev_true = true_pose
        self.min_clearance = min(
            self.min_clearance, world.clearance((true_pose.x, true_pose.y)) - world.robot_radius
        )
        self.steps += 1
        if self.steps % self.config.frame_every == 0:
            self._perceive()
        self.wall_time += time.perf_counter() - t0
        return self.state()

    # -- commands ---------------------------------------------------------------------------------
    def set_goal(self, x: float, y: float) -> None:
        """Go to (x, y) (world m). ValueError when the point is not inside the world."""
        world = self._require_world()
        width, height = world.size
        if not (math.isfinite(x) and math.isfinite(y) and 0 <= x <= width and 0 <= y <= height):
            raise ValueError(f"goal ({x}, {y}) is outside the world [0, {width:g}] x [0, {height:g}]")
        self.goal = (float(x), float(y))
        self.mode, self.status = "goto", "moving"
        self._replan()

    def start_exploring(self) -> None:
        """Explore until no reachable unknown cell is left."""
        self._require_world()
        self.goal = None
        self.mode, self.status = "explore", "moving"
        self._replan()

    def stop(self) -> None:
        """Stand still; forget the goal."""
        self.goal = None
        self.mode, self.status = "idle", "stopped"
        self._clear_path()

    # -- views for the server and tests ------------------------------------------------------------
    def configure(self, config: RobotConfig) -> None:
        """Adopt new loop parameters mid-run: the map keeps its cells and the next frame re-plans with
        them. ``dt`` and ``frame_every`` cannot change without a reset (the simulated clock runs on
        them); the cell size is always the scenario's."""
        if (config.dt, config.frame_every) != (self.config.dt, self.config.frame_every):
            raise ValueError("dt and frame_every change only with a reset")
        self.config = config
        if self.scenario is not None:
            self._derive_configs()

    def state(self) -> RobotState:
        world = self._require_world()
        return RobotState(
            time=world.time,
            mode=self.mode,
            status=self.status,
            goal=self.goal,
            T_world_robot=world.robot_pose(),
            T_odom_robot=self.odometry.pose,
            velocity=world.robot_velocity(),
            path=[(float(x), float(y)) for x, y in self.path_world],
            distance_remaining=self._distance_remaining(),
            collisions=world.collisions,
            frames=self.frames,
        )

    def classes(self) -> np.ndarray:
        """The grid's classes (int8[R, C]: grid.BLOCKED, CLEAR, UNKNOWN)."""
        return grid.classify(self.grid.values, self.grid_config)

    def distance_field(self) -> np.ndarray:
        """o: metres from each cell to the nearest blocked cell of the map (float64[R, C])."""
        return planning.obstacle_distance(self.classes() == grid.BLOCKED, self.planner_config.resolution)

    def cost_field(self) -> np.ndarray | None:
        """The last wave d (weighted m; float64[R, C]) of the planner or the explorer, if any."""
        if self.mode == "explore" and self.exploration is not None:
            return self.exploration.wave
        return None if self.plan is None else self.plan.wave

    # -- internals --------------------------------------------------------------------------------
    def _derive_configs(self) -> None:
        """The stages' configs from the loop's and the scenario's (robot size, speed, cell size)."""
        cfg, scenario = self.config, self.scenario
        assert scenario is not None
        clearance = scenario.robot.radius + cfg.clearance_margin
        self.planner_config = planning.PlannerConfig(
            resolution=scenario.grid_resolution,
            robot_radius=clearance,
            safe_distance=max(cfg.safe_distance, clearance + scenario.grid_resolution),
            alpha_max=cfg.alpha_max,
        )
        self.grid_config = dataclasses.replace(
            cfg.grid, resolution=scenario.grid_resolution, footprint_radius=scenario.robot.radius
        )
        self.control_config = dataclasses.replace(
            cfg.control, robot_radius=scenario.robot.radius, max_speed=scenario.robot.max_speed
        )

    def _require_world(self) -> World:
        if self.world is None:
            raise RuntimeError("call reset(scenario) first")
        return self.world

    def _perceive(self) -> None:
        world = self._require_world()
        raw = self.renderer.render(world.snapshot(), self.rng)
        frame = raw
        if self.tables is not None and self.calibration is not None:
            frame = calibration.rectify_frame(raw, self.tables, self.calibration)
        pose = self.odometry.pose
        if self.config.truth_sensor:
            result = None
            planar = self._truth_planar_map(frame)
        else:
            reference, views = stereo_views(frame, self.config.views, self.view_offsets)
            result = stereo.match(reference, views, self.config.stereo, self.geometry)
            planar = stereo.planar_map(result, self.geometry)
            if self.optical_yaw != 0.0:
                # the planar map's bearings are about the optical axis; it points optical_yaw off forward
                planar = dataclasses.replace(planar, bearing=planar.bearing + self.optical_yaw)
        self.grid = grid.update(
            self.grid,
            pose,
            planar.bearing,
            planar.range_near,
            planar.range_far,
            planar.valid,
            self.grid_config,
        )
        ok = planar.valid & np.isfinite(planar.range)
        heading = pose.theta + planar.bearing[ok]
        self._obstacles_world = np.column_stack(
            [pose.x + planar.range[ok] * np.cos(heading), pose.y + planar.range[ok] * np.sin(heading)]
        )
        self.last = Perception(frame, result, planar, pose, raw if self.tables is not None else None)
        self.frames += 1
        if self.mode in ("goto", "explore"):
            self._replan()

    def _truth_planar_map(self, frame: RigFrame) -> PlanarMap:
        """An ideal 2-D range sensor along the reference camera's columns (reference only)."""
        world = self._require_world()
        cam = self.rig.camera("ref")
        pose = frame.T_world_robot
        xn = (np.arange(cam.width) - cam.cx) / cam.fx
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        ox = pose.x + c * cam.position[0] - s * cam.position[1]
        oy = pose.y + s * cam.position[0] + c * cam.position[1]
        azimuth = pose.theta - np.arctan(xn)
        distance = world.ray_distances((ox, oy), azimuth, 20.0)
        valid = np.isfinite(distance)
        hx, hy = ox + distance * np.cos(azimuth), oy + distance * np.sin(azimuth)
        # the sensor measures relative to the robot; the grid places it at the odometry pose
        dx, dy = hx - pose.x, hy - pose.y
        forward, left = c * dx + s * dy, -s * dx + c * dy
        rng = np.where(valid, np.hypot(forward, left), np.nan)
        bearing = np.where(valid, np.arctan2(left, forward), np.nan)
        disparity = np.where(
            valid, self.geometry.fx * self.geometry.baseline / np.maximum(distance, 1e-6), np.nan
        )
        return PlanarMap(
            disparity=disparity.astype(np.float32),
            row=np.full(len(valid), -1, dtype=np.int64),  # no image pixel behind an ideal range reading
            bearing=bearing,
            range=rng,
            range_near=rng,
            range_far=rng + self.grid_config.resolution / 2,
            valid=valid,
        )

    def _cell(self, x: float, y: float) -> tuple[int, int]:
        rows, cols = self.grid.shape
        row, col = self.grid.world_to_cell(x, y)
        return min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)

    def _clear_path(self) -> None:
        self.path_cells = []
        self.path_world = np.zeros((0, 2))

    def _set_path(self, cells: list[tuple[int, int]]) -> None:
        self.path_cells = cells
        self.path_world = np.array([self.grid.cell_to_world(r, c) for r, c in cells]).reshape(-1, 2)
        if self.mode == "goto" and self.goal is not None and len(self.path_world):
            self.path_world[-1] = self.goal  # end exactly at the goal, not at its cell's centre

    def _replan(self) -> None:
        classes = self.classes()
        blocked = classes == grid.BLOCKED
        unknown = classes == grid.UNKNOWN
        pose = self.odometry.pose
        start = self._cell(pose.x, pose.y)
        if self.mode == "goto" and self.goal is not None:
            goal = self._cell(*self.goal)
            blocked[start] = False  # the robot stands there, whatever the map says
            unknown[start] = False
            result = (
                None
                if blocked[goal]
                else planning.plan(blocked, start, goal, self.planner_config, unknown=unknown)
            )
            self.plan = result
            if result is None:
                self.mode, self.status = "idle", "unreachable"
                self._clear_path()
                return
            self._set_path(result.path)
        elif self.mode == "explore":
            blocked[start] = False
            unknown[start] = False
            if self._looking and self.exploration is not None and self.exploration.target is not None:
                # the robot faced the target for a whole frame and it is still unknown: stereo cannot
                # tell what is there (a textureless surface), so stop going for it and its surroundings
                target = self.exploration.target
                if unknown[target]:
                    self.unobservable |= unknown & explore.disc_mask(
                        unknown.shape, target, LOOK_EXCLUDE_CELLS
                    )
                self._looking = False
            step = explore.explore(blocked, unknown, start, self.planner_config, excluded=self.unobservable)
            self.exploration = step
            if step.done:
                self.mode, self.status = "done", "explored"
                self._clear_path()
                return
            self._set_path(step.path)

    def _command(self) -> control.Command:
        if self.mode not in ("goto", "explore") or len(self.path_world) == 0:
            return control.Command(0.0, 0.0)
        pose = self.odometry.pose
        free = control.obstacle_ahead(*self._readings_now(pose), self.control_config)
        command = control.follow(pose, self.path_world, self.control_config, free)
        if command.arrived:
            if self.mode == "goto":
                self.mode, self.status = "idle", "reached"
                self._clear_path()
            elif self.exploration is not None and self.exploration.target is not None:
                return self._look_at(pose, self.exploration.target)
            return control.Command(0.0, 0.0)
        return command

    def _look_at(self, pose: Pose2, cell: tuple[int, int]) -> control.Command:
        """At the frontier: turn to face the unknown target; once facing it, the next frame is a look."""
        x, y = self.grid.cell_to_world(*cell)
        error = (math.atan2(y - pose.y, x - pose.x) - pose.theta + math.pi) % (2 * math.pi) - math.pi
        if abs(error) > LOOK_HEADING_TOLERANCE:
            cfg = self.control_config
            return control.Command(0.0, max(-cfg.max_turn, min(cfg.max_turn, cfg.turn_gain * error)))
        self._looking = True
        return control.Command(0.0, 0.0)

    def _readings_now(self, pose: Pose2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The newest planar map's points seen from the robot's current (odometry) pose."""
        points = self._obstacles_world
        dx, dy = points[:, 0] - pose.x, points[:, 1] - pose.y
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        forward, left = c * dx + s * dy, -s * dx + c * dy
        return np.arctan2(left, forward), np.hypot(forward, left), np.ones(len(points), dtype=bool)

    def _distance_remaining(self) -> float:
        if len(self.path_world) == 0:
            return 0.0
        pose = self.odometry.pose
        p = np.array([pose.x, pose.y])
        nearest = int(np.argmin(np.hypot(*(self.path_world - p).T)))
        rest = self.path_world[nearest:]
        return float(np.hypot(*(rest[0] - p)) + np.hypot(*np.diff(rest, axis=0).T).sum())
