"""Shared test helpers: a live server on a free loopback port."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import httpx
import pytest

STARTUP_TIMEOUT = 600  # s: on a fresh clone the first start compiles every numba kernel


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def live_server(speed: float = 20.0, viser: bool = False) -> Iterator[str]:
    """uvicorn serving ``create_app("lab", speed=speed)`` in a thread (with ``viser``, the viser view
    on a free port too, which ``/api/viewer`` names); yields its base URL once ``/api/state`` answers,
    and stops it afterwards."""
    import uvicorn

    from server.app import create_app

    port = free_port()
    app = create_app("lab", speed=speed, viser_port=0 if viser else None)
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning")
    instance = uvicorn.Server(config)
    thread = threading.Thread(target=instance.run, daemon=True)
    thread.start()
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + STARTUP_TIMEOUT
    while True:
        try:
            if httpx.get(f"{base}/api/state", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            pytest.fail(f"the server did not come up within {STARTUP_TIMEOUT} s")
        time.sleep(0.2)
    try:
        yield base
    finally:
        instance.should_exit = True
        thread.join(timeout=30)
