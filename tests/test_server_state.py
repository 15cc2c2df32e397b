"""The state's metrics follow every change of mode and status at once: the dashboard's status line
reads an outcome and its reasons (``metrics.unknown_left``) from one state."""

from __future__ import annotations

import time
from typing import Any

from fastapi.testclient import TestClient

from server.app import create_app
from server.runner import Explore, Runner
from spinoza.sim.scenario import Scenario, parse_scenario

ROOM = 2.6  # m: a small empty room, explored in a few simulated seconds
EXPLORE_TIMEOUT = 300.0  # wall s at most (compiling the kernels on a fresh clone included)


def small_room() -> Scenario:
    wall: dict[str, Any] = {"thickness": 0.1, "height": 2.5, "texture": "brick"}
    side, inset = ROOM, 0.05
    corners = [[inset, inset], [side - inset, inset], [side - inset, side - inset], [inset, side - inset]]
    data = {
        "name": "small_room",
        "size": [side, side],
        "grid_resolution": 0.05,
        "seed": 1,
        "robot": {"start": [side / 2, side / 2, 0.0]},
        "walls": [{**wall, "points": [*corners, corners[0]]}],
    }
    return parse_scenario(data, "small_room")


def test_every_command_answers_with_metrics_of_its_own_outcome() -> None:
    with TestClient(create_app("lab", speed=20)) as client:
        for method, path, body in (
            ("POST", "/api/goal", {"x": 2.2, "y": 2.0}),
            ("POST", "/api/stop", None),
            ("POST", "/api/explore", None),
            ("POST", "/api/stop", None),
        ):
            state = client.request(method, path, json=body).json()
            metrics = state["metrics"]
            assert (metrics["mode"], metrics["status"]) == (state["mode"], state["status"]), path


def test_the_state_that_says_explored_says_what_is_left_unknown() -> None:
    runner = Runner(small_room(), speed=50)
    runner.start()
    try:
        runner.submit(Explore()).result(timeout=60)
        deadline = time.monotonic() + EXPLORE_TIMEOUT
        state = runner.snapshot()
        while state["status"] != "explored" and time.monotonic() < deadline:
            time.sleep(0.001)
            state = runner.snapshot()
        assert state["status"] == "explored", state["status"]
        metrics = state["metrics"]
        assert metrics["status"] == "explored"
        left = metrics["unknown_left"]
        assert left is not None and left["unknown_cells"] >= 0
        assert set(left) >= {"too_close_to_obstacles", "enclosed", "unobservable"}
    finally:
        runner.close()
