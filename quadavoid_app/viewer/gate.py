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
"""

from __future__ import annotations

import asyncio
import json
import logging
import socket
import threading
from urllib.parse import urlsplit

from ..errors import QuadavoidError
from ..security import AccessPolicy

__all__ = ["ViewerGate"]

log = logging.getLogger(__name__)

_MAX_HEAD = 32 * 1024
"""Largest request head read in [bytes]."""
_HEAD_TIMEOUT_S = 10.0
"""Longest wait for a request head in [s]."""
_CHUNK = 1 << 16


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
    """

    def __init__(self, host: str, port: int, backend_port: int, policy: AccessPolicy) -> None:
        self.host = host
        self.backend_port = backend_port
        self.policy = policy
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
                writer.write(f"HTTP/1.1 303 See Other\r\nLocation: {location}\r\nSet-Cookie: {cookie}\r\n"
                             "Cache-Control: no-store\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
                             .encode("latin-1"))
                await writer.drain()
                return
            await self._relay(head, reader, writer)
        except (ConnectionError, asyncio.CancelledError):
            pass
        finally:
            writer.close()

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


def _parse_head(head: bytes) -> tuple[str, str, list[tuple[bytes, bytes]]]:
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


async def _answer(writer: asyncio.StreamWriter, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    extra = "WWW-Authenticate: Bearer\r\n" if status == 401 else ""
    writer.write(f"HTTP/1.1 {status} Refused\r\nContent-Type: application/json\r\n{extra}"
                 f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n".encode("latin-1") + body)
    await writer.drain()
