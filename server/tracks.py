"""The robot's tracks of moving things as plain values: the ``tracks`` of ``GET /api/state`` (and
``WS /api/stream``), which the dashboard and the viser view draw.

These are the robot's BELIEF, not the truth: what its tracker (:mod:`spinoza.mapping.tracking`)
made of its own planar maps, in the map frame (the frame of its map and path: the odometry frame
while the localiser is off). The true walkers are ``GET /api/world/movers``, marked as truth. Only
confirmed tracks are listed (seen in two frames at least; a single frame's detection may be
stereo's noise).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from spinoza.mapping.tracking import Track, Tracks

TRACKS_DESCRIPTION = (
    "The robot's belief, not the truth: the moving things its tracker follows from its own planar maps "
    "(map frame, as the map and the path), confirmed tracks only. The true walkers are "
    "GET /api/world/movers."
)
PREDICTION_TIMES = (0.5, 1.0, 1.5, 2.0)  # s after the state's time at which the centre is predicted
DIGITS = 3  # m, m/s, s: as the path is published


def _round(value: float) -> float:
    return round(float(value), DIGITS)


def track_json(track: Track, now: float) -> dict[str, Any]:
    """One track as plain JSON: ``id``; ``x``, ``y`` (m) its filtered centre at ``stamp`` (s, the last
    frame that updated it); ``vx``, ``vy`` (m/s); ``radius`` (m); ``moving``, ``settled``; and
    ``predicted``, its centre [x, y] (m) at each of :data:`PREDICTION_TIMES` after ``now`` (s)
    (:meth:`Track.predicted_path`: at its velocity, or where it stands when settled)."""
    x, y = track.position
    vx, vy = track.velocity
    predicted = track.predicted_path(now, np.asarray(PREDICTION_TIMES))
    return {
        "id": int(track.id),
        "x": _round(x),
        "y": _round(y),
        "vx": _round(vx),
        "vy": _round(vy),
        "radius": _round(track.radius),
        "moving": bool(track.moving),
        "settled": bool(track.settled),
        "stamp": _round(track.stamp),
        "predicted": [[_round(px), _round(py)] for px, py in predicted],
    }


def tracks_json(tracks: Tracks, now: float) -> list[dict[str, Any]]:
    """The confirmed tracks (:func:`track_json` each), in the tracker's order."""
    return [track_json(track, now) for track in tracks.tracks if track.confirmed]
