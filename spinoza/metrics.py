"""Metrics against the truth (DESIGN 6). The simulation knows the truth; the robot never reads these.

Stereo: ``density`` (valid / pixels considered), ``bad_pixel_rate`` (|d - d_true| > 1 among valid
pixels with a known truth), and the planar map's range error.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from spinoza.geometry import Pose2
from spinoza.perception.stereo import RigGeometry
from spinoza.sim.world import World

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


def map_score(
    classes: np.ndarray, truth_blocked: np.ndarray, reachable: np.ndarray, resolution: float
) -> MapScore:
    """Score a classified map (int8[R, C]: 1 blocked, 0 clear, -1 unknown) against the truth raster."""
    if classes.shape != truth_blocked.shape:
        raise ValueError(f"map {classes.shape} and truth {truth_blocked.shape} differ in shape")
    known = classes >= 0
    called_blocked = classes == 1
    called_clear = classes == 0
    near_truth = cv2.dilate(truth_blocked.astype(np.uint8), _disc(BLOCKED_TOLERANCE / resolution)).astype(
        bool
    )
    right = (called_clear & ~truth_blocked) | (called_blocked & near_truth)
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


class Monitor:
    """Accumulates a run's metrics (DESIGN 6) from the outside of the loop: after every step it looks
    at the agent's newest frame beside that frame's truth, and at the world. The agent itself never
    sees any of this."""

    def __init__(self) -> None:
        self.stereo = StereoAccuracy(0, 0, 0, 0.0)
        self.range_errors: list[float] = []
        self._frames_seen = -1

    def observe(self, sim: Simulation) -> None:
        """Call after reset and after every step."""
        agent, truth = sim.agent, sim.truth
        if agent is None or agent.frames == self._frames_seen or agent.last is None or truth is None:
            return
        self._frames_seen = agent.frames
        perception = agent.last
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

    def summary(self, sim: Simulation) -> dict[str, object]:
        """The final metrics as one JSON-ready object."""
        world, scenario, agent = sim.world, sim.scenario, sim.agent
        assert world is not None and scenario is not None and agent is not None
        occupancy = agent.grid
        truth = world.raster(occupancy.resolution)
        start = occupancy.world_to_cell(scenario.robot.start[0], scenario.robot.start[1])
        reachable = reachable_free(truth, start, scenario.robot.radius, occupancy.resolution)
        score = map_score(agent.classes(), truth, reachable, occupancy.resolution)
        state = agent.state()
        report = agent.exploration.report if agent.exploration is not None else None
        return {
            "scenario": scenario.name,
            "seed": sim.seed,
            "mode": str(state.mode),
            "status": str(state.status),
            "goal": state.goal,
            "unreachable": None if state.unreachable is None else str(state.unreachable),
            "views": "truth-sensor" if sim.config.truth_sensor else agent.config.views,
            **score.as_dict(),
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
            "frames": agent.frames,
            "unknown_left": report.as_dict() if report is not None else None,
        }
