"""A world that changes: the scenario's timed events applied by the simulation, the metric of how the
map follows each change (spinoza.metrics.MapChange) on hand-made rooms, and the shipped worlds
``rearranged`` and ``crowd`` in the closed loop."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from conftest import explore

from spinoza import metrics
from spinoza.agent import AgentConfig, Command
from spinoza.sim.scenario import Scenario, ScenarioError, parse_scenario
from spinoza.simulation import Simulation, SimulationConfig

BOX = {"type": "box", "center": [2.5, 2.0], "size": [0.4, 0.6], "height": 1.0, "texture": "wood"}


def room(*events: dict[str, Any]) -> Scenario:
    """6 x 4 m, the robot at (1, 2) facing east, a box 1.3 m ahead of it (obstacles[0])."""
    return parse_scenario(
        {
            "name": "room",
            "size": [6.0, 4.0],
            "robot": {"start": [1.0, 2.0, 0.0]},
            "walls": [
                {"points": [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], "thickness": 0.1, "texture": "brick"}
            ],
            "obstacles": [BOX],
            "events": list(events),
        }
    )


def standing(scenario: Scenario, steps: int) -> tuple[Simulation, metrics.Monitor]:
    """The robot standing still (idle) for ``steps`` control periods, mapping with the ideal range
    sensor, its Monitor observing."""
    sim = Simulation.with_agent(SimulationConfig(carried="ideal"), AgentConfig())
    sim.reset(scenario, seed=1)
    monitor = metrics.Monitor()
    monitor.observe(sim)
    for _ in range(steps):
        sim.step()
        monitor.observe(sim)
    return sim, monitor


# -- the simulation applies events -------------------------------------------------------------------


def test_an_event_is_applied_at_the_step_whose_end_reaches_its_time() -> None:
    sim = Simulation()
    sim.reset(room({"time": 1.0, "action": "move", "obstacle": 0, "center": [3.5, 1.0], "angle": 0.4}))
    world = sim.world
    assert world is not None
    (box_id,) = world.scenario_obstacle_ids
    for _ in range(19):
        sim.advance(Command(0.0, 0.0))
    assert world.time == pytest.approx(0.95) and world.obstacles()[box_id].center == (2.5, 2.0)
    sim.advance(Command(0.0, 0.0))  # the 20th period ends at 1.0 s
    moved = world.obstacles()[box_id]
    assert moved.center == (3.5, 1.0) and moved.angle == 0.4  # type: ignore[union-attr]
    assert [r.as_dict() for r in sim.event_log] == [
        {"index": 0, "time": 1.0, "action": "move", "obstacle_id": box_id, "skipped": None}
    ]


def test_events_at_time_zero_come_before_the_first_frame_and_adds_get_new_ids() -> None:
    added = {"type": "circle", "center": [4.0, 3.0], "radius": 0.3}
    sim = Simulation()
    sim.reset(
        room(
            {"time": 0.0, "action": "remove", "obstacle": 0},
            {"time": 0.0, "action": "add", "obstacle": added},
        )
    )
    world = sim.world
    assert world is not None
    (new_id,) = world.obstacles()
    assert new_id not in world.scenario_obstacle_ids and world.obstacles()[new_id].center == (4.0, 3.0)
    assert [r.action for r in sim.event_log] == ["remove", "add"] and sim.event_log[1].obstacle_id == new_id


def test_an_event_that_would_land_on_the_robot_is_skipped_with_the_worlds_reason() -> None:
    sim = Simulation()
    sim.reset(
        room(
            {"time": 0.5, "action": "move", "obstacle": 0, "center": [1.1, 2.0]},
            {"time": 0.5, "action": "remove", "obstacle": 0},
        )
    )
    for _ in range(20):
        sim.advance(Command(0.0, 0.0))
    skipped, removed = sim.event_log
    assert skipped.skipped == "the obstacle would overlap the robot at (1.00, 2.00)"
    assert skipped.time == pytest.approx(0.5) and removed.skipped is None
    assert sim.world is not None and sim.world.obstacles() == {}


def test_a_run_with_events_is_the_same_for_the_same_seed() -> None:
    scenario = room(
        {"time": 3.0, "action": "move", "obstacle": 0, "center": [3.0, 3.0]},
        {"time": 6.0, "action": "add", "obstacle": {"type": "box", "center": [4.5, 1.0], "size": [0.5, 0.5]}},
    )

    def run() -> tuple[list[tuple[float, float, float]], np.ndarray, object]:
        sim = Simulation.with_agent(None, AgentConfig())
        sim.reset(scenario, seed=3)
        assert sim.agent is not None
        sim.agent.start_exploring()
        monitor = metrics.Monitor()
        poses = []
        for _ in range(200):
            sim.step()
            monitor.observe(sim)
            p = sim.T_world_robot
            poses.append((p.x, p.y, p.theta))
        assert sim.agent is not None
        return poses, sim.agent.grid.values.copy(), monitor.summary(sim)["map_changes"]

    (poses_a, grid_a, changes_a), (poses_b, grid_b, changes_b) = run(), run()
    assert poses_a == poses_b
    np.testing.assert_array_equal(grid_a, grid_b)
    assert changes_a == changes_b and len(changes_a) == 2  # type: ignore[arg-type]


# -- the metric: frames in view until the map takes a change ---------------------------------------


def the_change(monitor: metrics.Monitor, sim: Simulation) -> dict[str, Any]:
    changes = monitor.summary(sim)["map_changes"]
    assert isinstance(changes, list) and len(changes) == 1 and isinstance(changes[0], dict)
    return changes[0]


def test_a_removed_box_is_taken_after_its_marks_are_stepped_down() -> None:
    # frames at 0 and 0.5 s mark the box's face column (128 + 2 x 30 = 188); from the frame at 1.0 s
    # on, rendered after the event, rays clear it by 30 a frame: 158 (blocked), 128, 98 (clear) at
    # the third frame in view. Its unseen inside (unknown, 128) is clear after one frame.
    sim, monitor = standing(room({"time": 1.0, "action": "remove", "obstacle": 0}), 60)
    change = the_change(monitor, sim)
    assert change["actions"] == ["remove"] and change["time"] == pytest.approx(1.0)
    assert change["cells"] == 8 * 12 and change["cells_to_blocked"] == 0
    assert change["cells_in_view"] == 96  # nothing hides the floor it stood on
    assert change["frames_in_view"] == 3 and change["matched"] is True
    (mc,) = monitor.changes
    face = mc.cells[:, 1] == mc.cells[:, 1].min()
    assert set(mc.matched_at[face].tolist()) == {3} and set(mc.matched_at[~face].tolist()) == {1}


def test_a_dropped_box_is_taken_where_the_robot_can_see_it() -> None:
    # frames at 0 and 0.5 s clear the floor (128 - 2 x 30 = 68); from 1.0 s on the face column towards
    # the robot is marked by 30 a frame: 98, 128, 158 (blocked) at the third frame in view. The cells
    # behind that face are not in view and are not waited for.
    dropped = {"type": "box", "center": [2.2, 1.4], "size": [0.4, 0.4], "height": 1.0, "texture": "noise"}
    sim, monitor = standing(room({"time": 1.0, "action": "add", "obstacle": dropped}), 60)
    change = the_change(monitor, sim)
    assert change["actions"] == ["add"] and change["cells"] == change["cells_to_blocked"] == 64
    assert change["cells_in_view"] == 8
    assert change["frames_in_view"] == 3 and change["matched"] is True


def test_a_change_out_of_view_is_not_matched_and_has_no_frame_count() -> None:
    behind = {"type": "box", "center": [0.5, 0.6], "size": [0.4, 0.4]}  # behind the robot's back
    sim, monitor = standing(room({"time": 1.0, "action": "add", "obstacle": behind}), 40)
    change = the_change(monitor, sim)
    assert change["cells_in_view"] == 0 and change["frames_in_view"] is None and change["matched"] is False


def test_cells_in_view_are_the_field_of_view_the_range_and_the_near_face() -> None:
    sim = Simulation()
    sim.reset(room())
    assert sim.world is not None
    pose = sim.T_world_robot  # (1, 2) facing east; the box spans x 2.3-2.7, y 1.7-2.3
    cells = np.array([[40, 46], [40, 47], [40, 50], [40, 40], [40, 61], [20, 30], [58, 43], [59, 42]])
    view = metrics.cells_in_view(sim.world, pose, cells, 0.05, np.radians(40))
    # the box's face column (x 2.30-2.35), the cell behind it, the box's middle, the floor ahead,
    # 2.05 m ahead (beyond the range), at bearing -62 deg, whole at 37-39.6 deg, partly beyond 40 deg
    assert view.tolist() == [True, False, False, True, False, False, True, False]


# -- the shipped worlds in the loop -------------------------------------------------------------------


@pytest.fixture(scope="module")
def rearranged() -> tuple[Simulation, dict[str, Any]]:
    return explore("rearranged")


def test_rearranged_is_explored_while_its_furniture_moves_and_sees_every_change(
    rearranged: tuple[Simulation, dict[str, Any]],
) -> None:
    _, summary = rearranged
    assert summary["status"] == "explored" and summary["collisions"] == 0
    # measured on the scenario's seed: 0.947 explored (0.950 with no event), 128.5 s
    assert summary["explored_fraction"] >= 0.93
    assert [e["skipped"] for e in summary["events"]] == [None] * 5
    changes = summary["map_changes"]
    assert [c["actions"] for c in changes] == [["move"], ["remove"], ["move"], ["add"], ["move"]]
    assert all(c["cells_in_view"] > 0 for c in changes)  # the robot came by every changed place


@pytest.mark.xfail(
    strict=True,
    reason="measured on the scenario's seed with the defaults (README, 'A world that changes'): the "
    "chair moved at 100 s took up to 7 frames in view to be right, the other changes at most 3-6 "
    "(a cell of the first move still wrong after 4, one of the table's and one of the crate's after "
    "6); final map accuracy 0.939, 565 false free cells, most of them in changed places no view "
    "reached (the crate's inside, furniture moved onto floor the robot had seen clear)",
)
def test_rearranged_map_takes_each_change_within_6_frames_in_view_and_ends_accurate(
    rearranged: tuple[Simulation, dict[str, Any]],
) -> None:
    _, summary = rearranged
    for change in summary["map_changes"]:
        # no cell took more than 6 frames in view to be right, nor is one still wrong after more
        assert (change["most_frames_matched"] or 0) <= 6, change
        assert (change["most_frames_unmatched"] or 0) <= 6, change
    assert summary["map_accuracy"] >= 0.95


# Seeds of `crowd` on which the robot's own drive closes in on a walker (or an obstacle), or whose
# exploration ends under the bar, measured with the defaults (README, "Moving things"; the seeds 4-20
# again at 9833325), so that a fix shows as an unexpected pass
CROWD_CONTACTS = {
    6: "1 contact: driving on towards a walker at -9 degrees that stopped within stereo's nearest range "
    "and was forgotten 1 s later",
    8: "1 contact (measured at 9833325)",
    11: "1 contact: creeping towards a walker at -23 degrees",
    12: "1 contact (measured at 9833325)",
    13: "1 contact, at 295.6 s, setting off after a look (measured at 9833325; the code before the "
    "exploration's patience too)",
    14: "3 contacts, at 248.9 s turning, 293.2 s and 323.9 s creeping (0.1-0.17 m/s) (measured at "
    "9833325; the code before the exploration's patience has the first two)",
    15: "no contact; explored 0.948 at its end, under the 0.95 bar (measured at 9833325)",
    16: "2 contacts: driving on beside walkers at 53 and -53 degrees",
    20: "1 contact: turning and driving on beside a walker at -54 degrees",
}


def crowd_seeds() -> list[object]:
    """Seeds 1-3 in `make test` (a crowd run takes about a minute), 4-20 behind the slow marker; a
    seed of CROWD_CONTACTS a strict expected failure with its measured reason."""
    out: list[object] = []
    for seed in range(1, 21):
        marks = [pytest.mark.slow] if seed > 3 else []
        if seed in CROWD_CONTACTS:
            marks.append(pytest.mark.xfail(strict=True, reason=CROWD_CONTACTS[seed]))
        out.append(pytest.param(seed, marks=marks))
    return out


@pytest.mark.parametrize("seed", crowd_seeds())
def test_in_crowd_the_robot_drives_into_nobody_and_explores(seed: int) -> None:
    sim, summary = explore("crowd", limit=600.0, seed=seed)
    assert sim.world is not None
    # walkers walk their routes blindly and may walk into the robot, or shove it into a wall; the
    # robot's own drive closes in on nobody and nothing
    assert summary["collisions_caused_by_robot"] == 0
    assert summary["status"] == "explored"
    assert summary["explored_fraction"] >= 0.95


# -- a jolt moves the robot, not its odometry --------------------------------------------------------


def test_a_jolt_moves_the_true_pose_in_the_robots_frame_and_the_odometry_feels_none_of_it() -> None:
    jolt = {"time": 1.0, "action": "jolt", "offset": [0.3, 0.0, 10.0]}
    sim = Simulation.with_agent(SimulationConfig(carried="ideal"), AgentConfig())
    sim.reset(room(jolt), seed=1)
    assert sim.agent is not None
    for _ in range(30):  # idle: the robot stands at (1, 2) facing east
        sim.step()
    true, believed = sim.T_world_robot, sim.agent.T_odom_robot
    assert (true.x, true.y, true.theta) == pytest.approx((1.3, 2.0, math.radians(10.0)), abs=1e-6)
    assert (believed.x, believed.y, believed.theta) == pytest.approx((1.0, 2.0, 0.0), abs=1e-6)
    assert [(r.action, r.skipped) for r in sim.event_log] == [("jolt", None)]


def test_a_jolt_onto_an_obstacle_is_skipped_with_the_reason_and_moves_nothing() -> None:
    # the box's face is 1.3 m ahead: a 1.2 m jolt would put the robot's disc into it
    sim = Simulation()
    sim.reset(room({"time": 0.5, "action": "jolt", "offset": [1.2, 0.0, 0.0]}), seed=1)
    for _ in range(20):
        sim.advance(Command(0.0, 0.0))
    (record,) = sim.event_log
    assert record.skipped is not None and "on something" in record.skipped
    assert (sim.T_world_robot.x, sim.T_world_robot.y) == pytest.approx((1.0, 2.0), abs=1e-6)


@pytest.mark.parametrize(
    ("offset", "named"),
    [
        ([0.3, 0.0], "offset"),
        ([2.5, 0.0, 0.0], "offset"),
        ([0.0, 0.0, 200.0], "offset"),
        ([0.1, float("nan"), 0], "offset"),
    ],
)
def test_a_bad_jolt_is_refused_with_what_is_wrong(offset: list[float], named: str) -> None:
    with pytest.raises(ScenarioError, match=named):
        room({"time": 1.0, "action": "jolt", "offset": offset})


def test_a_world_whose_only_events_are_jolts_is_static() -> None:
    assert room({"time": 1.0, "action": "jolt", "offset": [0.1, 0.0, 0.0]}).static
    assert not room({"time": 1.0, "action": "remove", "obstacle": 0}).static
