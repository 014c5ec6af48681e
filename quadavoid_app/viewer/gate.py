"""The viewer's front door: a small TCP relay that checks each connection before viser sees it.

Viser serves its page and its websocket itself and offers no hook to look at
a request's ``Host`` or ``Origin``. So viser listens on an ephemeral loopback
port only this process knows, and :class:`ViewerGate` owns the public port:
it reads the head of each incoming request, applies the server's
:class:`~quadavoid_app.security.AccessPolicy` (its own host names; a
websocket only from its own origin; the token, when there is one), answers a
refusal itself, and otherwise relays the bytes both ways untouched.

Checking the first request of a connection is enough: viser's server (the
``websockets`` library) answers one HTTP request per connection and closes
it, or upgrades it to the websocket. The gate binds its port itself and
never moves to another one, so a busy port is one clear error at start.

A few requests the gate answers itself, after the same checks:

- ``/favicon.ico``: quadavoid's icon, the very file the API port serves;
- ``POST /quadavoid/key`` with ``{"key": "Escape"}``: a key pressed in the
  page, which viser does not send to the server (the viewer gives the gate
  the keys it answers and what each does);
- the page itself (``GET /``): viser's page with a small script of ours
  added to its head, which reports those keys to that endpoint, and a link
  to the icon.
"""

from __future__ import annotations

import asyncio
import http
import json
import logging
import socket
import threading
from collections.abc import Callable, Mapping
from functools import lru_cache
from pathlib import Path
from urllib.parse import urlsplit

from ..errors import QuadavoidError
from ..paths import static_dir
from ..security import AccessPolicy, header

__all__ = ["KEY_PATH", "PAGE_SCRIPT", "ViewerGate"]

log = logging.getLogger(__name__)

_MAX_HEAD = 32 * 1024
"""Largest request head read in [bytes]."""
_HEAD_TIMEOUT_S = 10.0
"""Longest wait for a request head in [s]."""
_CHUNK = 1 << 16
_MAX_KEY_BODY = 1024
"""Largest body of a key report in [bytes]."""
_MAX_PAGE = 64 * 1024 * 1024
"""Largest page read from viser to add the script to in [bytes]."""

KEY_PATH = "/quadavoid/key"
"""Where the page reports a key press (POST, JSON ``{"key": "Escape"}``)."""
PAGE_SCRIPT = """<link rel="icon" href="/favicon.ico">
<script>
/* quadavoid: viser sends the server no key presses; report the ones the viewer answers. */
(() => {
  const KEYS = new Set(%(keys)s);
  const typing = (el) => el instanceof HTMLElement &&
    (el.isContentEditable || ["INPUT", "TEXTAREA", "SELECT"].includes(el.tagName));
  window.addEventListener("keydown", (event) => {
    if (!KEYS.has(event.key) || event.repeat || event.defaultPrevented || typing(event.target)) return;
    fetch("%(path)s", {method: "POST", credentials: "same-origin",
                       headers: {"Content-Type": "application/json"},
                       body: JSON.stringify({key: event.key})}).catch(() => {});
  });
})();
</script>
"""
"""What the gate adds to the head of viser's page (``%%(keys)s`` and ``%%(path)s`` filled in)."""


def bind(host: str, port: int) -> socket.socket:
    """A listening TCP socket on ``host:port``, or one clear error if it cannot be had."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise QuadavoidError(f"cannot listen on {host}:{port} ({exc.strerror})") from None
    family, kind, proto, _, address = infos[0]
    sock = socket.socket(family, kind, proto)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
        sock.listen(128)
    except OSError as exc:
        sock.close()
        raise QuadavoidError(f"could not listen on {host}:{port} for the 3D viewer ({exc.strerror}): "
                             "choose another port with --viser-port") from None
    sock.setblocking(False)
    return sock


class ViewerGate:
    """Accept connections on ``host:port``, check them, relay the good ones to ``backend_port``.

    Args:
        host: Interface of the public port.
        port: The public port; 0 lets the OS choose (read :attr:`port` after :meth:`start`).
        backend_port: Viser's port on 127.0.0.1.
        policy: Who may connect.
        keys: The keys the page reports (``event.key`` names) and what each does;
            called on the gate's thread, so they must be quick.
    """

    def __init__(self, host: str, port: int, backend_port: int, policy: AccessPolicy,
                 keys: Mapping[str, Callable[[], None]] | None = None) -> None:
        self.host = host
        self.backend_port = backend_port
        self.policy = policy
        self.keys = dict(keys or {})
        self._sock = bind(host, port)
        self.port: int = self._sock.getsockname()[1]
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._stopped: asyncio.Event | None = None

    def start(self) -> ViewerGate:
        """Serve in a daemon thread; returns once it accepts connections."""
        self._thread = threading.Thread(target=self._run, name="quadavoid-viewer-gate", daemon=True)
        self._thread.start()
        self._ready.wait(10.0)
        return self

    def stop(self) -> None:
        """Stop accepting, drop open relays, free the port."""
        loop, stopped = self._loop, self._stopped
        if loop is not None and stopped is not None and loop.is_running():
            loop.call_soon_threadsafe(stopped.set)
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None
        self._sock.close()

    def _run(self) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            loop.run_until_complete(self._serve())
        finally:
            loop.close()

    async def _serve(self) -> None:
        self._stopped = asyncio.Event()
        server = await asyncio.start_server(self._handle, sock=self._sock)
        self._ready.set()
        async with server:
            await self._stopped.wait()
            server.close()
            relays = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in relays:
                task.cancel()
            await asyncio.gather(*relays, return_exceptions=True)  # their sockets close on this loop

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            try:
                head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), _HEAD_TIMEOUT_S)
            except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError, ConnectionError):
                return
            if len(head) > _MAX_HEAD:
                await _answer(writer, 431, "request head too large")
                return
            method, target, headers = _parse_head(head)
            parts = urlsplit(target)
            problem = self.policy.refusal(method, headers, parts.query)
            if problem is not None:
                await _answer(writer, *problem)
                return
            redirect = self.policy.cookie_redirect(method, parts.path, parts.query)
            if redirect is not None:
                location, cookie = redirect
                await _respond(writer, 303, b"", [("Location", location), ("Set-Cookie", cookie),
                                                  ("Cache-Control", "no-store")])
                return
            path = parts.path
            upgrade = any(k == b"upgrade" and v.lower() == b"websocket" for k, v in headers)
            if path == "/favicon.ico":
                await _favicon(method, writer)
            elif path == KEY_PATH:
                await self._key(method, headers, reader, writer)
            elif method == "GET" and path in ("", "/", "/index.html") and not upgrade:
                await self._page(head, writer)
            else:
                await self._relay(head, reader, writer)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            writer.close()

    async def _key(self, method: str, headers: list[tuple[bytes, bytes]], reader: asyncio.StreamReader,
                   writer: asyncio.StreamWriter) -> None:
        """A key pressed in the page: do what the viewer said it means."""
        if method != "POST":
            await _answer(writer, 405, f"{KEY_PATH} takes POST with {{\"key\": \"Escape\"}}", allow="POST")
            return
        try:
            length = int(header(headers, b"content-length") or "")
        except ValueError:
            await _answer(writer, 411, "send the body with a Content-Length")
            return
        if not 0 <= length <= _MAX_KEY_BODY:
            await _answer(writer, 413, f"a key report is at most {_MAX_KEY_BODY} bytes")
            return
        try:
            body = await asyncio.wait_for(reader.readexactly(length), _HEAD_TIMEOUT_S)
        except (asyncio.IncompleteReadError, TimeoutError):
            await _answer(writer, 408, "the body did not arrive")
            return
        try:
            report = json.loads(body)
        except ValueError:
            await _answer(writer, 400, 'the body is not JSON: send {"key": "Escape"}')
            return
        if not isinstance(report, dict) or "key" not in report:
            await _answer(writer, 400, 'key: missing: send {"key": "Escape"}')
            return
        key = report["key"]
        action = self.keys.get(key) if isinstance(key, str) else None
        if action is None:
            known = ", ".join(sorted(self.keys)) or "none"
            await _answer(writer, 400, f"key: {key!r} is not a key the viewer answers ({known})")
            return
        action()
        await _respond(writer, 204, b"", [])

    async def _page(self, head: bytes, writer: asyncio.StreamWriter) -> None:
        """Viser's page, with our script added to its head."""
        # Asked for uncompressed, so that the script can be added to the bytes as they are.
        lines = [ln for ln in head.split(b"\r\n") if not ln.lower().startswith(b"accept-encoding:")]
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.backend_port)
        except OSError:
            await _answer(writer, 502, "the 3D viewer is not running")
            return
        try:
            up_writer.write(b"\r\n".join(lines))
            await up_writer.drain()
            answer = await asyncio.wait_for(up_reader.readuntil(b"\r\n\r\n"), _HEAD_TIMEOUT_S)
            _, status, fields = _parse_head(answer)
            length = int(header(fields, b"content-length") or -1)
            if not (status.isdigit() and 0 <= length <= _MAX_PAGE):
                raise ValueError(f"page length {length}")
            body = await asyncio.wait_for(up_reader.readexactly(length), 60.0)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError, ValueError) as exc:
            log.warning("viewer page not relayed: %s", exc)
            await _answer(writer, 502, "the 3D viewer did not send its page")
            return
        finally:
            up_writer.close()
        at = body.find(b"</head>")
        if status == "200" and at >= 0:
            body = body[:at] + self._script() + body[at:]
        keep = [(k.decode("latin-1"), v.decode("latin-1")) for k, v in fields
                if k not in (b"content-length", b"connection")]
        await _respond(writer, int(status), body, keep)

    def _script(self) -> bytes:
        return (PAGE_SCRIPT % {"keys": json.dumps(sorted(self.keys)), "path": KEY_PATH}).encode()

    async def _relay(self, head: bytes, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            up_reader, up_writer = await asyncio.open_connection("127.0.0.1", self.backend_port)
        except OSError:
            await _answer(writer, 502, "the 3D viewer is not running")
            return
        _no_delay(writer)
        _no_delay(up_writer)
        up_writer.write(head)
        try:
            await asyncio.gather(_pipe(reader, up_writer), _pipe(up_reader, writer))
        finally:
            up_writer.close()


def _no_delay(writer: asyncio.StreamWriter) -> None:
    sock = writer.get_extra_info("socket")
    if sock is not None:
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


async def _pipe(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
    try:
        while data := await reader.read(_CHUNK):
            writer.write(data)
            await writer.drain()
    except ConnectionError:
        pass
    finally:
        if writer.can_write_eof():
            try:
                writer.write_eof()
            except OSError:
                pass


@lru_cache(maxsize=1)
def _icon() -> bytes | None:
    """quadavoid's icon, from the files the API port serves too (None if it is missing)."""
    path = Path(static_dir()) / "favicon.ico"
    return path.read_bytes() if path.is_file() else None


async def _favicon(method: str, writer: asyncio.StreamWriter) -> None:
    if method not in ("GET", "HEAD"):
        await _answer(writer, 405, "/favicon.ico takes GET", allow="GET, HEAD")
        return
    icon = _icon()
    if icon is None:
        await _answer(writer, 404, "favicon.ico not found")
        return
    headers = [("Content-Type", "image/x-icon"), ("Cache-Control", "public, max-age=86400")]
    await _respond(writer, 200, icon, headers, head_only=method == "HEAD")


def _parse_head(head: bytes) -> tuple[str, str, list[tuple[bytes, bytes]]]:
    """(method, target, headers) of a request head, or (version, status, headers) of a response's;
    header names in lower case."""
    lines = head.split(b"\r\n")
    request = lines[0].decode("latin-1").split(" ")
    method = request[0] if request else ""
    target = request[1] if len(request) > 1 else "/"
    headers = []
    for line in lines[1:]:
        name, sep, value = line.partition(b":")
        if sep:
            headers.append((name.strip().lower(), value.strip()))
    return method, target, headers


async def _respond(writer: asyncio.StreamWriter, status: int, body: bytes, headers: list[tuple[str, str]],
                   *, head_only: bool = False) -> None:
    """Write one whole response and let the connection close."""
    lines = [f"HTTP/1.1 {status} {http.HTTPStatus(status).phrase}"]
    lines += [f"{k}: {v}" for k, v in headers]
    lines += [f"Content-Length: {len(body)}", "Connection: close", "", ""]
    writer.write("\r\n".join(lines).encode("latin-1") + (b"" if head_only else body))
    await writer.drain()


async def _answer(writer: asyncio.StreamWriter, status: int, detail: str, *,
                  allow: str | None = None) -> None:
    """A refusal or error, as JSON ``{"detail": ...}`` like the API's."""
    headers = [("Content-Type", "application/json")]
    if status == 401:
        headers.append(("WWW-Authenticate", "Bearer"))
    if allow is not None:
        headers.append(("Allow", allow))
    await _respond(writer, status, json.dumps({"detail": detail}).encode(), headers)
