"""Shared test helpers: a live server on a free loopback port, and runs of the closed loop."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import httpx
import pytest

from spinoza import metrics
from spinoza.agent import Agent, AgentConfig, Mode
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
