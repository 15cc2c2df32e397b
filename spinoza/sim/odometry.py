"""The wheel odometry sensor (DESIGN 3, "Control and odometry"): what the robot's encoders report.

Each control period the simulation hands the agent the motion increment between two true poses,
expressed in the earlier pose's frame (``T_prev_now``), as a differential-drive base's encoders
would report it under the scenario's error model (:class:`~spinoza.sim.scenario.OdometrySpec`;
ideal by default, the paper's assumption). The agent integrates the increments into its own
``T_odom_robot``; it never sees the true poses this model reads.

The ``drift`` model, per increment of true forward motion ``f``, sideways ``l`` and turn ``dtheta``:

1. **Systematic** (Borenstein and Feng's UMBmark terms). The wheels travel ``s -+ (b / 2) dtheta``
   (``s = f``, ``b`` the true wheelbase, ``b_nominal (1 + wheelbase_error)``); the encoders read each
   wheel's travel through the nominal diameter, so the right wheel's reads ``1 / (1 + e / 2)`` of it
   and the left's ``1 / (1 - e / 2)`` (``e = wheel_mismatch``, the diameters ``D (1 +- e / 2)``). The
   odometry then takes their mean as the distance and their difference over ``b_nominal`` as the
   turn: driving straight, a mismatch bends the estimate by about ``-e / b_nominal`` rad per metre;
   turning, a wheelbase error scales the turn by ``1 + wheelbase_error``.
2. **Random**: zero-mean Gaussian errors whose variance grows with the distance ``|f|`` (and the
   turn ``|dtheta|``): along the way ``translation^2 |f|``, across it ``lateral^2 |f|``, on the heading
   ``rotation_per_metre^2 |f| + rotation_per_radian^2 |dtheta|``. After ``d`` metres the sigma is
   ``translation sqrt(d)`` whatever the control rate.
3. **Slip** (``slip``): while the robot touches something, the wheels report the motion the drive
   gave them (the commanded velocity within the base's limits, times the period), not the body's.
"""

from __future__ import annotations

import math

import numpy as np

from spinoza.geometry import Pose2, unicycle_arc, wrap_angle
from spinoza.sim.scenario import OdometrySpec


class WheelOdometry:
    """Motion increments from true poses under an :class:`OdometrySpec` (deterministic per rng)."""

    def __init__(self, model: OdometrySpec, rng: np.random.Generator) -> None:
        self.model = model
        self._rng = rng

    def increment(self, T_world_prev: Pose2, T_world_now: Pose2, drive: Pose2 | None = None) -> Pose2:
        """The measured motion ``T_prev_now`` (m, rad) between two true poses. ``drive``: the motion
        the drive gave the wheels over the period (robot frame), when the robot touches something
        (used with ``slip``)."""
        motion = T_world_prev.between(T_world_now)
        if self.model.ideal:
            return Pose2(motion.x, motion.y, wrap_angle(motion.theta))
        if self.model.slip and drive is not None:
            motion = drive
        return self._drift(motion.x, motion.y, wrap_angle(motion.theta))

    def _drift(self, forward: float, left: float, dtheta: float) -> Pose2:
        m = self.model
        half = m.wheelbase * (1.0 + m.wheelbase_error) / 2.0
        right_wheel = (forward + half * dtheta) / (1.0 + m.wheel_mismatch / 2.0)
        left_wheel = (forward - half * dtheta) / (1.0 - m.wheel_mismatch / 2.0)
        distance = (right_wheel + left_wheel) / 2.0
        turn = (right_wheel - left_wheel) / m.wheelbase
        scale = distance / forward if forward != 0.0 else 1.0
        along, across = abs(forward), abs(dtheta)
        rng = self._rng
        return Pose2(
            forward * scale + m.translation * math.sqrt(along) * rng.standard_normal(),
            left * scale + m.lateral * math.sqrt(along) * rng.standard_normal(),
            turn
            + math.sqrt(m.rotation_per_metre**2 * along + m.rotation_per_radian**2 * across)
            * rng.standard_normal(),
        )


def unicycle_increment(v: float, w: float, dt: float) -> Pose2:
    """The motion ``T_prev_now`` of the unicycle ``(v m/s, w rad/s)`` over ``dt`` s (an arc)."""
    ((x, y),) = unicycle_arc(Pose2(0.0, 0.0, 0.0), v, w, np.array([dt]))
    return Pose2(float(x), float(y), w * dt)
