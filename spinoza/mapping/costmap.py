"""One costmap per frame, in layers as Nav2's costmap_2d (DESIGN 1 and 3, "Planning").

The agent builds one :class:`Costmap` after each map update (:func:`build`) and every reader uses that
object: the planner, the explorer, the safety stop, the viser view, the dashboard's images and REST.
Its layers, in the order they are combined:

1. **Obstacle layer**: the occupancy grid's classes (:func:`spinoza.mapping.grid.classify`):
   ``blocked`` and ``unknown`` cells.
2. **Short-term layer** (:class:`ShortTermLayer`): the recent planar-map readings, as points in the
   odometry frame with their time; a reading expires ``keep`` seconds after the newest frame's time
   (``keep = 0``: only the newest frame's readings). The safety stop reads it. With
   ``CostmapConfig.mark_short_term`` its readings also mark their cells blocked for the planner (off
   by default: in a static world the occupancy grid already holds them; a world that moves turns it
   on).
3. **Inflation layer**: the exact (1, sqrt 2) chamfer distance ``o`` to the nearest blocked cell and the
   multiplier ``alpha(o)`` (:mod:`spinoza.mapping.inflation`): impassable closer than the robot's
   radius plus the clearance margin, ``alpha_max`` there, falling to 1 at the safe distance.

:meth:`Costmap.cost` gives the combined layers as Nav2's named uint8 costs (:data:`FREE_SPACE` ..
:data:`LETHAL_OBSTACLE`, :data:`NO_INFORMATION`), for display and for tests on tiny grids.

Grid layout as everywhere (DESIGN 2): ``[row, col]``, row 0 at the map's minimum y; metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Final

import numpy as np

from spinoza.mapping import grid
from spinoza.mapping.inflation import PlannerConfig, alpha, obstacle_distance

# Nav2's cost values (nav2_costmap_2d/cost_values.hpp)
FREE_SPACE: Final = 0
INSCRIBED_INFLATED_OBSTACLE: Final = 253  # the robot's centre here puts its disc on an obstacle
LETHAL_OBSTACLE: Final = 254
NO_INFORMATION: Final = 255
MAX_NON_OBSTACLE: Final = 252  # the dearest cost a cell the robot may stand on gets


@dataclass(frozen=True)
class CostmapConfig:
    """The costmap's parameters.

    Attributes:
        planner: the cost model of the inflation layer (resolution, the radius the robot keeps from
            obstacles, safe distance, alpha_max).
        short_term_keep: s a short-term reading lives after the newest frame's time (>= 0).
        mark_short_term: the short-term layer's readings mark their cells blocked.
    """

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    short_term_keep: float = 0.0
    mark_short_term: bool = False

    def __post_init__(self) -> None:
        keep = self.short_term_keep
        if not (isinstance(keep, int | float) and math.isfinite(keep) and keep >= 0):
            raise ValueError(f"short_term_keep must be a finite number of seconds >= 0, not {keep!r}")


@dataclass(frozen=True)
class ShortTermLayer:
    """Recent readings: ``points`` float64[N, 2] (m, odometry frame), ``stamps`` float64[N] (s)."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    stamps: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def add(self, points: np.ndarray, stamp: float, keep: float) -> ShortTermLayer:
        """This layer with ``points`` (float[K, 2], odometry frame) seen at ``stamp`` added and every
        reading older than ``stamp - keep`` dropped."""
        alive = self.stamps >= stamp - keep
        return ShortTermLayer(
            np.concatenate([self.points[alive], np.asarray(points, dtype=float).reshape(-1, 2)]),
            np.concatenate([self.stamps[alive], np.full(len(points), float(stamp))]),
        )


@dataclass(frozen=True)
class Costmap:
    """One frame's costmap.

    Attributes:
        resolution: m per cell; ``origin``: (x, y) m of cell (0, 0)'s lower-left corner.
        blocked, unknown: bool[R, C], disjoint: the obstacle layer (and marked short-term readings).
        clearance: float64[R, C] ``o``, m to the nearest blocked cell (``inf`` if none).
        multiplier: float64[R, C] ``alpha(o)``, ``inf`` where the robot cannot stand.
        short_term: the short-term layer the costmap was built with.
        config: what it was built with.
    """

    resolution: float
    origin: tuple[float, float]
    blocked: np.ndarray = field(repr=False)
    unknown: np.ndarray = field(repr=False)
    clearance: np.ndarray = field(repr=False)
    multiplier: np.ndarray = field(repr=False)
    short_term: ShortTermLayer = field(repr=False)
    config: CostmapConfig

    @property
    def shape(self) -> tuple[int, int]:
        rows, cols = self.blocked.shape
        return rows, cols

    @property
    def standable(self) -> np.ndarray:
        """bool[R, C]: cells where the robot's centre may be (finite multiplier)."""
        return np.isfinite(self.multiplier)

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The cell (row, col) holding the point (m), clamped to the map."""
        rows, cols = self.shape
        col = math.floor((x - self.origin[0]) / self.resolution)
        row = math.floor((y - self.origin[1]) / self.resolution)
        return min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """The centre (m) of cell (row, col)."""
        return (
            self.origin[0] + (col + 0.5) * self.resolution,
            self.origin[1] + (row + 0.5) * self.resolution,
        )

    def with_blocked(self, cells: np.ndarray) -> Costmap:
        """This costmap with ``cells`` (bool[R, C]) also blocked (and no longer unknown), its inflation
        layer recomputed: a caller's own obstacles over the frame's costmap (the frame's is unchanged)."""
        blocked = self.blocked | cells
        clearance = obstacle_distance(blocked, self.config.planner.resolution)
        return replace(
            self,
            blocked=blocked,
            unknown=self.unknown & ~cells,
            clearance=clearance,
            multiplier=alpha(clearance, self.config.planner),
        )

    def cost(self) -> np.ndarray:
        """uint8[R, C] Nav2 costs: :data:`LETHAL_OBSTACLE` on blocked cells,
        :data:`INSCRIBED_INFLATED_OBSTACLE` where the robot cannot stand, :data:`NO_INFORMATION` on
        unknown cells it could stand on, else ``alpha`` scaled from 1 (:data:`FREE_SPACE`) to
        ``alpha_max`` (:data:`MAX_NON_OBSTACLE`)."""
        a_max = self.config.planner.alpha_max
        scale = (self.multiplier - 1.0) / (a_max - 1.0) if a_max > 1.0 else np.zeros(self.shape)
        with np.errstate(invalid="ignore"):
            out = np.rint(np.clip(scale, 0.0, 1.0) * MAX_NON_OBSTACLE)
        cost = np.where(self.standable, out, INSCRIBED_INFLATED_OBSTACLE).astype(np.uint8)
        cost[self.unknown & self.standable] = NO_INFORMATION
        cost[self.blocked] = LETHAL_OBSTACLE
        return cost


def short_term_cells(
    layer: ShortTermLayer, shape: tuple[int, int], resolution: float, origin: tuple[float, float]
) -> np.ndarray:
    """bool[R, C]: the cells that hold a short-term reading."""
    out = np.zeros(shape, dtype=bool)
    if len(layer.points) == 0:
        return out
    cols = np.floor((layer.points[:, 0] - origin[0]) / resolution).astype(np.int64)
    rows = np.floor((layer.points[:, 1] - origin[1]) / resolution).astype(np.int64)
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    out[rows[inside], cols[inside]] = True
    return out


def build(
    occupancy: grid.OccupancyGrid,
    grid_config: grid.GridConfig,
    short_term: ShortTermLayer,
    config: CostmapConfig,
) -> Costmap:
    """The frame's costmap from the occupancy grid and the short-term layer (the module docstring)."""
    classes = grid.classify(occupancy.values, grid_config)
    blocked = classes == grid.BLOCKED
    unknown = classes == grid.UNKNOWN
    if config.mark_short_term:
        marked = short_term_cells(short_term, occupancy.shape, occupancy.resolution, occupancy.origin)
        blocked = blocked | marked
        unknown = unknown & ~marked
    clearance = obstacle_distance(blocked, config.planner.resolution)
    return Costmap(
        resolution=occupancy.resolution,
        origin=occupancy.origin,
        blocked=blocked,
        unknown=unknown,
        clearance=clearance,
        multiplier=alpha(clearance, config.planner),
        short_term=short_term,
        config=config,
    )
