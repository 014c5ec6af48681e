"""The server: the live session, the 3D viewer and the JSON API (``quadavoid serve``).

:func:`serve` is a supervisor over two processes (docs/server.md). The live
process builds the live session and plays it in real time, starts the Viser
viewer on it and answers the session's calls from the other process
(:class:`~quadavoid_app.session_link.SessionHost`). The API's process runs
uvicorn with the API and landing page on that same session
(:class:`~quadavoid_app.session_link.RemoteSession`), the run store, the
batch jobs and the workers of headless runs, at a lower priority. The two
share no interpreter lock, so that a flood of requests does not take the
viewer's frames: in one process, handling requests held the lock most of
the time under load and the pose updates fell to 18 a second.

The supervisor starts again a process that ends without being asked: the
live one with the scene it last had (kept in a private folder at every
edit), the API's from a spare that has done its imports (its batch jobs are
marked interrupted, resumable); it says so on stderr and in a status file
``GET /api/health`` shows. The workers end with the API's process, and both
processes with the supervisor, however it ends. Ctrl-C or SIGTERM stops them
in order and frees both ports.

:class:`BackgroundServer` runs an app under uvicorn in a thread instead: for
tests, notebooks and scripts that want a real server next to their own code.
"""

from __future__ import annotations

import asyncio
import contextlib
import gc
import json
import logging
import multiprocessing
import os
import secrets
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as mp_wait
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

import uvicorn

from .batch.jobs import DEFAULT_MAX_QUEUED
from .core import Scenario
from .errors import QuadavoidError
from .priority import lower_request_handling
from .security import AccessPolicy, is_loopback

if TYPE_CHECKING:
    from .session.calls import SessionCalls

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


BATCH_WHERE = "in a process of their own, on every core, at a lower priority"
"""Where the server flies batch jobs, as its banner says."""
BATCH_WHERE_DASK = "sent to the Dask scheduler {} (from a process of their own)"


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
             f"  batch jobs:   {BATCH_WHERE_DASK.format(scheduler) if scheduler else BATCH_WHERE}"]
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
        QuadavoidError: A bad scenario, an unusable data folder, a port in use, a
            non-loopback ``host`` without a token, or a process that keeps ending.
    """
    from .paths import data_dir as default_data_dir
    from .paths import user_scenario_dir
    from .scenario_io import load_scenario, remove_leftover_saves
    from .store import RunStore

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
    # private to this user (0700): the link's socket, the live scene kept for a restart, the status
    runtime = Path(tempfile.mkdtemp(prefix="quadavoid-"))
    what = (f"replay of run {replay} ({sc.name}, read-only)" if replay is not None
            else f"live session {sc.name!r}")
    key = secrets.token_bytes(32)
    live = _LiveConfig(scenario=sc, replay=replay, host=host, viser_port=viser_port, scenario_dir=folder,
                       policy=policy, link_address=str(runtime / "session"), link_key=key,
                       scene_file=runtime / "scene.json")
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host  # as Viewer.url
    api = _ApiConfig(what=what, host=host, port=port, viewer_url=f"http://{shown}:{viser_port}",
                     viewer_port=viser_port, scenario_dir=folder, data_dir=data, scheduler=scheduler,
                     token=token, policy=policy, max_queued_jobs=max_queued_jobs,
                     link_address=live.link_address, link_key=key, status_file=runtime / "status.json")
    supervisor = _Supervisor(live, api)
    _honour_ctrl_c()
    old_term = _catch_sigterm()
    try:
        supervisor.run()
    except (KeyboardInterrupt, _Terminate):
        pass
    finally:
        old_int = _quit_at_a_second_signal()
        supervisor.stop()
        shutil.rmtree(runtime, ignore_errors=True)
        _restore_signals(old_int, old_term)
        if supervisor.listened:
            print("quadavoid: stopped", flush=True)


RESTART_WINDOW_S = 60.0
"""A process that ends :data:`MAX_RESTARTS` times within this many seconds is not started again [s]."""
MAX_RESTARTS = 5
LIVE_START_TIMEOUT_S = 120.0
"""Longest wait for a live process to have its viewer and link up [s] (imports on a loaded machine)."""


def _wake(spare: tuple[Any, Connection, Connection] | None) -> tuple[Any, Connection] | None:
    """Tell a waiting spare (process, the pipe it speaks on, the pipe it waits on) to start;
    (process, the pipe it speaks on), or None if there is none or it has ended."""
    if spare is None:
        return None
    proc, said, go = spare
    try:
        if proc.is_alive():
            go.send(True)
            return proc, said
    except OSError:  # it ended just now
        pass
    finally:
        go.close()
    said.close()
    return None


def _how_it_ended(exitcode: int | None) -> str:
    if exitcode is None:
        return "still running"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


class _Supervisor:
    """Starts the live process and the API's process, starts again the one that ends, and stops
    both. What it sees goes to stderr (one line per restart) and to a small status file that the
    API's ``GET /api/health`` shows (``processes``)."""

    def __init__(self, live: _LiveConfig, api: _ApiConfig) -> None:
        self._context = multiprocessing.get_context("spawn")  # never a fork of a threaded process
        self._live_config = live
        self._api_config = api
        self._live: Any = None
        self._api: Any = None
        self._listening: Connection | None = None
        self._spare: tuple[Any, Connection, Connection] | None = None
        self._live_spare: tuple[Any, Connection, Connection] | None = None
        self._live_warm: Connection | None = None
        self.listened = False
        """The API's process has listened at least once (the server was up)."""
        self._status: dict[str, dict[str, Any]] = {
            name: {"pid": None, "restarts": 0, "last_exit": None, "last_restart": None}
            for name in ("live", "api")}
        self._ends: dict[str, list[float]] = {"live": [], "api": []}

    # --- the two processes ---------------------------------------------------------

    def _spawn_live(self, go: Connection | None) -> tuple[Any, Connection]:
        ready, tell = self._context.Pipe(duplex=False)
        proc = self._context.Process(target=_live_process, args=(self._live_config, tell, go),
                                     name="quadavoid-live")
        proc.start()
        tell.close()
        if go is not None:
            go.close()
        return proc, ready

    def _start_live(self, restarted: bool) -> None:
        """Start the live process and wait until its viewer listens and its link answers: the
        spare if one waits (imported, its kernel loaded: it serves within a second or two, where
        a new process took 18 s of imports and kernel loading on a loaded machine), else a new
        one."""
        if self._live_warm is not None:
            self._live_warm.close()
            self._live_warm = None
        woken = _wake(self._live_spare)
        self._live_spare = None
        proc, ready = woken if woken is not None else self._spawn_live(None)
        self._live = proc
        self._note_started("live", proc.pid)
        if not ready.poll(LIVE_START_TIMEOUT_S):
            ready.close()
            raise QuadavoidError("the live process did not start in time")
        try:
            kind, message = ready.recv()
        except EOFError:  # it ended before saying anything
            ready.close()
            proc.join(5.0)
            raise QuadavoidError(f"the live process ended at its start ({_how_it_ended(proc.exitcode)})") \
                from None
        if kind != "ok":
            ready.close()
            proc.join(10.0)
            raise QuadavoidError(message)
        self._live_warm = ready  # says "warm" once its session has the kernel: then a spare starts

    def _start_live_spare(self) -> None:
        """A second live process, imported and its kernel loaded, waiting, for when the live one
        ends. Started once the live one has its kernel: with a cold cache two would compile it at
        once on the same cores."""
        if self._live_spare is not None and self._live_spare[0].is_alive():
            return
        wait_here, go = self._context.Pipe(duplex=False)
        proc, ready = self._spawn_live(wait_here)
        self._live_spare = (proc, ready, go)

    def _spawn_api(self, restarted: bool, go: Connection | None) -> tuple[Any, Connection]:
        listening, tell = self._context.Pipe(duplex=False)
        config = replace(self._api_config, restarted=restarted)
        proc = self._context.Process(target=_api_process, args=(config, tell, go), name="quadavoid-api")
        proc.start()
        tell.close()
        if go is not None:
            go.close()
        return proc, listening

    def _start_api(self, restarted: bool) -> None:
        """Start the API's process: the spare if one waits (its imports done: it listens within a
        second, where a new process took 14 s of imports on a loaded machine), else a new one."""
        woken = _wake(self._spare)
        self._spare = None
        if self._listening is not None:
            self._listening.close()
        self._api, self._listening = woken if woken is not None else self._spawn_api(restarted, None)
        self._note_started("api", self._api.pid)

    def _start_spare(self) -> None:
        """A second API process, imported and waiting, for when the one answering ends."""
        if self._spare is not None and self._spare[0].is_alive():
            return
        wait_here, go = self._context.Pipe(duplex=False)
        proc, listening = self._spawn_api(True, wait_here)
        self._spare = (proc, listening, go)

    def _note_started(self, name: str, pid: int | None) -> None:
        self._status[name]["pid"] = pid
        self._write_status()

    def _write_status(self) -> None:
        from .scenario_io import write_atomically

        try:
            write_atomically(self._api_config.status_file, json.dumps(self._status).encode())
        except OSError:  # the status is shown, not needed
            log.debug("the status file could not be written", exc_info=True)

    def _ended(self, name: str, proc: Any) -> None:
        """``proc`` ended without being asked: say so, and start it again (or give up)."""
        proc.join()
        how = _how_it_ended(proc.exitcode)
        now = time.monotonic()
        ends = [t for t in self._ends[name] if now - t < RESTART_WINDOW_S] + [now]
        self._ends[name] = ends
        what = "live process" if name == "live" else "API's process"
        if name == "api" and not self.listened:
            if proc.exitcode == _EXIT_NO_LISTEN:
                cfg = self._api_config
                raise QuadavoidError(f"could not listen on {cfg.host}:{cfg.port} (is the port in use?)")
            raise QuadavoidError(f"the API's process ended unexpectedly ({how})")
        if len(ends) > MAX_RESTARTS:
            raise QuadavoidError(f"the {what} ended {len(ends)} times in {RESTART_WINDOW_S:g} s "
                                 f"(last: {how}); not starting it again")
        status = self._status[name]
        status["restarts"] += 1
        status["last_exit"] = how
        status["last_restart"] = datetime.now(UTC).isoformat(timespec="seconds")
        if name == "live":
            print(f"quadavoid: the live process ended ({how}); starting it again with the scene "
                  "it last had (paused at t = 0)", file=sys.stderr, flush=True)
            self._start_live(restarted=True)
        else:
            print(f"quadavoid: the API's process ended ({how}); starting it again (batch jobs it "
                  "was flying are marked interrupted: POST /api/batches/<id>/resume flies the rest)",
                  file=sys.stderr, flush=True)
            self._start_api(restarted=True)

    def run(self) -> None:
        """Start both, then watch them until a signal (or a process that keeps ending)."""
        self._start_live(restarted=False)
        self._start_api(restarted=False)
        spare_wanted = False
        while True:
            assert self._listening is not None
            waiting: list[Any] = [self._live.sentinel, self._api.sentinel]
            if not self._listening.closed:
                waiting.append(self._listening)
            if self._live_warm is not None:
                waiting.append(self._live_warm)
            woke = mp_wait(waiting)
            if self._live_warm is not None and self._live_warm in woke:
                with contextlib.suppress(EOFError, OSError):
                    spare_wanted = self._live_warm.recv()[0] == "warm"
                self._live_warm.close()
                self._live_warm = None
            if self._listening in woke:
                try:
                    self._listening.recv()
                    self.listened = True
                    self._start_spare()
                except EOFError:  # ended before listening: its sentinel says the rest
                    pass
                self._listening.close()
            if spare_wanted and self.listened:  # the live one has its kernel, the API answers
                self._start_live_spare()
                spare_wanted = False
            if self._live.sentinel in woke:
                self._ended("live", self._live)
            if self._api.sentinel in woke:
                self._ended("api", self._api)

    def stop(self) -> None:
        """Stop the spare and the API's process (its jobs, its workers) first, then the live one."""
        for waiting in (self._spare, self._live_spare):
            if waiting is not None:
                spare, said, go = waiting
                spare.kill()  # nothing of its own yet (no workers, no state), maybe still importing
                spare.join()
                go.close()
                said.close()
        if self._live_warm is not None:
            self._live_warm.close()
        for proc in (self._api, self._live):
            if proc is None or not proc.is_alive():
                continue
            assert proc.pid is not None
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGTERM)
            proc.join(30.0)
            if proc.is_alive():
                proc.kill()
                proc.join()
        if self._listening is not None:
            self._listening.close()


@dataclass(frozen=True)
class _LiveConfig:
    """What the live process is started with (pickled to it)."""

    scenario: Scenario
    replay: str | None
    host: str
    viser_port: int
    scenario_dir: Path
    policy: AccessPolicy
    link_address: str
    link_key: bytes
    scene_file: Path
    """Where the live process keeps its scene, for the one started after it if it ends."""


def _last_scene(config: _LiveConfig) -> tuple[Scenario, str | None, str | None]:
    """The scene to fly: the one the previous live process last had (kept in ``scene_file``),
    else the configured one. Returns (scenario, replayed run id, ghost law)."""
    from .scenario_io import scenario_from_dict

    try:
        kept = json.loads(config.scene_file.read_text())
    except FileNotFoundError:
        return config.scenario, config.replay, None
    except (OSError, ValueError):
        log.warning("the kept scene could not be read; flying the configured one", exc_info=True)
        return config.scenario, config.replay, None
    try:
        sc = scenario_from_dict(kept["scenario"], config.scenario_dir)
    except Exception:  # a mesh deleted meanwhile, say: the configured scene is better than none
        log.warning("the kept scene does not load; flying the configured one", exc_info=True)
        return config.scenario, config.replay, None
    return sc, kept.get("replay"), kept.get("ghost")


class _SceneKeeper:
    """Writes the live session's scene (edits included, the replay, the ghost's law) to a file as
    it changes, before the change is answered, so that a live process started after this one
    ended flies the scene it last had. Only a change of the scene writes (an edit, a load; a
    drag in the viewer about 20 times a second): the 60 publishes a second of a flight compare
    two numbers and move on."""

    def __init__(self, session: Any, path: Path) -> None:
        self._session = session
        self._path = path
        self._key: tuple[Any, ...] | None = None
        self._lock = threading.Lock()
        self._unsubscribe: Callable[[], None] | None = None

    def start(self) -> _SceneKeeper:
        self._unsubscribe = self._session.subscribe(self._on_state)
        self._on_state(self._session.state())
        return self

    def _on_state(self, state: Any) -> None:  # in the publishing thread
        key = (state.version, state.replay, state.ghost.law if state.ghost is not None else None)
        if key == self._key:
            return
        from .scenario_io import scenario_to_dict

        # the session's lock first and never under ours: a command that publishes while it holds
        # the session's lock (adding an obstacle does) takes ours after it, and a publish that held
        # ours while waiting for the session's deadlocked both (32 clients adding obstacles)
        sc, ghost = self._session.scenario, self._session.ghost_law
        with self._lock:
            # a scene read before a newer one was written is not written after it
            if key == self._key or (self._key is not None and key[0] < self._key[0]):
                return
            self._key = key
            try:
                body = json.dumps({"scenario": scenario_to_dict(sc), "replay": state.replay, "ghost": ghost})
                # no fsync: this outlives a process, not the machine
                tmp = self._path.with_name(f".{self._path.name}.tmp")
                tmp.write_text(body)
                os.replace(tmp, self._path)
            except Exception:  # kept for a restart only: never stop the session for it
                log.warning("the live scene could not be kept", exc_info=True)

    def stop(self) -> None:
        if self._unsubscribe is not None:
            self._unsubscribe()


def _live_process(config: _LiveConfig, ready: Connection, go: Connection | None = None) -> None:
    """The live process: the live session playing in real time, the viewer on it, and the link
    the API's process calls it through, until SIGTERM or the end of the supervisor. With ``go``,
    a spare: imported and its kernel loaded, it waits until told to start (or until ``go``
    closes: then it ends). Once its session has the kernel, it says ``warm`` on ``ready``."""
    from .scenario_io import list_scenarios
    from .session import LiveSession
    from .session_link import SessionHost
    from .viewer.app import Viewer

    # a process group of its own: a Ctrl-C in the terminal reaches the supervisor only, which stops
    # the API's process and then this one, in order
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    _catch_sigterm()
    if go is not None:
        try:
            LiveSession(config.scenario).warm_up()  # the compiled kernel, loaded from the cache
            # the viewer's list of scenarios, which covers their meshes (2.5 s) and keeps the
            # coverings in this process: the viewer's start took 6 s of a restart without it
            list_scenarios(config.scenario_dir)
            go.recv()
        except (EOFError, OSError, KeyboardInterrupt, _Terminate):  # not needed: the server stops
            return
        finally:
            go.close()
    viewer = link = keeper = None
    session = None
    try:
        sc, replay, ghost = _last_scene(config)
        session = LiveSession(sc)
        if replay is not None:
            session.replay(sc, replay)
        session.start()  # paused at t = 0: the first browser that draws the scene starts the flight
        if ghost is not None:  # once the kernel is loaded (set_ghost waits for it)
            threading.Thread(target=session.set_ghost, args=(ghost,), name="quadavoid-ghost",
                             daemon=True).start()
        viewer = Viewer(session, host=config.host, port=config.viser_port, scenario_dir=config.scenario_dir,
                        autoplay=True, policy=config.policy)
        viewer.start()
        link = SessionHost(session, config.link_address, config.link_key).start()
        keeper = _SceneKeeper(session, config.scene_file).start()
        # what exists now lives as long as the process: out of the collector's full passes, which
        # otherwise went over it all and held every thread (the viewer's too) for 100-200 ms
        gc.freeze()
        ready.send(("ok", ""))
        threading.Thread(target=_say_warm, args=(session, ready), name="quadavoid-say-warm",
                         daemon=True).start()
        parent = multiprocessing.parent_process()
        if parent is not None:
            parent.join()  # the supervisor ended (killed): end too
    except (KeyboardInterrupt, _Terminate):
        pass
    except QuadavoidError as exc:
        with contextlib.suppress(OSError):
            ready.send(("error", str(exc)))
        sys.exit(1)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if keeper is not None:
            keeper.stop()
        if viewer is not None:
            try:
                viewer.stop()
            except Exception:  # stopping must go on to the session
                log.exception("viewer did not stop cleanly")
        if link is not None:
            link.close()
        if session is not None:
            session.stop()


def _say_warm(session: Any, ready: Connection) -> None:
    """Tell the supervisor once the live session has its kernel (it then starts a spare)."""
    try:
        while not session.wait_warm(60.0):
            pass
        ready.send(("warm", ""))
    except (OSError, EOFError):  # the supervisor is gone or stopping
        pass
    finally:
        ready.close()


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
    status_file: Path
    """The supervisor's status of both processes, shown by ``GET /api/health``."""
    restarted: bool = False
    """Started again after the previous one ended: no banner, a line on stderr instead."""


def _api_process(config: _ApiConfig, listening: Connection, go: Connection | None = None) -> None:
    """The API's process: uvicorn on the live session of the live process, until SIGTERM, Ctrl-C
    or the end of the supervisor. With ``go``, a spare: imported, it waits until told to start
    (or until ``go`` closes: then it ends)."""
    # a process group of its own (and so of its workers): a Ctrl-C in the terminal reaches the
    # supervisor only, which stops this one in order; it reached the workers too, which printed
    # tracebacks from wherever it found them (most often still importing)
    if hasattr(os, "setpgrp"):
        os.setpgrp()
    _catch_sigterm()
    from .api import create_app
    from .session_link import RemoteSession
    from .store import RunStore

    if go is not None:
        try:
            go.recv()
        except (EOFError, OSError, KeyboardInterrupt, _Terminate):  # not needed: the server stops
            return
        finally:
            go.close()
    session = RemoteSession(config.link_address, config.link_key)
    app = None
    store = None
    try:
        store = RunStore.open(config.data_dir)
        # the API adapts the live session through the link, with the session's calls
        app = create_app(session.calls, scenario_dir=config.scenario_dir, store=store,
                         viewer_url=config.viewer_url, scheduler=config.scheduler, policy=config.policy,
                         max_queued_jobs=config.max_queued_jobs, batch_process=True)
        app.state.server_status_file = config.status_file
        app.state.warm = threading.Event()
        up = threading.Event()
        threading.Thread(target=_warm_workers_after_session,
                         args=(session, app.state.runner.pool, app.state.jobs, up, app.state.warm,
                               config.scenario_dir),
                         name="quadavoid-warm-workers", daemon=True).start()
        gc.freeze()
        # uvicorn's loop and the request threads it starts yield the CPU to the live process (the
        # batch jobs' thread and the workers, started above, have lowered themselves further)
        lower_request_handling()
        server = _AnnouncingServer(
            uvicorn.Config(_AnsweredAtStop(app), host=config.host, port=config.port, log_level="warning",
                           access_log=False, timeout_graceful_shutdown=STOP_GRACE_S),
            lambda bound: (f"quadavoid: the API's process is answering again on {_url(*bound)}"
                           if config.restarted else
                           _banner(config.what, bound, config.viewer_port, config.scheduler, config.token)),
            lambda: _say_listening(listening, up),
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


def _say_listening(listening: Connection, up: threading.Event) -> None:
    listening.send(True)
    up.set()


def _warm_workers_after_session(session: SessionCalls, pool: Any, jobs: Any, up: threading.Event,
                                done: threading.Event, scenario_dir: Path | None = None) -> None:
    """As the server starts, start the workers of headless runs and the batch jobs' process and
    load the kernel in each, once the live session has its own
    (:meth:`~quadavoid_app.session.LiveSession.warm_up`, which the first flight waits for): with a
    cold cache the processes compiled the same kernel at once on the 2 cores, and the others
    then load what the live process compiled (a second or two with a warm cache). Loaded at the
    first batch instead, a REST batch of 4 runs showed ``done: 0`` for 25 s. The processes run
    at the batch jobs' lower priority. ``done`` is set once all is loaded
    (``GET /api/health``: ``workers.ready``). A headless run or a batch asked for meanwhile
    starts its process itself. It begins once the API listens (``up``): an API's process started
    again after a crash answers first.

    First, the scenario list (``GET /api/scenarios``) is made once: reading every scenario covers
    the shipped meshes (kept for the process's life), 0.7 s of this process's CPU that the first
    listing paid, holding the interpreter lock while the requests beside it waited (5.5 s of
    wall time on a loaded machine)."""
    from .errors import NotReady
    from .scenario_io import list_scenarios

    up.wait()
    try:
        list_scenarios(scenario_dir)
    except Exception:  # a folder it cannot read: the request that lists it says why
        log.debug("the scenario list was not made in advance", exc_info=True)
    try:
        while True:
            try:
                if not session.state().warming:
                    break
            except NotReady:  # the live process is (re)starting
                pass
            time.sleep(0.25)
        loading = pool.warm()
        jobs.warm()
        for future in loading:
            future.result()
        done.set()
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
