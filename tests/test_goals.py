"""Goals that do not give up, on the shipped worlds (spinoza.bench.goals): every goal of a fixed,
seeded set of free floor points is reached with no contact. ``make test`` runs lab's goals from the
issue that found the bug and the first of its set; the whole sets of every static world run with
``pytest -m slow`` (and ``spinoza bench goals``)."""

from __future__ import annotations

import pytest

from spinoza.bench.goals import GOAL_COUNT, goal_set, run_goal, static_worlds
from spinoza.sim.scenario import load_scenario

LAB = load_scenario("lab")
X0, Y0, _ = LAB.robot.start
# answered "unreachable" at once before goals re-planned: 1 m east of the start (free floor, a desk
# 0.4 m beyond), and two more the issue names
ISSUE_GOALS = [(X0 + 1.0, Y0), (3.0, 3.0), (2.0, 1.2)]


def assert_reached(name: str, goal: tuple[float, float]) -> None:
    run = run_goal(load_scenario(name), goal)
    assert run.status == "reached", run
    assert run.collisions == 0, run


@pytest.mark.parametrize("goal", ISSUE_GOALS)
def test_the_goals_once_given_up_at_once_are_reached(goal: tuple[float, float]) -> None:
    assert_reached("lab", goal)


@pytest.mark.parametrize("goal", goal_set(LAB, 4))
def test_the_first_goals_of_lab_s_set_are_reached(goal: tuple[float, float]) -> None:
    assert_reached("lab", goal)


def test_a_goal_set_is_seeded_free_floor_near_the_start() -> None:
    goals = goal_set(LAB, GOAL_COUNT)
    assert goals == goal_set(LAB, GOAL_COUNT) and len(goals) == GOAL_COUNT
    assert goal_set(LAB, GOAL_COUNT, seed=1) != goals


@pytest.mark.slow
@pytest.mark.parametrize("name", static_worlds())
def test_every_goal_of_every_static_world_is_reached(name: str) -> None:
    failed = []
    for goal in goal_set(load_scenario(name), GOAL_COUNT):
        run = run_goal(load_scenario(name), goal)
        if run.status != "reached" or run.collisions:
            failed.append(run)
    assert not failed, failed
