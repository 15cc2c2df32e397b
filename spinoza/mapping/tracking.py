"""Moving things, seen and predicted from the robot's own planar maps (issue "A dynamic world").

Per frame, in data-flow order:

1. :func:`candidates`: a planar-map reading is *inconsistent with the map* when the map, in at
   least :attr:`TrackerConfig.free_frames` frames before this one, saw its cell and every cell
   within :attr:`TrackerConfig.clear_margin` of it free (:func:`count_seen_free`), and it lies
   between :attr:`TrackerConfig.min_range` and :attr:`TrackerConfig.max_range` (where stereo ranges
   a walker well), held by :attr:`TrackerConfig.min_support_height` of upright surface (a body, not
   a mismatch). Something stands where the robot has seen the floor free: it moved there.
2. :func:`cluster`: such readings in neighbouring image columns, no farther apart than
   :attr:`TrackerConfig.join_distance`, form a segment (as laser leg detectors segment a scan); a
   segment of at least :attr:`TrackerConfig.min_columns` readings is a :class:`Detection`, its
   centre put half its width behind the mean of its points (the camera sees the near side of a
   body).
3. :func:`update`: every :class:`Track` is a constant-velocity Kalman filter (state ``x, y, vx, vy``
   in the odometry frame). Tracks are predicted to the frame's time, detections are associated
   greedily by distance within :attr:`TrackerConfig.gate`, matched tracks are corrected, the others
   become new tracks. A track not seen for :attr:`TrackerConfig.memory` seconds is dropped (outside
   the view it is kept, predicted, that long: something seen 1 s ago at 60 degrees is still there),
   and sooner when its predicted place is inside the view and was not seen there
   (:attr:`TrackerConfig.misses_in_view` frames).
4. A track whose filtered position moved at least :attr:`TrackerConfig.moving_distance` over its
   last :attr:`TrackerConfig.window` frames, or whose speed is at least
   :attr:`TrackerConfig.moving_speed`, is *moving*; one seen :attr:`TrackerConfig.settle_frames`
   frames and not moving is *settled* (a box dropped on the floor). The readings of a moving track
   do not mark the occupancy grid (they still clear in front of themselves), so walkers leave no
   trail; those of a new track, or a settled one, do (holding every new track's readings too let
   static obstacles whose cells a long ray had cleared stay unmarked: `office` ended with 711 false
   free cells instead of 149).

Everything here is a pure function over frozen values. Units: metres, seconds, radians; points in
the odometry frame; bearings in the robot frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from spinoza.geometry import Pose2, wrap_angle
from spinoza.mapping.grid import axis_index
from spinoza.validation import require_count, require_non_negative, require_positive


@dataclass(frozen=True)
class TrackerConfig:
    """The tracker's parameters (module docstring for each rule).

    Attributes:
        min_range, max_range: m from the robot within which a reading may be a candidate, and a
            track inside the view is missed when unseen. Nearer than stereo's largest disparity
            reaches (19.5 px: 0.39 m) a body is not ranged; a walker there was tracked farther out
            and is predicted. Farther, stereo's range error is larger than a walker. (At 0.6 m,
            `people` seed 2 drove into a walker crossing 0.5 m before it, untracked.)
        clear_margin: m around a reading's point that must all have been seen free before the frame.
        free_frames: frames in which each of those cells must have been seen free.
        min_support_height: m of upright surface a candidate's disparity must be held over
            (:attr:`spinoza.perception.stereo.PlanarMap.support_height`). Measured on the candidate
            readings of `people` seed 5 (130 s) and static `stripes` (120 s): on walkers the median
            is 77-86 px within 1.5 m and 33 px at 2.5-3.5 m; elsewhere 3-10 px, 95 % at most 20.
        join_distance: m between readings of neighbouring columns in one segment.
        min_columns: readings a segment needs to be a detection.
        gate: m between a track's predicted position and a detection it may take.
        memory: s a track lives without being seen.
        misses_in_view: frames in a row a track may go unseen where the view covers it.
        view_half_angle: rad, half the field of view in which a track can be seen.
        accel_sigma: m/s^2, the process noise of the constant-velocity model (people walk
            smoothly); ``initial_speed_sigma``: m/s, a new track's speed uncertainty.
        measure_sigma: m, a detection's position noise at 1 m; it grows with the square of the range
            (stereo's range error does).
        window: frames over which a track's displacement says it is moving.
        moving_distance: m it must have moved over them; ``moving_speed``: m/s, or this fast.
        settle_frames: frames seen, not moving, after which a track is settled.
        body_radius: m, the radius a track's body is taken to have at least.
    """

    min_range: float = 0.45
    max_range: float = 3.5
    clear_margin: float = 0.10
    free_frames: int = 3
    min_support_height: float = 0.2
    join_distance: float = 0.15
    min_columns: int = 3
    gate: float = 0.8
    memory: float = 2.0
    misses_in_view: int = 2
    view_half_angle: float = math.radians(34.0)
    accel_sigma: float = 0.5
    initial_speed_sigma: float = 0.5
    measure_sigma: float = 0.05
    window: int = 4
    moving_distance: float = 0.25
    moving_speed: float = 0.2
    settle_frames: int = 4
    body_radius: float = 0.15

    def __post_init__(self) -> None:
        require_positive(
            {
                "min_range": self.min_range,
                "min_support_height": self.min_support_height,
                "max_range": self.max_range,
                "join_distance": self.join_distance,
                "gate": self.gate,
                "memory": self.memory,
                "view_half_angle": self.view_half_angle,
                "accel_sigma": self.accel_sigma,
                "initial_speed_sigma": self.initial_speed_sigma,
                "measure_sigma": self.measure_sigma,
                "moving_distance": self.moving_distance,
                "moving_speed": self.moving_speed,
            }
        )
        require_non_negative({"clear_margin": self.clear_margin, "body_radius": self.body_radius})
        require_count(
            {
                "min_columns": self.min_columns,
                "free_frames": self.free_frames,
                "misses_in_view": self.misses_in_view,
                "window": self.window,
                "settle_frames": self.settle_frames,
            }
        )

    def measurement_sigma(self, distance: float) -> float:
        """m, a detection's position noise at ``distance`` (m) from the robot (at least 1 m's)."""
        return self.measure_sigma * max(distance, 1.0) ** 2


@dataclass(frozen=True)
class Detection:
    """One segment of candidate readings: ``center`` (m, odometry frame), ``radius`` (m, half its
    width, at least the config's body radius), ``range`` (m from the robot), ``columns`` int64[K] the
    planar-map columns it holds."""

    center: tuple[float, float]
    radius: float
    range: float
    columns: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class Track:
    """A moving thing as the robot believes it is.

    ``id`` unique in the run; ``mean`` float64[4] (x, y m; vx, vy m/s, odometry frame) and
    ``covariance`` float64[4, 4] at ``stamp`` (s); ``radius`` (m); ``last_seen`` (s); ``hits`` frames
    it was seen; ``misses`` frames in a row it went unseen inside the view; ``history`` its filtered
    positions at its last ``window`` sightings (float64[K, 2]); ``moving`` / ``settled`` (module
    docstring).
    """

    id: int
    mean: np.ndarray = field(repr=False)
    covariance: np.ndarray = field(repr=False)
    stamp: float
    radius: float
    last_seen: float
    hits: int = 1
    misses: int = 0
    history: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    moving: bool = False
    settled: bool = False

    @property
    def confirmed(self) -> bool:
        """Seen in two frames at least (a single frame's detection may be stereo's noise)."""
        return self.hits >= 2

    @property
    def position(self) -> tuple[float, float]:
        return float(self.mean[0]), float(self.mean[1])

    @property
    def velocity(self) -> tuple[float, float]:
        return float(self.mean[2]), float(self.mean[3])

    def predicted_path(self, now: float, times: np.ndarray) -> np.ndarray:
        """float64[T, 2]: its centre ``times`` (float[T], s) after ``now`` (s) at its velocity; a
        settled track stands."""
        if self.settled:
            return np.tile(self.mean[:2], (len(times), 1))
        return self.mean[:2] + (now - self.stamp + np.asarray(times))[:, None] * self.mean[2:]

    def position_sigma(self, time: float) -> float:
        """m, the larger standard deviation of its position predicted to ``time`` (the process noise
        is added frame by frame, in :func:`update`; between frames only the velocity's spreads it)."""
        _, covariance = _predict(self.mean, self.covariance, max(time - self.stamp, 0.0), 0.0)
        return float(math.sqrt(max(np.linalg.eigvalsh(covariance[:2, :2]).max(), 0.0)))


@dataclass(frozen=True)
class Tracks:
    """All tracks after a frame, and the bookkeeping of the frame: ``readings_held`` bool[N] per
    planar-map column, the readings that must not mark the grid (they belong to a moving track);
    ``next_id`` the id the next new track gets."""

    tracks: tuple[Track, ...] = ()
    next_id: int = 1
    readings_held: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)


def count_seen_free(previous: np.ndarray, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """uint8[R, C]: ``previous`` (uint8[R, C]) plus one, up to 255, where a frame lowered the grid's
    value (``before`` and ``after``, the grid's values around the frame's update): the frames in
    which a ray crossed the cell as free."""
    lowered = (after < before) & (previous < 255)
    return previous + lowered.astype(np.uint8)


def candidates(
    points: np.ndarray,
    ranges: np.ndarray,
    ok: np.ndarray,
    support_height: np.ndarray,
    seen_free: np.ndarray,
    resolution: float,
    origin: tuple[float, float],
    config: TrackerConfig,
) -> np.ndarray:
    """bool[N]: the readings inconsistent with the map (module docstring, 1).

    ``points`` float64[N, 2] (m, odometry frame; any value where not ``ok``), ``ranges`` float64[N]
    (m from the robot), ``ok`` bool[N] the columns with a reading, ``support_height`` float64[N] (m)
    the upright surface that holds each reading; ``seen_free`` uint8[R, C] the
    frames before this one in which each cell was seen free (:func:`count_seen_free`), with its
    ``resolution`` (m) and ``origin`` (m, cell (0, 0)'s corner). The map's memory of free space, not
    its present classes, decides: the cells a walker marked before it was tracked were free before
    it came. One frame is not enough: a single over-long reading clears cells inside an obstacle."""
    out = np.zeros(len(points), dtype=bool)
    near_enough = (ranges >= config.min_range) & (ranges <= config.max_range)
    index = np.flatnonzero(ok & near_enough & (support_height >= config.min_support_height))
    if index.size == 0:
        return out
    ever_clear = seen_free >= config.free_frames
    rows, cols = ever_clear.shape
    reach = math.ceil(config.clear_margin / resolution - 1e-9)  # cells; 1e-9 against 0.1 / 0.05 rounding up
    c = axis_index(points[index, 0], origin[0], resolution)
    r = axis_index(points[index, 1], origin[1], resolution)
    all_clear = (r - reach >= 0) & (r + reach < rows) & (c - reach >= 0) & (c + reach < cols)
    for dr in range(-reach, reach + 1):
        for dc in range(-reach, reach + 1):
            all_clear &= ever_clear[np.clip(r + dr, 0, rows - 1), np.clip(c + dc, 0, cols - 1)]
    out[index[all_clear]] = True
    return out


def cluster(
    points: np.ndarray, ranges: np.ndarray, is_candidate: np.ndarray, pose: Pose2, config: TrackerConfig
) -> list[Detection]:
    """The detections among the candidate readings (module docstring, 2), in column order."""
    detections: list[Detection] = []
    segment: list[int] = []

    def close() -> None:
        if len(segment) >= config.min_columns:
            columns = np.array(segment, dtype=np.int64)
            p = points[columns]
            mean = p.mean(axis=0)
            width = float(np.hypot(*(p.max(axis=0) - p.min(axis=0))))
            radius = max(width / 2.0, config.body_radius)
            away = mean - np.array([pose.x, pose.y])
            distance = float(np.hypot(*away))
            centre = mean + (radius / 2.0) * away / max(distance, 1e-9)
            detections.append(
                Detection(
                    (float(centre[0]), float(centre[1])), radius, float(ranges[columns].mean()), columns
                )
            )
        segment.clear()

    for i in range(len(points)):
        if not is_candidate[i]:
            close()
            continue
        if segment and float(np.hypot(*(points[i] - points[segment[-1]]))) > config.join_distance:
            close()
        segment.append(i)
    close()
    return detections


def _predict(
    mean: np.ndarray, covariance: np.ndarray, dt: float, accel_sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    transition = np.eye(4)
    transition[0, 2] = transition[1, 3] = dt
    # white-acceleration process noise (discrete constant-velocity model)
    q = accel_sigma**2 * np.array(
        [
            [dt**4 / 4, 0, dt**3 / 2, 0],
            [0, dt**4 / 4, 0, dt**3 / 2],
            [dt**3 / 2, 0, dt**2, 0],
            [0, dt**3 / 2, 0, dt**2],
        ]
    )
    return transition @ mean, transition @ covariance @ transition.T + q


def _correct(
    mean: np.ndarray, covariance: np.ndarray, measured: tuple[float, float], sigma: float
) -> tuple[np.ndarray, np.ndarray]:
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 1] = 1.0
    innovation = np.asarray(measured) - h @ mean
    s = h @ covariance @ h.T + sigma**2 * np.eye(2)
    gain = covariance @ h.T @ np.linalg.inv(s)
    return mean + gain @ innovation, (np.eye(4) - gain @ h) @ covariance


def _in_view(point: tuple[float, float], pose: Pose2, config: TrackerConfig) -> bool:
    dx, dy = point[0] - pose.x, point[1] - pose.y
    distance = math.hypot(dx, dy)
    bearing = wrap_angle(math.atan2(dy, dx) - pose.theta)
    return config.min_range <= distance <= config.max_range and abs(bearing) <= config.view_half_angle


def update(
    previous: Tracks,
    detections: list[Detection],
    time: float,
    pose: Pose2,
    columns: int,
    config: TrackerConfig,
) -> Tracks:
    """The tracks after a frame at ``time`` (s) seen from ``pose`` (module docstring, 3 and 4).

    ``columns``: the planar map's width (the length of :attr:`Tracks.readings_held`)."""
    predicted: list[Track] = []
    for track in previous.tracks:
        mean, covariance = _predict(track.mean, track.covariance, time - track.stamp, config.accel_sigma)
        predicted.append(replace(track, mean=mean, covariance=covariance, stamp=time))
    pairs = sorted(
        (math.hypot(d.center[0] - t.mean[0], d.center[1] - t.mean[1]), ti, di)
        for ti, t in enumerate(predicted)
        for di, d in enumerate(detections)
    )
    taken_tracks: dict[int, int] = {}
    taken_detections: set[int] = set()
    for distance, ti, di in pairs:
        if distance > config.gate:
            break
        if ti in taken_tracks or di in taken_detections:
            continue
        taken_tracks[ti] = di
        taken_detections.add(di)
    held = np.zeros(columns, dtype=bool)
    out: list[Track] = []
    for ti, track in enumerate(predicted):
        if ti in taken_tracks:
            detection = detections[taken_tracks[ti]]
            sigma = config.measurement_sigma(detection.range)
            mean, covariance = _correct(track.mean, track.covariance, detection.center, sigma)
            history = np.vstack([track.history, mean[:2]])[-config.window :]
            moving = _moving(history, mean, config)
            hits = track.hits + 1
            settled = not moving and (track.settled or hits >= config.settle_frames)
            updated = replace(
                track,
                mean=mean,
                covariance=covariance,
                radius=max(track.radius, detection.radius),
                last_seen=time,
                hits=hits,
                misses=0,
                history=history,
                moving=moving,
                settled=settled,
            )
            if moving:  # (a moving track is never settled)
                held[detection.columns] = True
            out.append(updated)
            continue
        misses = track.misses + 1 if _in_view(track.position, pose, config) else track.misses
        if time - track.last_seen > config.memory or misses > config.misses_in_view:
            continue
        out.append(replace(track, misses=misses))
    next_id = previous.next_id
    for di, detection in enumerate(detections):
        if di in taken_detections:
            continue
        sigma = config.measurement_sigma(detection.range)
        speed = config.initial_speed_sigma
        covariance = np.diag([sigma**2, sigma**2, speed**2, speed**2])  # its speed is not known yet
        mean = np.array([detection.center[0], detection.center[1], 0.0, 0.0])
        out.append(
            Track(next_id, mean, covariance, time, detection.radius, time, history=mean[None, :2].copy())
        )
        next_id += 1
    return Tracks(tuple(out), next_id, held)


def predicted_discs(tracks: Tracks, now: float, times: np.ndarray) -> np.ndarray:
    """float64[M, 3]: a disc (x, y, radius m, odometry frame) per confirmed moving track and instant of
    ``times`` (float[T], s after ``now``): where it is predicted to be then."""
    discs = [
        np.column_stack([track.predicted_path(now, times), np.full(len(times), track.radius)])
        for track in tracks.tracks
        if track.confirmed and track.moving
    ]
    return np.vstack(discs) if discs else np.zeros((0, 3))


def bumped(
    previous: Tracks,
    pose: Pose2,
    bearings: tuple[float, ...],
    time: float,
    robot_radius: float,
    config: TrackerConfig,
) -> Tracks:
    """The tracks with one standing track per bump (bearing rad, robot frame) the robot feels now,
    its body against the robot's (none where a track is already that near): something touches it
    there, seen or not. It lives as any track
    (:attr:`TrackerConfig.memory`), so the robot does not drive back into it when it falls silent."""
    out = list(previous.tracks)
    next_id = previous.next_id
    for bearing in bearings:
        heading = pose.theta + bearing
        reach = robot_radius + config.body_radius
        mean = np.array([pose.x + reach * math.cos(heading), pose.y + reach * math.sin(heading), 0.0, 0.0])
        if any(math.hypot(t.mean[0] - mean[0], t.mean[1] - mean[1]) < config.body_radius for t in out):
            continue  # felt already
        covariance = np.diag([0.01, 0.01, 0.01, 0.01])
        out.append(
            Track(
                next_id,
                mean,
                covariance,
                time,
                config.body_radius,
                time,
                hits=2,
                history=mean[None, :2].copy(),
            )
        )
        next_id += 1
    return Tracks(tuple(out), next_id, previous.readings_held)


def _moving(history: np.ndarray, mean: np.ndarray, config: TrackerConfig) -> bool:
    moved = float(np.hypot(*(history[-1] - history[0]))) if len(history) > 1 else 0.0
    return moved >= config.moving_distance or math.hypot(mean[2], mean[3]) >= config.moving_speed
