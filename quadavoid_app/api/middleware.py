"""ASGI middleware in front of the API: who may ask, and what a request body may be.

:class:`SiteGuard` is the server's security model (docs/getting-started.md, "Security"):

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
import json
import re
from collections.abc import Iterable
from itertools import accumulate
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from ..security import AccessPolicy

__all__ = ["BodyGuard", "SiteGuard"]

_BODY_METHODS = {"POST", "PUT", "PATCH", "DELETE"}
_STRINGS = re.compile(r'"(?:[^"\\]|\\.)*"')
_BRACKETS = re.compile(r"[\[\]{}]")
_NESTING_LIMIT = 64
"""Deepest JSON nesting read: deeper is refused before any parser recurses into it."""

class SiteGuard:
    """Apply the server's :class:`~quadavoid_app.security.AccessPolicy` to every request, and
    answer HEAD on GET routes.

    Args:
        app: The wrapped ASGI app.
        policy: The rules (default: loopback names, no token).
    """

    def __init__(self, app: ASGIApp, *, policy: AccessPolicy | None = None) -> None:
        self.app = app
        self.policy = policy or AccessPolicy()

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        method = str(scope.get("method", "GET"))
        query = scope.get("query_string", b"").decode("latin-1")
        problem = self.policy.refusal(method, scope.get("headers", ()), query)
        if problem is not None:
            status, detail = problem
            extra = [(b"www-authenticate", b"Bearer")] if status == 401 else []
            await _answer(send, status, detail, extra=extra)
            return
        redirect = self.policy.cookie_redirect(method, str(scope.get("path", "/")), query)
        if redirect is not None:  # the banner's link: keep the token in a cookie, not in the address
            location, cookie = redirect
            await send({"type": "http.response.start", "status": 303,
                        "headers": [(b"location", location.encode()), (b"set-cookie", cookie.encode()),
                                    (b"content-length", b"0"), (b"cache-control", b"no-store")]})
            await send({"type": "http.response.body", "body": b""})
            return
        if method == "HEAD":
            await self.app(dict(scope, method="GET"), receive, _without_body(send))
            return
        await self.app(scope, receive, send)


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
        api_prefix: Paths whose bodies must be JSON ...
        binary_prefixes: ... except these, which take raw bytes sent as
            ``application/octet-stream`` (mesh files), and nothing else.
        drain_factor: An oversized body up to this many times ``max_body`` is
            read and dropped before the 413, so the client, still sending,
            gets the answer rather than a reset connection; a larger one is
            cut off.
    """

    def __init__(self, app: ASGIApp, *, max_body: int, body_timeout: float = 10.0,
                 api_prefix: str = "/api/", binary_prefixes: tuple[str, ...] = (),
                 drain_factor: int = 8) -> None:
        self.app = app
        self.binary_prefixes = tuple(binary_prefixes)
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
            shown = ctype.decode("latin-1") or "none"
            # raw bytes where a route takes them (it checks them itself), and only there
            path = str(scope.get("path", ""))
            binary = bool(self.binary_prefixes) and path.startswith(self.binary_prefixes)
            is_json = ctype == b"application/json" or ctype.endswith(b"+json")
            if binary and ctype != b"application/octet-stream":
                await _answer(send, 415, "body: must be the file's bytes sent as 'Content-Type: "
                                         f"application/octet-stream' (this one is {shown})")
                return
            if not (binary or is_json):
                await _answer(send, 415, f"body: must be JSON sent as 'Content-Type: application/json' "
                                         f"(this one is {shown})")
                return
            problem = None if binary else _json_problem(body)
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
