"""Metrics against the truth (DESIGN 6). The simulation knows the truth; the robot never reads these.

Stereo: ``density`` (valid / pixels considered), ``bad_pixel_rate`` (|d - d_true| > 1 among valid
pixels with a known truth), and the planar map's range error.

How the map follows a changing world (issue 12; :class:`MapChange`, ``map_changes`` in the summary):
whenever the walls and obstacles change (a scenario event or a REST edit; walkers are not static
truth), the *changed place* is the cells whose true class changed (the truth raster before against
after). Each of its cells counts the agent's frames in which it was *in view* (:func:`cells_in_view`)
until the agent's map first classes it right by DESIGN 6's rule for map accuracy (called clear and
truly free, or called blocked with a truly blocked cell within :data:`BLOCKED_TOLERANCE`; unknown is
never right). The change is ``matched`` once every cell that came into view has been right, and its
``frames_in_view`` is then the most frames any of its cells took; before that,
``most_frames_matched`` is the most any cell right so far took and ``most_frames_unmatched`` the
most frames a cell not right yet has been in view (a cell seen for two frames and not again is not
late; one seen for ten and still wrong is). Counting per cell, not per place,
keeps a glimpse of one corner from counting for the whole place; cells no view can reach (the inside
of a dropped box, a side the robot never faced) are not waited for, and are counted apart.

Thin obstacles (``thin_obstacles``, ``thin_obstacles_blocked`` and ``thin_obstacles_blocked_count``
in the summary; :func:`thin_obstacles`): of the static obstacles' solids (each solid apart: a table's
four legs are four) those narrower than :data:`THIN_WIDTH` across (a circle of diameter under 0.1 m;
a polygon whose convex hull's least width is under 0.1 m), the share that the final map holds: a
solid counts when any cell its footprint shares area with, or any of the 8 cells around one of
those, is called blocked. None (and the count None) when the world has no thin solid. A thin solid
the robot never came near counts as not blocked: the share measures what the map ends up holding,
so compare it between sensors on the same worlds and seeds.

Faces by kind (``table_top_faces_blocked``, ``blank_faces_blocked``, ``textured_faces_blocked``;
:func:`faces_blocked`): of the cells the static walls and obstacles cover that touch reachable free
space (the faces the robot could drive into), the share the final map holds blocked (the cell or one
of its 8 neighbours), for raised solids (a table's top), for surfaces with the ``blank`` texture, and
for all the others apart; None for a kind the world has none of. Each sensor's weak spot shows
there: the laser's plane passes under a table's top, stereo sees nothing on a blank face, the
sonar's sound glances off a face met obliquely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import cv2
import numpy as np

from spinoza import trajectories
from spinoza.geometry import Pose2, wrap_angles
from spinoza.mapping import grid
from spinoza.perception.stereo import RigGeometry
from spinoza.sim.world import Solid, World, rasterize
from spinoza.simulation import sensor_name

if TYPE_CHECKING:
    from spinoza.simulation import Simulation

BAD_PIXEL_THRESHOLD = 1.0  # px, the Middlebury convention


@dataclass(frozen=True)
class StereoAccuracy:
    """Density and bad-pixel rate of a disparity image against the truth over a mask of pixels.

    pixels: pixels considered (mask and known truth); valid: of those, with a disparity;
    bad: valid pixels with |d - d_true| > 1 px; mean_abs_error (px) over valid pixels.
    """

    pixels: int
    valid: int
    bad: int
    mean_abs_error: float

    @property
    def density(self) -> float:
        return self.valid / self.pixels if self.pixels else 0.0

    @property
    def bad_pixel_rate(self) -> float:
        return self.bad / self.valid if self.valid else 0.0

    def as_dict(self) -> dict[str, float | int]:
        return {
            "pixels": self.pixels,
            "valid": self.valid,
            "density": round(self.density, 4),
            "bad_pixel_rate": round(self.bad_pixel_rate, 4),
            "mean_abs_error": round(self.mean_abs_error, 4),
        }

    def __add__(self, other: StereoAccuracy) -> StereoAccuracy:
        total = self.valid + other.valid
        mean = (
            (self.mean_abs_error * self.valid + other.mean_abs_error * other.valid) / total if total else 0.0
        )
        return StereoAccuracy(self.pixels + other.pixels, total, self.bad + other.bad, mean)


def stereo_accuracy(
    disparity: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None
) -> StereoAccuracy:
    """Compare float[H, W] disparities (NaN invalid) with the truth (NaN or <= 0 unknown) over ``mask``."""
    if disparity.shape != truth.shape or (mask is not None and mask.shape != truth.shape):
        raise ValueError(f"shapes differ: disparity {disparity.shape}, truth {truth.shape}")
    known = np.isfinite(truth) & (truth > 0)
    if mask is not None:
        known &= mask
    valid = known & np.isfinite(disparity)
    error = np.abs(disparity[valid] - truth[valid])
    return StereoAccuracy(
        pixels=int(known.sum()),
        valid=int(valid.sum()),
        bad=int((error > BAD_PIXEL_THRESHOLD).sum()),
        mean_abs_error=float(error.mean()) if error.size else 0.0,
    )


def free_poses(world: World, count: int, rng: np.random.Generator, clearance: float = 0.5) -> list[Pose2]:
    """Random poses at least ``clearance`` m from any wall or obstacle, inside the world."""
    poses: list[Pose2] = []
    width, height = world.size
    for _ in range(2000 * count):
        x, y = rng.uniform(clearance, width - clearance), rng.uniform(clearance, height - clearance)
        if world.clearance((x, y), clearance) >= clearance:
            poses.append(Pose2(float(x), float(y), float(rng.uniform(-np.pi, np.pi))))
            if len(poses) == count:
                break
    return poses


def obstacle_pixels(
    depth: np.ndarray, geometry: RigGeometry, margin: float = 0.05, top: float = 1.8
) -> np.ndarray:
    """bool[H, W]: pixels whose true 3-D point (from the true depth float[H, W], m) lies on an obstacle
    between the floor (plus ``margin``) and ``top`` m: what the planar map is for (the floor and the
    ceiling are rejected on purpose)."""
    y = (np.arange(depth.shape[0])[:, None] - geometry.cy) / geometry.fy
    # a point at depth Z along a camera tilted down by `tilt`: height = h_c - Z (y cos t + sin t)
    height_above_floor = geometry.camera_height - depth * (y * np.cos(geometry.tilt) + np.sin(geometry.tilt))
    return np.isfinite(depth) & (height_above_floor > margin) & (height_above_floor < top)


@dataclass(frozen=True)
class MapScore:
    """The map against the truth (DESIGN 6), in cells of the grid.

    explored_fraction: of the truly free cells the robot could reach from its start (cells its
    footprint can cover), the fraction the map classifies as known; map_accuracy: of the known
    cells, the fraction right (clear: truly free; blocked: a truly blocked cell within 0.10 m);
    false_free_cells (called clear, truly blocked) and false_obstacle_cells (called blocked, no
    truly blocked cell within 0.10 m).
    """

    explored_fraction: float
    map_accuracy: float
    false_free_cells: int
    false_obstacle_cells: int
    known_cells: int
    reachable_free_cells: int

    def as_dict(self) -> dict[str, float | int]:
        return {
            "explored_fraction": round(self.explored_fraction, 4),
            "map_accuracy": round(self.map_accuracy, 4),
            "false_free_cells": self.false_free_cells,
            "false_obstacle_cells": self.false_obstacle_cells,
            "known_cells": self.known_cells,
            "reachable_free_cells": self.reachable_free_cells,
        }


BLOCKED_TOLERANCE = 0.10  # m: stereo cannot place a surface closer than that


def _disc(radius_cells: float) -> np.ndarray:
    r = int(np.floor(radius_cells + 1e-9))
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    return (np.hypot(yy, xx) <= radius_cells + 1e-9).astype(np.uint8)


def raster_cell(point: tuple[float, ...], resolution: float) -> tuple[int, int]:
    """The (row, col) of the truth raster's cell (cell (0, 0) at the world's origin, ``resolution``
    m a side) that holds ``point`` ((x, y, ...) m)."""
    return math.floor(point[1] / resolution), math.floor(point[0] / resolution)


def reachable_free(
    truth_blocked: np.ndarray, start_cell: tuple[int, int], radius: float, resolution: float
) -> np.ndarray:
    """bool[R, C]: truly free cells that the robot's footprint can cover from its start cell."""
    clearance = cv2.distanceTransform((~truth_blocked).astype(np.uint8), cv2.DIST_L2, 5) * resolution
    standable = (clearance >= radius).astype(np.uint8)
    if not standable[start_cell]:
        return np.zeros_like(truth_blocked)
    _, labels = cv2.connectedComponents(standable, connectivity=8)
    centres = (labels == labels[start_cell]).astype(np.uint8)
    covered = cv2.dilate(centres, _disc(radius / resolution)).astype(bool)
    return covered & ~truth_blocked


def near_blocked(truth_blocked: np.ndarray, resolution: float) -> np.ndarray:
    """bool[R, C]: cells with a truly blocked cell within :data:`BLOCKED_TOLERANCE` (DESIGN 6)."""
    return cv2.dilate(truth_blocked.astype(np.uint8), _disc(BLOCKED_TOLERANCE / resolution)).astype(bool)


def rightly_classed(classes: np.ndarray, truth_blocked: np.ndarray, near_truth: np.ndarray) -> np.ndarray:
    """bool[R, C]: cells a classified map gets right by DESIGN 6's rule: called clear and truly free,
    or called blocked with a truly blocked cell within the tolerance (``near_truth``,
    :func:`near_blocked`); an unknown cell is never right."""
    return ((classes == grid.CLEAR) & ~truth_blocked) | ((classes == grid.BLOCKED) & near_truth)


def map_score(
    classes: np.ndarray, truth_blocked: np.ndarray, reachable: np.ndarray, resolution: float
) -> MapScore:
    """Score a classified map (int8[R, C]: 1 blocked, 0 clear, -1 unknown) against the truth raster."""
    if classes.shape != truth_blocked.shape:
        raise ValueError(f"map {classes.shape} and truth {truth_blocked.shape} differ in shape")
    known = classes >= 0
    called_blocked = classes == 1
    called_clear = classes == 0
    near_truth = near_blocked(truth_blocked, resolution)
    right = rightly_classed(classes, truth_blocked, near_truth)
    n_known = int(known.sum())
    n_reach = int(reachable.sum())
    return MapScore(
        explored_fraction=float((known & reachable).sum() / n_reach) if n_reach else 0.0,
        map_accuracy=float(right.sum() / n_known) if n_known else 0.0,
        false_free_cells=int((called_clear & truth_blocked).sum()),
        false_obstacle_cells=int((called_blocked & ~near_truth).sum()),
        known_cells=n_known,
        reachable_free_cells=n_reach,
    )


THIN_WIDTH = 0.10  # m: a solid narrower than this across is thin (a pole, a table's or a chair's leg)


def solid_width(solid: Solid) -> float:
    """The least width (m) of a solid's footprint: a circle's diameter; for a polygon, the least
    width of its convex hull (the least, over the hull's edges, of the farthest vertex from the
    edge's line: the narrowest slot the footprint passes through)."""
    if solid.outline is None:
        return 2.0 * solid.radius
    points = np.asarray(solid.outline, dtype=np.float64)
    hull = cv2.convexHull(points.astype(np.float32)).reshape(-1, 2).astype(np.float64)
    if len(hull) < 3:
        return 0.0
    best = math.inf
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):
        edge = b - a
        length = math.hypot(edge[0], edge[1])
        if length < 1e-12:
            continue
        offsets = np.abs(edge[0] * (hull[:, 1] - a[1]) - edge[1] * (hull[:, 0] - a[0])) / length
        best = min(best, float(offsets.max()))
    return best if math.isfinite(best) else 0.0


@dataclass(frozen=True)
class ThinObstacles:
    """How the map took the world's thin solids (:func:`thin_obstacles`): ``count`` of them and how
    many of them are ``blocked`` in the map."""

    count: int
    blocked: int

    @property
    def share(self) -> float | None:
        """The share of the thin solids blocked in the map; None when the world has none."""
        return self.blocked / self.count if self.count else None

    def as_dict(self) -> dict[str, float | int | None]:
        share = self.share
        return {
            "thin_obstacles": self.count,
            "thin_obstacles_blocked": None if share is None else round(share, 4),
            "thin_obstacles_blocked_count": self.blocked if self.count else None,
        }


def held_blocked(classes: np.ndarray) -> np.ndarray:
    """bool[R, C]: the cells a classified map (int8[R, C]) holds blocked with a cell's slack: called
    blocked, or one of their 8 neighbours is (stereo places a surface to a cell)."""
    called = (classes == grid.BLOCKED).astype(np.uint8)
    return cv2.dilate(called, np.ones((3, 3), dtype=np.uint8)).astype(bool)


def thin_obstacles(
    classes: np.ndarray, solids: tuple[Solid, ...] | list[Solid], size: tuple[float, float], resolution: float
) -> ThinObstacles:
    """The thin solids among the static obstacles' ``solids`` (kind ``"obstacle"``, walls and movers
    left out, each solid on its own: a table's legs are four) and how many a classified map
    (int8[R, C]: :data:`grid.BLOCKED`, ...) holds: a thin solid is *blocked* when a cell its
    footprint shares area with, or one of the 8 cells around such a cell, is called blocked (a cell's
    slack either way: a 5 cm leg covers one or two cells, and stereo places a surface to a cell).
    Thin: :func:`solid_width` under :data:`THIN_WIDTH`. A solid whose footprint shares area with no
    cell (too small for the raster's tolerance) counts by the cell holding its centre."""
    thin = [s for s in solids if s.kind == "obstacle" and solid_width(s) < THIN_WIDTH]
    near_called = held_blocked(classes)
    blocked = 0
    for solid in thin:
        footprint = rasterize([solid], size, resolution)
        if not footprint.any():
            x, y = solid.center if solid.outline is None else tuple(np.mean(solid.outline, axis=0))
            row = min(max(math.floor(y / resolution), 0), footprint.shape[0] - 1)
            col = min(max(math.floor(x / resolution), 0), footprint.shape[1] - 1)
            footprint[row, col] = True
        if footprint.shape != classes.shape:
            raise ValueError(f"map {classes.shape} and world raster {footprint.shape} differ in shape")
        blocked += bool(near_called[footprint].any())
    return ThinObstacles(len(thin), blocked)


FACE_KINDS = ("table_top", "blank", "textured")
"""The kinds of faces :func:`faces_blocked` scores apart: raised solids (a table's top), surfaces
with the ``blank`` texture (no stereo can see them: glass-like), and every other wall or obstacle."""


def face_kind(solid: Solid) -> str:
    """The kind (:data:`FACE_KINDS`) a static solid's faces count under: ``table_top`` for a solid
    raised off the floor, else ``blank`` for the uniform texture, else ``textured``."""
    if solid.base > 0.0:
        return "table_top"
    return "blank" if solid.texture.name == "blank" else "textured"


def faces_blocked(
    classes: np.ndarray,
    solids: tuple[Solid, ...] | list[Solid],
    size: tuple[float, float],
    resolution: float,
    reachable: np.ndarray,
) -> dict[str, float | None]:
    """Per kind of face (:data:`FACE_KINDS`), the share of its *face cells* the map holds blocked.

    A kind's face cells are the cells its static solids (walls and obstacles; thin solids too) cover
    that touch (8-neighbours) a cell of ``reachable`` free space: the faces the robot could drive
    into. One is *held* when it, or one of the 8 cells around it, is called blocked in ``classes``
    (a cell's slack either way, as :func:`thin_obstacles` allows). A cell two kinds cover counts for
    the kind listed first in :data:`FACE_KINDS` (a leg under a table's top counts for the top).
    None for a kind the world has no face cell of. A face the robot never came near counts as not
    held: compare the shares between sensors on the same worlds and seeds."""
    held = held_blocked(classes)
    touching = cv2.dilate(reachable.astype(np.uint8), np.ones((3, 3), dtype=np.uint8)).astype(bool)
    taken = np.zeros(classes.shape, dtype=bool)
    shares: dict[str, float | None] = {}
    for kind in FACE_KINDS:
        members = [s for s in solids if s.kind in ("wall", "obstacle") and face_kind(s) == kind]
        cover = rasterize(members, size, resolution) if members else np.zeros(classes.shape, dtype=bool)
        if cover.shape != classes.shape:
            raise ValueError(f"map {classes.shape} and world raster {cover.shape} differ in shape")
        faces = cover & touching & ~reachable & ~taken
        taken |= cover
        count = int(faces.sum())
        shares[kind] = round(float(held[faces].sum()) / count, 4) if count else None
    return shares


VIEW_RANGE = grid.MAX_RANGE  # m: the loop's mapping range; the grid changes no cell farther off
EDGE_SLACK = 1e-6  # m: a face lying on a cell's edge is hit where the ray enters that cell


def cells_in_view(
    world: World,
    T_world_robot: Pose2,
    cells: np.ndarray,
    resolution: float,
    half_fov: float,
    max_range: float = VIEW_RANGE,
) -> np.ndarray:
    """bool[N]: which of ``cells`` (int[N, 2], row and column of the truth raster) are in view of the
    robot at ``T_world_robot``: the whole cell (a disc of half its diagonal about its centre) lies
    within ``max_range`` of the robot's centre and within ``half_fov`` (rad) of its heading, and the
    ray from the robot's centre towards the cell's centre meets no wall, obstacle or walker (the
    robot's own disc ignored) before it enters the cell. So an
    obstacle's cells on the face towards the robot are in view and those behind that face are not;
    free floor is in view up to whatever stands in front of it. The robot's centre, not the camera's,
    because the grid's rays start there."""
    ox, oy = T_world_robot.x, T_world_robot.y
    lo = cells[:, ::-1].astype(float) * resolution  # each cell's lower-left corner (x, y)
    delta = lo + 0.5 * resolution - np.array([ox, oy])
    distance = np.hypot(delta[:, 0], delta[:, 1])
    bearing = wrap_angles(np.arctan2(delta[:, 1], delta[:, 0]) - T_world_robot.theta)
    reach = resolution * math.sqrt(0.5)  # half the cell's diagonal: the whole cell must be in view
    spread = np.arcsin(np.minimum(reach / np.maximum(distance, 1e-12), 1.0))
    view = (distance + reach <= max_range) & (np.abs(bearing) + spread <= half_fov)
    candidates = np.flatnonzero(view)
    if candidates.size == 0:
        return view
    # where the ray enters the cell (slab method; a robot inside the cell enters it at 0)
    u = delta[candidates] / np.maximum(distance[candidates], 1e-12)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (lo[candidates] - np.array([ox, oy])) / u
        t1 = t0 + resolution / u
    t_enter = np.nan_to_num(np.max(np.minimum(t0, t1), axis=1), nan=0.0, neginf=0.0)
    angles = np.arctan2(u[:, 1], u[:, 0])
    hits = world.ray_distances((ox, oy), angles, max_range)
    view[candidates] = hits >= np.maximum(t_enter, 0.0) - EDGE_SLACK
    return view


@dataclass
class MapChange:
    """One change of the true walls and obstacles, and how the agent's map took it (module docstring).

    ``time`` (s) of its last edit (when the Monitor saw it, if it saw none); ``edits`` the world's
    edits it holds (action, obstacle id); ``cells`` (int[N, 2], row and column) whose true class
    changed; ``blocked`` (bool[N]) their class after it; per cell, ``frames`` (int[N]) the agent's
    frames with the cell in view so far, ``seen`` (bool[N]) whether it has been in view, and
    ``matched_at`` (int[N]) the frames in view it took to be classed right (-1: not yet). A cell a
    later change touches again leaves this one (``active`` False).
    """

    time: float
    edits: tuple[tuple[str, int], ...]
    cells: np.ndarray
    blocked: np.ndarray
    frames: np.ndarray = field(init=False)
    seen: np.ndarray = field(init=False)
    matched_at: np.ndarray = field(init=False)
    active: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.cells)
        self.frames = np.zeros(n, dtype=np.int64)
        self.seen = np.zeros(n, dtype=bool)
        self.matched_at = np.full(n, -1, dtype=np.int64)
        self.active = np.ones(n, dtype=bool)

    @property
    def pending(self) -> np.ndarray:
        """bool[N]: cells still waited for (active and not yet classed right)."""
        return self.active & (self.matched_at < 0)

    def take_right(self, right: np.ndarray) -> None:
        """Record the cells classed right now (``right``: bool[R, C] of the whole map)."""
        rows, cols = self.cells[:, 0], self.cells[:, 1]
        newly = self.pending & right[rows, cols]
        self.matched_at[newly] = self.frames[newly]

    def as_dict(self, right: np.ndarray) -> dict[str, object]:
        """The change in the summary; ``right`` (bool[R, C]) the map's right cells at the end."""
        active = self.active
        matched = active & (self.matched_at >= 0)
        waited = active & self.seen  # the cells that came into view: those the map had to take
        done = bool(waited.any()) and bool(np.all(matched[waited]))
        late = waited & ~matched
        rows, cols = self.cells[:, 0], self.cells[:, 1]
        return {
            "time": round(self.time, 3),
            "actions": [action for action, _ in self.edits],
            "obstacle_ids": [obstacle_id for _, obstacle_id in self.edits],
            "cells": int(active.sum()),
            "cells_to_blocked": int((active & self.blocked).sum()),
            "cells_in_view": int(waited.sum()),
            "cells_matched": int(matched.sum()),
            "cells_right_at_end": int((active & right[rows, cols]).sum()),
            "frames_in_view": int(self.matched_at[matched].max()) if done else None,
            "most_frames_matched": int(self.matched_at[matched].max()) if matched.any() else None,
            "most_frames_unmatched": int(self.frames[late].max()) if late.any() else None,
            "matched": done,
        }


# poses a Monitor keeps (a pose per frame: 14 h at 2 Hz); beyond, it keeps every other one
MAX_POSES = 100_000
# new poses after which a Monitor works its trajectory errors out again when not asked to be fresh
TRAJECTORY_EVERY = 20


class Monitor:
    """Accumulates a run's metrics (DESIGN 6) from the outside of the loop: after every step it looks
    at the agent's newest frame beside that frame's truth, and at the world (its walls and obstacles
    changing: :class:`MapChange`). The agent itself never sees any of this."""

    def __init__(self) -> None:
        self.stereo = StereoAccuracy(0, 0, 0, 0.0)
        self.range_errors: list[float] = []
        self.changes: list[MapChange] = []
        self._frames_seen = -1
        self._static: tuple[int, int] | None = None  # (world token, static version) of _truth
        self._truth: np.ndarray | None = None  # the truth raster at the agent's resolution
        self._near_truth: np.ndarray | None = None
        self._edits_seen = 0
        # (t s, true x m, y m, theta rad, odometry x, y, theta, corrected x, y, theta) at reset and at
        # every frame since (evo's RPE takes 0.36 s over 12000 poses, a 600 s run's control steps; the
        # frames are a tenth)
        self.poses: list[tuple[float, ...]] = []
        self._pose_frames = -1  # the agent's frame count at the newest pose
        self._trajectory_errors: tuple[int, dict[str, object] | None] = (0, None)  # (poses, errors)

    def observe(self, sim: Simulation) -> None:
        """Call after reset and after every step."""
        agent, truth = sim.agent, sim.truth
        if agent is None:
            return
        if sim.world is not None:
            self._record(
                sim.world.time, agent.frames, sim.T_world_robot, agent.T_odom_robot, agent.T_map_robot
            )
        perception = agent.last
        new_frame = agent.frames != self._frames_seen and perception is not None and truth is not None
        self._follow_changes(sim, new_frame)
        if not new_frame or perception is None or truth is None:
            return
        self._frames_seen = agent.frames
        self._count_views(sim, truth.T_world_robot)
        g = sim.spec.rig.geometry
        if perception.stereo is not None:
            mask = obstacle_pixels(truth.depth["ref"], g)
            self.stereo = self.stereo + stereo_accuracy(perception.stereo.disparity, truth.disparity, mask)
        planar = perception.planar
        cols = np.flatnonzero(planar.valid & (planar.row >= 0))
        if cols.size:
            depth = truth.depth["ref"][planar.row[cols], cols]
            xn = (cols - g.cx) / g.fx
            forward = depth + g.camera_position[0]
            left = -xn * depth + g.camera_position[1]
            true_range = np.hypot(forward, left)
            ok = np.isfinite(true_range)
            self.range_errors.extend(np.abs(planar.range[cols][ok] - true_range[ok]).tolist())

    def _record(self, time: float, frames: int, true: Pose2, odometry: Pose2, corrected: Pose2) -> None:
        if self.poses and time < self.poses[-1][0]:
            self.poses.clear()  # a new run
        elif self.poses and (frames == self._pose_frames or time == self.poses[-1][0]):
            return  # no new frame since the newest pose
        self._pose_frames = frames
        true, odometry, corrected = true.wrapped(), odometry.wrapped(), corrected.wrapped()
        self.poses.append(
            (
                time,
                true.x,
                true.y,
                true.theta,
                odometry.x,
                odometry.y,
                odometry.theta,
                corrected.x,
                corrected.y,
                corrected.theta,
            )
        )
        if len(self.poses) > MAX_POSES:  # a long live run: every other pose, the first and newest kept
            self.poses = [*self.poses[:-1:2], self.poses[-1]]

    def trajectories(
        self,
    ) -> tuple[trajectories.Trajectory, trajectories.Trajectory, trajectories.Trajectory]:
        """The true, the odometry and the corrected trajectory so far (``T_map_robot``: the odometry
        corrected by the localiser; the odometry itself when it is off). The world frame is the map
        and the odometry frame at the start."""
        rows = np.asarray(self.poses, dtype=np.float64).reshape(-1, 10)
        stamps = rows[:, 0]
        return (
            trajectories.Trajectory(stamps.copy(), rows[:, 1:4].copy()),
            trajectories.Trajectory(stamps.copy(), rows[:, 4:7].copy()),
            trajectories.Trajectory(stamps.copy(), rows[:, 7:10].copy()),
        )

    def trajectory_errors(self, fresh: bool = True) -> dict[str, object] | None:
        """evo's errors of the odometry and the corrected trajectories against the truth
        (:func:`trajectories.errors`), with the tool's version; None before two poses. ``fresh``:
        over every pose so far; else worked out again only once :data:`TRAJECTORY_EVERY` new poses
        came (the live service asks twice a second)."""
        count, cached = self._trajectory_errors
        if len(self.poses) < 2:
            return None
        if (
            cached is not None
            and len(self.poses) - count < TRAJECTORY_EVERY
            and (count == len(self.poses) or not fresh)
        ):
            return cached
        true, odometry, corrected = self.trajectories()
        result: dict[str, object] = {
            "odometry": trajectories.errors(true, odometry),
            "corrected": trajectories.errors(true, corrected),
            "tool": f"evo {trajectories.evo_version()}",
        }
        self._trajectory_errors = (len(self.poses), result)
        return result

    def _follow_changes(self, sim: Simulation, new_frame: bool) -> None:
        """Start a :class:`MapChange` when the world's walls and obstacles differ from those seen last.
        With a ``new_frame`` (rendered after the change: events and edits come before a step's
        observation) the cells the map has right are taken after that frame is counted, not before."""
        world, agent = sim.world, sim.agent
        assert world is not None and agent is not None
        key = (world.world_token, world.static_version)
        if key == self._static:
            return
        resolution = agent.grid.resolution
        truth = world.raster(resolution)
        before, fresh = self._truth, self._static is None or key[0] != self._static[0]
        self._static, self._truth = key, truth
        self._near_truth = near_blocked(truth, resolution)
        if fresh or before is None:  # a new world (reset): its first truth is no change
            self.changes.clear()
            self._edits_seen = len(world.edits)
            return
        edits = tuple((e.action, e.obstacle_id) for e in world.edits[self._edits_seen :])
        self._edits_seen = len(world.edits)
        rows, cols = np.nonzero(before != truth)
        if rows.size == 0:
            return
        changed = np.zeros(truth.shape, dtype=bool)
        changed[rows, cols] = True
        for earlier in self.changes:  # a cell changed again belongs to the newest change
            earlier.active &= ~changed[earlier.cells[:, 0], earlier.cells[:, 1]]
        when = world.edits[-1].time if edits else world.time  # a REST edit is seen a step after it
        change = MapChange(when, edits, np.column_stack([rows, cols]), truth[rows, cols])
        if not new_frame:
            change.take_right(rightly_classed(sim.agent_classes(), truth, self._near_truth))
        self.changes.append(change)

    def _count_views(self, sim: Simulation, T_world_robot: Pose2) -> None:
        """On a new frame: count it for the changed cells in view, then take those classed right."""
        waiting = [change for change in self.changes if change.pending.any()]
        if not waiting:
            return
        world, agent, scenario = sim.world, sim.agent, sim.scenario
        assert world is not None and agent is not None and scenario is not None
        assert self._truth is not None and self._near_truth is not None
        half_fov = math.radians(scenario.rig.hfov_deg) / 2
        right = rightly_classed(sim.agent_classes(), self._truth, self._near_truth)
        for change in waiting:
            pending = np.flatnonzero(change.pending)
            view = cells_in_view(world, T_world_robot, change.cells[pending], agent.grid.resolution, half_fov)
            change.frames[pending[view]] += 1
            change.seen[pending[view]] = True
            change.take_right(right)

    def summary(self, sim: Simulation, fresh: bool = True) -> dict[str, object]:
        """The final metrics as one JSON-ready object; ``fresh`` False lets the trajectory errors be
        up to :data:`TRAJECTORY_EVERY` poses old (a live view asking often)."""
        world, scenario, agent = sim.world, sim.scenario, sim.agent
        assert world is not None and scenario is not None and agent is not None
        occupancy = agent.grid
        truth = world.raster(occupancy.resolution)
        start = raster_cell(scenario.robot.start, occupancy.resolution)
        reachable = reachable_free(truth, start, scenario.robot.radius, occupancy.resolution)
        classes = sim.agent_classes()
        score = map_score(classes, truth, reachable, occupancy.resolution)
        static_solids = world.snapshot().static_solids
        thin = thin_obstacles(classes, static_solids, world.size, occupancy.resolution)
        faces = faces_blocked(classes, static_solids, world.size, occupancy.resolution, reachable)
        right = rightly_classed(classes, truth, near_blocked(truth, occupancy.resolution))
        state = agent.state()
        report = agent.exploration.report if agent.exploration is not None else None
        return {
            "scenario": scenario.name,
            "seed": sim.seed,
            "mode": str(state.mode),
            "status": str(state.status),
            "goal": state.goal,
            "unreachable": None if state.unreachable is None else str(state.unreachable),
            "sensor": sensor_name(sim.config.carried, agent.config.views),
            # the stereo views matched; a range sensor's own name (the ideal one's older spelling)
            "views": agent.config.views
            if sim.config.carried == "cameras"
            else ("truth-sensor" if sim.config.carried == "ideal" else sim.config.carried),
            **score.as_dict(),
            **thin.as_dict(),
            **{f"{kind}_faces_blocked": share for kind, share in faces.items()},
            "stereo_density": round(self.stereo.density, 4),
            "stereo_bad_pixel_rate": round(self.stereo.bad_pixel_rate, 4),
            "planar_range_error_m": round(float(np.mean(self.range_errors)), 4)
            if self.range_errors
            else None,
            "collisions": world.collisions,
            "collisions_with_movers": world.collisions_movers,
            "collisions_caused_by_robot": world.collisions_caused_by_robot,
            "distance_travelled": round(sim.distance_travelled, 3),
            "sim_time": round(world.time, 3),
            "wall_time": round(sim.wall_time, 3),
            "real_time_factor": round(world.time / sim.wall_time, 2) if sim.wall_time > 0 else None,
            "min_clearance": round(sim.min_clearance, 4),
            "min_walker_clearance": round(sim.min_mover_clearance, 4) if scenario.movers else None,
            "yielding_time": round(agent.yielding_time, 2),
            "trajectory": self.trajectory_errors(fresh),
            # the localiser's own account (None when off): it says when it gave a search up
            "localisation": None
            if state.localisation is None
            else {
                "matched_frames": state.localisation.matched_frames,
                "frames": state.localisation.frames,
                "failures": state.localisation.failures,
                "lost": state.localisation.lost,
            },
            "looking_time": round(agent.looking_time, 2),
            "frames": agent.frames,
            "unknown_left": report.as_dict() if report is not None else None,
            "events": [record.as_dict() for record in sim.event_log],
            "map_changes": [change.as_dict(right) for change in self.changes],
        }
