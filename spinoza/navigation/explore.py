"""Exploration (paper 5.2, DESIGN 3 "Exploration"): go to the nearest reachable unknown region.

The paper's wave starts at once from every unknown cell the robot could stand on (``d = 0`` there);
following it from the robot leads to the nearest such cell, the cost weighting keeping the path away
from obstacles. The same nearest cell and the same path, cell for cell, are found by searching from
the robot over the wave's steps walked backwards, stopped at the nearest such cell, and descending a
wave computed over the region searched (:func:`spinoza.navigation.planning.nearest_source`): a
re-plan's work then follows the distance to the nearest unknown cell, not the building's size.
Exploration ends when no such cell has been reachable for :data:`PATIENCE_FRAMES` frames in a row
(Nav2's planner patience; the goal navigator has its own). Meanwhile the robot keeps to its last
step while that step's target is still unknown, and otherwise turns on the spot to look all round:
a passage that one frame's stray marks closed opens again when the next frames' rays cross it.
Before either, a re-plan that found no source searches again with the map's *disputed* cells
passable (:func:`disputed_cells`: blocked by one net mark, crossed as free in
:data:`DISPUTED_SEEN_FREE` frames), for a region of at least :data:`DISPUTED_MIN_REGION` standable
unknown cells behind them, when the caller asks for it (``AgentConfig.explore_disputed``, off by
default); the robot goes as near as the frame's own costmap lets it (:func:`within_reach`) and
looks, and a phantom mark in a doorway is cleared by the rays that cross it. The exploration ends
when no search finds a source. It
then says how many unknown cells are left and why each is out of reach:

* ``too_close_to_obstacles``: within the robot radius of a blocked cell, so no place the robot could
  stand (and it was never seen well enough to call it clear or blocked);
* ``enclosed``: far enough from obstacles, but walled off from the robot by blocked cells or by the
  robot-radius margin around them;
* ``unobservable``: the robot stood next to them, looked, and still could not tell (a textureless
  surface gives stereo nothing, so the space in front of it stays unknown);
* ``too_small``: with a ``min_region`` above 1, standable and reachable, but in an 8-connected region
  of standable unknown cells smaller than that, which exploration leaves out on purpose.

``min_region`` (cells, :data:`MIN_REGION` 1: every cell, the paper's rule) is Yamauchi's minimum
frontier size: a region of standable unknown cells smaller than it is no source. With the guarded
grid rule most of an exploration's last minutes went to such cells, one to a few at the foot of a
wall whose face is still unknown (README, "False free cells": 5 cells measured).

The robot never drives into unknown space while exploring: the path ends at the *frontier*, the last
cell of the way from which the robot's whole footprint is known, and there the robot looks at the
target. If the target is still
unknown after a look, the caller excludes it (and the unknown cells around it) from the sources: that
is how a blank wall, which no stereo can see, is explored without driving into it.

Functional cores over the grid's classes or the costmap's arrays (:func:`explore`,
:func:`explore_on`, :func:`unknown_report`), and the state machine that strings the re-plans and
looks together (:class:`Explorer`): no world, no stereo.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import StrEnum

import cv2
import numpy as np

from spinoza.geometry import wrap_angle
from spinoza.mapping.grid import Growth
from spinoza.navigation import planning

Cell = tuple[int, int]

LOOK_HEADING_TOLERANCE = 0.2  # rad: facing an exploration target closely enough to look at it
LOOK_EXCLUDE_CELLS = 8  # cells (0.4 m at 0.05 m): what one fruitless look rules out around its target
MIN_REGION = 1  # cells: the smallest region of standable unknown cells that is a source (1: all)
# frames in a row without a reachable source before exploration ends; meanwhile the explorer holds
# its last step while that step's target is unknown, and otherwise the robot turns on the spot at
# LOOK_AROUND_TURN: 16 frames (8 s at 2 Hz) at 0.8 rad/s is a whole turn. One frame's
# stray marks can close the one way out of where the robot stands (Willow, seed 14: a 0.7 m passage
# shut for one frame at 666 s and exploration ended at 0.086 explored; the next frame opened it again)
PATIENCE_FRAMES = 16
LOOK_AROUND_TURN = 0.8  # rad/s
# A re-plan that finds no source searches again with the cells the map holds in doubt passable (a
# *disputed* cell: blocked by one net mark, and crossed as free in at least DISPUTED_SEEN_FREE
# frames), for a region of at least DISPUTED_MIN_REGION standable unknown cells (2.5 m^2 at
# 0.05 m) behind them, and the robot goes as near as the map lets it and looks (Explorer). Willow,
# seed 14, ended with 0.746 explored, its rooms shut by such marks in their doorways: with them
# passable 0.858 of its floor was reachable; at the end of the small worlds' explorations no such
# region is left (the largest 206 cells, `office` seed 1; at one frame seen free the outside of a
# wall in `office` and `stripes`)
DISPUTED_SEEN_FREE = 2
DISPUTED_MIN_REGION = 1000


@dataclass(frozen=True)
class UnknownReport:
    """What is left unknown when exploration ends, in cells, and why it cannot be reached."""

    unknown_cells: int
    too_close_to_obstacles: int
    enclosed: int
    unobservable: int = 0
    too_small: int = 0

    def as_dict(self) -> dict[str, int]:
        return {
            "unknown_cells": self.unknown_cells,
            "too_close_to_obstacles": self.too_close_to_obstacles,
            "enclosed": self.enclosed,
            "unobservable": self.unobservable,
            "too_small": self.too_small,
        }


@dataclass(frozen=True)
class ExplorationStep:
    """The result of one exploration re-plan.

    ``done`` is True when no unknown cell the robot could stand on is reachable; then ``path`` is
    empty and ``report`` says what is left. Otherwise ``target`` is the nearest reachable unknown
    cell, at weighted ``cost`` (m), and ``path`` (cells from the robot, included) leads to the frontier
    before it: the last cell of the way there whose footprint (the robot radius around it) holds no
    unknown cell, so that the robot's body stays in known space (just the robot's cell when the
    target is that close).
    ``search`` is the search from the robot that found it
    (:func:`spinoza.navigation.planning.nearest_source`).
    """

    done: bool
    target: Cell | None
    path: list[Cell]
    cost: float
    report: UnknownReport | None
    search: planning.NearestSource = field(compare=False, repr=False)
    multiplier: np.ndarray = field(compare=False, repr=False)

    @property
    def wave(self) -> np.ndarray:
        """float64[R, C]: the search's weighted metres from the robot's cell, final up to ``cost``,
        upper bounds or inf beyond (when ``done``, finite exactly on the cells the robot can reach);
        made when asked for (a display), since the search itself stays near the robot."""
        return self.search.reach


def require_count(value: object, name: str, unit: str) -> None:
    """ValueError, naming ``name``, unless ``value`` is a whole number of ``unit`` >= 1."""
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a whole number of {unit} >= 1, not {value!r}")


def require_min_region(min_region: object) -> None:
    """ValueError unless ``min_region`` is a whole number of cells >= 1."""
    require_count(min_region, "min_region", "cells")


def small_regions(cells: np.ndarray, min_region: int) -> np.ndarray:
    """bool[R, C]: the ``cells`` (bool[R, C]) in 8-connected regions of fewer than ``min_region``."""
    if min_region <= 1 or not cells.any():
        return np.zeros_like(cells, dtype=bool)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(cells.astype(np.uint8), connectivity=8)
    small = stats[:, cv2.CC_STAT_AREA] < min_region
    small[0] = False  # the background
    return small[np.asarray(labels, dtype=np.int64)] & cells


def disc_mask(shape: tuple[int, ...], center: Cell, radius_cells: float) -> np.ndarray:
    """bool[R, C]: the cells within ``radius_cells`` of ``center``."""
    rows, cols = np.ogrid[: shape[0], : shape[1]]
    return (rows - center[0]) ** 2 + (cols - center[1]) ** 2 <= radius_cells**2


def unknown_report(
    blocked: np.ndarray,
    unknown: np.ndarray,
    start: Cell,
    config: planning.PlannerConfig,
    excluded: np.ndarray | None = None,
) -> UnknownReport:
    """Count the unknown cells and sort them by why the robot at ``start`` cannot reach them
    (``excluded``: the cells it looked at and could not tell)."""
    multiplier = planning.alpha(planning.obstacle_distance(blocked, config.resolution), config)
    return unknown_report_on(multiplier, unknown, start, config.resolution, excluded)


def unknown_report_on(
    multiplier: np.ndarray,
    unknown: np.ndarray,
    start: Cell,
    resolution: float,
    excluded: np.ndarray | None = None,
    travel_multiplier: np.ndarray | None = None,
    min_region: int = MIN_REGION,
    reach: np.ndarray | None = None,
) -> UnknownReport:
    """:func:`unknown_report` over a cost multiplier already computed (float64[R, C]);
    ``travel_multiplier`` and ``min_region`` as in :func:`explore_on`. ``reach`` (float64[R, C],
    finite exactly on the cells the robot can get to: a search from ``start`` that found no source)
    saves searching again."""
    standable = np.isfinite(multiplier)
    travel = multiplier if travel_multiplier is None else travel_multiplier
    # the cells the robot can get to from where it stands, unknown cells being passable
    if reach is None and np.isfinite(travel[start]):
        reach = planning.wavefront(travel, [start], resolution)
    reachable = np.isfinite(reach) if reach is not None else np.zeros_like(standable)
    looked = np.zeros_like(unknown) if excluded is None else excluded & unknown
    too_close = unknown & ~standable & ~looked
    enclosed = unknown & standable & ~reachable & ~looked
    too_small = small_regions(unknown & standable & ~looked, min_region) & reachable
    return UnknownReport(
        int(unknown.sum()), int(too_close.sum()), int(enclosed.sum()), int(looked.sum()), int(too_small.sum())
    )


def explore(
    blocked: np.ndarray,
    unknown: np.ndarray,
    start: Cell,
    config: planning.PlannerConfig | None = None,
    excluded: np.ndarray | None = None,
) -> ExplorationStep:
    """One exploration re-plan from the robot's cell ``start`` on the grid's classes.

    blocked, unknown: bool[R, C] (disjoint). Unknown cells are passable; the sources are the unknown
    cells at least the robot radius from every blocked cell, less ``excluded`` (bool[R, C]: looked at
    and still unknown).
    """
    cfg = planning.PlannerConfig() if config is None else config
    multiplier = planning.alpha(
        planning.obstacle_distance(np.asarray(blocked, dtype=bool), cfg.resolution), cfg
    )
    return explore_on(multiplier, np.asarray(unknown, dtype=bool), start, cfg, excluded)


def explore_on(
    multiplier: np.ndarray,
    unknown: np.ndarray,
    start: Cell,
    config: planning.PlannerConfig,
    excluded: np.ndarray | None = None,
    travel_multiplier: np.ndarray | None = None,
    min_region: int = MIN_REGION,
) -> ExplorationStep:
    """:func:`explore` over a cost multiplier already computed (float64[R, C], ``inf`` where the
    robot cannot stand): the sources are the unknown cells where it is finite, in 8-connected
    regions of at least ``min_region`` such cells. ``travel_multiplier`` (default ``multiplier``) is
    the one the wave travels over: the robot's way out of an inflated zone
    (:func:`spinoza.navigation.escape.escape_multiplier`) is passable there, not a source."""
    cfg = config
    travel = multiplier if travel_multiplier is None else travel_multiplier
    sources = unknown & np.isfinite(multiplier)
    if excluded is not None:
        sources &= ~np.asarray(excluded, dtype=bool)
    sources &= ~small_regions(sources, min_region)
    row, col = start
    if not (0 <= row < travel.shape[0] and 0 <= col < travel.shape[1]):
        raise ValueError(f"start {start} is outside the grid of shape {travel.shape}")
    nearest = planning.nearest_source(travel, sources, start, cfg.resolution)
    path = nearest.path
    if not path:
        report = unknown_report_on(
            multiplier, unknown, start, cfg.resolution, excluded, travel, min_region, reach=nearest.reach
        )
        return ExplorationStep(True, None, [], float("inf"), report, nearest, travel)
    # the frontier: the last cell of the way from which the robot's whole footprint is known space
    # (the unknown cells the robot's own body covers now do not count: it is already standing there)
    footprint = math.ceil(cfg.robot_radius / cfg.resolution)
    near_unknown = _near_unknown_along(path, unknown, start, footprint)
    first = next((i for i, near in enumerate(near_unknown) if near), len(path) - 1)
    frontier = path[: max(first, 1)]
    return ExplorationStep(False, path[-1], frontier, nearest.cost, None, nearest, travel)


def disputed_cells(
    values: np.ndarray, seen_free: np.ndarray, blocked_threshold: int, step: int
) -> np.ndarray:
    """bool[R, C]: the cells the map holds in doubt: blocked by one net mark (``values``, uint8[R, C],
    in ``[blocked_threshold, blocked_threshold + step)``) and crossed as free in at least
    :data:`DISPUTED_SEEN_FREE` frames (``seen_free``, uint8[R, C]): a phantom mark in a passage the
    robot saw through from elsewhere, where a wall is rarely crossed."""
    one_mark = (values >= blocked_threshold) & (values < blocked_threshold + step)
    return one_mark & (seen_free >= DISPUTED_SEEN_FREE)


def within_reach(step: ExplorationStep, travel: np.ndarray) -> ExplorationStep:
    """``step`` (a search over a relaxed costmap) with its path cut before the first cell the
    robot may not enter on ``travel`` (float64[R, C], the frame's own multiplier): as near as the map
    lets it go; just its own cell when the first step is refused."""
    path = step.path
    first = next((i for i, cell in enumerate(path) if not np.isfinite(travel[cell])), len(path))
    return replace(step, path=path[: max(first, 1)])


def _near_unknown_along(path: list[Cell], unknown: np.ndarray, start: Cell, footprint: int) -> list[bool]:
    """For each cell of ``path``: whether an unknown cell lies within ``footprint`` cells of it, the
    cells within ``footprint + 1`` of ``start`` (the robot's own body) not counted. Computed on the
    path's bounding box grown by the footprint, so its cost follows the path, not the grid."""
    rows = [r for r, _ in path]
    cols = [c for _, c in path]
    r0, r1 = max(min(rows) - footprint, 0), min(max(rows) + footprint + 1, unknown.shape[0])
    c0, c1 = max(min(cols) - footprint, 0), min(max(cols) + footprint + 1, unknown.shape[1])
    window = unknown[r0:r1, c0:c1].copy()
    own = disc_mask(window.shape, (start[0] - r0, start[1] - c0), footprint + 1)
    window &= ~own
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * footprint + 1, 2 * footprint + 1))
    near = cv2.dilate(window.astype(np.uint8), kernel, borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return [bool(near[r - r0, c - c0]) for r, c in path]


class ExplorerState(StrEnum):
    """Where the explorer is (the strings are the wire format)."""

    TRAVELLING = "travelling"  # following the path to the frontier before the target
    LOOKING = "looking"  # at the frontier, facing the target for a frame
    CHECKING = "checking"  # no source reachable for fewer than PATIENCE_FRAMES frames: turning round
    DONE = "done"  # no reachable unknown cell the robot could stand on is left


class Explorer:
    """Exploration's state machine (paper 5.2 with the look at the frontier; the module docstring).

    Each frame :meth:`replan` first judges the last look: a target still unknown after the robot faced
    it for a whole frame is excluded with the unknown cells within :data:`LOOK_EXCLUDE_CELLS` of it
    (stereo cannot tell what is there: a textureless surface). Then it plans from the robot's cell to
    the nearest reachable unknown cell, leaving an inflated zone first
    (:func:`spinoza.navigation.escape.escape_multiplier`): an exploration never ends because the
    robot's own cell is inflated. :meth:`arrived` is told when the robot reached the frontier; it then
    turns to face the target (:meth:`look_heading_error`). A frontier once reached stays reached
    while the re-plans' paths end at it (:attr:`at_frontier`): the follower judges arrival along the
    robot's heading (a frontier's end the safety stop keeps it from is as good as reached), so a
    robot that turned away to look would otherwise be sent back to the path, turn to it, arrive
    again, and never finish the look (Willow stood so from 5400 s, README "Building-scale worlds").
    A re-plan that finds no source ends the exploration only when ``patience_frames`` re-plans in a
    row found none; any source found starts the count again. Until then the explorer holds its last
    step while that step's target is still unknown and not yet looked at (so a passage that flickers
    shut does not turn the robot away from its look: Willow, seed 14, turned back and forth so for
    2300 s), and otherwise is ``checking``, the robot turning on the spot.
    """

    def __init__(
        self,
        shape: tuple[int, int],
        config: planning.PlannerConfig,
        min_region: int = MIN_REGION,
        patience_frames: int = PATIENCE_FRAMES,
    ) -> None:
        require_min_region(min_region)
        require_count(patience_frames, "patience_frames", "frames")
        self.config = config
        self.min_region = min_region  # cells (explore_on)
        self.patience_frames = patience_frames
        self.fruitless = 0  # re-plans in a row that found no source
        self.excluded = np.zeros(shape, dtype=bool)  # looked at, still unknown
        self.state = ExplorerState.TRAVELLING
        self.step: ExplorationStep | None = None
        self._faced = False
        self._reached: Cell | None = None  # the end cell of the path whose frontier the robot reached
        self._through_disputed = False  # the step came from the search through disputed cells

    def replan(
        self,
        multiplier: np.ndarray,
        travel: np.ndarray,
        unknown: np.ndarray,
        start: Cell,
        disputed: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
    ) -> ExplorationStep:
        """One re-plan on the frame's costmap: ``multiplier`` (sources where finite), ``travel`` the
        multiplier the wave crosses, ``unknown`` bool[R, C], ``start`` the robot's cell.
        ``disputed`` gives the (multiplier, travel) of the costmap with its disputed cells passable
        (:data:`DISPUTED_SEEN_FREE`), asked for only when the frame's own finds no source: then a
        source there, in a region of at least :data:`DISPUTED_MIN_REGION` cells, is the step, its
        path cut where the frame's ``travel`` stops the robot (:func:`within_reach`), and it stands
        (without that search again) until its target is looked at or known, or the frame's own
        search finds a source."""
        kept = self.step
        if self._faced and kept is not None and kept.target is not None:
            target = kept.target
            if unknown[target]:
                self.excluded |= unknown & disc_mask(unknown.shape, target, LOOK_EXCLUDE_CELLS)
            kept = None  # looked at: done with, whatever came of it
        self._faced = False
        own = unknown.copy()
        own[start] = False  # the robot stands there: not a target
        step = explore_on(multiplier, own, start, self.config, self.excluded, travel, self.min_region)
        through_disputed = False
        if (
            step.done
            and self._through_disputed
            and kept is not None
            and kept.target is not None
            and unknown[kept.target]
        ):
            return kept  # on its way to look through disputed cells: the step stands
        if step.done and disputed is not None:
            relaxed_multiplier, relaxed_travel = disputed()
            # the region's size is counted before the cells looked at are left out, so that the
            # looks' exclusions do not cut a room into pieces too small to search for
            behind = own & ~small_regions(own & np.isfinite(relaxed_multiplier), DISPUTED_MIN_REGION)
            relaxed = explore_on(
                relaxed_multiplier, behind, start, self.config, self.excluded, relaxed_travel,
                self.min_region,
            )  # fmt: skip
            if not relaxed.done:
                step, through_disputed = within_reach(relaxed, travel), True
        self._through_disputed = through_disputed
        if not step.done:
            self.fruitless = 0
            self.step, self.state = step, ExplorerState.TRAVELLING
            return step
        self.fruitless += 1
        if self.fruitless >= self.patience_frames:
            self.step, self.state = step, ExplorerState.DONE
            return step
        if kept is not None and kept.target is not None and unknown[kept.target]:
            # hold the last plan while its target is still unknown, as Nav2's controller follows the
            # last path while the planner fails: a passage one frame's marks shut is no reason to
            # turn away from the look the robot was making
            return kept
        self.step, self.state = step, ExplorerState.CHECKING
        return step

    def restart(self) -> None:
        """A new exploration begins: its patience counts afresh (the cells looked at stay excluded)."""
        self.fruitless = 0
        self.state = ExplorerState.TRAVELLING

    @property
    def done(self) -> bool:
        """Whether the exploration has ended: no source for :attr:`patience_frames` re-plans."""
        return self.state == ExplorerState.DONE

    def grown(self, growth: Growth) -> None:
        """The map grew (:func:`spinoza.mapping.grid.grown_to_cover`): the cells looked at move with
        it; the last step, over the old cells, is dropped (the frame's re-plan makes a new one), and
        with it a look not yet judged."""
        self.excluded = growth.pad(self.excluded, False)
        self.step = None
        self._through_disputed = False
        self._faced = False
        self._reached = None

    def arrived(self) -> None:
        """Told by the follower that the robot reached the current path's frontier."""
        if self.step is not None and self.step.path:
            self._reached = self.step.path[-1]

    @property
    def at_frontier(self) -> bool:
        """Whether the current path ends at the frontier the robot reached (:meth:`arrived`) and a
        target is left to look at: then the robot looks, whatever its heading."""
        step = self.step
        return (
            step is not None
            and step.target is not None
            and bool(step.path)
            and step.path[-1] == self._reached
        )

    def look_heading_error(self, heading_to_target: float, theta: float) -> float:
        """The heading error (rad) to the target from the robot's heading ``theta``; within
        :data:`LOOK_HEADING_TOLERANCE` the robot is facing it and the next frame is a look."""
        error = wrap_angle(heading_to_target - theta)
        self.state = ExplorerState.LOOKING
        if abs(error) <= LOOK_HEADING_TOLERANCE:
            self._faced = True
        return error
