"""The viser view: its pure geometry helpers with exact values, and the view over a live runner (clicks,
drags and sliders become the runner's commands; echoes of the runner's own state do not)."""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
import viser
import viser.transforms as vtf
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect as ws_connect
from websockets.typing import Origin, Subprotocol

from server import runner as commands
from server.runner import Runner
from server.security import TOKEN_COOKIE, Policy
from server.tracks import track_json
from server.viz import (
    BLOCKED_RGB,
    CIRCLE_SEGMENTS,
    CLEAR_RGB,
    TRACK_MOVING_RGB,
    TRACK_STANDING_RGB,
    TRACK_Z,
    UNKNOWN_RGB,
    Viz,
    field_rgb,
    floor_hit,
    occupancy_rgb,
    on_client,
    planar_points,
    solids_mesh,
    stereo_points,
    track_segments,
    yaw_wxyz,
)
from spinoza.geometry import Pose2, box_corners
from spinoza.mapping import grid
from spinoza.mapping.tracking import Track
from spinoza.sim.render import RigConfig, make_rig
from spinoza.sim.scenario import TableSpec, TextureSpec
from spinoza.sim.world import Solid, table_solids

TEXTURE = TextureSpec(name="noise")


def mesh_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume by the divergence theorem: positive for a closed mesh with outward faces."""
    v = vertices.astype(np.float64)[faces]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


# -- pure helpers ---------------------------------------------------------------------------------
def test_occupancy_texture_colours_each_class_and_keeps_the_grid_rows() -> None:
    classes = np.array([[grid.CLEAR, grid.BLOCKED, grid.UNKNOWN], [grid.UNKNOWN, grid.UNKNOWN, grid.CLEAR]])
    image = occupancy_rgb(classes.astype(np.int8))
    assert image.shape == (2, 3, 3) and image.dtype == np.uint8
    # row 0 of the grid (minimum y, south) is the image's first row: viser draws an image's row 0
    # towards -y (its image plane is turned by pi about x)
    assert [tuple(p) for p in image[0]] == [CLEAR_RGB, BLOCKED_RGB, UNKNOWN_RGB]
    assert [tuple(p) for p in image[1]] == [UNKNOWN_RGB, UNKNOWN_RGB, CLEAR_RGB]


def test_field_texture_keeps_the_grid_rows() -> None:
    field_ = np.array([[0.0, 0.0], [1.0, np.inf]])  # row 0 (south) low, the north-east cell not finite
    image = field_rgb(field_).astype(int)
    assert image[0].sum() < image[1, 0].sum()
    assert tuple(image[1, 1]) == (0, 0, 0)


def test_field_texture_is_black_where_not_finite_and_keeps_the_order_of_values() -> None:
    field_ = np.array([[0.0, 1.0, 2.0, np.inf]])
    image = field_rgb(field_).astype(int)
    assert tuple(image[0, 3]) == (0, 0, 0)
    brightness = image[0, :3].sum(axis=1)
    assert brightness[0] < brightness[1] < brightness[2]  # viridis runs dark to light


def test_a_box_mesh_is_closed_outward_and_holds_the_box_volume() -> None:
    box = Solid("obstacle", 1, 0.75, TEXTURE, outline=box_corners((2.0, 3.0), (0.5, 0.4), 0.3))
    vertices, faces = solids_mesh([box])
    assert vertices.dtype == np.float32 and faces.dtype == np.uint32
    assert mesh_volume(vertices, faces) == pytest.approx(0.5 * 0.4 * 0.75, rel=1e-5)
    assert vertices[:, 2].min() == 0.0 and vertices[:, 2].max() == pytest.approx(0.75)


def test_a_table_is_drawn_as_four_leg_boxes_and_a_closed_raised_top() -> None:
    spec = TableSpec(type="table", center=(2.0, 3.0), size=(1.2, 0.7), angle=0.3)
    solids = table_solids(7, spec)
    vertices, faces = solids_mesh(solids)
    # legs 0.05 x 0.05 x 0.68 m and the top 1.2 x 0.7 x 0.04 m, each closed with outward faces
    assert mesh_volume(vertices, faces) == pytest.approx(4 * 0.05**2 * 0.68 + 1.2 * 0.7 * 0.04, rel=1e-5)
    top_vertices, top_faces = solids_mesh(solids[-1:])
    assert top_vertices[:, 2].min() == pytest.approx(0.68) and top_vertices[:, 2].max() == pytest.approx(0.72)
    assert mesh_volume(top_vertices, top_faces) == pytest.approx(1.2 * 0.7 * 0.04, rel=1e-5)


def test_a_circle_is_a_prism_of_its_segments_and_meshes_add_up() -> None:
    circle = Solid("mover", 0, 1.5, TEXTURE, center=(1.0, 1.0), radius=0.3)
    box = Solid("wall", 0, 2.0, TEXTURE, outline=box_corners((5.0, 5.0), (1.0, 0.1), 0.0))
    n = CIRCLE_SEGMENTS
    polygon_area = 0.5 * n * 0.3**2 * math.sin(2 * math.pi / n)
    vertices, faces = solids_mesh([circle, box])
    assert mesh_volume(vertices, faces) == pytest.approx(polygon_area * 1.5 + 1.0 * 0.1 * 2.0, rel=1e-5)
    empty_vertices, empty_faces = solids_mesh([])
    assert empty_vertices.shape == (0, 3) and empty_faces.shape == (0, 3)


@pytest.mark.parametrize("tilt", [0.0, 0.2])
def test_stereo_points_project_back_to_their_pixels_at_the_depth_of_their_disparity(tilt: float) -> None:
    rig = make_rig(RigConfig(tilt=tilt))
    cam = rig.camera("ref")
    fb = cam.fx * rig.config.baseline
    disparity = np.full((cam.height, cam.width), np.nan, dtype=np.float32)
    disparity[60, 30] = 5.0
    disparity[10, 100] = 12.5
    pose = Pose2(3.0, -1.0, 0.7)
    points, pixels = stereo_points(disparity, rig, fb, pose)
    assert points.shape == (2, 3) and pixels.tolist() == [[10, 100], [60, 30]]
    # world -> robot frame, then through the camera model
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    d = points.astype(np.float64) - [pose.x, pose.y, 0.0]
    robot = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]])
    assert cam.project(robot) == pytest.approx(np.array([[100.0, 10.0], [30.0, 60.0]]), abs=1e-3)
    depth = (robot - np.asarray(cam.position)) @ cam.R_robot_camera[:, 2]
    assert depth == pytest.approx([fb / 12.5, fb / 5.0], rel=1e-5)


def test_planar_points_sit_at_their_bearing_and_range_from_the_pose() -> None:
    bearing = np.array([0.0, math.pi / 2, np.nan])
    range_ = np.array([2.0, 1.0, 3.0])
    valid = np.array([True, True, False])
    points = planar_points(bearing, range_, valid, Pose2(1.0, 1.0, math.pi / 2), z=0.05)
    assert points == pytest.approx(np.array([[1.0, 3.0, 0.05], [0.0, 1.0, 0.05]]), abs=1e-6)


def test_floor_hit_meets_z0_ahead_and_never_behind_or_upwards() -> None:
    assert floor_hit((1.0, 2.0, 4.0), (0.5, 0.0, -1.0)) == pytest.approx((3.0, 2.0))
    assert floor_hit((1.0, 2.0, 4.0), (0.0, 0.0, 1.0)) is None
    assert floor_hit((1.0, 2.0, 4.0), (1.0, 0.0, 0.0)) is None
    assert floor_hit((1.0, 2.0, -1.0), (0.0, 0.0, -1.0)) is None  # below the floor, looking down


def test_yaw_quaternion_is_viser_s_rotation_about_z() -> None:
    for theta in (0.0, 0.4, -2.5, math.pi):
        assert np.asarray(yaw_wxyz(theta)) == pytest.approx(vtf.SO3.from_z_radians(theta).wxyz, abs=1e-12)


def test_a_track_is_drawn_as_its_ring_and_its_predicted_path() -> None:
    track = {"x": 2.0, "y": 3.0, "radius": 0.3, "predicted": [[2.5, 3.0], [3.0, 3.0], [3.5, 3.0], [4.0, 3.0]]}
    segments = track_segments(track).astype(np.float64)
    assert segments.shape == (CIRCLE_SEGMENTS + 4, 2, 3)
    assert np.all(segments[:, :, 2] == np.float32(TRACK_Z))
    ring, path = segments[:CIRCLE_SEGMENTS], segments[CIRCLE_SEGMENTS:]
    radii = np.hypot(ring[:, :, 0] - 2.0, ring[:, :, 1] - 3.0)
    assert radii == pytest.approx(np.full((CIRCLE_SEGMENTS, 2), 0.3))
    assert np.array_equal(ring[1:, 0], ring[:-1, 1]) and ring[-1, 1] == pytest.approx(ring[0, 0])  # closed
    assert path[:, :, :2].tolist() == [
        [[2.0, 3.0], [2.5, 3.0]],
        [[2.5, 3.0], [3.0, 3.0]],
        [[3.0, 3.0], [3.5, 3.0]],
        [[3.5, 3.0], [4.0, 3.0]],
    ]


@dataclass
class FakeClient:
    """Stands in for a viser client: records the notifications the view shows it."""

    notes: list[tuple[str, str]] = field(default_factory=list)

    def add_notification(self, title: str, body: str, **_: Any) -> None:
        self.notes.append((title, body))


@dataclass
class FakeEvent:
    client: Any


def test_on_client_passes_client_events_and_drops_the_server_s_own_echoes() -> None:
    class Handle:
        def __init__(self) -> None:
            self.callbacks: list[Any] = []

        def on_update(self, func: Any) -> Any:
            self.callbacks.append(func)
            return func

    handle, seen = Handle(), []
    on_client(handle, seen.append)
    handle.callbacks[0](FakeEvent(client=None))
    assert seen == []
    event = FakeEvent(client=FakeClient())
    handle.callbacks[0](event)
    assert seen == [event]


# -- the view over a live runner -----------------------------------------------------------------
@pytest.fixture(scope="module")
def viz() -> Iterator[Viz]:
    runner = Runner("lab", speed=1.0)
    runner.start()
    runner.submit(commands.SetSim(running=False)).result(timeout=30)
    view = Viz(runner, port=0)
    view.refresh()
    try:
        yield view
    finally:
        view.close()
        runner.close()


def test_the_view_draws_the_grid_the_true_world_the_robot_and_the_cloud(viz: Viz) -> None:
    data = viz.runner.published()
    classes = grid.classify(data.grid.values, data.grid_config)
    texture = viz._drawn["/floor/occupancy"]
    assert np.array_equal(texture.image, occupancy_rgb(classes))
    walls = viz._drawn["/world/walls"]
    assert len(walls.faces) > 0 and float(walls.vertices[:, 2].max()) > 2.0
    assert data.perception is not None and data.perception.stereo is not None
    valid = np.isfinite(data.perception.stereo.disparity).sum()
    assert valid > 100 and len(viz._drawn["/perception/cloud"].points) == valid
    pose = viz.runner.snapshot()["pose"]
    assert np.asarray(viz._drawn["/robot"].position)[:2] == pytest.approx([pose["x"], pose["y"]], abs=1e-6)
    assert {f"/robot/cameras/{name}" for name in ("ref", "left", "top")} <= set(viz._drawn)


def test_a_floor_click_sets_the_goal_through_the_runner(viz: Viz) -> None:
    viz.click(2.2, 2.0)
    assert viz.runner.snapshot()["goal"] == pytest.approx([2.2, 2.0])
    viz._send(commands.Stop())


def test_a_click_outside_the_world_is_refused_to_the_client_and_changes_nothing(viz: Viz) -> None:
    before = viz.runner.snapshot()["goal"]
    client = FakeClient()
    assert viz.click(-5.0, 2.0, client) is None  # type: ignore[arg-type]
    assert viz.runner.snapshot()["goal"] == before
    assert len(client.notes) == 1 and "outside" in client.notes[0][1]


def test_in_box_mode_a_click_adds_a_box_and_a_drag_handle_moves_it(viz: Viz) -> None:
    viz.click_mode = "box"
    try:
        obstacle_id = viz.click(9.0, 2.0)
    finally:
        viz.click_mode = "goal"
    spec = viz.runner.obstacles()[obstacle_id]
    assert spec.type == "box" and spec.center == pytest.approx((9.0, 2.0))
    viz.refresh()
    handle = viz._handles[obstacle_id]
    assert np.asarray(handle.position)[:2] == pytest.approx([9.0, 2.0])
    handle.position = (9.5, 2.5, 1.0)
    # what viser calls when a client drags the handle
    for callback in handle._impl_aux.update_cb:
        callback(FakeEvent(client=FakeClient()))
    assert viz.runner.obstacles()[obstacle_id].center == pytest.approx((9.5, 2.5))
    viz._send(commands.DeleteObstacle(obstacle_id))
    viz.refresh()
    assert obstacle_id not in viz._handles


def test_a_parameter_slider_changes_the_runner_and_its_echo_sends_nothing(viz: Viz) -> None:
    slider = viz._sliders["alpha_max"]
    slider.value = 12.0  # a server-side assignment (viser calls the callbacks with no client)
    assert viz.runner.params()["alpha_max"] == 8.0
    for callback in slider._impl.update_cb:  # what viser calls when a client moves it
        callback(FakeEvent(client=FakeClient()))
    assert viz.runner.params()["alpha_max"] == 12.0
    assert viz.runner.agent is not None and viz.runner.agent.stages.planner.alpha_max == 12.0
    viz._send(commands.SetParams({"alpha_max": 8.0}))


def test_a_reset_made_elsewhere_shows_in_the_gui_without_a_command_back(
    viz: Viz, monkeypatch: pytest.MonkeyPatch
) -> None:
    viz._send(commands.Reset("corridor_loop", None))
    sent: list[commands.Command] = []
    submit = viz.runner.submit
    monkeypatch.setattr(viz.runner, "submit", lambda cmd: sent.append(cmd) or submit(cmd))
    deadline = time.monotonic() + 10
    while viz._scenario.value != "corridor_loop":
        viz.refresh()
        assert time.monotonic() < deadline
    assert sent == []
    monkeypatch.undo()
    viz._send(commands.Reset("lab", None))
    viz.refresh()
    assert viz._scenario.value == "lab"


def test_a_listed_track_gets_its_node_which_goes_when_the_track_does(
    viz: Viz, monkeypatch: pytest.MonkeyPatch
) -> None:
    moving = Track(7, np.array([3.0, 2.0, 0.5, 0.0]), np.eye(4), 4.0, 0.25, 4.0, hits=3, moving=True)
    standing = Track(9, np.array([6.0, 5.0, 0.0, 0.0]), np.eye(4), 4.0, 0.2, 4.0, hits=5, settled=True)
    listed = [track_json(moving, 4.0), track_json(standing, 4.0)]
    snapshot = viz.runner.snapshot
    monkeypatch.setattr(viz.runner, "snapshot", lambda: {**snapshot(), "tracks": listed})
    viz.refresh()
    nodes = viz.server.scene._handle_from_node_name
    assert set(viz.tracks.handles) == {7, 9} and {"/tracks/7", "/tracks/9"} <= set(nodes)
    drawn = viz.tracks.handles[7]
    assert np.array_equal(drawn.points, track_segments(listed[0]))
    assert tuple(drawn.colors.reshape(-1, 3)[0]) == TRACK_MOVING_RGB
    assert tuple(viz.tracks.handles[9].colors.reshape(-1, 3)[0]) == TRACK_STANDING_RGB
    viz._show_tracks.value = False  # the toggle (viser calls its callback on assignment too)
    assert not drawn.visible and not viz.tracks.handles[9].visible
    viz._show_tracks.value = True
    assert drawn.visible
    listed.pop(0)  # track 7 is no longer listed
    viz.refresh()
    assert set(viz.tracks.handles) == {9} and "/tracks/7" not in nodes and "/tracks/9" in nodes
    monkeypatch.undo()
    viz.refresh()  # the lab's runner has no tracks
    assert viz.tracks.handles == {} and "/tracks/9" not in nodes


# -- viser's own server is guarded as REST is (issue 16, item 1) ------------------------------------------
def viser_subprotocol() -> Subprotocol:
    return Subprotocol(f"viser-v{viser.__version__}")


def raw_get(port: int, host: str) -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        sock.sendall(f"GET / HTTP/1.1\r\nHost: {host}\r\n\r\n".encode())
        return sock.recv(65536)


def test_viser_refuses_a_websocket_from_another_origin(viz: Viz) -> None:
    url = f"ws://127.0.0.1:{viz.port}"
    for origin in ("http://evil.example", "http://127.0.0.1:9", "null"):
        with pytest.raises(InvalidStatus) as refused:
            ws_connect(url, origin=Origin(origin), subprotocols=[viser_subprotocol()], open_timeout=30)
        assert refused.value.response.status_code == 403
        assert b"cross-origin WebSocket refused" in refused.value.response.body
    own = Origin(f"http://127.0.0.1:{viz.port}")
    with ws_connect(url, origin=own, subprotocols=[viser_subprotocol()], open_timeout=30) as ws:
        assert ws.recv(timeout=30)  # the scene's first messages


def test_viser_refuses_a_foreign_host_and_serves_its_page_to_its_own(viz: Viz) -> None:
    assert raw_get(viz.port, "evil.example").startswith(b"HTTP/1.1 421")
    assert raw_get(viz.port, f"127.0.0.1:{viz.port}").startswith(b"HTTP/1.1 200")


def test_viser_with_a_token_asks_for_it(viz: Viz) -> None:
    token = "viser-token-for-tests-only"
    guarded = Viz(viz.runner, port=0, policy=Policy.create(token=token))
    try:
        url, own = f"ws://127.0.0.1:{guarded.port}", Origin(f"http://127.0.0.1:{guarded.port}")
        with pytest.raises(InvalidStatus) as refused:
            ws_connect(url, origin=own, subprotocols=[viser_subprotocol()], open_timeout=30)
        assert refused.value.response.status_code == 401
        cookie = {"Cookie": f"{TOKEN_COOKIE}={token}"}
        with ws_connect(
            url, origin=own, subprotocols=[viser_subprotocol()], additional_headers=cookie, open_timeout=30
        ) as ws:
            assert ws.recv(timeout=30)
    finally:
        guarded.close()
