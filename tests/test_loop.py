"""Facts about the closed loop (spinoza.simulation over spinoza.agent): goals, exploration, safety,
determinism."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import explore, new_sim, run

from spinoza.agent import Mode
from spinoza.mapping import grid
from spinoza.navigation import planning
from spinoza.sim.scenario import load_scenario, shipped_scenarios
from spinoza.simulation import Simulation, SimulationConfig

# lab-scale only: exploring a building-scale world to the end takes thousands of simulated seconds
STATIC_WORLDS = [
    name
    for name in shipped_scenarios()
    if (scenario := load_scenario(name)).static and not scenario.building_scale
]


@pytest.fixture(scope="module")
def lab_exploration() -> tuple[Simulation, dict[str, object]]:
    return explore("lab")


def test_lab_is_explored_accurately_without_collision(
    lab_exploration: tuple[Simulation, dict[str, object]],
) -> None:
    _, summary = lab_exploration
    assert summary["status"] == "explored"
    assert summary["explored_fraction"] >= 0.95  # type: ignore[operator]
    assert summary["map_accuracy"] >= 0.95  # type: ignore[operator]
    assert summary["collisions"] == 0


def test_exploration_ends_with_a_report_of_what_is_left(
    lab_exploration: tuple[Simulation, dict[str, object]],
) -> None:
    sim, summary = lab_exploration
    report = summary["unknown_left"]
    assert isinstance(report, dict)
    assert sim.agent is not None
    unknown = int(np.sum(sim.agent.classes() == grid.UNKNOWN))
    assert report["unknown_cells"] == unknown
    parts = sum(report[k] for k in ("too_close_to_obstacles", "enclosed", "unobservable", "too_small"))
    assert parts == unknown


# stripes has blank walls by design: what stereo cannot see stays unknown (and is reported)
MIN_EXPLORED = {"stripes": 0.75}


@pytest.mark.parametrize("name", [n for n in STATIC_WORLDS if n != "lab"])
def test_every_static_world_explores_without_collision(name: str) -> None:
    _, summary = explore(name)
    assert summary["status"] == "explored"
    assert summary["explored_fraction"] >= MIN_EXPLORED.get(name, 0.95)  # type: ignore[operator]
    assert summary["collisions"] == 0


def test_office_with_another_seed_is_explored_without_collision() -> None:
    # seed 1 once stood still for ever: its path passed readings inside the safety stop's corridor,
    # which is wider than the radius the planner kept (AgentConfig.clearance_margin)
    sim, agent = new_sim()
    sim.reset(load_scenario("office"), 1)
    agent.start_exploring()
    summary = run(sim, 900.0).summary(sim)
    assert summary["status"] == "explored"
    assert summary["explored_fraction"] >= 0.95  # type: ignore[operator]
    assert summary["collisions"] == 0


def test_the_planner_keeps_the_clearance_margin_beyond_the_robot_radius() -> None:
    sim, agent = new_sim(clearance_margin=0.07)
    sim.reset(load_scenario("lab"))
    planner = agent.stages.planner
    assert planner.robot_radius == pytest.approx(0.2 + 0.07)
    # a wall with a gap of 9 cells: o = 0.25 m at its middle, enough for the radius, not the margin
    blocked = np.zeros((30, 30), dtype=bool)
    blocked[:, 15] = True
    blocked[10:19, 15] = False
    bare = dataclasses.replace(planner, robot_radius=0.2)
    assert planning.plan(blocked, (14, 2), (14, 27), bare) is not None
    assert planning.plan(blocked, (14, 2), (14, 27), planner) is None


# Seeds on which the robot itself still touches a walker, measured with the defaults (README, "Moving
# things"): what it does there, so that a fix shows as an unexpected pass
PEOPLE_CONTACTS = {
    4: "2 contacts: braking (drive 0.13 m/s towards it) from a walker at -30 degrees that came within "
    "stereo's nearest range; driving on while turning beside one at -51 degrees",
    6: "1 contact: driving on at 0.5 m/s while turning (-0.14 rad/s) (measured at 9833325)",
    8: "1 contact: driving on while turning beside a walker at -62 degrees",
    12: "1 contact: creeping beside a walker at -25 degrees",
    14: "1 contact: driving on at 0.25 m/s while turning (0.17 rad/s) (measured at 9833325)",
}
# seeds whose exploration with walkers took more than 1.5x the time without (none measured: at most
# 1.30x over seeds 1-20)
PEOPLE_SLOW: dict[int, str] = {}


def people_seeds(known: dict[int, str], fast: range, slow: range) -> list[object]:
    """The seeds as pytest params: ``fast`` in `make test`, ``slow`` behind the slow marker, a seed of
    ``known`` a strict expected failure with its measured reason."""
    out: list[object] = []
    for seed in [*fast, *slow]:
        marks = [pytest.mark.slow] if seed in slow else []
        if seed in known:
            marks.append(pytest.mark.xfail(strict=True, reason=known[seed]))
        out.append(pytest.param(seed, marks=marks))
    return out


# issue 12 asks for 20 seeds of `people`: seeds 1-5 run in `make test`, 6-20 behind the slow marker;
# the time without walkers, one seed in `make test`
PEOPLE_SEEDS = people_seeds(PEOPLE_CONTACTS, range(1, 6), range(6, 21))
PEOPLE_TIME_SEEDS = people_seeds(PEOPLE_SLOW, range(1, 2), range(2, 21))


def explore_people(seed: int, walkers: bool = True) -> tuple[Simulation, dict[str, object]]:
    scenario = load_scenario("people")
    return explore(scenario if walkers else scenario.model_copy(update={"movers": []}), 600.0, seed)


@pytest.fixture(scope="module")
def people_runs() -> dict[int, tuple[Simulation, dict[str, object]]]:
    return {}


def people_run(
    runs: dict[int, tuple[Simulation, dict[str, object]]], seed: int
) -> tuple[Simulation, dict[str, object]]:
    if seed not in runs:
        runs[seed] = explore_people(seed)
    return runs[seed]


@pytest.mark.parametrize("seed", PEOPLE_SEEDS)
def test_in_people_the_robot_drives_into_nobody_and_explores(
    people_runs: dict[int, tuple[Simulation, dict[str, object]]], seed: int
) -> None:
    sim, summary = people_run(people_runs, seed)
    assert sim.world is not None
    # people walk their routes blindly and may walk into the robot, or shove it into a wall; the
    # robot's own drive closes in on nobody and nothing
    assert summary["collisions_caused_by_robot"] == 0
    assert summary["status"] == "explored"
    assert summary["explored_fraction"] >= 0.95  # type: ignore[operator]


@pytest.mark.parametrize("seed", PEOPLE_TIME_SEEDS)
def test_walkers_cost_people_at_most_half_again_its_exploration_time(
    people_runs: dict[int, tuple[Simulation, dict[str, object]]], seed: int
) -> None:
    sim, _ = people_run(people_runs, seed)
    alone, summary = explore_people(seed, walkers=False)
    assert summary["status"] == "explored"
    assert sim.world is not None and alone.world is not None
    assert sim.world.time <= 1.5 * alone.world.time


def test_the_agents_tracks_follow_the_walkers_it_sees() -> None:
    # the agent tracks from its stereo alone; the walkers' true positions are read here, by the test
    sim, agent = new_sim()
    sim.reset(load_scenario("people"))
    agent.start_exploring()
    world = sim.world
    assert world is not None
    errors, far = [], 0
    while world.time < 90.0:
        if sim.step().is_frame:
            walkers = np.array([m.center for m in world.mover_solids()])
            for track in agent.tracks.tracks:
                if track.confirmed and not track.settled and track.last_seen == agent.time:
                    error = float(np.min(np.hypot(*(walkers - np.array(track.position)).T)))
                    if error <= 1.0:
                        errors.append(error)
                    else:
                        far += 1
    # measured on the scenario's seed: 28 sightings within 1 m of a walker, median 0.19 m, none farther
    assert len(errors) >= 15
    assert float(np.median(errors)) <= 0.3
    assert far <= len(errors) / 2


def goto(goal: tuple[float, float], limit: float = 300.0) -> Simulation:
    sim, agent = new_sim()
    sim.reset(load_scenario("lab"))
    agent.set_goal(*goal)
    run(sim, limit)
    return sim


def test_a_goal_in_known_free_space_is_reached() -> None:
    sim, agent = new_sim()
    sim.reset(load_scenario("lab"))
    # a cell the first frame already calls clear, 1.5 m ahead of the start
    classes = agent.classes()
    start = sim.T_world_robot
    x, y = start.x + 1.5 * np.cos(start.theta), start.y + 1.5 * np.sin(start.theta)
    assert classes[agent.grid.world_to_cell(x, y)] == grid.CLEAR
    agent.set_goal(x, y)
    run(sim, 120.0)
    assert agent.status == "reached"
    final = sim.T_world_robot
    assert np.hypot(final.x - x, final.y - y) <= 0.15


def test_a_goal_in_unknown_space_is_reached() -> None:
    sim = goto((9.5, 8.0))  # inside the partitioned office, unseen from the start
    assert sim.agent is not None and sim.agent.status == "reached"
    assert sim.world is not None and sim.world.collisions == 0


def test_a_goal_inside_an_obstacle_is_unreachable_with_its_reason_after_the_robot_saw_it() -> None:
    sim, agent = new_sim()
    sim.reset(load_scenario("lab"))
    world = sim.world
    assert world is not None
    res = agent.grid.resolution
    truth = world.raster(res)
    seen_blocked = (sim.agent_classes() == grid.BLOCKED) & truth
    rows, cols = np.nonzero(seen_blocked)
    assert rows.size > 0  # the first frame sees obstacles
    x, y = (cols[0] + 0.5) * res, (rows[0] + 0.5) * res  # the truth raster's cell centre
    agent.set_goal(x, y)
    for _ in range(10 * agent.stages.goto.patience_frames - 1):
        sim.step()
        assert agent.status == "moving"  # patience: not given up before its frames have passed
    # the robot does not know the world's bounds: until it has seen the walls, unknown space beyond
    # them may lead round to the goal's far side, and it looks (306 s; 55 s when it was told them)
    while agent.mode == Mode.GOTO and world.time < 450.0:
        sim.step()
    assert agent.status == "unreachable"
    assert agent.unreachable == "goal_blocked"
    assert agent.classes()[agent.grid.world_to_cell(x, y)] == grid.BLOCKED  # it has seen the obstacle
    assert world.collisions == 0


def test_a_goal_outside_the_world_is_refused() -> None:
    sim, agent = new_sim()
    sim.reset(load_scenario("lab"))
    shape = agent.grid.shape
    with pytest.raises(ValueError, match="outside the world"):
        sim.set_goal(50.0, 2.0)
    assert agent.mode == "idle" and agent.grid.shape == shape


def test_the_robot_knows_no_bounds_but_refuses_a_goal_its_map_could_not_hold() -> None:
    sim, agent = new_sim()
    sim.reset(load_scenario("lab"))
    shape = agent.grid.shape
    with pytest.raises(ValueError, match="too far"):
        agent.set_goal(5000.0, 2.0)
    with pytest.raises(ValueError, match="not a finite point"):
        agent.set_goal(math.nan, 2.0)
    assert agent.mode == "idle" and agent.grid.shape == shape
    agent.set_goal(15.0, 2.0)  # beyond lab's east wall (12 m): the map grows to hold it
    x, y = agent.grid.cell_to_world(*agent.navigator.goal) if agent.navigator else (math.nan, math.nan)
    assert abs(x - 15.0) <= agent.grid.resolution and abs(y - 2.0) <= agent.grid.resolution
    assert agent.grid.size[0] > shape[1] * agent.grid.resolution


def test_two_runs_with_one_seed_give_identical_trajectories_and_maps() -> None:
    def trajectory() -> tuple[list[tuple[float, float, float]], np.ndarray]:
        sim, agent = new_sim()
        sim.reset(load_scenario("lab"), seed=5)
        agent.start_exploring()
        poses = []
        for _ in range(300):
            sim.step()
            p = sim.T_world_robot
            poses.append((p.x, p.y, p.theta))
        return poses, agent.grid.values.copy()

    (a, map_a), (b, map_b) = trajectory(), trajectory()
    assert a == b
    np.testing.assert_array_equal(map_a, map_b)


def test_the_truth_sensor_is_a_reference_that_maps_almost_perfectly() -> None:
    _, summary = explore("lab", sim_config=SimulationConfig(carried="ideal"))
    assert summary["views"] == "truth-sensor" and summary["sensor"] == "ideal"
    assert summary["map_accuracy"] >= 0.99  # type: ignore[operator]


def test_binocular_views_run_the_left_pair_alone() -> None:
    sim, agent = new_sim(views="binocular")
    sim.reset(load_scenario("lab"))
    assert agent.last is not None and agent.last.stereo is not None
    sim3, trinocular = new_sim()
    sim3.reset(load_scenario("lab"))
    assert trinocular.last is not None and trinocular.last.stereo is not None
    assert not np.array_equal(
        np.nan_to_num(agent.last.stereo.disparity), np.nan_to_num(trinocular.last.stereo.disparity)
    )
