"""The inflation layer's functional core (DESIGN 3 "Planning", paper 5.1): obstacle distance and the
cost multiplier.

* :func:`obstacle_distance` ``o(i)``: the exact (1, sqrt 2) chamfer distance, in metres, from every
  cell to the nearest blocked cell (optionally capped at a reach); :func:`update_obstacle_distance`
  the same after a change, recomputed only around the cells that changed.
* :func:`alpha` ``alpha(o)``: the cost multiplier, ``inf`` (impassable) closer than the robot radius,
  ``alpha_max`` at the radius, falling linearly to 1 at the safe distance.

Distances are computed in cell units (steps 1 and sqrt 2) and multiplied by the resolution once, so
that whole-cell distances are exact floats (``o = 4 * 0.05`` is exactly ``0.2``). A blocked cell has
``o = 0`` and is impassable whatever the robot radius, also with radius 0. The costmap
(:mod:`spinoza.mapping.costmap`) computes both once per frame; the planner
(:mod:`spinoza.navigation.planning`) waves over the multiplier.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

IMPASSABLE = math.inf  # the multiplier and the distance of a cell the robot cannot enter


@dataclass(frozen=True)
class PlannerConfig:
    """Parameters of the cost model (DESIGN 3 defaults, the paper's where it gives one).

    Attributes:
        resolution: cell side, m per cell (> 0).
        robot_radius: m (>= 0); cells with obstacle distance under it are impassable.
        safe_distance: m (> robot_radius); from here on the multiplier is 1.
        alpha_max: the multiplier at the robot radius (finite, >= 1).
    """

    resolution: float = 0.05
    robot_radius: float = 0.20
    safe_distance: float = 0.60
    alpha_max: float = 8.0

    def __post_init__(self) -> None:
        _check_resolution(self.resolution)
        r, s, a = self.robot_radius, self.safe_distance, self.alpha_max
        if not _is_real(r) or not math.isfinite(r) or r < 0:
            raise ValueError(f"robot_radius must be a finite number of metres >= 0, not {_show(r)}")
        if not _is_real(s) or not math.isfinite(s):
            raise ValueError(f"safe_distance must be a finite number of metres, not {_show(s)}")
        if s <= r:
            raise ValueError(f"safe_distance {s:g} m must be greater than robot_radius {r:g} m")
        if not _is_real(a) or not math.isfinite(a) or a < 1:
            raise ValueError(f"alpha_max must be a finite number >= 1, not {_show(a)}")


# -- validation ------------------------------------------------------------------------------------


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


def _show(value: Any) -> str:
    """A number as Python writes it (``0.05``, not ``np.float64(0.05)``); anything else by repr."""
    return repr(float(value)) if _is_real(value) else repr(value)


def _check_resolution(resolution: Any) -> float:
    if not _is_real(resolution) or not math.isfinite(resolution) or resolution <= 0:
        raise ValueError(f"resolution must be a positive number of metres per cell, not {_show(resolution)}")
    return float(resolution)


def _check_grid(array: Any, name: str) -> np.ndarray:
    grid = np.asarray(array)
    if grid.ndim != 2 or grid.size == 0:
        raise ValueError(f"{name} must be a non-empty 2-D grid [rows, cols], got shape {grid.shape}")
    if grid.dtype != np.bool_:
        raise ValueError(f"{name} must be a bool array, got dtype {grid.dtype}")
    return np.ascontiguousarray(grid)


# -- obstacle distance -----------------------------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _chamfer(blocked: np.ndarray, resolution: float) -> np.ndarray:  # pragma: no cover - compiled
    """float64[R, C] (1, sqrt 2) chamfer distance: two raster sweeps in cells, then times resolution.

    The sweeps run on a buffer with an ``inf`` border, so no neighbour needs a bounds test.
    """
    rows, cols = blocked.shape
    s = np.sqrt(2.0)
    d = np.full((rows + 2, cols + 2), np.inf)
    for r in range(1, rows + 1):  # forward: left, up-left, up, up-right
        up = d[r - 1]
        cur = d[r]
        line = blocked[r - 1]
        left = np.inf
        for c in range(1, cols + 1):
            if line[c - 1]:
                left = 0.0
            else:
                v = min(left + 1.0, up[c] + 1.0)
                left = min(v, min(up[c - 1], up[c + 1]) + s)
            cur[c] = left
    out = np.empty((rows, cols))
    for r in range(rows, 0, -1):  # backward: right, down-right, down, down-left
        down = d[r + 1]
        cur = d[r]
        right = np.inf
        for c in range(cols, 0, -1):
            v = cur[c]
            if v != 0.0:
                v = min(v, right + 1.0, down[c] + 1.0)
                v = min(v, min(down[c - 1], down[c + 1]) + s)
                cur[c] = v
            right = v
            out[r - 1, c - 1] = v * resolution
    return out


def obstacle_distance(blocked: np.ndarray, resolution: float, reach: float = math.inf) -> np.ndarray:
    """``o(i)``: the exact (1, sqrt 2) chamfer distance from each cell to the nearest blocked cell.

    The distance is the length of the shortest 8-connected chain of cells from the cell to a blocked
    cell, steps of 1 (orthogonal) and sqrt 2 (diagonal) cells; nothing obstructs it and the grid's
    border is not an obstacle. Two raster sweeps (Borgefors' 3x3 mask) compute it exactly: every
    shortest chain can be reordered into straight runs handled by the first sweep and the second.

    Args:
        blocked: bool[R, C], True where the cell is an obstacle.
        resolution: m per cell (> 0).
        reach: m (> 0): distances beyond it read ``reach``; those up to it are the same floats as
            without it. A finite reach is what lets :func:`update_obstacle_distance` recompute only
            around the cells that changed.

    Returns:
        float64[R, C] metres: 0 on blocked cells, ``+inf`` (or ``reach``) everywhere if nothing is
        blocked.
    """
    res = _check_resolution(resolution)
    grid = _check_grid(blocked, "blocked")
    if reach == math.inf:
        return _chamfer(grid, res)
    return _capped(_chamfer(grid, 1.0), _check_reach(reach, res), res)


def _check_reach(reach: float, resolution: float) -> float:
    """The reach in cells; ValueError unless it is a number of metres > 0."""
    if not _is_real(reach) or not reach > 0:
        raise ValueError(f"reach must be a number of metres > 0, not {_show(reach)}")
    return float(reach) / resolution


def _capped(cells: np.ndarray, reach_cells: float, resolution: float) -> np.ndarray:
    # in cell units, then times the resolution once: the uncapped path's floats (v * resolution)
    return np.minimum(cells, reach_cells) * resolution


def update_obstacle_distance(
    clearance: np.ndarray, before: np.ndarray, blocked: np.ndarray, resolution: float, reach: float
) -> tuple[np.ndarray, tuple[slice, slice] | None]:
    """:func:`obstacle_distance` with a finite ``reach`` for ``blocked``, from ``clearance``, the same
    for ``before`` (bool[R, C]), recomputed only where a cell may have changed.

    A capped distance changes only within ``reach`` (Chebyshev, in cells, which never exceeds the
    chamfer distance) of a cell whose class changed; the shortest chain to any blocked cell within
    ``reach`` lies in the box spanned by the two cells. So the window of the changed cells grown by
    ``reach`` is recomputed from the blocked cells of that window grown by ``reach`` again, and the
    result is the same floats as :func:`obstacle_distance` over the whole grid (a test checks it).

    Returns:
        (float64[R, C] distances, the window recomputed as (rows, cols) slices, or None when nothing
        changed; then the array is ``clearance`` itself, not a copy).
    """
    res = _check_resolution(resolution)
    reach_cells = _check_reach(reach, res)
    changed = np.asarray(before) != np.asarray(blocked)
    rows = np.flatnonzero(changed.any(axis=1))
    if rows.size == 0:
        return clearance, None
    cols = np.flatnonzero(changed.any(axis=0))
    margin = math.ceil(reach_cells) + 1
    n_rows, n_cols = blocked.shape

    def grown(lo: int, hi: int, by: int, size: int) -> tuple[int, int]:
        return max(lo - by, 0), min(hi + 1 + by, size)

    r0, r1 = grown(int(rows[0]), int(rows[-1]), margin, n_rows)
    c0, c1 = grown(int(cols[0]), int(cols[-1]), margin, n_cols)
    s0, s1 = grown(r0, r1 - 1, margin, n_rows)
    t0, t1 = grown(c0, c1 - 1, margin, n_cols)
    source = np.ascontiguousarray(blocked[s0:s1, t0:t1], dtype=np.bool_)
    window = _capped(_chamfer(source, 1.0)[r0 - s0 : r1 - s0, c0 - t0 : c1 - t0], reach_cells, res)
    out = clearance.copy()
    out[r0:r1, c0:c1] = window
    return out, (slice(r0, r1), slice(c0, c1))


# -- cost multiplier -------------------------------------------------------------------------------


def alpha(o: np.ndarray, config: PlannerConfig) -> np.ndarray:
    """The cost multiplier ``alpha(o)`` of the paper's 5.1 (any shape).

    ``inf`` where ``o < robot_radius`` or ``o == 0`` (a blocked cell, also with radius 0);
    ``alpha_max`` at ``o = robot_radius``, falling linearly to 1 at ``o = safe_distance``; 1 beyond
    (and where ``o = inf``, nothing blocked).

    Args:
        o: float64[...] obstacle distance in metres (from :func:`obstacle_distance`), no NaN, >= 0.
        config: the radius, safe distance and ``alpha_max``.

    Returns:
        float64[...] of the same shape, values in ``[1, alpha_max]`` or ``inf``.
    """
    dist = np.asarray(o, dtype=np.float64)
    if np.isnan(dist).any() or (dist < 0).any():
        raise ValueError("o must hold obstacle distances >= 0 in metres (no NaN, no negative value)")
    r, s, a_max = config.robot_radius, config.safe_distance, config.alpha_max
    with np.errstate(invalid="ignore"):
        ramp = a_max - (a_max - 1.0) * (dist - r) / (s - r)
    out = np.where(dist >= s, 1.0, ramp)
    out[(dist < r) | (dist == 0.0)] = IMPASSABLE
    return out
