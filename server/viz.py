"""The viser view (DESIGN 5): what the robot sees and thinks, in 3-D, with controls.

A façade over the runner: it reads only :meth:`Runner.published` / :meth:`Runner.snapshot` (immutable
data the runner thread publishes) and changes the simulation only through :meth:`Runner.submit`, the
same commands the REST routes send. Its own thread watches the snapshot and redraws the robot's pose
whenever the simulated time moves, and everything else (grid texture, point cloud, images) once per
new stereo frame, so the simulation never waits for the view.

Scene (world frame: x east, y north, z up, metres):

* ``/floor/occupancy`` the occupancy grid as a texture (clear light, blocked dark, unknown blue-grey);
  ``/floor/distance`` and ``/floor/cost`` the distance and cost fields (the GUI picks which one shows);
* ``/world/walls``, ``/world/obstacles``, ``/world/movers`` the true world (toggle), for comparison;
* ``/robot`` at the true pose, with ``/robot/cameras/{ref,left,top}`` frustums showing each image;
* ``/perception/cloud`` the stereo point cloud and ``/perception/planar`` the planar map, both placed
  at the *corrected* pose the grid was updated at (what the robot believes, not the truth; the
  odometry pose while the localiser is off);
* ``/poses/{true,odometry,corrected}/marker`` an arrow at each of three poses, and
  ``/poses/{...}/trail`` its trail through its last positions (toggle): the true pose (the state's
  ``pose``), and the robot's beliefs, its odometry pose and its corrected pose (the state's
  ``localisation``); amber, magenta and blue;
* ``/plan/path``, ``/plan/goal``; ``/edit/{id}`` a drag handle on every obstacle;
* ``/tracks/{id}`` each confirmed track of the robot's tracker (its belief, not the truth): its disc's
  outline (cyan moving, violet standing) and its predicted path to 2 s ahead (toggle).

A click on the floor sets a goal (or, with "click adds" set to box, adds a box there); dragging a
handle moves its obstacle. Refusals are shown to the client as a notification and change nothing.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import cv2
import numpy as np
import viser
import viser.transforms as vtf

from server import runner as commands
from server.runner import PARAMS, Published, Runner, distance_field, field_to_grey, seen_images
from server.security import Policy, check, header_map, token_cookie
from spinoza.geometry import Pose2, triangulate
from spinoza.mapping import grid
from spinoza.sim.render import CAMERA_NAMES, Rig
from spinoza.sim.scenario import BoxSpec, obstacle_center, shipped_scenarios
from spinoza.sim.world import Solid

DEFAULT_VISER_PORT = 8080
POLL_PERIOD = 0.05  # wall s between looks at the runner's snapshot (pose redraws at up to 20 Hz)
ANSWER_TIMEOUT = 5.0  # s a GUI callback waits for the runner's answer
CIRCLE_SEGMENTS = 24  # sides of the prism drawn for a circle
NEW_BOX_SIZE = (0.5, 0.5)  # m: a box added by a click
NEW_BOX_HEIGHT = 0.8  # m
CLOUD_MAX_HEIGHT = 2.0  # m: the point cloud's colour map spans 0 .. this
FRUSTUM_SCALE = 0.25  # m: drawn depth of the camera frustums

# floor texture colours (RGB)
CLEAR_RGB = (236, 236, 228)
BLOCKED_RGB = (32, 32, 32)
UNKNOWN_RGB = (118, 132, 156)
KIND_RGB = {"wall": (178, 168, 150), "obstacle": (205, 125, 60), "mover": (70, 140, 210)}
PATH_RGB = (20, 170, 60)
GOAL_RGB = (220, 30, 30)
PLANAR_RGB = (230, 40, 40)
ROBOT_RGB = (240, 190, 40)
TRACK_MOVING_RGB = (0, 190, 210)  # the robot's tracks: apart from the true walkers' blue
TRACK_STANDING_RGB = (140, 60, 220)
TRACK_Z = 0.05  # m: the tracks' outlines and predictions float just above the floor
TRUE_POSE_RGB = (250, 165, 0)  # amber, as the robot's body stands at the true pose
ODOMETRY_POSE_RGB = (225, 0, 150)  # magenta
CORRECTED_POSE_RGB = (40, 70, 235)  # blue, darker than the true walkers'
POSE_RGB = {"true": TRUE_POSE_RGB, "odometry": ODOMETRY_POSE_RGB, "corrected": CORRECTED_POSE_RGB}
POSE_NAMES = tuple(POSE_RGB)
# m: the markers and trails float above the floor's layers and the tracks, each pose a little higher
# than the one before, so that equal poses (odometry and corrected with the localiser off) do not flicker
POSE_Z = {"true": 0.07, "odometry": 0.08, "corrected": 0.09}
POSE_ARROW = 0.4  # m: a marker's arrow, long enough to reach out of the robot's body (0.2 m round)
POSE_RING = 0.08  # m: the radius of the ring on a marker's position
TRAIL_LENGTH = 600  # positions kept in a trail
TRAIL_STEP = 0.05  # m: a position nearer the trail's last one than this is not added (a robot standing)

FLOOR_LAYERS = ("occupancy", "distance", "cost")
FLOOR_Z = {"occupancy": 0.002, "distance": 0.004, "cost": 0.006}  # m: no z-fighting between layers


# -- pure helpers (tested on their own) -------------------------------------------------------------
# viser turns an image's plane by pi about its x axis (an image's rows run down, as a camera's do), so
# a texture's row 0 lies towards the scene's -y: textures keep the grid's row order (row 0 at minimum
# y), unlike the dashboard's north-up PNGs.
def occupancy_rgb(classes: np.ndarray) -> np.ndarray:
    """The grid's classes (int8[R, C], row 0 at minimum y) as an RGB texture uint8[R, C, 3] in the
    same row order, for viser's floor."""
    image = np.empty((*classes.shape, 3), dtype=np.uint8)
    image[...] = UNKNOWN_RGB
    image[classes == grid.CLEAR] = CLEAR_RGB
    image[classes == grid.BLOCKED] = BLOCKED_RGB
    return image


def field_rgb(field: np.ndarray) -> np.ndarray:
    """A scalar field (float[R, C], row 0 at minimum y) as a colour-mapped texture uint8[R, C, 3] in
    the same row order, for viser's floor: low values dark blue, high yellow; black where not finite."""
    grey = field_to_grey(field)[::-1]  # the dashboard's grey is north up
    rgb = cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    rgb[~np.isfinite(field)] = 0
    return rgb


def solids_mesh(solids: list[Solid] | tuple[Solid, ...]) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh of the solids extruded from their bases (the floor, or a table top's
    underside) to their heights; a table is its five solids, four leg boxes and a top slab.

    Returns vertices float32[V, 3] (m, world) and faces uint32[F, 3], counter-clockwise seen from
    outside. A circle becomes a prism of :data:`CIRCLE_SEGMENTS` sides. A solid on the floor has no
    bottom face; a raised one has its underside.
    """
    vertices: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    count = 0
    for solid in solids:
        if solid.outline is None:
            angles = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS, endpoint=False)
            outline = np.column_stack(
                [
                    solid.center[0] + solid.radius * np.cos(angles),
                    solid.center[1] + solid.radius * np.sin(angles),
                ]
            )
        else:
            outline = np.asarray(solid.outline, dtype=float)
        n = len(outline)
        bottom = np.column_stack([outline, np.full(n, solid.base)])
        top = np.column_stack([outline, np.full(n, solid.height)])
        i = np.arange(n)
        j = (i + 1) % n
        sides = np.concatenate([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
        triangles = triangulate(outline)
        caps = [np.column_stack([tri, np.full(3, solid.height)]) for tri in triangles]
        if solid.base > 0:  # the underside, seen from below: the triangles' order reversed
            caps += [np.column_stack([tri[::-1], np.full(3, solid.base)]) for tri in triangles]
        cap_vertices = np.concatenate(caps) if caps else np.zeros((0, 3))
        cap_faces = 2 * n + np.arange(len(cap_vertices)).reshape(-1, 3)
        vertices.append(np.concatenate([bottom, top, cap_vertices]))
        faces.append(np.concatenate([sides, cap_faces]) + count)
        count += 2 * n + len(cap_vertices)
    if not vertices:
        return np.zeros((0, 3), dtype=np.float32), np.zeros((0, 3), dtype=np.uint32)
    return np.concatenate(vertices).astype(np.float32), np.concatenate(faces).astype(np.uint32)


def stereo_points(
    disparity: np.ndarray, rig: Rig, fx_baseline: float, T_world_robot: Pose2
) -> tuple[np.ndarray, np.ndarray]:
    """The valid disparities of the reference camera as 3-D points.

    ``disparity`` float32[H, W] (px, NaN invalid); depth Z = ``fx_baseline`` / d along the reference
    camera's axis. Returns the points float32[N, 3] (m, world frame through ``T_world_robot``) and
    their image (row, col) int64[N, 2].
    """
    cam = rig.camera("ref")
    rows, cols = np.nonzero(np.isfinite(disparity) & (disparity > 0))
    z = fx_baseline / disparity[rows, cols].astype(np.float64)
    p_camera = np.column_stack([(cols - cam.cx) * z / cam.fx, (rows - cam.cy) * z / cam.fy, z])
    p_robot = p_camera @ cam.R_robot_camera.T + np.asarray(cam.position)
    return _robot_to_world(p_robot, T_world_robot).astype(np.float32), np.column_stack([rows, cols])


def planar_points(
    bearing: np.ndarray, range_: np.ndarray, valid: np.ndarray, T_world_robot: Pose2, z: float = 0.05
) -> np.ndarray:
    """Planar-map readings (bearing rad, range m, robot frame) as world points float32[N, 3] at ``z``."""
    ok = valid & np.isfinite(range_) & np.isfinite(bearing)
    p_robot = np.column_stack(
        [range_[ok] * np.cos(bearing[ok]), range_[ok] * np.sin(bearing[ok]), np.full(int(ok.sum()), z)]
    )
    return _robot_to_world(p_robot, T_world_robot).astype(np.float32)


def _robot_to_world(p_robot: np.ndarray, T_world_robot: Pose2) -> np.ndarray:
    """Points float[N, 3] (m) of the robot frame in the world frame (heights unchanged)."""
    return np.column_stack([T_world_robot.apply(p_robot[:, :2]), p_robot[:, 2]])


def height_rgb(z: np.ndarray) -> np.ndarray:
    """Colours uint8[N, 3] for heights z (m): the turbo map over 0 .. :data:`CLOUD_MAX_HEIGHT`."""
    grey = np.clip(z / CLOUD_MAX_HEIGHT * 255.0, 0, 255).astype(np.uint8).reshape(-1, 1)
    return cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_TURBO), cv2.COLOR_BGR2RGB).reshape(-1, 3)


def floor_hit(
    origin: tuple[float, float, float], direction: tuple[float, float, float]
) -> tuple[float, float] | None:
    """Where a ray meets the floor z = 0 ahead of its origin, or None when it never does."""
    if not (direction[2] < -1e-9):
        return None
    t = -origin[2] / direction[2]
    if t < 0:
        return None
    return origin[0] + t * direction[0], origin[1] + t * direction[1]


def at_height(xy: np.ndarray, z: float) -> np.ndarray:
    """Plane line segments float[S, 2, 2] (m) lifted to height ``z``: float32[S, 2, 3]."""
    return np.concatenate([xy, np.full((*xy.shape[:2], 1), z)], axis=2).astype(np.float32)


def track_segments(track: dict[str, Any], z: float = TRACK_Z) -> np.ndarray:
    """The lines drawn for one track of the state (:func:`server.tracks.track_json`): its disc's
    outline, a polygon of :data:`CIRCLE_SEGMENTS` sides round (x, y) at its radius, then its
    predicted path from (x, y) through each predicted centre. float32[CIRCLE_SEGMENTS + P, 2, 3]
    (m, world frame, all at height ``z``)."""
    angles = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS + 1)
    ring = np.column_stack(
        [track["x"] + track["radius"] * np.cos(angles), track["y"] + track["radius"] * np.sin(angles)]
    )
    path = np.asarray([[track["x"], track["y"]], *track["predicted"]], dtype=np.float64).reshape(-1, 2)
    segments = [np.stack([line[:-1], line[1:]], axis=1) for line in (ring, path)]
    xy = np.concatenate(segments)
    return at_height(xy, z)


def pose_marker_segments(z: float, arrow: float = POSE_ARROW, ring: float = POSE_RING) -> np.ndarray:
    """The lines of a pose marker in the pose's own frame (x forward): a ring of ``ring`` m round the
    origin and an arrow of ``arrow`` m along +x with two barbs, all at height ``z``.
    float32[CIRCLE_SEGMENTS + 3, 2, 3] (m)."""
    angles = np.linspace(0.0, 2 * math.pi, CIRCLE_SEGMENTS + 1)
    circle = np.column_stack([ring * np.cos(angles), ring * np.sin(angles)])
    barb = 0.3 * arrow
    lines = [
        *np.stack([circle[:-1], circle[1:]], axis=1),
        [(0.0, 0.0), (arrow, 0.0)],
        [(arrow, 0.0), (arrow - barb, 0.5 * barb)],
        [(arrow, 0.0), (arrow - barb, -0.5 * barb)],
    ]
    xy = np.asarray(lines, dtype=np.float64)
    return at_height(xy, z)


@dataclass(frozen=True, eq=False)
class Trail:
    """The last positions of one pose, oldest first: ``points`` float64[N, 2] (m, N <= the limit it
    was extended with), ``time`` the simulated s of the last position offered (None: none yet)."""

    points: np.ndarray = dataclass_field(default_factory=lambda: np.zeros((0, 2)))
    time: float | None = None

    def after(
        self, time: float, point: tuple[float, float], limit: int = TRAIL_LENGTH, step: float = TRAIL_STEP
    ) -> Trail:
        """The trail with the position ``point`` at ``time`` added: its last ``limit`` positions.

        A time before the last one is a new run (the simulation was reset): the trail starts again at
        ``point``. A point within ``step`` m of the last position is not added (a robot standing or
        turning in place would fill the trail with one place)."""
        if self.time is not None and time < self.time:
            return Trail(np.array([point], dtype=np.float64), time)
        if len(self.points) and math.dist(self.points[-1], point) < step:
            return Trail(self.points, time)
        points = np.concatenate([self.points, np.array([point], dtype=np.float64)])[-limit:]
        return Trail(points, time)

    def segments(self, z: float) -> np.ndarray:
        """The lines joining the positions in order, at height ``z``: float32[max(N - 1, 0), 2, 3] (m)."""
        xy = np.stack([self.points[:-1], self.points[1:]], axis=1)
        return at_height(xy, z)


def state_poses(state: dict[str, Any]) -> dict[str, Pose2]:
    """The poses the view marks, from a state of the runner: ``true`` its ``pose`` (the truth), and the
    robot's beliefs ``odometry`` and ``corrected``, from its ``localisation`` (:data:`POSE_NAMES`; a
    state without them gives only those it has)."""
    found = {
        "true": state.get("pose"),
        "odometry": (state.get("localisation") or {}).get("odometry_pose"),
        "corrected": (state.get("localisation") or {}).get("corrected_pose"),
    }
    return {
        name: Pose2(float(pose["x"]), float(pose["y"]), float(pose["theta"]))
        for name, pose in found.items()
        if pose is not None
    }


def yaw_wxyz(theta: float) -> tuple[float, float, float, float]:
    """The quaternion (w, x, y, z) of a rotation by ``theta`` (rad) about +z."""
    return (math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))


def on_client(handle: Any, callback: Callable[[Any], Any]) -> None:
    """Call ``callback`` when a *client* changes or clicks ``handle``. viser also calls update
    callbacks when the server assigns a value; those are the view echoing the runner's state and
    must not be sent back to it as commands."""
    register = handle.on_click if isinstance(handle, viser.GuiButtonHandle) else handle.on_update

    @register
    def _(event: Any) -> None:
        if event.client is not None:
            callback(event)


def _rgb(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB) if image.ndim == 2 else image


class TrackMarks:
    """The robot's confirmed tracks in the scene, one ``/tracks/{id}`` line-segments node each
    (:func:`track_segments`, coloured moving or standing); :meth:`draw` redraws them from the state's
    ``tracks`` and removes the nodes of tracks no longer listed."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.handles: dict[int, viser.LineSegmentsHandle] = {}
        self.visible = True

    def draw(self, tracks: list[dict[str, Any]]) -> None:
        listed = {int(track["id"]) for track in tracks}
        for track_id in list(self.handles):
            if track_id not in listed:
                self.handles.pop(track_id).remove()
        for track in tracks:
            track_id = int(track["id"])
            self.handles[track_id] = self.scene.add_line_segments(
                f"/tracks/{track_id}",
                track_segments(track),
                TRACK_MOVING_RGB if track["moving"] else TRACK_STANDING_RGB,
                thickness=0.03,
                visible=self.visible,
            )

    def set_visible(self, visible: bool) -> None:
        self.visible = visible
        for handle in list(self.handles.values()):  # (viser's thread calls this; the view's draws)
            handle.visible = visible


class PoseMarks:
    """The true, odometry and corrected poses in the scene (:data:`POSE_NAMES`): for each, a marker
    ``/poses/{name}/marker`` (:func:`pose_marker_segments`, moved to the pose) and its trail
    ``/poses/{name}/trail`` (:class:`Trail`), in its colour of :data:`POSE_RGB`. :meth:`draw` follows
    a state; the trails start again when the simulation is reset (its time goes back, or the world
    is another one)."""

    def __init__(self, scene: viser.SceneApi) -> None:
        self.scene = scene
        self.markers: dict[str, viser.LineSegmentsHandle] = {}
        self.trail_lines: dict[str, viser.LineSegmentsHandle] = {}
        self.trails: dict[str, Trail] = {name: Trail() for name in POSE_NAMES}
        self.visible = True
        self._world_token: int | None = None

    def draw(self, state: dict[str, Any], world_token: int) -> None:
        if world_token != self._world_token:
            # a reset the view saw too late for the time to have gone back (a new world, a new run)
            self._world_token = world_token
            self.trails = {name: Trail() for name in POSE_NAMES}
        time = float(state.get("time", 0.0))
        for name, pose in state_poses(state).items():
            self._place_marker(name, pose)
            trail = self.trails[name].after(time, (pose.x, pose.y))
            if trail.points is not self.trails[name].points:  # (after() keeps the array when unchanged)
                self._draw_trail(name, trail)
            self.trails[name] = trail

    def _place_marker(self, name: str, pose: Pose2) -> None:
        marker = self.markers.get(name)
        if marker is None:
            marker = self.scene.add_line_segments(
                f"/poses/{name}/marker",
                pose_marker_segments(POSE_Z[name]),
                POSE_RGB[name],
                thickness=0.025,
                visible=self.visible,
            )
            self.markers[name] = marker
        marker.position = (pose.x, pose.y, 0.0)
        marker.wxyz = yaw_wxyz(pose.theta)

    def _draw_trail(self, name: str, trail: Trail) -> None:
        segments = trail.segments(POSE_Z[name])
        if len(segments) == 0:
            handle = self.trail_lines.pop(name, None)
            if handle is not None:
                handle.remove()
            return
        self.trail_lines[name] = self.scene.add_line_segments(
            f"/poses/{name}/trail", segments, POSE_RGB[name], thickness=0.015, visible=self.visible
        )

    def set_visible(self, visible: bool) -> None:
        self.visible = visible
        for handle in [*self.markers.values(), *self.trail_lines.values()]:  # (viser's thread calls this)
            handle.visible = visible


# -- the view ---------------------------------------------------------------------------------------
_HANDSHAKE_PATCH = threading.Lock()  # one viser server starts through the guarded serve at a time


def guarded_viser_server(host: str, port: int, policy: Policy) -> viser.ViserServer:
    """A viser server whose every HTTP request and WebSocket handshake passes
    :func:`server.security.check` first (the REST app's Host, Origin and token rules).

    viser 1.1 has no hook for this: ``viser.infra`` starts its server with
    ``websockets.asyncio.server.serve`` and its own ``process_request`` (which serves the client's
    page). For the time ``ViserServer`` takes to start (it calls ``serve`` before its constructor
    returns), ``serve`` is swapped for one that puts the check in front of viser's
    ``process_request``; a refusal is answered with its HTTP status before any WebSocket opens. If viser
    ever starts its server another way, this raises rather than run unguarded.
    """
    import websockets.asyncio.server as ws_server

    original = ws_server.serve
    calls: list[int] = []

    def judge(connection: Any, request: Any) -> Any:
        headers = header_map(request.headers.raw_items())
        query = request.path.partition("?")[2]
        local = connection.local_address[0] if connection.local_address else None
        websocket = headers.get("upgrade", "").lower() == "websocket"
        refusal = check(policy, "GET", headers, query, local, websocket=websocket)
        if refusal is None:
            return None
        return connection.respond(refusal.status, refusal.message + "\n")

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        def process(connection: Any, request: Any) -> Any:
            refused = judge(connection, request)
            if refused is not None:
                return refused
            response = None if process_request is None else process_request(connection, request)
            presented, in_query = policy.token_of({}, request.path.partition("?")[2])
            if response is not None and in_query and policy.token is not None:
                response.headers["Set-Cookie"] = token_cookie(presented or "")
            return response

        calls.append(1)
        return original(handler, *args, process_request=process, **kwargs)

    with _HANDSHAKE_PATCH:
        ws_server.serve = serve  # type: ignore[misc,assignment]
        try:
            server = viser.ViserServer(host=host, port=port, label="Spinoza", verbose=False)
        finally:
            ws_server.serve = original  # type: ignore[misc]
    if not calls:
        server.stop()
        raise RuntimeError("viser did not start its server through websockets' serve: cannot guard it")
    return server


class Viz:
    """The viser server over one runner. :meth:`refresh` redraws from the runner's published data
    (the thread calls it; tests may call it directly); :meth:`close` stops both."""

    def __init__(
        self,
        runner: Runner,
        host: str = "127.0.0.1",
        port: int = DEFAULT_VISER_PORT,
        policy: Policy | None = None,
    ) -> None:
        self.runner = runner
        self.policy = Policy() if policy is None else policy
        self.server = guarded_viser_server(host, port, self.policy)
        self.server.scene.set_up_direction("+z")
        self.click_mode = "goal"
        self._lock = threading.Lock()  # one refresh at a time (the thread's, or a test's)
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        self._drawn: dict[str, Any] = {}  # what each part was last drawn from, to skip unchanged parts
        self._handles: dict[int, viser.TransformControlsHandle] = {}
        self.tracks = TrackMarks(self.server.scene)
        self.poses = PoseMarks(self.server.scene)
        self._build_gui()
        self.server.scene.on_click()(self._on_floor_click)

    @property
    def port(self) -> int:
        return int(self.server.get_port())

    # -- life cycle ----------------------------------------------------------------------------------
    def start(self) -> None:
        self._thread = threading.Thread(target=self._loop, name="spinoza-viser", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._closed.set()
        if self._thread is not None:
            self._thread.join(5.0)
        self.server.stop()

    def _loop(self) -> None:
        while not self._closed.wait(POLL_PERIOD):
            try:
                self.refresh()
            except Exception as error:  # the view must never take the server down
                self._status.content = f"**view error**: {type(error).__name__}: {error}"

    # -- commands (the same runner calls as REST) ------------------------------------------------------
    def _send(self, cmd: commands.Command, client: viser.ClientHandle | None = None) -> Any:
        """Submit ``cmd`` and wait; a refusal is shown to ``client`` and returns None."""
        future = self.runner.submit(cmd)
        try:
            return future.result(timeout=ANSWER_TIMEOUT)
        except FutureTimeout:
            # as REST does: a command the runner has not taken yet is cancelled, never applied later
            message = "the simulation did not answer in time" + (
                "; nothing was changed" if future.cancel() else "; it is still being applied"
            )
        except Exception as error:
            message = str(error) or type(error).__name__
        if client is not None:
            client.add_notification("Refused", message, auto_close_seconds=5.0, color="red")
        return None

    def _on_floor_click(self, event: viser.SceneClickEvent) -> None:
        hit = floor_hit(event.ray_origin, event.ray_direction)
        if hit is None:
            return
        self.click(hit[0], hit[1], event.client)

    def click(self, x: float, y: float, client: viser.ClientHandle | None = None) -> Any:
        """A click on the floor at (x, y) m: a goal, or a new box when ``click_mode`` is ``"box"``."""
        if self.click_mode == "box":
            spec = BoxSpec(type="box", center=(x, y), size=NEW_BOX_SIZE, height=NEW_BOX_HEIGHT)
            return self._send(commands.AddObstacle(spec), client)
        return self._send(commands.SetGoal(x, y), client)

    # -- GUI -----------------------------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.server.gui
        state = self.runner.snapshot()
        self._status = gui.add_markdown("starting")
        with gui.add_folder("Simulation"):
            explore = gui.add_button("Explore")
            stop = gui.add_button("Stop")
            reset = gui.add_button("Reset")
            names = shipped_scenarios()
            current = state.get("scenario", names[0])
            self._scenario = gui.add_dropdown(
                "Scenario", [*names] if current in names else [current, *names], initial_value=current
            )
            self._running = gui.add_checkbox("Running", initial_value=bool(state.get("running", True)))
            self._speed = gui.add_slider(
                "Speed (x real time)", 0.25, 20.0, 0.25, float(state.get("speed", 1.0))
            )
        on_client(explore, lambda e: self._send(commands.Explore(), e.client))
        on_client(stop, lambda e: self._send(commands.Stop(), e.client))
        on_client(reset, lambda e: self._send(commands.Reset(self._scenario.value, None), e.client))
        on_client(self._scenario, lambda e: self._send(commands.Reset(self._scenario.value, None), e.client))
        on_client(self._running, lambda e: self._send(commands.SetSim(running=self._running.value), e.client))
        on_client(
            self._speed, lambda e: self._send(commands.SetSim(speed=float(self._speed.value)), e.client)
        )
        with gui.add_folder("Edit"):
            mode = gui.add_dropdown("Click on the floor adds", ("goal", "box"), initial_value="goal")
            self._show_handles = gui.add_checkbox("Drag handles on obstacles", initial_value=False)
        self._show_handles.on_update(lambda _: self._apply_visibility())

        def set_mode(_: Any) -> None:
            self.click_mode = mode.value

        on_client(mode, set_mode)
        with gui.add_folder("Parameters"):
            values = self.runner.params()
            self._sliders: dict[str, viser.GuiSliderHandle[float]] = {}
            for param in PARAMS.values():
                label = f"{param.name} ({param.unit})" if param.unit else param.name
                slider = gui.add_slider(
                    label,
                    param.low,
                    param.high,
                    param.step,
                    values.get(param.name, param.low),
                    hint=param.doc,
                )
                on_client(slider, self._param_setter(param.name, slider))
                self._sliders[param.name] = slider
        with gui.add_folder("View"):
            self._show_world = gui.add_checkbox("True world", initial_value=True)
            self._show_cloud = gui.add_checkbox("Point cloud", initial_value=True)
            self._show_tracks = gui.add_checkbox(
                "Tracks (robot's belief)",
                initial_value=True,
                hint="what the robot's tracker believes moves: outline cyan moving, violet standing, "
                "and its predicted path to 2 s ahead",
            )
            self._show_poses = gui.add_checkbox(
                "Poses: true, odometry, corrected",
                initial_value=True,
                hint="arrows and trails: amber the true pose, magenta the robot's odometry pose, blue its "
                "corrected pose (where it believes it is and maps; the odometry pose when its localiser "
                "is off)",
            )
            self._floor = gui.add_dropdown("Floor shows", FLOOR_LAYERS, initial_value="occupancy")
        self._show_world.on_update(lambda _: self._apply_visibility())
        self._show_cloud.on_update(lambda _: self._apply_visibility())
        self._show_tracks.on_update(lambda _: self._apply_visibility())
        self._show_poses.on_update(lambda _: self._apply_visibility())
        self._floor.on_update(lambda _: self._show_floor_layer())
        blank = np.zeros((120, 128, 3), dtype=np.uint8)
        with gui.add_folder("Images"):
            self._images = {
                name: gui.add_image(blank, label=label)
                for name, label in (
                    ("ref", "reference camera"),
                    ("left", "left camera"),
                    ("top", "top camera"),
                    ("depth", "depth (lighter is nearer, black invalid)"),
                    ("planar", "planar map (robot at the bottom, forward up)"),
                )
            }

    def _param_setter(self, name: str, slider: viser.GuiSliderHandle[float]) -> Callable[[Any], None]:
        def set_param(event: Any) -> None:
            self._send(commands.SetParams({name: float(slider.value)}), event.client)

        return set_param

    def _show_floor_layer(self) -> None:
        self._drawn.pop("frame_key", None)  # the chosen field is drawn at the next refresh
        self._apply_visibility()

    def _apply_visibility(self) -> None:
        for name in ("/world/walls", "/world/obstacles", "/world/movers"):
            if name in self._drawn:
                self._drawn[name].visible = self._show_world.value
        if "/perception/cloud" in self._drawn:
            self._drawn["/perception/cloud"].visible = self._show_cloud.value
        for control in self._handles.values():
            control.visible = self._show_handles.value
        self.tracks.set_visible(self._show_tracks.value)
        self.poses.set_visible(self._show_poses.value)
        for layer in FLOOR_LAYERS:
            texture = self._drawn.get(f"/floor/{layer}")
            if texture is not None:
                texture.visible = self._floor.value == layer

    # -- drawing -------------------------------------------------------------------------------------
    def refresh(self) -> None:
        """Redraw whatever changed since the last call."""
        with self._lock:
            state = self.runner.snapshot()
            data = self.runner.published()
            world = data.world
            redrawn = False  # new nodes start visible: apply the GUI's toggles to them
            key = (world.world_token, state.get("frames"))
            if self._drawn.get("frame_key") != key:
                self._drawn["frame_key"] = key
                self._draw_floor(data)
                self._draw_perception(data)
                redrawn = True
            if self._drawn.get("world_key") != (world.world_token, world.static_version):
                self._drawn["world_key"] = (world.world_token, world.static_version)
                self._draw_static(data)
                self._draw_handles()
                redrawn = True
            movers_key = (world.world_token, world.time if world.movers else None)
            if self._drawn.get("movers_key") != movers_key:
                self._drawn["movers_key"] = movers_key
                self._set_mesh("/world/movers", world.movers, KIND_RGB["mover"])
                redrawn = True
            if self._drawn.get("robot_key") != (world.world_token, state.get("time")):
                self._drawn["robot_key"] = (world.world_token, state.get("time"))
                self._draw_robot(data, state)
                self.poses.draw(state, world.world_token)
                self._status.content = self._status_text(state)
            plan_key = (world.world_token, str(state.get("path")), str(state.get("goal")))
            if self._drawn.get("plan_key") != plan_key:
                self._drawn["plan_key"] = plan_key
                self._draw_plan(state)
            tracks_key = (world.world_token, str(state.get("tracks")))
            if self._drawn.get("tracks_key") != tracks_key:
                self._drawn["tracks_key"] = tracks_key
                self.tracks.draw(state.get("tracks") or [])
            gui_key = (state.get("scenario"), state.get("running"), state.get("speed"))
            if self._drawn.get("gui_state") != gui_key:
                self._drawn["gui_state"] = gui_key
                self._sync_gui(state)
            if redrawn:
                self._apply_visibility()

    def _sync_gui(self, state: dict[str, Any]) -> None:
        """Show the runner's values (a REST client may have changed them)."""
        # (viser's stubs type .value read-only on these handles; assigning is its documented API)
        if state.get("scenario") in self._scenario.options and self._scenario.value != state.get("scenario"):
            self._scenario.value = state["scenario"]  # type: ignore[misc]
        self._running.value = bool(state.get("running"))  # type: ignore[misc]
        speed = float(state.get("speed", 1.0))
        if self._speed.min <= speed <= self._speed.max:
            self._speed.value = speed  # type: ignore[misc]

    @staticmethod
    def _status_text(state: dict[str, Any]) -> str:
        metrics = state.get("metrics") or {}
        explored = metrics.get("explored_fraction")
        accuracy = metrics.get("map_accuracy")
        false_free = metrics.get("false_free_cells")
        lines = [
            f"**{state.get('scenario')}**, t = {state.get('time', 0.0):.1f} s, "
            f"{'running' if state.get('running') else 'paused'}",
            f"mode **{state.get('mode')}**, status **{state.get('status')}**",
            f"explored {explored:.2f}, accuracy {accuracy:.2f}"
            if explored is not None and accuracy is not None
            else "",
            f"false free cells {false_free}" if false_free is not None else "",
            f"collisions {state.get('collisions')}",
            Viz._localisation_text(state.get("localisation") or {}),
        ]
        if state.get("error"):
            lines.append(f"**error**: {state['error']}")
        return "  \n".join(line for line in lines if line)

    @staticmethod
    def _localisation_text(localisation: dict[str, Any]) -> str:
        """One status line of the robot's localiser, empty when it is off."""
        if not localisation.get("enabled"):
            return ""
        lost = ", **lost**" if localisation.get("lost") else ""
        score = float(localisation.get("score") or 0.0)
        return (
            f"localisation **{localisation.get('status')}**{lost}, score {score:.2f}, "
            f"matched {localisation.get('matched_frames')} of {localisation.get('frames')} frames"
        )

    def _texture(self, name: str, image: np.ndarray, data: Published, z: float) -> None:
        rows, cols = data.grid.shape
        res = data.grid.resolution
        ox, oy = data.grid.origin
        self._drawn[name] = self.server.scene.add_image(
            name,
            image,
            render_width=cols * res,
            render_height=rows * res,
            format="png",
            position=(ox + cols * res / 2, oy + rows * res / 2, z),
            cast_shadow=False,
            receive_shadow=False,
        )

    def _draw_floor(self, data: Published) -> None:
        classes = grid.classify(data.grid.values, data.grid_config)
        self._texture("/floor/occupancy", occupancy_rgb(classes), data, FLOOR_Z["occupancy"])
        layer = self._floor.value
        # the hidden fields are computed only while someone looks at them
        if layer == "distance":
            self._texture("/floor/distance", field_rgb(distance_field(data)), data, FLOOR_Z["distance"])
        if layer == "cost":
            wave = data.wave if data.wave is not None else np.full(classes.shape, np.nan)
            self._texture("/floor/cost", field_rgb(wave), data, FLOOR_Z["cost"])

    def _set_mesh(
        self, name: str, solids: tuple[Solid, ...] | list[Solid], color: tuple[int, int, int]
    ) -> None:
        vertices, faces = solids_mesh(solids)
        if len(faces) == 0:
            handle = self._drawn.pop(name, None)
            if handle is not None:
                handle.remove()
            return
        self._drawn[name] = self.server.scene.add_mesh_simple(
            name, vertices, faces, color=color, flat_shading=True, side="double", opacity=0.85
        )

    def _draw_static(self, data: Published) -> None:
        world = data.world
        walls = [s for s in world.static_solids if s.kind == "wall"]
        obstacles = [s for s in world.static_solids if s.kind != "wall"]
        self._set_mesh("/world/walls", walls, KIND_RGB["wall"])
        self._set_mesh("/world/obstacles", obstacles, KIND_RGB["obstacle"])
        if "grid_lines" not in self._drawn:
            width, height = world.size
            self._drawn["grid_lines"] = self.server.scene.add_grid(
                "/floor/lines",
                width,
                height,
                plane="xy",
                cell_size=1.0,
                section_size=5.0,
                position=(width / 2, height / 2, 0.0),
            )
            self.server.initial_camera.position = (width / 2, -0.2 * height, 1.1 * max(width, height))
            self.server.initial_camera.look_at = (width / 2, height / 2, 0.0)

    def _draw_handles(self) -> None:
        """A drag handle on every obstacle; a drag moves it through the runner."""
        obstacles = self.runner.obstacles()
        for obstacle_id in list(self._handles):
            if obstacle_id not in obstacles:
                self._handles.pop(obstacle_id).remove()
        for obstacle_id, spec in obstacles.items():
            cx, cy = obstacle_center(spec)
            position = (cx, cy, spec.height + 0.05)
            handle = self._handles.get(obstacle_id)
            if handle is None:
                handle = self.server.scene.add_transform_controls(
                    f"/edit/{obstacle_id}",
                    scale=0.5,
                    active_axes=(True, True, False),
                    disable_rotations=True,
                    position=position,
                    visible=self._show_handles.value,
                )
                handle.on_update(self._mover(obstacle_id, handle))
                self._handles[obstacle_id] = handle
            elif np.hypot(*(np.asarray(handle.position[:2]) - position[:2])) > 1e-3:
                handle.position = position

    def _mover(self, obstacle_id: int, handle: viser.TransformControlsHandle) -> Callable[[Any], None]:
        def move(event: Any) -> None:
            x, y = float(handle.position[0]), float(handle.position[1])
            self._send(commands.MoveObstacle(obstacle_id, (x, y)), getattr(event, "client", None))

        return move

    def _draw_robot(self, data: Published, state: dict[str, Any]) -> None:
        scene = self.server.scene
        pose = state["pose"]
        T_world_robot = Pose2(pose["x"], pose["y"], pose["theta"])
        if "/robot" not in self._drawn:
            self._drawn["/robot"] = scene.add_frame("/robot", axes_length=0.3, axes_radius=0.01)
            self._draw_rig(data.rig)
        frame = self._drawn["/robot"]
        frame.position = (T_world_robot.x, T_world_robot.y, 0.0)
        frame.wxyz = yaw_wxyz(T_world_robot.theta)

    def _draw_rig(self, rig: Rig) -> None:
        scene = self.server.scene
        top = max(cam.position[2] for cam in rig.cameras)
        scene.add_cylinder(
            "/robot/body",
            radius=0.2,
            height=top - 0.1,
            color=ROBOT_RGB,
            position=(0.0, 0.0, (top - 0.1) / 2),
            wxyz=(1.0, 0.0, 0.0, 0.0),
        )
        for cam in rig.cameras:
            fov = 2 * math.atan(cam.height / 2 / cam.fy)
            self._drawn[f"/robot/cameras/{cam.name}"] = scene.add_camera_frustum(
                f"/robot/cameras/{cam.name}",
                fov=fov,
                aspect=cam.width / cam.height,
                scale=FRUSTUM_SCALE,
                color=(40, 40, 40) if cam.name == "ref" else (110, 110, 110),
                wxyz=vtf.SO3.from_matrix(cam.R_robot_camera).wxyz,
                position=cam.position,
            )

    def _draw_perception(self, data: Published) -> None:
        perception = data.perception
        if perception is None:
            return
        scene = self.server.scene
        images = seen_images(data)
        for name in CAMERA_NAMES:
            if name not in images:
                continue
            image = _rgb(images[name])
            self._images[name].image = image
            frustum = self._drawn.get(f"/robot/cameras/{name}")
            if frustum is not None:
                frustum.image = image
        for name in ("depth", "planar"):
            self._images[name].image = _rgb(self.runner.image(name))
        if perception.stereo is not None:
            points, _ = stereo_points(
                perception.stereo.disparity, data.rig, data.fx_baseline, perception.T_map_robot
            )
        else:
            points = np.zeros((0, 3), dtype=np.float32)
        self._drawn["/perception/cloud"] = scene.add_point_cloud(
            "/perception/cloud", points, height_rgb(points[:, 2]), point_size=0.03, point_shape="circle"
        )
        planar = perception.planar
        self._drawn["/perception/planar"] = scene.add_point_cloud(
            "/perception/planar",
            planar_points(planar.bearing, planar.range, planar.valid, perception.T_map_robot),
            PLANAR_RGB,
            point_size=0.06,
            point_shape="circle",
        )

    def _draw_plan(self, state: dict[str, Any]) -> None:
        scene = self.server.scene
        path = np.asarray(state.get("path") or [], dtype=np.float32).reshape(-1, 2)
        if len(path) >= 2:
            xyz = np.column_stack([path, np.full(len(path), 0.03, dtype=np.float32)])
            segments = np.stack([xyz[:-1], xyz[1:]], axis=1)
            self._drawn["/plan/path"] = scene.add_line_segments(
                "/plan/path", segments, PATH_RGB, thickness=0.04
            )
        elif "/plan/path" in self._drawn:
            self._drawn.pop("/plan/path").remove()
        goal = state.get("goal")
        if goal is not None:
            self._drawn["/plan/goal"] = scene.add_icosphere(
                "/plan/goal", radius=0.1, color=GOAL_RGB, position=(goal[0], goal[1], 0.1)
            )
        elif "/plan/goal" in self._drawn:
            self._drawn.pop("/plan/goal").remove()
