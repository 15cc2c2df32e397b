"""The service's request rules (``server/security.py``, ``server/errors.py``, ``server/idempotency.py``):
Host, Origin and token checks on REST and both WebSockets, bounded bodies and answers, writes applied
once, and timeouts that a half-sent request cannot outlast."""

from __future__ import annotations

import json
import socket
import threading
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from conftest import serving
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse

from server import routes
from server import runner as commands
from server.app import GRACEFUL_SHUTDOWN_TIMEOUT, create_app
from server.errors import MAX_ERRORS, MAX_EXCERPT, excerpt
from server.runner import Runner
from server.security import (
    MAX_BODY_BYTES,
    MAX_JSON_DEPTH,
    TOKEN_COOKIE,
    Policy,
    PolicyError,
    check,
    is_loopback,
    json_depth,
    normalise_origin,
)

TOKEN = "s3cret-token-for-tests-only"
BOX = {"type": "box", "center": [6.0, 6.0], "size": [0.5, 0.5]}
EVIL = "http://evil.example"
BOUNDED_ANSWER = 4096  # bytes: every refusal's answer stays under this


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(speed=20)) as test_client:
        yield test_client


def runner_of(client: TestClient) -> Runner:
    runner: Runner = client.app.state.runner  # type: ignore[attr-defined]
    return runner


def assert_bounded(response: httpx.Response) -> None:
    assert 400 <= response.status_code < 500, response.status_code
    assert len(response.content) < BOUNDED_ANSWER
    assert response.json()["detail"]


# -- the policy on its own -----------------------------------------------------------------------------
def headers(host: str = "127.0.0.1:8000", **more: str) -> dict[str, str]:
    return {"host": host, **{k.replace("_", "-"): v for k, v in more.items()}}


def test_loopback_hosts() -> None:
    assert all(is_loopback(h) for h in ("127.0.0.1", "localhost", "::1", "[::1]", "127.5.0.1"))
    assert not any(is_loopback(h) for h in ("0.0.0.0", "::", "192.168.1.4", "example.org", ""))


def test_origins_are_normalised_and_a_path_is_refused() -> None:
    assert normalise_origin("HTTP://Example.ORG:80") == "http://example.org"
    assert normalise_origin("https://[::1]:8443/") == "https://[::1]:8443"
    for bad in ("http://example.org/app", "ftp://example.org", "example.org", "null"):
        with pytest.raises(PolicyError):
            normalise_origin(bad)


def test_the_host_must_name_this_server() -> None:
    policy = Policy.create(allow_origins=["http://robot.lan:8000"])
    for host in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000", "10.0.0.7:8000", "robot.lan:8000"):
        assert check(policy, "GET", headers(host), local_host="10.0.0.7") is None, host
    refusal = check(policy, "GET", headers("evil.example:8000"), local_host="127.0.0.1")
    assert refusal is not None and refusal.status == 421 and "does not name this server" in refusal.message
    missing = check(policy, "GET", {})
    assert missing is not None and missing.status == 400


def test_writes_and_websockets_need_this_origin_reads_do_not() -> None:
    policy = Policy()
    same = headers(origin="http://127.0.0.1:8000")
    other_port = headers(origin="http://127.0.0.1:9999")
    assert check(policy, "POST", same) is None
    assert check(policy, "GET", other_port) is None  # a read: the browser keeps the answer from the page
    assert check(policy, "POST", headers()) is None  # no Origin: not a web page
    for method in ("POST", "PUT", "PATCH", "DELETE"):
        refusal = check(policy, method, other_port)
        assert refusal is not None and refusal.status == 403 and "cross-origin" in refusal.message
    for origin in ("null", "http://localhost:8000", EVIL):
        refusal = check(policy, "GET", headers(origin=origin), websocket=True)
        assert refusal is not None and refusal.status == 403
    allowed = Policy.create(allow_origins=["http://127.0.0.1:9999"])
    assert check(allowed, "POST", other_port) is None


def test_the_token_is_a_bearer_header_a_cookie_or_a_query() -> None:
    policy = Policy.create(token=TOKEN)
    refusal = check(policy, "GET", headers())
    assert refusal is not None and refusal.status == 401 and "no token" in refusal.message
    wrong = check(policy, "GET", headers(authorization="Bearer nope"))
    assert wrong is not None and wrong.status == 401 and "wrong token" in wrong.message
    assert check(policy, "GET", headers(authorization=f"Bearer {TOKEN}")) is None
    assert check(policy, "GET", headers(cookie=f"other=1; {TOKEN_COOKIE}={TOKEN}")) is None
    assert check(policy, "GET", headers(), query=f"token={TOKEN}") is None
    with pytest.raises(PolicyError, match="at least 16"):
        Policy.create(token="short")


# -- REST through the middleware ---------------------------------------------------------------------
def test_a_foreign_host_is_refused_with_421(client: TestClient) -> None:
    response = client.post("/api/explore", headers={"host": "evil.example"})
    assert response.status_code == 421 and "does not name this server" in response.json()["detail"]
    assert client.get("/api/state", headers={"host": "evil.example:8000"}).status_code == 421
    assert client.get("/api/state").json()["mode"] == "idle"


def test_two_host_or_origin_headers_are_refused(client: TestClient) -> None:
    hosts = [("host", "testserver"), ("host", "evil.example")]
    assert client.get("/api/state", headers=hosts).status_code == 400
    origins = [("origin", "http://testserver"), ("origin", EVIL)]
    assert client.post("/api/explore", headers=origins).status_code == 403
    assert client.get("/api/state").json()["mode"] == "idle"


@pytest.mark.parametrize(
    ("method", "url", "body"),
    [
        ("POST", "/api/explore", None),
        ("POST", "/api/stop", None),
        ("POST", "/api/sim", {"speed": 50}),
        ("POST", "/api/reset", {"scenario": "maze"}),
        ("PATCH", "/api/params", {"alpha_max": 30}),
        ("POST", "/api/obstacles", BOX),
        ("DELETE", "/api/obstacles/1", None),
        ("DELETE", "/api/goal", None),
    ],
)
def test_a_cross_origin_write_is_refused_and_changes_nothing(
    client: TestClient, method: str, url: str, body: Any
) -> None:
    before = client.get("/api/state").json()
    params = client.get("/api/params").json()
    obstacles = client.get("/api/obstacles").json()
    response = client.request(method, url, json=body, headers={"origin": EVIL})
    assert response.status_code == 403 and "cross-origin" in response.json()["detail"]
    after = client.get("/api/state").json()
    assert (after["mode"], after["speed"], after["scenario"]) == (before["mode"], before["speed"], "lab")
    assert client.get("/api/params").json() == params
    assert client.get("/api/obstacles").json() == obstacles


def test_a_same_origin_write_passes(client: TestClient) -> None:
    assert client.post("/api/explore", headers={"origin": "http://testserver"}).json()["mode"] == "explore"
    assert client.post("/api/stop", headers={"origin": "http://testserver"}).json()["mode"] == "idle"


def test_a_form_body_is_refused_with_415(client: TestClient) -> None:
    # what a cross-site <form enctype="text/plain"> sends (its Origin aside)
    response = client.post("/api/sim", content=b'{"speed": 50}', headers={"content-type": "text/plain"})
    assert response.status_code == 415 and "application/json" in response.json()["detail"]
    assert client.get("/api/state").json()["speed"] == 20


def test_the_stream_refuses_a_foreign_origin_and_a_foreign_host(client: TestClient) -> None:
    for extra in ({"origin": EVIL}, {"origin": "null"}, {"host": "evil.example"}):
        with (
            pytest.raises(WebSocketDenialResponse) as denied,
            client.websocket_connect("/api/stream", headers=extra),
        ):
            pass
        assert denied.value.status_code in (403, 421)
    with client.websocket_connect("/api/stream", headers={"origin": "http://testserver"}) as ws:
        assert "time" in ws.receive_json()


def test_with_a_token_every_door_asks_for_it_and_the_url_token_signs_a_browser_in() -> None:
    policy = Policy.create(token=TOKEN)
    with TestClient(create_app(speed=20, policy=policy)) as client:
        for url in ("/", "/api/state", "/docs", "/web/dashboard.js"):
            response = client.get(url)
            assert response.status_code == 401 and "token" in response.json()["detail"], url
        assert response.headers["www-authenticate"].startswith("Bearer")
        assert client.get("/api/state", headers={"authorization": f"Bearer {TOKEN}"}).status_code == 200
        with pytest.raises(WebSocketDenialResponse), client.websocket_connect("/api/stream"):
            pass
        page = client.get(f"/?token={TOKEN}")
        assert page.status_code == 200 and f"{TOKEN_COOKIE}={TOKEN}" in page.headers["set-cookie"]
        assert "HttpOnly" in page.headers["set-cookie"] and "SameSite=Strict" in page.headers["set-cookie"]
        assert client.get("/api/state").status_code == 200  # the client keeps the cookie
        with client.websocket_connect("/api/stream") as ws:
            assert "time" in ws.receive_json()


def test_an_allowed_origin_may_write_and_gets_cors_answers() -> None:
    page = "http://localhost:8888"  # say, a notebook that drives the robot
    with TestClient(create_app(speed=20, policy=Policy.create(allow_origins=[page], token=TOKEN))) as client:
        asks = {"access-control-request-method": "PATCH", "access-control-request-headers": "content-type"}
        preflight = client.options("/api/params", headers={"origin": page, **asks})
        assert preflight.status_code == 200 and preflight.headers["access-control-allow-origin"] == page
        auth = {"origin": page, "authorization": f"Bearer {TOKEN}"}
        response = client.patch("/api/params", json={"alpha_max": 4.0}, headers=auth)
        assert response.status_code == 200 and response.headers["access-control-allow-origin"] == page
        other = client.patch("/api/params", json={"alpha_max": 5.0}, headers={**auth, "origin": EVIL})
        assert other.status_code == 403 and client.get("/api/params", headers=auth).json()["alpha_max"] == 4.0


# -- bodies and answers --------------------------------------------------------------------------------
def test_a_body_over_the_limit_is_413_by_length_and_by_count(client: TestClient) -> None:
    big = b"[" + b"0," * (MAX_BODY_BYTES // 2) + b"0]"
    response = client.post("/api/goal", content=big, headers={"content-type": "application/json"})
    assert response.status_code == 413 and str(MAX_BODY_BYTES) in response.json()["detail"]

    def chunks() -> Iterator[bytes]:  # no Content-Length: the bytes are counted as they come
        for _ in range(40):
            yield b" " * 65536

    chunked = client.post("/api/goal", content=chunks(), headers={"content-type": "application/json"})
    assert chunked.status_code == 413


def test_a_smaller_limit_can_be_set() -> None:
    with TestClient(create_app(speed=20, policy=Policy.create(max_body=100))) as small:
        assert small.post("/api/goal", json={"x": 2.0, "y": 2.0}).status_code == 200
        assert small.post("/api/goal", json={"x": 2.0, "y": 2.0, "pad": "x" * 100}).status_code == 413


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 484, 100_000])
def test_deep_json_is_422_not_a_server_error(client: TestClient, depth: int) -> None:
    body = '{"scenario": ' + "[" * depth + "]" * depth + "}"
    response = client.post("/api/reset", content=body, headers={"content-type": "application/json"})
    assert_bounded(response)
    assert response.status_code == 422 and "nested deeper than" in response.json()["detail"][0]["msg"]
    assert client.get("/api/state").json()["error"] is None


def test_a_lone_surrogate_is_422_and_quoted_escaped(client: TestClient) -> None:
    for body in ('{"scenario": "\\ud800"}', '{"scenario": "lab", "\\udfff": 1}'):
        response = client.post("/api/reset", content=body, headers={"content-type": "application/json"})
        assert_bounded(response)
        assert response.status_code == 422
        assert "\\ud" in response.text  # written as an escape, never as an unencodable character
    assert client.get("/api/state").json()["scenario"] == "lab"


def test_a_422_quotes_a_bounded_excerpt_of_a_huge_input(client: TestClient) -> None:
    huge = {"type": "box", "center": [6.0, 6.0], "size": [0.5, 0.5], "texture": "x" * 900_000}
    response = client.post("/api/obstacles", json=huge)
    assert_bounded(response)
    assert all(len(json.dumps(item.get("input"))) <= MAX_EXCERPT + 2 for item in response.json()["detail"])
    polygon = {"type": "polygon", "points": [["a", "b"]] * 64}  # 128 errors
    many = client.post("/api/obstacles", json=polygon)
    assert_bounded(many)
    detail = many.json()["detail"]
    assert len(detail) == MAX_ERRORS + 1 and detail[-1]["type"] == "too_many_errors"


@pytest.mark.parametrize(
    ("text", "depth"),
    [
        (b"", 0),
        (b"3", 0),
        (b"[]", 1),
        (b'{"a": [1, {"b": [2]}]}', 4),
        (b'{"a": "[[[[{{{{"}', 1),  # brackets in strings do not count
        (b'["\\"", "[[["]', 1),  # nor do those after an escaped quote
        (b'["\\\\", [[]]]', 3),  # an escaped backslash ends its string
        (b"[" * 100_000 + b"]" * 100_000, 100_000),
    ],
)
def test_json_depth_counts_brackets_outside_strings(text: bytes, depth: int) -> None:
    assert json_depth(text) == depth


def test_an_excerpt_is_bounded_however_big_or_deep_its_value() -> None:
    deep: Any = []
    for _ in range(10_000):
        deep = [deep]
    assert len(excerpt(deep)) <= MAX_EXCERPT
    assert len(excerpt({"k": list(range(1_000_000))})) == MAX_EXCERPT
    assert excerpt({"a": [1, 2.5, None, True]}) == '{"a": [1, 2.5, null, true]}'


# -- writes applied once -------------------------------------------------------------------------------
def test_an_idempotency_key_replays_the_first_answer(client: TestClient) -> None:
    count = len(client.get("/api/obstacles").json())
    key = {"idempotency-key": "add-one-box"}
    first = client.post("/api/obstacles", json=BOX, headers=key)
    again = client.post("/api/obstacles", json=BOX, headers=key)
    assert first.status_code == again.status_code == 201
    assert again.json() == first.json() and again.headers["idempotent-replayed"] == "true"
    assert len(client.get("/api/obstacles").json()) == count + 1
    other = client.post("/api/obstacles", json={**BOX, "center": [7.0, 6.0]}, headers=key)
    assert other.status_code == 422 and "another request" in other.json()["detail"]
    assert client.delete(f"/api/obstacles/{first.json()['id']}").status_code == 200


def test_a_write_answered_503_is_never_applied_later(
    client: TestClient, monkeypatch: pytest.MonkeyPatch
) -> None:
    runner = runner_of(client)
    count = len(runner.obstacles())
    release, stuck = threading.Event(), threading.Event()

    def blocking_step() -> Any:
        stuck.set()
        release.wait(30)
        return step()

    step = runner.sim.step
    monkeypatch.setattr(runner.sim, "step", blocking_step)
    monkeypatch.setattr(routes, "ANSWER_TIMEOUT", 0.3)
    assert stuck.wait(10), "the runner never stepped"
    response = client.post("/api/obstacles", json=BOX, headers={"idempotency-key": "late-box"})
    assert response.status_code == 503 and "nothing changed" in response.json()["detail"]
    assert response.headers["retry-after"] == "1"
    monkeypatch.setattr(runner.sim, "step", step)
    release.set()
    runner.submit(commands.Stop()).result(timeout=30)  # the queue has been worked through
    assert len(runner.obstacles()) == count
    monkeypatch.setattr(routes, "ANSWER_TIMEOUT", 15.0)
    retried = client.post("/api/obstacles", json=BOX, headers={"idempotency-key": "late-box"})
    assert retried.status_code == 201 and len(runner.obstacles()) == count + 1  # the retry runs, once
    client.delete(f"/api/obstacles/{retried.json()['id']}")


# -- a live server: half-sent requests and shutdown ------------------------------------------------------
def half_sent(port: int) -> socket.socket:
    """A connection that promised a 1000-byte body and sent 10 bytes of it."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=30)
    sock.sendall(
        b"POST /api/goal HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
        b"Content-Length: 1000\r\n\r\n" + b'{"x": 1.0,'
    )
    return sock


def test_a_half_sent_body_is_answered_408() -> None:
    app = create_app("lab", speed=1.0, policy=Policy.create(body_timeout=0.5))
    with serving(app) as live, half_sent(live.port) as sock:
        answer = sock.recv(4096)
    assert answer.startswith(b"HTTP/1.1 408") and b"did not arrive within 0.5 s" in answer


def test_a_half_sent_request_does_not_hold_the_shutdown() -> None:
    # a body timeout longer than the test: only the shutdown's own timeout can end the request
    app = create_app("lab", speed=1.0, policy=Policy.create(body_timeout=3600))
    with serving(app) as live, half_sent(live.port):
        live.instance.should_exit = True  # what SIGTERM does
        live.thread.join(timeout=GRACEFUL_SHUTDOWN_TIMEOUT + 60)
        assert not live.thread.is_alive(), "the shutdown waits for the half-sent request"
