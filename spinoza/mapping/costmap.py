"""One costmap per frame, in layers as Nav2's costmap_2d (DESIGN 1 and 3, "Planning").

The agent builds one :class:`Costmap` after each map update (:func:`build`) and every reader uses that
object: the planner, the explorer, the safety stop, the viser view, the dashboard's images and REST.
Its layers, in the order they are combined:

1. **Obstacle layer**: the occupancy grid's classes (:func:`spinoza.mapping.grid.classify`):
   ``blocked`` and ``unknown`` cells.
2. **Short-term layer** (:class:`ShortTermLayer`): the recent planar-map readings, as points in the
   odometry frame with their time; a reading expires ``keep`` seconds after the newest frame's time
   (``keep = 0``: only the newest frame's readings), and sooner when a newer frame sees its place
   again (:func:`seen_again`): what left the view, or came nearer than stereo ranges, is remembered
   that long. A reading that something nearer than stereo ranges may still hide
   (:func:`hidden_near`) may be *held*: kept as if seen again, up to a hold time after it was made.
   The safety stop and the escapes of :mod:`spinoza.navigation.yielding` read it. With
   ``CostmapConfig.mark_short_term`` its readings also mark their cells blocked for the planner (off
   by default: in a static world the occupancy grid already holds them; a world that moves turns it
   on). Its predicted discs, the places moving things are predicted to be over the next seconds,
   mark their cells for the planner with ``CostmapConfig.mark_predicted``.
3. **Inflation layer**: the exact (1, sqrt 2) chamfer distance ``o`` to the nearest blocked cell and the
   multiplier ``alpha(o)`` (:mod:`spinoza.mapping.inflation`): impassable closer than the robot's
   radius plus the clearance margin, ``alpha_max`` there, falling to 1 at the safe distance. The
   agent caps ``o`` at :data:`CLEARANCE_REACH` (every reader compares it with less) and updates it
   from the last frame's around the cells that changed, so a frame's inflation costs what the robot
   saw change, not the building's area.

:meth:`Costmap.cost` gives the combined layers as Nav2's named uint8 costs (:data:`FREE_SPACE` ..
:data:`LETHAL_OBSTACLE`, :data:`NO_INFORMATION`), for display and for tests on tiny grids.

Grid layout as everywhere (DESIGN 2): ``[row, col]``, row 0 at the map's minimum y; metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Final

import numpy as np

from spinoza.geometry import Pose2
from spinoza.mapping import grid
from spinoza.mapping.inflation import PlannerConfig, alpha, obstacle_distance, update_obstacle_distance

# Nav2's cost values (nav2_costmap_2d/cost_values.hpp)
FREE_SPACE: Final = 0
INSCRIBED_INFLATED_OBSTACLE: Final = 253  # the robot's centre here puts its disc on an obstacle
LETHAL_OBSTACLE: Final = 254
NO_INFORMATION: Final = 255
MAX_NON_OBSTACLE: Final = 252  # the dearest cost a cell the robot may stand on gets
# m: the agent's clearance is exact up to here (its readers compare it with 0.6 m at most: the safe
# distance; the report's distance figure shows up to 2 m)
CLEARANCE_REACH: Final = 2.0


@dataclass(frozen=True)
class CostmapConfig:
    """The costmap's parameters.

    Attributes:
        planner: the cost model of the inflation layer (resolution, the radius the robot keeps from
            obstacles, safe distance, alpha_max).
        short_term_keep: s a short-term reading lives after the newest frame's time (>= 0).
        mark_short_term: the short-term layer's readings mark their cells blocked.
        mark_predicted: the short-term layer's predicted discs mark their cells blocked, so the
            planner routes around where moving things will be.
        clearance_reach: m (at least the planner's safe distance): the clearance is exact up to it
            and reads it beyond. Finite, a costmap built from the previous frame's recomputes its
            inflation layer only around the cells whose class changed (:func:`build`); ``inf``
            computes it over the whole grid each time.
    """

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    short_term_keep: float = 0.0
    mark_short_term: bool = False
    mark_predicted: bool = False
    clearance_reach: float = math.inf

    def __post_init__(self) -> None:
        keep = self.short_term_keep
        if not (isinstance(keep, int | float) and math.isfinite(keep) and keep >= 0):
            raise ValueError(f"short_term_keep must be a finite number of seconds >= 0, not {keep!r}")
        reach = self.clearance_reach
        if not (isinstance(reach, int | float) and reach >= self.planner.safe_distance):
            raise ValueError(
                f"clearance_reach must be a number of metres >= the safe distance "
                f"{self.planner.safe_distance:g} m, not {reach!r}"
            )


@dataclass(frozen=True)
class ShortTermLayer:
    """Recent readings: ``points`` float64[N, 2] (m, odometry frame), ``stamps`` float64[N] (s: the
    frame that last saw or held each), ``made`` float64[N] (s: the frame that made each; NaN for a
    reading put where stereo cannot see, which is never held; the stamps when not given); and
    ``predicted`` float64[M, 3], discs (x, y, radius m, odometry frame) where moving things are
    predicted to be over the next seconds (:func:`spinoza.mapping.tracking.predicted_discs`)."""

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    stamps: np.ndarray = field(default_factory=lambda: np.zeros(0))
    predicted: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    made: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if len(self.made) != len(self.stamps):  # not given: made when stamped
            object.__setattr__(self, "made", np.array(self.stamps, dtype=float))

    def distances(self, points: np.ndarray, reach: float) -> np.ndarray:
        """float64[T, K]: m from each of ``points`` (float[T, 2], odometry frame) to each of the K
        readings within ``reach`` (m) of ``points[0]``."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        near = self.points[np.hypot(*(self.points - p[0]).T) <= reach] if len(self.points) else self.points
        return np.hypot(*(p[:, None, :] - near[None, :, :]).transpose(2, 0, 1))

    def with_predicted(self, discs: np.ndarray) -> ShortTermLayer:
        """This layer with ``discs`` (float[M, 3]: x, y, radius m) as its predicted discs."""
        return replace(self, predicted=np.asarray(discs, dtype=float).reshape(-1, 3))

    def add(
        self,
        points: np.ndarray,
        stamp: float,
        keep: float,
        seen: np.ndarray | None = None,
        out_of_view: np.ndarray | None = None,
        keep_out_of_view: float = 0.0,
        held: np.ndarray | None = None,
        made: np.ndarray | None = None,
    ) -> ShortTermLayer:
        """This layer with ``points`` (float[K, 2], odometry frame) seen at ``stamp`` added, and every
        older reading dropped that is older than ``stamp - keep`` or marked in ``seen`` (bool[N], one
        per reading of this layer: the new frame saw its place again, see :func:`seen_again`); a
        reading marked in ``out_of_view`` (bool[N]: outside the view, where no frame can see its place
        again) lives up to ``keep_out_of_view`` (s) when that is longer; one marked in ``held``
        (bool[N], :func:`hidden_near`) is kept and stamped ``stamp``. ``made`` (float[K], s; default
        ``stamp``): when each new point was made."""
        alive = self.stamps >= stamp - keep
        if out_of_view is not None:
            alive |= out_of_view & (self.stamps >= stamp - keep_out_of_view)
        if seen is not None:
            alive &= ~seen
        stamps = self.stamps
        if held is not None:
            alive |= held
            stamps = np.where(held, float(stamp), stamps)
        new_made = np.full(len(points), float(stamp)) if made is None else np.asarray(made, dtype=float)
        return ShortTermLayer(
            np.concatenate([self.points[alive], np.asarray(points, dtype=float).reshape(-1, 2)]),
            np.concatenate([stamps[alive], np.full(len(points), float(stamp))]),
            made=np.concatenate([self.made[alive], new_made]),
        )


def hidden_near(
    layer: ShortTermLayer,
    pose: Pose2,
    column_bearing: np.ndarray,
    floor_seen: np.ndarray,
    valid: np.ndarray,
    column_range: np.ndarray,
    now: float,
    reach: float,
    hold: float,
    range_tolerance: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The readings of ``layer`` something nearer than stereo ranges may still hide, bool[N], and the
    index of each reading's nearest column, int64[N].

    Such a reading lies within ``reach`` (m) of the robot at ``pose``, at a bearing inside the view
    (between the smallest and the largest of ``column_bearing``, float64[W], rad, robot frame), it
    was made (:attr:`ShortTermLayer.made`) at most ``hold`` s before ``now``, and its nearest column
    shows no floor at the image's foot (``floor_seen``, float64[W], m, is 0) and no reading as far
    as it, less ``range_tolerance`` (m; ``valid`` bool[W], ``column_range`` float64[W], m). A body
    that came nearer than stereo ranges hides the floor at the foot of every column it fills, and
    so did the surface the reading saw, as long as it stands there; a column that sees the floor,
    or sees past the reading, ends it."""
    n = len(layer.points)
    if n == 0 or len(column_bearing) == 0:
        return np.zeros(n, dtype=bool), np.zeros(n, dtype=np.int64)
    local = pose.inverse().apply(layer.points)
    bearing = np.arctan2(local[:, 1], local[:, 0])
    distance = np.hypot(local[:, 0], local[:, 1])
    order = np.argsort(column_bearing)
    sorted_bearing = column_bearing[order]
    right = np.clip(np.searchsorted(sorted_bearing, bearing), 0, len(order) - 1)
    left = np.clip(right - 1, 0, len(order) - 1)
    nearer_left = np.abs(sorted_bearing[left] - bearing) < np.abs(sorted_bearing[right] - bearing)
    column = order[np.where(nearer_left, left, right)].astype(np.int64)
    inside = (bearing >= sorted_bearing[0]) & (bearing <= sorted_bearing[-1]) & (distance <= reach)
    with np.errstate(invalid="ignore"):  # (a NaN made is never held; an invalid column's range NaN)
        recent = now - layer.made <= hold
        seen_past = valid[column] & (column_range[column] >= distance - range_tolerance)
    return inside & recent & (floor_seen[column] <= 0) & ~seen_past, column


def seen_again(
    points: np.ndarray,
    pose: Pose2,
    bearing: np.ndarray,
    reach: np.ndarray,
    angle_tolerance: float,
    range_tolerance: float,
) -> np.ndarray:
    """bool[K]: the remembered readings ``points`` (float[K, 2], m, odometry frame) whose place a new
    frame from ``pose`` saw again: a column within ``angle_tolerance`` (rad) of its bearing saw at
    least as far as it, less ``range_tolerance`` (m). ``bearing`` float64[N] (rad, robot frame) and
    ``reach`` float64[N] (m) per column: how far it saw (its reading, or the floor it saw free);
    NaN bearings saw nothing. A reading the view did not cover (beside it, or nearer than stereo
    ranges) or that something nearer hid stays remembered."""
    out = np.zeros(len(points), dtype=bool)
    seen = np.isfinite(bearing) & np.isfinite(reach)
    if len(points) == 0 or not seen.any():
        return out
    order = np.argsort(bearing[seen])
    column_bearing, column_reach = bearing[seen][order], reach[seen][order]
    local = pose.inverse().apply(np.asarray(points, dtype=float).reshape(-1, 2))
    point_bearing = np.arctan2(local[:, 1], local[:, 0])
    point_range = np.hypot(local[:, 0], local[:, 1])
    right = np.clip(np.searchsorted(column_bearing, point_bearing), 0, len(column_bearing) - 1)
    left = np.clip(right - 1, 0, len(column_bearing) - 1)
    for index in (left, right):
        near = np.abs(column_bearing[index] - point_bearing) <= angle_tolerance
        out |= near & (column_reach[index] >= point_range - range_tolerance)
    return out


@dataclass(frozen=True)
class Costmap:
    """One frame's costmap.

    Attributes:
        resolution: m per cell; ``origin``: (x, y) m of cell (0, 0)'s lower-left corner.
        blocked, unknown: bool[R, C], disjoint: the obstacle layer (and marked short-term readings).
        clearance: float64[R, C] ``o``, m to the nearest blocked cell (``inf`` if none), capped at
            ``config.clearance_reach``.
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
        col = int(grid.axis_index(x, self.origin[0], self.resolution))
        row = int(grid.axis_index(y, self.origin[1], self.resolution))
        return min(max(row, 0), rows - 1), min(max(col, 0), cols - 1)

    def clearance_at(self, points: np.ndarray) -> np.ndarray:
        """float64[T]: the clearance (m) of the cells holding ``points`` (float[T, 2], m); 0 outside
        the map."""
        rows, cols, inside = cells_of(points, self.shape, self.resolution, self.origin)
        out = np.zeros(len(rows))
        out[inside] = self.clearance[rows[inside], cols[inside]]
        return out

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """The centre (m) of cell (row, col)."""
        return (
            float(grid.axis_position(col, self.origin[0], self.resolution)),
            float(grid.axis_position(row, self.origin[1], self.resolution)),
        )

    def with_blocked(self, cells: np.ndarray) -> Costmap:
        """This costmap with ``cells`` (bool[R, C]) also blocked (and no longer unknown), its inflation
        layer recomputed: a caller's own obstacles over the frame's costmap (the frame's is unchanged)."""
        return self._with_obstacles(self.blocked | cells, self.unknown & ~cells)

    def without_blocked(self, cells: np.ndarray) -> Costmap:
        """This costmap with ``cells`` (bool[R, C]) no longer blocked (nor unknown), its inflation
        layer updated: a search that may pass cells the map holds in doubt (the frame's is unchanged)."""
        return self._with_obstacles(self.blocked & ~cells, self.unknown)

    def _with_obstacles(self, blocked: np.ndarray, unknown: np.ndarray) -> Costmap:
        """This costmap with another obstacle layer and unknown cells, its inflation layer updated
        from this one's."""
        clearance, multiplier = _inflation(blocked, self.config, self)
        return replace(self, blocked=blocked, unknown=unknown, clearance=clearance, multiplier=multiplier)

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


def cells_of(
    points: np.ndarray, shape: tuple[int, int], resolution: float, origin: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells (rows, cols int64[N]) holding ``points`` (float[N, 2], m) on a grid of ``shape``,
    ``resolution`` (m) and ``origin`` (m, cell (0, 0)'s corner), and ``inside`` bool[N]: which of
    them lie on the grid."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    cols = grid.axis_index(p[:, 0], origin[0], resolution)
    rows = grid.axis_index(p[:, 1], origin[1], resolution)
    inside = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    return rows, cols, inside


def short_term_cells(
    layer: ShortTermLayer, shape: tuple[int, int], resolution: float, origin: tuple[float, float]
) -> np.ndarray:
    """bool[R, C]: the cells that hold a short-term reading."""
    out = np.zeros(shape, dtype=bool)
    rows, cols, inside = cells_of(layer.points, shape, resolution, origin)
    out[rows[inside], cols[inside]] = True
    return out


def predicted_cells(
    layer: ShortTermLayer, shape: tuple[int, int], resolution: float, origin: tuple[float, float]
) -> np.ndarray:
    """bool[R, C]: the cells whose centre lies inside one of the layer's predicted discs."""
    out = np.zeros(shape, dtype=bool)
    for x, y, radius in layer.predicted:
        c0 = max(int(grid.axis_index(x - radius, origin[0], resolution)), 0)
        c1 = min(int(grid.axis_index(x + radius, origin[0], resolution)), shape[1] - 1)
        r0 = max(int(grid.axis_index(y - radius, origin[1], resolution)), 0)
        r1 = min(int(grid.axis_index(y + radius, origin[1], resolution)), shape[0] - 1)
        if c1 < c0 or r1 < r0:
            continue
        cx = grid.axis_position(np.arange(c0, c1 + 1), origin[0], resolution)
        cy = grid.axis_position(np.arange(r0, r1 + 1), origin[1], resolution)
        out[r0 : r1 + 1, c0 : c1 + 1] |= np.hypot(cx[None, :] - x, cy[:, None] - y) <= radius
    return out


def _inflation(
    blocked: np.ndarray, config: CostmapConfig, previous: Costmap | None
) -> tuple[np.ndarray, np.ndarray]:
    """The inflation layer (clearance, multiplier) of ``blocked``: from ``previous`` where its
    config and shape are the same and the reach is finite (only around the changed cells), else
    over the whole grid. Either way the same floats."""
    planner, reach = config.planner, config.clearance_reach
    if previous is None or previous.config != config or previous.shape != blocked.shape or reach == math.inf:
        clearance = obstacle_distance(blocked, planner.resolution, reach)
        return clearance, alpha(clearance, planner)
    clearance, window = update_obstacle_distance(
        previous.clearance, previous.blocked, blocked, planner.resolution, reach
    )
    if window is None:
        return clearance, previous.multiplier
    multiplier = previous.multiplier.copy()
    multiplier[window] = alpha(clearance[window], planner)
    return clearance, multiplier


def build(
    occupancy: grid.OccupancyGrid,
    grid_config: grid.GridConfig,
    short_term: ShortTermLayer,
    config: CostmapConfig,
    previous: Costmap | None = None,
) -> Costmap:
    """The frame's costmap from the occupancy grid and the short-term layer (the module docstring).

    ``previous``: the last frame's costmap of the same grid; with a finite ``clearance_reach`` its
    inflation layer is updated around the cells whose class changed instead of recomputed (the same
    floats). The arrays of a costmap are never written after it is built, so two may share them."""
    classes = grid.classify(occupancy.values, grid_config)
    blocked = classes == grid.BLOCKED
    unknown = classes == grid.UNKNOWN
    if config.mark_short_term:
        marked = short_term_cells(short_term, occupancy.shape, occupancy.resolution, occupancy.origin)
        blocked = blocked | marked
        unknown = unknown & ~marked
    if config.mark_predicted:
        marked = predicted_cells(short_term, occupancy.shape, occupancy.resolution, occupancy.origin)
        blocked = blocked | marked
        unknown = unknown & ~marked
    clearance, multiplier = _inflation(blocked, config, previous)
    return Costmap(
        resolution=occupancy.resolution,
        origin=occupancy.origin,
        blocked=blocked,
        unknown=unknown,
        clearance=clearance,
        multiplier=multiplier,
        short_term=short_term,
        config=config,
    )
