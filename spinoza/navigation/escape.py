"""The way out of an inflated zone, as Nav2 gets a robot out of its inscribed area.

A robot whose centre stands closer to a blocked cell than the radius it keeps (a spurious reading
beside it, or a wall it was pushed against) has no finite multiplier under it, so no wave reaches it
and it would have no plan. :func:`escape_multiplier` makes the inflated cells around the robot
passable at a high price that grows towards the obstacle: the wave then leads out of the zone down
the distance gradient (towards larger ``o``), by the shortest way, and no path ever runs along the
zone further than :data:`ESCAPE_REACH` cells from where the robot stands. Blocked cells stay
impassable, except the robot's own cell (it stands there, whatever the map says).

The same rule serves a goal that lies in the inflated zone but outside every blocked cell's physical
reach (``o`` at least the robot's own radius): :func:`goal_region` lets the last cells of the way
into it.
"""

from __future__ import annotations

import math
from typing import Final

import cv2
import numpy as np

Cell = tuple[int, int]

ESCAPE_COST: Final = 20.0  # times alpha_max: what a step inside the zone costs at its outer edge
ESCAPE_REACH: Final = 2  # cells beyond the kept radius a way out may run from its cell


def _zone(
    clearance: np.ndarray,
    multiplier: np.ndarray,
    blocked: np.ndarray,
    cell: Cell,
    reach_cells: int,
    min_clearance: float,
) -> np.ndarray:
    """bool[R, C]: the inflated, unblocked cells with ``o >= min_clearance`` connected to ``cell``
    (8-connected) within ``reach_cells`` of it."""
    rows, cols = multiplier.shape
    r0, c0 = max(cell[0] - reach_cells, 0), max(cell[1] - reach_cells, 0)
    r1, c1 = min(cell[0] + reach_cells + 1, rows), min(cell[1] + reach_cells + 1, cols)
    window = ~np.isfinite(multiplier[r0:r1, c0:c1]) & ~blocked[r0:r1, c0:c1]
    window &= clearance[r0:r1, c0:c1] >= min_clearance
    window[cell[0] - r0, cell[1] - c0] = True
    _, labels = cv2.connectedComponents(window.astype(np.uint8), connectivity=8)
    out = np.zeros(multiplier.shape, dtype=bool)
    out[r0:r1, c0:c1] = labels == labels[cell[0] - r0, cell[1] - c0]
    return out


def _priced(
    multiplier: np.ndarray,
    clearance: np.ndarray,
    zone: np.ndarray,
    kept_radius: float,
    alpha_max: float,
    resolution: float,
) -> np.ndarray:
    out = multiplier.copy()
    depth = np.maximum(kept_radius - np.minimum(clearance[zone], kept_radius), 0.0) / resolution
    out[zone] = ESCAPE_COST * alpha_max * (1.0 + depth)
    return out


def escape_multiplier(
    clearance: np.ndarray,
    multiplier: np.ndarray,
    blocked: np.ndarray,
    start: Cell,
    kept_radius: float,
    alpha_max: float,
    resolution: float,
) -> np.ndarray:
    """``multiplier`` (float64[R, C]) with the robot's way out of the inflated zone it stands in made
    passable (the module docstring); ``multiplier`` itself when the robot's cell is standable."""
    if math.isfinite(multiplier[start]):
        return multiplier
    reach = math.ceil(kept_radius / resolution) + ESCAPE_REACH
    zone = _zone(clearance, multiplier, blocked, start, reach, 0.0)
    return _priced(multiplier, clearance, zone, kept_radius, alpha_max, resolution)


def goal_region(
    clearance: np.ndarray,
    multiplier: np.ndarray,
    blocked: np.ndarray,
    goal: Cell,
    kept_radius: float,
    body_radius: float,
    alpha_max: float,
    resolution: float,
) -> np.ndarray:
    """``multiplier`` with the way into an inflated goal cell made passable, when the goal is at least
    ``body_radius`` (m) from every blocked cell; ``multiplier`` itself otherwise or when the goal
    cell is standable."""
    if math.isfinite(multiplier[goal]) or blocked[goal] or clearance[goal] < body_radius:
        return multiplier
    reach = math.ceil((kept_radius - body_radius) / resolution) + ESCAPE_REACH
    zone = _zone(clearance, multiplier, blocked, goal, reach, body_radius)
    return _priced(multiplier, clearance, zone, kept_radius, alpha_max, resolution)
