"""Exploration (paper 5.2, DESIGN 3 "Exploration"): go to the nearest reachable unknown region.

The planner's wavefront is started at once from every unknown cell the robot could stand on
(``d = 0`` there); following it from the robot leads to the nearest such cell, the cost weighting
keeping the path away from obstacles. Exploration ends when no such cell can be reached, and then
says how many unknown cells are left and why each is out of reach:

* ``too_close_to_obstacles``: within the robot radius of a blocked cell, so no place the robot could
  stand (and it was never seen well enough to call it clear or blocked);
* ``enclosed``: far enough from obstacles, but walled off from the robot by blocked cells or by the
  robot-radius margin around them;
* ``unobservable``: the robot stood next to them, looked, and still could not tell (a textureless
  surface gives stereo nothing, so the space in front of it stays unknown).

The robot never drives into unknown space while exploring: the path ends at the *frontier*, the last
cell of the way from which the robot's whole footprint is known, and there the robot looks at the
target. If the target is still
unknown after a look, the caller excludes it (and the unknown cells around it) from the sources: that
is how a blank wall, which no stereo can see, is explored without driving into it.

Functional core over the grid's classes (bool arrays): no world, no stereo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from spinoza import planning

Cell = tuple[int, int]


@dataclass(frozen=True)
class UnknownReport:
    """What is left unknown when exploration ends, in cells, and why it cannot be reached."""

    unknown_cells: int
    too_close_to_obstacles: int
    enclosed: int
    unobservable: int = 0

    def as_dict(self) -> dict[str, int]:
        return {
            "unknown_cells": self.unknown_cells,
            "too_close_to_obstacles": self.too_close_to_obstacles,
            "enclosed": self.enclosed,
            "unobservable": self.unobservable,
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
    ``wave`` is the exploration wave (float64[R, C], weighted m, inf where no unknown is reachable).
    """

    done: bool
    target: Cell | None
    path: list[Cell]
    cost: float
    report: UnknownReport | None
    wave: np.ndarray = field(compare=False, repr=False)
    multiplier: np.ndarray = field(compare=False, repr=False)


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
    standable = np.isfinite(multiplier)
    # the cells the robot can get to from where it stands, unknown cells being passable
    reach = planning.wavefront(multiplier, [start], config.resolution) if standable[start] else None
    reachable = np.isfinite(reach) if reach is not None else np.zeros_like(standable)
    looked = np.zeros_like(unknown) if excluded is None else excluded & unknown
    too_close = unknown & ~standable & ~looked
    enclosed = unknown & standable & ~reachable & ~looked
    return UnknownReport(int(unknown.sum()), int(too_close.sum()), int(enclosed.sum()), int(looked.sum()))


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
    sources = np.asarray(unknown, dtype=bool) & np.isfinite(multiplier)
    if excluded is not None:
        sources &= ~np.asarray(excluded, dtype=bool)
    wave = planning.wavefront(multiplier, sources, cfg.resolution)
    row, col = start
    if not (0 <= row < wave.shape[0] and 0 <= col < wave.shape[1]):
        raise ValueError(f"start {start} is outside the grid of shape {wave.shape}")
    path = planning.descend(wave, start, multiplier, cfg.resolution) if np.isfinite(wave[start]) else None
    if path is None:
        report = unknown_report(blocked, unknown, start, cfg, excluded)
        return ExplorationStep(True, None, [], float("inf"), report, wave, multiplier)
    # the frontier: the last cell of the way from which the robot's whole footprint is known space
    footprint = math.ceil(cfg.robot_radius / cfg.resolution)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * footprint + 1, 2 * footprint + 1))
    # (the unknown cells the robot's own body covers now do not count: it is already standing there)
    own = disc_mask(wave.shape, (row, col), footprint + 1)
    beyond = np.asarray(unknown, dtype=bool) & ~own
    near_unknown = cv2.dilate(beyond.astype(np.uint8), kernel).astype(bool)
    first = next((i for i, cell in enumerate(path) if near_unknown[cell]), len(path) - 1)
    frontier = path[: max(first, 1)]
    return ExplorationStep(False, path[-1], frontier, float(wave[start]), None, wave, multiplier)
