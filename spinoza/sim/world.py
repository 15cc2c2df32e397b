"""The simulated world: a pymunk space with static geometry, movers and the robot (DESIGN 3, "World").

This is the only module that imports pymunk. Everything it hands out is plain data:
:class:`WorldSnapshot` (for the renderer), numpy rasters and ray distances (for metrics and tests).
The world is the truth: the robot's own stages never read it, only its rendered images and odometry.

Units: metres, seconds, radians; world frame x east, y north, headings counter-clockwise from +x.

Decisions written down here:

* The robot is a dynamic, frictionless circle driven by the commanded unicycle velocity (clamped to the
  limits and to bounded accelerations) through velocity joints, so pymunk resolves contacts properly.
* A collision is the start of a contact between the robot and any wall, obstacle or mover; it is
  counted once per contact, separately for static geometry and movers. The robot caused it when its
  own drive (the commanded-and-limited velocity its wheels give it, not the velocity of its body)
  closed in on the other thing faster than :data:`ROBOT_CAUSED_SPEED` and faster than that thing
  closed in on it (walls and obstacles never do). A walker that shoves a standing robot into a wall
  or into another walker gives the robot's body a velocity, but the robot did not move by its own
  motion: those contacts are the walker's.
* Movers are kinematic bodies walking their waypoints at constant speed; ``loop`` closes the path,
  otherwise they walk back and forth. A mover with ``start_after`` or ``pauses`` walks a timetable
  (:func:`_timetable`): it stands at ``path[0]`` until ``start_after``, then repeats rounds of
  walking and standing, each pause taken whole on arriving at its waypoint. A mover without them
  keeps the arc-length rule of before (:func:`_position_on_route`), so its positions are unchanged
  to the last bit.
* Every edit that was applied is logged in :attr:`World.edits` (time, action, obstacle id), whoever
  made it (REST or a scenario event), for the metrics of how the map follows a change.
* Edits (add, move, delete an obstacle) are refused with :class:`EditError` when the obstacle would be
  outside the world or overlap the robot, or when the obstacle limit is reached; an unknown id raises
  :class:`UnknownObstacleError`. Callers apply edits between steps (the server's runner owns the order).
* The ground-truth raster marks a cell blocked when an obstacle shares area with it (touching an edge
  within 1e-9 m does not count).
* A table (:class:`~spinoza.sim.scenario.TableSpec`) is one obstacle with one id, but five solids
  for the renderer and the sensors (:func:`table_solids`): four legs from the floor to the top's
  underside, square and flush with the top's corners (no inset), and the top, a slab from
  ``height - top_thickness`` to ``height`` (:attr:`Solid.base` > 0). The robot's body is taller
  than a table (its cameras are 0.80 m up), so it cannot drive under one: the physics holds the
  top's whole footprint as one box, and so do the truth raster (the legs lie within the top, so the
  five solids cover the footprint exactly), :meth:`World.clearance`, the placement checks, and
  :meth:`World.ray_distances`, the ideal reference sensor, which reports the footprint's edge as
  the truth a perfect planar sensor should map (the top is an obstacle to this robot at any height).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pymunk

from spinoza import geometry
from spinoza.geometry import Pose2
from spinoza.sim.scenario import (
    MAX_OBSTACLES,
    CeilingSpec,
    CircleSpec,
    FloorSpec,
    MoverSpec,
    ObstacleSpec,
    Scenario,
    TableSpec,
    TextureSpec,
    moved_obstacle,
    obstacle_center,
    obstacle_polygon,
    overlaps_disc,
)

MAX_ANGULAR_SPEED = 1.5  # rad/s, DESIGN 3
MAX_LINEAR_ACCELERATION = 1.0  # m/s^2
MAX_ANGULAR_ACCELERATION = 4.0  # rad/s^2
PHYSICS_SUBSTEPS = 2
DT_DEFAULT = 0.05  # s: the 20 Hz physics and control period (DESIGN 3)
ROBOT_MASS = 20.0  # kg
DRIVE_MAX_FORCE = 2000.0  # N (and N m for turning): the drive's strength against contacts
ROBOT_CAUSED_SPEED = 0.05  # m/s towards a mover at contact: above it the robot caused the collision
EDGE_TOLERANCE = 1e-9  # m: shapes that only touch a cell's edge do not block it

_ROBOT_CATEGORY = 0b01
_WORLD_CATEGORY = 0b10
_COLLISION_ROBOT, _COLLISION_STATIC, _COLLISION_MOVER = 1, 2, 3


_WORLD_TOKENS = itertools.count(1)


class EditError(ValueError):
    """An obstacle edit was refused; nothing changed."""


class UnknownObstacleError(KeyError):
    """No obstacle has this id."""

    def __str__(self) -> str:
        return f"no obstacle with id {self.args[0]}"


@dataclass(frozen=True)
class Solid:
    """One extruded body as the renderer sees it.

    ``outline`` (float64[N, 2], m, counter-clockwise) for polygons, or ``center`` and ``radius`` for
    circles. ``kind`` is ``"wall"``, ``"obstacle"`` or ``"mover"``; ``key`` is the obstacle id, the wall
    index or the mover index. The body fills heights ``base`` to ``height`` (m above the floor).
    """

    kind: str
    key: int
    height: float
    texture: TextureSpec
    outline: np.ndarray | None = None
    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0
    base: float = 0.0


@dataclass(frozen=True)
class WorldSnapshot:
    """What the renderer needs at one instant: the solids, floor, ceiling, and the robot's true pose.

    ``static_version`` changes whenever walls or obstacles change; with ``world_token`` (unique per
    :class:`World` in this process) consumers may cache derived data by it.
    """

    time: float
    size: tuple[float, float]
    static_solids: tuple[Solid, ...]
    movers: tuple[Solid, ...]
    floor: FloorSpec
    ceiling: CeilingSpec
    T_world_robot: Pose2
    static_version: int
    world_token: int = 0


EditAction = Literal["add", "move", "remove"]


@dataclass(frozen=True)
class ObstacleEdit:
    """One applied edit: at ``time`` (s, the world's clock), ``action`` on the obstacle ``obstacle_id``
    (for an add, the new id)."""

    time: float
    action: EditAction
    obstacle_id: int


@dataclass(frozen=True)
class Timetable:
    """A scheduled mover's round (:func:`_timetable`): knot times (float64[M], s from the start of a
    round, non-decreasing) and positions (float64[M, 2], m), linear between knots; a round lasts
    ``period`` s (0: the mover stands at its first knot)."""

    times: np.ndarray
    points: np.ndarray
    period: float

    def position(self, t: float) -> tuple[float, float]:
        """Where the mover is ``t`` s into its rounds (t >= 0)."""
        if self.period <= 0:
            return float(self.points[0, 0]), float(self.points[0, 1])
        tau = t % self.period
        return float(np.interp(tau, self.times, self.points[:, 0])), float(
            np.interp(tau, self.times, self.points[:, 1])
        )


@dataclass
class _Mover:
    spec: MoverSpec
    body: pymunk.Body
    waypoints: np.ndarray  # float64[K, 2]: the closed or back-and-forth route, m
    cumulative: np.ndarray  # float64[K]: arc length at each waypoint, m
    shapes: list[pymunk.Shape] = field(default_factory=list)
    timetable: Timetable | None = None  # movers that stand still at times (start_after, pauses)

    def position(self, t: float) -> tuple[float, float]:
        """The mover's position at world time ``t`` (s)."""
        if self.timetable is None:
            return _position_on_route(self.waypoints, self.cumulative, self.spec.speed * t)
        if t < self.spec.start_after:
            return float(self.waypoints[0, 0]), float(self.waypoints[0, 1])
        return self.timetable.position(t - self.spec.start_after)


def _route_indices(spec: MoverSpec) -> list[int]:
    """The index into ``spec.path`` of each vertex of :func:`_route`'s route."""
    n = len(spec.path)
    if n == 1:
        return [0]
    return [*range(n), 0] if spec.loop else [*range(n), *range(n - 2, -1, -1)]


def _route(spec: MoverSpec) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(spec.path, dtype=float)
    if len(points) > 1:
        points = np.vstack([points, points[:1]]) if spec.loop else np.vstack([points, points[-2::-1]])
    steps = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
    return points, np.concatenate([[0.0], np.cumsum(steps)])


def _timetable(spec: MoverSpec, waypoints: np.ndarray, cumulative: np.ndarray) -> Timetable:
    """One round of a scheduled mover: leave route vertex 0 at t = 0, walk each leg at ``speed``, and
    stand the waypoint's pause on arriving at each later vertex (the last one is ``path[0]`` again,
    whose pause ends the round). A mover of speed 0 or a route of no length stands at ``path[0]``."""
    pause = {p.at: p.duration for p in spec.pauses}
    if spec.speed <= 0 or len(waypoints) == 1 or float(cumulative[-1]) <= 0:
        return Timetable(np.zeros(1), waypoints[:1].copy(), 0.0)
    times, points = [0.0], [waypoints[0]]
    t = 0.0
    for j, index in enumerate(_route_indices(spec)[1:], start=1):
        t += float(cumulative[j] - cumulative[j - 1]) / spec.speed
        times.append(t)
        points.append(waypoints[j])
        if index in pause:
            t += pause[index]
            times.append(t)
            points.append(waypoints[j])
    return Timetable(np.asarray(times), np.asarray(points), t)


def _position_on_route(waypoints: np.ndarray, cumulative: np.ndarray, s: float) -> tuple[float, float]:
    total = float(cumulative[-1])
    if total <= 0:
        return float(waypoints[0, 0]), float(waypoints[0, 1])
    s = s % total
    i = int(np.searchsorted(cumulative, s, side="right")) - 1
    i = min(max(i, 0), len(cumulative) - 2)
    span = cumulative[i + 1] - cumulative[i]
    f = 0.0 if span <= 0 else (s - cumulative[i]) / span
    p = waypoints[i] + f * (waypoints[i + 1] - waypoints[i])
    return float(p[0]), float(p[1])


def _convex_pieces(outline: np.ndarray) -> list[np.ndarray]:
    return [outline] if geometry.is_convex(outline) else geometry.triangulate(outline)


class World:
    """The pymunk world of one scenario. Deterministic: same scenario and commands, same trajectory."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.size = scenario.size
        self.time = 0.0
        self.collisions_static = 0
        self.collisions_movers = 0
        self.collisions_caused_by_robot = 0  # contacts the robot's own drive closed in on
        self.static_version = 0
        self.world_token = next(_WORLD_TOKENS)
        self._solids_cache: tuple[int, tuple[Solid, ...]] | None = None
        self._space = pymunk.Space()
        self._space.gravity = (0.0, 0.0)
        self._space.collision_slop = 0.0005  # m: pymunk's default (0.1) assumes pixel units
        self._space.on_collision(_COLLISION_ROBOT, _COLLISION_STATIC, begin=self._count_static)
        self._space.on_collision(_COLLISION_ROBOT, _COLLISION_MOVER, begin=self._count_mover)
        self._world_filter = pymunk.ShapeFilter(mask=_WORLD_CATEGORY)

        self._wall_solids: list[Solid] = []
        for index, wall in enumerate(scenario.walls):
            for rect in geometry.wall_rectangles(wall.points, wall.thickness):
                self._add_static_shapes([rect], None)
                self._wall_solids.append(Solid("wall", index, wall.height, wall.texture, outline=rect))

        self._obstacles: dict[int, ObstacleSpec] = {}
        self._obstacle_shapes: dict[int, list[pymunk.Shape]] = {}
        self._next_id = 1
        # the id of each of the scenario's obstacles, in the file's order (its events address them so)
        self.scenario_obstacle_ids = tuple(self._insert_obstacle(spec) for spec in scenario.obstacles)
        self.edits: list[ObstacleEdit] = []

        self._movers: list[_Mover] = []
        for mover in scenario.movers:
            self._add_mover(mover)

        x, y, theta = scenario.robot.start
        radius = scenario.robot.radius
        self._robot = pymunk.Body(ROBOT_MASS, pymunk.moment_for_circle(ROBOT_MASS, 0, radius))
        self._robot.position = (x, y)
        self._robot.angle = theta
        robot_shape = pymunk.Circle(self._robot, radius)
        robot_shape.friction = 0.0
        robot_shape.elasticity = 0.0
        robot_shape.collision_type = _COLLISION_ROBOT
        robot_shape.filter = pymunk.ShapeFilter(categories=_ROBOT_CATEGORY)
        # Drive through a kinematic control body and velocity-only joints (max_bias 0): the solver then
        # weighs the command against contacts, so a robot pushed into a wall stops instead of sinking in.
        self._control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        self._control.position = (x, y)
        pivot = pymunk.PivotJoint(self._control, self._robot, (0, 0), (0, 0))
        gear = pymunk.GearJoint(self._control, self._robot, 0.0, 1.0)
        for joint in (pivot, gear):
            joint.max_bias = 0.0
            joint.max_force = DRIVE_MAX_FORCE
        self._space.add(self._robot, robot_shape, self._control, pivot, gear)
        self.robot_radius = radius
        self.max_speed = scenario.robot.max_speed
        self._v = 0.0
        self._w = 0.0

    # -- collisions -------------------------------------------------------------------------------
    def _count_static(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.collisions_static += 1
        if self._drive_closing(self._contact_normal(arbiter)) > ROBOT_CAUSED_SPEED:
            self.collisions_caused_by_robot += 1

    def _count_mover(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.collisions_movers += 1
        robot_body = self._robot
        mover_body = next(b for b in arbiter.bodies if b is not robot_body)
        normal = self._contact_normal(arbiter)
        robot_closing = self._drive_closing(normal)
        mover_closing = -mover_body.velocity.dot(normal)
        if robot_closing > ROBOT_CAUSED_SPEED and robot_closing > mover_closing:
            self.collisions_caused_by_robot += 1

    def _contact_normal(self, arbiter: pymunk.Arbiter) -> pymunk.Vec2d:
        """The unit vector from the robot's centre towards a contact's first point."""
        centre = self._robot.position
        points = arbiter.contact_point_set.points
        if points:
            towards = points[0].point_a - centre
            if towards.length < 1e-9:
                towards = points[0].point_b - centre
        else:  # (pymunk gives a begun contact its points; the other body's centre is the fallback)
            other = next(b for b in arbiter.bodies if b is not self._robot)
            towards = other.position - centre
        return towards / towards.length if towards.length > 0 else pymunk.Vec2d(0.0, 0.0)

    def _drive_closing(self, normal: pymunk.Vec2d) -> float:
        """m/s: how fast the robot's own drive closes in along ``normal`` (:meth:`_contact_normal`):
        the control body's velocity, which the wheels give; a shove by a walker moves the body, not
        the drive."""
        return float(self._control.velocity.dot(normal))

    def contact_bearings(self) -> list[float]:
        """The robot's bump ring: the directions (rad, world frame, from the robot's centre) of every
        contact it has now, with anything."""
        out: list[float] = []
        robot = self._robot

        def visit(arbiter: pymunk.Arbiter) -> None:
            for point in arbiter.contact_point_set.points:
                d = point.point_a - robot.position
                if d.length < 1e-9:
                    d = point.point_b - robot.position
                out.append(math.atan2(d.y, d.x))

        robot.each_arbiter(visit)
        return out

    @property
    def collisions(self) -> int:
        """Contacts begun between the robot and anything (static geometry or movers)."""
        return self.collisions_static + self.collisions_movers

    # -- building ----------------------------------------------------------------------------------
    def _configure(self, shape: pymunk.Shape, collision_type: int) -> pymunk.Shape:
        shape.friction = 0.0
        shape.elasticity = 0.0
        shape.collision_type = collision_type
        shape.filter = pymunk.ShapeFilter(categories=_WORLD_CATEGORY)
        return shape

    def _add_static_shapes(
        self, polygons: Sequence[np.ndarray], circle: tuple[tuple[float, float], float] | None
    ) -> list[pymunk.Shape]:
        body = self._space.static_body
        shapes: list[pymunk.Shape] = []
        for polygon in polygons:
            for piece in _convex_pieces(polygon):
                shapes.append(
                    self._configure(pymunk.Poly(body, [tuple(p) for p in piece]), _COLLISION_STATIC)
                )
        if circle is not None:
            shapes.append(self._configure(pymunk.Circle(body, circle[1], circle[0]), _COLLISION_STATIC))
        self._space.add(*shapes)
        return shapes

    def _insert_obstacle(self, spec: ObstacleSpec) -> int:
        obstacle_id = self._next_id
        self._next_id += 1
        self._place(obstacle_id, spec)
        return obstacle_id

    def _place(self, obstacle_id: int, spec: ObstacleSpec) -> None:
        if isinstance(spec, CircleSpec):
            shapes = self._add_static_shapes([], (spec.center, spec.radius))
        else:
            shapes = self._add_static_shapes([obstacle_polygon(spec)], None)
        self._obstacles[obstacle_id] = spec
        self._obstacle_shapes[obstacle_id] = shapes
        self.static_version += 1

    def _remove(self, obstacle_id: int) -> ObstacleSpec:
        spec = self._obstacles.pop(obstacle_id)
        self._space.remove(*self._obstacle_shapes.pop(obstacle_id))
        self.static_version += 1
        return spec

    def _add_mover(self, spec: MoverSpec) -> None:
        waypoints, cumulative = _route(spec)
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = tuple(waypoints[0])
        shape = spec.shape
        if shape.type == "circle":
            shapes: list[pymunk.Shape] = [pymunk.Circle(body, shape.radius)]
        else:
            hx, hy = shape.size[0] / 2, shape.size[1] / 2
            shapes = [pymunk.Poly(body, [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])]
        for s in shapes:
            self._configure(s, _COLLISION_MOVER)
        self._space.add(body, *shapes)
        timetable = _timetable(spec, waypoints, cumulative) if spec.scheduled else None
        self._movers.append(_Mover(spec, body, waypoints, cumulative, shapes, timetable))

    # -- edits -------------------------------------------------------------------------------------
    def obstacles(self) -> dict[int, ObstacleSpec]:
        """The current obstacles by id (a copy)."""
        return dict(self._obstacles)

    def _check_placement(self, spec: ObstacleSpec) -> None:
        cx, cy = obstacle_center(spec)
        width, height = self.size
        if not (0 <= cx <= width and 0 <= cy <= height):
            raise EditError(f"center: ({cx:g}, {cy:g}) is outside the world [0, {width:g}] x [0, {height:g}]")
        pose = self.robot_pose()
        if overlaps_disc(spec, (pose.x, pose.y), self.robot_radius):
            raise EditError(f"the obstacle would overlap the robot at ({pose.x:.2f}, {pose.y:.2f})")

    def add_obstacle(self, spec: ObstacleSpec) -> int:
        """Add a validated obstacle; returns its new id. :class:`EditError` if refused."""
        if len(self._obstacles) >= MAX_OBSTACLES:
            raise EditError(f"the world already has the maximum of {MAX_OBSTACLES} obstacles")
        self._check_placement(spec)
        obstacle_id = self._insert_obstacle(spec)
        self.edits.append(ObstacleEdit(self.time, "add", obstacle_id))
        return obstacle_id

    def move_obstacle(
        self, obstacle_id: int, center: tuple[float, float], angle: float | None = None
    ) -> ObstacleSpec:
        """Move (and for boxes and tables, turn to ``angle``; polygons, turn by it) an obstacle, whole;
        returns its new spec."""
        if obstacle_id not in self._obstacles:
            raise UnknownObstacleError(obstacle_id)
        if not all(math.isfinite(v) for v in (*center, 0.0 if angle is None else angle)):
            raise EditError("center and angle must be finite numbers")
        moved = moved_obstacle(self._obstacles[obstacle_id], center, angle)
        self._check_placement(moved)
        self._remove(obstacle_id)
        self._place(obstacle_id, moved)
        self.edits.append(ObstacleEdit(self.time, "move", obstacle_id))
        return moved

    def delete_obstacle(self, obstacle_id: int) -> ObstacleSpec:
        """Remove an obstacle; returns what was removed."""
        if obstacle_id not in self._obstacles:
            raise UnknownObstacleError(obstacle_id)
        removed = self._remove(obstacle_id)
        self.edits.append(ObstacleEdit(self.time, "remove", obstacle_id))
        return removed

    def jolt_robot(self, forward: float, left: float, turn: float) -> None:
        """Move the robot's true pose by (``forward`` m, ``left`` m, ``turn`` rad) in its own frame at
        once, as a knock or a carry would (a scenario's jolt event); its drive goes on as it was.
        EditError, and nothing moves, when it would land outside the world or on a wall, an obstacle
        or a walker."""
        new = self.robot_pose().compose(Pose2(forward, left, turn))
        width, height = self.size
        radius = self.robot_radius
        if not (radius <= new.x <= width - radius and radius <= new.y <= height - radius):
            raise EditError(f"the jolt would put the robot at ({new.x:.2f}, {new.y:.2f}), outside the world")
        point = (new.x, new.y)
        if self.clearance(point) <= radius or self.mover_clearance(point) <= radius:
            raise EditError(f"the jolt would put the robot on something at ({new.x:.2f}, {new.y:.2f})")
        self._robot.position = self._control.position = point
        self._robot.angle = new.theta
        self._control.angle += turn  # the drive's joints hold velocities only: its angle is kept in step
        self._space.reindex_shapes_for_body(self._robot)

    # -- stepping ----------------------------------------------------------------------------------
    def robot_pose(self) -> Pose2:
        """The robot's true pose (truth: metrics and tests only)."""
        p = self._robot.position
        return Pose2(float(p.x), float(p.y), float(self._robot.angle))

    def robot_velocity(self) -> tuple[float, float]:
        """The robot's commanded-and-limited (v m/s, w rad/s) of the last step."""
        return self._v, self._w

    def step(self, v: float, w: float, dt: float) -> None:
        """Advance the world by ``dt`` seconds with the robot driven by the unicycle command (v, w)."""
        if not (math.isfinite(v) and math.isfinite(w)) or dt <= 0:
            raise ValueError("v and w must be finite and dt positive")
        v = min(max(v, -self.max_speed), self.max_speed)
        w = min(max(w, -MAX_ANGULAR_SPEED), MAX_ANGULAR_SPEED)
        self._v += min(max(v - self._v, -MAX_LINEAR_ACCELERATION * dt), MAX_LINEAR_ACCELERATION * dt)
        self._w += min(max(w - self._w, -MAX_ANGULAR_ACCELERATION * dt), MAX_ANGULAR_ACCELERATION * dt)
        h = dt / PHYSICS_SUBSTEPS
        for _ in range(PHYSICS_SUBSTEPS):
            theta = self._robot.angle
            self._control.velocity = (self._v * math.cos(theta), self._v * math.sin(theta))
            self._control.angular_velocity = self._w
            t_next = self.time + h
            for mover in self._movers:
                x, y = mover.position(t_next)
                p = mover.body.position
                mover.body.velocity = ((x - p.x) / h, (y - p.y) / h)
            self._space.step(h)
            self.time = t_next

    # -- queries -----------------------------------------------------------------------------------
    def ray_distances(self, origin: tuple[float, float], angles: np.ndarray, max_range: float) -> np.ndarray:
        """Distance (m) from ``origin`` along each world-frame heading to the first wall, obstacle or
        mover, ignoring the robot; ``inf`` where nothing lies within ``max_range``. float64[len(angles)].

        The truth reference: it sees every obstacle's footprint at every height (a table's whole top,
        not the legs a laser's plane would cross), as the physics holds it."""
        out = np.full(len(angles), np.inf)
        ox, oy = origin
        for i, a in enumerate(np.asarray(angles, dtype=float)):
            end = (ox + max_range * math.cos(a), oy + max_range * math.sin(a))
            hit = self._space.segment_query_first((ox, oy), end, 0.0, self._world_filter)
            if hit is not None:
                out[i] = hit.alpha * max_range
        return out

    def clearance(self, point: tuple[float, float], max_distance: float = 10.0) -> float:
        """Distance (m) from a point to the nearest wall, obstacle or mover (``inf`` beyond max_distance)."""
        hit = self._space.point_query_nearest(point, max_distance, self._world_filter)
        return math.inf if hit is None else float(hit.distance)

    def mover_clearance(self, point: tuple[float, float]) -> float:
        """Distance (m) from a point to the nearest mover's outline (``inf`` without movers)."""
        best = math.inf
        for solid in self.mover_solids():
            if solid.outline is None:
                best = min(
                    best, math.hypot(point[0] - solid.center[0], point[1] - solid.center[1]) - solid.radius
                )
            else:
                inside = geometry.point_in_polygon(point, solid.outline)
                best = min(best, 0.0 if inside else geometry.distance_to_segments(point, solid.outline))
        return best

    def solids(self) -> list[Solid]:
        """Walls and obstacles as plain solids (movers excluded); a table gives five
        (:func:`table_solids`)."""
        solids = list(self._wall_solids)
        for obstacle_id, spec in self._obstacles.items():
            if isinstance(spec, TableSpec):
                solids.extend(table_solids(obstacle_id, spec))
            elif isinstance(spec, CircleSpec):
                solids.append(
                    Solid(
                        "obstacle",
                        obstacle_id,
                        spec.height,
                        spec.texture,
                        center=spec.center,
                        radius=spec.radius,
                    )
                )
            else:
                solids.append(
                    Solid("obstacle", obstacle_id, spec.height, spec.texture, outline=obstacle_polygon(spec))
                )
        return solids

    def mover_solids(self) -> list[Solid]:
        """Movers at their current positions."""
        solids = []
        for index, mover in enumerate(self._movers):
            p = mover.body.position
            shape = mover.spec.shape
            if shape.type == "circle":
                solids.append(
                    Solid("mover", index, shape.height, shape.texture, center=(p.x, p.y), radius=shape.radius)
                )
            else:
                outline = geometry.box_corners((p.x, p.y), shape.size, 0.0)
                solids.append(Solid("mover", index, shape.height, shape.texture, outline=outline))
        return solids

    def snapshot(self) -> WorldSnapshot:
        """The plain-data state the renderer consumes."""
        return WorldSnapshot(
            time=self.time,
            size=self.size,
            static_solids=self._static_solids(),
            movers=tuple(self.mover_solids()),
            floor=self.scenario.floor,
            ceiling=self.scenario.ceiling,
            T_world_robot=self.robot_pose(),
            static_version=self.static_version,
            world_token=self.world_token,
        )

    def _static_solids(self) -> tuple[Solid, ...]:
        if self._solids_cache is None or self._solids_cache[0] != self.static_version:
            self._solids_cache = (self.static_version, tuple(self.solids()))
        return self._solids_cache[1]

    def raster(self, resolution: float, include_movers: bool = False) -> np.ndarray:
        """Ground truth occupancy: bool[rows, cols], row 0 at y = 0, cell (r, c) covering
        [c*res, (c+1)*res] x [r*res, (r+1)*res]; True where an obstacle shares area with the cell."""
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError("resolution must be a positive number of metres")
        solids = self.solids() + (self.mover_solids() if include_movers else [])
        return rasterize(solids, self.size, resolution)


def table_solids(obstacle_id: int, spec: TableSpec) -> list[Solid]:
    """A table's solids, all of kind ``"obstacle"`` and key ``obstacle_id``, with its texture: its four
    legs (square outlines of side ``leg_size`` in the top's corners, their outer faces flush with the
    top's edges, from the floor to ``height - top_thickness``), then its top (the footprint's outline,
    from ``height - top_thickness`` to ``height``)."""
    width, depth = spec.size
    underside = spec.height - spec.top_thickness
    c, s = math.cos(spec.angle), math.sin(spec.angle)
    dx, dy = (width - spec.leg_size) / 2, (depth - spec.leg_size) / 2
    solids = []
    for u, v in ((-dx, -dy), (dx, -dy), (dx, dy), (-dx, dy)):
        centre = (spec.center[0] + c * u - s * v, spec.center[1] + s * u + c * v)
        outline = geometry.box_corners(centre, (spec.leg_size, spec.leg_size), spec.angle)
        solids.append(Solid("obstacle", obstacle_id, underside, spec.texture, outline=outline))
    top = obstacle_polygon(spec)
    solids.append(Solid("obstacle", obstacle_id, spec.height, spec.texture, outline=top, base=underside))
    return solids


def rasterize(solids: Sequence[Solid], size: tuple[float, float], resolution: float) -> np.ndarray:
    """Cells sharing area with any solid: bool[ceil(H/res), ceil(W/res)], row 0 at y = 0."""
    rows = math.ceil(size[1] / resolution - 1e-9)
    cols = math.ceil(size[0] / resolution - 1e-9)
    blocked = np.zeros((rows, cols), dtype=bool)
    eps = EDGE_TOLERANCE
    half = resolution / 2
    for solid in solids:
        if solid.outline is None:
            cx, cy = solid.center
            lo = np.array([cx - solid.radius, cy - solid.radius])
            hi = np.array([cx + solid.radius, cy + solid.radius])
            pieces: list[np.ndarray] = []
        else:
            lo, hi = solid.outline.min(axis=0), solid.outline.max(axis=0)
            if _axis_aligned_rectangle(solid.outline):
                # cells strictly overlapping [lo, hi]: index arithmetic instead of a separating-axis test
                c0 = max(math.floor((lo[0] + eps) / resolution), 0)
                c1 = min(math.ceil((hi[0] - eps) / resolution), cols)
                r0 = max(math.floor((lo[1] + eps) / resolution), 0)
                r1 = min(math.ceil((hi[1] - eps) / resolution), rows)
                if c0 < c1 and r0 < r1:
                    blocked[r0:r1, c0:c1] = True
                continue
            pieces = _convex_pieces(solid.outline)
        c0 = max(math.floor(lo[0] / resolution), 0)
        c1 = min(math.ceil(hi[0] / resolution), cols)
        r0 = max(math.floor(lo[1] / resolution), 0)
        r1 = min(math.ceil(hi[1] / resolution), rows)
        if c0 >= c1 or r0 >= r1:
            continue
        xs = (np.arange(c0, c1) + 0.5) * resolution
        ys = (np.arange(r0, r1) + 0.5) * resolution
        X, Y = np.meshgrid(xs, ys)
        if solid.outline is None:
            dx = np.maximum(np.abs(X - solid.center[0]) - half, 0.0)
            dy = np.maximum(np.abs(Y - solid.center[1]) - half, 0.0)
            hit = dx * dx + dy * dy < (solid.radius - eps) ** 2
        else:
            hit = np.zeros(X.shape, dtype=bool)
            for piece in pieces:
                hit |= _convex_overlaps_cells(piece, X, Y, half, eps)
        blocked[r0:r1, c0:c1] |= hit
    return blocked


def _axis_aligned_rectangle(outline: np.ndarray) -> bool:
    if len(outline) != 4:
        return False
    d = np.roll(outline, -1, axis=0) - outline
    return bool(np.all((np.abs(d[:, 0]) < 1e-12) | (np.abs(d[:, 1]) < 1e-12)))


def _convex_overlaps_cells(
    piece: np.ndarray, X: np.ndarray, Y: np.ndarray, half: float, eps: float
) -> np.ndarray:
    """Separating-axis test of a convex polygon against square cells centred at (X, Y)."""
    lo, hi = piece.min(axis=0), piece.max(axis=0)
    overlap = (
        (X - half < hi[0] - eps)
        & (X + half > lo[0] + eps)
        & (Y - half < hi[1] - eps)
        & (Y + half > lo[1] + eps)
    )
    edges = np.roll(piece, -1, axis=0) - piece
    for ex, ey in edges:
        norm = math.hypot(ex, ey)
        if norm < 1e-15:
            continue
        nx, ny = -ey / norm, ex / norm
        projection = piece @ np.array([nx, ny])
        center = X * nx + Y * ny
        reach = half * (abs(nx) + abs(ny))
        overlap &= (center - reach < projection.max() - eps) & (center + reach > projection.min() + eps)
    return overlap
