"""The generated shipped worlds: the building-scale scenarios ``willow`` and ``campus`` (DESIGN 4).

Both are built by code and written as scenario JSON, the files ``scenarios/willow.json`` and
``scenarios/campus.json`` being this module's output, committed::

    python -m spinoza.sim.worlds willow > scenarios/willow.json
    python -m spinoza.sim.worlds campus > scenarios/campus.json

The output is deterministic (tests/test_worlds_large.py regenerates both and compares them with the
shipped files byte for byte). :func:`scenario_json` writes a validated scenario as the pydantic
models dump it without their defaults, keys in the models' field order, floats rounded to
:data:`DIGITS` decimals (0.1 mm, far below any grid cell), one wall, obstacle, walker or event per
line, so that a change to the generator reads as a diff of the lines it changes.

* ``willow``: Willow Garage's office floor, 54 x 58.7 m, from the Stage bitmap
  ``scenarios/maps/willow-full.pgm`` (provenance and licence: ``scenarios/maps/SOURCE.md``) at
  :data:`WILLOW_RESOLUTION` m per pixel, read by :func:`spinoza.sim.mapfiles.load_map_scenario`
  (occupied pixels as walls, a closing frame). The robot starts where Stage's own world file
  ``willow-erratic.world`` puts it (:func:`stage_to_map`), which is inside the building with 1.9 m
  to the nearest wall, not at the cell of largest clearance that :mod:`~spinoza.sim.mapfiles`
  chooses for a map without a start.
* ``campus``: a 100 x 100 m campus of :data:`CAMPUS_BUILDINGS` (rooms either side of a corridor,
  each room behind a door with a desk and a chair) joined by :data:`CAMPUS_LINKS`, enclosed
  corridors :data:`CORRIDOR` m wide. The links form a tree, so no ring of buildings and links
  encloses the ground between them: that ground lies outside every wall, and the robot, which starts
  in building A's corridor, reaches every building and never the ground. The layout is fixed (this
  module's constants), not drawn at random.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from spinoza.sim import mapfiles
from spinoza.sim import scenario as sc
from spinoza.sim.scenario import SCENARIO_DIR, Scenario

DIGITS = 4  # decimals kept of every float in the JSON: 0.1 mm

Point = tuple[float, float]
Rect = tuple[float, float, float, float]  # (x0, y0, x1, y1), m, x0 <= x1 and y0 <= y1
Texture = str | dict[str, Any]  # section 4's texture: a name, or an object with a name

# -- willow ----------------------------------------------------------------------------------------

WILLOW_MAP = SCENARIO_DIR / "maps" / "willow-full.pgm"
WILLOW_RESOLUTION = 0.1  # m per pixel: willow-erratic.world's floorplan is 54 m over 540 px
WILLOW_SEED = 14  # distinct from the other shipped worlds'
# willow-erratic.world: the floorplan model (the bitmap) is centred on this Stage pose and turned by
# this many degrees; its size before the turn is the bitmap's (54 x 58.7 m)
STAGE_FLOORPLAN_CENTRE: Point = (-29.35, 27.0)
STAGE_FLOORPLAN_YAW_DEG = 90.0
STAGE_FLOORPLAN_SIZE: Point = (54.0, 58.7)
STAGE_ROBOT_POSE = (-11.277, 23.266, 180.0)  # the world file's robot "era": x m, y m, yaw degrees


def stage_to_map(x: float, y: float, yaw_deg: float) -> tuple[float, float, float]:
    """A pose of ``willow-erratic.world`` (Stage world frame: m, m, degrees) in the map's frame (m, m,
    rad): the floorplan's turn undone about its centre, then shifted so that the bitmap's lower-left
    corner is the origin, as :mod:`spinoza.sim.mapfiles` puts it (a Stage bitmap's top row is the
    model's +y edge, so its rows are read bottom-up there too). The heading is wrapped to (-pi, pi].
    """
    turn = math.radians(-STAGE_FLOORPLAN_YAW_DEG)
    dx, dy = x - STAGE_FLOORPLAN_CENTRE[0], y - STAGE_FLOORPLAN_CENTRE[1]
    local_x = math.cos(turn) * dx - math.sin(turn) * dy
    local_y = math.sin(turn) * dx + math.cos(turn) * dy
    heading = math.radians(yaw_deg - STAGE_FLOORPLAN_YAW_DEG)
    heading = math.atan2(math.sin(heading), math.cos(heading))
    return local_x + STAGE_FLOORPLAN_SIZE[0] / 2, local_y + STAGE_FLOORPLAN_SIZE[1] / 2, heading


def willow() -> Scenario:
    """Willow Garage's floor (module docstring): the map file's scenario, named, described, seeded
    and started at Stage's start pose."""
    base = mapfiles.load_map_scenario(WILLOW_MAP, resolution=WILLOW_RESOLUTION)
    x, y, heading = stage_to_map(*STAGE_ROBOT_POSE)
    width, height = base.size
    rows, cols = round(height / WILLOW_RESOLUTION), round(width / WILLOW_RESOLUTION)
    description = (
        f"Willow Garage's office floor, {width:g} x {height:g} m, from the ROS Stage bitmap "
        f"willow-full.pgm (ros-simulation/stage_ros, BSD licence; scenarios/maps/SOURCE.md): "
        f"{cols}x{rows} pixels at {WILLOW_RESOLUTION:g} m, occupied pixels as walls, the grey outside "
        "the building as floor, closed by a frame. The robot starts at Stage's start pose "
        f"(willow-erratic.world), here ({x:.2f}, {y:.2f}) heading {math.degrees(heading):g} degrees. "
        "Generated by python -m spinoza.sim.worlds willow"
    )
    data = base.model_dump(mode="json", exclude_defaults=True)
    data.update(
        name="willow",
        description=description,
        seed=WILLOW_SEED,
        robot={**data.get("robot", {}), "start": [x, y, heading]},
    )
    return sc.parse_scenario(data, "willow")


# -- campus: the pieces ----------------------------------------------------------------------------

CAMPUS_SIZE: Point = (100.0, 100.0)  # m
CAMPUS_SEED = 15
WALL_HEIGHT = 2.5  # m, every wall
OUTER_WALL = 0.2  # m: a building's outside walls
INNER_WALL = 0.1  # m: the partitions between rooms and corridor, and between rooms
LINK_WALL = 0.2  # m: the walls of the corridors between buildings
CORRIDOR = 2.4  # m clear: every corridor, in a building or between buildings, and every entrance
DOOR = 1.2  # m clear: a room's door in the corridor's partition
DOOR_INSET = 0.4  # m from the room's side wall to its door
LINK_PANEL = 6.0  # m: the longest stretch of one texture on a link's wall
START_OFFSET = 2.0  # m: the robot starts this far into building A's corridor from its head end

# Textures are the shipped worlds' (office, corridor_loop): brick outside, plaster with contrast on
# the corridor partitions with a poster now and then, so that stereo finds texture on every wall.
OUTER_TEXTURE: Texture = "brick"
PARTITION_TEXTURE: Texture = {"name": "plaster", "contrast": 0.7}
POSTER_TEXTURE: Texture = {"name": "poster", "scale": 1.5, "contrast": 0.8}
DIVIDER_TEXTURE: Texture = "plaster"
POSTER_EVERY = 3  # every third stretch of a partition between doors carries a poster
LINK_TEXTURES: tuple[Texture, ...] = ("brick", PARTITION_TEXTURE, POSTER_TEXTURE, "plaster")

# furniture: sizes (m) and looks of the office world's desk, chair, shelf and cabinet
DESK_SIZE: Point = (1.6, 0.75)  # along the back wall, out from it
DESK_HEIGHT = 0.74
CHAIR_RADIUS = 0.25
CHAIR_HEIGHT = 0.9
CHAIR_GAP = 0.35  # m from the desk's front edge to the chair's centre
SHELF_SIZE: Point = (0.35, 1.0)  # out from the side wall, along it
SHELF_HEIGHT = 1.9
SHELF_TEXTURE: Texture = {"name": "poster", "scale": 0.6}
CABINET_SIZE: Point = (0.6, 0.5)
CABINET_HEIGHT = 1.3
CABINET_TEXTURE: Texture = {"name": "noise", "contrast": 0.35}
FURNITURE_GAP = 0.05  # m between a piece of furniture and the wall it stands against


@dataclass(frozen=True)
class Slot:
    """One place along a side of a building's corridor, ``width`` m clear along it: a room, or
    (``passage`` names it) an entrance ``CORRIDOR`` m wide from the corridor through the outside
    wall."""

    width: float
    passage: str | None = None


def rooms(*widths: float) -> tuple[Slot, ...]:
    """Room slots of the given clear widths (m)."""
    return tuple(Slot(w) for w in widths)


def passage(name: str) -> Slot:
    """An entrance slot named ``name``."""
    return Slot(CORRIDOR, name)


@dataclass(frozen=True)
class Building:
    """A building: one corridor ``CORRIDOR`` m wide along its length with a row of slots on either
    side, drawn in its own frame and placed in the world.

    In its own frame the building's footprint (the outer faces of its outside walls) is
    ``[0, length] x [0, width]``, the corridor runs along x, ``south`` lists the slots below it
    (small y) and ``north`` those above, each in x order, ``south_depth`` and ``north_depth`` (m) the
    rooms' clear depth. The corridor's ends are the openings ``"head"`` (x = 0) and ``"tail"``
    (x = length), closed unless a link meets them; a passage slot is the opening of its name.
    ``origin`` (m) is the world position of the footprint's corner of least x and y; ``vertical``
    turns the building a quarter turn counter-clockwise (its corridor then runs along world y, head
    at the south)."""

    name: str
    origin: Point
    vertical: bool
    south: tuple[Slot, ...]
    north: tuple[Slot, ...]
    south_depth: float
    north_depth: float

    @property
    def clear_length(self) -> float:
        """m along the corridor between the inner faces of the end walls (both sides agree)."""
        lengths = {_row_length(self.south), _row_length(self.north)}
        if len(lengths) != 1:
            raise ValueError(f"building {self.name}: its sides are {sorted(lengths)} m long, not equal")
        return lengths.pop()

    @property
    def length(self) -> float:
        """m: the footprint along the corridor."""
        return self.clear_length + 2 * OUTER_WALL

    @property
    def levels(self) -> tuple[float, float, float, float, float, float]:
        """The own-frame y (m) of: the south rooms' back (outside wall's inner face), their front (the
        partition's face), the corridor's south and north edges, the north rooms' front and back."""
        south_back = OUTER_WALL
        south_front = south_back + self.south_depth
        corridor_south = south_front + INNER_WALL
        corridor_north = corridor_south + CORRIDOR
        north_front = corridor_north + INNER_WALL
        return (
            south_back,
            south_front,
            corridor_south,
            corridor_north,
            north_front,
            north_front + self.north_depth,
        )

    @property
    def width(self) -> float:
        """m: the footprint across the corridor."""
        return self.levels[5] + OUTER_WALL

    def footprint(self) -> Rect:
        """The building's footprint in the world (m)."""
        return self.rect((0.0, 0.0, self.length, self.width))

    def point(self, x: float, y: float) -> Point:
        """An own-frame point in the world (m), rounded to :data:`DIGITS` decimals (the layout lies on
        a 0.05 m grid, so this only drops the float sums' noise and a leg along x stays exactly so)."""
        ox, oy = self.origin
        wx, wy = (ox + self.width - y, oy + x) if self.vertical else (ox + x, oy + y)
        return round(wx, DIGITS), round(wy, DIGITS)

    def direction(self, dx: float, dy: float) -> Point:
        """An own-frame direction in the world."""
        return (-dy, dx) if self.vertical else (dx, dy)

    def rect(self, rect: Rect) -> Rect:
        """An own-frame axis-aligned rectangle in the world (m)."""
        (ax, ay), (bx, by) = self.point(rect[0], rect[1]), self.point(rect[2], rect[3])
        return min(ax, bx), min(ay, by), max(ax, bx), max(ay, by)

    def openings(self) -> dict[str, tuple[Point, Point]]:
        """Every opening by name: the world point (m) at the middle of its gap on the outside wall's
        outer face, and the unit direction out of the building."""
        middle = (self.levels[2] + self.levels[3]) / 2
        out = {
            "head": (self.point(0.0, middle), self.direction(-1.0, 0.0)),
            "tail": (self.point(self.length, middle), self.direction(1.0, 0.0)),
        }
        for slots, y, dy in ((self.south, 0.0, -1.0), (self.north, self.width, 1.0)):
            for slot, (a, b) in zip(slots, _spans(slots), strict=True):
                if slot.passage is not None:
                    if slot.passage in out:
                        raise ValueError(f"building {self.name}: two openings named {slot.passage!r}")
                    out[slot.passage] = (self.point((a + b) / 2, y), self.direction(0.0, dy))
        return out


@dataclass(frozen=True)
class Link:
    """An enclosed corridor ``CORRIDOR`` m wide from building ``a``'s opening to building ``b``'s
    (each ``(building, opening)``), its centre line running from one opening's point through
    ``bends`` (world points, m) to the other's in axis-aligned legs, each turning a quarter turn."""

    a: tuple[str, str]
    b: tuple[str, str]
    bends: tuple[Point, ...] = ()


def _row_length(slots: Sequence[Slot]) -> float:
    return sum(s.width for s in slots) + INNER_WALL * (len(slots) - 1)


def _spans(slots: Sequence[Slot]) -> list[tuple[float, float]]:
    """Each slot's clear own-frame x range (m), from the head end's inner face."""
    spans = []
    x = OUTER_WALL
    for slot in slots:
        spans.append((x, x + slot.width))
        x += slot.width + INNER_WALL
    return spans


def _pieces(start: float, end: float, gaps: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """``[start, end]`` less the ``gaps`` (sorted, disjoint, within it): the stretches left."""
    pieces = []
    for gap_start, gap_end in sorted(gaps):
        if gap_start > start:
            pieces.append((start, gap_start))
        start = max(start, gap_end)
    if end > start:
        pieces.append((start, end))
    return pieces


def wall(rect: Rect, texture: Texture) -> dict[str, Any]:
    """A section-4 wall whose solid is the axis-aligned rectangle ``rect`` (m) exactly: a segment
    along its longer side, as thick as its shorter side, ending half that short of the rectangle's
    ends (``geometry.wall_rectangles`` caps a segment by half its thickness)."""
    x0, y0, x1, y1 = rect
    if x1 - x0 >= y1 - y0:
        thickness, y = y1 - y0, (y0 + y1) / 2
        points = [(x0 + thickness / 2, y), (x1 - thickness / 2, y)]
    else:
        thickness, x = x1 - x0, (x0 + x1) / 2
        points = [(x, y0 + thickness / 2), (x, y1 - thickness / 2)]
    return {"points": points, "thickness": thickness, "height": WALL_HEIGHT, "texture": texture}


def _box(center: Point, size: Point, height: float, texture: Texture) -> dict[str, Any]:
    return {"type": "box", "center": center, "size": size, "angle": 0.0, "height": height, "texture": texture}


# -- campus: a building's walls and furniture ------------------------------------------------------


def building_walls(building: Building, open_ends: set[str]) -> list[dict[str, Any]]:
    """The building's walls in the world: outside walls (gaps at its passages and at the corridor
    ends in ``open_ends``, ``"head"`` or ``"tail"``), the corridor's two partitions with a door
    into every room, and the walls between neighbouring slots."""
    south_back, south_front, corridor_south, corridor_north, north_front, north_back = building.levels
    length, width = building.length, building.width
    inner_end = length - OUTER_WALL
    walls = []
    rect = building.rect
    for slots, y0, y1 in ((building.south, 0.0, OUTER_WALL), (building.north, width - OUTER_WALL, width)):
        gaps = [span for slot, span in zip(slots, _spans(slots), strict=True) if slot.passage]
        walls += [wall(rect((a, y0, b, y1)), OUTER_TEXTURE) for a, b in _pieces(0.0, length, gaps)]
    corridor_gap = [(corridor_south, corridor_north)]
    for end, x0 in (("head", 0.0), ("tail", inner_end)):
        gaps = corridor_gap if end in open_ends else []
        walls += [
            wall(rect((x0, a, x0 + OUTER_WALL, b)), OUTER_TEXTURE)
            for a, b in _pieces(OUTER_WALL, width - OUTER_WALL, gaps)
        ]
    sides = (
        (building.south, south_back, south_front, south_front),
        (building.north, north_front, north_back, north_front - INNER_WALL),
    )
    for slots, room_y0, room_y1, partition_y0 in sides:
        spans = _spans(slots)
        gaps = []
        for k, (slot, (a, b)) in enumerate(zip(slots, spans, strict=True)):
            if slot.passage is not None:
                gaps.append((a, b))
            elif k % 2 == 0:
                gaps.append((a + DOOR_INSET, a + DOOR_INSET + DOOR))
            else:
                gaps.append((b - DOOR_INSET - DOOR, b - DOOR_INSET))
        for k, (a, b) in enumerate(_pieces(OUTER_WALL, inner_end, gaps)):
            texture = POSTER_TEXTURE if k % POSTER_EVERY == POSTER_EVERY - 1 else PARTITION_TEXTURE
            walls.append(wall(rect((a, partition_y0, b, partition_y0 + INNER_WALL)), texture))
        for (_, b), _ in itertools.pairwise(spans):
            # from the outside wall to the partition, which runs on across the divider's end (its
            # gaps lie within the slots), so rooms and passages are closed along the corridor
            walls.append(wall(rect((b, room_y0, b + INNER_WALL, room_y1)), DIVIDER_TEXTURE))
    return walls


def building_furniture(building: Building) -> list[dict[str, Any]]:
    """The rooms' furniture in the world: in every room a desk against the back wall at the end away
    from the door, with a chair before it; a shelf against the side wall on the door's side, at the
    back, in every second room; a cabinet in the front corner at the desk's end in every third room.
    A turned building's boxes get their sides swapped (every box stays axis-aligned)."""
    south_back, south_front, _, _, north_front, north_back = building.levels
    obstacles: list[dict[str, Any]] = []

    def box(x: float, y: float, size: Point, height: float, texture: Texture) -> None:
        turned = (size[1], size[0]) if building.vertical else size
        obstacles.append(_box(building.point(x, y), turned, height, texture))

    count = 0  # rooms furnished so far, over the building
    for slots, back, front, inward in (
        (building.south, south_back, south_front, 1.0),
        (building.north, north_back, north_front, -1.0),
    ):
        for k, (slot, (a, b)) in enumerate(zip(slots, _spans(slots), strict=True)):
            if slot.passage is not None:
                continue

            def at_wall(half: float, door_end: bool, k: int = k, a: float = a, b: float = b) -> float:
                """x (m) of a piece ``half`` m half-wide against the side wall at the door's end or
                the other; building_walls puts the door of an even slot at its low-x end."""
                low = (k % 2 == 0) == door_end
                return a + FURNITURE_GAP + half if low else b - FURNITURE_GAP - half

            desk_x = at_wall(DESK_SIZE[0] / 2, door_end=False)
            desk_y = back + inward * (FURNITURE_GAP + DESK_SIZE[1] / 2)
            box(desk_x, desk_y, DESK_SIZE, DESK_HEIGHT, "wood")
            chair_y = desk_y + inward * (DESK_SIZE[1] / 2 + CHAIR_GAP)
            obstacles.append(
                {
                    "type": "circle",
                    "center": building.point(desk_x, chair_y),
                    "radius": CHAIR_RADIUS,
                    "height": CHAIR_HEIGHT,
                    "texture": "cloth",
                }
            )
            if count % 2 == 1:
                shelf_y = back + inward * (FURNITURE_GAP + SHELF_SIZE[1] / 2)
                texture = SHELF_TEXTURE if count % 4 == 1 else "wood"
                box(at_wall(SHELF_SIZE[0] / 2, door_end=True), shelf_y, SHELF_SIZE, SHELF_HEIGHT, texture)
            if count % 3 == 2:
                cabinet_y = front - inward * (FURNITURE_GAP + CABINET_SIZE[1] / 2)
                cabinet_x = at_wall(CABINET_SIZE[0] / 2, door_end=False)
                box(cabinet_x, cabinet_y, CABINET_SIZE, CABINET_HEIGHT, CABINET_TEXTURE)
            count += 1
    return obstacles


# -- campus: the corridors between buildings -------------------------------------------------------


def _sign(value: float) -> float:
    return math.copysign(1.0, value) if value else 0.0


def link_walls(link: Link, openings: dict[tuple[str, str], tuple[Point, Point]]) -> list[dict[str, Any]]:
    """The link's two side walls in the world, ``LINK_WALL`` m thick with their inner faces
    ``CORRIDOR / 2`` m either side of its centre line, from one building's outer face to the other's,
    cut into panels of at most ``LINK_PANEL`` m whose textures take turns (``LINK_TEXTURES``).

    At a bend the leg before covers the corner square of each side and the leg after starts at its
    edge, so the walls are closed and never overlap. Raises ValueError for a centre line that is not
    axis-aligned legs turning a quarter turn, leaving ``a`` and entering ``b`` straight on."""
    (start, out_a), (end, out_b) = openings[link.a], openings[link.b]
    path = [start, *link.bends, end]
    legs = []
    for p, q in itertools.pairwise(path):
        dx, dy = q[0] - p[0], q[1] - p[1]
        if (dx == 0) == (dy == 0):
            raise ValueError(f"link {link.a} -> {link.b}: the leg {p} -> {q} is not along x or y")
        legs.append((_sign(dx), _sign(dy)))
    if legs[0] != out_a or legs[-1] != (-out_b[0], -out_b[1]):
        raise ValueError(f"link {link.a} -> {link.b}: it must leave and enter its openings straight on")
    for (ax, ay), (bx, by) in itertools.pairwise(legs):
        if ax * bx + ay * by != 0:
            raise ValueError(f"link {link.a} -> {link.b}: consecutive legs must turn a quarter turn")
    offset = CORRIDOR / 2 + LINK_WALL / 2  # m from the centre line to a side wall's centre line
    half = LINK_WALL / 2
    walls = []
    for side, phase in ((1.0, 0), (-1.0, 1)):  # left, right of the way from a to b
        corners = []
        for i, p in enumerate(path):
            # a side's offset lines of the legs before and after meet at p + offset (n_before + n_after)
            normals = [(-legs[j][1], legs[j][0]) for j in (i - 1, i) if 0 <= j < len(legs)]
            nx, ny = sum(n[0] for n in normals), sum(n[1] for n in normals)
            corners.append((p[0] + side * offset * nx, p[1] + side * offset * ny))
        panel = phase  # the other side starts one texture on, so facing panels differ
        for i, ((dx, dy), q0, q1) in enumerate(zip(legs, corners, corners[1:], strict=False)):
            first = q0 if i == 0 else (q0[0] + dx * half, q0[1] + dy * half)
            last = q1 if i == len(legs) - 1 else (q1[0] + dx * half, q1[1] + dy * half)
            length = abs(last[0] - first[0]) + abs(last[1] - first[1])
            count = max(1, math.ceil(length / LINK_PANEL - 1e-9))
            # panel ends on whole decimetres, so that rounding the file leaves no slit between panels
            bounds = [0.0, *(round(length * k / count, 1) for k in range(1, count)), length]
            for u0, u1 in itertools.pairwise(bounds):
                a = (first[0] + dx * u0, first[1] + dy * u0)
                b = (first[0] + dx * u1, first[1] + dy * u1)
                lateral_x, lateral_y = abs(dy) * half, abs(dx) * half
                rect = (
                    min(a[0], b[0]) - lateral_x,
                    min(a[1], b[1]) - lateral_y,
                    max(a[0], b[0]) + lateral_x,
                    max(a[1], b[1]) + lateral_y,
                )
                walls.append(wall(rect, LINK_TEXTURES[panel % len(LINK_TEXTURES)]))
                panel += 1
    return walls


def _leg_rects(link: Link, openings: dict[tuple[str, str], tuple[Point, Point]]) -> list[Rect]:
    """The ground (m) each leg of the link covers, its walls included."""
    path = [openings[link.a][0], *link.bends, openings[link.b][0]]
    reach = CORRIDOR / 2 + LINK_WALL
    rects = []
    for p, q in itertools.pairwise(path):
        across_x = reach if p[0] == q[0] else 0.0
        across_y = reach if p[1] == q[1] else 0.0
        rects.append(
            (
                min(p[0], q[0]) - across_x,
                min(p[1], q[1]) - across_y,
                max(p[0], q[0]) + across_x,
                max(p[1], q[1]) + across_y,
            )
        )
    return rects


def _overlap(a: Rect, b: Rect) -> bool:
    """Whether two rectangles share area (touching edges do not)."""
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


# -- campus: the layout ----------------------------------------------------------------------------

# Six buildings over the square (footprints, m): A [6, 30.9] x [6, 21], where the robot starts; B
# [58, 85.9] x [5.5, 20.5] east of it; C [65.7, 80.7] x [40, 65.8] north of B; D [7.6, 22.6] x
# [40, 64.9] north of A; E [40, 68.3] x [78, 93] across the north; F [41, 62.2] x [47, 62] in the
# middle, reached from E. Every wall lies on a 0.05 m grid, so the file's rounding moves nothing.
CAMPUS_BUILDINGS: tuple[Building, ...] = (
    Building(
        "A",
        origin=(6.0, 6.0),
        vertical=False,
        south=rooms(4.0, 4.0, 4.0, 4.0, 4.0, 4.0),
        north=(*rooms(4.0, 4.0), passage("north"), *rooms(4.0, 4.0, 5.6)),
        south_depth=6.0,
        north_depth=6.0,
    ),
    Building(
        "B",
        origin=(58.0, 5.5),
        vertical=False,
        south=rooms(4.5, 4.5, 4.5, 4.5, 4.5, 4.5),
        north=(*rooms(4.5, 4.5, 4.5), passage("north"), *rooms(5.55, 5.55)),
        south_depth=6.5,
        north_depth=5.5,
    ),
    Building(
        "C",
        origin=(65.7, 40.0),
        vertical=True,
        south=rooms(5.0, 5.0, 5.0, 5.0, 5.0),
        north=rooms(5.0, 5.0, 5.0, 5.0, 5.0),
        south_depth=6.0,
        north_depth=6.0,
    ),
    Building(
        "D",
        origin=(7.6, 40.0),
        vertical=True,
        south=rooms(4.0, 4.0, 4.0, 4.0, 4.0, 4.0),
        north=rooms(4.0, 4.0, 4.0, 4.0, 4.0, 4.0),
        south_depth=5.5,
        north_depth=6.5,
    ),
    Building(
        "E",
        origin=(40.0, 78.0),
        vertical=False,
        south=(*rooms(5.0, 5.0), passage("south"), *rooms(5.0, 5.0, 5.0)),
        north=rooms(5.5, 5.5, 5.5, 5.5, 5.5),
        south_depth=6.0,
        north_depth=6.0,
    ),
    Building(
        "F",
        origin=(41.0, 47.0),
        vertical=False,
        south=rooms(4.0, 4.0, 4.0, 4.2, 4.2),
        north=(*rooms(4.5, 4.5), passage("north"), *rooms(4.5, 4.5)),
        south_depth=6.0,
        north_depth=6.0,
    ),
)
CAMPUS_LINKS: tuple[Link, ...] = (
    Link(("A", "tail"), ("B", "head")),
    Link(("B", "north"), ("C", "head")),
    Link(("A", "north"), ("D", "head")),
    Link(("D", "tail"), ("E", "head"), bends=((15.6, 85.5),)),
    Link(("E", "south"), ("F", "north")),
)
CAMPUS_START = "A"  # the building in whose corridor the robot starts, at its head end, facing along it


def check_layout(
    buildings: Sequence[Building], links: Sequence[Link], start: str
) -> dict[tuple[str, str], tuple[Point, Point]]:
    """Check a campus layout against its rules and return its openings by ``(building, opening)``.

    Raises ValueError for an opening that does not exist or that two links use, a passage that no
    link uses (it would open onto the ground), links that are not a tree over the buildings from
    ``start`` (a ring would enclose the ground inside it), or footprints and links that overlap."""
    openings = {(b.name, name): value for b in buildings for name, value in b.openings().items()}
    used = [end for link in links for end in (link.a, link.b)]
    if len(set(used)) != len(used) or not set(used) <= set(openings):
        raise ValueError(f"campus: the links use the openings {used}; each must exist and be used once")
    unused = [key for key in openings if key not in used and key[1] not in ("head", "tail")]
    if unused:
        raise ValueError(f"campus: the passages {unused} lead nowhere")
    joined = {start}
    for _ in links:  # each pass joins one more building at least, while the links allow
        for link in links:
            if link.a[0] in joined or link.b[0] in joined:
                joined |= {link.a[0], link.b[0]}
    if len(links) != len(buildings) - 1 or joined != {b.name for b in buildings}:
        raise ValueError("campus: the links must form a tree over the buildings")
    footprints = [(b.name, b.footprint()) for b in buildings]
    legs = [(i, rect) for i, link in enumerate(links) for rect in _leg_rects(link, openings)]
    for (first, first_rect), (second, second_rect) in itertools.combinations(footprints, 2):
        if _overlap(first_rect, second_rect):
            raise ValueError(f"campus: buildings {first} and {second} overlap")
    for (i, leg), (name, footprint) in itertools.product(legs, footprints):
        if _overlap(leg, footprint):
            raise ValueError(f"campus: link {i} runs through building {name}")
    for (i, first_leg), (j, second_leg) in itertools.combinations(legs, 2):
        if i != j and _overlap(first_leg, second_leg):
            raise ValueError(f"campus: links {i} and {j} cross")
    return openings


def campus() -> Scenario:
    """The campus (module docstring) as a validated scenario; ValueError if :data:`CAMPUS_BUILDINGS`
    and :data:`CAMPUS_LINKS` break :func:`check_layout`'s rules."""
    openings = check_layout(CAMPUS_BUILDINGS, CAMPUS_LINKS, CAMPUS_START)
    linked = {end for link in CAMPUS_LINKS for end in (link.a, link.b)}
    walls: list[dict[str, Any]] = []
    obstacles: list[dict[str, Any]] = []
    for building in CAMPUS_BUILDINGS:
        open_ends = {end for end in ("head", "tail") if (building.name, end) in linked}
        walls += building_walls(building, open_ends)
        obstacles += building_furniture(building)
    for link in CAMPUS_LINKS:
        walls += link_walls(link, openings)

    first = next(b for b in CAMPUS_BUILDINGS if b.name == CAMPUS_START)
    x, y = first.point(START_OFFSET, (first.levels[2] + first.levels[3]) / 2)
    along_x, along_y = first.direction(1.0, 0.0)
    room_count = sum(1 for b in CAMPUS_BUILDINGS for slot in (*b.south, *b.north) if slot.passage is None)
    width, height = CAMPUS_SIZE
    description = (
        f"Generated campus, {width:g} x {height:g} m: {len(CAMPUS_BUILDINGS)} buildings, {room_count} "
        f"rooms in all either side of {CORRIDOR:g} m corridors, each room behind a {DOOR:g} m door with "
        f"a desk and a chair; the buildings are joined by {len(CAMPUS_LINKS)} enclosed {CORRIDOR:g} m "
        f"corridors in a tree from building {CAMPUS_START}, where the robot starts, and the ground "
        "between them lies outside every wall. Generated by python -m spinoza.sim.worlds campus"
    )
    data = {
        "name": "campus",
        "description": description,
        "size": [width, height],
        "seed": CAMPUS_SEED,
        "robot": {"start": [x, y, math.atan2(along_y, along_x)]},
        "floor": {"texture": "linoleum", "reflectivity": 0.2},
        "walls": walls,
        "obstacles": obstacles,
    }
    return sc.parse_scenario(data, "campus")


# -- writing ---------------------------------------------------------------------------------------


def _rounded(value: Any) -> Any:
    """Decoded JSON with every float rounded to :data:`DIGITS` decimals (and -0.0 written 0.0)."""
    if isinstance(value, float):
        return round(value, DIGITS) + 0.0
    if isinstance(value, list):
        return [_rounded(v) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v) for k, v in value.items()}
    return value


def _named_textures(value: Any) -> Any:
    """Decoded JSON with every texture that is only a name written as the name (section 4's short
    form), and written last in its object, as the hand-made worlds have it (the models list it
    first, from their shared base)."""
    if isinstance(value, list):
        return [_named_textures(v) for v in value]
    if isinstance(value, dict):
        out = {k: _named_textures(v) for k, v in value.items() if k != "texture"}
        if "texture" in value:
            texture = value["texture"]
            named = isinstance(texture, dict) and list(texture) == ["name"]
            out["texture"] = texture["name"] if named else texture
        return out
    return value


def scenario_json(scenario: Scenario) -> str:
    """The scenario as a shipped file's text (module docstring): its non-default fields, one key of
    the top level per line, one item per line of a list of objects, a final newline."""
    data = _rounded(_named_textures(scenario.model_dump(mode="json", exclude_defaults=True)))
    lines = ["{"]
    for i, (key, value) in enumerate(data.items()):
        comma = "," if i < len(data) - 1 else ""
        if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            items = [json.dumps(v) for v in value]
            lines += [f"  {json.dumps(key)}: [", *(f"    {item}," for item in items[:-1]), f"    {items[-1]}"]
            lines.append(f"  ]{comma}")
        else:
            lines.append(f"  {json.dumps(key)}: {json.dumps(value)}{comma}")
    return "\n".join([*lines, "}"]) + "\n"


WORLDS: dict[str, Callable[[], Scenario]] = {"campus": campus, "willow": willow}


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m spinoza.sim.worlds NAME``: print the named world's scenario JSON."""
    parser = argparse.ArgumentParser(
        prog="python -m spinoza.sim.worlds", description="Print a generated world's scenario JSON."
    )
    parser.add_argument("name", choices=sorted(WORLDS), help="the world")
    args = parser.parse_args(argv)
    sys.stdout.write(scenario_json(WORLDS[args.name]()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
