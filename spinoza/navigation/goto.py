"""Going to a goal that does not give up (DESIGN 3 "Planning"; Nav2's planner patience).

The paper's robot re-plans on every map update; so does :class:`GoalNavigator`, on every frame's
costmap. One frame without a plan proves little (a spurious reading beside the robot, a goal the
stereo has not yet seen clear), so the goal is reported unreachable only after
:attr:`GotoConfig.patience_frames` frames in a row have had no plan, and with the reason
(:class:`Unreachable`):

* ``goal_blocked``: the goal's cell is blocked, or closer to a blocked cell than the robot's body;
* ``goal_enclosed``: the goal is free, but walled off from the robot;
* ``robot_enclosed``: the robot is walled in (the cells it can reach are fewer than those around
  the goal).

A robot inside the inflated zone first leaves it down the distance gradient
(:func:`spinoza.navigation.escape.escape_multiplier`); a goal in the inflated zone but clear of the
robot's body is entered the same way (:func:`spinoza.navigation.escape.goal_region`).

Functional core over the costmap's arrays; the only state is the count of frames without a plan.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from spinoza.mapping.costmap import Costmap
from spinoza.navigation import escape, planning

Cell = tuple[int, int]


class Unreachable(StrEnum):
    """Why a goal was given up (the strings are the wire format)."""

    GOAL_BLOCKED = "goal_blocked"
    GOAL_ENCLOSED = "goal_enclosed"
    ROBOT_ENCLOSED = "robot_enclosed"


@dataclass(frozen=True)
class GotoConfig:
    """``patience_frames``: frames in a row without a plan before the goal is unreachable (>= 1);
    ``body_radius`` (m): the robot's own radius, how close to a blocked cell a goal may lie."""

    patience_frames: int = 6
    body_radius: float = 0.20

    def __post_init__(self) -> None:
        if not (isinstance(self.patience_frames, int) and self.patience_frames >= 1):
            raise ValueError(f"patience_frames must be an integer >= 1, not {self.patience_frames!r}")
        if not (isinstance(self.body_radius, int | float) and self.body_radius >= 0):
            raise ValueError(f"body_radius must be a number of metres >= 0, not {self.body_radius!r}")


@dataclass(frozen=True)
class GotoStep:
    """One re-plan: the ``plan`` (None: no path this frame), ``failures`` the frames in a row without
    one, and ``unreachable`` the reason once patience has run out (else None)."""

    plan: planning.Plan | None
    failures: int
    unreachable: Unreachable | None


def travel_multiplier(costmap: Costmap, start: Cell, goal: Cell | None, body_radius: float) -> np.ndarray:
    """The costmap's multiplier with the robot's way out of an inflated zone and, with a ``goal``, the
    way into an inflated goal made passable."""
    cfg = costmap.config.planner
    mult = escape.escape_multiplier(
        costmap.clearance, costmap.multiplier, costmap.blocked, start, cfg.robot_radius, cfg.alpha_max,
        cfg.resolution,
    )  # fmt: skip
    if goal is not None:
        mult = escape.goal_region(
            costmap.clearance, mult, costmap.blocked, goal, cfg.robot_radius, body_radius, cfg.alpha_max,
            cfg.resolution,
        )  # fmt: skip
    return mult


def why_unreachable(
    costmap: Costmap, multiplier: np.ndarray, start: Cell, goal: Cell, body_radius: float
) -> Unreachable:
    """The reason no path joins ``start`` and ``goal`` on ``multiplier`` (the module docstring)."""
    if costmap.blocked[goal] or costmap.clearance[goal] < body_radius or not np.isfinite(multiplier[goal]):
        return Unreachable.GOAL_BLOCKED
    res = costmap.config.planner.resolution
    around_robot = np.isfinite(planning.wavefront(multiplier, [start], res)).sum()
    around_goal = np.isfinite(planning.wavefront(multiplier, [goal], res)).sum()
    return Unreachable.ROBOT_ENCLOSED if around_robot < around_goal else Unreachable.GOAL_ENCLOSED


class GoalNavigator:
    """Re-plans to one goal every frame and gives up only after its patience (module docstring)."""

    def __init__(self, goal: Cell, config: GotoConfig) -> None:
        self.goal = goal
        self.config = config
        self.failures = 0

    def replan(self, costmap: Costmap, start: Cell, new_frame: bool = True) -> GotoStep:
        """The plan from the robot's cell ``start`` on this frame's costmap; a failure counts towards
        the patience only on a ``new_frame`` (not when the goal was just set on the same map)."""
        mult = travel_multiplier(costmap, start, self.goal, self.config.body_radius)
        plan = None
        if not costmap.blocked[self.goal]:
            plan = planning.plan_on(costmap.clearance, mult, start, self.goal, costmap.resolution)
        if plan is not None:
            self.failures = 0
            return GotoStep(plan, 0, None)
        self.failures += int(new_frame)
        reason = None
        if self.failures >= self.config.patience_frames:
            reason = why_unreachable(costmap, mult, start, self.goal, self.config.body_radius)
        return GotoStep(None, self.failures, reason)
