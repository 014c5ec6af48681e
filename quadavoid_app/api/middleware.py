"""ASGI middleware in front of the API: who may ask, and what a request body may be.

:class:`SiteGuard` is the server's security model (README, "Security"):

- the ``Host`` header must be one of the server's own names (loopback names
  by default, more by configuration), which defeats DNS rebinding;
- a state-changing request (POST, PUT, PATCH, DELETE) carrying an
  ``Origin`` must come from the server's own origin, so a page on another
  site (or another local port) cannot drive the session or start runs;
- with a token, every request needs ``Authorization: Bearer <token>`` or
  the cookie that ``?token=<token>`` sets (the link the banner prints);
- HEAD is answered on every GET route, as GET without the body.

:class:`BodyGuard` bounds request bodies: 413 over the size limit (whether
the client announced its length or streams it: it reads the body itself,
counting bytes, and hands the app the buffered body; bodies are small here),
408 for a body that does not arrive within the timeout, 415 for a body
under ``/api/`` that is not ``application/json``, and 422 for JSON nested
too deeply to parse.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import re
from itertools import accumulate
from collections.abc import Iterable
from http.cookies import SimpleCookie
from typing import Any
from urllib.parse import parse_qsl, urlencode

from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["BodyGuard", "SiteGuard", "LOOPBACK_HOSTS", "TOKEN_COOKIE", "host_name", "is_loopback",
           "token_matches"]

_BODY_METHODS = {"POST", "PUT", "PATCH", "DELETE"}
_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKETS = re.compile(r"[\[\]{}]")
_NESTING_LIMIT = 64
"""Deepest JSON nesting read: deeper is refused before any parser recurses into it."""

LOOPBACK_HOSTS = frozenset({"localhost", "127.0.0.1", "::1"})
"""The names a local server answers to."""
TOKEN_COOKIE = "quadavoid_token"
"""The cookie that carries the token for browsers (set by ``?token=``)."""


def host_name(host: str) -> str:
    """The name part of a ``Host`` header or ``host:port`` string, lower case (IPv6 unbracketed)."""
    host = host.strip().lower()
    if host.startswith("["):  # [::1]:8000
        return host[1:host.find("]")] if "]" in host else host
    if host.count(":") == 1:
        host = host.split(":", 1)[0]
    return host.rstrip(".")


def is_loopback(host: str) -> bool:
    """Is ``host`` (a name or address) one only this machine can reach?"""
    import ipaddress

    name = host_name(host)
    if name == "localhost":
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


def token_matches(given: str | None, token: str) -> bool:
    """Constant-time comparison of a presented token with the server's."""
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


def request_token(headers: Iterable[tuple[bytes, bytes]]) -> str | None:
    """The token a request presents: its ``Authorization: Bearer`` or its cookie."""
    cookie: str | None = None
    for k, v in headers:
        k = k.lower()
        if k == b"authorization":
            scheme, _, value = v.decode("latin-1").partition(" ")
            if scheme.lower() == "bearer":
                return value.strip()
        elif k == b"cookie":
            jar: SimpleCookie = SimpleCookie()
            try:
                jar.load(v.decode("latin-1"))
            except Exception:  # noqa: BLE001 - a malformed cookie header is no token
                continue
            if TOKEN_COOKIE in jar:
                cookie = jar[TOKEN_COOKIE].value
    return cookie


class SiteGuard:
    """Refuse foreign ``Host`` names, cross-origin writes and (with a token) strangers.

    Args:
        app: The wrapped ASGI app.
        allowed_hosts: Names the server answers to (default :data:`LOOPBACK_HOSTS`);
            ``"*"`` turns the check off.
        token: When set, the secret every request must present.
    """

    def __init__(self, app: ASGIApp, *, allowed_hosts: Iterable[str] | None = None,
                 token: str | None = None) -> None:
        self.app = app
        hosts = {host_name(h) for h in (allowed_hosts if allowed_hosts is not None else LOOPBACK_HOSTS)}
        self.any_host = "*" in hosts
        self.allowed_hosts = frozenset(hosts - {"*"})
        self.token = token or None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers: list[tuple[bytes, bytes]] = list(scope.get("headers", ()))
        problem = self.refusal(scope.get("method", "GET"), headers)
        if problem is not None:
            status, detail = problem
            await _answer(send, status, detail, extra=[(b"www-authenticate", b"Bearer")] if status == 401 else ())
            return
        if self.token is not None and scope["type"] == "http" and scope.get("method") == "GET":
            given = dict(parse_qsl(scope.get("query_string", b"").decode("latin-1"))).get("token")
            if given is not None:  # the banner's link: keep the token in a cookie, drop it from the address
                await self._set_cookie(scope, send)
                return
        if scope["type"] == "http" and scope.get("method") == "HEAD":
            await self.app(dict(scope, method="GET"), receive, _without_body(send))
            return
        await self.app(scope, receive, send)

    def refusal(self, method: str, headers: list[tuple[bytes, bytes]], *,
                query: bytes = b"") -> tuple[int, str] | None:
        """Why a request must be refused, as (status, detail); None if it may pass."""
        host = (_header(headers, b"host") or b"").decode("latin-1")
        if not self.any_host and host_name(host) not in self.allowed_hosts:
            return 400, (
                f"this server does not answer to the host name {host_name(host)!r}; "
                "start it with --allowed-host to add one")
        origin = _header(headers, b"origin")
        if origin is not None and (method in _BODY_METHODS or method == "GET" and _is_upgrade(headers)):
            if origin.decode("latin-1").lower() not in (f"http://{host.lower()}", f"https://{host.lower()}"):
                return 403, f"requests from the page at {origin.decode('latin-1')!r} are refused: " \
                            "only this server's own pages may change its state"
        if self.token is not None:
            given = request_token(headers)
            if given is None and query:
                given = dict(parse_qsl(query.decode("latin-1"))).get("token")
            if not token_matches(given, self.token):
                return 401, ("this server wants its token: open the link it printed at start, "
                             "or send 'Authorization: Bearer <token>'")
        return None

    async def _set_cookie(self, scope: Scope, send: Send) -> None:
        rest = [(k, v) for k, v in parse_qsl(scope.get("query_string", b"").decode("latin-1")) if k != "token"]
        location = str(scope.get("path", "/")) + (f"?{urlencode(rest)}" if rest else "")
        cookie = f"{TOKEN_COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict"
        await send({"type": "http.response.start", "status": 303,
                    "headers": [(b"location", location.encode()), (b"set-cookie", cookie.encode()),
                                (b"content-length", b"0"), (b"cache-control", b"no-store")]})
        await send({"type": "http.response.body", "body": b""})


def _is_upgrade(headers: list[tuple[bytes, bytes]]) -> bool:
    return (_header(headers, b"upgrade") or b"").lower() == b"websocket"


def _without_body(send: Send) -> Send:
    async def head_send(message: Message) -> None:
        if message["type"] == "http.response.body":
            if message.get("more_body", False):
                return
            message = {"type": "http.response.body", "body": b""}
        await send(message)

    return head_send


class BodyGuard:
    """Bound request bodies: size (413), time (408), type under ``api_prefix`` (415), nesting (422).

    Args:
        app: The wrapped ASGI app.
        max_body: Largest body accepted in [bytes].
        body_timeout: Longest wait for the whole body in [s].
        api_prefix: Paths whose bodies must be JSON.
        drain_factor: An oversized body up to this many times ``max_body`` is
            read and dropped before the 413, so the client, still sending,
            gets the answer rather than a reset connection; a larger one is
            cut off.
    """

    def __init__(self, app: ASGIApp, *, max_body: int, body_timeout: float = 10.0,
                 api_prefix: str = "/api/", drain_factor: int = 8) -> None:
        self.app = app
        self.max_body = int(max_body)
        self.body_timeout = float(body_timeout)
        self.api_prefix = api_prefix
        self.drain_limit = max(self.max_body * drain_factor, 1 << 20)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers: list[tuple[bytes, bytes]] = list(scope.get("headers", ()))
        declared = _header(headers, b"content-length")
        if declared is not None:
            try:
                length = int(declared)
            except ValueError:
                length = -1
            if length > self.max_body:
                if length <= self.drain_limit:
                    await self._drain(receive, self.drain_limit)
                await self._too_large(send)
                return

        chunks: list[bytes] = []
        size = 0
        try:
            async with asyncio.timeout(self.body_timeout):
                while True:
                    message = await receive()
                    if message["type"] == "http.disconnect":
                        return
                    chunk = message.get("body", b"")
                    size += len(chunk)
                    if size > self.max_body:
                        if message.get("more_body", False):
                            await _drain(receive, self.drain_limit - size)
                        await self._too_large(send)
                        return
                    chunks.append(chunk)
                    if not message.get("more_body", False):
                        break
        except TimeoutError:
            await _answer(send, 408, f"the request body did not arrive within {self.body_timeout:g} s",
                          close=True)
            return
        body = b"".join(chunks)

        if (body and scope.get("method") in _BODY_METHODS
                and str(scope.get("path", "")).startswith(self.api_prefix)):
            ctype = (_header(headers, b"content-type") or b"").split(b";")[0].strip().lower()
            if ctype != b"application/json" and not ctype.endswith(b"+json"):
                shown = ctype.decode("latin-1") or "none"
                await _answer(send, 415, f"body: must be JSON sent as 'Content-Type: application/json' "
                                         f"(this one is {shown})")
                return
            problem = _json_problem(body)
            if problem is not None:
                await _answer(send, 422, problem)
                return

        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _drain(self, receive: Receive, budget: int) -> None:
        try:
            async with asyncio.timeout(self.body_timeout):
                await _drain(receive, budget)
        except TimeoutError:
            pass

    async def _too_large(self, send: Send) -> None:
        await _answer(send, 413, f"request body is larger than the limit of {self.max_body} bytes",
                      close=True)


def _json_problem(body: bytes) -> str | None:
    """Why a JSON body cannot be read at all (not UTF-8, nested too deeply), or None."""
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:  # FastAPI would say 400 "error parsing the body"
        return "body: is not valid JSON (not UTF-8 text)"
    if text.count("[") + text.count("{") > _NESTING_LIMIT and _nesting(text) > _NESTING_LIMIT:
        return f"body: JSON nested more than {_NESTING_LIMIT} levels deep"
    return None


def _nesting(text: str) -> int:
    """Deepest bracket nesting of a JSON text, brackets inside strings not counted."""
    steps = (1 if b in "[{" else -1 for b in _BRACKETS.findall(_STRINGS.sub("", text)))
    return max(accumulate(steps), default=0)


async def _answer(send: Send, status: int, detail: str, *, close: bool = False,
                  extra: Iterable[tuple[bytes, bytes]] = ()) -> None:
    """A JSON error answer ``{"detail": ...}`` straight from the middleware."""
    raw = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(raw)).encode()),
               *extra]
    if close:
        headers.append((b"connection", b"close"))
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": raw})


def _header(headers: list[tuple[bytes, bytes]], name: bytes) -> bytes | None:
    for k, v in headers:
        if k.lower() == name:
            return v
    return None


async def _drain(receive: Receive, budget: int) -> None:
    """Read and drop the rest of a body, at most ``budget`` bytes."""
    seen = 0
    while seen <= budget:
        message: dict[str, Any] = dict(await receive())
        if message["type"] != "http.request":
            return
        seen += len(message.get("body", b""))
        if not message.get("more_body", False):
            return
