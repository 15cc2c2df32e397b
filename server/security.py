"""Who may talk to the service, and how much: the rules every request passes before any route (DESIGN 8).

One :class:`Policy` holds the rules; :func:`check` judges a request's method and headers against it and
returns a :class:`Refusal` or None. :class:`SecurityMiddleware` applies it, as ASGI middleware, to every
HTTP request and WebSocket of the FastAPI app (the routes know nothing of it), and :mod:`server.viz`
applies the same :func:`check` to the handshakes of viser's own server. The rules:

* **Host** (every request): the ``Host`` header must name this server: a loopback name (``localhost``,
  ``127.0.0.1``, ``::1``), the address the connection arrived on, or the host of an allowed origin.
  Anything else is answered 421: a page whose name was re-pointed at this machine (DNS rebinding)
  would otherwise be same-origin with it.
* **Origin** (every write, ``POST``/``PUT``/``PATCH``/``DELETE``, and every WebSocket): a browser names
  the page that sent the request in ``Origin``; it must be this server's own origin (its host and port
  equal the ``Host`` header), or one given with ``--allow-origin`` (the app then also answers CORS
  preflights for those origins, so their pages may send JSON). Anything else, ``null`` included, is
  answered 403. A request without ``Origin`` does not come from a web page (curl, scripts, viser's
  Python client) and passes. This is what stops a cross-site form or a ``no-cors`` fetch on
  ``POST /api/stop`` and ``/api/explore``, which take no body: browsers send ``Origin`` on every
  cross-origin write and every WebSocket.
* **Token** (optional; required off loopback): with ``--token`` (or ``SPINOZA_TOKEN``) every request
  must carry it, as ``Authorization: Bearer TOKEN``, as the ``spinoza_token`` cookie, or as
  ``?token=TOKEN`` in the URL. A valid token in the URL of an HTTP request sets the cookie
  (``HttpOnly; SameSite=Strict``), so a browser opened once on ``/?token=TOKEN`` stays signed in for the
  dashboard, ``/api/stream`` and the viser view (cookies are per host, not per port). Missing or wrong:
  401. A CORS preflight (``OPTIONS`` with ``Access-Control-Request-Method``) carries no credentials and
  is answered without.
* **Body** (HTTP): at most :attr:`Policy.max_body` bytes (``Content-Length`` is judged before anything
  is read, and the bytes are counted as they arrive, so a body without a length is cut off too): 413.
  The whole body must arrive within :attr:`Policy.body_timeout` seconds of the headers: 408 (a client
  holding a half-sent request cannot hold a worker, nor the shutdown). A write with a body must say
  ``Content-Type: application/json``: 415. JSON nested deeper than :attr:`Policy.max_json_depth`: 422.

Refusals close the connection (``Connection: close``): the rest of a refused body is not read.
"""

from __future__ import annotations

import asyncio
import hmac
import ipaddress
import json
import math
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from http.cookies import CookieError, SimpleCookie
from typing import Any
from urllib.parse import parse_qs, urlsplit

import numpy as np
from starlette.types import ASGIApp, Message, Receive, Scope, Send

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
WRITE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
MAX_BODY_BYTES = 1 << 20  # 1 MiB: the largest legitimate body (a 64-point polygon) is under 4 KiB
BODY_TIMEOUT = 10.0  # s from the headers to the body's last byte
MAX_JSON_DEPTH = 32  # the deepest legitimate body (a polygon's points) is 3
MIN_TOKEN_LENGTH = 16  # characters: shorter secrets are guessable
TOKEN_ENV = "SPINOZA_TOKEN"
TOKEN_COOKIE = "spinoza_token"
TOKEN_QUERY = "token"
JSON_TYPES = ("application/json",)  # and any application/*+json
DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}


class PolicyError(ValueError):
    """A setting of the policy is unusable (an origin that is not one, a short token); the message says
    which and why."""


@dataclass(frozen=True)
class Refusal:
    """A request refused: its HTTP status and a message for the client."""

    status: int
    message: str
    headers: tuple[tuple[str, str], ...] = ()


def is_loopback(host: str) -> bool:
    """Whether ``host`` (a name or an address, IPv6 with or without brackets) is this machine only."""
    name = host.strip("[]").lower()
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def parse_host(value: str | None) -> tuple[str, int | None] | None:
    """``(host, port)`` of a ``Host`` header (``"[::1]:8000"`` -> ``("::1", 8000)``), host lower-case;
    None when absent or malformed."""
    if not value or len(value) > 300 or any(c in value for c in "/\\@?# \t"):
        return None
    try:
        parts = urlsplit("//" + value)
        host, port = parts.hostname, parts.port
    except ValueError:
        return None
    if not host:
        return None
    return host, port


def normalise_origin(text: str) -> str:
    """``scheme://host[:port]`` in lower case, the scheme's default port left out; PolicyError when
    ``text`` is not an origin (it has a path, no host, another scheme)."""
    try:
        parts = urlsplit(text.strip())
        port = parts.port
    except ValueError:
        raise PolicyError(f"{text!r} is not an origin (scheme://host[:port])") from None
    scheme, host = parts.scheme.lower(), parts.hostname
    if scheme not in ("http", "https") or not host or parts.path not in ("", "/") or parts.query:
        raise PolicyError(f"{text!r} is not an origin such as http://host:8000 (no path)")
    shown = f"[{host}]" if ":" in host else host
    if port is None or port == DEFAULT_PORTS[scheme]:
        return f"{scheme}://{shown}"
    return f"{scheme}://{shown}:{port}"


def _netloc(scheme: str, host: str, port: int | None) -> tuple[str, int]:
    return host.strip("[]").lower(), DEFAULT_PORTS.get(scheme, 80) if port is None else port


@dataclass(frozen=True)
class Policy:
    """The rules of this module (see its docstring). Build it with :meth:`create`, which checks them."""

    allow_origins: frozenset[str] = frozenset()  # normalised (:func:`normalise_origin`)
    token: str | None = None
    max_body: int = MAX_BODY_BYTES
    body_timeout: float = BODY_TIMEOUT
    max_json_depth: int = MAX_JSON_DEPTH
    allow_hosts: frozenset[str] = field(init=False)  # the hosts of the allowed origins

    def __post_init__(self) -> None:
        hosts = {urlsplit(origin).hostname or "" for origin in self.allow_origins}
        object.__setattr__(self, "allow_hosts", frozenset(hosts - {""}))

    @classmethod
    def create(
        cls,
        allow_origins: Iterable[str] = (),
        token: str | None = None,
        max_body: int = MAX_BODY_BYTES,
        body_timeout: float = BODY_TIMEOUT,
        max_json_depth: int = MAX_JSON_DEPTH,
    ) -> Policy:
        """A checked policy; PolicyError naming the setting that is unusable."""
        origins = frozenset(normalise_origin(origin) for origin in allow_origins)
        if token is not None:
            if len(token) < MIN_TOKEN_LENGTH:
                raise PolicyError(
                    f"the token must be at least {MIN_TOKEN_LENGTH} characters "
                    '(python3 -c "import secrets; print(secrets.token_urlsafe())" makes one)'
                )
            if not all(33 <= ord(c) < 127 for c in token) or any(c in token for c in ';,"\\'):
                raise PolicyError("the token must be printable ASCII without spaces, quotes, ',', ';', '\\'")
        if not 0 < max_body <= 1 << 30:
            raise PolicyError(f"the body limit must be 1 byte .. 1 GiB, not {max_body}")
        if not (math.isfinite(body_timeout) and body_timeout > 0):
            raise PolicyError(f"the body timeout must be a positive number of seconds, not {body_timeout}")
        if not 1 <= max_json_depth <= 200:
            raise PolicyError(f"the JSON depth limit must be 1 .. 200, not {max_json_depth}")
        return cls(origins, token, max_body, body_timeout, max_json_depth)

    def host_allowed(self, host: str, local_host: str | None) -> bool:
        """Whether a request whose ``Host`` names ``host`` may be answered on a connection that arrived
        on the address ``local_host``."""
        name = host.strip("[]").lower()
        local = None if local_host is None else local_host.strip("[]").lower()
        return name in LOOPBACK_NAMES or name == local or name in self.allow_hosts

    def origin_allowed(self, origin: str, host: tuple[str, int | None]) -> bool:
        """Whether a page of ``origin`` may write or open a WebSocket on a server reached as ``host``."""
        try:
            normal = normalise_origin(origin)
        except PolicyError:
            return False  # "null" (sandboxed frames, file pages) and anything malformed
        if normal in self.allow_origins:
            return True
        parts = urlsplit(normal)
        page = _netloc(parts.scheme, parts.hostname or "", parts.port)
        return page == _netloc(parts.scheme, *host)

    def token_of(self, headers: Mapping[str, str], query: str) -> tuple[str | None, bool]:
        """The token a request presents (header, cookie or query) and whether it came in the query."""
        authorization = headers.get("authorization", "")
        scheme, _, value = authorization.partition(" ")
        if scheme.lower() == "bearer" and value.strip():
            return value.strip(), False
        cookie = headers.get("cookie")
        if cookie:
            jar: SimpleCookie = SimpleCookie()
            try:
                jar.load(cookie)
            except CookieError:
                jar = SimpleCookie()
            if TOKEN_COOKIE in jar:
                return jar[TOKEN_COOKIE].value, False
        if query and TOKEN_QUERY in query:
            values = parse_qs(query).get(TOKEN_QUERY)
            if values:
                return values[0], True
        return None, False

    def token_matches(self, presented: str | None) -> bool:
        if self.token is None:
            return True
        if presented is None:
            return False
        return hmac.compare_digest(presented.encode("utf-8", "replace"), self.token.encode())


def token_cookie(token: str) -> str:
    """The ``Set-Cookie`` value that keeps a browser signed in with ``token``."""
    return f"{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"


def check(
    policy: Policy,
    method: str,
    headers: Mapping[str, str],
    query: str = "",
    local_host: str | None = None,
    websocket: bool = False,
) -> Refusal | None:
    """Judge one request (``headers`` with lower-case names): a :class:`Refusal`, or None to let it
    through. ``local_host`` is the address the connection arrived on."""
    raw_host = headers.get("host")
    host = parse_host(raw_host)
    if host is None:
        return Refusal(400, "a valid Host header is required")
    if not policy.host_allowed(host[0], local_host):
        return Refusal(
            421,
            f"Host {raw_host!r} does not name this server (it answers to localhost, 127.0.0.1, ::1 and the "
            "address it is reached on); to serve under that name, start it with "
            f"--allow-origin http://{raw_host}",
        )
    origin = headers.get("origin")
    writes = websocket or method.upper() in WRITE_METHODS
    if writes and origin is not None and not policy.origin_allowed(origin, host):
        what = "WebSocket" if websocket else f"{method.upper()} request"
        return Refusal(
            403,
            f"cross-origin {what} refused: Origin {origin[:100]!r} is not this server's origin; "
            "allow a page of another origin with --allow-origin",
        )
    # a CORS preflight carries no credentials and changes nothing: answered without the token
    preflight = method.upper() == "OPTIONS" and "access-control-request-method" in headers
    if policy.token is not None and not preflight:
        presented, _ = policy.token_of(headers, query)
        if not policy.token_matches(presented):
            reason = "no token given" if presented is None else "wrong token"
            return Refusal(
                401,
                f"{reason}: send 'Authorization: Bearer TOKEN', or open /?token=TOKEN once in the browser",
                (("www-authenticate", 'Bearer realm="spinoza"'),),
            )
    return None


_BRACKET_STEP = np.zeros(256, dtype=np.int8)
_BRACKET_STEP[[ord("["), ord("{")]] = 1
_BRACKET_STEP[[ord("]"), ord("}")]] = -1


def json_depth(text: bytes) -> int:
    """The deepest nesting of brackets (``[`` and ``{``) in JSON text, outside its strings, without
    parsing it (a scalar is 0). Vectorised: a 1 MiB body takes milliseconds, and a body too deep for a
    recursive parser is measured like any other. On malformed text the figure means little; the app
    refuses such a body anyway."""
    data = np.frombuffer(text, dtype=np.uint8)
    steps = _BRACKET_STEP[data]
    brackets = np.flatnonzero(steps)
    if brackets.size == 0:
        return 0
    quotes = np.flatnonzero(data == ord('"'))
    if quotes.size:
        backslash = data == ord("\\")
        if backslash.any():  # a quote is escaped when an odd run of backslashes ends just before it
            index = np.arange(data.size, dtype=np.int32)
            last_other = np.maximum.accumulate(np.where(backslash, -1, index))
            run = np.where(quotes > 0, quotes - 1 - last_other[np.maximum(quotes - 1, 0)], 0)
            quotes = quotes[run % 2 == 0]
        # a bracket lies within a string when an odd number of quotes precede it
        inside = np.searchsorted(quotes, brackets) % 2 == 1
        brackets = brackets[~inside]
    if brackets.size == 0:
        return 0
    return int(max(0, np.cumsum(steps[brackets], dtype=np.int32).max()))


def _is_json(content_type: str) -> bool:
    media = content_type.split(";", 1)[0].strip().lower()
    return media in JSON_TYPES or (media.startswith("application/") and media.endswith("+json"))


def header_map(pairs: Iterable[tuple[str, str]]) -> dict[str, str]:
    """Headers by lower-case name; a repeated header's values are joined with ", " (as HTTP lists are),
    so that two ``Host`` or ``Origin`` headers make one value no check accepts, rather than one of
    them being believed."""
    headers: dict[str, str] = {}
    for name, value in pairs:
        key = name.lower()
        headers[key] = f"{headers[key]}, {value}" if key in headers else value
    return headers


def _header_map(scope: Scope) -> dict[str, str]:
    pairs = scope.get("headers", ())
    return header_map((name.decode("latin-1"), value.decode("latin-1")) for name, value in pairs)


def _unprocessable(message: str) -> Refusal:
    return Refusal(422, message)


class _RefusedError(Exception):
    def __init__(self, refusal: Refusal) -> None:
        super().__init__(refusal.message)
        self.refusal = refusal


class SecurityMiddleware:
    """ASGI middleware applying a :class:`Policy` to every HTTP request and WebSocket of ``app``.

    An HTTP request's body is read here, counted and timed, before the app sees it; the app then reads
    it from memory. Refusals are JSON ``{"detail": message}`` (422 in FastAPI's list shape), sent with
    ``Connection: close``; a refused WebSocket gets the HTTP answer when the server supports ASGI's
    WebSocket denial responses, else a close with code 1008 before the handshake completes.
    """

    def __init__(self, app: ASGIApp, policy: Policy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = _header_map(scope)
        query = scope.get("query_string", b"").decode("latin-1")
        server = scope.get("server")
        local_host = server[0] if server else None
        refusal = check(
            self.policy, scope.get("method", "GET"), headers, query, local_host, websocket=kind == "websocket"
        )
        if refusal is not None:
            if kind == "websocket":
                await _deny_websocket(scope, send, refusal)
            else:
                await _respond(send, refusal)
            return
        if kind == "websocket" or ("content-length" not in headers and "transfer-encoding" not in headers):
            # no body to bound (GET /api/state, the stream): the app reads the empty one itself
            await self.app(scope, receive, self._with_cookie(send, headers, query))
            return
        try:
            body = await self._read_body(scope, receive, headers)
        except _RefusedError as refused:
            await _respond(send, refused.refusal)
            return
        except _DisconnectedError:
            return
        await self.app(scope, replay_body(body, receive), self._with_cookie(send, headers, query))

    async def _read_body(self, scope: Scope, receive: Receive, headers: Mapping[str, str]) -> bytes:
        """The whole body, at most ``max_body`` bytes, within ``body_timeout`` s; refusals raised."""
        limit = self.policy.max_body
        length_text = headers.get("content-length")
        if length_text is not None:
            try:
                length = int(length_text)
            except ValueError:
                raise _RefusedError(Refusal(400, "Content-Length is not a number")) from None
            if length > limit:
                raise _RefusedError(_too_large(limit))
        chunks: list[bytes] = []
        size = 0
        deadline = time.monotonic() + self.policy.body_timeout
        more = True
        while more:
            remaining = deadline - time.monotonic()
            try:
                if remaining <= 0:
                    raise TimeoutError
                message = await asyncio.wait_for(receive(), remaining)
            except TimeoutError:
                raise _RefusedError(
                    Refusal(408, f"the request body did not arrive within {self.policy.body_timeout:g} s")
                ) from None
            if message["type"] == "http.disconnect":
                raise _DisconnectedError
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                raise _RefusedError(_too_large(limit))
            chunks.append(chunk)
            more = bool(message.get("more_body", False))
        body = b"".join(chunks)
        if body and scope.get("method", "GET").upper() in WRITE_METHODS:
            content_type = headers.get("content-type", "")
            if not _is_json(content_type):
                shown = content_type[:100] or "none"
                reason = f"the body must be JSON (Content-Type: application/json), not {shown}"
                raise _RefusedError(Refusal(415, reason))
            self._check_depth(body)
        return body

    def _check_depth(self, body: bytes) -> None:
        """422 for a body nested deeper than the policy allows (what reaches the app is shallow)."""
        limit = self.policy.max_json_depth
        if body.count(b"[") + body.count(b"{") <= limit:
            return  # cannot be deeper: spare the scan
        if json_depth(body) > limit:
            raise _RefusedError(_deep(limit))

    def _with_cookie(self, send: Send, headers: Mapping[str, str], query: str) -> Send:
        """``send`` that sets the token cookie on the answer to a request that brought its token in the
        URL (checked already)."""
        if self.policy.token is None:
            return send
        presented, in_query = self.policy.token_of(headers, query)
        if not in_query or presented is None:
            return send
        cookie = token_cookie(presented).encode()

        async def send_with_cookie(message: Message) -> None:
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", ()), (b"set-cookie", cookie)]}
            await send(message)

        return send_with_cookie


class _DisconnectedError(Exception):
    pass


def _too_large(limit: int) -> Refusal:
    return Refusal(413, f"the request body is larger than the limit of {limit} bytes")


def _deep(limit: int) -> Refusal:
    return _unprocessable(f"the JSON body is nested deeper than {limit} levels")


def replay_body(body: bytes, receive: Receive) -> Receive:
    """A ``receive`` that gives ``body`` once, then waits on the real one (for a disconnect)."""
    sent = False

    async def replay() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replay


def refusal_body(refusal: Refusal) -> bytes:
    """The JSON answer of a refusal: FastAPI's 422 list shape for 422, ``{"detail": message}`` else."""
    if refusal.status == 422:
        detail: Any = [{"loc": ["body"], "msg": refusal.message, "type": "value_error"}]
    else:
        detail = refusal.message
    return json.dumps({"detail": detail}).encode()


async def _respond(send: Send, refusal: Refusal) -> None:
    body = refusal_body(refusal)
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
        (b"connection", b"close"),  # do not read the rest of a refused body
        *((name.encode(), value.encode()) for name, value in refusal.headers),
    ]
    await send({"type": "http.response.start", "status": refusal.status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


async def _deny_websocket(scope: Scope, send: Send, refusal: Refusal) -> None:
    if "websocket.http.response" in scope.get("extensions", {}):
        body = refusal_body(refusal)
        headers = [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            *((name.encode(), value.encode()) for name, value in refusal.headers),
        ]
        await send({"type": "websocket.http.response.start", "status": refusal.status, "headers": headers})
        await send({"type": "websocket.http.response.body", "body": body})
    else:
        await send({"type": "websocket.close", "code": 1008, "reason": refusal.message[:120]})
