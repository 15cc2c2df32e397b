"""schemathesis against the app's own OpenAPI schema: generated requests never get a 5xx, and the
simulation keeps running."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, settings

from server.app import create_app

SCHEMA = schemathesis.openapi.from_dict(create_app("lab", start_runner=False).openapi())


@pytest.fixture(scope="module")
def base_url() -> Iterator[str]:
    import uvicorn

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    server = uvicorn.Server(
        uvicorn.Config(create_app("lab", speed=20.0), host="127.0.0.1", port=port, log_level="error")
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 600  # a fresh clone compiles every numba kernel on the first start
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/api/state", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.2)
    else:
        pytest.fail("the server did not come up within 600 s")
    yield url
    state = httpx.get(f"{url}/api/state").json()
    server.should_exit = True
    thread.join(timeout=30)
    assert state["error"] is None, f"a generated request broke the simulation: {state['error']}"


@SCHEMA.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_generated_request_gets_a_server_error(case: schemathesis.Case, base_url: str) -> None:
    response = case.call(base_url=base_url)
    assert response.status_code < 500, (
        f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:300]}"
    )
