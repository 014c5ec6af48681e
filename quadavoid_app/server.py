"""The server: the live session, the 3D viewer and the JSON API (``quadavoid serve``).

:func:`serve` runs two processes. The live process (the one started) builds
the live session and plays it in real time, starts the Viser viewer on it
and answers the session's calls from the other process
(:class:`~quadavoid_app.session_link.SessionHost`). The API's process,
spawned by it, runs uvicorn with the API and landing page on that same
session (:class:`~quadavoid_app.session_link.RemoteSession`), the run store,
the batch jobs and the workers of headless runs, at a lower priority. The
two share no interpreter lock, so that a flood of requests does not take the
viewer's frames: in one process, handling requests held the lock most of
the time under load and the pose updates fell to 18 a second. Ctrl-C or
SIGTERM stops both, and frees both ports; either process ending stops the
other.

:class:`BackgroundServer` runs an app under uvicorn in a thread instead: for
tests, notebooks and scripts that want a real server next to their own code.
"""

from __future__ import annotations

import asyncio
import gc
import logging
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any
from urllib.parse import quote

import uvicorn

from .batch.jobs import DEFAULT_MAX_QUEUED
from .core import Scenario
from .errors import QuadavoidError
from .priority import lower_request_handling
from .security import AccessPolicy, is_loopback

__all__ = ["serve", "BackgroundServer", "DEFAULT_SCENARIO"]

DEFAULT_SCENARIO = "paper-single-left"
"""Flown by the live session when ``serve`` is given no scenario."""

log = logging.getLogger("quadavoid.server")


class _Terminate(BaseException):
    """Raised by our SIGTERM handler to unwind :func:`serve` through its cleanup."""


class _AnnouncingServer(uvicorn.Server):
    """A uvicorn server that prints the addresses once it listens."""

    def __init__(self, config: uvicorn.Config, banner: Callable[[tuple[str, int]], str],
                 on_started: Callable[[], None] = lambda: None) -> None:
        super().__init__(config)
        self._banner = banner
        self._on_started = on_started

    async def startup(self, sockets: Any = None) -> None:
        await super().startup(sockets=sockets)
        if self.started:
            bound = self.servers[0].sockets[0].getsockname()[:2]
            print(self._banner((str(bound[0]), int(bound[1]))), flush=True)
            self._on_started()


def _url(host: str, port: int, path: str = "/") -> str:
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}{path}"


def _banner(name: str, bound: tuple[str, int], viewer_port: int, scheduler: str | None,
            token: str | None) -> str:
    host, port = bound
    viewer_host = host
    if host in ("0.0.0.0", "::"):
        host = viewer_host = socket.gethostname()
    link = f"?token={quote(token)}" if token else ""
    lines = [f"quadavoid: {name}: it starts flying when you open the viewer "
             "(or POST /api/session/play)",
             f"  API and page: {_url(host, port, '/' + link)}   (docs: {_url(host, port, '/docs' + link)})",
             f"  3D viewer:    {_url(viewer_host, viewer_port, '/' + link)}",
             f"  batch jobs:   {'Dask scheduler ' + scheduler if scheduler else 'in-process'}"]
    if bound[0] in ("0.0.0.0", "::"):
        lines.append(f"  listening on every interface ({bound[0]}), port {port} and {viewer_port}")
    if token:
        lines.append("  the links carry the token once; scripts send 'Authorization: Bearer <token>'")
    lines.append("Press Ctrl-C to stop.")
    return "\n".join(lines)


def _own_names() -> list[str]:
    """This machine's names and addresses, which a server on every interface answers to."""
    names = {socket.gethostname(), socket.getfqdn()}
    try:
        names |= {str(info[4][0]) for info in socket.getaddrinfo(socket.gethostname(), None)}
    except OSError:
        pass
    return sorted(n for n in names if n)


def serve(
    scenario: Scenario | str | os.PathLike[str] | None = None,
    *,
    host: str = "127.0.0.1",
    port: int = 8000,
    viser_port: int = 8080,
    scenario_dir: str | os.PathLike[str] | None = None,
    data_dir: str | os.PathLike[str] | None = None,
    scheduler: str | None = None,
    replay: str | None = None,
    token: str | None = None,
    allowed_hosts: Iterable[str] = (),
    max_queued_jobs: int = DEFAULT_MAX_QUEUED,
) -> None:
    """Serve the live session, the viewer and the API until Ctrl-C or SIGTERM.

    Args:
        scenario: A Scenario, a file path or a name in the scenarios folder
            (default :data:`DEFAULT_SCENARIO`).
        host: Interface both servers listen on; 127.0.0.1 keeps them local.
        port: Port of the API and landing page.
        viser_port: Port of the 3D viewer.
        scenario_dir: The user's scenarios folder, listed beside the shipped ones; saves go
            there (default :func:`~quadavoid_app.paths.user_scenario_dir` of ``data_dir``).
        data_dir: The user's data folder: runs and batch jobs (default
            :func:`~quadavoid_app.paths.data_dir`, ``~/.local/share/quadavoid`` on Linux).
        scheduler: Dask scheduler address for batch jobs, kept on ``app.state`` for them.
        replay: Id of a stored run to replay read-only instead of flying ``scenario``.
        token: Secret every request must present (API: ``Authorization: Bearer``;
            viewer and page: the cookie the printed link sets). Required when
            ``host`` is not a loopback address.
        allowed_hosts: Host names to answer to besides the loopback names (and
            ``host``, and this machine's names when ``host`` is a wildcard).
        max_queued_jobs: Batch jobs queued or running at once (429 beyond).

    Raises:
        QuadavoidError: A bad scenario, an unusable data folder, a port in use, or a
            non-loopback ``host`` without a token.
    """
    from .paths import data_dir as default_data_dir
    from .paths import user_scenario_dir
    from .scenario_io import load_scenario, remove_leftover_saves
    from .session import LiveSession
    from .session_link import SessionHost
    from .store import RunStore
    from .viewer.app import Viewer

    if not is_loopback(host) and not token:
        raise QuadavoidError(f"listening on {host} lets other machines reach the server: "
                             "give it a secret with --token (or $QUADAVOID_TOKEN)")
    extra = list(allowed_hosts)
    if host in ("0.0.0.0", "::", ""):
        extra += _own_names()
    policy = AccessPolicy.for_server(host, extra, token)
    _check_port(host, port)
    data = Path(data_dir) if data_dir is not None else default_data_dir()
    folder = Path(scenario_dir) if scenario_dir is not None else user_scenario_dir(data)
    for leftover in remove_leftover_saves(folder):
        log.info("removed %s, left by an interrupted save", leftover)
    if isinstance(scenario, Scenario):
        sc = scenario
    else:
        sc = load_scenario(os.fspath(scenario) if scenario is not None else DEFAULT_SCENARIO, folder)
    store = RunStore.open(data)  # here: an unusable data folder is one clear line before anything starts
    try:
        if replay is not None:
            from .scenario_io import scenario_from_dict

            sc = scenario_from_dict(store.get(replay).scenario)
    finally:
        store.close()  # the API's process keeps its own
    session = LiveSession(sc)
    if replay is not None:
        session.replay(sc, replay)
    viewer = None
    link: SessionHost | None = None
    api: Any = None
    context = multiprocessing.get_context("spawn")  # never a fork of this threaded process
    # the API's process says once that it listens; a pipe, not an Event: an Event's semaphores
    # are left to the resource tracker, which warns, when this process ends at a second Ctrl-C
    started, listening = context.Pipe(duplex=False)
    _honour_ctrl_c()
    old_term = _catch_sigterm()
    try:
        session.start()  # paused at t = 0: the first browser on the viewer starts the flight
        viewer = Viewer(session, host=host, port=viser_port, scenario_dir=folder, autoplay=True,
                        policy=policy)
        viewer.start()
        link = SessionHost(session).start()
        # what exists now lives as long as the server: out of the collector's full passes, which
        # otherwise went over it all and held every thread (the viewer's too) for 100-200 ms
        gc.freeze()
        what = (f"replay of run {replay} ({sc.name}, read-only)" if replay is not None
                else f"live session {sc.name!r}")
        config = _ApiConfig(what=what, host=host, port=port, viewer_url=viewer.url, viewer_port=viewer.port,
                            scenario_dir=folder, data_dir=data, scheduler=scheduler, token=token,
                            policy=policy, max_queued_jobs=max_queued_jobs, link_address=link.address,
                            link_key=link.authkey)
        api = context.Process(target=_api_process, args=(config, listening), name="quadavoid-api")
        api.start()
        api.join()
        if api.exitcode == _EXIT_NO_LISTEN:
            raise QuadavoidError(f"could not listen on {host}:{port} (is the port in use?)")
        if api.exitcode != 0:
            raise QuadavoidError(f"the API's process ended unexpectedly (exit code {api.exitcode})")
    except (KeyboardInterrupt, _Terminate):
        pass
    finally:
        old_int = _quit_at_a_second_signal()
        if api is not None and api.is_alive():
            assert api.pid is not None
            os.kill(api.pid, signal.SIGTERM)  # it stops uvicorn, the batch jobs and the workers
            api.join(30.0)
            if api.is_alive():
                api.kill()
                api.join()
        if viewer is not None:
            try:
                viewer.stop()
            except Exception:  # stopping must go on to the session
                log.exception("viewer did not stop cleanly")
        if link is not None:
            link.close()
        session.stop()
        _restore_signals(old_int, old_term)
        if started.poll():
            print("quadavoid: stopped", flush=True)


_EXIT_NO_LISTEN = 3
"""Exit code of the API's process when it could not listen on its port."""

STOP_GRACE_S = 2
"""Seconds a stop (Ctrl-C, SIGTERM) gives the API's requests in flight to finish [s]; those still
running then are answered 503 (:class:`_AnsweredAtStop`). Unbounded, uvicorn waited for every
one: 6.3 s median under 8 clients of headless runs and downloads (bench_stop.py, 88db9ed), and
for as long as a client kept a request's body coming."""


class _AnsweredAtStop:
    """ASGI wrapper: a request that uvicorn cancels when the stop's grace (:data:`STOP_GRACE_S`)
    is over gets a 503 with a JSON detail, instead of uvicorn's traceback of the cancellation
    and a 500; one whose answer had begun is cut off (the connection closes)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def send_tracked(message: Any) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, send_tracked)
        except asyncio.CancelledError:
            if started:
                return
            body = b'{"detail": "the server is stopping"}'
            await send({"type": "http.response.start", "status": 503,
                        "headers": [(b"content-type", b"application/json"), (b"connection", b"close"),
                                    (b"content-length", str(len(body)).encode())]})
            await send({"type": "http.response.body", "body": body})


@dataclass(frozen=True)
class _ApiConfig:
    """What the API's process is started with (pickled to it)."""

    what: str
    host: str
    port: int
    viewer_url: str
    viewer_port: int
    scenario_dir: Path
    data_dir: Path
    scheduler: str | None
    token: str | None
    policy: AccessPolicy
    max_queued_jobs: int
    link_address: str
    link_key: bytes


def _api_process(config: _ApiConfig, listening: Connection) -> None:
    """The API's process: uvicorn on the live session of the process that started it, until
    SIGTERM, Ctrl-C or the end of that process."""
    from .api import create_app
    from .session import LiveSession
    from .session_link import RemoteSession
    from .store import RunStore

    # a process group of its own (and so of its workers): a Ctrl-C in the terminal reaches the live
    # process only, which stops this one in order; it reached the workers too, which printed
    # tracebacks from wherever it found them (most often still importing)
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    _catch_sigterm()
    session = RemoteSession(config.link_address, config.link_key)
    app = None
    store = None
    try:
        store = RunStore.open(config.data_dir)
        # the API adapts the live session through the link, with LiveSession's methods
        live: LiveSession = session  # type: ignore[assignment]
        app = create_app(live, scenario_dir=config.scenario_dir, store=store,
                         viewer_url=config.viewer_url, scheduler=config.scheduler, policy=config.policy,
                         max_queued_jobs=config.max_queued_jobs)
        threading.Thread(target=_warm_workers_after_session, args=(session, app.state.runner.pool),
                         name="quadavoid-warm-workers", daemon=True).start()
        gc.freeze()
        # uvicorn's loop and the request threads it starts yield the CPU to the live process (the
        # batch jobs' thread and the workers, started above, have lowered themselves further)
        lower_request_handling()
        server = _AnnouncingServer(
            uvicorn.Config(_AnsweredAtStop(app), host=config.host, port=config.port, log_level="warning",
                           access_log=False, timeout_graceful_shutdown=STOP_GRACE_S),
            lambda bound: _banner(config.what, bound, config.viewer_port, config.scheduler, config.token),
            lambda: listening.send(True),
        )

        def stop_with_parent() -> None:
            parent = multiprocessing.parent_process()
            if parent is not None:
                parent.join()
                server.should_exit = True

        threading.Thread(target=stop_with_parent, name="quadavoid-api-parent", daemon=True).start()
        try:
            server.run()
        except SystemExit:
            if not server.started:
                sys.exit(_EXIT_NO_LISTEN)
            raise
        if not server.started:
            sys.exit(_EXIT_NO_LISTEN)
    except (KeyboardInterrupt, _Terminate):
        pass
    except QuadavoidError as exc:
        print(f"quadavoid: error: {exc}", file=sys.stderr, flush=True)
        sys.exit(1)
    finally:
        # stopping now: another signal must not cut the batch jobs and the workers off midway
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        jobs = getattr(app.state, "jobs", None) if app is not None else None
        if jobs is not None:
            jobs.close()
        if app is not None:
            app.state.runner.close()
            app.state.runner.pool.close()  # the worker processes: this server is their only user
        if store is not None:
            store.close()
        session.close()


def _warm_workers_after_session(session: Any, pool: Any) -> None:
    """Start the workers of headless runs, and load the kernel in each, once the live session has
    its own (:meth:`~quadavoid_app.session.LiveSession.warm_up`, which the first flight waits
    for): with a cold cache the three processes compiled the same kernel at once on the 2 cores,
    and the workers then load what the live process compiled. A headless run asked for meanwhile
    starts them itself."""
    try:
        while session.state().warming:
            time.sleep(0.25)
        pool.warm()
    except Exception:  # the server stops meanwhile (the link or the pool closed)
        log.debug("the workers were not warmed", exc_info=True)


def _check_port(host: str, port: int) -> None:
    """Fail early, before starting anything, if ``host:port`` cannot be bound."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise QuadavoidError(f"cannot listen on {host}:{port} ({exc.strerror})") from None
    family, kind, proto, _, address = infos[0]
    with socket.socket(family, kind, proto) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn binds
        try:
            probe.bind(address)
        except OSError as exc:
            raise QuadavoidError(f"could not listen on {host}:{port} ({exc.strerror})") from None


def _honour_ctrl_c() -> None:
    """Ctrl-C stops the server, as its banner says, even if this process was started with SIGINT
    ignored (dispositions survive exec: a parent inside C's ``system()``, or a background job of a
    non-interactive shell, passes it on; CI's served tests inherited it and never stopped)."""
    main = threading.current_thread() is threading.main_thread()
    if main and signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def _catch_sigterm() -> Any:
    """Make SIGTERM unwind like Ctrl-C, so the cleanup runs (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def on_term(signum: int, frame: Any) -> None:
        raise _Terminate()

    return signal.signal(signal.SIGTERM, on_term)


def _quit_at_a_second_signal() -> Any:
    """From here on (stopping), a second Ctrl-C or SIGTERM ends this process at once, quietly.

    Stopping waits for the API's process, the viewer and the session's thread;
    whoever asks twice does not want to wait for them, nor a traceback from
    wherever the interrupt lands. The API's process, told to stop already,
    ends by itself (it also ends with this process). Returns the SIGINT
    handler to restore (main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        return None

    def now(signum: int, frame: Any) -> None:
        print("quadavoid: stopped without waiting for the rest", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(128 + signum)

    signal.signal(signal.SIGTERM, now)
    return signal.signal(signal.SIGINT, now)


def _restore_signals(old_int: Any, old_term: Any) -> None:
    if old_int is not None:
        signal.signal(signal.SIGINT, old_int)
    if old_term is not None:
        signal.signal(signal.SIGTERM, old_term)


class BackgroundServer:
    """An ASGI app under uvicorn in a daemon thread, on a real socket.

    Args:
        app: The ASGI app.
        host: Interface to listen on.
        port: Port; 0 lets the OS choose (read :attr:`port` after :meth:`start`).

    Use as a context manager: ``with BackgroundServer(app) as srv: httpx.get(srv.url + "/api/health")``.
    """

    def __init__(self, app: Any, *, host: str = "127.0.0.1", port: int = 0) -> None:
        self.host = host
        self._server = uvicorn.Server(uvicorn.Config(app, host=host, port=port, log_level="warning",
                                                     access_log=False))
        self._thread: threading.Thread | None = None
        self.port = port

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self, timeout: float = 10.0) -> BackgroundServer:
        """Start listening; returns once the socket is bound."""
        self._thread = threading.Thread(target=self._server.run, name="quadavoid-uvicorn", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout
        while not self._server.started and time.monotonic() < deadline:
            if not self._thread.is_alive():
                raise QuadavoidError(f"could not listen on {self.host}:{self.port}")
            time.sleep(0.01)
        if not self._server.started:
            self.stop()
            raise QuadavoidError("the server did not start in time")
        self.port = self._server.servers[0].sockets[0].getsockname()[1]
        return self

    def stop(self, timeout: float = 10.0) -> None:
        """Stop serving and wait for the thread; the port is free afterwards."""
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None

    def __enter__(self) -> BackgroundServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
