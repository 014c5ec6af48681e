"""ASGI middleware in front of the API: the body-size limit and lenient JSON bodies.

:class:`BodyGuard` answers 413 before the app sees a body over the limit,
whether the client announced its length (``Content-Length``) or streams it
(chunked): it reads the body itself, counting bytes, and hands the app the
buffered body. Bodies are small here (a scenario is a few kB), so buffering
costs nothing and the app never reads past the limit.

It also lets ``curl -d '{"name": ...}'`` work: under ``/api/`` a body sent
as form data, plain text or without a content type is read as the JSON it
is (no endpoint takes forms).
"""

from __future__ import annotations

import json
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send

__all__ = ["BodyGuard"]

_LENIENT_TYPES = {b"", b"application/x-www-form-urlencoded", b"text/plain"}
_BODY_METHODS = {"POST", "PUT", "PATCH", "DELETE"}


class BodyGuard:
    """Limit request bodies to ``max_body`` bytes; read lenient bodies under ``api_prefix`` as JSON.

    Args:
        app: The wrapped ASGI app.
        max_body: Largest body accepted in [bytes].
        api_prefix: Paths whose bodies are JSON whatever their content type says.
        drain_factor: An oversized body up to this many times ``max_body`` is
            read and dropped before the 413, so the client, still sending,
            gets the answer rather than a reset connection; a larger one is
            cut off.
    """

    def __init__(self, app: ASGIApp, *, max_body: int, api_prefix: str = "/api/",
                 drain_factor: int = 8) -> None:
        self.app = app
        self.max_body = int(max_body)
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
                    await _drain(receive, self.drain_limit)
                await self._too_large(send)
                return

        chunks: list[bytes] = []
        size = 0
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
        body = b"".join(chunks)

        if (body and scope.get("method") in _BODY_METHODS
                and str(scope.get("path", "")).startswith(self.api_prefix)):
            ctype = (_header(headers, b"content-type") or b"").split(b";")[0].strip().lower()
            if ctype in _LENIENT_TYPES:
                headers = [(k, v) for k, v in headers if k.lower() != b"content-type"]
                headers.append((b"content-type", b"application/json"))
                scope = dict(scope, headers=headers)
                ctype = b"application/json"
            if ctype == b"application/json" or ctype.endswith(b"+json"):
                try:
                    body.decode("utf-8")
                except UnicodeDecodeError:  # FastAPI would say 400 "error parsing the body"
                    await _answer(send, 422, "body: is not valid JSON (not UTF-8 text)")
                    return

        replayed = False

        async def replay() -> Message:
            nonlocal replayed
            if not replayed:
                replayed = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        await self.app(scope, replay, send)

    async def _too_large(self, send: Send) -> None:
        await _answer(send, 413, f"request body is larger than the limit of {self.max_body} bytes",
                      close=True)


async def _answer(send: Send, status: int, detail: str, *, close: bool = False) -> None:
    """A JSON error answer ``{"detail": ...}`` straight from the middleware."""
    raw = json.dumps({"detail": detail}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(raw)).encode())]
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
