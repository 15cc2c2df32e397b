"""From one sensor frame to a planar map (DESIGN 3, "Stereo" and "Planar map"): the agent's perception.

:class:`CameraRig` is what the robot knows of its cameras: the rectified reference camera's geometry,
each view's pixel offset per unit disparity, and, for raw cameras, their calibration (the raw images
are rectified through its warp tables first). :class:`Perceiver` turns the rig's images into the
stereo result and the planar map; :func:`planar_from_scan` turns a range sensor's scan into the same
planar map, so the grid takes either (a sonar's cones first spread over their arcs by
:func:`arc_scan`, for everything but the grid, which maps the cones themselves).

Part of the agent: nothing here knows the world or the renderer.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from spinoza.geometry import Pose2
from spinoza.perception import calibration, stereo
from spinoza.perception.calibration import RigCalibration
from spinoza.perception.stereo import PlanarMap, RigGeometry, StereoConfig, StereoResult, View

Views = Literal["trinocular", "binocular"]
VIEW_SETS: dict[str, tuple[str, ...]] = {"trinocular": ("left", "top"), "binocular": ("left",)}


@dataclass(frozen=True)
class CameraRig:
    """What the robot knows of its cameras.

    ``geometry``: the (rectified) reference camera for the stereo stage; ``view_offsets``: each view's
    ``(ox, oy)`` px per unit disparity; ``optical_yaw`` (rad): the rectified optical axis's heading
    in the robot frame, added to the planar map's bearings; ``calibration``: for raw cameras, the
    rig file the images are rectified through (None: the images come rectified).
    """

    geometry: RigGeometry
    view_offsets: Mapping[str, tuple[float, float]]
    optical_yaw: float = 0.0
    calibration: RigCalibration | None = field(default=None, repr=False)

    @classmethod
    def from_calibration(cls, calib: RigCalibration) -> CameraRig:
        """The rig as a calibration describes it (raw images, rectified by the agent)."""
        return cls(
            calibration.stereo_geometry(calib), calib.view_offsets, calibration.optical_yaw(calib), calib
        )


@dataclass(frozen=True)
class RangeScan:
    """A 2-D range sensor's reading in the robot frame, all float64[N]: ``bearing`` (rad,
    counter-clockwise from forward), ``range`` (m from the robot's centre, NaN where nothing was
    seen); ``resolution`` (m) the range's quantum (the far end of a reading's interval is
    ``range + resolution / 2``).

    ``beam_width`` (rad): each reading's cone, full width, about its bearing: 0 for a ray (a laser,
    the ideal sensor), a sonar's beam otherwise: its echo lies somewhere on the arc at its range
    across that width (the grid maps it with :func:`spinoza.mapping.grid.update_cones`).
    ``beam_origin`` (m): how far from the robot's centre along its bearing each cone starts (a
    ring's transducers sit on the body's edge; 0 for rays, which are taken from the centre).
    ``no_return_range`` (m): how far a reading of NaN is known free along its bearing (a laser's
    beam that met nothing within its reach); 0: a NaN tells nothing (a sonar's echo may have been
    reflected away, the ideal sensor's reference behaviour). With it > 0 such a reading needs its
    bearing (finite, where the beam's reach ends): a NaN bearing leaves the beam nothing to clear
    along, and :func:`planar_from_scan` drops it as a reading that saw nothing.
    """

    bearing: np.ndarray
    range: np.ndarray
    resolution: float
    beam_width: float = 0.0
    beam_origin: float = 0.0
    no_return_range: float = 0.0

    @property
    def is_cone(self) -> bool:
        """Whether the readings are cones (a sonar's) rather than rays."""
        return self.beam_width > 0.0


@dataclass(frozen=True)
class Perception:
    """One frame as the agent perceived it: the ``images`` the stereo stage saw (rectified; empty
    for a scan), the stereo ``result`` (None for a scan), the ``planar`` map, and the pose
    ``T_map_robot`` it was mapped at (the odometry pose, corrected by the localiser when it runs)."""

    images: Mapping[str, np.ndarray]
    stereo: StereoResult | None
    planar: PlanarMap
    T_map_robot: Pose2


def stereo_views(
    images: Mapping[str, np.ndarray], views: Views, offsets: Mapping[str, tuple[float, float]]
) -> tuple[np.ndarray, list[View]]:
    """The reference image and the views the stereo stage matches it against (``views`` names the
    set: the left view alone, or left and top)."""
    if views not in VIEW_SETS:
        raise ValueError(f"views must be one of {sorted(VIEW_SETS)}, got {views!r}")
    return images["ref"], [View(images[name], offsets[name]) for name in VIEW_SETS[views]]


class Perceiver:
    """Images to planar maps for one rig (it holds the rig's warp tables, built once)."""

    def __init__(
        self,
        rig: CameraRig,
        views: Views,
        config: StereoConfig,
        near_offset: float = stereo.PLANAR_NEAR_OFFSET,
    ) -> None:
        if views not in VIEW_SETS:
            raise ValueError(f"views must be one of {sorted(VIEW_SETS)}, got {views!r}")
        stereo.require_near_offset(near_offset)  # at the edge: before the first frame
        self.rig = rig
        self.views = views
        self.config = config
        self.near_offset = near_offset  # px: the planar map's near edge (stereo.planar_map)
        self._tables = None if rig.calibration is None else calibration.warp_tables(rig.calibration)

    def rectified(self, images: Mapping[str, np.ndarray]) -> Mapping[str, np.ndarray]:
        """The images as the stereo stage needs them (raw ones warped through the rig's tables)."""
        return images if self._tables is None else calibration.rectify(dict(images), self._tables)

    def perceive(self, images: Mapping[str, np.ndarray], T_map_robot: Pose2) -> Perception:
        """Stereo and the planar map of one frame of the rig's images (uint8[H, W] per camera)."""
        rectified = self.rectified(images)
        reference, views = stereo_views(rectified, self.views, self.rig.view_offsets)
        result = stereo.match(reference, views, self.config, self.rig.geometry)
        planar = stereo.planar_map(result, self.rig.geometry, near_offset=self.near_offset)
        if self.rig.optical_yaw != 0.0:
            # the planar map's bearings are about the optical axis; it points optical_yaw off forward
            planar = dataclasses.replace(planar, bearing=planar.bearing + self.rig.optical_yaw)
        return Perception(rectified, result, planar, T_map_robot)


def planar_from_scan(scan: RangeScan, geometry: RigGeometry) -> PlanarMap:
    """A range scan as a planar map: each reading's interval is ``[range, range + resolution / 2]``;
    ``disparity`` is what the rig would have measured at that range (for display). A reading of NaN
    with the scan's ``no_return_range`` > 0 sees free space that far along its bearing, as a stereo
    column sees the floor (``floor_seen`` and ``floor_bearing``: the grid's ``floor_clears`` clears
    it); otherwise it carries no information. A cone's reading (a sonar's) is taken on its axis
    here: :func:`arc_scan` spreads it over its arc."""
    valid = np.isfinite(scan.range)
    free = ~valid & np.isfinite(scan.bearing) & (scan.no_return_range > 0)
    rng = np.where(valid, scan.range, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        disparity = np.where(valid, geometry.fx * geometry.baseline / np.maximum(rng, 1e-6), np.nan)
    return PlanarMap(
        disparity=disparity.astype(np.float32),
        row=np.full(len(valid), -1, dtype=np.int64),  # no image pixel behind a range reading
        bearing=np.where(valid, scan.bearing, np.nan),
        range=rng,
        range_near=rng,
        range_far=rng + scan.resolution / 2,
        valid=valid,
        support_height=np.where(valid, np.inf, 0.0),
        floor_range=np.full(len(valid), np.inf),  # a range sensor's ray is its own free-space evidence
        floor_seen=np.where(valid, np.inf, np.where(free, scan.no_return_range, 0.0)),
        floor_bearing=np.where(valid | free, scan.bearing, np.nan),
        floor_edge=np.full(len(valid), np.nan),  # a valid ray marks its own end; an invalid one sees nothing
    )


def arc_scan(scan: RangeScan, spacing: float) -> RangeScan:
    """A cone scan's readings spread over their arcs, as rays: for each valid reading, points at
    its range from the cone's apex (``beam_origin`` along its bearing) across its ``beam_width``, at
    most ``spacing`` (m) apart and both edges included, as bearing and range from the robot's
    centre; a ray scan (``beam_width`` 0) is returned as it is. What the echo hit lies somewhere on
    that arc: the short-term layer and the safety stop read every point of it, so that an echo
    from the edge of a beam still stops the robot."""
    if not scan.is_cone:
        return scan
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be a positive number of metres, not {spacing!r}")
    valid = np.flatnonzero(np.isfinite(scan.range) & np.isfinite(scan.bearing))
    half = scan.beam_width / 2
    bearings, ranges = [], []
    for i in valid:
        slant = max(float(scan.range[i]) - scan.beam_origin, 0.0)
        count = max(math.ceil(scan.beam_width * slant / spacing), 1) + 1
        off = np.linspace(-half, half, count)
        axis = float(scan.bearing[i])
        x = scan.beam_origin * math.cos(axis) + slant * np.cos(axis + off)
        y = scan.beam_origin * math.sin(axis) + slant * np.sin(axis + off)
        bearings.append(np.arctan2(y, x))
        ranges.append(np.hypot(x, y))
    if not bearings:
        return RangeScan(np.zeros(0), np.zeros(0), scan.resolution)
    return RangeScan(np.concatenate(bearings), np.concatenate(ranges), scan.resolution)
