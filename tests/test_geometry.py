"""Shared plane geometry (spinoza.geometry): Pose2's algebra and the one angle wrap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from spinoza.geometry import Pose2, wrap_angle


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (math.pi, math.pi),
        (-math.pi, math.pi),
        (3 * math.pi, math.pi),
        (-20.45, -20.45 + 6 * math.pi),
    ],
)
def test_wrap_angle_lands_in_minus_pi_exclusive_to_pi_inclusive(angle: float, wrapped: float) -> None:
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert -math.pi < wrap_angle(angle) <= math.pi


def test_a_pose_composed_with_its_inverse_is_the_identity() -> None:
    T = Pose2(1.5, -2.0, 2.8)
    for product in (T.compose(T.inverse()), T.inverse().compose(T)):
        assert (product.x, product.y, wrap_angle(product.theta)) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_apply_maps_points_of_the_inner_frame_to_the_outer_one() -> None:
    T_world_robot = Pose2(1.0, 2.0, math.pi / 2)
    points = T_world_robot.apply(np.array([[1.0, 0.0], [0.0, 1.0]]))
    np.testing.assert_allclose(points, [[1.0, 3.0], [0.0, 2.0]], atol=1e-12)
    back = T_world_robot.inverse().apply(points)
    np.testing.assert_allclose(back, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)


def test_between_is_the_other_pose_seen_from_this_one() -> None:
    a, b = Pose2(1.0, 1.0, 0.5), Pose2(-2.0, 3.0, -1.0)
    T_a_b = a.between(b)
    c = a.compose(T_a_b)
    assert (c.x, c.y, c.theta) == pytest.approx((b.x, b.y, b.theta))


def test_wrapped_keeps_the_position_and_wraps_the_heading() -> None:
    assert Pose2(1.0, 2.0, -20.45).wrapped() == Pose2(1.0, 2.0, wrap_angle(-20.45))
