"""The wheel odometry sensor (DESIGN 3, "Control and odometry"): what the robot's encoders report.

Each control period the simulation hands the agent the motion increment between two true poses,
expressed in the earlier pose's frame (``T_prev_now``), corrupted by zero-mean noise proportional to
the distance and angle moved (the scenario's ``odometry_noise``; zero by default, the paper's
assumption). The agent integrates the increments into its own ``T_odom_robot``; it never sees the
true poses this model reads.
"""

from __future__ import annotations

import math

import numpy as np

from spinoza.geometry import Pose2, wrap_angle


class WheelOdometry:
    """Noisy motion increments from true poses (deterministic per rng).

    ``noise`` = (sigma_translation per metre, sigma_rotation per radian), from the scenario.
    """

    def __init__(self, noise: tuple[float, float], rng: np.random.Generator) -> None:
        self.noise = noise
        self._rng = rng

    def increment(self, T_world_prev: Pose2, T_world_now: Pose2) -> Pose2:
        """The measured motion ``T_prev_now`` (m, rad) between two true poses."""
        motion = T_world_prev.between(T_world_now)
        forward, left = motion.x, motion.y
        dtheta = wrap_angle(motion.theta)
        sigma_t, sigma_r = self.noise
        if sigma_t > 0 or sigma_r > 0:
            dist = math.hypot(forward, left)
            forward += self._rng.normal(0.0, sigma_t * dist) if sigma_t > 0 else 0.0
            dtheta += self._rng.normal(0.0, sigma_r * abs(dtheta) + 1e-12) if sigma_r > 0 else 0.0
        return Pose2(forward, left, dtheta)
