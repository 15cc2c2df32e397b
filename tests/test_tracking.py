"""Facts about tracking moving things (spinoza.mapping.tracking) and yielding to them
(spinoza.navigation.yielding), on tiny inputs with exact values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.geometry import Pose2
from spinoza.mapping import tracking
from spinoza.mapping.tracking import Detection, TrackerConfig, Tracks
from spinoza.navigation.control import Command
from spinoza.navigation.yielding import YieldConfig, guard, time_to_conflict

CONFIG = TrackerConfig()
ORIGIN = Pose2(0.0, 0.0, 0.0)


def test_a_reading_is_a_candidate_only_where_the_map_saw_free_space_all_around_it() -> None:
    seen_free = np.zeros((20, 20), dtype=np.uint8)
    seen_free[2:18, 2:18] = CONFIG.free_frames  # 0.1 m cells: seen free from 0.2 m to 1.8 m
    seen_free[10, 14] = 0  # one cell the map never saw free
    seen_free[15, 5] = CONFIG.free_frames - 1  # one seen free too few times (one over-long ray)
    points = np.array(
        [
            [0.55, 0.55],
            [1.45, 1.05],
            [0.25, 0.55],
            [0.75, 0.75],
            [0.75, 0.75],
            [0.55, 1.45],
            [0.55, 0.55],
            [0.55, 0.55],
        ]
    )
    ranges = np.array([1.0, 1.0, 1.0, 1.0, 4.0, 1.0, 0.4, 1.0])
    ok = np.array([True, True, True, False, True, True, True, True])
    support = np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.1])
    out = tracking.candidates(points, ranges, ok, support, seen_free, 0.1, (0.0, 0.0), CONFIG)
    # inside the free square; next to the unseen cell; against the square's edge; no reading; too
    # far; next to the cell seen free once too few; too near; held by too little surface
    assert out.tolist() == [True, False, False, False, False, False, False, False]


def test_a_cell_counts_the_frames_a_ray_lowered_it_up_to_255() -> None:
    previous = np.array([[0, 2, 255, 7]], dtype=np.uint8)
    before = np.array([[128, 98, 40, 0]], dtype=np.uint8)
    after = np.array([[98, 128, 10, 0]], dtype=np.uint8)  # lowered, raised, lowered at 255, at the floor
    assert tracking.count_seen_free(previous, before, after).tolist() == [[1, 2, 255, 7]]


def test_neighbouring_candidate_columns_form_one_detection_and_a_jump_splits_them() -> None:
    # columns 0-3 on a line 2 m ahead, 5 cm apart; column 4 jumps 1 m; columns 5-6 too few
    points = np.array(
        [[2.0, 0.0], [2.0, 0.05], [2.0, 0.10], [2.0, 0.15], [3.0, 0.2], [3.0, 0.25], [9.0, 9.0]]
    )
    ranges = np.hypot(points[:, 0], points[:, 1])
    is_candidate = np.array([True, True, True, True, True, True, False])
    detections = tracking.cluster(points, ranges, is_candidate, ORIGIN, CONFIG)
    assert len(detections) == 1
    d = detections[0]
    assert d.columns.tolist() == [0, 1, 2, 3]
    assert d.radius == CONFIG.body_radius  # 0.15 m wide: half of it is under the least body radius
    # the centre lies half the radius behind the points' mean, away from the robot
    mean = np.array([2.0, 0.075])
    expected = mean + CONFIG.body_radius / 2 * mean / np.hypot(*mean)
    assert d.center == pytest.approx(tuple(expected))


def detection(x: float, y: float, columns: tuple[int, ...] = (0, 1, 2)) -> Detection:
    return Detection((x, y), 0.2, math.hypot(x, y), np.array(columns, dtype=np.int64))


def test_a_walker_seen_for_four_frames_is_moving_at_its_speed_and_holds_its_readings() -> None:
    tracks = Tracks()
    for k in range(5):
        tracks = tracking.update(tracks, [detection(1.5 + 0.25 * k, 0.0)], 0.5 * k, ORIGIN, 4, CONFIG)
    (track,) = tracks.tracks
    assert track.hits == 5 and track.moving and not track.settled
    assert track.velocity[0] == pytest.approx(0.5, abs=0.1)  # 0.25 m every 0.5 s
    assert abs(track.velocity[1]) < 1e-9
    assert tracks.readings_held.tolist() == [True, True, True, False]  # a walker marks no cell


def test_a_thing_that_stands_settles_and_marks_the_map() -> None:
    tracks = Tracks()
    held = []
    for k in range(CONFIG.settle_frames + 1):
        tracks = tracking.update(tracks, [detection(2.0, 0.5)], 0.5 * k, ORIGIN, 3, CONFIG)
        held.append(bool(tracks.readings_held.any()))
    (track,) = tracks.tracks
    assert track.settled and not track.moving
    assert held == [False] * (CONFIG.settle_frames + 1)  # it never moved: its readings mark the map


def test_a_track_outside_the_view_is_remembered_for_its_memory_and_one_inside_is_dropped_when_missed() -> (
    None
):
    beside = tracking.update(Tracks(), [detection(0.0, 1.0)], 0.0, ORIGIN, 3, CONFIG)  # 90 deg: unseen
    ahead = tracking.update(Tracks(), [detection(2.0, 0.0)], 0.0, ORIGIN, 3, CONFIG)  # in the view
    frames = [0.5 * k for k in range(1, 6)]  # 0.5 .. 2.5 s
    alive_beside = []
    alive_ahead = []
    for t in frames:
        beside = tracking.update(beside, [], t, ORIGIN, 3, CONFIG)
        ahead = tracking.update(ahead, [], t, ORIGIN, 3, CONFIG)
        alive_beside.append(len(beside.tracks))
        alive_ahead.append(len(ahead.tracks))
    assert alive_beside == [1, 1, 1, 1, 0]  # memory 2 s: kept at 2.0 s, gone at 2.5 s
    assert alive_ahead == [1, 1, 0, 0, 0]  # misses_in_view 2: gone at the third miss


def test_a_bump_is_a_standing_track_against_the_robot_felt_once() -> None:
    pose = Pose2(1.0, 1.0, math.pi / 2)
    tracks = tracking.bumped(Tracks(), pose, (0.0,), 3.0, 0.2, CONFIG)
    tracks = tracking.bumped(tracks, pose, (0.0,), 3.05, 0.2, CONFIG)  # the same contact, felt again
    (track,) = tracks.tracks
    assert track.position == pytest.approx((1.0, 1.0 + 0.2 + CONFIG.body_radius))  # ahead: +y
    assert track.velocity == (0.0, 0.0) and track.confirmed and not track.settled


EXACT = YieldConfig(margin=0.15, sigmas=0.0)


def standing(x: float, y: float, vx: float = 0.0, vy: float = 0.0) -> Tracks:
    mean = np.array([x, y, vx, vy])
    track = tracking.Track(1, mean, np.eye(4) * 1e-6, 0.0, 0.15, 0.0, hits=2)
    return Tracks((track,), 2)


def test_the_time_to_conflict_is_when_the_discs_first_come_within_their_radii_and_margin() -> None:
    # reach 0.2 + 0.15 + 0.15 = 0.5 m: at 0.5 m/s the robot's centre is 0.5 m short of x = 1 after 1 s
    t = time_to_conflict(ORIGIN, 0.5, 0.0, standing(1.0, 0.0), 0.0, 0.2, EXACT)
    assert t == pytest.approx(1.1)
    assert math.isinf(time_to_conflict(ORIGIN, 0.0, 0.0, standing(1.0, 0.0), 0.0, 0.2, EXACT))
    # driving away from a body that touches it is no conflict; driving into it is one at once
    assert math.isinf(time_to_conflict(ORIGIN, 0.3, 0.0, standing(-0.35, 0.0), 0.0, 0.2, EXACT))
    assert time_to_conflict(ORIGIN, -0.3, 0.0, standing(-0.35, 0.0), 0.0, 0.2, EXACT) == 0.0


def test_the_guard_slows_stops_or_yields_and_leaves_a_clear_way_alone() -> None:
    go = Command(0.5, 0.0)
    assert guard(go, ORIGIN, standing(3.0, 0.0), 0.0, 0.2, EXACT).command == go  # 2.5 m: beyond 2 s
    slowed = guard(go, ORIGIN, standing(1.4, 0.0), 0.0, 0.2, EXACT)
    assert slowed.command.v == 0.25 and not slowed.yielding  # at half speed it stays clear for 2 s
    stopped = guard(go, ORIGIN, standing(0.8, 0.0), 0.0, 0.2, EXACT)
    assert stopped.command.v == 0.0 and stopped.command.blocked and not stopped.yielding
    # a walker coming head-on at 0.5 m/s: standing still conflicts too; without a map to escape to, stand
    walker = standing(1.3, 0.0, vx=-0.5)
    verdict = guard(go, ORIGIN, walker, 0.0, 0.2, EXACT)
    assert verdict.yielding and verdict.command.v == 0.0
    # a young track (one frame) and a settled one do not count
    young = Tracks((tracking.Track(1, np.array([1.0, 0.0, 0.0, 0.0]), np.eye(4), 0.0, 0.15, 0.0, hits=1),))
    assert guard(go, ORIGIN, young, 0.0, 0.2, EXACT).command == go


def test_only_confirmed_moving_tracks_have_predicted_discs_along_their_velocity() -> None:
    walking = tracking.Track(
        1, np.array([1.0, 2.0, 0.5, 0.0]), np.eye(4), 0.0, 0.25, 0.0, hits=3, moving=True
    )
    standing = tracking.Track(2, np.array([5.0, 5.0, 0.0, 0.0]), np.eye(4), 0.0, 0.2, 0.0, hits=3)
    young = tracking.Track(3, np.array([7.0, 7.0, 1.0, 0.0]), np.eye(4), 0.0, 0.2, 0.0, hits=1, moving=True)
    discs = tracking.predicted_discs(Tracks((walking, standing, young)), 1.0, np.array([0.0, 1.0]))
    # predicted from its stamp (0 s) to now (1 s) and 1 s on, at 0.5 m/s along x
    np.testing.assert_allclose(discs, [[1.5, 2.0, 0.25], [2.0, 2.0, 0.25]])
    assert tracking.predicted_discs(Tracks(), 0.0, np.array([0.0])).shape == (0, 3)
