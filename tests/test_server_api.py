"""The REST API through TestClient: status codes, error details, and a simulation that goes on."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server import runner as commands
from server.app import create_app
from server.runner import IMAGE_NAMES, PARAMS, Runner, SetSim
from server.schemas import StateResponse
from spinoza.sim.scenario import shipped_scenarios

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
BOX = {"type": "box", "center": [6.0, 6.0], "size": [0.5, 0.5]}


@pytest.fixture
def client() -> Iterator[TestClient]:
    with TestClient(create_app(speed=20)) as test_client:
        yield test_client


def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


def sim_time(client: TestClient) -> float:
    response = client.get("/api/state")
    assert response.status_code == 200
    value: float = response.json()["time"]
    return value


def assert_still_running(client: TestClient) -> None:
    start = sim_time(client)
    deadline = time.monotonic() + 3.0
    while sim_time(client) <= start:
        assert time.monotonic() < deadline, "the simulation stopped"
        time.sleep(0.02)


def raw_post(client: TestClient, url: str, text: str) -> Any:
    return client.post(url, content=text, headers={"content-type": "application/json"})


def error_fields(response: Any) -> list[str]:
    """The field names in a 422 body."""
    return [str(part) for item in response.json()["detail"] for part in item["loc"]]


# -- success paths -----------------------------------------------------------------------------------
def test_state_reports_the_running_simulation(client: TestClient) -> None:
    state = client.get("/api/state").json()
    StateResponse.model_validate(state)  # the route serves pre-encoded JSON: check it keeps the schema
    assert state["scenario"] == "lab"
    assert state["running"] is True and state["speed"] == 20
    assert state["mode"] == "idle" and state["error"] is None
    assert set(state["pose"]) == {"x", "y", "theta"} and set(state["velocity"]) == {"v", "w"}
    assert "explored_fraction" in state["metrics"]
    assert_still_running(client)


def test_goal_sets_goto_and_delete_forgets_it(client: TestClient) -> None:
    state = client.post("/api/goal", json={"x": 2.0, "y": 2.0}).json()
    assert state["mode"] == "goto" and state["goal"] == [2.0, 2.0] and state["path"]
    state = client.delete("/api/goal").json()
    assert state["mode"] == "idle" and state["goal"] is None


def test_explore_then_stop(client: TestClient) -> None:
    assert client.post("/api/explore").json()["mode"] == "explore"
    state = client.post("/api/stop").json()
    assert state["mode"] == "idle" and state["status"] == "stopped"


def test_sim_pauses_sets_speed_and_resumes(client: TestClient) -> None:
    state = client.post("/api/sim", json={"running": False, "speed": 5}).json()
    assert state["running"] is False and state["speed"] == 5
    paused = sim_time(client)
    time.sleep(0.1)
    assert sim_time(client) == paused
    assert client.post("/api/sim", json={"running": True}).json()["running"] is True
    assert_still_running(client)


def test_reset_changes_scenario_and_seed(client: TestClient) -> None:
    state = client.post("/api/reset", json={"scenario": "maze", "seed": 7}).json()
    assert state["scenario"] == "maze" and state["seed"] == 7 and state["time"] < 1.0
    assert_still_running(client)


def test_scenarios_lists_the_shipped_ones(client: TestClient) -> None:
    assert client.get("/api/scenarios").json() == shipped_scenarios()


def test_obstacles_add_list_move_delete(client: TestClient) -> None:
    before = client.get("/api/obstacles").json()
    response = client.post("/api/obstacles", json=BOX)
    assert response.status_code == 201
    created = response.json()
    assert created["spec"]["center"] == [6.0, 6.0]
    listed = client.get("/api/obstacles").json()
    assert len(listed) == len(before) + 1 and created in listed
    moved = client.patch(f"/api/obstacles/{created['id']}", json={"center": [6.5, 6.0], "angle": 0.3})
    assert moved.status_code == 200
    assert moved.json()["spec"]["center"] == [6.5, 6.0] and moved.json()["spec"]["angle"] == 0.3
    assert client.delete(f"/api/obstacles/{created['id']}").status_code == 200
    assert len(client.get("/api/obstacles").json()) == len(before)


def test_map_json_matches_the_png_and_ros_files(client: TestClient) -> None:
    assert client.post("/api/sim", json={"running": False}).status_code == 200  # one map for all
    data = client.get("/api/map").json()
    assert data["resolution"] == 0.05
    rows, cols = data["height"], data["width"]
    assert len(data["occupancy"]) == rows and {len(row) for row in data["occupancy"]} == {cols}
    assert {v for row in data["occupancy"] for v in row} <= {-1, 0, 1}
    # the known extent: its first and last rows and columns each hold a known cell
    known = np.array(data["occupancy"]) >= 0
    assert known[0].any() and known[-1].any() and known[:, 0].any() and known[:, -1].any()
    runner = runner_of(client)
    assert runner.agent is not None
    whole = runner.agent.grid
    assert rows < whole.shape[0] and cols < whole.shape[1]  # the unknown margin is left out
    png = client.get("/api/map.png")
    assert png.headers["content-type"] == "image/png" and png.content.startswith(PNG_MAGIC)
    pgm = client.get("/api/map.pgm").content
    assert pgm.startswith(b"P5") and f"{cols} {rows}".encode() in pgm[:32]
    assert "image: map.pgm" in client.get("/api/map.yaml").text


@pytest.mark.parametrize("name", IMAGE_NAMES)
def test_images_are_png(client: TestClient, name: str) -> None:
    client.post("/api/goal", json={"x": 2.0, "y": 2.0})  # so that there is a cost field
    response = client.get(f"/api/images/{name}.png")
    assert response.status_code == 200 and response.content.startswith(PNG_MAGIC)


def test_metrics(client: TestClient) -> None:
    metrics = client.get("/api/metrics").json()
    assert metrics["scenario"] == "lab" and 0 <= metrics["map_accuracy"] <= 1
    assert isinstance(metrics["false_free_cells"], int) and metrics["false_free_cells"] >= 0  # issue 17


@pytest.mark.parametrize("sensor", ["laser", "sonar"])
def test_the_service_senses_with_the_sensor_it_was_given(sensor: str) -> None:
    with TestClient(create_app(speed=20, sensor=sensor)) as client:
        start = sim_time(client)
        while sim_time(client) < start + 1.5:  # past the first frames
            time.sleep(0.05)
        metrics = client.get("/api/metrics").json()
        assert metrics["sensor"] == sensor and metrics["views"] == sensor
        runner = runner_of(client)
        assert runner.sim.config.carried == sensor
        last = runner.agent.last if runner.agent is not None else None
        assert last is not None and last.stereo is None  # a scan, not images, was perceived
    with pytest.raises(ValueError, match="sensor must be one of"):
        create_app(speed=20, sensor="radar")


def test_stream_sends_states_with_increasing_time(client: TestClient) -> None:
    with client.websocket_connect("/api/stream") as ws:
        first = ws.receive_json()
        second = ws.receive_json()
    assert second["time"] > first["time"]
    assert_still_running(client)


def test_params_read_and_change_the_loop_s_parameters(client: TestClient) -> None:
    params = client.get("/api/params").json()
    assert params == {"alpha_max": 8.0, "safe_distance": 0.6, "confidence_threshold": 0.5, "max_range": 2.0}
    changed = client.patch("/api/params", json={"alpha_max": 3.5, "max_range": 3.0})
    assert changed.status_code == 200
    assert changed.json() == {**params, "alpha_max": 3.5, "max_range": 3.0}
    agent = runner_of(client).agent
    assert agent is not None
    assert agent.stages.planner.alpha_max == 3.5 and agent.stages.grid.max_range == 3.0
    assert client.patch("/api/params", json={}).json() == changed.json()  # nothing asked, nothing changed
    assert_still_running(client)


def test_viewer_says_there_is_no_viser_view_when_none_was_asked_for(client: TestClient) -> None:
    assert client.get("/api/viewer").json() == {"viser_port": None}


def test_openapi_docs(client: TestClient) -> None:
    assert client.get("/docs").status_code == 200
    assert "/api/obstacles/{obstacle_id}" in client.get("/openapi.json").json()["paths"]


# -- bad input -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("url", "text", "field"),
    [
        ("/api/goal", '{"x": "left", "y": 1}', "x"),
        ("/api/goal", '{"x": 1}', "y"),
        ("/api/goal", '{"x": NaN, "y": 1}', "x"),
        ("/api/goal", '{"x": 1, "y": Infinity}', "y"),
        ("/api/goal", '{"x": 1e999, "y": 1}', "x"),
        ("/api/goal", "not json", "body"),
        ("/api/sim", '{"speed": 0}', "speed"),
        ("/api/sim", '{"speed": -1}', "speed"),
        ("/api/sim", '{"speed": 1000}', "speed"),
        ("/api/sim", '{"speed": NaN}', "speed"),
        ("/api/sim", '{"running": "yes"}', "running"),
        ("/api/reset", '{"scenario": "lab", "seed": -1}', "seed"),
        ("/api/reset", '{"scenario": 3}', "scenario"),
        ("/api/obstacles", '{"type": "box", "center": [6, 6], "size": [1e6, 1]}', "size"),
        ("/api/obstacles", '{"type": "box", "center": [6, 6], "size": [-1, 1]}', "size"),
        ("/api/obstacles", '{"type": "circle", "center": [6, NaN], "radius": 0.2}', "center"),
        ("/api/obstacles", '{"type": "blob", "center": [6, 6]}', "body"),
        ("/api/obstacles", '{"type": "polygon", "points": [[0, 0], [1, 1], [2, 2]]}', "points"),
        ("/api/params", '{"alpha_max": -1}', "alpha_max"),
        ("/api/params", '{"safe_distance": 100}', "safe_distance"),
        ("/api/params", '{"confidence_threshold": NaN}', "confidence_threshold"),
        ("/api/params", '{"max_range": "far"}', "max_range"),
        ("/api/params", '{"window": 7}', "window"),
    ],
)
def test_invalid_body_is_422_naming_the_field(client: TestClient, url: str, text: str, field: str) -> None:
    method = "PATCH" if url == "/api/params" else "POST"
    response = client.request(method, url, content=text, headers={"content-type": "application/json"})
    assert response.status_code == 422
    assert field in error_fields(response)
    assert all(item["msg"] for item in response.json()["detail"])
    assert_still_running(client)


@pytest.mark.parametrize("goal", [{"x": 60.0, "y": 2.0}, {"x": 2.0, "y": -0.5}])
def test_goal_outside_the_world_is_422(client: TestClient, goal: dict[str, float]) -> None:
    response = client.post("/api/goal", json=goal)
    assert response.status_code == 422
    assert "outside the world" in response.json()["detail"][0]["msg"]
    assert client.get("/api/state").json()["goal"] is None
    assert_still_running(client)


def test_refused_edits_are_422_with_the_worlds_message(client: TestClient) -> None:
    count = len(client.get("/api/obstacles").json())
    outside = client.post("/api/obstacles", json={**BOX, "center": [60.0, 6.0]})
    assert outside.status_code == 422 and "outside the world" in outside.json()["detail"][0]["msg"]
    pose = client.get("/api/state").json()["pose"]
    on_robot = client.post("/api/obstacles", json={**BOX, "center": [pose["x"], pose["y"]]})
    assert on_robot.status_code == 422 and "overlap the robot" in on_robot.json()["detail"][0]["msg"]
    moved_out = client.patch("/api/obstacles/1", json={"center": [-5.0, 1.0]})
    assert moved_out.status_code == 422
    assert len(client.get("/api/obstacles").json()) == count
    assert_still_running(client)


def test_unknown_obstacle_is_404(client: TestClient) -> None:
    for response in (
        client.delete("/api/obstacles/9999"),
        client.patch("/api/obstacles/9999", json={"center": [6.0, 6.0]}),
    ):
        assert response.status_code == 404 and "9999" in response.json()["detail"]
    assert client.delete("/api/obstacles/abc").status_code == 422
    assert_still_running(client)


def test_bad_patch_is_422(client: TestClient) -> None:
    for body in ({"center": [1.0]}, {"center": [1.0, "x"]}, {"angle": 1.0}):
        response = client.patch("/api/obstacles/1", json=body)
        assert response.status_code == 422 and "center" in error_fields(response)
    response = raw_post(client, "/api/goal", "{}")  # touch a second route too
    assert response.status_code == 422
    assert_still_running(client)


@pytest.mark.parametrize("name", ["nowhere", "../scenarios/lab.json", "/etc/passwd"])
def test_unknown_scenario_is_404(client: TestClient, name: str) -> None:
    response = client.post("/api/reset", json={"scenario": name})
    assert response.status_code == 404 and "no such scenario" in response.json()["detail"]
    assert client.get("/api/state").json()["scenario"] == "lab"
    assert_still_running(client)


def test_unknown_image_is_404(client: TestClient) -> None:
    response = client.get("/api/images/secret.png")
    assert response.status_code == 404 and "no image" in response.json()["detail"]
    assert_still_running(client)


# -- failures inside a step --------------------------------------------------------------------------
def test_a_failing_step_pauses_with_the_error_and_the_server_answers(client: TestClient) -> None:
    sim = runner_of(client).sim
    original = sim.step
    calls = {"n": 0}

    def failing_once() -> Any:
        calls["n"] += 1
        if calls["n"] == 1:
            raise RuntimeError("boom in the physics")
        return original()

    sim.step = failing_once  # type: ignore[method-assign]
    deadline = time.monotonic() + 3.0
    while client.get("/api/state").json()["error"] is None:
        assert time.monotonic() < deadline, "the error never reached the state"
        time.sleep(0.02)
    state = client.get("/api/state").json()
    assert state["running"] is False and "boom in the physics" in state["error"]
    assert client.get("/api/map.png").status_code == 200
    assert client.get("/api/obstacles").status_code == 200
    resumed = client.post("/api/sim", json={"running": True}).json()
    assert resumed["running"] is True and resumed["error"] is None
    assert_still_running(client)


def test_the_reported_heading_is_wrapped_after_many_turns(client: TestClient) -> None:
    runner = runner_of(client)
    world = runner.sim.world
    assert world is not None
    runner.submit(SetSim(running=False)).result(5)
    # the world integrates headings without wrapping: after turning in place they leave (-pi, pi]
    world._robot.angle = -20.45
    runner.submit(SetSim(running=True)).result(5)
    deadline = time.monotonic() + 5.0
    while True:
        theta = client.get("/api/state").json()["pose"]["theta"]
        if abs(theta - (-20.45 + 6 * math.pi)) < 0.2 or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert -math.pi < theta <= math.pi
    assert theta == pytest.approx(-20.45 + 6 * math.pi, abs=0.2)


def test_an_unreachable_goal_reports_its_reason(client: TestClient) -> None:
    runner = runner_of(client)
    agent = runner.agent
    assert agent is not None
    # a goal in a cell the map calls blocked from the first frame on
    rows, cols = np.nonzero(runner.sim.agent_classes() == 1)  # on the world's raster: inside it
    res = agent.grid.resolution
    x, y = float((cols[0] + 0.5) * res), float((rows[0] + 0.5) * res)
    assert client.post("/api/goal", json={"x": x, "y": y}).status_code == 200
    deadline = time.monotonic() + 60.0
    state = client.get("/api/state").json()
    while state["status"] != "unreachable" and time.monotonic() < deadline:
        time.sleep(0.1)
        state = client.get("/api/state").json()
    assert state["status"] == "unreachable" and state["mode"] == "idle"
    assert state["unreachable"] == "goal_blocked"


# -- refusals that change nothing, resets that start afresh (issue 16, items 2, 7, 8) ----------------
def test_a_refused_parameter_is_not_applied(client: TestClient) -> None:
    before = client.get("/api/params").json()
    response = client.patch("/api/params", json={"max_range": 3.0, "alpha_max": 0.5})  # planner: >= 1
    assert response.status_code == 422 and "alpha_max" in error_fields(response)
    assert client.get("/api/params").json() == before
    agent = runner_of(client).agent
    assert agent is not None
    assert agent.config.alpha_max == 8.0 and agent.stages.planner.alpha_max == 8.0
    assert agent.config.grid.max_range == before["max_range"]
    assert client.post("/api/reset", json={"scenario": "lab"}).status_code == 200
    assert client.get("/api/state").json()["error"] is None
    assert_still_running(client)


def test_the_runner_puts_the_previous_config_back_when_the_robot_refuses_a_new_one(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the runner's own guard, apart from the schema: bounds wider than the planner's let a value reach a
    # robot that takes the config before it validates it
    monkeypatch.setitem(PARAMS, "alpha_max", dataclasses.replace(PARAMS["alpha_max"], low=0.0))
    runner = runner_of(client)
    with pytest.raises(ValueError, match="alpha_max"):
        runner.submit(commands.SetParams({"alpha_max": 0.5})).result(timeout=30)
    assert runner.params()["alpha_max"] == 8.0
    assert runner.agent is not None
    assert runner.agent.config.alpha_max == 8.0 and runner.agent.stages.planner.alpha_max == 8.0
    assert client.get("/api/state").json()["error"] is None
    assert client.post("/api/reset", json={"scenario": "maze"}).status_code == 200
    assert_still_running(client)


def fail_next_step(client: TestClient) -> None:
    """Make the runner's next step raise, and wait until the state shows the error."""
    sim = runner_of(client).sim
    original = sim.step

    def failing_once() -> Any:
        sim.step = original  # type: ignore[method-assign]
        raise RuntimeError("boom in the physics")

    sim.step = failing_once  # type: ignore[method-assign]
    deadline = time.monotonic() + 3.0
    while client.get("/api/state").json()["error"] is None:
        assert time.monotonic() < deadline, "the error never reached the state"
        time.sleep(0.02)


def test_a_reset_after_a_failed_step_runs_as_a_fresh_start(client: TestClient) -> None:
    fail_next_step(client)
    assert client.get("/api/state").json()["running"] is False
    state = client.post("/api/reset", json={"scenario": "lab"}).json()
    assert state["running"] is True and state["error"] is None and state["time"] < 1.0
    assert_still_running(client)


def test_a_reset_of_a_paused_simulation_starts_it(client: TestClient) -> None:
    assert client.post("/api/sim", json={"running": False}).json()["running"] is False
    assert client.post("/api/reset", json={"scenario": "lab"}).json()["running"] is True
    assert_still_running(client)


def test_a_folder_named_as_a_shipped_scenario_does_not_shadow_it(
    client: TestClient, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "maze").mkdir()
    response = client.post("/api/reset", json={"scenario": "maze"})
    assert response.status_code == 200 and response.json()["scenario"] == "maze"
