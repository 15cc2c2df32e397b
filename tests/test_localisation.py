"""The localiser and its surface map (spinoza.mapping.localisation, spinoza.mapping.surfaces; issue
13), on a synthetic box room seen with exact ranges, and in the agent."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from conftest import FB, exact_readings, new_sim, room_ranges

from spinoza.geometry import Pose2
from spinoza.mapping import scan_match, surfaces
from spinoza.mapping.grid import BLOCKED_THRESHOLD, CLEAR_THRESHOLD, INITIAL_VALUE, STEP, GridConfig
from spinoza.mapping.localisation import LocalisationConfig, Localiser
from spinoza.mapping.surfaces import SurfaceMap

BOX = [("x", 0.1), ("x", 3.9), ("y", 0.1), ("y", 2.9)]  # a 4 x 3 m room's inner faces
BEARINGS = np.linspace(-0.7, 0.7, 128)


def frame(pose: Pose2, config: scan_match.MatchConfig) -> tuple[scan_match.Readings, np.ndarray]:
    """The exact readings of the box room from ``pose``, and their ranges."""
    ranges = room_ranges(pose, BEARINGS, BOX)
    return exact_readings(ranges, BEARINGS, config), ranges


def path(frames: int) -> list[Pose2]:
    """A loop round the room: forward 0.12 m and 12 degrees left per frame."""
    poses = [Pose2(1.0, 1.0, 0.0)]
    for _ in range(frames - 1):
        poses.append(poses[-1].compose(Pose2(0.12, 0.0, math.radians(12.0))))
    return poses


def test_a_reading_enters_its_cell_as_its_point_and_the_cell_forgets_it_once_seen_clear() -> None:
    config = GridConfig(resolution=0.05, max_range=2.0, footprint_radius=0.0)
    empty = SurfaceMap.empty((1.0, 0.5), config)
    pose = Pose2(0.025, 0.275, 0.0)
    bearing, valid = np.array([0.0]), np.array([True])
    once = surfaces.update(empty, pose, bearing, np.array([0.51]), valid, config)
    # the cell holding x = 0.536 (col 10, row 5) is marked; the cells the ray crossed before it stepped down
    assert once.evidence.values[5, 10] == INITIAL_VALUE + STEP
    assert (once.evidence.values[5, 1:10] == INITIAL_VALUE - STEP).all()
    assert once.points_near((0.5, 0.275), 0.2) == pytest.approx(np.array([[0.535, 0.275]]))
    twice = surfaces.update(once, pose, bearing, np.array([0.52]), valid, config)
    assert twice.points_near((0.5, 0.275), 0.2) == pytest.approx(np.array([[0.54, 0.275]]))  # the mean
    # rays that pass through the cell three times (188 down to 98): it turns clear and forgets its points
    cleared = twice
    for _ in range(3):
        cleared = surfaces.update(cleared, pose, bearing, np.array([0.9]), valid, config)
    assert cleared.evidence.values[5, 10] <= CLEAR_THRESHOLD
    assert cleared.sums[5, 10].tolist() == [0.0, 0.0, 0.0]
    assert len(cleared.points_near((0.5, 0.275), 0.1)) == 0
    assert once.evidence.values[5, 10] >= BLOCKED_THRESHOLD  # the map given in is unchanged


def test_the_unknown_cells_near_a_point_are_those_neither_clear_nor_blocked() -> None:
    config = GridConfig(resolution=0.05, max_range=2.0, footprint_radius=0.0)
    seen = surfaces.update(
        SurfaceMap.empty((1.0, 0.5), config),
        Pose2(0.025, 0.275, 0.0),
        np.array([0.0]),
        np.array([0.51]),
        np.array([True]),
        config,
    )
    unknown, corner, cell = seen.unknown_near((0.51, 0.285), 0.1)
    assert cell == 0.05
    # the cells holding (0.41 .. 0.61, 0.185 .. 0.385): rows 3-7, cols 8-12
    assert corner == pytest.approx((0.4, 0.15))
    assert unknown.shape == (5, 5)
    # row 5 is the ray's: clear up to col 9, the mark at col 10, never seen beyond
    assert unknown[2].tolist() == [False, False, False, True, True]
    assert unknown[[0, 1, 3, 4]].all()


def test_the_localiser_holds_the_pose_while_the_odometry_drifts() -> None:
    config = LocalisationConfig(match=scan_match.MatchConfig(max_range=3.0), surface_range=3.0)
    localiser = Localiser(config, 0.05, 0.0)
    truth = path(30)
    odometry = [truth[0]]
    for before, after in itertools.pairwise(truth):
        motion = before.between(after)  # the wheels over-read the turn by 8 %: a wrong wheelbase
        odometry.append(odometry[-1].compose(Pose2(motion.x, motion.y, motion.theta * 1.08)))
    errors, drifts = [], []
    for true, odom in zip(truth, odometry, strict=True):
        samples, ranges = frame(true, config.match)
        corrected = localiser.correct(odom, samples)
        localiser.map_surfaces(corrected, BEARINGS, ranges, np.isfinite(ranges))
        error = true.between(corrected)
        errors.append((math.hypot(error.x, error.y), abs(error.theta)))
        drift = true.between(odom)
        drifts.append(abs(drift.theta))
    worst = np.max(errors, axis=0)
    assert worst[0] < 0.05 and worst[1] < math.radians(1.5)
    assert drifts[-1] > math.radians(25.0)  # the odometry alone would be far off
    report = localiser.report()
    assert report.matched_frames >= 25 and report.frames == 30 and not report.lost


def test_a_kidnap_is_reported_lost_and_recovered_within_ten_frames() -> None:
    config = LocalisationConfig(match=scan_match.MatchConfig(max_range=3.0), surface_range=3.0)
    localiser = Localiser(config, 0.05, 0.0)
    odometry = path(45)
    # once round the room, the robot is moved 0.3 m and 10 degrees in its own frame, which the wheels
    # do not feel; then it drives on as before, past walls it has mapped
    at = 30
    jolted = odometry[at].compose(Pose2(0.3, 0.0, math.radians(10.0))).compose(odometry[at].inverse())
    truth = [pose if k < at else jolted.compose(pose) for k, pose in enumerate(odometry)]
    lost, recovered = [], None
    for k, (true, odom) in enumerate(zip(truth, odometry, strict=True)):
        samples, ranges = frame(true, config.match)
        corrected = localiser.correct(odom, samples)
        localiser.map_surfaces(corrected, BEARINGS, ranges, np.isfinite(ranges))
        lost.append(localiser.lost)
        error = true.between(corrected)
        close = math.hypot(error.x, error.y) < 0.05 and abs(error.theta) < math.radians(1.5)
        if k >= at and recovered is None and close:
            recovered = k
    assert not any(lost[:at]) and any(lost[at:])
    assert recovered is not None and recovered - at <= 10
    assert close and not lost[-1]  # and it stays found


def test_a_poor_frame_does_not_enter_the_surface_map() -> None:
    config = LocalisationConfig(match=scan_match.MatchConfig(max_range=3.0), surface_range=3.0)
    localiser = Localiser(config, 0.05, 0.0)
    pose = Pose2(1.0, 1.0, 0.0)
    for _ in range(3):
        samples, ranges = frame(pose, config.match)
        localiser.map_surfaces(localiser.correct(pose, samples), BEARINGS, ranges, np.isfinite(ranges))
    before = localiser.surfaces
    # a frame whose readings all lie 0.5 m short of every wall: nothing the map knows
    samples, ranges = frame(pose, config.match)
    short = ranges - 0.5
    bad = exact_readings(short, BEARINGS, config.match)
    predicted = localiser.T_map_odom.compose(pose)
    corrected = localiser.correct(pose, bad)
    assert localiser.last is not None and localiser.last.status == "poor"
    assert corrected == predicted  # the odometry's prediction stands
    localiser.map_surfaces(corrected, BEARINGS, short, np.isfinite(short))
    assert localiser.surfaces is before


def test_bad_localisation_configs_name_the_field() -> None:
    with pytest.raises(ValueError, match="lost_after"):
        LocalisationConfig(lost_after=0)
    with pytest.raises(ValueError, match="angular_per_metre"):
        LocalisationConfig(angular_per_metre=-1.0)


def test_the_agent_maps_at_the_corrected_pose_and_reports_its_localisation() -> None:
    sim, agent = new_sim(localisation=LocalisationConfig())
    from spinoza.sim.scenario import load_scenario

    sim.reset(load_scenario("lab"), seed=1)
    agent.start_exploring()
    for _ in range(100):  # 5 s, 10 frames
        sim.step()
    state = agent.state()
    assert state.localisation is not None and state.localisation.frames == agent.frames == 11
    composed = state.T_map_odom.compose(state.T_odom_robot)
    assert (state.T_map_robot.x, state.T_map_robot.y, state.T_map_robot.theta) == pytest.approx(
        (composed.x, composed.y, composed.theta)
    )
    assert agent.last is not None and agent.last.T_map_robot == agent.T_map_robot  # mapped there
    from spinoza import metrics

    account = metrics.Monitor().summary(sim)["localisation"]
    assert account == {
        "matched_frames": state.localisation.matched_frames,
        "frames": 11,
        "failures": 0,
        "lost": False,
    }
    off, agent_off = new_sim()
    off.reset(load_scenario("lab"), seed=1)
    assert agent_off.state().localisation is None
    assert agent_off.T_map_robot == agent_off.T_odom_robot


def test_fb_is_the_shipped_rigs() -> None:
    from spinoza.sim.render import RigConfig, make_rig

    rig = make_rig(RigConfig())
    assert rig.camera("ref").fx * rig.config.baseline == pytest.approx(FB, abs=0.01)


def test_turning_the_localiser_on_or_off_mid_run_does_not_move_the_pose() -> None:
    from spinoza.sim.scenario import REALISTIC_ODOMETRY, load_scenario

    sim, agent = new_sim()
    base = load_scenario("lab")
    sim.reset(
        base.model_copy(update={"robot": base.robot.model_copy(update={"odometry": REALISTIC_ODOMETRY})}),
        seed=2,
    )
    agent.start_exploring()
    for _ in range(60):
        sim.step()
    before = agent.T_map_robot
    agent.configure(dataclasses.replace(agent.config, localisation=LocalisationConfig()))
    assert agent.localiser is not None and agent.T_map_robot == before
    for _ in range(100):
        sim.step()
    corrected = agent.T_map_robot
    assert agent.T_map_odom != Pose2(0.0, 0.0, 0.0)  # it corrected something
    agent.configure(dataclasses.replace(agent.config, localisation=None))
    # off again: the correction so far is kept, so the pose stays where the map has it
    assert agent.localiser is None
    assert (agent.T_map_robot.x, agent.T_map_robot.y, agent.T_map_robot.theta) == pytest.approx(
        (corrected.x, corrected.y, corrected.theta)
    )


def test_a_run_with_the_localiser_is_the_same_run_for_the_same_seed() -> None:
    from spinoza.sim.scenario import REALISTIC_ODOMETRY, load_scenario

    base = load_scenario("lab")
    drifting = base.model_copy(
        update={"robot": base.robot.model_copy(update={"odometry": REALISTIC_ODOMETRY})}
    )
    runs = []
    for _ in range(2):
        sim, agent = new_sim(localisation=LocalisationConfig())
        sim.reset(drifting, seed=4)
        agent.start_exploring()
        poses = []
        for _ in range(200):  # 10 s, 20 frames
            sim.step()
            poses.append((agent.T_map_robot.x, agent.T_map_robot.y, agent.T_map_robot.theta))
        assert agent.localiser is not None and agent.localiser.matched_frames > 0
        runs.append(poses)
    assert runs[0] == runs[1]
