"""The service reports the robot's localisation (issue 13): ``GET /api/state``'s ``localisation`` with
the localiser off and on, the stream's copy of it, and the viser view's pose markers and trails.

The runner is driven in the test's own thread, never by its background thread: the app is built with
``start_runner=False`` and the test calls the runner's ``_reset`` and ``_step`` (what its thread
calls), so each state is that of exactly the steps taken, without sleeping or polling.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from server.app import create_app
from server.runner import Runner, pose_json
from server.schemas import LOCALISATION_STATUSES, StateResponse
from server.viz import (
    CIRCLE_SEGMENTS,
    CORRECTED_POSE_RGB,
    ODOMETRY_POSE_RGB,
    POSE_NAMES,
    POSE_RGB,
    POSE_Z,
    TRUE_POSE_RGB,
    PoseMarks,
    Trail,
    Viz,
    pose_marker_segments,
    state_poses,
    yaw_wxyz,
)
from spinoza.agent import AgentConfig
from spinoza.geometry import Pose2
from spinoza.mapping.localisation import LocalisationConfig

STEPS = 120  # control periods of 0.05 s exploring the lab: a few dozen frames, turns past pi included
ZERO = {"x": 0.0, "y": 0.0, "theta": 0.0}


def driven_app(config: AgentConfig | None, steps: int = STEPS) -> FastAPI:
    """The app on the lab whose runner was reset and then stepped ``steps`` times here, exploring."""
    app = create_app("lab", start_runner=False, config=config)
    runner: Runner = app.state.runner
    runner._reset(runner._scenario, None)
    assert runner.agent is not None
    runner.agent.start_exploring()
    for _ in range(steps):
        runner._step()
    return app


def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


@pytest.fixture(scope="module")
def localising() -> Iterator[TestClient]:
    with TestClient(driven_app(AgentConfig(localisation=LocalisationConfig()))) as client:
        yield client


# -- serve passes the robot's config on --------------------------------------------------------------
class BuiltError(Exception):
    """Raised in place of building the app: serve() stops there, before any server runs."""


def test_serve_builds_the_app_with_the_given_config(monkeypatch: pytest.MonkeyPatch) -> None:
    import server.app

    seen: dict[str, Any] = {}

    def create(*args: Any, **kwargs: Any) -> FastAPI:
        seen.update(kwargs)
        raise BuiltError

    monkeypatch.setattr(server.app, "create_app", create)
    config = AgentConfig(localisation=LocalisationConfig())
    sock = socket.socket()
    with pytest.raises(BuiltError):
        server.app.serve("lab", port=0, viser_port=None, sock=sock, config=config)
    assert seen["config"] is config
    assert sock.fileno() == -1  # serve closed the socket it was given


# -- the state -------------------------------------------------------------------------------------
def test_with_the_default_config_the_localiser_is_off_and_the_corrected_pose_is_the_odometry_pose() -> None:
    with TestClient(driven_app(None)) as client:
        state = client.get("/api/state").json()
        agent = runner_of(client).agent
        assert agent is not None
        StateResponse.model_validate(state)
        assert state["error"] is None and state["frames"] > 0
        odometry = pose_json(agent.T_odom_robot)
        assert state["localisation"] == {
            "enabled": False,
            "odometry_pose": odometry,
            "corrected_pose": odometry,
            "T_map_odom": ZERO,
            "status": "off",
            "lost": False,
            "score": 0.0,
            "covariance": None,
            "readings": 0,
            "matched_frames": 0,
            "frames": 0,
            "failures": 0,
        }
        # exploring turned the robot past pi: its odometry heading is reported wrapped
        assert abs(agent.T_odom_robot.theta) > math.pi
        assert -math.pi < odometry["theta"] <= math.pi


def test_with_the_localiser_on_the_state_reports_every_frame_and_the_last_match(
    localising: TestClient,
) -> None:
    state = localising.get("/api/state").json()
    StateResponse.model_validate(state)
    agent = runner_of(localising).agent
    assert agent is not None
    assert state["error"] is None
    loc = state["localisation"]
    assert loc["enabled"] is True
    # the agent counts a frame as the localiser sees it, both from the reset
    assert loc["frames"] > 0 and loc["frames"] == state["frames"]
    assert 0 <= loc["matched_frames"] <= loc["frames"] and loc["readings"] >= 0
    assert agent.localiser is not None and loc["failures"] == agent.localiser.failures
    assert loc["status"] in LOCALISATION_STATUSES and loc["status"] not in ("off", "none")
    assert 0.0 <= loc["score"] <= 1.0 and isinstance(loc["lost"], bool)
    covariance = loc["covariance"]
    assert covariance is None or np.isfinite(np.asarray(covariance, dtype=float)).all()
    assert covariance is None or np.asarray(covariance).shape == (3, 3)
    assert loc["odometry_pose"] == pose_json(agent.T_odom_robot)
    assert loc["corrected_pose"] == pose_json(agent.T_map_robot)
    assert loc["T_map_odom"] == pose_json(agent.T_map_odom)
    for name in ("odometry_pose", "corrected_pose", "T_map_odom"):
        assert -math.pi < loc[name]["theta"] <= math.pi, name
    # the corrected pose is the correction applied to the odometry pose (REP-105: map <- odom <- base_link)
    odometry, correction = (Pose2(**loc[name]) for name in ("odometry_pose", "T_map_odom"))
    expected = correction.compose(odometry).wrapped()
    corrected = loc["corrected_pose"]
    assert (corrected["x"], corrected["y"]) == pytest.approx((expected.x, expected.y), abs=1e-9)
    assert math.remainder(corrected["theta"] - expected.theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_the_stream_sends_the_same_localisation(localising: TestClient) -> None:
    with localising.websocket_connect("/api/stream") as ws:
        streamed = ws.receive_json()
    assert streamed["localisation"] == localising.get("/api/state").json()["localisation"]


def test_the_schema_describes_the_localisation_as_the_robot_s_belief(localising: TestClient) -> None:
    schemas = localising.get("/openapi.json").json()["components"]["schemas"]
    assert "localisation" in schemas["StateResponse"]["required"]
    fields = schemas["LocalisationOut"]["properties"]
    assert set(fields) == set(localising.get("/api/state").json()["localisation"])
    assert "REP-105" in schemas["StateResponse"]["properties"]["localisation"]["description"]
    assert "belief" in fields["corrected_pose"]["description"]


# -- the viser view's trails (pure) ----------------------------------------------------------------
def test_a_trail_keeps_its_last_positions_and_skips_a_standing_robot() -> None:
    trail = Trail()
    for i in range(10):
        trail = trail.after(0.1 * i, (float(i), 0.0), limit=4, step=0.05)
    assert trail.points.tolist() == [[6.0, 0.0], [7.0, 0.0], [8.0, 0.0], [9.0, 0.0]]
    standing = trail.after(1.0, (9.01, 0.0), limit=4, step=0.05)
    assert standing.points is trail.points and standing.time == 1.0
    segments = trail.segments(0.2)
    assert segments.shape == (3, 2, 3) and segments.dtype == np.float32
    assert segments[0] == pytest.approx(np.array([[6.0, 0.0, 0.2], [7.0, 0.0, 0.2]]), abs=1e-6)
    assert Trail().segments(0.2).shape == (0, 2, 3)


def test_a_trail_starts_again_when_the_time_goes_back() -> None:
    trail = Trail().after(5.0, (1.0, 1.0)).after(6.0, (2.0, 1.0))
    assert len(trail.points) == 2
    again = trail.after(0.0, (3.0, 3.0))
    assert again.points.tolist() == [[3.0, 3.0]] and again.time == 0.0
    assert again.after(0.05, (4.0, 3.0)).points.tolist() == [[3.0, 3.0], [4.0, 3.0]]


def test_the_marked_poses_come_from_the_state_truth_and_belief_apart() -> None:
    state = {
        "pose": {"x": 1.0, "y": 2.0, "theta": 0.5},
        "localisation": {
            "odometry_pose": {"x": 1.5, "y": 2.0, "theta": 0.4},
            "corrected_pose": {"x": 1.1, "y": 2.1, "theta": 0.45},
        },
    }
    assert state_poses(state) == {
        "true": Pose2(1.0, 2.0, 0.5),
        "odometry": Pose2(1.5, 2.0, 0.4),
        "corrected": Pose2(1.1, 2.1, 0.45),
    }
    assert set(state_poses({"pose": state["pose"]})) == {"true"}
    assert len({TRUE_POSE_RGB, ODOMETRY_POSE_RGB, CORRECTED_POSE_RGB}) == 3


def test_a_pose_marker_is_a_ring_and_an_arrow_along_x() -> None:
    segments = pose_marker_segments(0.1, arrow=0.4, ring=0.08)
    assert segments.shape == (CIRCLE_SEGMENTS + 3, 2, 3) and np.all(segments[..., 2] == np.float32(0.1))
    ring = segments[:CIRCLE_SEGMENTS, :, :2]
    assert np.hypot(ring[..., 0], ring[..., 1]) == pytest.approx(0.08, abs=1e-6)
    assert segments[CIRCLE_SEGMENTS] == pytest.approx(np.array([[0.0, 0.0, 0.1], [0.4, 0.0, 0.1]]), abs=1e-6)
    assert float(segments[..., 0].max()) == pytest.approx(0.4)


# -- the markers in a scene ------------------------------------------------------------------------
@dataclass
class FakeHandle:
    name: str
    points: np.ndarray
    color: Any
    visible: bool
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    removed: bool = False

    def remove(self) -> None:
        self.removed = True


@dataclass
class FakeScene:
    """What :class:`PoseMarks` uses of viser's scene: the last node added under each name."""

    nodes: dict[str, FakeHandle] = field(default_factory=dict)

    def add_line_segments(
        self, name: str, points: np.ndarray, colors: Any, *, thickness: float, visible: bool = True
    ) -> FakeHandle:
        self.nodes[name] = FakeHandle(name, points, colors, visible)
        return self.nodes[name]


def moving_state(time: float, x: float) -> dict[str, Any]:
    return {
        "time": time,
        "pose": {"x": x, "y": 1.0, "theta": 0.1},
        "localisation": {
            "odometry_pose": {"x": x + 0.2, "y": 1.0, "theta": 0.2},
            "corrected_pose": {"x": x + 0.1, "y": 1.0, "theta": 0.3},
        },
    }


def test_the_markers_follow_their_poses_and_the_trails_restart_on_a_reset() -> None:
    scene = FakeScene()
    marks = PoseMarks(scene)  # type: ignore[arg-type]
    for i in range(5):
        marks.draw(moving_state(0.5 * i, 1.0 + 0.5 * i), world_token=1)
    assert set(marks.markers) == set(POSE_NAMES)
    for name, pose in state_poses(moving_state(2.0, 3.0)).items():
        marker = scene.nodes[f"/poses/{name}/marker"]
        assert marker.position == (pose.x, pose.y, 0.0) and marker.wxyz == yaw_wxyz(pose.theta)
        assert marker.color == POSE_RGB[name]
        trail = scene.nodes[f"/poses/{name}/trail"]
        assert trail.points.shape == (4, 2, 3) and np.all(trail.points[..., 2] == np.float32(POSE_Z[name]))
        assert trail.points[-1, 1, 0] == pytest.approx(pose.x)
    marks.draw(moving_state(0.0, 5.0), world_token=1)  # the time went back: a reset
    assert all(len(marks.trails[name].points) == 1 for name in POSE_NAMES)
    assert all(scene.nodes[f"/poses/{name}/trail"].removed for name in POSE_NAMES)
    marks.draw(moving_state(0.5, 6.0), world_token=1)
    marks.draw(moving_state(1.0, 7.0), world_token=2)  # another world, seen too late for the time to go back
    assert all(len(marks.trails[name].points) == 1 for name in POSE_NAMES)
    marks.set_visible(False)
    assert not any(handle.visible for handle in [*marks.markers.values(), *marks.trail_lines.values()])


def test_the_view_marks_the_three_poses_and_its_checkbox_toggles_them(localising: TestClient) -> None:
    runner = runner_of(localising)
    view = Viz(runner, port=0)
    try:
        view.refresh()
        state = runner.snapshot()
        poses = state_poses(state)
        assert set(poses) == set(POSE_NAMES) == set(view.poses.markers)
        for name, pose in poses.items():
            position = np.asarray(view.poses.markers[name].position)
            assert position[:2] == pytest.approx([pose.x, pose.y], abs=1e-6), name
        assert poses["corrected"] == Pose2(**state["localisation"]["corrected_pose"])
        view._show_poses.value = False  # type: ignore[misc]  # the toggle (viser calls its callback then too)
        assert not any(marker.visible for marker in view.poses.markers.values())
        view._show_poses.value = True  # type: ignore[misc]
        assert all(marker.visible for marker in view.poses.markers.values())
    finally:
        view.close()
