"""The localiser's own map of surfaces (issue 13): where the readings fell, to a fraction of a cell.

The occupancy grid (:mod:`spinoza.mapping.grid`) marks each reading's whole range interval: right for
planning (the surface is somewhere in it) and too coarse to match against (a wall is a band of
cells). A :class:`SurfaceMap` keeps, per cell of the same lattice:

* ``evidence``, an occupancy grid of the readings' *points* (each reading's interval shrunk to its
  range, :func:`spinoza.mapping.grid.update` with ``range_near = range_far = range``), out to
  ``max_range``: the cell a reading falls in steps up, the cells its ray crosses before it step down;
* ``sums``, the running mean of the points that fell in the cell (their x and y, m, map frame), over
  about the last :data:`MEAN_HITS` of them, so that the surface is where the readings put it and
  follows a map that the localiser corrects.

:meth:`SurfaceMap.points_near` gives the surface points (the means of the blocked cells) within a
window, and :meth:`SurfaceMap.unknown_near` the cells never seen there: what
:func:`spinoza.mapping.scan_match.likelihood_field` is made of. Both read a window only, so their cost
does not grow with the map.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from spinoza.geometry import Pose2
from spinoza.mapping import grid
from spinoza.mapping.grid import (
    BLOCKED_THRESHOLD,
    CLEAR_THRESHOLD,
    GridConfig,
    OccupancyGrid,
    axis_index,
    axis_position,
    covering,
    grown_to_cover,
)

# hits a cell's mean point averages over (older ones fade by (MEAN_HITS - 1) / MEAN_HITS per hit)
MEAN_HITS: Final = 20


@dataclass(frozen=True)
class SurfaceMap:
    """``evidence`` the points' occupancy grid; ``sums`` float64[R, C, 3] (sum x m, sum y m, weight)
    per cell of it (module docstring)."""

    evidence: OccupancyGrid
    sums: np.ndarray

    @classmethod
    def empty(cls, size_m: tuple[float, float], config: GridConfig) -> SurfaceMap:
        evidence = OccupancyGrid.empty(size_m, config)
        return cls(evidence, np.zeros((*evidence.shape, 3)))

    @classmethod
    def covering(cls, lo: tuple[float, float], hi: tuple[float, float], config: GridConfig) -> SurfaceMap:
        """An empty surface map of the whole chunks covering the box from ``lo`` to ``hi`` (m)
        (:func:`spinoza.mapping.grid.covering`)."""
        evidence = covering(lo, hi, config)
        return cls(evidence, np.zeros((*evidence.shape, 3)))

    def grown_to_cover(
        self, lo: tuple[float, float], hi: tuple[float, float], config: GridConfig
    ) -> SurfaceMap:
        """This map grown by whole chunks to cover the box from ``lo`` to ``hi`` (m), the new cells
        unknown and without points (itself when it covers it already)."""
        evidence, growth = grown_to_cover(self.evidence, lo, hi, config)
        if not growth.grew:
            return self
        return SurfaceMap(evidence, growth.pad(self.sums, 0.0))

    def points_near(self, centre: tuple[float, float], reach: float) -> np.ndarray:
        """float64[P, 2] (m, map frame): the mean points of the blocked cells within the square of
        half-side ``reach`` (m) about ``centre``."""
        r0, r1, c0, c1 = _window(self.evidence, centre, reach)
        if r0 >= r1 or c0 >= c1:
            return np.zeros((0, 2))
        sums = self.sums[r0:r1, c0:c1]
        blocked = (self.evidence.values[r0:r1, c0:c1] >= BLOCKED_THRESHOLD) & (sums[..., 2] > 0)
        chosen = sums[blocked]
        return chosen[:, :2] / chosen[:, 2:3]

    def unknown_near(
        self, centre: tuple[float, float], reach: float
    ) -> tuple[np.ndarray, tuple[float, float], float]:
        """bool[R', C']: the cells never seen (neither clear nor blocked) within the square of
        half-side ``reach`` about ``centre``, the world position (m) of its first cell's corner and
        the cell size (m): what :func:`spinoza.mapping.scan_match.likelihood_field` takes."""
        r0, r1, c0, c1 = _window(self.evidence, centre, reach)
        res = self.evidence.resolution
        ox, oy = self.evidence.origin
        origin = (float(axis_position(c0, ox, res, 0.0)), float(axis_position(r0, oy, res, 0.0)))
        values = self.evidence.values[r0:r1, c0:c1]
        return (values > CLEAR_THRESHOLD) & (values < BLOCKED_THRESHOLD), origin, res


def update(
    surfaces: SurfaceMap,
    pose: Pose2,
    bearing: np.ndarray,
    range_: np.ndarray,
    valid: np.ndarray,
    config: GridConfig,
) -> SurfaceMap:
    """The map after one frame's readings (float64[N] bearing rad, robot frame; range m; bool[N]
    valid: those to use) seen from ``pose`` (``T_map_robot``): the evidence stepped, the points within
    ``config.max_range`` averaged into their cells, and the cells that turned clear forgotten."""
    rng = np.where(valid, range_, 0.0)
    evidence = grid.update(surfaces.evidence, pose, np.where(valid, bearing, 0.0), rng, rng, valid, config)
    sums = surfaces.sums.copy()
    hit = valid & (rng <= config.max_range)
    heading = pose.theta + bearing[hit]
    x = pose.x + rng[hit] * np.cos(heading)
    y = pose.y + rng[hit] * np.sin(heading)
    res = evidence.resolution
    rows = axis_index(y, evidence.origin[1], res)
    cols = axis_index(x, evidence.origin[0], res)
    inside = (rows >= 0) & (rows < evidence.shape[0]) & (cols >= 0) & (cols < evidence.shape[1])
    rows, cols, x, y = rows[inside], cols[inside], x[inside], y[inside]
    fade = (MEAN_HITS - 1) / MEAN_HITS
    for r, c, px, py in zip(rows, cols, x, y, strict=True):
        cell = sums[r, c]
        if cell[2] >= MEAN_HITS - 1:
            cell *= fade
        cell += (px, py, 1.0)
    # cells the frame's rays turned clear forget their points (a moved box, an early wrong pose)
    r0, r1, c0, c1 = _window(evidence, (pose.x, pose.y), config.max_range + res)
    window = sums[r0:r1, c0:c1]
    window[evidence.values[r0:r1, c0:c1] <= CLEAR_THRESHOLD] = 0.0
    return SurfaceMap(evidence, sums)


def _window(grid: OccupancyGrid, centre: tuple[float, float], reach: float) -> tuple[int, int, int, int]:
    """(r0, r1, c0, c1): the cells of ``grid`` within the square of half-side ``reach`` (m) about
    ``centre``, clipped to the grid (empty, r0 >= r1 or c0 >= c1, when it lies outside)."""
    rows, cols = grid.shape
    r0, c0 = grid.world_to_cell(centre[0] - reach, centre[1] - reach)
    r1, c1 = grid.world_to_cell(centre[0] + reach, centre[1] + reach)
    return max(r0, 0), min(r1 + 1, rows), max(c0, 0), min(c1 + 1, cols)
