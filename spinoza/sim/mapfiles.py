"""Worlds from map files (DESIGN 4): ROS map_server maps and Moving AI ``.map`` grids.

A map file becomes a :class:`~spinoza.sim.scenario.Scenario` whose occupied cells are walls. Two readers
give the same plain value, :class:`OccupancyMap` (boolean grids in the DESIGN 2 layout: ``[row, col]``,
row 0 at the world's minimum y, so image rows are flipped), and :func:`load_map_scenario` turns it
into a scenario. :func:`spinoza.sim.scenario.load_scenario` dispatches every suffix in
:data:`MAP_SUFFIXES` here.

Formats:

* ROS map_server ``.yaml`` (keys ``image``, ``resolution``, ``origin``, ``negate``,
  ``occupied_thresh``, ``free_thresh``, optional ``mode``) and the image it names, relative to the
  yaml's folder. A pixel value ``v`` (0..255; colour is averaged, 16-bit is scaled to 0..255) has
  occupancy ``p = (255 - v) / 255``, or ``v / 255`` with ``negate: 1``; the cell is occupied when
  ``p > occupied_thresh``, free when ``p < free_thresh``, unknown otherwise (map_server's trinary
  rule). ``mode: scale`` is read the same way (we only need three classes); ``mode: raw`` is refused.
* A bare ``.pgm`` (no yaml): ``negate 0``, ``occupied_thresh 0.65``, ``free_thresh 0.15`` (not
  map_server's usual 0.196, see below), origin (0, 0); it has no scale, so a resolution must be given
  (``--resolution 0.1``). A yaml without ``occupied_thresh`` / ``free_thresh`` gets 0.65 / 0.196.
* Moving AI ``.map``: ``type octile / height H / width W / map`` then H rows of W characters, the
  first row being the top (north) of the map. ``.``, ``G`` and ``S`` are passable, every other
  character is blocked. The format has no scale: :data:`MOVINGAI_RESOLUTION` (0.5 m per cell) unless
  a resolution is given.

Decisions written down here:

* The world spans ``[0, cols * resolution] x [0, rows * resolution]``: the map is shifted so that
  its lower-left corner (the ROS ``origin``) is the world origin. A ROS map's own frame is kept in
  :attr:`OccupancyMap.origin` and in the scenario's description; its yaw must be 0.
* Each rectangle of :func:`occupied_rectangles` becomes one wall (height 2.5 m, texture ``plaster``)
  whose square-capped segment covers that rectangle exactly (see :func:`wall_specs`). A rectangle
  whose two sides are both longer than the obstacle limit (``MAX_OBSTACLE_SIDE``) is cut into strips.
* A bare ``.pgm`` is taken to be a Stage-style bitmap (such as Willow Garage's ``willow-full.pgm``):
  white 255 free, black occupied, and the area outside the building a light grey 206. At 0.196 that
  grey (p = 49/255 = 0.192) would read as free and the robot's start (chosen in known-free space)
  would land outside the building; :data:`PGM_FREE_THRESH` 0.15 makes it unknown (free needs
  v > 216.75). Stage itself blocks every non-white pixel, and Willow's walls are drawn with
  anti-aliased greys (128, 153, 170, ...), so in a bare ``.pgm`` every mid grey except
  :data:`PGM_OUTSIDE_GREY` (206) is occupied: the walls stay closed and only the outside is unknown.
* Unknown cells are free floor in the world; the robot reaches them only if they connect to its
  start. Only occupied cells become map walls, but every map world gets a closing frame
  (:func:`frame_walls`): four walls just outside ``[0, W] x [0, H]``, so the robot cannot leave the
  world where free or unknown cells touch the map's edge. The frame lies wholly outside the world, so
  the world's occupied cells are exactly the map's.
* The robot starts, heading 0, at the centre of the *free* cell (unknown cells do not count) with the
  largest clearance: the Euclidean distance transform of the free cells, with the map's edge counted
  as an obstacle, ties broken by the smallest ``(row, col)`` in the bottom-up layout. It must exceed
  the robot radius plus one cell.
* ``grid_resolution`` is ``min(0.05, resolution)``, raised to the scenario minimum of 0.01 m, or the
  map's own resolution if that finer grid would exceed ``MAX_GRID_CELLS``.

Every problem raises :class:`~spinoza.sim.scenario.ScenarioError` with one line naming the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from spinoza.mapping import grid
from spinoza.sim import scenario as sc
from spinoza.sim.scenario import Scenario, ScenarioError

MAP_SUFFIXES: tuple[str, ...] = (".yaml", ".yml", ".pgm", ".map")

MOVINGAI_RESOLUTION = 0.5  # m per cell: the Moving AI format has no scale
MOVINGAI_PASSABLE = frozenset(".GS")
PGM_NEGATE = 0
PGM_OCCUPIED_THRESH = 0.65
PGM_FREE_THRESH = 0.15  # not 0.196: a Stage bitmap's grey 206 outside (p = 0.192) must read as unknown
PGM_OUTSIDE_GREY = 206  # a bare .pgm's one unknown value; its other mid greys are wall outlines
YAML_OCCUPIED_THRESH = 0.65  # a yaml without occupied_thresh / free_thresh: map_server's usual values
YAML_FREE_THRESH = 0.196
WALL_HEIGHT = 2.5  # m
WALL_TEXTURE = "plaster"
FRAME_THICKNESS = 0.2  # m: the closing frame's walls, just outside the world (see frame_walls)
FLOOR_TEXTURE = "linoleum"
GRID_RESOLUTION = 0.05  # m: the scenario grid when the map is at least this fine
MIN_GRID_RESOLUTION = 0.01  # m: the scenario validator's lower bound


@dataclass(frozen=True)
class OccupancyMap:
    """A map file read into boolean grids, DESIGN 2 layout (row 0 at the world's minimum y).

    Attributes:
        occupied: bool[rows, cols], True where the cell is an obstacle. Image rows are flipped, so
            ``occupied[0]`` is the bottom (south) row of the picture.
        unknown: bool[rows, cols], same layout, True where the map does not know; never True where
            ``occupied`` is. Always all False for Moving AI maps.
        resolution: cell side in metres.
        origin: world position (m) of cell (0, 0)'s lower-left corner in the map's own frame (the ROS
            ``origin`` x, y; (0, 0) for Moving AI and bare ``.pgm`` files).
        source: the file the map came from.
    """

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float]
    source: str

    @property
    def free(self) -> np.ndarray:
        """bool[rows, cols]: cells known to be free (neither occupied nor unknown)."""
        return ~(self.occupied | self.unknown)

    @property
    def size(self) -> tuple[float, float]:
        """(width along x, height along y) of the map in metres."""
        rows, cols = self.occupied.shape
        return cols * self.resolution, rows * self.resolution


# -- reading ---------------------------------------------------------------------------------------


def _check_resolution(path: Path, resolution: Any, what: str) -> float:
    if isinstance(resolution, bool) or not isinstance(resolution, int | float):
        raise ScenarioError(f"{path}: {what} must be a number of metres per cell, not {resolution!r}")
    value = float(resolution)
    if not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{path}: {what} must be a positive number of metres per cell, not {value:g}")
    return value


def _number(path: Path, data: dict[str, Any], key: str, default: float) -> float:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{path}: {key} must be a finite number, not {value!r}")
    return float(value)


def _read_image(path: Path, source: Path) -> np.ndarray:
    """The image as float64[rows, cols] grey values 0..255, image row 0 at the top."""
    if not path.is_file():
        raise ScenarioError(f"{source}: the map image {path} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None or image.size == 0:
        raise ScenarioError(f"{source}: cannot read the map image {path} (not an image OpenCV can decode)")
    scale = 255.0 / 65535.0 if image.dtype == np.uint16 else 1.0
    if image.dtype not in (np.uint8, np.uint16):
        raise ScenarioError(f"{source}: the map image {path} has unsupported pixel type {image.dtype}")
    grey = image.astype(np.float64) * scale
    if grey.ndim == 3:  # map_server averages the colour channels; alpha is ignored
        grey = grey[:, :, 0] if grey.shape[2] < 3 else grey[:, :, :3].mean(axis=2)
    return grey


def _classify(
    grey: np.ndarray, negate: bool, occupied_thresh: float, free_thresh: float
) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, unknown) bool grids in image layout from grey values by map_server's trinary rule."""
    p = grey / 255.0 if negate else (255.0 - grey) / 255.0
    occupied = p > occupied_thresh
    free = p < free_thresh
    return occupied, ~(occupied | free)


def read_ros_map(path: Path, resolution: float | None = None) -> OccupancyMap:
    """Read a ROS map_server map: a ``.yaml``/``.yml`` with its image, or a bare ``.pgm``.

    Args:
        path: the yaml file, or a PGM image without a yaml.
        resolution: metres per pixel; overrides the yaml's value, and is required for a bare PGM.

    Returns:
        The map, rows flipped so that row 0 is the image's bottom row.

    Raises:
        ScenarioError: missing or unreadable file, missing ``image`` key, bad values, non-zero yaw.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such map file")
    if path.suffix.lower() == ".pgm":
        if resolution is None:
            hint = ""
            for suffix in (".yaml", ".yml"):
                sibling = path.with_suffix(suffix)
                if sibling.is_file():
                    hint = f", or load {sibling} instead"
                    break
            raise ScenarioError(
                f"{path}: a bare .pgm map has no scale; pass a resolution in metres per pixel "
                f"(e.g. --resolution 0.1){hint}"
            )
        res = _check_resolution(path, resolution, "the resolution")
        grey = _read_image(path, path)
        occupied, unknown = _classify(grey, bool(PGM_NEGATE), PGM_OCCUPIED_THRESH, PGM_FREE_THRESH)
        # Stage draws walls in every non-white grey (anti-aliased outlines): all but the outside grey block
        occupied = occupied | (unknown & (grey != PGM_OUTSIDE_GREY))
        unknown = unknown & (grey == PGM_OUTSIDE_GREY)
        return _flipped(occupied, unknown, res, (0.0, 0.0), path)

    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read: {error.strerror}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        reason = str(error).replace("\n", " ")
        raise ScenarioError(f"{path}: not valid YAML: {reason}") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: a map yaml must be a mapping with an 'image' key")
    image = data.get("image")
    if not isinstance(image, str) or not image:
        raise ScenarioError(f"{path}: the map yaml has no 'image' key naming the map picture")
    if resolution is not None:
        res = _check_resolution(path, resolution, "the resolution")
    elif "resolution" in data:
        res = _check_resolution(path, data["resolution"], "resolution")
    else:
        raise ScenarioError(f"{path}: the map yaml has no 'resolution'; pass one (e.g. --resolution 0.05)")
    origin = data.get("origin", [0.0, 0.0, 0.0])
    if (
        not isinstance(origin, list | tuple)
        or len(origin) not in (2, 3)
        or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in origin
        )
    ):
        raise ScenarioError(f"{path}: origin must be [x, y, yaw] in metres and radians, not {origin!r}")
    if len(origin) == 3 and abs(float(origin[2])) > 1e-12:
        raise ScenarioError(
            f"{path}: origin yaw {float(origin[2]):g} rad is not supported; only 0 (unrotated maps)"
        )
    negate = data.get("negate", 0)
    if negate not in (0, 1):
        raise ScenarioError(f"{path}: negate must be 0 or 1, not {negate!r}")
    occupied_thresh = _number(path, data, "occupied_thresh", YAML_OCCUPIED_THRESH)
    free_thresh = _number(path, data, "free_thresh", YAML_FREE_THRESH)
    if not 0.0 <= free_thresh <= occupied_thresh <= 1.0:
        raise ScenarioError(
            f"{path}: need 0 <= free_thresh <= occupied_thresh <= 1, "
            f"got free_thresh {free_thresh:g} and occupied_thresh {occupied_thresh:g}"
        )
    mode = data.get("mode", "trinary")
    if mode not in ("trinary", "scale"):
        raise ScenarioError(f"{path}: mode {mode!r} is not supported (trinary or scale)")
    grey = _read_image(path.parent / image, path)
    occupied, unknown = _classify(grey, bool(negate), occupied_thresh, free_thresh)
    return _flipped(occupied, unknown, res, (float(origin[0]), float(origin[1])), path)


def read_movingai_map(path: Path, resolution: float = MOVINGAI_RESOLUTION) -> OccupancyMap:
    """Read a Moving AI ``.map`` grid; ``resolution`` in metres per cell (the format has none).

    The file's first map row is the top of the map; the result is flipped so that row 0 is the
    bottom. Every character other than ``.``, ``G``, ``S`` is blocked.

    Raises:
        ScenarioError: missing file, bad header, wrong number of rows, a row of the wrong length.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such map file")
    res = _check_resolution(path, resolution, "the resolution")
    try:
        text = path.read_text(encoding="latin-1")  # one byte per character keeps row lengths honest
    except OSError as error:
        raise ScenarioError(f"{path}: cannot read: {error.strerror}") from None
    lines = text.split("\n")
    lines = [line.removesuffix("\r") for line in lines]
    header: dict[str, str] = {}
    index = 0
    while True:
        if index >= len(lines):
            raise ScenarioError(
                f"{path}: bad Moving AI header: no 'map' line (expected type/height/width/map)"
            )
        words = lines[index].split()
        index += 1
        if not words:
            continue  # tolerate blank lines in the header
        if words == ["map"]:
            break
        if len(words) != 2 or words[0] not in ("type", "height", "width") or words[0] in header:
            raise ScenarioError(
                f"{path}: bad Moving AI header at line {index}: {lines[index - 1][:40]!r} "
                "(expected 'type octile', 'height H', 'width W', then 'map')"
            )
        header[words[0]] = words[1]
    sizes: dict[str, int] = {}
    for key in ("height", "width"):
        if key not in header:
            raise ScenarioError(f"{path}: bad Moving AI header: no '{key}' line")
        try:
            sizes[key] = int(header[key])
        except ValueError:
            raise ScenarioError(
                f"{path}: bad Moving AI header: {key} {header[key]!r} is not an integer"
            ) from None
        if sizes[key] <= 0:
            raise ScenarioError(f"{path}: bad Moving AI header: {key} must be positive, not {sizes[key]}")
    height, width = sizes["height"], sizes["width"]
    rows = lines[index:]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise ScenarioError(f"{path}: the header says height {height} but the file has {len(rows)} map rows")
    for number, row in enumerate(rows):
        if len(row) != width:
            raise ScenarioError(
                f"{path}: map row {number} (line {index + number + 1}) has {len(row)} characters, "
                f"the header says width {width}"
            )
    chars = np.frombuffer("".join(rows).encode("latin-1"), dtype=np.uint8).reshape(height, width)
    passable = np.isin(chars, np.frombuffer("".join(sorted(MOVINGAI_PASSABLE)).encode(), dtype=np.uint8))
    blocked = ~passable
    return _flipped(blocked, np.zeros_like(blocked), res, (0.0, 0.0), path)


def _flipped(
    occupied: np.ndarray, unknown: np.ndarray, resolution: float, origin: tuple[float, float], path: Path
) -> OccupancyMap:
    """An OccupancyMap from image-layout grids (row 0 at the top), flipped to row 0 at the bottom."""
    occ = np.ascontiguousarray(occupied[::-1])
    unk = np.ascontiguousarray(unknown[::-1] & ~occupied[::-1])
    occ.setflags(write=False)
    unk.setflags(write=False)
    return OccupancyMap(occupied=occ, unknown=unk, resolution=resolution, origin=origin, source=str(path))


# -- rectangles and walls --------------------------------------------------------------------------


def occupied_rectangles(occupied: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover the True cells of a bool grid exactly with disjoint axis-aligned rectangles.

    Greedy: each row is cut into maximal runs of True cells; a run continues the rectangle above it
    (the previous row) when that rectangle has exactly the same columns, otherwise a new rectangle
    starts. Rows are taken in array order, whatever their meaning.

    Args:
        occupied: bool[rows, cols].

    Returns:
        ``(row0, col0, row1, col1)`` half-open cell ranges, sorted by ``(row0, col0)``.
    """
    grid = np.asarray(occupied, dtype=bool)
    if grid.ndim != 2:
        raise ValueError(f"occupied must be a 2-D grid, got shape {grid.shape}")
    rows, cols = grid.shape
    padded = np.zeros((rows, cols + 2), dtype=np.int8)
    padded[:, 1:-1] = grid
    step = np.diff(padded, axis=1)
    start_rows, start_cols = np.nonzero(step == 1)
    _, end_cols = np.nonzero(step == -1)  # same order as the starts: one end per run, row by row
    bounds = np.searchsorted(start_rows, np.arange(rows + 1))
    done: list[tuple[int, int, int, int]] = []
    open_runs: dict[tuple[int, int], int] = {}  # (col0, col1) -> row0 of the rectangle it continues
    for r in range(rows):
        lo, hi = int(bounds[r]), int(bounds[r + 1])
        runs = list(zip(start_cols[lo:hi].tolist(), end_cols[lo:hi].tolist(), strict=True))
        current: dict[tuple[int, int], int] = {}
        for run in runs:
            current[run] = open_runs.pop(run, r)
        for (c0, c1), r0 in open_runs.items():
            done.append((r0, c0, r, c1))
        open_runs = current
    for (c0, c1), r0 in open_runs.items():
        done.append((r0, c0, rows, c1))
    done.sort()
    return done


def wall_specs(rectangles: list[tuple[int, int, int, int]], resolution: float) -> list[dict[str, Any]]:
    """One wall per cell rectangle, in the shifted world frame (cell (0, 0) lower-left at (0, 0)).

    The walls are section-4 JSON objects (``points`` in m, ``thickness`` in m, ``height``,
    ``texture``), validated when the scenario is.

    ``geometry.wall_rectangles`` caps a segment by ``thickness / 2`` at both ends, so a rectangle of
    w x h cells with w >= h becomes a segment along x at the rectangle's mid-height, from
    ``x0 + h/2`` to ``x1 - h/2``, of thickness h (a square becomes a zero-length segment); h > w is
    the same along y. A rectangle whose short side exceeds ``MAX_OBSTACLE_SIDE`` is first cut into
    strips of at most that many metres.
    """
    limit = max(1, math.floor(sc.MAX_OBSTACLE_SIDE / resolution))
    while limit > 1 and limit * resolution > sc.MAX_OBSTACLE_SIDE:
        limit -= 1  # float rounding: limit * resolution must pass the validator's bound
    walls: list[dict[str, Any]] = []
    for r0, c0, r1, c1 in rectangles:
        pieces = [(r0, c0, r1, c1)]
        if min(r1 - r0, c1 - c0) > limit:
            pieces = [(r, c0, min(r + limit, r1), c1) for r in range(r0, r1, limit)]
        for pr0, pc0, pr1, pc1 in pieces:
            w, h = pc1 - pc0, pr1 - pr0
            if w >= h:
                y = (pr0 + pr1) / 2 * resolution
                a = (pc0 + h / 2) * resolution, y
                b = (pc1 - h / 2) * resolution, y
                thickness = h * resolution
            else:
                x = (pc0 + pc1) / 2 * resolution
                a = x, (pr0 + w / 2) * resolution
                b = x, (pr1 - w / 2) * resolution
                thickness = w * resolution
            if w == h:
                b = a
            walls.append(
                {"points": [a, b], "thickness": thickness, "height": WALL_HEIGHT, "texture": WALL_TEXTURE}
            )
    return walls


def frame_walls(width: float, height: float) -> list[dict[str, Any]]:
    """The closing frame of a ``width`` x ``height`` (m) map world: four walls just outside it.

    Each wall is :data:`FRAME_THICKNESS` thick with its centre line half that outside the world (at
    ``-t/2`` and ``W + t/2``, ``H + t/2``), so its solid rectangle touches the world only along the
    border: south ``[-t, W + t] x [-t, 0]``, east ``[W, W + t] x [-t, H + t]``, north
    ``[-t, W + t] x [H, H + t]``, west ``[-t, 0] x [-t, H + t]`` (the square caps close the corners).
    Order: south, east, north, west. Height :data:`WALL_HEIGHT`, texture :data:`WALL_TEXTURE`.
    """
    h = FRAME_THICKNESS / 2
    x0, y0, x1, y1 = -h, -h, width + h, height + h
    lines = [((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)), ((x0, y1), (x0, y0))]
    return [
        {"points": [a, b], "thickness": FRAME_THICKNESS, "height": WALL_HEIGHT, "texture": WALL_TEXTURE}
        for a, b in lines
    ]


# -- scenario --------------------------------------------------------------------------------------


def start_cell(omap: OccupancyMap) -> tuple[int, int, float]:
    """The free cell with the largest clearance: ``(row, col, clearance in m)``.

    Clearance is the Euclidean distance (``cv2.distanceTransform``, precise mask) from the cell's
    centre to the centre of the nearest non-free cell, the map's outer edge counting as non-free.
    Ties go to the smallest ``(row, col)``. A map without a free cell gives clearance 0 at (0, 0).
    """
    free = omap.free
    rows, cols = free.shape
    padded = np.zeros((rows + 2, cols + 2), dtype=np.uint8)
    padded[1:-1, 1:-1] = free
    distance = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
    index = int(np.argmax(distance))  # first maximum in row-major order: smallest (row, col)
    row, col = divmod(index, cols)
    return row, col, float(distance[row, col]) * omap.resolution


def _grid_resolution(size: tuple[float, float], resolution: float) -> float:
    fine = max(MIN_GRID_RESOLUTION, min(GRID_RESOLUTION, resolution))
    cells = math.ceil(size[0] / fine) * math.ceil(size[1] / fine)
    return fine if cells <= sc.MAX_GRID_CELLS else resolution


def scenario_from_map(omap: OccupancyMap, name: str, description: str) -> Scenario:
    """Build the scenario of an occupancy map (see the module docstring for the rules).

    Raises:
        ScenarioError: the map is too large for the scenario limits, or has no room for the robot.
    """
    source = omap.source
    res = omap.resolution
    rows, cols = omap.occupied.shape
    width, height = omap.size
    if max(width, height) > sc.MAX_WORLD_SIDE:
        raise ScenarioError(
            f"{source}: the map is {width:g} m x {height:g} m ({cols}x{rows} cells at {res:g} m), "
            f"more than the limit of {sc.MAX_WORLD_SIDE:g} m per side"
        )
    rectangles = occupied_rectangles(omap.occupied)
    frame = frame_walls(width, height)
    if len(rectangles) + len(frame) > sc.MAX_WALL_SEGMENTS:
        raise ScenarioError(
            f"{source}: the occupied cells make {len(rectangles)} wall rectangles (and the frame "
            f"{len(frame)} walls), more than the limit of {sc.MAX_WALL_SEGMENTS}"
        )
    radius = sc.RobotSpec().radius
    row, col, clearance = start_cell(omap)
    if clearance <= radius + res:
        raise ScenarioError(
            f"{source}: no free cell has room for the robot: the best clearance is {clearance:.3g} m, "
            f"the robot needs more than {radius:g} m + one cell ({res:g} m)"
        )
    walls = wall_specs(rectangles, res)
    if len(walls) + len(frame) > sc.MAX_WALL_SEGMENTS:  # strips of huge rectangles add walls
        raise ScenarioError(
            f"{source}: the occupied cells make {len(walls)} walls (and the frame {len(frame)}), "
            f"more than the limit of {sc.MAX_WALL_SEGMENTS}"
        )
    walls += frame
    data = {
        "name": name[:100] or "map",
        "description": description,
        "size": [width, height],
        "grid_resolution": _grid_resolution((width, height), res),
        "seed": 0,
        "robot": {"start": [(col + 0.5) * res, (row + 0.5) * res, 0.0], "radius": radius},
        "floor": {"texture": FLOOR_TEXTURE},
        "walls": walls,
    }
    return sc.parse_scenario(data, source)


def load_map_scenario(path: Path, resolution: float | None = None) -> Scenario:
    """Load a map file (ROS ``.yaml``/``.yml``/bare ``.pgm``, Moving AI ``.map``) as a scenario.

    Args:
        path: the map file; its stem becomes the scenario name.
        resolution: metres per cell; overrides a yaml's value, is required for a bare ``.pgm`` and
            defaults to :data:`MOVINGAI_RESOLUTION` for a ``.map``.

    Raises:
        ScenarioError: one line naming the file and the problem.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in MAP_SUFFIXES:
        raise ScenarioError(f"{path}: not a map file (expected one of {', '.join(MAP_SUFFIXES)})")
    if suffix == ".map":
        omap = read_movingai_map(path, MOVINGAI_RESOLUTION if resolution is None else resolution)
        kind = "Moving AI map"
    else:
        omap = read_ros_map(path, resolution)
        kind = "ROS map" if suffix != ".pgm" else "PGM map"
    rows, cols = omap.occupied.shape
    ox, oy = omap.origin
    description = (
        f"From the {kind} {path.name}: {cols}x{rows} cells at {omap.resolution:g} m, "
        f"occupied cells as walls, closed by a frame; the map's lower-left corner ({ox:g}, {oy:g}) "
        "is the world origin"
    )
    return scenario_from_map(omap, path.stem, description)


def grid_from_ros(yaml_path: str | Path, config: grid.GridConfig | None = None) -> grid.OccupancyGrid:
    """Read a ROS map_server map (yaml + image) back into a grid, rows flipped to DESIGN 2's layout.

    The yaml is read and checked by :func:`read_ros_map` (origin, yaw 0, thresholds,
    map_server's trinary classes). ``trinary`` maps become :data:`grid.VALUE_MAX` where occupied,
    :data:`grid.VALUE_MIN` where free and ``config.initial`` where unknown, so
    :func:`spinoza.mapping.grid.classify` gives back the
    file's classes exactly. ``scale`` maps keep their grey levels: value ``round(255 p)`` with
    ``p = (255 - pixel) / 255`` (``pixel / 255`` with ``negate: 1``), so a map written by
    :func:`spinoza.mapping.grid.to_ros` comes back value for value.

    Raises:
        ValueError (:class:`spinoza.sim.scenario.ScenarioError`): a missing or bad file, naming it.
    """
    cfg = grid.GridConfig() if config is None else config
    path = Path(yaml_path)
    omap = read_ros_map(path)
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    if data.get("mode", "trinary") == "scale":
        image = cv2.imread(str(path.parent / data["image"]), cv2.IMREAD_GRAYSCALE)
        if image is None or image.shape != omap.occupied.shape:
            raise ScenarioError(f"{path}: cannot read the map image {data['image']} as grey")
        grey = image[::-1].astype(np.float64)
        p = grey / 255.0 if data.get("negate", 0) else (255.0 - grey) / 255.0
        values = np.clip(np.rint(p * 255.0), grid.VALUE_MIN, grid.VALUE_MAX).astype(np.uint8)
    else:
        values = np.full(omap.occupied.shape, cfg.initial, dtype=np.uint8)
        values[omap.free] = grid.VALUE_MIN
        values[omap.occupied] = grid.VALUE_MAX
    values.setflags(write=False)
    return grid.OccupancyGrid(values=values, resolution=omap.resolution, origin=omap.origin)
