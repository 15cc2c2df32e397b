"""The wheel odometry sensor (spinoza.sim.odometry) and the agent's integration of its increments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from spinoza.geometry import Pose2
from spinoza.sim.odometry import WheelOdometry


def integrate(start: Pose2, truth: list[Pose2], odometry: WheelOdometry) -> Pose2:
    pose = start
    for prev, now in itertools.pairwise(truth):
        pose = pose.compose(odometry.increment(prev, now))
    return pose


def test_noise_free_odometry_follows_the_true_motion_exactly() -> None:
    truth = [Pose2(1.0, 2.0, 0.3), Pose2(1.2, 2.1, 0.5), Pose2(1.1, 2.4, 1.4)]
    pose = integrate(truth[0], truth, WheelOdometry((0.0, 0.0), np.random.default_rng(0)))
    assert pose.x == pytest.approx(1.1) and pose.y == pytest.approx(2.4)
    assert pose.theta == pytest.approx(1.4)


def test_an_increment_is_the_motion_in_the_earlier_robot_frame() -> None:
    odometry = WheelOdometry((0.0, 0.0), np.random.default_rng(0))
    step = odometry.increment(Pose2(1.0, 1.0, np.pi / 2), Pose2(1.0, 1.5, np.pi / 2 + 0.1))
    assert (step.x, step.y, step.theta) == pytest.approx((0.5, 0.0, 0.1))


def test_noisy_odometry_drifts_and_is_repeatable_for_a_seed() -> None:
    def final(seed: int) -> Pose2:
        truth = [Pose2(0.05 * k, 0.0, 0.0) for k in range(101)]
        return integrate(truth[0], truth, WheelOdometry((0.05, 0.05), np.random.default_rng(seed)))

    assert final(1) == final(1)
    assert final(1) != final(2)
    assert final(1).x != pytest.approx(5.0, abs=1e-9)
