"""``GET /api/world`` and ``/api/world/movers``: the simulation's true walls, obstacles and walkers,
marked as truth, for the dashboard to draw."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.runner import Runner
from spinoza import geometry
from spinoza.sim.scenario import load_scenario


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app("maze", speed=20)) as c:
        yield c


def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


def reset(client: TestClient, scenario: str) -> None:
    assert client.post("/api/reset", json={"scenario": scenario}).status_code == 200


def test_the_world_is_marked_as_truth(client: TestClient) -> None:
    reset(client, "maze")
    for path in ("/api/world", "/api/world/movers"):
        body = client.get(path).json()
        assert body["truth"] is True
        assert "true world" in body["description"] and "never" in body["description"]
        assert body["scenario"] == "maze"


def test_the_maze_walls_are_the_scenarios_segments(client: TestClient) -> None:
    reset(client, "maze")
    body = client.get("/api/world").json()
    scenario = load_scenario("maze")
    expected = [
        rect for wall in scenario.walls for rect in geometry.wall_rectangles(wall.points, wall.thickness)
    ]
    assert body["size"] == [10.0, 10.0]
    assert len(body["walls"]) == len(expected) > 0
    for got, rect in zip(body["walls"], expected, strict=True):
        assert got["kind"] == "wall" and got["radius"] is None
        assert np.allclose(got["outline"], rect, atol=1e-4)
    assert body["obstacles"] == [] and body["movers"] == []


def test_the_obstacles_are_those_of_the_obstacles_endpoint(client: TestClient) -> None:
    reset(client, "lab")
    body = client.get("/api/world").json()
    ids = sorted(o["id"] for o in client.get("/api/obstacles").json())
    assert sorted(o["key"] for o in body["obstacles"]) == ids
    added = client.post(
        "/api/obstacles", json={"type": "circle", "center": [9.0, 8.0], "radius": 0.3, "height": 1.0}
    ).json()
    after = client.get("/api/world").json()
    assert after["static_key"] != body["static_key"]
    circle = next(o for o in after["obstacles"] if o["key"] == added["id"])
    assert circle["center"] == [9.0, 8.0] and circle["radius"] == 0.3 and circle["outline"] is None


def test_the_walkers_are_where_the_simulation_has_them(client: TestClient) -> None:
    reset(client, "people")
    assert client.post("/api/sim", json={"running": False}).status_code == 200
    body = client.get("/api/world/movers").json()
    world = runner_of(client).sim.world
    assert world is not None
    truth = world.mover_solids()
    assert len(body["movers"]) == len(truth) == 4
    for got, solid in zip(body["movers"], truth, strict=True):
        assert got["kind"] == "mover"
        assert got["center"] == pytest.approx(solid.center, abs=1e-4)
        assert got["radius"] == pytest.approx(solid.radius)
    assert client.get("/api/world").json()["movers"] == body["movers"]
    # they walk on while the simulation runs
    assert client.post("/api/sim", json={"running": True}).status_code == 200
    time_before = body["time"]
    moved = body
    for _ in range(200):
        moved = client.get("/api/world/movers").json()
        if moved["time"] > time_before + 1.0:
            break
        client.get("/api/state")  # let the runner step
    assert moved["time"] > time_before
    assert moved["movers"][0]["center"] != body["movers"][0]["center"]


def test_the_schema_says_it_is_truth_for_display_only(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    for path in ("/api/world", "/api/world/movers"):
        operation = schema["paths"][path]["get"]
        assert "TRUTH" in operation["summary"] and "display only" in operation["summary"]
    world = schema["components"]["schemas"]["TrueWorld"]
    assert "TRUTH" in world["description"] and "never" in world["description"]
    assert world["properties"]["truth"]["const"] is True
