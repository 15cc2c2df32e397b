"""Goals that do not give up, measured: fixed sets of seeded random goals on every static lab-scale
world (:func:`static_worlds`).

For each world, :func:`goal_set` draws ``count`` points of free floor with a seeded generator: each at
least :data:`GOAL_CLEARANCE` from any wall or obstacle, at most :data:`GOAL_REACH` from the robot's
start, and on floor the robot can reach from its start (the truth raster's reachable free cells).
:func:`run_goal` drives a fresh simulation from the start pose to one goal and reports how it
ended; :func:`bench_goals` runs the whole set of every world (``spinoza bench goals``), which the
slow test ``tests/test_goals.py`` also asserts; ``make test`` runs a few of each.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from spinoza import metrics
from spinoza.agent import Mode
from spinoza.sim.scenario import Scenario, load_scenario, shipped_scenarios
from spinoza.sim.world import World
from spinoza.simulation import Simulation

GOAL_CLEARANCE = 0.3  # m from any obstacle
GOAL_REACH = 6.0  # m from the start, at most
GOAL_COUNT = 30
GOAL_SEED = 2026
GOAL_TIME_LIMIT = 240.0  # s of simulated time per goal


@dataclass(frozen=True)
class GoalRun:
    """How one goal ended: ``status`` (``reached``, ``unreachable`` or ``moving`` at the time limit),
    the ``reason`` if unreachable, contacts, simulated time (s) and the true distance left (m)."""

    world: str
    goal: tuple[float, float]
    status: str
    reason: str | None
    collisions: int
    sim_time: float
    distance_left: float


def static_worlds() -> list[str]:
    """The shipped lab-scale worlds where nothing moves (no movers, no events): the building-scale
    ones (:attr:`~spinoza.sim.scenario.Scenario.building_scale`) are left out, as from the other
    lab-scale loops: each goal there would set up a whole building's simulation for a goal at most
    :data:`GOAL_REACH` m from the start."""
    return [
        name
        for name in shipped_scenarios()
        if (scenario := load_scenario(name)).static and not scenario.building_scale
    ]


def goal_set(scenario: Scenario, count: int = GOAL_COUNT, seed: int = GOAL_SEED) -> list[tuple[float, float]]:
    """``count`` seeded goals on reachable free floor (module docstring)."""
    world = World(scenario)
    resolution = scenario.grid_resolution
    truth = world.raster(resolution)
    x0, y0 = scenario.robot.start[0], scenario.robot.start[1]
    start = (int(y0 / resolution), int(x0 / resolution))
    reachable = metrics.reachable_free(truth, start, scenario.robot.radius, resolution)
    rng = np.random.default_rng(seed)
    width, height = scenario.size
    goals: list[tuple[float, float]] = []
    for _ in range(10000 * count):
        x, y = float(rng.uniform(0.0, width)), float(rng.uniform(0.0, height))
        if math.hypot(x - x0, y - y0) > GOAL_REACH:
            continue
        row, col = int(y / resolution), int(x / resolution)
        if not reachable[row, col] or world.clearance((x, y), GOAL_CLEARANCE) < GOAL_CLEARANCE:
            continue
        goals.append((round(x, 3), round(y, 3)))
        if len(goals) == count:
            break
    return goals


def run_goal(scenario: Scenario, goal: tuple[float, float], limit: float = GOAL_TIME_LIMIT) -> GoalRun:
    """Drive from the start to ``goal`` in a fresh simulation (the scenario's seed)."""
    sim = Simulation.with_agent()
    sim.reset(scenario)
    agent, world = sim.agent, sim.world
    assert agent is not None and world is not None
    sim.set_goal(*goal)
    while agent.mode == Mode.GOTO and world.time < limit:
        sim.step()
    pose = world.robot_pose()
    return GoalRun(
        world=scenario.name,
        goal=goal,
        status=str(agent.status),
        reason=None if agent.unreachable is None else str(agent.unreachable),
        collisions=world.collisions,
        sim_time=round(world.time, 2),
        distance_left=round(math.hypot(goal[0] - pose.x, goal[1] - pose.y), 3),
    )


def bench_goals(frames: int = 0, worlds: list[str] | None = None, count: int = GOAL_COUNT) -> dict[str, Any]:
    """Every goal of every static world's set; per world the goals reached, the contacts, the mean
    simulated time to a goal, and every goal that was not reached. ``frames`` is unused (the bench
    command's common argument)."""
    names = static_worlds() if worlds is None else worlds
    results: dict[str, Any] = {}
    with tqdm(total=count * len(names), unit="goal", desc="goals", leave=False) as bar:
        for name in names:
            scenario = load_scenario(name)
            runs = []
            for goal in goal_set(scenario, count):
                runs.append(run_goal(scenario, goal))
                bar.update(1)
            reached = [r for r in runs if r.status == "reached"]
            results[name] = {
                "goals": len(runs),
                "reached": len(reached),
                "collisions": sum(r.collisions for r in runs),
                "mean_sim_time_s": round(float(np.mean([r.sim_time for r in reached])), 1)
                if reached
                else None,
                "not_reached": [asdict(r) for r in runs if r.status != "reached"],
            }
    return results
