"""The REST API of DESIGN 5, under ``/api``. Every change goes through the runner's queue; a command
the runner has not taken in time is cancelled and answered 503 (:func:`_wait`). Who may call these
routes, and with how large a body, is decided before them (:mod:`server.security`)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import tempfile
from concurrent.futures import CancelledError as FutureCancelled
from concurrent.futures import Future
from concurrent.futures import TimeoutError as FutureTimeout
from pathlib import Path
from typing import Annotated, Any

import cv2
from fastapi import APIRouter, Depends, HTTPException, Response, WebSocket, WebSocketDisconnect
from starlette.requests import HTTPConnection

from server import runner as commands
from server import truth
from server.runner import IMAGE_NAMES, Runner
from server.schemas import (
    GoalRequest,
    MapResponse,
    Message,
    ObstacleCreate,
    ObstacleOut,
    ObstaclePatch,
    Params,
    ParamsPatch,
    ResetRequest,
    SimRequest,
    StateResponse,
    TrueMovers,
    TrueWorld,
    Viewer,
)
from spinoza.mapping import grid
from spinoza.sim.scenario import ScenarioError, shipped_scenarios
from spinoza.sim.world import EditError, UnknownObstacleError

ANSWER_TIMEOUT = 15.0  # s a request waits for the runner (a reset renders and compiles)
APPLY_TIMEOUT = 60.0  # s more it waits for a command the runner has already taken
RETRY_AFTER = "1"  # s: sent with the 503 of a cancelled command (nothing was applied; retrying is safe)
STREAM_PERIOD = 0.1  # s: /api/stream at up to 10 Hz

router = APIRouter(prefix="/api")


def get_runner(connection: HTTPConnection) -> Runner:
    """The app's runner (HTTP and WebSocket routes alike)."""
    runner: Runner = connection.app.state.runner
    return runner


RunnerDep = Annotated[Runner, Depends(get_runner)]
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": Message}}


def _unprocessable(message: str, field: str | None = None) -> HTTPException:
    """422 in FastAPI's own shape, so clients read one format."""
    loc = ["body"] if field is None else ["body", field]
    return HTTPException(422, detail=[{"loc": loc, "msg": message, "type": "value_error"}])


def _wait(future: Future[Any]) -> Any:
    """The command's answer; when the runner has not taken it within :data:`ANSWER_TIMEOUT`, the
    command is cancelled (the runner skips a cancelled command: the future's lock makes taking and
    cancelling exclusive) and the answer is 503 with ``Retry-After``: nothing was applied, and nothing
    will be. A command already taken is applied once: its answer is awaited a while longer."""
    try:
        return future.result(timeout=ANSWER_TIMEOUT)
    except FutureTimeout:
        if future.cancel():
            raise HTTPException(
                503,
                detail="the simulation did not answer in time; the command was cancelled and nothing changed",
                headers={"Retry-After": RETRY_AFTER},
            ) from None
    try:
        return future.result(timeout=APPLY_TIMEOUT)
    except FutureTimeout:
        raise HTTPException(
            503, detail="the simulation is still applying the command; it will be applied once: do not retry"
        ) from None


def _answer(runner: Runner, cmd: commands.Command) -> Any:
    """Submit ``cmd`` and wait for its answer (:func:`_wait`); a refusal becomes a 4xx with its message."""
    try:
        return _wait(runner.submit(cmd))
    except HTTPException:
        raise
    except UnknownObstacleError as error:
        raise HTTPException(404, detail=str(error)) from None
    except ScenarioError as error:
        raise HTTPException(404, detail=str(error)) from None
    except EditError as error:
        raise _unprocessable(str(error)) from None
    except ValueError as error:
        raise _unprocessable(str(error)) from None
    except FutureCancelled:
        raise HTTPException(503, detail="the simulation is shutting down; nothing was changed") from None
    except Exception as error:
        raise HTTPException(500, detail=f"{type(error).__name__}: {error}") from None


def _spec_out(obstacle_id: int, spec: Any) -> ObstacleOut:
    return ObstacleOut(id=obstacle_id, spec=spec.model_dump(mode="json"))


# -- state and commands ----------------------------------------------------------------------------
@router.get("/state", response_model=StateResponse)
async def get_state(runner: RunnerDep) -> Response:
    """The latest state. Served from the runner's once-encoded JSON on the event loop, with no thread
    hop and no re-validation: many clients poll it (its schema is the response model's)."""
    return Response(runner.snapshot_json(), media_type="application/json")


@router.post("/goal", response_model=StateResponse)
def set_goal(body: GoalRequest, runner: RunnerDep) -> dict[str, Any]:
    """Go to (x, y) (world m); 422 when it lies outside the world."""
    _answer(runner, commands.SetGoal(body.x, body.y))
    return runner.snapshot()


@router.delete("/goal", response_model=StateResponse)
def clear_goal(runner: RunnerDep) -> dict[str, Any]:
    _answer(runner, commands.ClearGoal())
    return runner.snapshot()


@router.post("/explore", response_model=StateResponse)
def explore(runner: RunnerDep) -> dict[str, Any]:
    _answer(runner, commands.Explore())
    return runner.snapshot()


@router.post("/stop", response_model=StateResponse)
def stop(runner: RunnerDep) -> dict[str, Any]:
    _answer(runner, commands.Stop())
    return runner.snapshot()


@router.post("/sim", response_model=StateResponse)
def set_sim(body: SimRequest, runner: RunnerDep) -> dict[str, Any]:
    """Pause / resume (resuming clears a step's error) and set the speed (x real time)."""
    _answer(runner, commands.SetSim(running=body.running, speed=body.speed))
    return runner.snapshot()


@router.post("/reset", response_model=StateResponse, responses=NOT_FOUND)
def reset(body: ResetRequest, runner: RunnerDep) -> dict[str, Any]:
    """Restart on a shipped scenario; 404 for an unknown name."""
    _answer(runner, commands.Reset(body.scenario, body.seed))
    return runner.snapshot()


@router.get("/scenarios")
def scenarios() -> list[str]:
    return shipped_scenarios()


@router.get("/metrics")
def metrics(runner: RunnerDep) -> dict[str, Any]:
    """The metrics against the truth (explored fraction, map accuracy, stereo, collisions, ...), as
    ``spinoza run --json`` prints them; refreshed about twice a second."""
    return runner.metrics()


@router.get("/params", response_model=Params)
def get_params(runner: RunnerDep) -> dict[str, float]:
    """The loop's tunable parameters (the viser sliders show the same)."""
    return runner.params()


@router.patch("/params", response_model=Params)
def set_params(body: ParamsPatch, runner: RunnerDep) -> dict[str, float]:
    """Change some parameters mid-run; the next stereo frame uses them."""
    values = body.model_dump(exclude_none=True)
    if values:
        _answer(runner, commands.SetParams(values))
    return runner.params()


@router.get("/viewer", response_model=Viewer)
def viewer(connection: HTTPConnection) -> dict[str, int | None]:
    """The viser view's port, for the dashboard's embed."""
    return {"viser_port": getattr(connection.app.state, "viser_port", None)}


# -- obstacles -------------------------------------------------------------------------------------
@router.get("/obstacles", response_model=list[ObstacleOut])
def list_obstacles(runner: RunnerDep) -> list[ObstacleOut]:
    return [_spec_out(i, spec) for i, spec in sorted(runner.obstacles().items())]


@router.post("/obstacles", status_code=201, response_model=ObstacleOut)
def add_obstacle(body: ObstacleCreate, runner: RunnerDep) -> ObstacleOut:
    """Add an obstacle (a box, circle, polygon or table, as in a scenario file); 422 when the world
    refuses it (outside, over the robot, too many)."""
    obstacle_id = _answer(runner, commands.AddObstacle(body.root))
    return _spec_out(obstacle_id, body.root)


@router.patch("/obstacles/{obstacle_id}", response_model=ObstacleOut, responses=NOT_FOUND)
def move_obstacle(obstacle_id: int, body: ObstaclePatch, runner: RunnerDep) -> ObstacleOut:
    moved = _answer(runner, commands.MoveObstacle(obstacle_id, body.center, body.angle))
    return _spec_out(obstacle_id, moved)


@router.delete("/obstacles/{obstacle_id}", response_model=ObstacleOut, responses=NOT_FOUND)
def delete_obstacle(obstacle_id: int, runner: RunnerDep) -> ObstacleOut:
    removed = _answer(runner, commands.DeleteObstacle(obstacle_id))
    return _spec_out(obstacle_id, removed)


# -- the true world (display only) -----------------------------------------------------------------
@router.get("/world", response_model=TrueWorld, summary="The true world (TRUTH, for display only)")
def get_world(runner: RunnerDep) -> Response:
    """The simulation's true walls, static obstacles and walkers (where they are now), marked
    ``"truth": true``. For people to compare the map with: the robot never gets it and maps from its
    own cameras alone. Refetch when ``static_key`` changes; ``/api/world/movers`` gives the walkers
    alone, for frequent polling."""
    data = runner.published()
    body = truth.world_json(data.scenario, data.world)
    return Response(json.dumps(body, separators=(",", ":")), media_type="application/json")


@router.get("/world/movers", response_model=TrueMovers, summary="The true walkers (TRUTH, for display only)")
def get_world_movers(runner: RunnerDep) -> Response:
    """The walkers where they are now, with the ``static_key`` of the walls and obstacles (marked
    ``"truth": true``; the robot never gets it)."""
    data = runner.published()
    body = truth.movers_json(data.scenario, data.world)
    return Response(json.dumps(body, separators=(",", ":")), media_type="application/json")


# -- map and images --------------------------------------------------------------------------------
def _png(image: Any) -> Response:
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise HTTPException(500, detail="cannot encode the image")
    return Response(encoded.tobytes(), media_type="image/png")


@router.get("/map", response_model=MapResponse)
def get_map(runner: RunnerDep) -> Response:
    """The grid's classes over its known extent (compact JSON: no spaces)."""
    data = runner.published()
    known = grid.known_extent(data.grid, data.grid_config)
    classes = grid.classify(known.values, data.grid_config)
    rows, cols = known.shape
    body = {
        "resolution": known.resolution,
        "origin": list(known.origin),
        "width": cols,
        "height": rows,
        "occupancy": classes.tolist(),
    }
    return Response(json.dumps(body, separators=(",", ":")), media_type="application/json")


@router.get("/map.png", response_class=Response)
def get_map_png(runner: RunnerDep) -> Response:
    data = runner.published()
    return _png(grid.to_png(grid.known_extent(data.grid, data.grid_config)))


def _ros_files(runner: Runner) -> tuple[bytes, bytes]:
    data = runner.published()
    with tempfile.TemporaryDirectory(prefix="spinoza-map-") as tmp:
        known = grid.known_extent(data.grid, data.grid_config)
        pgm, yaml_path = grid.to_ros(known, Path(tmp) / "map", config=data.grid_config)
        return pgm.read_bytes(), yaml_path.read_bytes()


@router.get("/map.pgm", response_class=Response)
def get_map_pgm(runner: RunnerDep) -> Response:
    """ROS map_server image (trinary); its yaml is ``/api/map.yaml``."""
    return Response(_ros_files(runner)[0], media_type="image/x-portable-graymap")


@router.get("/map.yaml", response_class=Response)
def get_map_yaml(runner: RunnerDep) -> Response:
    return Response(_ros_files(runner)[1], media_type="application/yaml")


@router.get("/images/{name}.png", response_class=Response, responses=NOT_FOUND)
def get_image(name: str, runner: RunnerDep) -> Response:
    """One image of the last frame: ``ref|left|top|depth|planar|distance|cost``."""
    if name not in IMAGE_NAMES:
        raise HTTPException(404, detail=f"no image {name!r} (images: {', '.join(IMAGE_NAMES)})")
    return Response(runner.image_png(name), media_type="image/png")


# -- stream ----------------------------------------------------------------------------------------
@router.websocket("/stream")
async def stream(websocket: WebSocket, runner: RunnerDep) -> None:
    """The state JSON at up to 10 Hz until the client goes away."""
    await websocket.accept()

    async def send() -> None:
        last: dict[str, Any] | None = None
        while True:
            state = runner.snapshot()
            if state != last:
                await websocket.send_json(state)
                last = state
            await asyncio.sleep(STREAM_PERIOD)

    sender = asyncio.create_task(send())
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                break
    except WebSocketDisconnect:
        pass
    finally:
        sender.cancel()
        with contextlib.suppress(asyncio.CancelledError, Exception):
            await sender
