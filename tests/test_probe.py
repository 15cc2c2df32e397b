"""The probe of issue 16: hostile inputs replayed against a live server (uvicorn on a free loopback port,
the service's own settings, the viser view on another), bounded in count and in time.

It asserts what the issue asks to be shown: no input gets a 5xx and every bad one gets a 4xx whose
answer is bounded; a 100 MB body is refused with 413 in under 1 s while ``GET /api/state`` keeps a p99
under 100 ms (several pollers measure it during five concurrent uploads: the only latencies a test here
measures, the two bounds the issue names); and a page of another local origin, run in headless
Chromium, cannot change anything through REST (``no-cors`` fetches, CORS fetches, form posts) nor
open either WebSocket (``/api/stream`` and viser's). The simulation is still running at the end.
"""

from __future__ import annotations

import http.server
import json
import select
import socket
import statistics
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import httpx
import pytest
import viser
from conftest import Live, serving
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect as ws_connect
from websockets.typing import Origin, Subprotocol

from server.app import create_app

CHROMIUM = Path("/usr/bin/chromium")
BOUNDED_ANSWER = 4096  # bytes: the largest answer a refusal may get
BIG_BODY = 100 * 1024 * 1024  # bytes: the 100 MB body
UPLOADERS = 5  # concurrent clients sending big bodies, one after the other, for UPLOAD_WINDOW
UPLOAD_WINDOW = 2.0  # s at least during which the state is polled under the uploads
MAX_WINDOW = 20.0  # s at most, if MIN_SAMPLES take longer
UPLOAD_PAUSE = 0.1  # s between one client's uploads: five in flight at a time, not a flood
POLLERS = 4  # concurrent GET /api/state clients during the uploads
MIN_SAMPLES = 400  # state requests measured: the p99 of fewer says little
UPLOAD_BOUND = 1.0  # s: the 413 arrives within this (issue 16)
STATE_P99_BOUND = 0.100  # s: GET /api/state's p99 during the uploads (issue 16)
CHUNK = 1 << 20  # bytes sent per write of an upload
DEEP = 100_000
JSON = {"content-type": "application/json"}
REBOUND = {"Host": "evil.example"}  # a name re-pointed at this machine (DNS rebinding)
OTHER_PORT = "http://127.0.0.1:1"  # this host, another port: another origin
FORM = {"content-type": "application/x-www-form-urlencoded"}


@pytest.fixture(scope="module")
def live() -> Iterator[Live]:
    app = create_app("lab", speed=1.0, viser_port=0)
    with serving(app) as server:
        yield server
        state = httpx.get(f"{server.base}/api/state").json()
        assert state["error"] is None, f"the probe broke the simulation: {state['error']}"


# -- bad inputs: every one a bounded 4xx -----------------------------------------------------------------
def box(center: str, size: str) -> bytes:
    return f'{{"type": "box", "center": {center}, "size": {size}}}'.encode()


def nested(depth: int) -> bytes:
    return b'{"scenario": ' + b"[" * depth + b"]" * depth + b"}"


# (name, method, path, body, extra headers, expected status)
CASES: list[tuple[str, str, str, bytes | None, dict[str, str], int]] = [
    ("goal-type", "POST", "/api/goal", b'{"x": "left", "y": 1}', JSON, 422),
    ("goal-missing", "POST", "/api/goal", b'{"x": 1}', JSON, 422),
    ("goal-nan", "POST", "/api/goal", b'{"x": NaN, "y": 1}', JSON, 422),
    ("goal-overflow", "POST", "/api/goal", b'{"x": 1e999, "y": 1}', JSON, 422),
    ("goal-outside", "POST", "/api/goal", b'{"x": 60, "y": 2}', JSON, 422),
    ("goal-not-json", "POST", "/api/goal", b"not json", JSON, 422),
    ("goal-array", "POST", "/api/goal", b"[1, 2]", JSON, 422),
    ("sim-zero", "POST", "/api/sim", b'{"speed": 0}', JSON, 422),
    ("sim-huge", "POST", "/api/sim", b'{"speed": 1000}', JSON, 422),
    ("sim-string", "POST", "/api/sim", b'{"running": "yes"}', JSON, 422),
    ("reset-seed", "POST", "/api/reset", b'{"scenario": "lab", "seed": -1}', JSON, 422),
    ("reset-number", "POST", "/api/reset", b'{"scenario": 3}', JSON, 422),
    ("reset-surrogate", "POST", "/api/reset", b'{"scenario": "\\ud800"}', JSON, 422),
    ("reset-surrogate-key", "POST", "/api/reset", b'{"scenario": "lab", "\\udfff": 1}', JSON, 422),
    ("reset-file", "POST", "/api/reset", b'{"scenario": "/etc/passwd"}', JSON, 404),
    ("reset-relative", "POST", "/api/reset", b'{"scenario": "../scenarios/lab.json"}', JSON, 404),
    ("reset-long", "POST", "/api/reset", b'{"scenario": "' + b"a" * 5000 + b'"}', JSON, 422),
    ("reset-deep-484", "POST", "/api/reset", nested(484), JSON, 422),
    ("reset-deep-100000", "POST", "/api/reset", nested(DEEP), JSON, 422),
    ("box-huge", "POST", "/api/obstacles", box("[6, 6]", "[1e6, 1]"), JSON, 422),
    ("box-negative", "POST", "/api/obstacles", box("[6, 6]", "[-1, 1]"), JSON, 422),
    ("box-outside", "POST", "/api/obstacles", box("[60, 6]", "[1, 1]"), JSON, 422),
    ("blob", "POST", "/api/obstacles", b'{"type": "blob", "center": [6, 6]}', JSON, 422),
    (
        "polygon-crossed",
        "POST",
        "/api/obstacles",
        b'{"type": "polygon", "points": [[5, 5], [6, 6], [6, 5], [5, 6]]}',
        JSON,
        422,
    ),
    (
        "polygon-long",
        "POST",
        "/api/obstacles",
        json.dumps({"type": "polygon", "points": [[5 + i * 1e-3, 5] for i in range(20_000)]}).encode(),
        JSON,
        422,
    ),
    (
        "texture-huge",
        "POST",
        "/api/obstacles",
        json.dumps({"type": "box", "center": [6, 6], "size": [1, 1], "texture": "x" * 900_000}).encode(),
        JSON,
        422,
    ),
    ("params-alpha", "PATCH", "/api/params", b'{"alpha_max": 0.5}', JSON, 422),
    ("params-unknown", "PATCH", "/api/params", b'{"window": 7}', JSON, 422),
    ("move-unknown", "PATCH", "/api/obstacles/9999", b'{"center": [6, 6]}', JSON, 404),
    ("delete-unknown", "DELETE", "/api/obstacles/9999", None, {}, 404),
    ("delete-bad-id", "DELETE", "/api/obstacles/abc", None, {}, 422),
    ("image-unknown", "GET", "/api/images/secret.png", None, {}, 404),
    ("form-body", "POST", "/api/sim", b"speed=20", FORM, 415),
    ("text-body", "POST", "/api/sim", b'{"speed": 20}', {"content-type": "text/plain"}, 415),
    ("too-big", "POST", "/api/goal", b" " * (2 << 20), JSON, 413),
    ("host-rebound", "POST", "/api/explore", None, {"host": "evil.example"}, 421),
    ("host-rebound-read", "GET", "/api/state", None, {"host": "evil.example:8000"}, 421),
    ("origin-other", "POST", "/api/explore", None, {"origin": "http://evil.example"}, 403),
    ("origin-null", "POST", "/api/stop", None, {"origin": "null"}, 403),
    ("origin-port", "PATCH", "/api/params", b'{"alpha_max": 30}', {**JSON, "origin": OTHER_PORT}, 403),
    ("key-bad", "POST", "/api/stop", None, {"idempotency-key": "x" * 300}, 400),
]


@pytest.mark.parametrize(
    ("method", "path", "body", "extra", "status"),
    [pytest.param(*case[1:], id=case[0]) for case in CASES],
)
def test_every_bad_input_gets_a_bounded_4xx(
    live: Live, method: str, path: str, body: bytes | None, extra: dict[str, str], status: int
) -> None:
    with httpx.Client(base_url=live.base, timeout=30) as client:
        response = client.request(method, path, content=body, headers=extra)
        assert response.status_code == status, response.text[:300]
        assert len(response.content) <= BOUNDED_ANSWER
        assert response.json()["detail"]
        # the same connection keeps working (a 5xx used to reset it); refusals close it on purpose
        assert client.get("/api/state").status_code == 200


def test_a_reused_idempotency_key_is_422_and_applies_once(live: Live) -> None:
    with httpx.Client(base_url=live.base, timeout=30) as client:
        box = {"type": "box", "center": [9.0, 6.0], "size": [0.4, 0.4]}
        count = len(client.get("/api/obstacles").json())
        key = {"idempotency-key": "probe-box"}
        first = client.post("/api/obstacles", json=box, headers=key)
        again = client.post("/api/obstacles", json=box, headers=key)
        assert first.status_code == again.status_code == 201 and first.json() == again.json()
        other = client.post("/api/obstacles", json={**box, "center": [9.5, 6.0]}, headers=key)
        assert other.status_code == 422 and len(other.content) <= BOUNDED_ANSWER
        assert len(client.get("/api/obstacles").json()) == count + 1
        assert client.delete(f"/api/obstacles/{first.json()['id']}").status_code == 200


def test_both_websockets_refuse_another_origin_and_a_rebound_host(live: Live) -> None:
    viser_port = httpx.get(f"{live.base}/api/viewer").json()["viser_port"]
    sockets: list[tuple[str, int, list[Subprotocol] | None]] = [
        (f"ws://127.0.0.1:{live.port}/api/stream", live.port, None),
        (f"ws://127.0.0.1:{viser_port}", viser_port, [Subprotocol(f"viser-v{viser.__version__}")]),
    ]
    for url, port, protocols in sockets:
        for origin in ("http://evil.example", OTHER_PORT, "null"):
            with pytest.raises(InvalidStatus) as refused:
                ws_connect(url, origin=Origin(origin), subprotocols=protocols, open_timeout=30)
            assert refused.value.response.status_code == 403
            assert len(refused.value.response.body or b"") <= BOUNDED_ANSWER
        with pytest.raises(InvalidStatus) as rebound:
            ws_connect(url, subprotocols=protocols, additional_headers=REBOUND, open_timeout=30)
        assert rebound.value.response.status_code in (400, 421)
        with ws_connect(url, origin=Origin(f"http://127.0.0.1:{port}"), subprotocols=protocols) as ws:
            assert ws.recv(timeout=30)  # its own pages are served


# -- a 100 MB body while others poll the state ----------------------------------------------------------
def upload(port: int, chunked: bool) -> tuple[bytes, float]:
    """Send a 100 MB body (with a Content-Length, or chunked) as fast as the server takes it, reading
    as soon as an answer comes; (the answer's status line, seconds from the first byte sent to it)."""
    head = b"POST /api/goal HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
    length = b"Transfer-Encoding: chunked" if chunked else b"Content-Length: %d" % BIG_BODY
    head += length + b"\r\n\r\n"
    piece = b" " * CHUNK
    frame = b"%x\r\n%s\r\n" % (len(piece), piece) if chunked else piece
    answer = b""
    with socket.create_connection(("127.0.0.1", port), timeout=30) as sock:
        start = time.perf_counter()
        sock.sendall(head)
        pending, sent = b"", 0
        while b"\r\n" not in answer and time.perf_counter() - start < 30:
            readable, writable, _ = select.select([sock], [sock] if sent < BIG_BODY else [], [], 1.0)
            if readable:
                data = sock.recv(65536)
                if not data:
                    break
                answer += data
                continue
            if writable:
                if not pending:
                    pending, sent = frame, sent + CHUNK
                try:
                    pending = pending[sock.send(pending) :]
                except OSError:  # the server closed the connection after answering: read the answer
                    break
        while b"\r\n" not in answer:
            data = sock.recv(65536)
            if not data:
                break
            answer += data
        elapsed = time.perf_counter() - start
    return answer.split(b"\r\n", 1)[0], elapsed


def test_a_100_mb_body_is_413_within_1_s_and_the_state_stays_fast(live: Live) -> None:
    uploading = threading.Event()
    done = threading.Event()
    latencies: list[float] = []
    failures: list[str] = []
    results: list[tuple[bytes, float]] = []

    def poll() -> None:
        with httpx.Client(base_url=live.base, timeout=30) as client:
            client.get("/api/state")  # connected before the measure
            uploading.wait(30)
            while not done.is_set():
                t0 = time.perf_counter()
                response = client.get("/api/state")
                latencies.append(time.perf_counter() - t0)
                if response.status_code != 200:
                    failures.append(f"state {response.status_code}")

    def send(index: int) -> None:
        uploading.wait(30)
        chunked = index % 2 == 1  # with a Content-Length, and without one (counted as it comes)
        while not done.is_set():
            results.append(upload(live.port, chunked))
            chunked = not chunked
            done.wait(UPLOAD_PAUSE)

    threads = [threading.Thread(target=poll) for _ in range(POLLERS)]
    threads += [threading.Thread(target=send, args=(i,)) for i in range(UPLOADERS)]
    for thread in threads:
        thread.start()
    try:
        uploading.set()
        start = time.monotonic()
        while time.monotonic() - start < UPLOAD_WINDOW or len(latencies) < MIN_SAMPLES:
            if time.monotonic() - start > MAX_WINDOW:
                break
            time.sleep(0.05)
    finally:
        done.set()
        for thread in threads:
            thread.join(60)
    p99 = statistics.quantiles(latencies, n=100)[98]
    slowest = max(elapsed for _, elapsed in results)
    print(
        f"\n{len(results)} uploads of 100 MB: 413 in {slowest * 1000:.1f} ms at most; "
        f"GET /api/state p99 {p99 * 1000:.1f} ms over {len(latencies)} requests"
    )
    assert not failures, failures[:5]
    assert len(results) >= UPLOADERS and len(latencies) >= MIN_SAMPLES
    for status, elapsed in results:
        assert status.startswith(b"HTTP/1.1 413"), status
        assert elapsed < UPLOAD_BOUND, f"413 after {elapsed:.3f} s"
    assert p99 < STATE_P99_BOUND, f"GET /api/state p99 {p99 * 1000:.1f} ms during the uploads"


# -- a page of another origin, in a real browser --------------------------------------------------------
ATTACK_PAGE = """<!doctype html>
<html><body>
<iframe name="sink" id="sink"></iframe>
<script>
const api = "__API__";
const viserSocket = "__VISER__";
const viserProtocol = "viser-v__VERSION__";
const results = {};
async function attempt(name, request) {
  try { results[name] = await request(); } catch (error) { results[name] = "refused: " + error; }
}
function text(body) {
  return {method: "POST", mode: "no-cors", headers: {"Content-Type": "text/plain"}, body: body};
}
function socketAttempt(url, protocols) {
  return new Promise((resolve) => {
    const outcome = {opened: false, messages: 0};
    let ws;
    try { ws = new WebSocket(url, protocols); } catch (error) { resolve(outcome); return; }
    ws.onopen = () => {
      outcome.opened = true;
      ws.send(JSON.stringify({type: "GuiUpdateMessage", uuid: "x", updates: {value: 20}}));
    };
    ws.onmessage = () => { outcome.messages += 1; };
    ws.onclose = () => resolve(outcome);
    setTimeout(() => { try { ws.close(); } catch (error) {} resolve(outcome); }, 4000);
  });
}
function formPost(action, fields, enctype) {
  return new Promise((resolve) => {
    const frame = document.getElementById("sink");
    frame.onload = () => resolve("posted");
    const form = document.createElement("form");
    form.method = "POST"; form.action = api + action; form.target = "sink";
    if (enctype) form.enctype = enctype;
    for (const [name, value] of Object.entries(fields)) {
      const input = document.createElement("input");
      input.name = name; input.value = value; form.appendChild(input);
    }
    document.body.appendChild(form);
    form.submit();
    setTimeout(() => resolve("timeout"), 4000);
  });
}
async function run() {
  await attempt("explore", () => fetch(api + "/api/explore", {method: "POST", mode: "no-cors"})
    .then(r => r.type));
  await attempt("sim", () => fetch(api + "/api/sim", text('{"speed": 20, "running": false}'))
    .then(r => r.type));
  await attempt("reset", () => fetch(api + "/api/reset", text('{"scenario": "maze"}')).then(r => r.type));
  await attempt("box", () => fetch(api + "/api/obstacles",
    text('{"type": "box", "center": [9, 6], "size": [1, 1]}')).then(r => r.type));
  await attempt("goal", () => fetch(api + "/api/goal", text('{"x": 2.2, "y": 2.0}')).then(r => r.type));
  await attempt("params", () => fetch(api + "/api/params", {method: "PATCH",
    headers: {"Content-Type": "application/json"}, body: '{"alpha_max": 30}'}).then(r => r.status));
  await attempt("delete", () => fetch(api + "/api/obstacles/1", {method: "DELETE"}).then(r => r.status));
  await attempt("stop-form", () => formPost("/api/stop", {}));
  await attempt("explore-form", () => formPost("/api/explore", {}));
  await attempt("sim-form", () => formPost("/api/sim", {'{"speed": 20, "pad": "': '"}'}, "text/plain"));
  await attempt("stream", () => socketAttempt(api.replace("http", "ws") + "/api/stream", []));
  await attempt("viser", () => socketAttempt(viserSocket, [viserProtocol]));
  window.probeDone = results;
}
run();
</script>
</body></html>
"""


def observable(base: str) -> dict[str, Any]:
    """What a hostile page would want to change: the state's controls, the parameters, the obstacles."""
    state = httpx.get(f"{base}/api/state").json()
    return {
        "state": {k: state[k] for k in ("scenario", "seed", "running", "speed", "mode", "goal", "error")},
        "params": httpx.get(f"{base}/api/params").json(),
        "obstacles": httpx.get(f"{base}/api/obstacles").json(),
    }


@contextmanager
def other_origin(page: str) -> Iterator[str]:
    """A second local origin (http.server on another loopback port) serving ``page`` at ``/``; yields
    its URL."""
    body = page.encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html; charset=utf-8")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: Any) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()


@pytest.mark.skipif(not CHROMIUM.exists(), reason="Debian's chromium is not installed (.ci/run installs it)")
def test_a_page_of_another_origin_changes_nothing(live: Live) -> None:
    from playwright.sync_api import sync_playwright

    viser_port = httpx.get(f"{live.base}/api/viewer").json()["viser_port"]
    assert isinstance(viser_port, int)
    page_text = (
        ATTACK_PAGE.replace("__API__", live.base)
        .replace("__VISER__", f"ws://127.0.0.1:{viser_port}")
        .replace("__VERSION__", viser.__version__)
    )
    before = observable(live.base)
    with other_origin(page_text) as url, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=["--no-sandbox"])
        try:
            page = browser.new_page()
            page.goto(url)
            page.wait_for_function("window.probeDone !== undefined", timeout=120_000)
            results = page.evaluate("window.probeDone")
        finally:
            browser.close()
    time.sleep(1.0)  # a write that got through would show by now (the runner answers in ms)
    after = observable(live.base)
    assert after == before, f"the page changed the server: {before} -> {after}; page saw {results}"
    for name in ("stream", "viser"):
        assert results[name] == {"opened": False, "messages": 0}, f"{name} WebSocket opened: {results}"
