"""The robot's mind (DESIGN 1): an observation in, a command out.

An :class:`Agent` knows only what the robot could know: what it was told of itself at
:meth:`Agent.reset` (:class:`RobotSpec`: its size and speed, its cameras' calibration, the map's
cell size, where it starts; not the world's size) and, every control period, an
:class:`Observation` (the time, the odometry increment, and every ``frame_every`` periods the rig's
images or a range scan). It owns the
perception, the occupancy grid, the costmap, the goal navigator, the explorer, the path follower
and its pose estimates: ``T_odom_robot``, the odometry integrated, and ``T_map_robot =
T_map_odom * T_odom_robot``, corrected by the localiser when it runs
(:mod:`spinoza.mapping.localisation`; ROS REP-105's frames map, odom and base_link). The map, the
goal and the path are in the map frame. Its modules import nothing of the simulation; an
import-linter contract in ``pyproject.toml`` says so, and ``make test`` checks it.

Per frame, in data-flow order (DESIGN 3): perception (stereo and the planar map, or a scan), the
localiser's correction (when on), the map grown to hold what the frame can reach, the grid update
at the corrected pose, one costmap
(:func:`spinoza.mapping.costmap.build`), then the re-plan of the goto or the exploration. Every
control period the follower turns the path into a command, the safety stop reading the costmap's
short-term layer.

Modes (:class:`Mode`): ``idle``, ``goto``, ``explore``, ``done`` (exploration finished). Status
(:class:`Status`): ``moving``, ``reached``, ``unreachable``, ``explored``, ``stopped``. A goto keeps
trying until :attr:`~spinoza.navigation.goto.GotoConfig.patience_frames` frames in a row had no plan
(:mod:`spinoza.navigation.goto`); then it is unreachable, with its reason.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from spinoza.geometry import Pose2, wrap_angle
from spinoza.mapping import costmap as costmaps
from spinoza.mapping import grid, scan_match, tracking
from spinoza.mapping.costmap import CostmapConfig, ShortTermLayer
from spinoza.mapping.grid import GridConfig
from spinoza.mapping.localisation import LocalisationConfig, LocalisationReport, Localiser
from spinoza.mapping.tracking import TrackerConfig, Tracks
from spinoza.navigation import control, explore, looking, planning, yielding
from spinoza.navigation.control import Command, ControlConfig
from spinoza.navigation.explore import LOOK_HEADING_TOLERANCE, ExplorationStep, Explorer, ExplorerState
from spinoza.navigation.goto import GoalNavigator, GotoConfig, Unreachable, travel_multiplier
from spinoza.navigation.looking import LastInView, LookConfig, Lookout
from spinoza.navigation.yielding import YieldConfig
from spinoza.perception import stereo
from spinoza.perception.frames import (
    CameraRig,
    Perceiver,
    Perception,
    RangeScan,
    Views,
    arc_scan,
    planar_from_scan,
)
from spinoza.perception.stereo import PLANAR_NEAR_OFFSET, StereoConfig

# a remembered short-term reading is seen again by a column within this of its bearing (rad, two
# columns of the 128-column rig) that sees at least as far, less this (m): then it is dropped
SEEN_AGAIN_ANGLE = 0.03
SEEN_AGAIN_RANGE = 0.10
# m from the robot within which short-term readings bound the follower's arcs (the arcs are shorter)
ARC_READING_REACH = 1.5
# s ahead at which a moving track's predicted disc enters the costmap's short-term layer
PREDICTION_TIMES = np.array([0.0, 0.5, 1.0, 1.5])
# the near memory (AgentConfig.near_hold): m from the robot within which a remembered reading may be
# held, and columns either side of a held reading's column whose blind ones get a reading at the
# rig's nearest range
NEAR_REACH = 0.8
NEAR_SPREAD = 3
# m of unknown cells the map holds beyond the grid's range about the robot (Agent._map_reach): room
# for exploration's sources past what a frame maps, and for the planner's clearance (0.6 m)
MAP_MARGIN = 0.5
# cells: the most a map may hold (a 4096 x 4096 grid, 204.8 m a side at 0.05 m); a goal that would
# grow it beyond is refused
MAX_MAP_CELLS = 4096 * 4096
# foot pixels (stereo.floor_foot) the agent counts before it judges whether the floor is textured:
# about three frames of the 128-column rig
FLOOR_FOOT_MIN = 2000

__all__ = [
    "Agent",
    "AgentConfig",
    "AgentState",
    "Command",
    "Mode",
    "Observation",
    "RobotSpec",
    "Status",
]


class Mode(StrEnum):
    IDLE = "idle"
    GOTO = "goto"
    EXPLORE = "explore"
    DONE = "done"


class Status(StrEnum):
    MOVING = "moving"
    REACHED = "reached"
    UNREACHABLE = "unreachable"
    EXPLORED = "explored"
    STOPPED = "stopped"


@dataclass(frozen=True)
class Observation:
    """What the robot senses in one control period; it holds no truth.

    ``time`` (s) the robot's clock; ``odometry`` the wheel odometry's motion increment since the last
    observation, in the robot's frame then (``T_prev_now``); ``images`` the rig's uint8 images by
    camera name (raw when the rig has a calibration, else rectified), present once per stereo frame;
    ``scan`` a range sensor's reading instead of images (a laser's, a sonar ring's or the ideal
    reference sensor's; a sonar's readings are cones, mapped by Moravec and Elfes's rule, and the
    short-term layer, the safety stop and the localiser read the points of their arcs, and the
    tracker makes no track of them); ``bumps`` the
    bump ring's reading: the bearings (rad, robot frame, counter-clockwise from forward) at which
    something touches the robot now (a ring of contact switches, as on many indoor bases).
    """

    time: float
    odometry: Pose2
    images: Mapping[str, np.ndarray] | None = None
    scan: RangeScan | None = None
    bumps: tuple[float, ...] = ()

    @property
    def is_frame(self) -> bool:
        return self.images is not None or self.scan is not None


@dataclass(frozen=True)
class RobotSpec:
    """What the robot is told of itself and its map at the start.

    ``resolution`` (m per cell) of the map it builds, its cells on the lattice of the odometry
    frame's origin; ``T_odom_start`` where the robot starts in that frame; ``radius`` (m) and
    ``max_speed`` (m/s) of its body; ``rig`` its cameras. Not the world's size: the map grows with
    what the robot sees (:meth:`Agent.observe`).
    """

    resolution: float
    T_odom_start: Pose2
    radius: float
    max_speed: float
    rig: CameraRig


@dataclass(frozen=True)
class AgentConfig:
    """The agent's parameters; the stages' own configs are nested (defaults: DESIGN 3)."""

    views: Views = "trinocular"
    # sub-pixel disparities: the planar map's range needs them (see spinoza.perception.stereo.planar_map);
    # edge columns: readings in the four columns the 5x5 window cannot otherwise reach (0.957 of the
    # columns that see an obstacle within 4 m are bracketed with them, 0.932 without); uniqueness 0.3:
    # a texture periodic along the baseline (stripes_v, a poster) matches at one period's shift as well
    # as at the true disparity, and those phantoms, coming and going from frame to frame, made a goal
    # 0.3 m from a box in `stripes` unreachable (README, "Goal sets")
    stereo: StereoConfig = field(
        default_factory=lambda: StereoConfig(subpixel=True, edge_columns=True, uniqueness_ratio=0.3)
    )
    # the floor a column without a valid reading sees clears it, and where that floor ends at
    # something unseen (a blank wall), that is marked (GridConfig.floor_clears; README)
    grid: GridConfig = field(default_factory=lambda: GridConfig(floor_clears=True))
    # px: the planar map's near edge at disparity d + this (the paper's 0.5; 0.25 thins the band each
    # reading marks in front of its surface: README, "False free cells")
    near_offset: float = PLANAR_NEAR_OFFSET
    # the grid's floor bound (GridConfig.floor_bound) holds once this share of the floor at the images'
    # foot, over FLOOR_FOOT_MIN pixels, was seen as floor (stereo.floor_foot): on a blank floor, seeing
    # no floor is no evidence of an obstacle (measured over 150 s: calibration 0.03, 0.06 in its first
    # 12 frames; clutter 0.09, stripes 0.14, lab 0.12)
    floor_texture_rate: float = 0.075
    control: ControlConfig = field(default_factory=ControlConfig)
    goto: GotoConfig = field(default_factory=GotoConfig)
    alpha_max: float = 8.0
    safe_distance: float = 0.60
    # m the planner keeps beyond the robot's radius from blocked cells (Nav2's inflation): chamfer
    # distances run between cell centres, up to half a cell's diagonal from the obstacle's edge, and
    # the safety stop's corridor is control.corridor_margin wider than the robot (a path that passes
    # readings inside it stops the robot for good)
    clearance_margin: float = 0.05
    # s the short-term layer keeps a reading after the newest frame unless a frame sees its place
    # again: a walker that came nearer than stereo ranges, or left the view, is still there
    short_term_keep: float = 1.0
    # moving things: tracked from readings where the map had seen free space, and the follower's
    # speed cut to what their predicted motion allows (None: off; README, "Moving things")
    tracker: TrackerConfig | None = field(default_factory=TrackerConfig)
    yielding: YieldConfig | None = field(default_factory=YieldConfig)
    # the planner routes around where moving tracks are predicted to be over PREDICTION_TIMES (their
    # discs in the costmap's short-term layer); off: README, "Moving things"
    plan_around_tracks: bool = False
    # columns: a run of at least this many columns that see neither a surface nor the floor
    # (stereo.blind_columns) puts readings at the rig's nearest range along them into the short-term
    # layer: something stands nearer than stereo reaches (0: off; 25 measured, README "Moving
    # things": alone it moved the walker contacts between seeds, 10 on 6 seeds against 10 on 8)
    blind_run: int = 0
    # s (0: off): the near memory. A remembered reading within NEAR_REACH, inside the view, whose
    # column shows neither the floor at the images' foot nor a surface as far as it, is held (kept as
    # seen) up to this long after it was made, and the blind columns beside it get a reading at the
    # rig's nearest range: a walker that came nearer than stereo ranges and stood still is still
    # there, as near as stereo cannot see (costmap.hidden_near; needs a floor that shows texture;
    # README, "Moving things")
    near_hold: float = 0.0
    # before driving forward, turn to look at the cells the arc closes in on that were not in view for
    # a while (spinoza.navigation.looking; None: off; with blind_run 25, 3 walker contacts on 40
    # seeds against 10, at about 1.5x the time, and `stripes` unfinished: README "Moving things")
    looking: LookConfig | None = None
    # the odometry corrected by matching each frame's readings against the surfaces mapped so far
    # (spinoza.mapping.localisation; None: off, the map is built at the odometry pose, as the paper
    # did; README "Odometry and localisation")
    localisation: LocalisationConfig | None = None
    # cells: exploration leaves out regions of standable unknown cells smaller than this (1: every
    # cell, the paper's rule; 5 cut the guarded grid rule's time cost from +14 % to +5 % over 25
    # static runs: README, "False free cells"; spinoza.navigation.explore)
    min_unknown_region: int = explore.MIN_REGION
    # frames in a row without a reachable unknown cell before exploration ends; meanwhile the robot
    # keeps to its last step while that step's target is unknown, else turns on the spot
    # (spinoza.navigation.explore.PATIENCE_FRAMES; 1: at once, the paper's rule)
    explore_patience_frames: int = explore.PATIENCE_FRAMES
    # a re-plan that finds no source searches again through the cells the map holds in doubt (one
    # net mark, seen free in explore.DISPUTED_SEEN_FREE frames), and the robot goes as near as it
    # may and looks (off: the paper's search alone). Willow 0.768 explored with it, 0.746 without;
    # off because walkers' trails are such cells too, and in `crowd` seed 17 a trip it made ended
    # in a contact (README "Building-scale worlds")
    explore_disputed: bool = False


@dataclass(frozen=True)
class AgentState:
    """What the agent reports (everything plain)."""

    mode: Mode
    status: Status
    goal: tuple[float, float] | None
    unreachable: Unreachable | None
    T_odom_robot: Pose2
    T_map_odom: Pose2
    T_map_robot: Pose2
    path: list[tuple[float, float]]
    distance_remaining: float
    frames: int
    localisation: LocalisationReport | None = None


@dataclass(frozen=True)
class StageConfigs:
    """The stages' configs derived from the agent's and the robot's (size, speed, cell size)."""

    planner: planning.PlannerConfig
    grid: GridConfig
    control: ControlConfig
    costmap: CostmapConfig
    goto: GotoConfig

    @classmethod
    def derive(cls, config: AgentConfig, spec: RobotSpec) -> StageConfigs:
        """ValueError naming the parameter when the combination is invalid."""
        hold = config.near_hold
        if not (isinstance(hold, int | float) and not isinstance(hold, bool) and 0 <= hold < math.inf):
            raise ValueError(f"AgentConfig.near_hold must be a finite number of seconds >= 0, not {hold!r}")
        if not (isinstance(config.blind_run, int) and config.blind_run >= 0):
            raise ValueError(
                f"AgentConfig.blind_run must be a whole number of columns >= 0, not {config.blind_run!r}"
            )
        rate = config.floor_texture_rate
        if not 0.0 <= rate <= 1.0:
            raise ValueError(f"AgentConfig.floor_texture_rate must be a share in [0, 1], not {rate!r}")
        clearance = spec.radius + config.clearance_margin
        planner = planning.PlannerConfig(
            resolution=spec.resolution,
            robot_radius=clearance,
            safe_distance=max(config.safe_distance, clearance + spec.resolution),
            alpha_max=config.alpha_max,
        )
        return cls(
            planner=planner,
            grid=dataclasses.replace(config.grid, resolution=spec.resolution, footprint_radius=spec.radius),
            control=dataclasses.replace(config.control, robot_radius=spec.radius, max_speed=spec.max_speed),
            costmap=CostmapConfig(
                planner=planner,
                short_term_keep=config.short_term_keep,
                mark_predicted=config.plan_around_tracks,
                clearance_reach=max(costmaps.CLEARANCE_REACH, planner.safe_distance),
            ),
            goto=dataclasses.replace(config.goto, body_radius=spec.radius),
        )


class Agent:
    """The robot's mind over one run (module docstring). Deterministic: it draws no random numbers."""

    def __init__(self, config: AgentConfig | None = None) -> None:
        self.config = AgentConfig() if config is None else config
        self.spec: RobotSpec | None = None

    # -- life cycle ----------------------------------------------------------------------------------
    def reset(self, spec: RobotSpec) -> None:
        """Start afresh: an unknown map, the robot at ``spec.T_odom_start``, idle."""
        self.spec = spec
        self.stages = StageConfigs.derive(self.config, spec)
        self.perceiver = Perceiver(spec.rig, self.config.views, self.config.stereo, self.config.near_offset)
        start = spec.T_odom_start
        reach = self._map_reach()
        self.grid = grid.covering(
            (start.x - reach, start.y - reach), (start.x + reach, start.y + reach), self.stages.grid
        )
        self.costmap = costmaps.build(self.grid, self.stages.grid, ShortTermLayer(), self.stages.costmap)
        self.T_odom_robot = spec.T_odom_start
        self.localiser = self._new_localiser(Pose2(0.0, 0.0, 0.0))
        self._T_map_odom = Pose2(0.0, 0.0, 0.0)  # the correction while the localiser is off
        self.time = 0.0
        self.mode = Mode.IDLE
        self.status = Status.STOPPED
        self.goal: tuple[float, float] | None = None
        self.unreachable: Unreachable | None = None
        self.navigator: GoalNavigator | None = None
        self.explorer = Explorer(
            self.grid.shape,
            self.stages.planner,
            self.config.min_unknown_region,
            self.config.explore_patience_frames,
        )
        self.plan: planning.Plan | None = None
        self.approaching = False  # the path leads to the reachable cell nearest the goal, not to it
        self.path_world = np.zeros((0, 2))
        self.last: Perception | None = None
        self.frames = 0
        self.tracks = Tracks()
        self.seen_free = np.zeros(self.grid.shape, dtype=np.uint8)  # frames each cell was seen free
        self.floor_foot = (0, 0)  # (floor pixels, judged pixels) at the images' foot so far
        self.yielding_time = 0.0  # s spent yielding to a track
        self._yielded_at: float | None = None  # the time of the last command, if it yielded
        self.lookout = self._new_lookout()

    def act(self, observation: Observation) -> Command:
        """One control period: :meth:`observe`, then :meth:`command`."""
        self.observe(observation)
        return self.command()

    def observe(self, observation: Observation) -> None:
        """Integrate the odometry; on a frame, perceive, map, build the costmap and re-plan."""
        self._require_spec()
        self.time = observation.time
        self.T_odom_robot = self.T_odom_robot.compose(observation.odometry)
        if observation.bumps and self.config.tracker is not None:
            self.tracks = tracking.bumped(
                self.tracks,
                self.T_map_robot,
                observation.bumps,
                observation.time,
                self.stages.control.robot_radius,
                self.config.tracker,
            )
        if observation.is_frame:
            self._perceive(observation)
            if self.mode in (Mode.GOTO, Mode.EXPLORE):
                self._replan()

    def command(self) -> Command:
        """The follower's command for the path planned at the last frame."""
        self._require_spec()
        return self._command()

    # -- commands ------------------------------------------------------------------------------------
    def set_goal(self, x: float, y: float) -> None:
        """Go to (x, y) (m, map frame); the map grows to hold it. ValueError, and nothing changes,
        when it is not finite or so far that the map would hold more than :data:`MAX_MAP_CELLS`
        (the robot does not know the world's bounds: the simulation checks a goal against them,
        :meth:`spinoza.simulation.Simulation.set_goal`)."""
        self._require_spec()
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError(f"goal ({x}, {y}) is not a finite point")
        reach = self._map_reach()
        growth = grid.growth_to_cover(self.grid, (x - reach, y - reach), (x + reach, y + reach))
        rows, cols = self.grid.shape
        if (rows + growth.below + growth.above) * (cols + growth.left + growth.right) > MAX_MAP_CELLS:
            raise ValueError(
                f"goal ({x:g}, {y:g}) is too far: the map would hold more than {MAX_MAP_CELLS} cells"
            )
        self._cover((x, y), reach)
        self.goal = (float(x), float(y))
        self.navigator = GoalNavigator(self.costmap.world_to_cell(x, y), self.stages.goto)
        self.mode, self.status, self.unreachable = Mode.GOTO, Status.MOVING, None
        self._replan(new_frame=False)

    def start_exploring(self) -> None:
        """Explore until no reachable unknown cell is left."""
        self._require_spec()
        self.goal = None
        self.navigator = None
        self.mode, self.status, self.unreachable = Mode.EXPLORE, Status.MOVING, None
        self.explorer.restart()
        self._replan()

    def stop(self) -> None:
        """Stand still; forget the goal."""
        self.goal = None
        self.navigator = None
        self.mode, self.status = Mode.IDLE, Status.STOPPED
        self._clear_path()

    def configure(self, config: AgentConfig) -> None:
        """Adopt new parameters mid-run: the map keeps its cells and the next frame re-plans with
        them. ValueError, and nothing changes, when they are invalid."""
        explore.require_min_region(config.min_unknown_region)
        explore.require_count(config.explore_patience_frames, "explore_patience_frames", "frames")
        stages = None if self.spec is None else StageConfigs.derive(config, self.spec)
        perceiver = (
            None
            if self.spec is None
            else Perceiver(self.spec.rig, config.views, config.stereo, config.near_offset)
        )
        self.config = config
        if stages is not None and perceiver is not None:
            self.stages = stages
            self.perceiver = perceiver
            self.explorer.config = stages.planner
            self.explorer.min_region = config.min_unknown_region
            self.explorer.patience_frames = config.explore_patience_frames
            if self.lookout is None or self.lookout.config != config.looking:
                self.lookout = self._new_lookout()
            current = self.localiser.config if self.localiser is not None else None
            if current != config.localisation:
                # a new localiser starts from the correction so far: the pose does not jump
                T_map_odom = self.T_map_odom
                self.localiser = self._new_localiser(T_map_odom)
                self._T_map_odom = T_map_odom
            if self.navigator is not None:
                self.navigator.config = stages.goto

    # -- views ---------------------------------------------------------------------------------------
    def state(self) -> AgentState:
        return AgentState(
            mode=self.mode,
            status=self.status,
            goal=self.goal,
            unreachable=self.unreachable,
            T_odom_robot=self.T_odom_robot,
            T_map_odom=self.T_map_odom,
            T_map_robot=self.T_map_robot,
            path=[(float(x), float(y)) for x, y in self.path_world],
            distance_remaining=self._distance_remaining(),
            frames=self.frames,
            localisation=None if self.localiser is None else self.localiser.report(),
        )

    @property
    def T_map_odom(self) -> Pose2:  # noqa: N802 (the frame names are the point)
        """The correction from the odometry frame to the map frame (identity while never localised)."""
        return self._T_map_odom if self.localiser is None else self.localiser.T_map_odom

    @property
    def T_map_robot(self) -> Pose2:  # noqa: N802
        """The robot's pose in the map frame: the odometry pose, corrected (composed with the
        identity, before any correction, it is the odometry pose to the last bit)."""
        return self.T_map_odom.compose(self.T_odom_robot)

    def classes(self) -> np.ndarray:
        """The grid's classes (int8[R, C]: grid.BLOCKED, CLEAR, UNKNOWN)."""
        return grid.classify(self.grid.values, self.stages.grid)

    def cost_field(self) -> np.ndarray | None:
        """The last wave d (weighted m; float64[R, C]) of the planner or the explorer, if any."""
        step = self.explorer.step
        if self.mode in (Mode.EXPLORE, Mode.DONE) and step is not None:
            return step.wave
        return None if self.plan is None else self.plan.wave

    @property
    def exploration(self) -> ExplorationStep | None:
        return self.explorer.step

    # -- internals -----------------------------------------------------------------------------------
    def _new_localiser(self, T_map_odom: Pose2) -> Localiser | None:
        config = self.config.localisation
        if config is None or self.spec is None:
            return None
        return Localiser(config, self.spec.resolution, self.spec.radius, T_map_odom)

    def _map_reach(self) -> float:
        """m about the robot the map must hold: all a frame maps (the grid's range) and a margin of
        unknown cells beyond it for exploration's sources and the inflation layer."""
        return self.stages.grid.max_range + MAP_MARGIN

    def _cover(self, point: tuple[float, float], reach: float) -> None:
        """Grow the map by whole chunks (:func:`grid.grown_to_cover`) to hold the square of half-side
        ``reach`` (m) about ``point`` (m, map frame), and with it every array the agent keeps per
        cell; the costmap is rebuilt over the new cells. The last plan and exploration step, over
        the old cells, are dropped (the frame's re-plan makes new ones)."""
        x, y = point
        self.grid, growth = grid.grown_to_cover(
            self.grid, (x - reach, y - reach), (x + reach, y + reach), self.stages.grid
        )
        if not growth.grew:
            return
        self.seen_free = growth.pad(self.seen_free, 0)
        self.explorer.grown(growth)
        if self.navigator is not None:
            self.navigator.grown(growth)
        if self.lookout is not None:
            self.lookout.grown(growth, self.grid.origin)
        self.plan = None
        self.costmap = costmaps.build(
            self.grid, self.stages.grid, self.costmap.short_term, self.stages.costmap
        )

    def _new_lookout(self) -> Lookout | None:
        if self.config.looking is None:
            return None
        return Lookout(
            self.config.looking, LastInView.never(self.grid.shape, self.grid.resolution, self.grid.origin)
        )

    @property
    def looking_time(self) -> float:
        """s the robot spent turning to look before driving (0 with looking off)."""
        return 0.0 if self.lookout is None else self.lookout.looking_time

    def _require_spec(self) -> RobotSpec:
        if self.spec is None:
            raise RuntimeError("call reset(spec) first")
        return self.spec

    def _floor_textured(self) -> bool:
        """Whether the floor has shown texture at the images' foot (``AgentConfig.floor_texture_rate``)."""
        floor, judged = self.floor_foot
        return judged >= FLOOR_FOOT_MIN and floor >= self.config.floor_texture_rate * judged

    def _perceive(self, observation: Observation) -> None:
        pose = self.T_map_robot
        cones = None  # a sonar's scan: the grid maps its cones, everything else reads their arcs
        if observation.scan is not None:
            scan = observation.scan
            if scan.is_cone:
                cones = scan
                scan = arc_scan(scan, self.grid.resolution)
            planar = planar_from_scan(scan, self.perceiver.rig.geometry)
            self.last = Perception({}, None, planar, pose)
        else:
            assert observation.images is not None
            self.last = self.perceiver.perceive(observation.images, pose)
        planar = self.last.planar
        localiser = self.localiser
        if localiser is not None:
            samples = scan_match.readings(
                planar.bearing, planar.range, planar.range_near, planar.valid, localiser.config.match
            )
            pose = localiser.correct(self.T_odom_robot, samples)
            self.last = dataclasses.replace(self.last, T_map_robot=pose)
        self._cover((pose.x, pose.y), self._map_reach())
        ok = planar.valid & np.isfinite(planar.range)
        heading = pose.theta + np.where(ok, planar.bearing, 0.0)
        rng = np.where(ok, planar.range, 0.0)
        points = np.column_stack([pose.x + rng * np.cos(heading), pose.y + rng * np.sin(heading)])
        held = None
        tracker = self.config.tracker
        if tracker is not None:
            candidate = tracking.candidates(
                points,
                rng,
                ok,
                planar.support_height,
                self.seen_free,
                self.grid.resolution,
                self.grid.origin,
                tracker,
            )
            if cones is not None:
                # an arc's points are where the echo may have come from, not where it came from: no
                # walker can be told from them (a static surface would look like one wherever the
                # map is free). The tracks go on all the same: those the bump ring made age and
                # enter the costmap as they do with stereo
                candidate = np.zeros_like(candidate)
            detections = tracking.cluster(points, rng, candidate, pose, tracker)
            self.tracks = tracking.update(self.tracks, detections, observation.time, pose, len(ok), tracker)
            held = self.tracks.readings_held
        floor_range: np.ndarray | None = planar.floor_range
        if (self.stages.grid.bounds_floor or self.config.near_hold > 0) and self.last.stereo is not None:
            floor, judged = stereo.floor_foot(self.last.stereo, self.perceiver.rig.geometry)
            self.floor_foot = (self.floor_foot[0] + floor, self.floor_foot[1] + judged)
            if not self._floor_textured():
                floor_range = None  # no evidence in the floor not seen: the grid ignores its bound
        before = self.grid
        if cones is not None:
            self.grid = grid.update_cones(
                self.grid, pose, cones.bearing, cones.range, cones.beam_width, cones.beam_origin,
                self.stages.grid,
            )  # fmt: skip
        else:
            self.grid = grid.update(
                self.grid,
                pose,
                planar.bearing,
                planar.range_near,
                planar.range_far,
                planar.valid,
                self.stages.grid,
                floor_range,
                planar.floor_seen,
                planar.floor_bearing,
                planar.floor_edge,
                held,
            )
        if tracker is not None or self.config.explore_disputed:  # their readers
            self.seen_free = tracking.count_seen_free(self.seen_free, before.values, self.grid.values)
        if localiser is not None:
            surface = ok if held is None else ok & ~held  # a walker is no surface to match against
            localiser.map_surfaces(pose, planar.bearing, planar.range, surface)
        readings = points[ok]
        if observation.images is not None and self.config.blind_run > 0:
            readings = np.concatenate([readings, self._blind_readings(planar, pose)])
        keep = self.stages.costmap.short_term_keep
        remembered = self.costmap.short_term
        seen = costmaps.seen_again(
            remembered.points,
            pose,
            np.where(ok, planar.bearing, planar.floor_bearing),
            np.maximum(rng, planar.floor_seen),
            SEEN_AGAIN_ANGLE,
            SEEN_AGAIN_RANGE,
        )
        out_of_view, keep_out_of_view = None, 0.0
        lookout = self.lookout
        if lookout is not None:
            _, bearings = stereo.column_bearings(self.perceiver.rig.geometry, len(planar.valid), 1.0)
            lookout.see(
                pose, (float(bearings.min()), float(bearings.max())), observation.time, self.tracks.tracks
            )
            if lookout.wary(pose, observation.time):
                # beside the view nothing can see a reading's place again: remembered until the look
                # would turn to see it (spinoza.navigation.looking)
                out_of_view = ~looking.in_view(remembered.points, pose, lookout.view)
                keep_out_of_view = lookout.config.max_age
        held, near = self._near_memory(remembered, planar, pose, observation.time)
        made = np.concatenate([np.full(len(readings), observation.time), np.full(len(near), np.nan)])
        short_term = remembered.add(
            np.concatenate([readings, near]),
            observation.time,
            keep,
            seen,
            out_of_view,
            keep_out_of_view,
            held,
            made,
        )
        if tracker is not None:
            short_term = short_term.with_predicted(self._predicted_discs(pose, observation.time))
        self.costmap = costmaps.build(
            self.grid, self.stages.grid, short_term, self.stages.costmap, self.costmap
        )
        self.frames += 1

    def _near_memory(
        self, remembered: costmaps.ShortTermLayer, planar: stereo.PlanarMap, pose: Pose2, now: float
    ) -> tuple[np.ndarray | None, np.ndarray]:
        """The near memory (``AgentConfig.near_hold``): which remembered readings to hold (bool[N],
        None when off) and the readings at the rig's nearest range (float64[K, 2], m, odom frame) in
        the blind columns within NEAR_SPREAD of a held one's column. Off for a range sensor, and
        until the floor has shown texture (on a blank floor, seeing none is no evidence)."""
        none = np.zeros((0, 2))
        last = self.last
        if self.config.near_hold <= 0 or last is None or last.stereo is None or not self._floor_textured():
            return None, none
        width = len(planar.valid)
        _, column_bearing = stereo.column_bearings(self.perceiver.rig.geometry, width, 1.0)
        held, column = costmaps.hidden_near(
            remembered,
            pose,
            column_bearing,
            planar.floor_seen,
            planar.valid,
            planar.range,
            now,
            NEAR_REACH,
            self.config.near_hold,
            SEEN_AGAIN_RANGE,
        )
        beside = np.zeros(width, dtype=bool)
        for c in column[held]:
            beside[max(int(c) - NEAR_SPREAD, 0) : int(c) + NEAR_SPREAD + 1] = True
        return held, self._nearest_range_points(beside & ~planar.valid & (planar.floor_seen <= 0), pose)

    def _blind_readings(self, planar: stereo.PlanarMap, pose: Pose2) -> np.ndarray:
        """float64[K, 2] (m, odom frame): a point at the rig's nearest range along each blind column
        (:func:`stereo.blind_columns`)."""
        return self._nearest_range_points(stereo.blind_columns(planar, self.config.blind_run), pose)

    def _nearest_range_points(self, columns: np.ndarray, pose: Pose2) -> np.ndarray:
        """float64[K, 2] (m, odom frame): a point at the rig's nearest range (its largest disparity)
        along each of ``columns`` (bool[W])."""
        if not columns.any():
            return np.zeros((0, 2))
        rng, bearing = stereo.column_bearings(
            self.perceiver.rig.geometry, len(columns), self.config.stereo.disparities - 0.5
        )
        heading = pose.theta + bearing[columns]
        return np.column_stack(
            [pose.x + rng[columns] * np.cos(heading), pose.y + rng[columns] * np.sin(heading)]
        )

    def _predicted_discs(self, pose: Pose2, now: float) -> np.ndarray:
        """The moving tracks' predicted discs (:func:`tracking.predicted_discs`), less those that
        reach the robot's own disc and clearance: the planner must still start where the robot
        stands; a walker that near is the yielding guard's."""
        discs = tracking.predicted_discs(self.tracks, now, PREDICTION_TIMES)
        keep_off = self.stages.planner.robot_radius + self.grid.resolution
        away = np.hypot(discs[:, 0] - pose.x, discs[:, 1] - pose.y) > discs[:, 2] + keep_off
        return discs[away]

    def _start_cell(self) -> tuple[int, int]:
        return self.costmap.world_to_cell(self.T_map_robot.x, self.T_map_robot.y)

    def _clear_path(self) -> None:
        self.path_world = np.zeros((0, 2))

    def _set_path(self, cells: list[tuple[int, int]]) -> None:
        self.path_world = np.array([self.costmap.cell_to_world(r, c) for r, c in cells]).reshape(-1, 2)
        if self.mode == Mode.GOTO and self.goal is not None and len(self.path_world) and not self.approaching:
            self.path_world[-1] = self.goal  # end exactly at the goal, not at its cell's centre

    def _replan(self, new_frame: bool = True) -> None:
        start = self._start_cell()
        if self.mode == Mode.GOTO and self.navigator is not None:
            step = self.navigator.replan(self.costmap, start, new_frame)
            self.plan = step.plan
            self.approaching = step.approaching
            if step.unreachable is not None:
                self.mode, self.status, self.unreachable = Mode.IDLE, Status.UNREACHABLE, step.unreachable
                self._clear_path()
            elif step.plan is None:
                self._clear_path()  # no plan this frame: stand, look at the goal, try again next frame
            else:
                self._set_path(step.plan.path)
        elif self.mode == Mode.EXPLORE:
            cm = self.costmap
            travel = travel_multiplier(cm, start, None, self.stages.goto.body_radius)
            disputed = self._disputed_search(start) if self.config.explore_disputed else None
            step_e = self.explorer.replan(cm.multiplier, travel, cm.unknown, start, disputed)
            if step_e.done:
                if self.explorer.done:
                    self.mode, self.status = Mode.DONE, Status.EXPLORED
                self._clear_path()  # until then the robot turns on the spot (_command)
                return
            self._set_path(step_e.path)

    def _disputed_search(self, start: tuple[int, int]) -> Callable[[], tuple[np.ndarray, np.ndarray]]:
        """The explorer's second search (:meth:`Explorer.replan`'s ``disputed``): the frame's costmap
        with the grid's disputed cells passable, blocked by one net mark and seen free in
        :data:`explore.DISPUTED_SEEN_FREE` frames (none the short-term layer marks now)."""
        cm, values, cfg = self.costmap, self.grid.values, self.stages.grid

        def search() -> tuple[np.ndarray, np.ndarray]:
            cells = explore.disputed_cells(values, self.seen_free, int(cfg.blocked_threshold), int(cfg.step))
            if self.stages.costmap.mark_short_term:
                cells &= ~costmaps.short_term_cells(cm.short_term, cm.shape, cm.resolution, cm.origin)
            relaxed = cm.without_blocked(cells)
            return relaxed.multiplier, travel_multiplier(relaxed, start, None, self.stages.goto.body_radius)

        return search

    def _command(self) -> Command:
        if self.mode == Mode.GOTO and len(self.path_world) == 0 and self.goal is not None:
            return self._turn_towards(self.goal)  # no plan yet: look where the goal is
        explorer = self.explorer
        if self.mode == Mode.EXPLORE and explorer.state == ExplorerState.CHECKING:
            return Command(0.0, explore.LOOK_AROUND_TURN)  # look all round before calling it done
        if self.mode not in (Mode.GOTO, Mode.EXPLORE) or len(self.path_world) == 0:
            return Command(0.0, 0.0)
        if self.mode == Mode.EXPLORE and explorer.at_frontier and explorer.step is not None:
            assert explorer.step.target is not None
            return self._look_at(explorer.step.target)  # the frontier stays reached: finish the look
        pose = self.T_map_robot
        free, _ = control.points_ahead(pose, self.costmap.short_term.points, self.stages.control)
        to_goal = self.mode == Mode.GOTO  # a goal, or the standable cell nearest it: both to be reached
        unseen, unseen_cell = self._unseen_ahead(pose)
        command = control.follow(
            pose, self.path_world, self.stages.control, free, to_goal, unseen, self._clearance_at
        )
        if command.unseen and self.navigator is not None:
            self.navigator.held_by_unseen(unseen_cell)
        if self.config.yielding is not None and not command.arrived:
            verdict = yielding.guard(
                command,
                pose,
                self.tracks,
                self.time,
                self.stages.control.robot_radius,
                self.config.yielding,
                self.costmap,
            )
            if self._yielded_at is not None:
                self.yielding_time += self.time - self._yielded_at
            self._yielded_at = self.time if verdict.yielding else None
            command = verdict.command
            yielded = verdict.yielding
        else:
            yielded = False
        if self.lookout is not None and not command.arrived and not yielded:
            error = control.path_heading_error(pose, self.path_world, self.stages.control)
            command = self.lookout.guard(
                command,
                pose,
                self.time,
                self.stages.control.robot_radius,
                self.costmap.blocked,
                error,
                self.stages.control,
            )
        if command.arrived:
            if self.mode == Mode.GOTO and self.approaching and self.goal is not None:
                return self._turn_towards(self.goal)  # as near as the map lets it: look at the goal
            if self.mode == Mode.GOTO:
                self.mode, self.status = Mode.IDLE, Status.REACHED
                self._clear_path()
            elif explorer.step is not None and explorer.step.target is not None:
                explorer.arrived()
                return self._look_at(explorer.step.target)
            return Command(0.0, 0.0)
        return command

    def _turn_command(self, error: float, tolerance: float) -> Command:
        if abs(error) <= tolerance:
            return Command(0.0, 0.0)
        return Command(0.0, control.turn_rate(error, self.stages.control))

    def _turn_towards(self, point: tuple[float, float]) -> Command:
        pose = self.T_map_robot
        error = wrap_angle(math.atan2(point[1] - pose.y, point[0] - pose.x) - pose.theta)
        return self._turn_command(error, self.stages.control.turn_in_place / 2)

    def _look_at(self, cell: tuple[int, int]) -> Command:
        """At the frontier: turn to face the unknown target; once facing it, the next frame is a look."""
        x, y = self.costmap.cell_to_world(*cell)
        pose = self.T_map_robot
        error = self.explorer.look_heading_error(math.atan2(y - pose.y, x - pose.x), pose.theta)
        return self._turn_command(error, LOOK_HEADING_TOLERANCE)

    def _clearance_at(self, points: np.ndarray) -> np.ndarray:
        """float64[T]: m from ``points`` (float[T, 2]) to the nearest blocked cell of the costmap or
        short-term reading (what the robot saw in the last second, beside it too, not only the map)."""
        clearance = self.costmap.clearance_at(points)
        distance = self.costmap.short_term.distances(points, ARC_READING_REACH)
        if distance.shape[1] == 0:
            return clearance
        return np.minimum(clearance, distance.min(axis=1))

    def _unseen_ahead(self, pose: Pose2) -> tuple[float, tuple[int, int] | None]:
        """A goto's free distance (m) before unseen space in the robot's corridor, and the nearest such
        cell (inf and None outside a goto, or when none is within reach of the stop)."""
        navigator = self.navigator
        if self.mode != Mode.GOTO or navigator is None or navigator.unseen is None:
            return math.inf, None
        cfg = self.stages.control
        reach = cfg.robot_radius + max(cfg.stop_distance, cfg.slow_distance) + cfg.corridor_margin
        r0, c0 = self.costmap.world_to_cell(pose.x - reach, pose.y - reach)
        r1, c1 = self.costmap.world_to_cell(pose.x + reach, pose.y + reach)
        rows, cols = np.nonzero(navigator.unseen[r0 : r1 + 1, c0 : c1 + 1])
        if rows.size == 0:
            return math.inf, None
        rows, cols = rows + r0, cols + c0
        res, (ox, oy) = self.costmap.resolution, self.costmap.origin
        centres = np.column_stack([grid.axis_position(cols, ox, res), grid.axis_position(rows, oy, res)])
        free, nearest = control.points_ahead(pose, centres, cfg)
        if nearest is None:
            return math.inf, None
        return free, (int(rows[nearest]), int(cols[nearest]))

    def _distance_remaining(self) -> float:
        if len(self.path_world) == 0:
            return 0.0
        pose = self.T_map_robot
        p = np.array([pose.x, pose.y])
        nearest = int(np.argmin(np.hypot(*(self.path_world - p).T)))
        rest = self.path_world[nearest:]
        return float(np.hypot(*(rest[0] - p)) + np.hypot(*np.diff(rest, axis=0).T).sum())
