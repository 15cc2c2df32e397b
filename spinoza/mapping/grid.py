"""The occupancy grid (DESIGN 3 "Occupancy grid", paper 4): ray updates from planar maps, classes, files.

A functional core over plain arrays: it knows nothing of the world, the renderer, stereo or the planner.
The stereo stage's planar map comes in as its arrays (``bearing``, ``range_near``, ``range_far``,
``valid``), and the planner gets plain bool grids from :func:`classify`.

Layout (DESIGN 2): ``values[row, col]``, row 0 at the world's minimum y, column 0 at the minimum x;
:attr:`OccupancyGrid.origin` is the world position (m) of cell (0, 0)'s lower-left corner. Cell
``(row, col)`` covers ``[ox + col r, ox + (col + 1) r) x [oy + row r, oy + (row + 1) r)``. Exported images
(:func:`to_ros`, :func:`to_png`) flip the rows so that north is up.

Values are ``uint8``: 0 is certainly free, 255 certainly occupied, :data:`INITIAL_VALUE` 128 is the
paper's 50 % "unknown". Each reading steps cells by :data:`STEP` (the paper's 30), clamped to 0..255.

The update rule (:func:`update`), decisions written down here:

* Every valid column casts a ray from the robot's centre ``(pose.x, pose.y)`` at heading
  ``pose.theta + bearing``; the ray is walked with Amanatides and Woo's exact traversal, so every cell
  the ray passes through is visited once, in order, with the distances ``[t_enter, t_exit)`` (m) at
  which the ray enters and leaves it. Cells are half-open, so a point on a boundary belongs to the cell
  the ray enters there; a ray through a cell corner steps along x first and visits one of the two cells
  that touch the corner.
* A cell is *marked* (stepped up) when its piece of the ray meets the range interval
  ``[range_near, min(range_far, max_range)]``: ``t_enter <= far`` and ``t_exit > near``. The cell
  holding the near point is therefore marked, not cleared.
* A cell is *cleared* (stepped down) when the ray leaves it before the near point: ``t_exit <= near``.
  Only cells the free part of the ray crosses completely are cleared; a partly crossed cell may hold the
  surface.
* A reading whose near edge lies beyond ``max_range`` marks nothing and clears the cells the ray leaves
  before ``max_range`` (``t_exit <= max_range``); the cell holding the point at ``max_range`` is left
  alone, by the same rule as above. A far edge beyond ``max_range`` (or ``inf``) is clipped to it.
* Each cell changes at most once per frame, by one step. When one ray clears a cell and another marks
  it in the same frame, *marking wins* (the cell steps up): a missed obstacle can hit the robot, a
  phantom one only costs a detour, and the next frame will clear it if it is not there.
* Cells lying wholly inside the robot's footprint (a disc of ``footprint_radius`` about its centre: all
  four corners within the radius), and the cell holding the centre itself, are then *set* to 0 (not
  stepped): the robot stands there, so nothing else can, and this overrides any mark of the same frame.
  Only wholly covered cells, so that a cell the robot shares with a wall it touches is not called free.
  ``footprint_radius = 0`` turns footprint clearing off.
* Invalid columns change nothing (their arrays may hold NaN). Parts of a ray outside the grid are
  dropped; a robot outside the grid still updates the cells its rays cross.

``GridConfig(update="guarded")`` changes two things against false free cells (cells called clear that
an obstacle covers), measured with :mod:`spinoza.bench.false_free` (README, "False free cells"): cells
step down by ``miss_step`` (:data:`GUARDED_MISS_STEP` 25: an unknown cell needs two clearing frames,
as one over-long ray through an obstacle whose pixels were rejected is the main cause), and with
``guard="beyond_range"`` a ray of a reading beyond ``max_range`` (one that only clears) clears no cell
behind the first one that was blocked before the frame. ``update="paper"`` (the default) is the rule
above exactly.

With ``update="guarded"`` a ``floor_bound`` also bounds each ray by its column's ``floor_range`` (the
planar map's: how far the column sees the floor, and never less than where the floor enters the
image; see :func:`spinoza.perception.stereo.floor_range`): the ray clears no cell it leaves beyond
that range. An obstacle that stands between the robot and the floor it sees would have hidden that
floor, even when its own pixels were all rejected, so a ray no longer clears through it.
``"beyond_range"`` bounds the rays of readings beyond ``max_range`` (the main cause), ``"all"`` every
ray. Marking is never bounded. A range sensor's planar map has ``floor_range = inf``: no bound.
``guarded_cells="unknown"`` narrows the guard and the floor bound to the cells not yet known: the
first knowledge that a cell is free needs the stronger evidence, an update of a known cell the
paper's.

With ``update="guarded"`` a ``floor_step`` (0: off) is how far a cell steps down when its ray leaves
it within the floor its column sees without a break from the image's foot (``floor_seen``, see
:func:`spinoza.perception.stereo.floor_run`): the floor seen past a cell is direct evidence that
nothing stands on it, so one frame of it may clear an unknown cell (``floor_step = step``), while a
cell only inferred free (in front of a reading, or nearer than the floor's entry into the image)
still needs the two frames of ``miss_step``. A range sensor sees its whole ray (``floor_seen = inf``).

The maximum mapping range (:data:`MAX_RANGE`, 2 m), like Nav2's ``obstacle_max_range``: a stereo range
is ``Z = f b / d``, so a disparity error of ``dd`` px is a range error of ``Z^2 dd / (f b)``. On
Spinoza's rig (128 px across an 80 deg field, ``f = 64 / tan 40 deg = 76.3 px``, ``b = 0.10 m``,
``f b = 7.63 px m``) the disparity at 4 m is 1.9 px, so one pixel of error is 50 % of the range (2.1 m)
and the quantisation interval ``[d + 0.5, d - 0.5]`` alone spans 3.2 m to 5.5 m. Integer disparity 2
(3.8 m, interval 3.05 to 5.09 m) is the last one whose interval is narrower than the range itself; with
``d = 1`` it is 5.1 to 15 m, which tells the grid nothing about where the surface is. With 4 m those
far readings still clear the 4 m nearest the robot (the surface is at least 5.1 m away), a ``d = 2``
reading marks 3.05 to 4 m (clipped), and every nearer one is mapped whole, its blocked band at most
about 1 m deep (0.5 m at d = 4, 1.9 m). That reasoning gave 4 m as the longest sensible range; the
default was then measured on the closed loop (``lab``, explore, trinocular, seed 1): every marked band
that lies in front of or behind the true surface by more than 0.10 m is a false obstacle until a nearer
view clears it, so a shorter range trades exploration time for accuracy. Map accuracy / explored
fraction / simulated seconds: 4 m 0.83 / 0.91 / 175 s (before the planar map's nearest-surface median),
3 m 0.94 / 0.95 / 291 s, 2.5 m 0.93-0.94 / 0.95-0.97 / 190-380 s, 2 m 0.96 / 0.96 / 256 s,
1.5 m 0.98 / 0.97 / 593 s. 2 m meets both 0.95 bars at a reasonable exploration time.

The map grows with what is seen (Nav2's and slam_toolbox's maps grow likewise; the robot is not
told the world's size): :func:`covering` makes a grid of whole chunks of :data:`CHUNK_CELLS` cells
about a box, and :func:`grown_to_cover` adds whole chunks on the sides where a box (the agent's:
the robot's pose and the grid's range about it) does not fit, keeping every cell's value and place.
Every such grid lies on one lattice, the cells ``[k r, (k + 1) r)`` of the map frame, and computes
its cells' edges from the cell's index on that lattice (:func:`lattice_split`,
:func:`axis_index`, :func:`axis_position`), so that a frame maps the same cells to the same values,
bit for bit, whatever the grid's extent: on a grid whose origin is (0, 0), exactly as before the
map grew. :func:`placed` lays such a grid over another raster of the lattice (the world's truth
raster, for the metrics), :func:`known_extent` cuts it to its known cells (what exports cover).

A sonar's readings are cones, not rays: :func:`update_cones` maps them by Moravec and Elfes's rule
with the same counters (the arc at the range marked, the cone's inside cleared; its docstring).

Files: :func:`to_ros` writes a ROS map_server PGM + YAML (``trinary`` or ``scale``),
:func:`spinoza.sim.mapfiles.grid_from_ros` reads one back, :func:`to_png` gives the picture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal

import cv2
import numba
import numpy as np
import yaml

from spinoza.geometry import Pose2

# -- named values (as Nav2's costmap constants) ----------------------------------------------------

RESOLUTION: Final = 0.05  # m per cell (DESIGN 3)
INITIAL_VALUE: Final = 128  # every cell at the start: 50 %, unknown (paper 4)
STEP: Final = 30  # the paper's increment / decrement per reading
VALUE_MIN: Final = 0  # certainly free; also what the footprint sets
VALUE_MAX: Final = 255  # certainly occupied (uint8)
BLOCKED_THRESHOLD: Final = INITIAL_VALUE + STEP  # 158: values >= this are blocked
CLEAR_THRESHOLD: Final = INITIAL_VALUE - STEP  # 98: values <= this are clear
MAX_RANGE: Final = 2.0  # m: measured on the closed loop, see the module docstring
FOOTPRINT_RADIUS: Final = 0.20  # m: the robot's radius (DESIGN 3 "World")
# the guarded rule's miss step: an unknown cell (128) needs two clearing frames to turn clear (<= 98)
GUARDED_MISS_STEP: Final = 25
# cells: a cone's arc (update_cones) holds the cells whose centre lies within this of its range: a
# band one cell deep
ARC_TOLERANCE: Final = 0.5

# classes of classify(): int8
BLOCKED: Final = 1
CLEAR: Final = 0
UNKNOWN: Final = -1

# ROS map_server trinary pixels and thresholds (map_saver's): p = (255 - pixel) / 255
ROS_OCCUPIED: Final = 0
ROS_FREE: Final = 254
ROS_UNKNOWN: Final = 205  # p = 0.19608: just above free_thresh 0.196, below occupied_thresh 0.65
ROS_OCCUPIED_THRESH: Final = 0.65
ROS_FREE_THRESH: Final = 0.196

# the kernel's per-frame flags
_UNTOUCHED: Final = 0
_CLEARED: Final = 1
_MARKED: Final = 2
_CLEARED_FLOOR: Final = 3  # cleared by a ray that saw the floor past the cell (floor_step)

RosMode = Literal["trinary", "scale"]
UpdateRule = Literal["paper", "guarded"]
UPDATE_RULES: Final = ("paper", "guarded")
Guard = Literal["off", "beyond_range", "all"]
GUARDS: Final = ("off", "beyond_range", "all")
FloorBound = Literal["off", "beyond_range", "all"]
FLOOR_BOUNDS: Final = ("off", "beyond_range", "all")
GuardedCells = Literal["all", "unknown"]
GUARDED_CELLS: Final = ("all", "unknown")
_NO_GUARD: Final = VALUE_MAX + 1  # a guard value no cell reaches: rays clear through everything


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _is_real(value: object) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)


@dataclass(frozen=True)
class GridConfig:
    """Parameters of the occupancy grid; the defaults are the paper's numbers where it gives one.

    Attributes:
        resolution: cell side (m) of grids made by :meth:`OccupancyGrid.empty`. An existing grid keeps
            its own :attr:`OccupancyGrid.resolution`; :func:`update` uses that one.
        initial: the value of every cell of a new grid (128: 50 %, unknown).
        step: how far one reading moves a cell (the paper's 30).
        blocked_threshold: values ``>=`` this are :data:`BLOCKED` (128 + 30).
        clear_threshold: values ``<=`` this are :data:`CLEAR` (128 - 30); between the two, unknown.
        max_range: maximum mapping range (m), as Nav2's ``obstacle_max_range``: range intervals are
            clipped to it and readings beyond it only clear (module docstring for the 4 m default).
        footprint_radius: radius (m) of the robot's disc, whose wholly covered cells are set free
            every frame; 0 turns footprint clearing off.
        update: the ray rule. ``"paper"``: the paper's exact rule (module docstring), the three fields
            below ignored. ``"guarded"``: the same rule with them.
        guard: (``guarded``) which rays clear no cell beyond the first one that is blocked before the
            frame (they still step that one down): ``"beyond_range"`` the rays of readings whose near
            edge lies beyond ``max_range`` (which only clear), ``"all"`` every ray, ``"off"`` none.
        miss_step: (``guarded``) how far a cleared cell steps down (``step``: symmetric).
        clear_margin: (``guarded``) m before a reading's near point within which its ray clears nothing.
        floor_bound: (``guarded``) which rays clear no cell beyond their column's ``floor_range``
            (module docstring): ``"off"``, ``"beyond_range"`` or ``"all"``.
        guard_frames: (``guarded``) a cell stops a guarded ray once its value before the frame is at
            least ``blocked_threshold + (guard_frames - 1) * step``: 1, once it is blocked; 2, once
            marked by one frame more than that (a phantom of one frame stops nothing).
        guard_margin: (``guarded``, ``guard="all"``) m before a reading's near point within which a
            blocked cell never stops its ray: the reading's own range interval reaches that far in
            front of its surface (0.25 m at 2 m), so the band an earlier, farther reading of the same
            surface marked there is cleared by the nearer one instead of stopping it.
        guarded_cells: (``guarded``) the cells the guard and the floor bound keep from a ray's
            clearing: ``"all"``, every cell behind the guarding cell or beyond the bound (a ray
            stops there); ``"unknown"``, only the cells not yet known (strictly between the two
            thresholds): a known cell, clear or blocked, is stepped down by every ray that leaves it
            before its near point, as by the paper's rule, so a phantom band still erodes at once,
            while the inside of an obstacle, never seen, needs a ray with the floor in view and no
            blocked cell before it (README, "False free cells").
        floor_step: (``guarded``) how far a cell steps down when its ray leaves it within its
            column's ``floor_seen`` (module docstring); 0: by ``miss_step``, as every cleared cell.
        floor_clears: (either rule) a column without a valid reading that sees the floor
            (``floor_seen > 0`` with a bearing) casts a ray that clears up to ``floor_seen`` (and
            ``max_range``) and, where the floor ends at something that hides it (a finite
            ``floor_edge``), marks ``[floor_seen, floor_edge]`` as a reading's interval; off, the
            paper's rule (a column with no valid pixel carries no information): an invalid
            column changes nothing. Off here; the loop turns it on (``AgentConfig.grid``), measured
            in the README ("Goals past a blank wall").
        arc_step: how far a cell on a sonar cone's arc steps up (:func:`update_cones`; the cone's
            inside steps down by ``step``, or ``miss_step`` under the guarded rule).

    Raises:
        ValueError: naming the field, when a value is out of range (``0 <= clear_threshold < initial <
            blocked_threshold <= 255``, ``1 <= step, miss_step <= 255``, positive finite lengths, a
            finite ``clear_margin, guard_margin >= 0``, an ``update`` in :data:`UPDATE_RULES`, a
            ``guard`` in :data:`GUARDS`, a ``floor_bound`` in :data:`FLOOR_BOUNDS`, a
            ``guarded_cells`` in :data:`GUARDED_CELLS`, an integer
            ``guard_frames >= 1``, a bool ``floor_clears``, ``0 <= floor_step <= 255``).
    """

    resolution: float = RESOLUTION
    initial: int = INITIAL_VALUE
    step: int = STEP
    blocked_threshold: int = BLOCKED_THRESHOLD
    clear_threshold: int = CLEAR_THRESHOLD
    max_range: float = MAX_RANGE
    footprint_radius: float = FOOTPRINT_RADIUS
    update: UpdateRule = "paper"
    guard: Guard = "beyond_range"
    miss_step: int = GUARDED_MISS_STEP
    clear_margin: float = 0.0
    floor_bound: FloorBound = "off"
    guard_frames: int = 1
    guard_margin: float = 0.0
    guarded_cells: GuardedCells = "all"
    floor_clears: bool = False
    floor_step: int = 0
    arc_step: int = STEP

    @property
    def bounds_floor(self) -> bool:
        """Whether :func:`update` bounds rays by the floor seen (the guarded rule with a floor bound)."""
        return self.update == "guarded" and self.floor_bound != "off"

    def __post_init__(self) -> None:
        if self.floor_bound not in FLOOR_BOUNDS:
            raise ValueError(
                f"GridConfig.floor_bound must be one of {FLOOR_BOUNDS}, not {self.floor_bound!r}"
            )
        if self.update not in UPDATE_RULES:
            raise ValueError(f"GridConfig.update must be one of {UPDATE_RULES}, not {self.update!r}")
        if self.guarded_cells not in GUARDED_CELLS:
            raise ValueError(
                f"GridConfig.guarded_cells must be one of {GUARDED_CELLS}, not {self.guarded_cells!r}"
            )
        if self.guard not in GUARDS:
            raise ValueError(f"GridConfig.guard must be one of {GUARDS}, not {self.guard!r}")
        for name in ("clear_margin", "guard_margin"):
            margin = getattr(self, name)
            if not _is_real(margin) or not math.isfinite(margin) or margin < 0:
                raise ValueError(f"GridConfig.{name} must be a finite number >= 0 m, not {margin!r}")
        for name in ("resolution", "max_range"):
            value = getattr(self, name)
            if not _is_real(value) or not math.isfinite(value) or value <= 0:
                raise ValueError(
                    f"GridConfig.{name} must be a positive finite number of metres, not {value!r}"
                )
        radius = self.footprint_radius
        if not _is_real(radius) or not math.isfinite(radius) or radius < 0:
            raise ValueError(f"GridConfig.footprint_radius must be a finite number >= 0 m, not {radius!r}")
        integers = (
            "initial", "step", "blocked_threshold", "clear_threshold", "miss_step", "floor_step", "arc_step",
        )  # fmt: skip
        for name in integers:
            value = getattr(self, name)
            if not _is_int(value) or not VALUE_MIN <= value <= VALUE_MAX:
                raise ValueError(f"GridConfig.{name} must be an integer in 0..255, not {value!r}")
        if not isinstance(self.floor_clears, bool):
            raise ValueError(f"GridConfig.floor_clears must be true or false, not {self.floor_clears!r}")
        if not _is_int(self.guard_frames) or self.guard_frames < 1:
            raise ValueError(f"GridConfig.guard_frames must be an integer >= 1, not {self.guard_frames!r}")
        for name in ("step", "miss_step", "arc_step"):
            if getattr(self, name) < 1:
                raise ValueError(f"GridConfig.{name} must be at least 1, not {getattr(self, name)}")
        if not self.clear_threshold < self.initial < self.blocked_threshold:
            raise ValueError(
                "GridConfig needs clear_threshold < initial < blocked_threshold (a new grid is unknown), got "
                f"{self.clear_threshold}, {self.initial}, {self.blocked_threshold}"
            )


@dataclass(frozen=True)
class OccupancyGrid:
    """An occupancy grid: values in the DESIGN 2 layout and where it lies in the world.

    Attributes:
        values: uint8[rows, cols], row 0 at the world's minimum y; read-only (a writeable array given
            here is copied, so a grid never changes under its holder).
        resolution: cell side (m).
        origin: world position (x, y) in m of cell (0, 0)'s lower-left corner.

    Raises:
        ValueError: a non-2-D, empty or non-uint8 ``values``, a bad resolution or origin.
    """

    values: np.ndarray
    resolution: float
    origin: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        values = self.values
        if not isinstance(values, np.ndarray) or values.ndim != 2 or values.size == 0:
            shape = getattr(values, "shape", None)
            raise ValueError(f"values must be a non-empty 2-D array [rows, cols], got shape {shape}")
        if values.dtype != np.uint8:
            raise ValueError(f"values must be uint8, got dtype {values.dtype}")
        if values.flags.writeable or not values.flags.c_contiguous:
            values = np.array(values, dtype=np.uint8, order="C")
            values.setflags(write=False)
            object.__setattr__(self, "values", values)
        res = self.resolution
        if not _is_real(res) or not math.isfinite(res) or res <= 0:
            raise ValueError(f"resolution must be a positive finite number of metres, not {res!r}")
        origin = self.origin
        if len(origin) != 2 or not all(_is_real(v) and math.isfinite(v) for v in origin):
            raise ValueError(f"origin must be two finite numbers (x, y) in metres, not {origin!r}")
        object.__setattr__(self, "resolution", float(res))
        object.__setattr__(self, "origin", (float(origin[0]), float(origin[1])))

    @classmethod
    def empty(
        cls,
        size_m: tuple[float, float],
        config: GridConfig | None = None,
        origin: tuple[float, float] = (0.0, 0.0),
    ) -> OccupancyGrid:
        """A grid covering ``size_m = (width along x, height along y)`` metres, every cell ``initial``.

        It has ``ceil(height / resolution)`` rows and ``ceil(width / resolution)`` columns (a size within
        1e-9 cells of a whole number is taken as that number), at ``config.resolution``.
        """
        cfg = GridConfig() if config is None else config
        if len(size_m) != 2 or not all(_is_real(v) and math.isfinite(v) and v > 0 for v in size_m):
            raise ValueError(
                f"size_m must be two positive finite lengths (width, height) in m, not {size_m!r}"
            )
        counts = []
        for length in (size_m[1], size_m[0]):
            n = length / cfg.resolution
            counts.append(max(1, round(n) if abs(n - round(n)) < 1e-9 else math.ceil(n)))
        values = np.full((counts[0], counts[1]), cfg.initial, dtype=np.uint8)
        values.setflags(write=False)
        return cls(values=values, resolution=cfg.resolution, origin=origin)

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        rows, cols = self.values.shape
        return int(rows), int(cols)

    @property
    def size(self) -> tuple[float, float]:
        """(width along x, height along y) in metres."""
        rows, cols = self.shape
        return cols * self.resolution, rows * self.resolution

    def world_to_cell(self, x: float, y: float) -> tuple[int, int]:
        """The ``(row, col)`` of the cell holding the world point (x, y) (m); it may lie outside the
        grid (see :meth:`contains`). A point on a boundary belongs to the cell above / right of it."""
        (ox, kc), (oy, kr) = self.lattice
        return (
            math.floor((y - oy) / self.resolution) - kr,
            math.floor((x - ox) / self.resolution) - kc,
        )

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """The world position (x, y) in m of the centre of cell ``(row, col)``."""
        (ox, kc), (oy, kr) = self.lattice
        return (
            ox + (kc + col + 0.5) * self.resolution,
            oy + (kr + row + 0.5) * self.resolution,
        )

    @property
    def lattice(self) -> tuple[tuple[float, int], tuple[float, int]]:
        """The origin's x and y split by :func:`lattice_split`: cell ``(row, col)`` spans
        ``ox + (kc + col) r`` to ``ox + (kc + col + 1) r`` in x (likewise y)."""
        return lattice_split(self.origin[0], self.resolution), lattice_split(self.origin[1], self.resolution)

    def contains(self, row: int, col: int) -> bool:
        """True when ``(row, col)`` is a cell of this grid."""
        rows, cols = self.shape
        return 0 <= row < rows and 0 <= col < cols


# -- a grid that grows with what is seen -----------------------------------------------------------

CHUNK_CELLS: Final = 64  # cells a side of the chunks a grid grows by (3.2 m at 0.05 m)
LATTICE_TOLERANCE: Final = 1e-6  # cells: how near a whole number of cells an origin must lie


@dataclass(frozen=True)
class Growth:
    """How many cells a grid grew by on each side: ``below`` rows before row 0 (smaller y),
    ``above`` rows after its last, ``left`` columns before column 0 (smaller x), ``right`` after its
    last. Every array over the old grid's cells is :meth:`pad`-ded to fit the new one, and every
    cell index :meth:`shift`-ed."""

    below: int = 0
    above: int = 0
    left: int = 0
    right: int = 0

    def __post_init__(self) -> None:
        for name in ("below", "above", "left", "right"):
            value = getattr(self, name)
            if not _is_int(value) or value < 0:
                raise ValueError(f"Growth.{name} must be a whole number of cells >= 0, not {value!r}")

    @property
    def grew(self) -> bool:
        return self != Growth()

    def pad(self, array: np.ndarray, fill: float | int | bool) -> np.ndarray:
        """``array`` (its first two axes a grid's rows and columns) grown to the new grid, the new
        cells ``fill``; a new array, ``array`` is not changed."""
        widths = [(self.below, self.above), (self.left, self.right)] + [(0, 0)] * (array.ndim - 2)
        return np.pad(array, widths, mode="constant", constant_values=fill)

    def shift(self, cell: tuple[int, int]) -> tuple[int, int]:
        """The index in the new grid of ``cell`` (row, col) of the old one."""
        return cell[0] + self.below, cell[1] + self.left


def lattice_split(coordinate: float, resolution: float) -> tuple[float, int]:
    """``(offset m, cells)`` with ``coordinate = offset + cells * resolution``: on the lattice (a whole
    number of cells from 0, within :data:`LATTICE_TOLERANCE`) the offset is 0 and ``cells`` that
    number, so that every grid on it computes a cell's edges as ``k * resolution`` from the cell's
    own index ``k`` on the lattice, to the last bit, whatever the grid's extent (a grown grid maps a
    frame exactly as a larger one would); off it, the coordinate itself and 0."""
    index = round(coordinate / resolution)
    if abs(coordinate / resolution - index) <= LATTICE_TOLERANCE:
        return 0.0, int(index)
    return coordinate, 0


def axis_index(x: np.ndarray | float, origin: float, resolution: float) -> np.ndarray:
    """int64[...]: along one axis, the index of the cell holding each of ``x`` (m) on a grid whose
    first cell starts at ``origin`` (m), computed alike by every grid on the lattice
    (:func:`lattice_split`)."""
    offset, cells = lattice_split(origin, resolution)
    return np.floor((np.asarray(x, dtype=np.float64) - offset) / resolution).astype(np.int64) - cells


def axis_position(index: np.ndarray | float, origin: float, resolution: float, at: float = 0.5) -> np.ndarray:
    """float64[...]: along one axis, the position (m) ``at`` of the way across each cell ``index`` of
    a grid whose first cell starts at ``origin`` (0.5: its centre, 0: its lower edge), computed
    alike by every grid on the lattice (:func:`lattice_split`)."""
    offset, cells = lattice_split(origin, resolution)
    return offset + (cells + np.asarray(index, dtype=np.float64) + at) * resolution


def lattice_index(coordinate: float, resolution: float) -> int:
    """The whole number of cells ``coordinate`` (m) lies from 0 on the lattice of cells of
    ``resolution`` m; ValueError when it lies between two (a grid's origin off the map frame's
    lattice cannot grow by whole cells, nor be laid over another grid)."""
    index = round(coordinate / resolution)
    if abs(coordinate / resolution - index) > LATTICE_TOLERANCE:
        raise ValueError(
            f"the coordinate {coordinate!r} m is not a whole number of {resolution:g} m cells from 0"
        )
    return int(index)


def chunk_span(lo: float, hi: float, resolution: float, chunk: int = CHUNK_CELLS) -> tuple[int, int]:
    """The first cell index and one past the last (cell ``i`` spans ``[i r, (i + 1) r)`` m) of the
    whole chunks of ``chunk`` cells that cover the interval ``[lo, hi]`` (m, ``lo <= hi``)."""
    first = math.floor(lo / resolution / chunk) * chunk
    last = (math.floor(hi / resolution / chunk) + 1) * chunk
    return first, last


def covering(
    lo: tuple[float, float], hi: tuple[float, float], config: GridConfig, chunk: int = CHUNK_CELLS
) -> OccupancyGrid:
    """A grid of ``config.initial`` cells (unknown) made of the whole chunks that cover the box from
    ``lo`` to ``hi`` ((x, y) m, the map frame): its origin is a whole number of chunks from 0, so
    every grid so made lies on one lattice and grows by whole chunks (:func:`grown_to_cover`)."""
    res = config.resolution
    c0, c1 = chunk_span(lo[0], hi[0], res, chunk)
    r0, r1 = chunk_span(lo[1], hi[1], res, chunk)
    values = np.full((r1 - r0, c1 - c0), config.initial, dtype=np.uint8)
    values.setflags(write=False)
    return OccupancyGrid(values, res, (c0 * res, r0 * res))


def growth_to_cover(
    occupancy: OccupancyGrid, lo: tuple[float, float], hi: tuple[float, float], chunk: int = CHUNK_CELLS
) -> Growth:
    """How :func:`grown_to_cover` would grow ``occupancy`` to cover the box from ``lo`` to ``hi``
    ((x, y) m), computed without making the grid (a caller can refuse a growth too large)."""
    res = occupancy.resolution
    col0 = lattice_index(occupancy.origin[0], res)
    row0 = lattice_index(occupancy.origin[1], res)
    rows, cols = occupancy.shape
    need_c0, need_c1 = chunk_span(lo[0], hi[0], res, chunk)
    need_r0, need_r1 = chunk_span(lo[1], hi[1], res, chunk)
    return Growth(
        below=max(0, row0 - need_r0),
        above=max(0, need_r1 - (row0 + rows)),
        left=max(0, col0 - need_c0),
        right=max(0, need_c1 - (col0 + cols)),
    )


def grown_to_cover(
    occupancy: OccupancyGrid,
    lo: tuple[float, float],
    hi: tuple[float, float],
    config: GridConfig,
    chunk: int = CHUNK_CELLS,
) -> tuple[OccupancyGrid, Growth]:
    """``occupancy`` grown by whole chunks on the sides where it does not cover the box from ``lo``
    to ``hi`` ((x, y) m), the new cells ``config.initial``, and how it grew (nothing grows, and the
    same grid comes back, when the box is inside it). Its cells keep their values and their place in
    the map frame: only their indices move (by the growth's ``below`` and ``left``)."""
    growth = growth_to_cover(occupancy, lo, hi, chunk)
    if not growth.grew:
        return occupancy, growth
    res = occupancy.resolution
    col0 = lattice_index(occupancy.origin[0], res)
    row0 = lattice_index(occupancy.origin[1], res)
    values = growth.pad(occupancy.values, config.initial)
    values.setflags(write=False)
    origin = ((col0 - growth.left) * res, (row0 - growth.below) * res)
    return OccupancyGrid(values, res, origin), growth


def placed(
    array: np.ndarray,
    origin: tuple[float, float],
    resolution: float,
    shape: tuple[int, int],
    fill: float | int | bool,
    target_origin: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """``array`` (a per-cell array whose cell (0, 0)'s corner is at ``origin`` m) laid over a raster
    of ``shape`` (rows, cols) at the same ``resolution`` whose cell (0, 0)'s corner is at
    ``target_origin``: the cells they share copied, the raster's other cells ``fill``. Both origins
    lie on the lattice (:func:`lattice_index`). How a map is compared with a world's truth raster."""
    dc = lattice_index(origin[0], resolution) - lattice_index(target_origin[0], resolution)
    dr = lattice_index(origin[1], resolution) - lattice_index(target_origin[1], resolution)
    out = np.full((*shape, *array.shape[2:]), fill, dtype=array.dtype)
    rows, cols = array.shape[:2]
    r0, r1 = max(dr, 0), min(dr + rows, shape[0])
    c0, c1 = max(dc, 0), min(dc + cols, shape[1])
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = array[r0 - dr : r1 - dr, c0 - dc : c1 - dc]
    return out


def known_extent(occupancy: OccupancyGrid, config: GridConfig | None = None) -> OccupancyGrid:
    """``occupancy`` cut to the bounding box of its known cells (clear or blocked; the whole grid's
    first cell when none is known), its origin moved with it: what exports cover."""
    classes = classify(occupancy.values, config)
    rows = np.flatnonzero((classes != UNKNOWN).any(axis=1))
    cols = np.flatnonzero((classes != UNKNOWN).any(axis=0))
    if rows.size == 0:
        r0, r1, c0, c1 = 0, 1, 0, 1
    else:
        r0, r1, c0, c1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    res, (ox, oy) = occupancy.resolution, occupancy.origin
    origin = (float(axis_position(c0, ox, res, 0.0)), float(axis_position(r0, oy, res, 0.0)))
    return OccupancyGrid(occupancy.values[r0:r1, c0:c1], res, origin)


def classify(values: np.ndarray, config: GridConfig | None = None) -> np.ndarray:
    """The class of every cell: int8[rows, cols] of :data:`BLOCKED` (1, ``>= blocked_threshold``),
    :data:`CLEAR` (0, ``<= clear_threshold``) and :data:`UNKNOWN` (-1, between), from uint8[rows, cols]
    values (any shape is classified elementwise)."""
    cfg = GridConfig() if config is None else config
    v = np.asarray(values)
    out = np.full(v.shape, UNKNOWN, dtype=np.int8)
    out[v >= cfg.blocked_threshold] = BLOCKED
    out[v <= cfg.clear_threshold] = CLEAR
    return out


# -- the ray update --------------------------------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _trace(
    values,
    flags,
    fr0,
    fc0,
    touched,
    n_touched,
    rows,
    cols,
    x0,
    y0,
    ox,
    oy,
    kc,
    kr,
    res,
    heading,
    t_near,
    t_mark,
    t_clear,
    marking,
    guard,
    guard_gap,
    t_soft,
    known_lo,
    known_hi,
    t_floor,
):  # pragma: no cover - compiled
    """Walk one ray through the grid (Amanatides and Woo) and flag the cells it clears or marks.

    The grid has ``rows`` x ``cols`` cells; ``flags`` uint8[wr, wc] is the window of it starting at cell
    ``(fr0, fc0)`` that holds every cell within reach (0 untouched, 1 cleared, 2 marked this frame),
    ``touched`` int64[K] the window's flat indices flagged so far (``n_touched`` of them). Distances along
    the ray in m. Cell ``(row, col)`` spans ``ox + (kc + col) res`` to ``ox + (kc + col + 1) res`` in
    x (likewise y with ``oy``, ``kr``; :func:`lattice_split`). With ``marking`` the cells meeting
    ``[t_near, t_mark]`` are marked and those left before ``t_clear`` (``<= t_near``) cleared;
    without it the cells left before ``t_clear`` are cleared. With
    ``guard`` (a value, ``<= 255``) the ray clears no cell beyond the first one whose ``values`` (before the
    frame) is ``>= guard`` and that it leaves more than ``guard_gap`` m before ``t_near`` (any, without
    ``marking``): that cell is still cleared, the ones behind it are not (they may still be marked).
    Behind that cell, and beyond ``t_soft`` m, a cell whose value lies outside ``(known_lo, known_hi)``
    (one known, clear or blocked) is still cleared: ``known_lo = -1, known_hi = 256`` protects every
    cell, ``clear_threshold, blocked_threshold`` only the unknown ones. A cleared cell the ray leaves
    by ``t_floor`` m (the floor its column sees) is flagged 3 instead of 1. A ray that only grazes
    the grid's edge, or has zero length, flags nothing. Returns the new ``n_touched``.
    """
    wr, wc = flags.shape
    dx, dy = math.cos(heading), math.sin(heading)
    t_end = t_mark if marking else t_clear
    # clip the ray [0, t_end] to the grid's box (slab method)
    t_lo, t_hi = 0.0, t_end
    x_min, x_max = ox + kc * res, ox + (kc + cols) * res
    y_min, y_max = oy + kr * res, oy + (kr + rows) * res
    if dx != 0.0:
        ta, tb = (x_min - x0) / dx, (x_max - x0) / dx
        t_lo, t_hi = max(t_lo, min(ta, tb)), min(t_hi, max(ta, tb))
    elif not x_min <= x0 < x_max:
        return n_touched
    if dy != 0.0:
        ta, tb = (y_min - y0) / dy, (y_max - y0) / dy
        t_lo, t_hi = max(t_lo, min(ta, tb)), min(t_hi, max(ta, tb))
    elif not y_min <= y0 < y_max:
        return n_touched
    if t_lo >= t_hi:
        return n_touched
    # the cell holding the first point, nudged inside the grid against rounding
    col = min(max(math.floor((x0 + t_lo * dx - ox) / res) - kc, 0), cols - 1)
    row = min(max(math.floor((y0 + t_lo * dy - oy) / res) - kr, 0), rows - 1)
    step_c, step_r = (1 if dx > 0.0 else -1), (1 if dy > 0.0 else -1)
    inf = math.inf
    if dx != 0.0:
        t_next_x = (ox + (kc + col + (1 if dx > 0.0 else 0)) * res - x0) / dx
        t_delta_x = res / abs(dx)
    else:
        t_next_x, t_delta_x = inf, inf
    if dy != 0.0:
        t_next_y = (oy + (kr + row + (1 if dy > 0.0 else 0)) * res - y0) / dy
        t_delta_y = res / abs(dy)
    else:
        t_next_y, t_delta_y = inf, inf
    t_enter = t_lo
    capacity = touched.shape[0]
    stopped = False  # the ray has met a guarded (blocked) cell: it clears nothing further
    while True:
        t_exit = min(t_next_x, t_next_y)
        if marking:
            if t_enter > t_mark:
                break
            if t_exit > t_near:
                flag = _MARKED
            elif t_exit <= t_clear:
                flag = _CLEARED
            else:
                flag = _UNTOUCHED  # in the margin before the near point
        else:
            if t_exit > t_clear or (stopped and known_lo < 0 and known_hi > VALUE_MAX):
                break
            flag = _CLEARED
        if flag == _CLEARED and (stopped or t_exit > t_soft):
            v = values[row, col]
            if known_lo < v < known_hi:
                flag = _UNTOUCHED  # beyond the ray's evidence, a cell not yet known stays as it is
        fr, fc = row - fr0, col - fc0
        if fr < 0 or fr >= wr or fc < 0 or fc >= wc or n_touched >= capacity:
            break  # cannot happen (the window and buffer hold every reachable cell); never write outside
        if flag == _CLEARED and values[row, col] >= guard:
            stopped = stopped or not marking or t_near - t_exit > guard_gap
        if flag == _CLEARED and t_exit <= t_floor:
            flag = _CLEARED_FLOOR
        old = flags[fr, fc]
        if flag == _UNTOUCHED:
            pass
        elif old == _UNTOUCHED:
            touched[n_touched] = fr * wc + fc
            n_touched += 1
            flags[fr, fc] = flag
        elif flag == _MARKED:
            flags[fr, fc] = _MARKED  # marking wins over an earlier clear
        elif flag == _CLEARED_FLOOR and old == _CLEARED:
            flags[fr, fc] = _CLEARED_FLOOR  # a ray that saw the floor there outweighs one that did not
        if t_next_x <= t_next_y:  # a corner: x first
            col += step_c
            t_enter = t_next_x
            t_next_x += t_delta_x
            if col < 0 or col >= cols:
                break
        else:
            row += step_r
            t_enter = t_next_y
            t_next_y += t_delta_y
            if row < 0 or row >= rows:
                break
    return n_touched


@numba.njit(cache=True, nogil=True)
def _window(x0, y0, max_range, ox, oy, kc, kr, res, rows, cols):  # pragma: no cover - compiled
    """The rows ``[fr0, fr1)`` and columns ``[fc0, fc1)`` of a grid of ``rows`` x ``cols`` cells
    (its cells placed by ``ox, oy, kc, kr`` as :func:`_trace`'s, ``res`` m a cell) within
    ``max_range`` of ``(x0, y0)``, plus a cell against rounding: the only cells a frame's readings
    can reach (clipped to the grid; empty when none)."""
    fc0 = min(max(math.floor((x0 - max_range - ox) / res) - kc - 1, 0), cols)
    fc1 = min(max(math.floor((x0 + max_range - ox) / res) - kc + 2, 0), cols)
    fr0 = min(max(math.floor((y0 - max_range - oy) / res) - kr - 1, 0), rows)
    fr1 = min(max(math.floor((y0 + max_range - oy) / res) - kr + 2, 0), rows)
    return fr0, fr1, fc0, fc1


@numba.njit(cache=True, nogil=True)
def _update_kernel(
    values, x0, y0, theta, ox, oy, kc, kr, res, bearing, near, far, valid, bound, soft_bound,
    floor_seen, max_range, step, miss_step, margin, guard, guard_gap, known_lo, known_hi, floor_step,
):  # fmt: skip # pragma: no cover - compiled
    """Trace every valid reading, then step each flagged cell once: uint8[rows, cols] in, a new one out.

    Marked cells step up by ``step``, cleared ones down by ``miss_step``, or by ``floor_step`` when a
    ray left them within its ``floor_seen`` (m; 0 none) and ``floor_step`` is not 0; a marking ray
    clears only the cells it leaves ``margin`` m before its near point, no ray clears a cell it
    leaves beyond its ``bound`` (m; ``inf`` none), and ``guard`` (a value; 256 never) stops a ray's
    clearing at the first cell at least that high lying more than ``guard_gap`` m before the near
    point (:func:`_trace`).
    Beyond a guarded cell or a ray's ``soft_bound`` (m), only cells valued outside ``(known_lo,
    known_hi)`` are cleared. The paper's rule is ``miss_step = step``, ``margin = 0``, ``bound =
    soft_bound = inf``, ``guard = 256``, ``floor_step = 0``.

    Every ray ends within ``max_range`` of the robot, so the per-frame flags cover only the cells within
    ``max_range`` (plus a cell against rounding) of it: the cost does not grow with the grid, beyond the
    copy of its values.
    """
    rows, cols = values.shape
    out = values.copy()
    fr0, fr1, fc0, fc1 = _window(x0, y0, max_range, ox, oy, kc, kr, res, rows, cols)
    wr, wc = fr1 - fr0, fc1 - fc0
    if wr <= 0 or wc <= 0:
        return out  # the robot is farther than max_range from every cell
    flags = np.zeros((wr, wc), dtype=np.uint8)
    per_ray = min(math.ceil(2.0 * max_range / res), rows + cols) + 4  # > cells a ray of max_range visits
    touched = np.empty(bearing.shape[0] * per_ray, dtype=np.int64)
    n = 0
    for i in range(bearing.shape[0]):
        if not valid[i]:
            continue
        marking = near[i] <= max_range
        t_mark = min(far[i], max_range)
        t_clear = min(near[i] - margin if marking else max_range, bound[i])
        n = _trace(
            values,
            flags,
            fr0,
            fc0,
            touched,
            n,
            rows,
            cols,
            x0,
            y0,
            ox,
            oy,
            kc,
            kr,
            res,
            theta + bearing[i],
            near[i],
            t_mark,
            t_clear,
            marking,
            guard,
            guard_gap,
            soft_bound[i],
            known_lo,
            known_hi,
            floor_seen[i] if floor_step > 0 else 0.0,
        )
    for k in range(n):
        fr, fc = divmod(touched[k], wc)
        v = np.int32(out[fr + fr0, fc + fc0])
        flag = flags[fr, fc]
        if flag == _MARKED:
            out[fr + fr0, fc + fc0] = min(v + step, VALUE_MAX)
        else:
            down = floor_step if flag == _CLEARED_FLOOR else miss_step
            out[fr + fr0, fc + fc0] = max(v - down, VALUE_MIN)
    return out


def _reading(name: str, array: object) -> np.ndarray:
    a = np.asarray(array)
    if a.ndim != 1:
        raise ValueError(
            f"{name} must be a 1-D array [N] (one entry per planar-map column), got shape {a.shape}"
        )
    return a


def _column_array(name: str, array: object, shape: tuple[int, ...]) -> np.ndarray:
    """``array`` as float64, refused (naming it) unless it has the readings' ``shape``."""
    a = np.asarray(array, dtype=np.float64)
    if a.shape != shape:
        raise ValueError(f"{name} must have the readings' shape {shape}, got {a.shape}")
    return a


def _require_non_negative(name: str, array: np.ndarray, where: np.ndarray, note: str = "") -> None:
    """ValueError naming the first entry of ``array`` (float64[N]) that is negative or NaN where
    ``where`` (bool[N]) holds."""
    index = np.flatnonzero(where & ~(array >= 0))
    if index.size:
        i = int(index[0])
        raise ValueError(f"{name}[{i}] = {float(array[i])!r} is negative or NaN{note}")


def _footprint(values: np.ndarray, grid: OccupancyGrid, x: float, y: float, radius: float) -> None:
    """Set to :data:`VALUE_MIN`, in place, the cells wholly inside the disc and the cell holding (x, y)."""
    rows, cols = values.shape
    res = grid.resolution
    (ox, kc), (oy, kr) = grid.lattice
    c0 = max(math.floor((x - radius - ox) / res) - kc, 0)
    c1 = min(math.floor((x + radius - ox) / res) - kc + 1, cols)
    r0 = max(math.floor((y - radius - oy) / res) - kr, 0)
    r1 = min(math.floor((y + radius - oy) / res) - kr + 1, rows)
    if c0 < c1 and r0 < r1:
        xs = ox + (kc + np.arange(c0, c1 + 1)) * res  # cell edges
        ys = oy + (kr + np.arange(r0, r1 + 1)) * res
        far_x = np.maximum(np.abs(xs[:-1] - x), np.abs(xs[1:] - x))  # farthest corner, per axis
        far_y = np.maximum(np.abs(ys[:-1] - y), np.abs(ys[1:] - y))
        inside = far_y[:, None] ** 2 + far_x[None, :] ** 2 <= radius * radius
        values[r0:r1, c0:c1][inside] = VALUE_MIN
    row, col = grid.world_to_cell(x, y)
    if grid.contains(row, col):
        values[row, col] = VALUE_MIN


def _rule(cfg: GridConfig) -> tuple[int, int, float, int, float, int, int, int]:
    """The kernel's (step, miss_step, margin, guard, guard_gap, known_lo, known_hi, floor_step) for
    a config's update rule."""
    if cfg.update == "paper":
        return int(cfg.step), int(cfg.step), 0.0, _NO_GUARD, 0.0, -1, _NO_GUARD, 0
    # a cell guards once it is blocked by guard_frames more marking frames than clearing ones
    guard = (
        _NO_GUARD
        if cfg.guard == "off"
        else min(int(cfg.blocked_threshold) + (int(cfg.guard_frames) - 1) * int(cfg.step), VALUE_MAX)
    )
    # a marking ray is guarded only when its near point lies more than guard_gap beyond the cell
    guard_gap = float(cfg.guard_margin) if cfg.guard == "all" else math.inf
    # the cells the guard and the floor bound keep: every cell, or only those not yet known
    known = (-1, _NO_GUARD) if cfg.guarded_cells == "all" else (cfg.clear_threshold, cfg.blocked_threshold)
    return (
        int(cfg.step), int(cfg.miss_step), float(cfg.clear_margin), guard, guard_gap, *known,
        int(cfg.floor_step),
    )  # fmt: skip


def update(
    grid: OccupancyGrid,
    pose: Pose2,
    bearing: np.ndarray,
    range_near: np.ndarray,
    range_far: np.ndarray,
    valid: np.ndarray,
    config: GridConfig | None = None,
    floor_range: np.ndarray | None = None,
    floor_seen: np.ndarray | None = None,
    floor_bearing: np.ndarray | None = None,
    floor_edge: np.ndarray | None = None,
    held: np.ndarray | None = None,
) -> OccupancyGrid:
    """One frame's update of the grid from a planar map (rules in the module docstring).

    Args:
        grid: the grid before the frame; not changed.
        pose: the robot's pose in the world (m, rad); the rays start at ``(pose.x, pose.y)``.
        bearing: float64[N] (rad), robot frame, counter-clockwise from forward.
        range_near: float64[N] (m), horizontal from the robot's centre: the near edge of each reading's
            range interval (disparity d + 0.5).
        range_far: float64[N] (m), the far edge (d - 0.5); may be ``inf``.
        valid: bool[N]; invalid entries are ignored, whatever the other arrays hold there.
        config: step, max_range and footprint_radius are used; the grid's own resolution is.
        floor_range: float64[N] (m), how far each column is seen free along the floor
            (:attr:`spinoza.perception.stereo.PlanarMap.floor_range`; ``inf``: no bound); read only by
            the guarded rule with a ``floor_bound``, and ignored when None.
        floor_seen, floor_bearing: float64[N] (m, rad), how far each column sees the floor without a
            break and the bearing there (0 and NaN: it does not); read only with ``floor_clears``,
            and ``floor_seen`` by the guarded rule with a ``floor_step`` too.
        floor_edge: float64[N] (m), where that floor ends at something that hides the floor behind
            it (:attr:`spinoza.perception.stereo.PlanarMap.floor_edge`; NaN or ``inf``: nothing);
            read only with ``floor_clears``, and None is all NaN.
        held: bool[N], valid readings of something that moves
            (:attr:`spinoza.mapping.tracking.Tracks.readings_held`): their rays clear up to
            ``range_near`` and mark nothing; None holds none.

    Returns:
        A new grid with the same shape, resolution and origin.

    Raises:
        ValueError: arrays of different or non-1-D shapes, a non-finite pose, and for a valid entry a
            non-finite bearing, a negative or NaN ``range_near``, or a ``range_far`` under ``range_near``
            (the message names the field and the index).
    """
    cfg = GridConfig() if config is None else config
    if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.theta)):
        raise ValueError(f"pose must be finite, got ({pose.x}, {pose.y}, {pose.theta})")
    arrays = {
        "bearing": _reading("bearing", bearing),
        "range_near": _reading("range_near", range_near),
        "range_far": _reading("range_far", range_far),
        "valid": _reading("valid", valid),
    }
    shapes = {name: a.shape for name, a in arrays.items()}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"the reading arrays must have one shape, got {shapes}")
    if arrays["valid"].dtype != np.bool_:
        raise ValueError(f"valid must be a bool array, got dtype {arrays['valid'].dtype}")
    ok = np.ascontiguousarray(arrays["valid"])
    b, near, far = (
        np.ascontiguousarray(arrays[name], dtype=np.float64)
        for name in ("bearing", "range_near", "range_far")
    )
    checks = (
        ("bearing", ~np.isfinite(b), "is not finite"),
        ("range_near", ~(near >= 0) | ~np.isfinite(near), "is negative or not finite"),
        ("range_far", ~(far >= near), "is under range_near (or NaN)"),
    )
    shown = {"bearing": b, "range_near": near, "range_far": far}
    for name, bad, reason in checks:
        index = np.flatnonzero(bad & ok)
        if index.size:
            i = int(index[0])
            raise ValueError(f"{name}[{i}] = {float(shown[name][i])!r} {reason} (valid readings only)")
    bound = np.full(b.shape, np.inf)  # m along each ray beyond which it clears nothing
    soft_bound = np.full(b.shape, np.inf)  # m beyond which it clears only known cells
    if cfg.bounds_floor and floor_range is not None:
        floor = _column_array("floor_range", floor_range, b.shape)
        _require_non_negative("floor_range", floor, ok, " (valid readings only)")
        applies = ok if cfg.floor_bound == "all" else ok & (near > cfg.max_range)
        floor_bound = np.where(applies, floor, np.inf)
        if cfg.guarded_cells == "all":
            bound = floor_bound
        else:
            soft_bound = floor_bound
    if held is not None:
        hold = _column_array("held", held, b.shape).astype(bool) & ok
        if hold.any():
            # a reading of a mover is evidence of free space in front of it, none of an obstacle
            bound = np.where(hold, np.minimum(bound, near), bound)
            near = np.where(hold, np.inf, near)
            far = np.where(hold, np.inf, far)
    clears_floor = cfg.floor_clears and floor_bearing is not None
    steps_floor = cfg.update == "guarded" and cfg.floor_step > 0
    seen = None  # floor_seen, read once by whichever rule needs it
    if floor_seen is not None and (clears_floor or steps_floor):
        seen = _column_array("floor_seen", floor_seen, b.shape)
    if clears_floor and seen is not None:
        # a column without a reading that sees the floor: a ray that clears as far as it does, and
        # marks where that floor ends at something unseen
        seen_bearing = _column_array("floor_bearing", floor_bearing, b.shape)
        edge = np.full(b.shape, np.nan)
        if floor_edge is not None:
            edge = _column_array("floor_edge", floor_edge, b.shape)
        blank = ~ok & (seen > 0) & np.isfinite(seen_bearing)
        with np.errstate(invalid="ignore"):
            hidden = blank & np.isfinite(edge) & (edge >= seen)
        if blank.any():
            # a hidden column's end is a reading [floor_seen, floor_edge] as any other
            b = np.where(blank, seen_bearing, b)
            near = np.where(hidden, seen, np.where(blank, np.inf, near))
            far = np.where(hidden, edge, np.where(blank, np.inf, far))
            bound = np.where(blank & ~hidden, seen, bound)
            ok = ok | blank
    seen_floor = np.zeros(b.shape)  # m along each ray of floor seen: floor_step's evidence
    if steps_floor and seen is not None:
        _require_non_negative("floor_seen", seen, np.ones(b.shape, dtype=bool))
        seen_floor = seen
    (ox, kc), (oy, kr) = grid.lattice
    values = _update_kernel(
        grid.values,
        float(pose.x),
        float(pose.y),
        float(pose.theta),
        ox,
        oy,
        kc,
        kr,
        grid.resolution,
        b,
        near,
        far,
        ok,
        np.ascontiguousarray(bound),
        np.ascontiguousarray(soft_bound),
        np.ascontiguousarray(seen_floor),
        float(cfg.max_range),
        *_rule(cfg),
    )
    if cfg.footprint_radius > 0:
        _footprint(values, grid, float(pose.x), float(pose.y), float(cfg.footprint_radius))
    values.setflags(write=False)
    return OccupancyGrid(values=values, resolution=grid.resolution, origin=grid.origin)


# -- the cone update (sonar) -----------------------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _cone_kernel(
    values, x0, y0, theta, ox, oy, kc, kr, res, bearing, rng, valid, half_width, apex_offset,
    max_range, arc_step, miss_step,
):  # fmt: skip # pragma: no cover - compiled
    """Flag the cells of every valid cone (:func:`update_cones`), then step each flagged cell once:
    uint8[rows, cols] in, a new one out. Only the cells within ``max_range`` (plus a cell) of the
    robot's centre can be flagged: the per-frame flags cover that window."""
    rows, cols = values.shape
    out = values.copy()
    fr0, fr1, fc0, fc1 = _window(x0, y0, max_range, ox, oy, kc, kr, res, rows, cols)
    wr, wc = fr1 - fr0, fc1 - fc0
    if wr <= 0 or wc <= 0:
        return out
    flags = np.zeros((wr, wc), dtype=np.uint8)
    tolerance = ARC_TOLERANCE * res
    for i in range(bearing.shape[0]):
        if not valid[i]:
            continue
        axis = theta + bearing[i]
        ax, ay = x0 + apex_offset * math.cos(axis), y0 + apex_offset * math.sin(axis)
        slant = rng[i] - apex_offset
        marking = rng[i] <= max_range
        reach = slant + tolerance if marking else max_range - apex_offset
        if reach <= 0.0:
            continue
        c0 = max(math.floor((ax - reach - ox) / res) - kc, fc0)
        c1 = min(math.floor((ax + reach - ox) / res) - kc + 1, fc1)
        r0 = max(math.floor((ay - reach - oy) / res) - kr, fr0)
        r1 = min(math.floor((ay + reach - oy) / res) - kr + 1, fr1)
        for row in range(r0, r1):
            cy = oy + (kr + row + 0.5) * res - ay
            for col in range(c0, c1):
                cx = ox + (kc + col + 0.5) * res - ax
                rho = math.sqrt(cx * cx + cy * cy)
                # a centre at the apex itself is the cone's (it has no direction of its own)
                off = 0.0 if rho < 1e-9 else math.atan2(cy, cx) - axis
                off = (off + math.pi) % (2.0 * math.pi) - math.pi
                if abs(off) > half_width:
                    continue
                fr, fc = row - fr0, col - fc0
                if marking and abs(rho - slant) <= tolerance:
                    flags[fr, fc] = _MARKED
                elif (rho < slant - tolerance if marking else rho <= reach) and flags[fr, fc] == _UNTOUCHED:
                    flags[fr, fc] = _CLEARED
        if marking:
            # the cell holding the axis point is on the arc, however narrow the cone is there
            col = math.floor((ax + slant * math.cos(axis) - ox) / res) - kc
            row = math.floor((ay + slant * math.sin(axis) - oy) / res) - kr
            if fr0 <= row < fr1 and fc0 <= col < fc1:
                flags[row - fr0, col - fc0] = _MARKED
    for fr in range(wr):
        for fc in range(wc):
            flag = flags[fr, fc]
            if flag == _UNTOUCHED:
                continue
            v = np.int32(out[fr + fr0, fc + fc0])
            if flag == _MARKED:
                out[fr + fr0, fc + fc0] = min(v + arc_step, VALUE_MAX)
            else:
                out[fr + fr0, fc + fc0] = max(v - miss_step, VALUE_MIN)
    return out


def update_cones(
    grid: OccupancyGrid,
    pose: Pose2,
    bearing: np.ndarray,
    range_: np.ndarray,
    beam_width: float,
    beam_origin: float = 0.0,
    config: GridConfig | None = None,
) -> OccupancyGrid:
    """One frame's update of the grid from cone readings (a sonar ring's): Moravec and Elfes's rule
    ("High resolution maps from wide angle sonar", ICRA 1985) with the paper's counters.

    Each valid reading (finite bearing and range) is a cone with its apex ``beam_origin`` m from the
    robot's centre along ``pose.theta + bearing``, ``beam_width`` wide, whose echo came from
    somewhere on the arc at the reading's range from the apex (``range - beam_origin``). A cell
    belongs to the cone when its centre lies within ``beam_width / 2`` of the axis seen from the
    apex (or at the apex); of those, the cells whose centre lies within :data:`ARC_TOLERANCE`
    cells of the arc's range are *marked* (stepped up by ``arc_step``), and with them the cell
    holding the arc's axis point (so that a narrow cone marks at least one); the cells nearer than
    the arc are *cleared*
    (stepped down by ``step``, or ``miss_step`` under the guarded rule: the guard and the floor
    bound are the rays' and do not apply). Moravec and Elfes spread an echo's evidence over its arc
    and weigh the cone's inside by angle and range; here every cell of the arc or the inside moves
    by one whole step, so that the grid's thresholds and classes mean what they mean for rays.
    Each cell changes at most once per frame, marking winning; a reading beyond the config's
    ``max_range`` (from the centre) marks nothing and clears its cone's cells within that range;
    a reading of NaN (no echo: the sound may have been reflected away) changes nothing. The
    footprint is then set free, as by :func:`update`.

    Args:
        grid: the grid before the frame; not changed.
        pose: the robot's pose (m, rad).
        bearing, range_: float64[N] (rad, robot frame; m from the robot's centre).
        beam_width: the cones' full width (rad, in (0, pi]).
        beam_origin: m from the centre to each cone's apex (>= 0).
        config: step, miss_step, arc_step, max_range and footprint_radius are used.

    Returns:
        A new grid with the same shape, resolution and origin.

    Raises:
        ValueError: arrays of different or non-1-D shapes, a non-finite pose, a bad ``beam_width`` or
            ``beam_origin``, or a valid range nearer than ``beam_origin`` (naming it and the index).
    """
    cfg = GridConfig() if config is None else config
    if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.theta)):
        raise ValueError(f"pose must be finite, got ({pose.x}, {pose.y}, {pose.theta})")
    b = np.ascontiguousarray(_reading("bearing", bearing), dtype=np.float64)
    r = np.ascontiguousarray(_reading("range_", range_), dtype=np.float64)
    if b.shape != r.shape:
        raise ValueError(f"bearing and range_ must have one shape, got {b.shape} and {r.shape}")
    if not (_is_real(beam_width) and 0 < beam_width <= math.pi):
        raise ValueError(f"beam_width must be in (0, pi] rad, not {beam_width!r}")
    if not (_is_real(beam_origin) and math.isfinite(beam_origin) and beam_origin >= 0):
        raise ValueError(f"beam_origin must be a finite number >= 0 m, not {beam_origin!r}")
    valid = np.isfinite(b) & np.isfinite(r)
    short = np.flatnonzero(valid & (r < beam_origin))
    if short.size:
        i = int(short[0])
        raise ValueError(f"range_[{i}] = {float(r[i])!r} is nearer than the cones' apex at {beam_origin!r} m")
    miss_step = _rule(cfg)[1]
    (ox, kc), (oy, kr) = grid.lattice
    values = _cone_kernel(
        grid.values, float(pose.x), float(pose.y), float(pose.theta), ox, oy, kc, kr, grid.resolution,
        b, r, valid, float(beam_width) / 2, float(beam_origin), float(cfg.max_range),
        int(cfg.arc_step), int(miss_step),
    )  # fmt: skip
    if cfg.footprint_radius > 0:
        _footprint(values, grid, float(pose.x), float(pose.y), float(cfg.footprint_radius))
    values.setflags(write=False)
    return OccupancyGrid(values=values, resolution=grid.resolution, origin=grid.origin)


# -- files and pictures ----------------------------------------------------------------------------


def _scale_thresholds(config: GridConfig) -> tuple[float, float]:
    """(occupied_thresh, free_thresh) that make map_server's ``p = value / 255`` rule give our classes:
    occupied iff ``value > blocked - 0.5``, free iff ``value < clear + 0.5``."""
    return (config.blocked_threshold - 0.5) / 255.0, (config.clear_threshold + 0.5) / 255.0


def to_ros(
    grid: OccupancyGrid,
    path_stem: str | Path,
    mode: RosMode = "trinary",
    config: GridConfig | None = None,
) -> tuple[Path, Path]:
    """Write the grid as a ROS map_server map: ``<stem>.pgm`` (binary P5, rows flipped so north is up)
    and ``<stem>.yaml`` (``image`` relative to the yaml, ``resolution``, ``origin [x, y, 0]``,
    ``negate 0``, ``occupied_thresh``, ``free_thresh``, ``mode``).

    ``trinary``: pixels :data:`ROS_OCCUPIED` 0 (blocked), :data:`ROS_FREE` 254 (clear),
    :data:`ROS_UNKNOWN` 205 (unknown), with map_saver's thresholds 0.65 / 0.196. ``scale``: pixel
    ``255 - value``, so map_server's occupancy ``p = value / 255``, with thresholds that reproduce
    ``config``'s classes exactly (see :func:`_scale_thresholds`).

    Returns:
        (pgm_path, yaml_path).

    Raises:
        ValueError: an unknown mode. OSError: the files cannot be written.
    """
    cfg = GridConfig() if config is None else config
    stem = Path(path_stem)
    if mode == "trinary":
        classes = classify(grid.values, cfg)
        pixels = np.full(grid.shape, ROS_UNKNOWN, dtype=np.uint8)
        pixels[classes == BLOCKED] = ROS_OCCUPIED
        pixels[classes == CLEAR] = ROS_FREE
        occupied_thresh, free_thresh = ROS_OCCUPIED_THRESH, ROS_FREE_THRESH
    elif mode == "scale":
        pixels = (VALUE_MAX - grid.values).astype(np.uint8)
        occupied_thresh, free_thresh = _scale_thresholds(cfg)
    else:
        raise ValueError(f"mode must be 'trinary' or 'scale', not {mode!r}")
    pgm_path = stem.with_name(stem.name + ".pgm")
    yaml_path = stem.with_name(stem.name + ".yaml")
    if not cv2.imwrite(str(pgm_path), np.ascontiguousarray(pixels[::-1])):
        raise OSError(f"cannot write the map image {pgm_path}")
    meta = {
        "image": pgm_path.name,
        "mode": mode,
        "resolution": grid.resolution,
        "origin": [grid.origin[0], grid.origin[1], 0.0],
        "negate": 0,
        "occupied_thresh": occupied_thresh,
        "free_thresh": free_thresh,
    }
    yaml_path.write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
    return pgm_path, yaml_path


def to_png(grid: OccupancyGrid) -> np.ndarray:
    """The grid as a picture: uint8[rows, cols] grey, north up (image row 0 is the grid's last row),
    ``255 - value``: white free (0 -> 255), black blocked (255 -> 0), grey unknown (128 -> 127)."""
    return np.ascontiguousarray((VALUE_MAX - grid.values)[::-1]).astype(np.uint8)
