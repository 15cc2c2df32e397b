"""Safety among moving things: time to collision from the tracks, and yielding (issue "A dynamic world").

Every control period, :func:`guard` takes the follower's command and the tracks
(:mod:`spinoza.mapping.tracking`) and keeps the fastest forward speed among ``v``, ``v/2`` and 0 whose
motion over :attr:`YieldConfig.horizon` keeps the robot's disc clear of every track's predicted
disc. A disc's radius is the track's body radius plus :attr:`YieldConfig.margin` plus
:attr:`YieldConfig.sigmas` of its predicted position's standard deviation, so a track not seen for
a while (outside the view) takes more room. The turn rate is kept: a disc turning in place closes
in on nothing. When even standing still conflicts, a walker is closing in on the robot: it yields,
by the escape (forward at up to :attr:`YieldConfig.escape_speed`, or backward too with
:attr:`YieldConfig.backward`, straight or turning)
that puts the first conflict farthest off and keeps to cells the map has seen and the robot may
stand on, or by standing still when none does better.

The robot's predicted motion is the unicycle at the command's ``(v, w)``; a track's, its constant
velocity (a settled one stands). Units: metres, seconds, radians; points in the odometry frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from spinoza.geometry import Pose2, unicycle_arc
from spinoza.mapping.costmap import Costmap
from spinoza.mapping.tracking import Tracks
from spinoza.navigation.control import Command
from spinoza.validation import require_non_negative, require_positive


@dataclass(frozen=True)
class YieldConfig:
    """``horizon`` (s) and ``step`` (s) of the prediction; ``margin`` (m) kept between the discs;
    ``sigmas``: how many standard deviations of a track's predicted position widen its disc;
    ``max_sigma`` (m): the most a disc is widened by; ``escape_speed`` (m/s, 0 off): the fastest
    escape when yielding; ``backward``: escapes may back off too. Off: the cameras do not see
    behind the robot, and backing off into walkers there it never saw was 4 of `crowd`'s contacts
    over seeds 1-20 and one of `people`'s; forward only, `people` seeds 1-20 had 4 contacts on 3
    seeds (5 on 4 with it) and `crowd` seeds 1-10 11 on 5 (16 on 6)."""

    horizon: float = 2.0
    step: float = 0.1
    margin: float = 0.15
    sigmas: float = 1.0
    max_sigma: float = 0.25
    escape_speed: float = 0.3
    backward: bool = False

    def __post_init__(self) -> None:
        require_positive({"horizon": self.horizon, "step": self.step}, "number of seconds")
        require_non_negative(
            {
                "margin": self.margin,
                "sigmas": self.sigmas,
                "max_sigma": self.max_sigma,
                "escape_speed": self.escape_speed,
            }
        )

    def times(self) -> np.ndarray:
        """float64[T]: the prediction's instants, s from now (0 to the horizon)."""
        return np.arange(0.0, self.horizon + 1e-9, self.step)


@dataclass(frozen=True)
class Verdict:
    """What :func:`guard` decided: the ``command`` to send; ``yielding`` when standing still (or
    escaping) because a track closes in."""

    command: Command
    yielding: bool


@dataclass(frozen=True)
class _Discs:
    """The tracks' predicted discs at the prediction's ``times`` (float64[T], s from now):
    ``centres`` float64[K, T, 2] (m) and ``reach`` float64[K] (m, centre to centre at which a
    track's disc touches the robot's, margin and widening included)."""

    times: np.ndarray
    centres: np.ndarray
    reach: np.ndarray


def _discs(tracks: Tracks, now: float, robot_radius: float, config: YieldConfig) -> _Discs:
    times = config.times()
    centres = [track.predicted_path(now, times) for track in tracks.tracks]
    reach = [
        robot_radius
        + track.radius
        + config.margin
        + min(config.sigmas * track.position_sigma(now), config.max_sigma)
        for track in tracks.tracks
    ]
    return _Discs(times, np.array(centres).reshape(-1, len(times), 2), np.array(reach, dtype=float))


def _first_conflict(robot: np.ndarray, discs: _Discs) -> float:
    """s until the robot's path (float[T, 2] at ``discs.times``) first overlaps a disc while the two
    close in; inf when it never does."""
    first = math.inf
    for centres, reach in zip(discs.centres, discs.reach, strict=True):
        separation = np.hypot(*(robot - centres).T)
        # a conflict: the discs overlap and close in (moving apart from a touching body is no conflict)
        closing = np.append(np.diff(separation) < -1e-6, False)
        overlap = np.flatnonzero((separation < reach) & closing)
        if overlap.size:
            first = min(first, float(discs.times[overlap[0]]))
    return first


def time_to_conflict(
    pose: Pose2, v: float, w: float, tracks: Tracks, now: float, robot_radius: float, config: YieldConfig
) -> float:
    """s until the robot's disc under ``(v, w)`` first overlaps a track's widened disc while the two
    close in (module docstring); 0 when they do now, inf when not within the horizon."""
    discs = _discs(tracks, now, robot_radius, config)
    return _first_conflict(unicycle_arc(pose, v, w, discs.times), discs)


def _statically_free(trajectory: np.ndarray, costmap: Costmap, reach: float) -> bool:
    """Every point of ``trajectory`` (float[T, 2], m; its first is the robot's centre now) is a cell
    the robot may stand on (a finite multiplier) that the map has seen, and it closes in on no
    short-term reading within ``reach`` (m) of it: the readings remembered behind and beside the
    robot (:class:`spinoza.mapping.costmap.ShortTermLayer`) bound an escape as the map does."""
    for x, y in trajectory:
        cell = costmap.world_to_cell(float(x), float(y))
        if not math.isfinite(costmap.multiplier[cell]) or costmap.unknown[cell]:
            return False
    length = float(np.hypot(*(trajectory[-1] - trajectory[0])))
    distance = costmap.short_term.distances(trajectory, reach + length)  # [T, K]
    if distance.shape[1] == 0:
        return True
    closer = distance[1:] < distance[0]
    return not bool(np.any(closer & (distance[1:] < reach)))


def guard(
    command: Command,
    pose: Pose2,
    tracks: Tracks,
    now: float,
    robot_radius: float,
    config: YieldConfig,
    costmap: Costmap | None = None,
) -> Verdict:
    """The command with its forward speed cut to what the tracks allow, or an escape (module
    docstring). Only confirmed tracks that are not settled count (a settled one is in the map).
    Counting only those known to move saves `maze` the 30 s it yields to static surfaces taken for
    tracks, but left 3 and 1 robot-caused contacts on `people` seeds 1 and 2 (0 and 1 this way).

    ``costmap``: where the escapes may go (cells the robot may stand on that the map has seen); None
    allows no escape."""
    counted = Tracks(tuple(t for t in tracks.tracks if t.confirmed and not t.settled))
    discs = _discs(counted, now, robot_radius, config)

    def conflict(v: float, w: float) -> tuple[float, np.ndarray]:
        path = unicycle_arc(pose, v, w, discs.times)
        return _first_conflict(path, discs), path

    if math.isinf(conflict(command.v, command.w)[0]):
        return Verdict(command, False)
    for v in (command.v / 2.0, 0.0) if command.v > 0 else (0.0,):
        if math.isinf(conflict(v, command.w)[0]):
            return Verdict(replace(command, v=v, blocked=command.blocked or v == 0.0), False)
    # even standing still a track reaches the robot within the horizon: it closes in; yield, by the
    # escape that puts the conflict farthest off (standing still when none does better)
    best_time, best = conflict(0.0, command.w)[0], replace(command, v=0.0, blocked=True)
    if costmap is not None and config.escape_speed > 0:
        for v, w in _escapes(config.escape_speed, config.backward):
            t, path = conflict(v, w)
            reach = robot_radius + config.margin
            if t > best_time + config.step / 2 and _statically_free(path, costmap, reach):
                best_time, best = t, Command(v, w, blocked=True)
    return Verdict(best, True)


def _escapes(speed: float, backward: bool) -> list[tuple[float, float]]:
    """The escape motions, the preferred first: forward before backward, straight before turning."""
    turns = (0.0, 0.5, -0.5, 1.0, -1.0)
    speeds = (speed, speed / 2, -speed / 2, -speed) if backward else (speed, speed / 2)
    return [(v, w) for v in speeds for w in turns]
