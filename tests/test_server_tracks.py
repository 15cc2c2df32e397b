"""The robot's tracks in ``GET /api/state``: a Track as plain values (exact), and, over a live runner on
``people`` with the tracker on, the listed tracks are the agent's confirmed ones, inside the map."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient

from server.app import create_app
from server.runner import Runner
from server.schemas import StateResponse, TrackOut
from server.tracks import PREDICTION_TIMES, track_json, tracks_json
from spinoza.agent import AgentConfig
from spinoza.mapping.tracking import Track, TrackerConfig, Tracks
from spinoza.navigation.yielding import YieldConfig

TRACK_TIMEOUT = 300.0  # wall s at most until the robot confirms a track in `people`
FIELDS = {"id", "x", "y", "vx", "vy", "radius", "moving", "settled", "stamp", "predicted"}


def hand_track(
    track_id: int = 7,
    mean: tuple[float, float, float, float] = (1.0, 2.0, 0.4, -0.2),
    stamp: float = 10.0,
    hits: int = 3,
    moving: bool = True,
    settled: bool = False,
) -> Track:
    return Track(
        track_id,
        np.array(mean),
        np.eye(4) * 0.01,
        stamp,
        radius=0.25,
        last_seen=stamp,
        hits=hits,
        moving=moving,
        settled=settled,
    )


# -- the conversion -------------------------------------------------------------------------------
def test_a_track_becomes_its_values_and_its_centre_predicted_at_its_velocity() -> None:
    out = track_json(hand_track(), now=10.0)
    assert PREDICTION_TIMES == (0.5, 1.0, 1.5, 2.0)
    assert out == {
        "id": 7,
        "x": 1.0,
        "y": 2.0,
        "vx": 0.4,
        "vy": -0.2,
        "radius": 0.25,
        "moving": True,
        "settled": False,
        "stamp": 10.0,
        "predicted": [[1.2, 1.9], [1.4, 1.8], [1.6, 1.7], [1.8, 1.6]],
    }
    TrackOut.model_validate(out)


def test_the_prediction_counts_from_the_state_s_time_not_the_track_s_frame() -> None:
    # estimated at 10 s, published at 10.5 s: 0.5 s ahead of the state is 1 s after the estimate
    out = track_json(hand_track(stamp=10.0), now=10.5)
    assert (out["x"], out["y"], out["stamp"]) == (1.0, 2.0, 10.0)
    assert out["predicted"] == [[1.4, 1.8], [1.6, 1.7], [1.8, 1.6], [2.0, 1.5]]


def test_a_settled_track_is_predicted_where_it_stands() -> None:
    out = track_json(hand_track(mean=(3.0, 4.0, 0.1, 0.1), moving=False, settled=True), now=12.0)
    assert out["predicted"] == [[3.0, 4.0]] * 4
    assert (out["moving"], out["settled"]) == (False, True)


def test_only_confirmed_tracks_are_listed() -> None:
    tracks = Tracks((hand_track(1, hits=1), hand_track(2, hits=2), hand_track(3, hits=5)), next_id=4)
    assert [t["id"] for t in tracks_json(tracks, now=10.0)] == [2, 3]
    assert tracks_json(Tracks(), now=0.0) == []


# -- over a live runner ---------------------------------------------------------------------------
def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


def confirmed_ids(runner: Runner) -> list[int]:
    assert runner.agent is not None
    return [t.id for t in runner.agent.tracks.tracks if t.confirmed]


@pytest.fixture
def tracker_on() -> Iterator[TestClient]:
    config = AgentConfig(tracker=TrackerConfig(), yielding=YieldConfig())
    with TestClient(create_app("people", seed=1, speed=20, config=config)) as client:
        yield client


def test_with_the_tracker_on_the_state_lists_the_agent_s_confirmed_tracks(tracker_on: TestClient) -> None:
    client = tracker_on
    assert client.post("/api/explore").status_code == 200
    deadline = time.monotonic() + TRACK_TIMEOUT
    while not client.get("/api/state").json()["tracks"]:
        assert time.monotonic() < deadline, "no track confirmed in people"
        time.sleep(0.05)
    # paused, the agent no longer changes: the state and the agent can be compared
    state = client.post("/api/sim", json={"running": False}).json()
    assert state == client.get("/api/state").json()
    StateResponse.model_validate(state)
    tracks = state["tracks"]
    assert [t["id"] for t in tracks] == confirmed_ids(runner_of(client)) != []
    grid = client.get("/api/map").json()
    (x0, y0), res = grid["origin"], grid["resolution"]
    for track in tracks:
        assert set(track) == FIELDS
        assert x0 <= track["x"] <= x0 + grid["width"] * res, track
        assert y0 <= track["y"] <= y0 + grid["height"] * res, track
        assert track["radius"] > 0 and len(track["predicted"]) == len(PREDICTION_TIMES)
        assert track["stamp"] <= state["time"]


def test_with_the_default_config_the_listed_tracks_are_the_agent_s_confirmed_ones() -> None:
    with TestClient(create_app("people", seed=1, speed=20)) as client:
        assert client.post("/api/explore").status_code == 200
        time.sleep(1.0)  # a few frames
        state = client.post("/api/sim", json={"running": False}).json()
        StateResponse.model_validate(state)
        assert state["frames"] > 0
        assert [t["id"] for t in state["tracks"]] == confirmed_ids(runner_of(client))
