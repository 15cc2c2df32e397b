"""``Idempotency-Key`` for REST writes (ASGI middleware): a retried write returns the first answer.

A write (``POST``/``PUT``/``PATCH``/``DELETE``) that carries an ``Idempotency-Key`` header is answered
once; a repeat with the same key, method, path and body gets the stored answer again (with
``Idempotent-Replayed: true``) and changes nothing. The same key with another request is 422; a repeat
while the first is still being answered is 409. A 503 that carries ``Retry-After`` is not stored: the
routes send it only for a command they cancelled before the runner took it (nothing was applied), so a
retry runs it. Keys live :data:`KEY_TTL` seconds; at most :data:`MAX_KEYS` are kept (the oldest go
first). Writes without the header are not touched.
"""

from __future__ import annotations

import collections
import hashlib
import json
import time
from dataclasses import dataclass, field

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from server.security import WRITE_METHODS, replay_body

HEADER = b"idempotency-key"
REPLAYED_HEADER = (b"idempotent-replayed", b"true")
MAX_KEY_LENGTH = 200
MAX_KEYS = 1000
KEY_TTL = 600.0  # s
MAX_STORED_BODY = 1 << 20  # bytes of an answer kept for replay; a larger one is not stored


@dataclass
class _Entry:
    fingerprint: bytes
    created: float
    status: int | None = None  # None while the first request is being answered
    headers: list[tuple[bytes, bytes]] = field(default_factory=list)
    body: bytes = b""


class IdempotencyMiddleware:
    """See the module docstring. The store is in memory, per app, touched only on the event loop."""

    def __init__(self, app: ASGIApp, max_keys: int = MAX_KEYS, ttl: float = KEY_TTL) -> None:
        self.app = app
        self.max_keys = max_keys
        self.ttl = ttl
        self._store: collections.OrderedDict[str, _Entry] = collections.OrderedDict()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method", "GET").upper() not in WRITE_METHODS:
            await self.app(scope, receive, send)
            return
        raw = next((value for name, value in scope.get("headers", ()) if name.lower() == HEADER), None)
        if raw is None:
            await self.app(scope, receive, send)
            return
        key = raw.decode("latin-1").strip()
        if not 0 < len(key) <= MAX_KEY_LENGTH or not key.isprintable():
            await _answer(send, 400, f"Idempotency-Key must be 1 to {MAX_KEY_LENGTH} printable characters")
            return
        body, receive = await _read_all(receive)
        digest = hashlib.sha256()
        for part in (scope["method"].upper(), scope.get("path", ""), scope.get("query_string", b"")):
            digest.update(part.encode() if isinstance(part, str) else part)
            digest.update(b"\0")
        digest.update(body)
        fingerprint = digest.digest()
        self._expire()
        entry = self._store.get(key)
        if entry is not None:
            if entry.fingerprint != fingerprint:
                await _answer(send, 422, "this Idempotency-Key was used for another request")
            elif entry.status is None:
                await _answer(send, 409, "a request with this Idempotency-Key is still being answered")
            else:
                await _replay(send, entry)
            return
        entry = _Entry(fingerprint, time.monotonic())
        self._store[key] = entry
        while len(self._store) > self.max_keys:
            self._store.popitem(last=False)
        captured: dict[str, object] = {"status": None, "headers": [], "body": bytearray(), "too_big": False}

        async def capture(message: Message) -> None:
            if message["type"] == "http.response.start":
                captured["status"] = message["status"]
                captured["headers"] = list(message.get("headers", ()))
            elif message["type"] == "http.response.body":
                stored = captured["body"]
                assert isinstance(stored, bytearray)
                stored += message.get("body", b"")
                if len(stored) > MAX_STORED_BODY:
                    captured["too_big"] = True
                    stored.clear()
            await send(message)

        try:
            await self.app(scope, receive, capture)
        finally:
            status = captured["status"]
            headers = captured["headers"]
            assert isinstance(headers, list)
            retry_safe = status == 503 and any(name.lower() == b"retry-after" for name, _ in headers)
            if not isinstance(status, int) or retry_safe or captured["too_big"]:
                self._store.pop(key, None)  # nothing (known) was applied: a retry runs again
            else:
                body_bytes = captured["body"]
                assert isinstance(body_bytes, bytearray)
                entry.status, entry.headers, entry.body = status, headers, bytes(body_bytes)

    def _expire(self) -> None:
        now = time.monotonic()
        while self._store:
            key, oldest = next(iter(self._store.items()))
            if now - oldest.created <= self.ttl:
                break
            del self._store[key]


async def _read_all(receive: Receive) -> tuple[bytes, Receive]:
    """The body (already bounded by the security middleware) and a ``receive`` that replays it."""
    chunks: list[bytes] = []
    while True:
        message = await receive()
        if message["type"] != "http.request":
            break
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            break
    body = b"".join(chunks)
    return body, replay_body(body, receive)


async def _replay(send: Send, entry: _Entry) -> None:
    assert entry.status is not None
    headers = [(name, value) for name, value in entry.headers if name.lower() != REPLAYED_HEADER[0]]
    headers.append(REPLAYED_HEADER)
    await send({"type": "http.response.start", "status": entry.status, "headers": headers})
    await send({"type": "http.response.body", "body": entry.body})


async def _answer(send: Send, status: int, message: str) -> None:
    body = json.dumps({"detail": message}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
