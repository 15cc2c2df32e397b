"""Localisation from the robot's own stereo (issue 13): the correction ``T_map_odom`` (ROS REP-105's
frames map, odom and base_link) that keeps the map true while the odometry drifts.

Each frame the :class:`Localiser` predicts ``T_map_robot = T_map_odom * T_odom_robot``, matches the
frame's readings against its :class:`~spinoza.mapping.surfaces.SurfaceMap` about that prediction
(:func:`spinoza.mapping.scan_match.match`) and, when the match is used, moves ``T_map_odom`` so that
the prediction becomes the match. The occupancy grid is then updated at the corrected pose (by the
agent), and the surface map too.

The odometry prior's spread grows with the motion since the last match, as AMCL's motion model
does (:class:`LocalisationConfig`: per square-root metre driven and per square-root radian turned,
both the agent's belief of its base, not the simulation's model), and falls to the match's
covariance after a match. After :attr:`LocalisationConfig.lost_after` frames in a row whose match
was poor, the localiser reports itself ``lost`` and searches its whole window without a prior
(a kidnap: the robot was moved and its wheels did not feel it) until a match is used again, or
until :attr:`LocalisationConfig.give_up_after` frames more, when it gives up: the failure is
counted and reported, and the odometry's pose stands. While the match is poor, the surface map is
not updated, so a wrong pose does not enter it.

The truth is never read: the readings, the odometry and the localiser's own map only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Final

import numpy as np

from spinoza.geometry import Pose2
from spinoza.mapping import scan_match, surfaces
from spinoza.mapping.grid import GridConfig
from spinoza.mapping.scan_match import Match, MatchConfig, Readings
from spinoza.mapping.surfaces import SurfaceMap
from spinoza.validation import require_count, require_positive

IDENTITY: Final = Pose2(0.0, 0.0, 0.0)
# statuses of a search that found no pose to use: they count towards lost and stay out of the map
REJECTED: Final = ("poor", "ambiguous")
# m beyond the grid's range the surface map holds about the robot when it maps a frame: every
# reading it enters lies inside it
SURFACE_MARGIN: Final = 0.5


@dataclass(frozen=True)
class LocalisationConfig:
    """Parameters of the localiser (module docstring); lengths m, angles rad.

    Attributes:
        match: the scan matcher's.
        linear_per_metre: the prior's translation spread per square-root metre driven.
        angular_per_metre: its heading spread per square-root metre driven.
        angular_per_radian: its heading spread per square-root radian turned.
        linear_floor, angular_floor: the prior's least spread (the match's own precision).
        lost_after: poor matches in a row after which the localiser searches without a prior.
        give_up_after: frames lost after which it gives the search up: the odometry's pose stands
            as the map's (the failure is counted in :attr:`LocalisationReport.failures`), the
            surface map follows it, and matching starts again with the prior.
        surface_range: readings nearer than this enter the surface map (their range is precise:
            3 cm at 1.5-2 m on the shipped rig, 7-15 cm beyond 2.5 m).
    """

    match: MatchConfig = field(default_factory=MatchConfig)
    linear_per_metre: float = 0.03
    angular_per_metre: float = math.radians(2.5)
    angular_per_radian: float = 0.02
    linear_floor: float = 0.005
    angular_floor: float = math.radians(0.2)
    lost_after: int = 3
    give_up_after: int = 10
    surface_range: float = 2.0

    def __post_init__(self) -> None:
        positive = (
            "linear_per_metre",
            "angular_per_metre",
            "angular_per_radian",
            "linear_floor",
            "angular_floor",
            "surface_range",
        )
        require_positive({f"LocalisationConfig.{name}": getattr(self, name) for name in positive})
        require_count(
            {
                "LocalisationConfig.lost_after": self.lost_after,
                "LocalisationConfig.give_up_after": self.give_up_after,
            }
        )

    def surface_grid(self, resolution: float, footprint_radius: float) -> GridConfig:
        """The surface map's evidence grid: the paper's steps, out to the matcher's range."""
        return GridConfig(
            resolution=resolution, max_range=self.surface_range, footprint_radius=footprint_radius
        )


@dataclass(frozen=True)
class LocalisationReport:
    """What the localiser reports after a frame (plain values).

    ``T_map_odom`` the correction; ``status`` the last match's (:data:`scan_match.MATCH_STATUSES`);
    ``lost`` whether it is searching without a prior; ``score`` the last match's mean likelihood;
    ``covariance`` float64[3, 3] (x m, y m, theta rad) of the last search (NaN when none ran);
    ``readings`` those that took part; ``matched_frames`` and ``frames`` how many frames were matched
    and seen; ``failures`` how many times it gave a search up (``give_up_after``).
    """

    T_map_odom: Pose2
    status: str
    lost: bool
    score: float
    covariance: np.ndarray
    readings: int
    matched_frames: int
    frames: int
    failures: int = 0


class Localiser:
    """The correction ``T_map_odom`` over a run, and the surface map it matches against."""

    def __init__(
        self,
        config: LocalisationConfig,
        resolution: float,
        footprint_radius: float,
        T_map_odom: Pose2 = IDENTITY,
    ) -> None:
        """A localiser with an empty surface map at ``resolution`` (m per cell), which grows by
        whole chunks to hold every frame's readings (:meth:`map_surfaces`), its evidence cleared
        under the robot's disc of ``footprint_radius`` (m), and the correction ``T_map_odom`` so far."""
        self.config = config
        self.grid_config = config.surface_grid(resolution, footprint_radius)
        self.surfaces = SurfaceMap.covering((0.0, 0.0), (0.0, 0.0), self.grid_config)
        self.T_map_odom = T_map_odom
        self._T_odom_last: Pose2 | None = None
        self._variance = (config.linear_floor**2, config.angular_floor**2)  # (m^2, rad^2) of the prediction
        self._poor = 0
        self.last: Match | None = None
        self.matched_frames = 0
        self.frames = 0
        self.failures = 0

    @property
    def lost(self) -> bool:
        return self._poor >= self.config.lost_after

    def correct(self, T_odom_robot: Pose2, samples: Readings) -> Pose2:
        """The frame's corrected pose ``T_map_robot``, from the odometry pose and the frame's
        readings (:func:`spinoza.mapping.scan_match.readings`)."""
        cfg = self.config
        if self._T_odom_last is not None:
            motion = self._T_odom_last.between(T_odom_robot)
            driven, turned = math.hypot(motion.x, motion.y), abs(motion.theta)
            linear, angular = self._variance
            self._variance = (
                linear + cfg.linear_per_metre**2 * driven,
                angular + cfg.angular_per_metre**2 * driven + cfg.angular_per_radian**2 * turned,
            )
        self._T_odom_last = T_odom_robot
        predicted = self.T_map_odom.compose(T_odom_robot)
        m = cfg.match
        reach = scan_match.window_reach(m, self.lost)
        centre = (predicted.x, predicted.y)
        likelihood = scan_match.likelihood_field(
            self.surfaces.points_near(centre, reach),
            centre,
            reach,
            m,
            self.surfaces.unknown_near(centre, reach),
        )
        prior = None if self.lost else (math.sqrt(self._variance[0]), math.sqrt(self._variance[1]))
        result = scan_match.match(likelihood, samples, predicted, prior, m)
        self.last = result
        self.frames += 1
        if result.status == "matched":
            self.matched_frames += 1
            self._poor = 0
            self.T_map_odom = result.T_map_robot.compose(T_odom_robot.inverse())
            cov = result.covariance
            self._variance = (
                max(float(cov[0, 0] + cov[1, 1]) / 2.0, cfg.linear_floor**2),
                max(float(cov[2, 2]), cfg.angular_floor**2),
            )
        elif result.status in REJECTED:
            self._poor += 1
            if self._poor >= cfg.lost_after + cfg.give_up_after:
                # no pose found: the odometry's stands, and the search starts again from it
                self.failures += 1
                self._poor = 0
                self.last = dataclasses.replace(result, status="gave_up")
        return self.T_map_odom.compose(T_odom_robot)

    def map_surfaces(
        self, T_map_robot: Pose2, bearing: np.ndarray, range_: np.ndarray, valid: np.ndarray
    ) -> None:
        """Enter the frame's readings (float64[N] bearing rad, range m; bool[N] those to use) into
        the surface map at ``T_map_robot``, unless the frame's match was poor or ambiguous."""
        if self.last is not None and self.last.status in REJECTED:
            return
        reach = self.grid_config.max_range + SURFACE_MARGIN
        x, y = T_map_robot.x, T_map_robot.y
        self.surfaces = self.surfaces.grown_to_cover(
            (x - reach, y - reach), (x + reach, y + reach), self.grid_config
        )
        self.surfaces = surfaces.update(self.surfaces, T_map_robot, bearing, range_, valid, self.grid_config)

    def report(self) -> LocalisationReport:
        last = self.last
        return LocalisationReport(
            T_map_odom=self.T_map_odom,
            status="none" if last is None else last.status,
            lost=self.lost,
            score=0.0 if last is None else last.score,
            covariance=np.full((3, 3), np.nan) if last is None else last.covariance,
            readings=0 if last is None else last.readings,
            matched_frames=self.matched_frames,
            frames=self.frames,
            failures=self.failures,
        )
