"""The live session seen from another process: the API's, under ``quadavoid serve``.

``quadavoid serve`` runs in two processes. The live process holds the one
:class:`~quadavoid_app.session.LiveSession`, plays it in real time and draws
it (the viewer); the API's process answers HTTP. They share no interpreter
lock: in one process, parsing, validating and writing the answers of a
hundred requests a second held the lock most of the time, and the viewer's
drawing thread, the session's loop and viser's sending loop each waited
their turn at every frame (the 3D view fell to 18 pose updates a second).

The API stays an adapter on that one session object: :class:`RemoteSession`
has the session's methods that the API calls, and each call runs in the
live process (:class:`SessionHost`), under the session's own lock, and
returns its value (frozen dataclasses and arrays, pickled) or raises its
error. The two processes talk over a Unix socket in a private folder, with
a secret key (:mod:`multiprocessing.connection`); one connection per
calling thread, so that requests in flight at once are answered at once.
While the live process is down (it ended and is being started again), a call
raises :class:`~quadavoid_app.errors.NotReady` (the API answers 503 with
Retry-After) instead of waiting; the next call connects again.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import os
import secrets
import shutil
import socket
import tempfile
import threading
import weakref
from collections.abc import Callable
from multiprocessing import AuthenticationError
from multiprocessing.connection import Client, Connection, Listener, answer_challenge, deliver_challenge
from typing import Any, cast

from .errors import NotReady
from .session.calls import SessionCalls, call_signatures, property_names

__all__ = ["SessionHost", "RemoteSession", "REMOTE_CALLS"]

log = logging.getLogger("quadavoid.session_link")

REMOTE_SIGNATURES = call_signatures()
"""The session's methods another process may call, and their signatures: those of
:class:`~quadavoid_app.session.calls.SessionCalls`."""
REMOTE_CALLS = frozenset(REMOTE_SIGNATURES)
_REMOTE_PROPERTIES = property_names()

LIVE_DOWN = "the live session's process is not answering (it is starting again); try again shortly"
"""What a session call answers (503) while the live process is down."""
LIVE_DOWN_RETRY_S = 2


def _close_quietly(conn: Connection) -> None:
    with contextlib.suppress(OSError):
        conn.close()


def _shut_down(conn: Connection) -> None:
    """Shut an open connection's socket down both ways, leaving its descriptor to its owner."""
    with contextlib.suppress(OSError), socket.socket(fileno=os.dup(conn.fileno())) as sock:
        sock.shutdown(socket.SHUT_RDWR)


class SessionHost:
    """Answers :class:`RemoteSession` calls on ``session``, in threads of this process.

    Args:
        session: The live session.
        address: The socket's path, in a folder private to this user; default one in a new
            temporary folder. A live process started again after a crash listens on the same
            path with the same key, so that the API's process finds it again.
        authkey: The key callers must hold (default: a new random one).
    """

    def __init__(self, session: SessionCalls, address: str | None = None,
                 authkey: bytes | None = None) -> None:
        self._session = session
        self.authkey = authkey if authkey is not None else secrets.token_bytes(32)
        """The key a caller must prove it holds."""
        self._dir: str | None = None
        if address is None:
            self._dir = tempfile.mkdtemp(prefix="quadavoid-")  # private to this user (0700)
            address = os.path.join(self._dir, "session")
        else:
            # left by a live process that was killed: a socket file outlives its process
            with contextlib.suppress(FileNotFoundError):
                os.unlink(address)
        self.address = address
        """The socket's path."""
        # no authkey here: Listener.accept() would check it in the one accepting thread, where a
        # caller that connects and never answers held up every caller after it
        self._listener = Listener(self.address, family="AF_UNIX")
        self._lock = threading.Lock()
        self._connections: set[Connection] = set()
        self._closed = False
        self._thread: threading.Thread | None = None

    def start(self) -> SessionHost:
        """Accept callers from now on (in a background thread)."""
        self._thread = threading.Thread(target=self._accept, name="quadavoid-session-host", daemon=True)
        self._thread.start()
        return self

    def _accept(self) -> None:
        while True:
            try:
                conn = self._listener.accept()
            except OSError:  # closed
                return
            with self._lock:
                if self._closed:
                    conn.close()
                    return
                self._connections.add(conn)
            threading.Thread(target=self._serve, args=(conn,), name="quadavoid-session-call",
                             daemon=True).start()

    def _serve(self, conn: Connection) -> None:
        try:
            try:  # the caller proves it holds the key, and we that we do (as Listener does)
                deliver_challenge(conn, self.authkey)
                answer_challenge(conn, self.authkey)
            except (AuthenticationError, EOFError, OSError):
                return
            while True:
                try:
                    request = conn.recv()
                except (EOFError, OSError):
                    return
                except Exception as exc:  # a message that does not unpickle: it was read whole
                    request = exc
                name = request[0] if isinstance(request, tuple) and len(request) == 3 else None
                try:
                    if not isinstance(name, str):
                        raise TypeError(f"a session call is (name, args, kwargs), not {request!r:.200}")
                    _, args, kwargs = request
                    if name in _REMOTE_PROPERTIES:
                        reply: tuple[bool, Any] = (True, getattr(self._session, name))
                    elif name in REMOTE_CALLS:
                        reply = (True, getattr(self._session, name)(*args, **kwargs))
                    else:
                        raise AttributeError(f"the live session has no remote call {name!r}")
                except Exception as exc:  # the caller raises it
                    reply = (False, exc)
                try:
                    conn.send(reply)
                except (EOFError, OSError):
                    return
                except Exception as exc:  # a value or an error that does not pickle
                    log.exception("session call %s: the answer could not be sent", name)
                    conn.send((False, RuntimeError(f"session call {name}: {exc!r}")))
        finally:
            # this thread alone closes its connection, under the lock that close() shuts the
            # open ones down under: closed from close()'s thread as well, the same descriptor
            # was closed twice (EBADF here), or a descriptor reused meanwhile by another socket
            with self._lock:
                self._connections.discard(conn)
                conn.close()

    def close(self) -> None:
        """Stop answering; callers get a closed connection."""
        with self._lock:
            self._closed = True
            # wakes each serving thread from its recv() with an end of file (closing the
            # descriptor under it would not); each then closes its own connection
            for conn in self._connections:
                _shut_down(conn)
        if self._thread is not None:
            # closing the listener does not wake the thread blocked in accept(): a connection does
            with contextlib.suppress(OSError), socket.socket(socket.AF_UNIX) as wake:
                wake.connect(self.address)
            self._thread.join(timeout=5.0)
        self._listener.close()
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.address)


class _Held:
    """A thread's connection, kept in that thread's local storage only: when the thread ends
    (the request threads come and go), it is collected and its connection closed, so that the
    live process's thread serving it ends too."""

    __slots__ = ("conn", "__weakref__")

    def __init__(self, conn: Connection) -> None:
        self.conn = conn


class RemoteSession:
    """The live session of another process (a :class:`SessionHost`), for the API.

    Has the methods and properties of
    :class:`~quadavoid_app.session.calls.SessionCalls` (made from it below), with the
    same arguments, values and errors; :attr:`calls` is this object typed as one.

    Args:
        address: The host's socket path.
        authkey: The host's key.
    """

    def __init__(self, address: str, authkey: bytes) -> None:
        self._address = address
        self._authkey = authkey
        self._local = threading.local()
        self._lock = threading.Lock()
        self._held: weakref.WeakSet[_Held] = weakref.WeakSet()
        self._closed = False

    @property
    def connections(self) -> int:
        """Connections open now (one per thread that called, while it lives)."""
        with self._lock:
            return len(self._held)

    def _connection(self) -> tuple[_Held, bool]:
        """This thread's connection, and whether it was made just now."""
        held: _Held | None = getattr(self._local, "held", None)
        if held is not None:
            return held, False
        if self._closed:
            raise RuntimeError("the live session's link is closed")
        try:
            conn = Client(self._address, family="AF_UNIX", authkey=self._authkey)
        except (OSError, EOFError):  # no socket, or nobody behind it: the live process is down
            raise NotReady(LIVE_DOWN, retry_after=LIVE_DOWN_RETRY_S) from None
        held = _Held(conn)
        weakref.finalize(held, _close_quietly, held.conn)
        self._local.held = held
        with self._lock:
            self._held.add(held)
        return held, True

    def _call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        while True:
            held, fresh = self._connection()
            try:
                held.conn.send((name, args, kwargs))
                ok, value = held.conn.recv()
            except BaseException as exc:
                # a call cut off midway leaves its answer unread: never reuse the connection
                self._local.held = None
                _close_quietly(held.conn)
                if isinstance(exc, (OSError, EOFError)):
                    if not fresh:
                        # made to a live process that has ended since (and was started again):
                        # once more on a new connection
                        continue
                    raise NotReady(LIVE_DOWN, retry_after=LIVE_DOWN_RETRY_S) from None
                raise
            if ok:
                return value
            raise value

    def close(self) -> None:
        """Close every connection (the threads that made them need not be alive)."""
        with self._lock:
            self._closed = True
            held = list(self._held)
        for h in held:
            _close_quietly(h.conn)

    @property
    def calls(self) -> SessionCalls:
        """This link as the session's calls (made from :class:`SessionCalls` below)."""
        return cast("SessionCalls", self)


def _remote_method(name: str, signature: inspect.Signature) -> Callable[..., Any]:
    def call(self: RemoteSession, *args: Any, **kwargs: Any) -> Any:
        signature.bind(self, *args, **kwargs)  # a wrong argument fails here, as it would there
        return self._call(name, *args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__signature__ = signature  # type: ignore[attr-defined]
    call.__doc__ = f"{name} of the live session, called in its process."
    return call


def _remote_property(name: str) -> property:
    return property(lambda self: self._call(name), doc=f"{name} of the live session, read in its process.")


for _name, _signature in REMOTE_SIGNATURES.items():
    setattr(RemoteSession, _name, _remote_method(_name, _signature))
for _name in _REMOTE_PROPERTIES:
    setattr(RemoteSession, _name, _remote_property(_name))
