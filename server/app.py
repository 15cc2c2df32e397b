"""The FastAPI application: one :class:`~server.runner.Runner` per app, started and closed by the
lifespan and injected into the routes (``request.app.state.runner``).

Every request and WebSocket first passes :class:`server.security.SecurityMiddleware` (Host, Origin,
token, body size and time, JSON depth), then, for writes with an ``Idempotency-Key``,
:class:`server.idempotency.IdempotencyMiddleware`; error answers are bounded by :mod:`server.errors`.
"""

from __future__ import annotations

import dataclasses
import errno
import gc
import socket
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from server import errors
from server.idempotency import IdempotencyMiddleware
from server.routes import router
from server.runner import Runner
from server.security import TOKEN_ENV, Policy, SecurityMiddleware, is_loopback
from spinoza.agent import AgentConfig
from spinoza.simulation import SimulationConfig, sensor_setup

if TYPE_CHECKING:
    import uvicorn

DEFAULT_HOST = "127.0.0.1"  # DESIGN 8: local only unless asked
DEFAULT_PORT = 8000
DEFAULT_VISER_PORT = 8080  # DESIGN 5; if taken, viser takes the next free one and /api/viewer says which
WEB_DIR = Path(__file__).resolve().parents[1] / "web"  # the dashboard's static files (DESIGN 5)


KEEP_ALIVE_TIMEOUT = 5  # s an idle keep-alive connection stays open
GRACEFUL_SHUTDOWN_TIMEOUT = 5  # s SIGTERM waits for open requests before it cancels them
WS_MAX_SIZE = 1 << 16  # bytes of one incoming /api/stream message (the stream ignores them anyway)


class ServeError(ValueError):
    """The service cannot start (a port in use, a token missing off loopback); one line says why."""


def create_app(
    scenario: str = "lab",
    seed: int | None = None,
    speed: float = 1.0,
    start_runner: bool = True,
    rig: str | None = None,
    viser_port: int | None = None,
    viser_host: str = DEFAULT_HOST,
    policy: Policy | None = None,
    on_ready: Callable[[FastAPI], None] | None = None,
    config: AgentConfig | None = None,
    sensor: str = "stereo",
) -> FastAPI:
    """The app over a new runner on ``scenario`` (a shipped name or a file).

    The scenario is loaded here, so a bad one raises :class:`spinoza.sim.scenario.ScenarioError` before any
    server starts. With ``start_runner`` False the lifespan leaves the runner unstarted (for tests that
    drive it themselves). ``rig`` is a rig file (default: the shipped calibration). With a
    ``viser_port`` (0: any free port) the lifespan also starts the viser view there
    (:mod:`server.viz`); ``GET /api/viewer`` tells the dashboard the port it got. ``policy`` (default:
    loopback names and same origin only, no token, the default limits) guards every request and both
    WebSockets (:mod:`server.security`). ``on_ready`` is
    called with the app once the runner (and viser) have started, just before the server opens its
    port. ``config``: the robot's parameters (default: :class:`spinoza.agent.AgentConfig`'s);
    ``sensor``: what the robot senses with, by its ``--sensor`` name (it sets ``config``'s views).
    """
    policy = Policy() if policy is None else policy
    carried, views = sensor_setup(sensor)
    sim_config = SimulationConfig(carried=carried, rig_file=rig)
    config = dataclasses.replace(AgentConfig() if config is None else config, views=views)
    runner = Runner(scenario, seed=seed, speed=speed, config=config, sim_config=sim_config)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        viz = None
        if start_runner:
            runner.start()
            if viser_port is not None:
                from server.viz import Viz  # viser starts threads and a port: only when asked

                viz = Viz(runner, host=viser_host, port=viser_port, policy=policy)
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
    app.state.policy = policy
    app.add_exception_handler(RequestValidationError, errors.validation_error)
    app.add_exception_handler(StarletteHTTPException, errors.http_error)
    # the last added runs first: the security rules before anything else, then CORS answers for the
    # allowed origins (without them a browser would not let those pages send JSON), then idempotent replays
    app.add_middleware(IdempotencyMiddleware)
    if policy.allow_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=sorted(policy.allow_origins),
            allow_methods=["GET", "POST", "PUT", "PATCH", "DELETE"],
            allow_headers=["Content-Type", "Authorization", "Idempotency-Key"],
            allow_credentials=True,
        )
    app.add_middleware(SecurityMiddleware, policy=policy)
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


def uvicorn_config(app: FastAPI, host: str, port: int, log_level: str = "info") -> uvicorn.Config:
    """uvicorn's settings for the service: idle keep-alive connections close after
    :data:`KEEP_ALIVE_TIMEOUT`, shutdown cancels requests still open after
    :data:`GRACEFUL_SHUTDOWN_TIMEOUT` (the body timeout of :mod:`server.security` ends half-sent ones
    sooner), incoming WebSocket messages are bounded by :data:`WS_MAX_SIZE`."""
    import uvicorn

    return uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level=log_level,
        timeout_keep_alive=KEEP_ALIVE_TIMEOUT,
        timeout_graceful_shutdown=GRACEFUL_SHUTDOWN_TIMEOUT,
        ws_max_size=WS_MAX_SIZE,
    )


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on (host, port); ServeError with one line when that cannot be done (the
    port is taken, the address is not this machine's)."""
    try:
        family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    except socket.gaierror as error:
        raise ServeError(f"--host {host}: not an address of this machine ({error.strerror})") from None
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        if family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, socket.IPV6_V6ONLY, 1)
        sock.bind(address)
        sock.listen(2048)
    except OSError as error:
        sock.close()
        if error.errno == errno.EADDRINUSE:
            raise ServeError(
                f"--port {port}: already in use on {host} (another spinoza serve?); stop it or choose another"
            ) from None
        raise ServeError(f"cannot listen on {host}:{port}: {error.strerror}") from None
    sock.set_inheritable(True)
    return sock


def require_token_off_loopback(host: str, policy: Policy) -> None:
    """ServeError unless ``host`` is a loopback address or the policy has a token (DESIGN 8)."""
    if policy.token is None and not is_loopback(host):
        raise ServeError(
            f"--host {host} is not a loopback address: anyone who reaches it could drive the robot; "
            f"give --token TOKEN (or set {TOKEN_ENV}) to require a token"
        )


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
    policy: Policy | None = None,
    sock: socket.socket | None = None,
    config: AgentConfig | None = None,
    sensor: str = "stereo",
) -> None:
    """Run the service with uvicorn until interrupted; ``rig``: a rig file (default the shipped one);
    viser on ``viser_port`` (None: no viser); ``policy``: :mod:`server.security`'s rules (default: the
    loopback ones); ``sock``: the listening socket of (host, port) from :func:`bind` (default: bound
    here); ``config``: the robot's parameters and ``sensor`` what it senses with, passed to
    :func:`create_app` (default: AgentConfig's, the localiser off, stereo). The port is bound before
    the app is built, so a taken one fails at once with ServeError, as does a non-loopback ``host``
    without a token. Prints :func:`start_message` at once,
    and the URLs once the simulation has started, just before the server takes requests."""
    import uvicorn

    from server.warmup import uncached_kernels

    policy = Policy() if policy is None else policy
    require_token_off_loopback(host, policy)
    sock = bind(host, port) if sock is None else sock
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

    try:
        app = create_app(
            scenario, seed=seed, speed=speed, rig=rig, viser_port=viser_port, viser_host=host, policy=policy,
            on_ready=ready, config=config, sensor=sensor,
        )  # fmt: skip
        uvicorn.Server(uvicorn_config(app, host, port)).run(sockets=[sock])
    finally:
        sock.close()
