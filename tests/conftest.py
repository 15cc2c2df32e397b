"""Shared test helpers: a live server on a free loopback port, and runs of the closed loop."""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import httpx
import numpy as np
import pytest

from spinoza import metrics
from spinoza.agent import Agent, AgentConfig, Mode
from spinoza.geometry import Pose2
from spinoza.mapping import scan_match
from spinoza.sim.scenario import Scenario, load_scenario
from spinoza.simulation import Simulation, SimulationConfig

STARTUP_TIMEOUT = 600  # s: on a fresh clone the first start compiles every numba kernel


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Live:
    """A server started by :func:`serving`: its base URL and port, the uvicorn Server, its thread."""

    base: str
    port: int
    instance: Any
    thread: threading.Thread


@contextmanager
def serving(app: Any, port: int | None = None) -> Iterator[Live]:
    """uvicorn serving ``app`` in a thread, with the service's own settings
    (:func:`server.app.uvicorn_config`), on a free loopback port; yields it once ``/api/state``
    answers, and stops it afterwards."""
    import uvicorn

    from server.app import uvicorn_config

    port = free_port() if port is None else port
    instance = uvicorn.Server(uvicorn_config(app, "127.0.0.1", port, log_level="warning"))
    thread = threading.Thread(target=instance.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{port}"
    headers = {}
    policy = getattr(app.state, "policy", None)
    if policy is not None and policy.token is not None:
        headers["Authorization"] = f"Bearer {policy.token}"
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while True:
        try:
            if httpx.get(f"{base}/api/state", timeout=2, headers=headers).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline or not thread.is_alive():
            pytest.fail(f"the server did not come up within {STARTUP_TIMEOUT} s")
        time.sleep(0.2)
    try:
        yield Live(base, port, instance, thread)
    finally:
        instance.should_exit = True
        thread.join(timeout=30)


@contextmanager
def live_server(speed: float = 20.0, viser: bool = False, policy: Any = None) -> Iterator[str]:
    """uvicorn serving ``create_app("lab", speed=speed)`` in a thread (with ``viser``, the viser view
    on a free port too, which ``/api/viewer`` names; ``policy``: the security rules, default the
    loopback ones); yields its base URL once ``/api/state`` answers, and stops it afterwards."""
    from server.app import create_app

    app = create_app("lab", speed=speed, viser_port=0 if viser else None, policy=policy)
    with serving(app) as live:
        yield live.base


def new_sim(sim_config: SimulationConfig | None = None, **config: object) -> tuple[Simulation, Agent]:
    """A simulation with an agent of ``AgentConfig(**config)``."""
    sim = Simulation.with_agent(sim_config, AgentConfig(**config))  # type: ignore[arg-type]
    assert sim.agent is not None
    return sim, sim.agent


def run(sim: Simulation, limit: float) -> metrics.Monitor:
    """Step the loop while the agent goes to a goal or explores, up to ``limit`` simulated s."""
    monitor = metrics.Monitor()
    monitor.observe(sim)
    assert sim.world is not None and sim.agent is not None
    while sim.agent.mode in (Mode.GOTO, Mode.EXPLORE) and sim.world.time < limit:
        sim.step()
        monitor.observe(sim)
    return monitor


def explore(
    scenario: str | Scenario,
    limit: float = 900.0,
    seed: int | None = None,
    sim_config: SimulationConfig | None = None,
    **config: object,
) -> tuple[Simulation, dict[str, Any]]:
    """Explore ``scenario`` (a shipped name or a scenario) with ``seed`` (default: the scenario's):
    the simulation at the end and the run's summary."""
    sim, agent = new_sim(sim_config, **config)
    sim.reset(load_scenario(scenario) if isinstance(scenario, str) else scenario, seed)
    agent.start_exploring()
    return sim, run(sim, limit).summary(sim)


# -- synthetic rooms for the scan matcher and the localiser (issue 13) ------------------------------

FB = 7.63  # px m: the shipped rig's focal length times baseline (range = FB / disparity)


def room_ranges(pose: Pose2, bearings: np.ndarray, walls: list[tuple[str, float]]) -> np.ndarray:
    """The range (m) along each bearing (rad, robot frame) from ``pose`` to the nearest of the
    infinite axis-aligned ``walls`` (("x", x0): the line x = x0; ("y", y0): y = y0); inf if none."""
    out = np.full(len(bearings), np.inf)
    for i, b in enumerate(bearings):
        dx, dy = math.cos(pose.theta + b), math.sin(pose.theta + b)
        for axis, at in walls:
            d, p = (dx, pose.x) if axis == "x" else (dy, pose.y)
            if abs(d) > 1e-12 and (t := (at - p) / d) > 0:
                out[i] = min(out[i], t)
    return out


def wall_points(
    walls: list[tuple[str, float]], extent: tuple[float, float], step: float = 0.02
) -> np.ndarray:
    """Surface points (m) every ``step`` along each wall over ``extent`` of the other axis."""
    along = np.arange(extent[0], extent[1] + 1e-9, step)
    parts = [
        np.column_stack([np.full_like(along, at), along])
        if axis == "x"
        else np.column_stack([along, np.full_like(along, at)])
        for axis, at in walls
    ]
    return np.concatenate(parts)


def exact_readings(
    ranges: np.ndarray, bearings: np.ndarray, config: scan_match.MatchConfig
) -> scan_match.Readings:
    """Readings whose disparity is exact (near edge at d + 0.5 as the planar map gives it)."""
    near = FB / (FB / ranges + 0.5)
    return scan_match.readings(bearings, ranges, near, np.isfinite(ranges), config)
