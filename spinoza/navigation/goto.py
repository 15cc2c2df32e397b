"""Going to a goal that does not give up (DESIGN 3 "Planning"; Nav2's planner patience).

The paper's robot re-plans on every map update; so does :class:`GoalNavigator`, on every frame's
costmap. One frame without a plan proves little (a spurious reading beside the robot, a goal the
stereo has not yet seen clear: far readings have wide range intervals, and their blocked cells reach
towards the robot), so when no path reaches the goal the robot *approaches* it: it goes to the
reachable cell nearest the goal (:func:`approach`), looking at it on the way, and the map near the
goal sharpens as the intervals narrow. The goal is reported unreachable only when
:attr:`GotoConfig.patience_frames` frames in a row have had no path to the goal while the robot
stood as near it as the map lets it, or made no progress for :attr:`GotoConfig.progress_frames`
frames, and with the reason (:class:`Unreachable`). Progress is either coming
:attr:`GotoConfig.progress` nearer the goal by the way the robot can go (the approach's length plus
the straight line from its end) or moving :attr:`GotoConfig.movement` from where the robot last made
progress (Nav2's SimpleProgressChecker: 0.5 m in 10 s). The second keeps a robot on a detour that
grows as the map reveals it (``office``: the way round a desk is longer at every frame for 10 s)
from being called stuck while it drives.

* ``goal_blocked``: the goal's cell is blocked, or closer to a blocked cell than the robot's body;
* ``goal_enclosed``: the goal is free, but walled off from the robot;
* ``robot_enclosed``: the robot is walled in (the cells it can reach are fewer than those around
  the goal);
* ``goal_unseen``: the goal lies in unseen space that held the robot (below): the robot cannot
  tell whether it is free, and does not drive there blind.

The planner leads through unknown space (DESIGN 3), and the safety stop also stops the robot
before unknown space in its corridor (:func:`spinoza.navigation.control.follow`'s ``unseen_ahead``;
unknown regions of at least :attr:`GotoConfig.unknown_region_cells`, so that a speck amid clear floor
does not): a wall no stereo can see (``stripes``' blank wall) leaves the floor before it unknown and
gives the stop no reading. Usually the cameras, facing the way, clear it within a frame; when the
unseen space still holds the robot after :attr:`GotoConfig.unseen_patience_frames` frames, the
unknown cells within :data:`spinoza.navigation.explore.LOOK_EXCLUDE_CELLS` of where it held it
become obstacles for this goal (:meth:`spinoza.mapping.costmap.Costmap.with_blocked`), while they
stay unknown, and the robot plans round them.

A robot inside the inflated zone first leaves it down the distance gradient
(:func:`spinoza.navigation.escape.escape_multiplier`); a goal in the inflated zone but clear of the
robot's body is entered the same way (:func:`spinoza.navigation.escape.goal_region`).

Functional core over the costmap's arrays; the only state is the count of frames without a plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import cv2
import numpy as np

from spinoza.mapping.costmap import Costmap
from spinoza.mapping.grid import Growth
from spinoza.navigation import escape, planning
from spinoza.navigation.explore import LOOK_EXCLUDE_CELLS, disc_mask, require_count

Cell = tuple[int, int]


class Unreachable(StrEnum):
    """Why a goal was given up (the strings are the wire format)."""

    GOAL_BLOCKED = "goal_blocked"
    GOAL_ENCLOSED = "goal_enclosed"
    ROBOT_ENCLOSED = "robot_enclosed"
    GOAL_UNSEEN = "goal_unseen"


@dataclass(frozen=True)
class GotoConfig:
    """``patience_frames``: frames in a row without a path to the goal, standing as near it as the
    map lets the robot (within ``approach_tolerance``, m) or making no progress, before the goal is
    unreachable (>= 1); ``body_radius`` (m): the robot's own radius, how close to a blocked cell a
    goal may lie; ``progress`` (m) how much nearer the robot must come, or ``movement`` (m) how far
    it must move, within ``progress_frames`` frames not to count as stuck (module docstring);
    ``unknown_region_cells``
    the fewest cells of an unknown region that stops the robot (about its footprint), and
    ``unseen_patience_frames`` the frames unseen space may hold it before it becomes an obstacle
    (module docstring). The counts are whole numbers >= 1 (ValueError naming the field)."""

    patience_frames: int = 6
    body_radius: float = 0.20
    approach_tolerance: float = 0.15
    progress: float = 0.10
    movement: float = 0.5
    progress_frames: int = 20
    unknown_region_cells: int = 50
    unseen_patience_frames: int = 2

    def __post_init__(self) -> None:
        for name, unit in (
            ("patience_frames", "frames"),
            ("progress_frames", "frames"),
            ("unknown_region_cells", "cells"),
            ("unseen_patience_frames", "frames"),
        ):
            require_count(getattr(self, name), name, unit)
        for name in ("body_radius", "progress", "movement"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float) and value >= 0):
                raise ValueError(f"{name} must be a number of metres >= 0, not {value!r}")


@dataclass(frozen=True)
class GotoStep:
    """One re-plan: the ``plan`` (to the goal, or with ``approaching`` to the reachable cell nearest
    it; None: neither this frame), ``failures`` the frames in a row without a path to the goal or
    progress towards it, and ``unreachable`` the reason once patience has run out."""

    plan: planning.Plan | None
    failures: int
    unreachable: Unreachable | None
    approaching: bool = False


def travel_multiplier(costmap: Costmap, start: Cell, goal: Cell | None, body_radius: float) -> np.ndarray:
    """The costmap's multiplier with the robot's way out of an inflated zone and, with a ``goal``, the
    way into an inflated goal made passable."""
    cfg = costmap.config.planner
    mult = escape.escape_multiplier(
        costmap.clearance, costmap.multiplier, costmap.blocked, start, cfg.robot_radius, cfg.alpha_max,
        cfg.resolution,
    )  # fmt: skip
    if goal is not None:
        mult = escape.goal_region(
            costmap.clearance, mult, costmap.blocked, goal, cfg.robot_radius, body_radius, cfg.alpha_max,
            cfg.resolution,
        )  # fmt: skip
    return mult


def why_unreachable(
    costmap: Costmap, multiplier: np.ndarray, start: Cell, goal: Cell, body_radius: float
) -> Unreachable:
    """The reason no path joins ``start`` and ``goal`` on ``multiplier`` (the module docstring)."""
    if costmap.blocked[goal] or costmap.clearance[goal] < body_radius or not np.isfinite(multiplier[goal]):
        return Unreachable.GOAL_BLOCKED
    res = costmap.config.planner.resolution
    around_robot = np.isfinite(planning.wavefront(multiplier, [start], res)).sum()
    around_goal = np.isfinite(planning.wavefront(multiplier, [goal], res)).sum()
    return Unreachable.ROBOT_ENCLOSED if around_robot < around_goal else Unreachable.GOAL_ENCLOSED


def approach(multiplier: np.ndarray, start: Cell, goal: Cell, resolution: float) -> planning.Plan | None:
    """The path from ``start`` to the cell the robot can reach nearest ``goal`` (Euclidean; ties to the
    cheaper), on ``multiplier``; None when that is ``start`` itself or nothing is reachable."""
    wave = planning.wavefront(multiplier, [start], resolution)
    reachable = np.isfinite(wave)
    if not reachable.any():
        return None
    rows, cols = np.nonzero(reachable)
    gap = np.hypot(rows - goal[0], cols - goal[1])
    best = np.flatnonzero(gap == gap.min())
    pick = int(best[np.argmin(wave[rows[best], cols[best]])])
    target = (int(rows[pick]), int(cols[pick]))
    if target == start:
        return None
    back = planning.descend(wave, target, multiplier, resolution)
    if back is None:
        return None
    path = back[::-1]
    return planning.Plan(
        cost=float(wave[target]),
        length=planning.path_length(path, resolution),
        path=path,
        wave=wave,
        clearance=np.zeros(0),
        multiplier=multiplier,
    )


def unknown_regions(unknown: np.ndarray, min_cells: int) -> np.ndarray:
    """bool[R, C]: the unknown cells in 8-connected regions of at least ``min_cells`` cells."""
    if min_cells <= 1 or not unknown.any():
        return unknown
    _, labels, stats, _ = cv2.connectedComponentsWithStats(unknown.astype(np.uint8), connectivity=8)
    big = stats[:, cv2.CC_STAT_AREA] >= min_cells
    big[0] = False  # label 0: the known cells
    return big[np.asarray(labels, dtype=np.intp)]


class GoalNavigator:
    """Re-plans to one goal every frame and gives up only after its patience (module docstring)."""

    def __init__(self, goal: Cell, config: GotoConfig) -> None:
        self.goal = goal
        self.config = config
        self.failures = 0
        self.nearest = math.inf  # m: the least distance to the goal by the way (module docstring)
        self.since_progress = 0  # frames since the robot last made progress (module docstring)
        self.progress_at: Cell | None = None  # the robot's cell when it last made progress
        self.unseen: np.ndarray | None = None  # bool[R, C]: the unknown space that stops the robot
        self.excluded: np.ndarray | None = None  # bool[R, C]: unseen space that held the robot
        self.held_at: Cell | None = None  # the unseen cell that held the robot since the last frame
        self.held_frames = 0  # frames in a row in which unseen space held the robot

    def grown(self, growth: Growth) -> None:
        """The map grew (:func:`spinoza.mapping.grid.grown_to_cover`): every cell index moves with it
        and the unseen space that held the robot is kept."""
        self.goal = growth.shift(self.goal)
        if self.progress_at is not None:
            self.progress_at = growth.shift(self.progress_at)
        if self.held_at is not None:
            self.held_at = growth.shift(self.held_at)
        if self.excluded is not None:
            self.excluded = growth.pad(self.excluded, False)
        self.unseen = None if self.unseen is None else growth.pad(self.unseen, False)

    def _unseen_near_goal(self, resolution: float) -> bool:
        """Whether the goal's cell or a cell within the robot's body of it is unseen space that held
        the robot (then the goal is blocked by what the robot could not see, not by what it saw)."""
        if self.excluded is None or not self.excluded.any():
            return False
        cells = math.ceil(self.config.body_radius / resolution)
        return bool(self.excluded[disc_mask(self.excluded.shape, self.goal, cells)].any())

    def held_by_unseen(self, cell: Cell | None) -> None:
        """Told by the follower which unseen cell held the robot this control period (None: none)."""
        if cell is not None:
            self.held_at = cell

    def replan(self, costmap: Costmap, start: Cell, new_frame: bool = True) -> GotoStep:
        """The plan from the robot's cell ``start`` on this frame's costmap; a failure counts towards
        the patience only on a ``new_frame`` (not when the goal was just set on the same map)."""
        unknown = costmap.unknown
        if self.excluded is None or self.excluded.shape != unknown.shape:
            self.excluded = np.zeros(unknown.shape, dtype=bool)
        if new_frame:
            held_at, self.held_at = self.held_at, None
            if held_at is not None and unknown[held_at]:
                self.held_frames += 1
                if self.held_frames >= self.config.unseen_patience_frames:
                    self.excluded |= unknown & disc_mask(unknown.shape, held_at, LOOK_EXCLUDE_CELLS)
                    self.held_frames = 0
            else:
                self.held_frames = 0
        unobservable = self.excluded & unknown
        if unobservable.any():  # the goto's own obstacles: unseen space that held the robot
            costmap = costmap.with_blocked(unobservable)
        self.unseen = unknown_regions(costmap.unknown, self.config.unknown_region_cells)
        mult = travel_multiplier(costmap, start, self.goal, self.config.body_radius)
        plan = None
        if not costmap.blocked[self.goal]:
            plan = planning.plan_on(costmap.clearance, mult, start, self.goal, costmap.resolution)
        if plan is not None:
            self.failures, self.nearest, self.since_progress, self.progress_at = 0, math.inf, 0, None
            return GotoStep(plan, 0, None)
        nearer = approach(mult, start, self.goal, costmap.resolution)
        # how far the robot is from the goal by the way it can go: along the approach, then straight
        end = start if nearer is None else nearer.path[-1]
        distance = (0.0 if nearer is None else nearer.length) + costmap.resolution * math.hypot(
            end[0] - self.goal[0], end[1] - self.goal[1]
        )
        anchor = start if self.progress_at is None else self.progress_at
        moved = costmap.resolution * math.hypot(start[0] - anchor[0], start[1] - anchor[1])
        if distance < self.nearest - self.config.progress or moved >= self.config.movement:
            self.nearest, self.since_progress, self.progress_at = min(distance, self.nearest), 0, start
        elif new_frame:
            self.since_progress += 1
        there = nearer is None or nearer.length <= self.config.approach_tolerance
        if there or self.since_progress >= self.config.progress_frames:
            self.failures += int(new_frame)
        else:
            self.failures = 0  # the robot can still get nearer: the map near the goal may yet clear
        reason = None
        if self.failures >= self.config.patience_frames:
            reason = why_unreachable(costmap, mult, start, self.goal, self.config.body_radius)
            if reason == Unreachable.GOAL_BLOCKED and self._unseen_near_goal(costmap.resolution):
                reason = Unreachable.GOAL_UNSEEN
        return GotoStep(nearer, self.failures, reason, approaching=nearer is not None)
