"""The FastAPI application: one :class:`~server.runner.Runner` per app, started and closed by the
lifespan and injected into the routes (``request.app.state.runner``)."""

from __future__ import annotations

import gc
import math
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from server.routes import router
from server.runner import Runner
from spinoza.robot import RobotConfig

DEFAULT_HOST = "127.0.0.1"  # DESIGN 8: local only unless asked
DEFAULT_PORT = 8000
DEFAULT_VISER_PORT = 8080  # DESIGN 5; if taken, viser takes the next free one and /api/viewer says which
WEB_DIR = Path(__file__).resolve().parents[1] / "web"  # the dashboard's static files (DESIGN 5)


def _json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as strings (``"nan"``, ``"inf"``): JSON has no such numbers."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


async def _validation_error(request: Request, error: Exception) -> JSONResponse:
    """FastAPI's 422 body, but one that echoes a NaN or infinite input can still be encoded."""
    assert isinstance(error, RequestValidationError)
    return JSONResponse({"detail": _json_safe(jsonable_encoder(error.errors()))}, status_code=422)


def create_app(
    scenario: str = "lab",
    seed: int | None = None,
    speed: float = 1.0,
    start_runner: bool = True,
    rig: str | None = None,
    viser_port: int | None = None,
    viser_host: str = DEFAULT_HOST,
    on_ready: Callable[[FastAPI], None] | None = None,
) -> FastAPI:
    """The app over a new runner on ``scenario`` (a shipped name or a file).

    The scenario is loaded here, so a bad one raises :class:`spinoza.scenario.ScenarioError` before any
    server starts. With ``start_runner`` False the lifespan leaves the runner unstarted (for tests that
    drive it themselves). ``rig`` is a rig file (default: the shipped calibration). With a
    ``viser_port`` (0: any free port) the lifespan also starts the viser view there
    (:mod:`server.viz`); ``GET /api/viewer`` tells the dashboard the port it got. ``on_ready`` is
    called with the app once the runner (and viser) have started, just before the server opens its
    port.
    """
    runner = Runner(scenario, seed=seed, speed=speed, config=RobotConfig(rig_file=rig))

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        viz = None
        if start_runner:
            runner.start()
            if viser_port is not None:
                from server.viz import Viz  # viser starts threads and a port: only when asked

                viz = Viz(runner, host=viser_host, port=viser_port)
                viz.start()
                app.state.viser_port = viz.port
            # Start-up leaves hundreds of thousands of long-lived objects (numba, viser, pydantic, the
            # world); each full collection walked them all and paused every request for 60-140 ms
            # (measured: p99 of `spinoza bench serve` 100-240 ms; frozen, 15-18 ms).
            gc.collect()
            gc.freeze()
        if on_ready is not None:
            on_ready(app)
        try:
            yield
        finally:
            if viz is not None:
                viz.close()
            runner.close()
            gc.unfreeze()  # this app's objects may be collected again once it is gone

    app = FastAPI(
        title="Spinoza",
        summary="Stereo-vision mapping, planning and exploration in a simulated world",
        version="0.1.0",
        lifespan=lifespan,
    )
    app.state.runner = runner
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.include_router(router)
    _add_dashboard(app)
    return app


def _add_dashboard(app: FastAPI) -> None:
    """The web dashboard: ``web/index.html`` at ``/``, the other files under ``/web/``."""
    index = WEB_DIR / "index.html"

    @app.api_route("/", methods=["GET", "HEAD"], include_in_schema=False)
    def dashboard() -> FileResponse:
        return FileResponse(index, media_type="text/html")

    app.mount("/web", StaticFiles(directory=WEB_DIR), name="web")


def start_message(scenario: str, uncached: int) -> str:
    """What ``serve`` prints before it starts: that it compiles ``uncached`` numba kernels, if any."""
    if uncached:
        return (
            f"Starting Spinoza on {scenario}: compiling {uncached} numba kernels, first start only "
            "(a few minutes on 2 cores; cached afterwards, and `make run` compiles them at install)..."
        )
    return f"Starting Spinoza on {scenario}..."


def serve(
    scenario: str = "lab",
    host: str = DEFAULT_HOST,
    port: int = DEFAULT_PORT,
    speed: float = 1.0,
    seed: int | None = None,
    rig: str | None = None,
    viser_port: int | None = DEFAULT_VISER_PORT,
) -> None:
    """Run the service with uvicorn until interrupted; ``rig``: a rig file (default the shipped one);
    viser on ``viser_port`` (None: no viser). Prints :func:`start_message` at once, and the URLs once
    the simulation has started, just before the port opens."""
    import uvicorn

    from server.warmup import uncached_kernels

    print(start_message(scenario, len(uncached_kernels())), flush=True)
    started = time.monotonic()

    def ready(app: FastAPI) -> None:
        took = time.monotonic() - started
        print(
            f"Spinoza on http://{host}:{port}/ (REST API and its docs at /docs), started in {took:.0f} s; "
            "Ctrl-C stops it",
            flush=True,
        )
        viser = getattr(app.state, "viser_port", None)
        if viser is not None:
            print(f"viser view on http://{host}:{viser}/", flush=True)

    app = create_app(
        scenario, seed=seed, speed=speed, rig=rig, viser_port=viser_port, viser_host=host, on_ready=ready
    )
    uvicorn.run(app, host=host, port=port, log_level="info")
