"""schemathesis against the app's own OpenAPI schema: generated requests never get a 5xx, and the
simulation keeps running."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest
import schemathesis
from conftest import live_server
from hypothesis import HealthCheck, settings

from server.app import create_app

SCHEMA = schemathesis.openapi.from_dict(create_app("lab", start_runner=False).openapi())


@pytest.fixture(scope="module")
def base_url() -> Iterator[str]:
    with live_server(speed=20.0) as url:
        yield url
        state = httpx.get(f"{url}/api/state").json()
    assert state["error"] is None, f"a generated request broke the simulation: {state['error']}"


@SCHEMA.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_generated_request_gets_a_server_error(case: schemathesis.Case, base_url: str) -> None:
    response = case.call(base_url=base_url)
    assert response.status_code < 500, (
        f"{case.method} {case.formatted_path}: {response.status_code} {response.text[:300]}"
    )
