"""The wheel odometry sensor (spinoza.sim.odometry) and the agent's integration of its increments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import new_sim

from spinoza.geometry import Pose2
from spinoza.sim.odometry import WheelOdometry, unicycle_increment
from spinoza.sim.scenario import (
    REALISTIC_ODOMETRY,
    OdometrySpec,
    RobotSpec,
    ScenarioError,
    load_scenario,
    parse_scenario,
)


def integrate(start: Pose2, truth: list[Pose2], odometry: WheelOdometry) -> Pose2:
    pose = start
    for prev, now in itertools.pairwise(truth):
        pose = pose.compose(odometry.increment(prev, now))
    return pose


def test_noise_free_odometry_follows_the_true_motion_exactly() -> None:
    truth = [Pose2(1.0, 2.0, 0.3), Pose2(1.2, 2.1, 0.5), Pose2(1.1, 2.4, 1.4)]
    pose = integrate(truth[0], truth, WheelOdometry(OdometrySpec(), np.random.default_rng(0)))
    assert pose.x == pytest.approx(1.1) and pose.y == pytest.approx(2.4)
    assert pose.theta == pytest.approx(1.4)


def test_an_increment_is_the_motion_in_the_earlier_robot_frame() -> None:
    odometry = WheelOdometry(OdometrySpec(), np.random.default_rng(0))
    step = odometry.increment(Pose2(1.0, 1.0, np.pi / 2), Pose2(1.0, 1.5, np.pi / 2 + 0.1))
    assert (step.x, step.y, step.theta) == pytest.approx((0.5, 0.0, 0.1))


def test_noisy_odometry_drifts_and_is_repeatable_for_a_seed() -> None:
    def final(seed: int) -> Pose2:
        truth = [Pose2(0.05 * k, 0.0, 0.0) for k in range(101)]
        return integrate(
            truth[0],
            truth,
            WheelOdometry(RobotSpec(odometry_noise=(0.05, 0.05)).odometry_model, np.random.default_rng(seed)),
        )

    assert final(1) == final(1)
    assert final(1) != final(2)
    assert final(1).x != pytest.approx(5.0, abs=1e-9)


def drift(**errors: float) -> OdometrySpec:
    return OdometrySpec(model="drift", **errors)  # type: ignore[arg-type]


def straight(metres: float, steps: int) -> list[Pose2]:
    return [Pose2(metres * k / steps, 0.0, 0.0) for k in range(steps + 1)]


def test_a_wheel_mismatch_bends_a_straight_drive_by_the_umbmark_amount() -> None:
    e, b = 0.005, 0.34
    pose = integrate(
        Pose2(0, 0, 0), straight(1.0, 20), WheelOdometry(drift(wheel_mismatch=e), np.random.default_rng(0))
    )
    # the right wheel (diameter 1 + e/2) reads short, the left long: the estimate turns right
    expected = (1 / (1 + e / 2) - 1 / (1 - e / 2)) / b
    assert pose.theta == pytest.approx(expected, rel=1e-9)
    assert expected == pytest.approx(-e / b, rel=1e-4)
    assert pose.x == pytest.approx((1 / (1 + e / 2) + 1 / (1 - e / 2)) / 2, abs=1e-4)


def test_a_wheelbase_error_scales_a_turn_on_the_spot() -> None:
    spin = [Pose2(0.0, 0.0, 0.1 * k) for k in range(11)]
    pose = integrate(
        Pose2(0, 0, 0), spin, WheelOdometry(drift(wheelbase_error=0.02), np.random.default_rng(0))
    )
    assert pose.theta == pytest.approx(1.02, rel=1e-9)
    assert (pose.x, pose.y) == pytest.approx((0.0, 0.0), abs=1e-12)


def final_errors(model: OdometrySpec, steps: int, runs: int = 400) -> np.ndarray:
    """(x - 1, y, theta) after 1 m driven straight in ``steps`` increments, one row per seed."""
    out = []
    for seed in range(runs):
        pose = integrate(
            Pose2(0, 0, 0), straight(1.0, steps), WheelOdometry(model, np.random.default_rng(seed))
        )
        out.append((pose.x - 1.0, pose.y, pose.theta))
    return np.array(out)


def test_random_errors_grow_with_the_distance_not_with_the_control_rate() -> None:
    # sigma 0.02 m along, 0.01 m across and 2 degrees of heading after 1 m, at 10 and at 100 steps
    model = drift(translation=0.02, lateral=0.01, rotation_per_metre=np.radians(2.0))
    for steps in (10, 100):
        errors = final_errors(model, steps)
        sigma = errors.std(axis=0)
        assert sigma[0] == pytest.approx(0.02, rel=0.12)
        assert sigma[2] == pytest.approx(np.radians(2.0), rel=0.12)
        # across: the lateral term and the heading error's sideways drift (about 1/sqrt(3) of it)
        assert 0.01 < sigma[1] < 0.01 + np.radians(2.0) / np.sqrt(3) * 1.2
        assert np.abs(errors.mean(axis=0)[0]) < 3 * 0.02 / np.sqrt(400)  # zero-mean


def test_slip_reports_the_drives_motion_while_the_robot_touches_something() -> None:
    odometry = WheelOdometry(drift(slip=True), np.random.default_rng(0))
    stuck = Pose2(1.0, 1.0, 0.0)
    drive = unicycle_increment(0.4, 0.0, 0.05)
    step = odometry.increment(stuck, stuck, drive)
    assert (step.x, step.y, step.theta) == pytest.approx((0.02, 0.0, 0.0))
    # without contact (no drive given), the body's own motion
    assert odometry.increment(stuck, stuck).x == 0.0
    # without slip in the model, the body's motion even in contact
    assert WheelOdometry(drift(), np.random.default_rng(0)).increment(stuck, stuck, drive).x == 0.0


def test_a_unicycle_increment_is_its_arc() -> None:
    arc = unicycle_increment(0.5, np.pi, 1.0)  # half a circle of radius 0.5/pi
    assert (arc.x, arc.y, arc.theta) == pytest.approx((0.0, 1.0 / np.pi, np.pi))
    assert unicycle_increment(0.3, 0.0, 0.1) == Pose2(0.03, 0.0, 0.0)


def robot(**fields: object) -> dict[str, object]:
    return {"name": "r", "size": [4.0, 4.0], "robot": {"start": [1.0, 1.0, 0.0], **fields}}


def test_the_scenario_names_an_odometry_model_or_spells_its_errors() -> None:
    assert parse_scenario(robot()).robot.odometry_model.ideal
    assert parse_scenario(robot(odometry="ideal")).robot.odometry_model.ideal
    assert parse_scenario(robot(odometry="realistic")).robot.odometry_model == REALISTIC_ODOMETRY
    spelled = parse_scenario(robot(odometry={"model": "drift", "translation": 0.03, "wheel_mismatch": -0.01}))
    assert spelled.robot.odometry_model == drift(translation=0.03, wheel_mismatch=-0.01)
    older = parse_scenario(robot(odometry_noise=[0.02, 0.01])).robot.odometry_model
    assert older == drift(translation=0.02, rotation_per_radian=0.01)


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"odometry": "sloppy"}, "odometry"),
        ({"odometry": {"model": "ideal", "translation": 0.02}}, "translation"),
        ({"odometry": {"model": "drift", "wheel_mismatch": 0.2}}, "wheel_mismatch"),
        ({"odometry": {"model": "drift", "lateral": -0.01}}, "lateral"),
        ({"odometry": {"model": "drift", "wheelbase": 0}}, "wheelbase"),
        ({"odometry": {"model": "drift", "translation": 0.02}, "odometry_noise": [0.01, 0.0]}, "not both"),
        ({"odometry": {"model": "drift", "skid": 1}}, "skid"),
    ],
)
def test_a_bad_odometry_is_refused_with_what_is_wrong(fields: dict[str, object], named: str) -> None:
    with pytest.raises(ScenarioError, match=named):
        parse_scenario(robot(**fields))


def noisy_lab_run(seed: int, seconds: float = 15.0) -> tuple[list[Pose2], list[Pose2]]:
    """The odometry and true poses of `lab` explored with the realistic odometry, per control period."""
    scenario = load_scenario("lab")
    scenario = scenario.model_copy(
        update={"robot": scenario.robot.model_copy(update={"odometry": REALISTIC_ODOMETRY})}
    )
    sim, agent = new_sim()
    sim.reset(scenario, seed)
    agent.start_exploring()
    estimated, true = [], []
    assert sim.world is not None
    while sim.world.time < seconds:
        sim.step()
        estimated.append(agent.T_odom_robot)
        true.append(sim.T_world_robot)
    return estimated, true


def test_the_loop_with_drifting_odometry_is_repeatable_per_seed_and_drifts() -> None:
    first, true = noisy_lab_run(3)
    again, _ = noisy_lab_run(3)
    other, _ = noisy_lab_run(4)
    assert first == again
    assert first != other
    drift_m = [np.hypot(e.x - t.x, e.y - t.y) for e, t in zip(first, true, strict=True)]
    assert drift_m[-1] > 0.0 and max(drift_m) < 0.5  # it drifts, by a realistic amount over 15 s
