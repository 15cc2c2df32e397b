"""``GET /api/world`` and ``/api/world/movers``: the simulation's true walls, obstacles and walkers,
marked as truth, for the dashboard to draw."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.runner import Runner
from spinoza import geometry, metrics
from spinoza.mapping import grid
from spinoza.sim.scenario import BoxSpec, load_scenario, obstacle_polygon
from spinoza.sim.world import Solid, rasterize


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


def test_a_table_added_by_rest_is_one_obstacle_of_five_solids_that_moves_and_goes_whole(
    client: TestClient,
) -> None:
    reset(client, "lab")
    table = {"type": "table", "center": [8.0, 2.5], "size": [1.2, 0.7], "texture": "wood"}
    response = client.post("/api/obstacles", json=table)
    assert response.status_code == 201
    added = response.json()
    assert added["spec"]["type"] == "table" and added["spec"]["height"] == 0.72
    solids = [o for o in client.get("/api/world").json()["obstacles"] if o["key"] == added["id"]]
    assert [(s["base"], s["height"]) for s in solids] == [(0.0, 0.68)] * 4 + [(0.68, 0.72)]
    moved = client.patch(f"/api/obstacles/{added['id']}", json={"center": [8.5, 2.6], "angle": 0.5}).json()
    assert moved["spec"]["center"] == [8.5, 2.6] and moved["spec"]["angle"] == 0.5
    solids = [o for o in client.get("/api/world").json()["obstacles"] if o["key"] == added["id"]]
    assert len(solids) == 5
    assert np.allclose(solids[-1]["outline"], geometry.box_corners((8.5, 2.6), (1.2, 0.7), 0.5), atol=1e-4)
    assert client.delete(f"/api/obstacles/{added['id']}").status_code == 200
    assert not [o for o in client.get("/api/world").json()["obstacles"] if o["key"] == added["id"]]


def test_a_bad_table_is_refused_with_422_naming_the_field(client: TestClient) -> None:
    table = {"type": "table", "center": [8.0, 2.5], "size": [1.2, 0.7], "top_thickness": 0.9}
    response = client.post("/api/obstacles", json=table)
    assert response.status_code == 422
    assert "top_thickness" in response.text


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


# -- the map follows REST edits (issue 12) ---------------------------------------------------------


def _last_change_matched(client: TestClient, changes_before: int, timeout: float = 60.0) -> dict[str, Any]:
    """Wait until the metrics list a new map change whose every cell in view the map has right."""
    deadline = time.monotonic() + timeout
    while True:
        changes = client.get("/api/metrics").json()["map_changes"]
        if len(changes) > changes_before and changes[-1]["matched"]:
            last: dict[str, Any] = changes[-1]
            return last
        assert time.monotonic() < deadline, f"the map did not take the change: {changes[changes_before:]}"
        time.sleep(0.1)


def _cells_of(spec: BoxSpec) -> np.ndarray:
    """int[N, 2]: the lab's truth-raster cells (row, column) that the box covers."""
    solid = Solid("obstacle", 0, spec.height, spec.texture, outline=obstacle_polygon(spec))
    return np.argwhere(rasterize([solid], (12.0, 10.0), 0.05))


def _classes_at(client: TestClient, cells: np.ndarray) -> np.ndarray:
    """The map's classes at truth-raster ``cells``; the map covers its known extent, from its origin
    (unknown, -1, where it has no cell)."""
    body = client.get("/api/map").json()
    occupancy = np.array(body["occupancy"], dtype=np.int8)
    res, (ox, oy) = body["resolution"], body["origin"]
    rows, cols = cells[:, 0] - round(oy / res), cells[:, 1] - round(ox / res)
    inside = (rows >= 0) & (rows < occupancy.shape[0]) & (cols >= 0) & (cols < occupancy.shape[1])
    out = np.full(len(cells), -1, dtype=np.int8)
    out[inside] = occupancy[rows[inside], cols[inside]]
    return out


def test_a_deleted_obstacles_cells_turn_clear_and_a_dropped_boxs_blocked_once_the_robot_sees_them(
    client: TestClient,
) -> None:
    reset(client, "lab")  # the robot stands idle at (1.2, 1.2), facing 0.6 rad
    x, y = 1.2 + 1.3 * math.cos(0.6), 1.2 + 1.3 * math.sin(0.6)  # 1.3 m ahead of it
    box = {"type": "box", "center": [round(x, 2), round(y, 2)], "size": [0.4, 0.4], "height": 0.9}
    footprint = _cells_of(BoxSpec.model_validate(box))
    seen = 0
    first = client.post("/api/obstacles", json=box).json()["id"]
    _last_change_matched(client, seen)
    seen += 1
    assert np.any(_classes_at(client, footprint) == grid.BLOCKED)  # the map has the box

    assert client.delete(f"/api/obstacles/{first}").status_code == 200
    change = _last_change_matched(client, seen)
    seen += 1
    assert change["actions"] == ["remove"] and change["cells"] == len(footprint)
    assert np.all(_classes_at(client, footprint) == grid.CLEAR)

    assert client.post("/api/obstacles", json=box).status_code == 201  # dropped on floor now seen clear
    change = _last_change_matched(client, seen)
    assert change["actions"] == ["add"]
    assert client.post("/api/sim", json={"running": False}).status_code == 200
    try:
        sim = runner_of(client).sim
        assert sim.world is not None
        half_fov = math.radians(load_scenario("lab").rig.hfov_deg) / 2
        faces = footprint[metrics.cells_in_view(sim.world, sim.T_world_robot, footprint, 0.05, half_fov)]
        assert len(faces) >= 8  # the two faces towards the robot
        assert np.all(_classes_at(client, faces) == grid.BLOCKED)
    finally:
        client.post("/api/sim", json={"running": True})
