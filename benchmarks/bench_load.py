"""The server under load and over a long session, as a user meets it: a real ``quadavoid serve``.

Load: ``--clients`` threads, each its own HTTP client, mix for ``--seconds``
the requests people make (live state reads, obstacle and target moves,
headless runs, trajectory exports, scenario reads, batch submit / read /
cancel / resume) while one websocket client watches the 3D viewer and the
live flight is played again whenever it has ended. Printed:
requests per second and latency percentiles per request type, the answers
by status (any 5xx is a defect; 429 is the batch queue saying "later"), the
batch jobs' states at the end (after cancelling what still flies: every job
must be finished, cancelled or resumable, none stuck), the viewer's pose
updates per second during the load (mean, worst 1 s window, worst gap) and
the RSS of the server (its processes together) over time.

Soak (``--soak-hours H``): the live session plays at 10x with a viewer
client connected, for H simulated hours (6 wall minutes each); printed: RSS
against simulated time (of the live process and the API's, which the soak
drives; the idle workers beside them) and its growth per simulated hour
after the first hour, and the bytes a newly connecting browser receives in its first two
seconds, at the start and at the end. ``--fast`` advances the session with
step requests instead of real time (same trail and history code, minutes
become seconds; the pytest guard uses it).

Loopback only, bounded in count and time. The machine may be shared: the
load average is printed next to the figures.

    .venv/bin/python benchmarks/bench_load.py [--clients 16] [--seconds 60] [--soak-hours 2]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import random
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))  # sitting, also when a test imports this file

from sitting import record  # noqa: E402

BATCH = {"base": "paper-single-left", "overrides": {"sim.duration": 25.0},
         "grid": {"k1": [0.2, 0.3, 0.4, 0.5]}}
TERMINAL = {"done", "cancelled", "failed", "interrupted"}
SETTLE_S = 120.0
"""How long the jobs cancelled at the end of the load may take to stop before they count as stuck [s]."""
RESUMABLE = {"cancelled", "interrupted"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _own_rss_mb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:  # it has just ended
        pass
    return 0.0


def _children(pid: int) -> list[int]:
    kids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid:
                kids.append(int(entry))
    return kids


def rss_mb(pid: int, *, tree: bool = False) -> float:
    """Resident set size of process ``pid`` in [MB] (Linux /proc); with ``tree``, of it and every
    process it started, and theirs (``quadavoid serve``: the live process, the API's process and
    the workers of headless runs)."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        total += _own_rss_mb(p)
        if tree:
            todo += _children(p)
    return total if total > 0.0 else float("nan")


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def server_rss_mb(server: Server) -> dict[str, float]:
    """RSS [MB] of the processes of a ``quadavoid serve``, by role: ``live`` (the session, its
    history and the viewer with its trail), ``api`` (uvicorn, the link's client, the batch jobs)
    and ``workers`` (the workers of headless runs and downloads, with anything they started;
    multiprocessing's resource trackers left out). The supervisor and the API's spare, small and
    idle, are left out."""
    roles = server.roles()
    workers = [w for w in _children(roles["api"]) if "resource_tracker" not in _cmdline(w)]
    return {"live": _own_rss_mb(roles["live"]), "api": _own_rss_mb(roles["api"]),
            "workers": sum(rss_mb(w, tree=True) for w in workers)}


def _cpu_s(pid: int) -> float:
    """CPU time [s] process ``pid`` has used (user and system, its threads that ended included)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def machine_busy_s() -> float:
    """CPU time [s] the whole machine has been busy since boot, all cores (Linux /proc/stat)."""
    with open("/proc/stat") as fh:
        user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, fh.readline().split()[1:9])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def server_cpu_s(server: Server) -> dict[str, float]:
    """CPU time [s] used so far by the live process, the API's, and the API's children (the
    workers of headless runs and the batch process), and by the machine as a whole."""
    roles = server.roles()
    kids = [k for k in _children(roles["api"]) if "resource_tracker" not in _cmdline(k)]
    return {"live": _cpu_s(roles["live"]), "api": _cpu_s(roles["api"]),
            "workers and batch": sum(_cpu_s(k) for k in kids), "machine": machine_busy_s()}


START_S = 300.0
"""Longest wait for the server to answer [s]: its start (imports, the kernel loaded by two
processes) took over 90 s on the shared machine at load average 20-24."""


class Server:
    """``quadavoid serve`` in a subprocess on free loopback ports, with its own folders."""

    def __init__(self, workdir: Path, env: dict[str, str] | None = None) -> None:
        self.port, self.viewer_port = _free_port(), _free_port()
        scenarios = workdir / "scenarios"
        if not scenarios.exists():
            shutil.copytree(ROOT / "scenarios", scenarios)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "quadavoid_app.cli", "serve", "--port", str(self.port),
             "--viser-port", str(self.viewer_port), "--scenarios", str(scenarios),
             "--data", str(workdir / "data")],
            cwd=workdir, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            env={**os.environ, **(env or {})},
        )
        self.url = f"http://127.0.0.1:{self.port}"
        self.viewer_url = f"http://127.0.0.1:{self.viewer_port}"
        end = time.monotonic() + START_S
        while time.monotonic() < end:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the server exited: {self.proc.communicate()}")
            try:
                if httpx.get(self.url + "/api/health", timeout=2).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the server did not answer within {START_S:g} s")

    @property
    def pid(self) -> int:
        """The supervisor's process id (the process started)."""
        return self.proc.pid

    def roles(self) -> dict[str, int]:
        """Process ids of the live process and the API's, as the server's health says."""
        processes = httpx.get(self.url + "/api/health", timeout=60).json()["processes"]
        return {name: int(processes[name]["pid"]) for name in ("live", "api")}

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()


class PoseWatcher:
    """A websocket client on the viewer that notes each vehicle pose update: when it arrives, and
    when the server sent it (the stamp viser puts on each frame, from the same monotonic clock on
    this machine).

    The send times are what the rates count: this client shares its process with the load's
    client threads and falls behind them, so that counted as they arrive, the updates of the
    load's last moments would fall after its end.
    """

    def __init__(self, viewer_url: str) -> None:
        import msgpack
        import viser
        import zstandard
        from websockets.sync.client import connect

        self._msgpack = msgpack
        self._zstd = zstandard.ZstdDecompressor()
        self.ws = connect(viewer_url.replace("http", "ws"), subprotocols=[f"viser-v{viser.__version__}"],
                          max_size=None, max_queue=None, open_timeout=20, close_timeout=2)
        camera = {"type": "ViewerCameraMessage", "wxyz": [1.0, 0.0, 0.0, 0.0], "position": [0.0, -30.0, 30.0],
                  "image_height": 800, "image_width": 1280, "fov": 1.0, "near": 0.01, "far": 1000.0,
                  "look_at": [0.0, 0.0, 0.0], "up_direction": [0.0, 0.0, 1.0]}
        self.ws.send(msgpack.packb(camera, use_bin_type=True))
        self.times: list[float] = []
        """Arrival times [s] (``time.perf_counter``)."""
        self.sent: list[float] = []
        """Send times [s] on the server's clock, one per arrival."""
        self.bytes = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                frame = self.ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # noqa: BLE001 - closed
                return
            self.bytes += len(frame)
            raw_len = int.from_bytes(frame[0:8], "little")
            zlen = int.from_bytes(frame[8:16], "little")
            inner = self._zstd.decompress(frame[16:16 + zlen], max_output_size=raw_len)
            window = self._msgpack.unpackb(inner, raw=False, strict_map_key=False)
            msgs = window["messages"]
            if any(m.get("type") == "SetPositionMessage" and m.get("name") == "/vehicle" for m in msgs):
                self.times.append(time.perf_counter())
                self.sent.append(float(window.get("timestampSec", self.times[-1])))

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(Exception):
            self.ws.close()
        self._thread.join(5)

    def lag(self) -> float:
        """Median time [s] from the server's send to this client's arrival."""
        return statistics.median(a - s for a, s in zip(self.times, self.sent, strict=True)) if self.times \
            else float("nan")

    def rates(self, t0: float, t1: float) -> dict[str, float]:
        """Pose updates sent per second over [t0, t1] (``time.perf_counter``): mean, worst whole
        second, worst gap [s], and the median lag of their arrival here [s]."""
        lag = self.lag()
        # the server's stamps if its clock is this one (it is on Linux), else the arrival times
        stamps = self.sent if math.isfinite(lag) and -0.05 < lag < 5.0 else self.times
        ts = sorted(t for t in stamps if t0 <= t <= t1)
        if len(ts) < 2:
            return {"mean_hz": 0.0, "worst_1s_hz": 0.0, "worst_gap_s": t1 - t0, "lag_s": lag}
        windows = Counter(int(t - t0) for t in ts)
        whole = range(int(t1 - t0))
        gaps = [b - a for a, b in zip(ts, ts[1:], strict=False)]
        return {"mean_hz": len(ts) / (t1 - t0), "worst_1s_hz": float(min(windows.get(s, 0) for s in whole)),
                "worst_gap_s": max(gaps), "lag_s": lag}


def first_payload_bytes(viewer_url: str, seconds: float = 2.0) -> int:
    """Bytes a newly connecting browser receives in its first ``seconds``."""
    w = PoseWatcher(viewer_url)
    time.sleep(seconds)
    w.close()
    return w.bytes


@dataclass
class LoadReport:
    seconds: float
    latencies: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))
    statuses: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))
    errors: list[str] = field(default_factory=list)
    jobs: Counter = field(default_factory=Counter)
    stuck: list[str] = field(default_factory=list)
    unresumable: list[str] = field(default_factory=list)
    pose: dict[str, float] = field(default_factory=dict)
    rss: list[tuple[float, float]] = field(default_factory=list)
    settle_s: float = 0.0
    """Seconds the jobs took to stop once cancelled at the end."""
    cpu_s: dict[str, float] = field(default_factory=dict)
    """CPU time [s] of each of the server's processes over the load (:func:`server_cpu_s`)."""

    @property
    def server_errors(self) -> int:
        return sum(n for c in self.statuses.values() for s, n in c.items() if s >= 500)

    @property
    def requests(self) -> int:
        return sum(len(v) for v in self.latencies.values())


def _client(k: int, url: str, until: float, report: LoadReport, lock: threading.Lock, seed: int) -> None:
    rng = random.Random(seed + k)
    batches: list[str] = []
    runs: list[str] = []
    kinds = (["state"] * 6 + ["obstacle"] * 4 + ["target"] + ["scenario"] * 2 + ["run"] + ["export"] * 2
             + ["live_export"] + ["batch_submit", "batch_read", "batch_cancel", "batch_resume"])
    with httpx.Client(base_url=url, timeout=60.0) as c:
        r = c.post("/api/session/obstacles", json={"id": f"W{k}", "position": [40.0 + 4 * k, -20.0, 10.0],
                                                    "radius": 1.0})
        while time.monotonic() < until:
            kind = rng.choice(kinds)
            t0 = time.perf_counter()
            try:
                if kind == "state":
                    r = c.get("/api/session")
                elif kind == "obstacle":
                    r = c.put(f"/api/session/obstacles/W{k}",
                              json={"position": [40.0 + 4 * k, -20.0 + rng.uniform(-3, 3), 10.0]})
                elif kind == "target":
                    r = c.put("/api/session/target",
                              json={"position": [11.0 + rng.uniform(-1, 1), 23.0, 10.0]})
                elif kind == "scenario":
                    r = c.get(rng.choice(["/api/scenarios", "/api/scenarios/paper-multi-18-24"]))
                elif kind == "run":
                    name = rng.choice(["paper-single-left", "paper-single-right"])
                    r = c.post("/api/runs", json={"name": name})
                    if r.status_code == 201:
                        runs.append(r.json()["id"])
                elif kind == "export":
                    if not runs:
                        continue
                    r = c.get(f"/api/runs/{rng.choice(runs)}/trajectory",
                              params={"format": rng.choice(["csv", "json"])})
                elif kind == "live_export":
                    r = c.get("/api/session/trajectory", params={"format": "csv", "rate": 10})
                elif kind == "batch_submit":
                    r = c.post("/api/batches", json=BATCH)
                    if r.status_code == 202:
                        batches.append(r.json()["id"])
                elif kind in ("batch_read", "batch_cancel", "batch_resume"):
                    if not batches:
                        continue
                    b = rng.choice(batches)
                    if kind == "batch_read":
                        r = c.get(f"/api/batches/{b}")
                    else:
                        r = c.post(f"/api/batches/{b}/{kind.split('_')[1]}")
                else:  # pragma: no cover
                    continue
            except httpx.HTTPError as exc:
                with lock:
                    report.errors.append(f"{kind}: {type(exc).__name__}: {exc}")
                continue
            dt = time.perf_counter() - t0
            with lock:
                report.latencies[kind].append(dt)
                report.statuses[kind][r.status_code] += 1
                if r.status_code >= 500:
                    report.errors.append(f"{kind}: {r.status_code} {r.text[:200]}")


def run_load(server: Server, clients: int, seconds: float, seed: int = 1) -> LoadReport:
    """``clients`` mixed clients for ``seconds`` against ``server``; then settle the batch jobs."""
    report = LoadReport(seconds)
    lock = threading.Lock()
    httpx.post(server.url + "/api/session/play", timeout=30)
    watcher = PoseWatcher(server.viewer_url)
    time.sleep(2.0)  # the viewer's first payload, before the clock starts
    stop_rss = threading.Event()
    t_start = time.monotonic()
    pose_start = time.perf_counter()

    def sample_rss() -> None:
        while not stop_rss.is_set():
            report.rss.append((time.monotonic() - t_start, rss_mb(server.pid, tree=True)))
            stop_rss.wait(2.0)

    sampler = threading.Thread(target=sample_rss, daemon=True)
    sampler.start()

    def keep_flying() -> None:
        # the flight reaches its target within half a minute and the session pauses there, with
        # nothing left to draw: like a student, press Play again (it flies again from the start)
        with httpx.Client(base_url=server.url, timeout=30.0) as c:
            while not stop_rss.wait(0.5):
                with contextlib.suppress(httpx.HTTPError):
                    if not c.get("/api/session").json()["playing"]:
                        c.post("/api/session/play")

    replayer = threading.Thread(target=keep_flying, daemon=True)
    replayer.start()
    cpu0 = server_cpu_s(server)
    until = t_start + seconds
    threads = [threading.Thread(target=_client, args=(k, server.url, until, report, lock, seed))
               for k in range(clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    t_end = time.monotonic()
    cpu1 = server_cpu_s(server)
    report.cpu_s = {k: cpu1[k] - cpu0[k] for k in cpu0}
    report.cpu_s["wall"] = t_end - t_start
    time.sleep(1.0)  # the updates sent before the end arrive
    report.pose = watcher.rates(pose_start, pose_start + min(t_end, until) - t_start)
    watcher.close()
    stop_rss.set()
    sampler.join()
    replayer.join()
    # every job must now be finished, cancellable or resumable: cancel what still waits or flies
    with httpx.Client(base_url=server.url, timeout=60.0) as c:
        jobs = c.get("/api/batches", params={"limit": 200}).json()
        for job in jobs:
            if job["status"] not in TERMINAL:
                r = c.post(f"/api/batches/{job['id']}/cancel")
                if r.status_code != 200:
                    report.errors.append(f"final cancel: {r.status_code} {r.text[:200]}")
        # a cancel answers within 5 s; a job flying a block stops at the block's next slice, which
        # on a loaded machine at the batch's low priority can take longer: stuck is a job that has
        # not stopped after SETTLE_S
        t_cancel = time.monotonic()
        while True:
            listed = c.get("/api/batches", params={"limit": 200}).json()
            if all(j["status"] in TERMINAL for j in listed) or time.monotonic() - t_cancel > SETTLE_S:
                break
            time.sleep(0.5)
        report.settle_s = time.monotonic() - t_cancel
        for job in listed:
            report.jobs[job["status"]] += 1
            if job["status"] not in TERMINAL:
                report.stuck.append(f"{job['id']} {job['status']}")
        listed = c.get("/api/batches", params={"limit": 200}).json()
        resumable = [j for j in listed if j["status"] in RESUMABLE]
        if resumable:  # one of them, to show it really resumes
            r = c.post(f"/api/batches/{resumable[0]['id']}/resume")
            if r.status_code != 200:
                report.unresumable.append(f"{resumable[0]['id']}: {r.status_code} {r.text[:200]}")
            else:
                c.post(f"/api/batches/{resumable[0]['id']}/cancel")
    return report


BESIDE_BATCH = {"name": "load-beside", "base": "paper-multi-18-24",
                "grid": {"k1": [0.1 + 0.002 * i for i in range(150)],
                         "k2": [0.3 + 0.01 * i for i in range(20)]}}
"""3000 runs: both cores busy with a batch for the whole load (``--beside-batch``)."""
READ_TARGET_MS = EDIT_TARGET_MS = 150.0
"""p99 the session's reads and edits should stay under beside a batch [ms]."""


def start_batch(server: Server) -> str:
    """Submit :data:`BESIDE_BATCH` and wait until it flies; its id."""
    with httpx.Client(base_url=server.url, timeout=120.0) as c:
        job = c.post("/api/batches", json=BESIDE_BATCH).json()
        while c.get(f"/api/batches/{job['id']}").json()["status"] == "queued":
            time.sleep(0.2)
    return str(job["id"])


def _percentiles(lat: list[float]) -> tuple[float, float, float]:
    q = statistics.quantiles(sorted(lat), n=100) if len(lat) >= 2 else [lat[0] if lat else math.nan] * 99
    return q[49] * 1e3, q[94] * 1e3, q[98] * 1e3


def latency_rows(report: LoadReport, clients: int, beside: bool) -> list[dict[str, Any]]:
    """The session's reads and edits under the load, as table rows."""
    rows = []
    for what, kinds, target in (("session reads (GET /api/session)", ("state",), READ_TARGET_MS),
                                ("session edits (PUT obstacle, PUT target)", ("obstacle", "target"),
                                 EDIT_TARGET_MS)):
        lat = [x for k in kinds for x in report.latencies.get(k, [])]
        p50, p95, p99 = _percentiles(lat)
        rows.append({"requests": what, "clients": clients, "beside a batch": "yes" if beside else "no",
                     "count": len(lat), "p50 [ms]": round(p50, 1), "p95 [ms]": round(p95, 1),
                     "p99 [ms]": round(p99, 1), "p99 target [ms]": target,
                     "5xx": sum(n for k in kinds for st, n in report.statuses.get(k, Counter()).items()
                                if st >= 500)})
    return rows


MEMORY_SCENE = {"name": "memory-soak", "start": {"position": [0.0, 0.0, 10.0]},
                "target": {"position": [5000.0, 0.0, 10.0]},
                "obstacles": [{"id": "O1", "position": [60.0, 30.0, 10.0], "radius": 1.0}],
                "sim": {"duration": 3600.0}}
"""A flight of more than 30 minutes (the target 5 km away at 2 m/s), so that the history fills:
a flight that ends and plays again starts its history afresh."""


def run_memory(server: Server, sim_minutes: float, *, time_scale: float = 10.0,
               edit_every: float = 0.5, sample_every: float = 5.0) -> list[dict[str, float]]:
    """Play :data:`MEMORY_SCENE` for ``sim_minutes`` simulated minutes at ``time_scale`` with an
    edit every ``edit_every`` wall seconds (the obstacle moved beside the vehicle, the target
    nudged), a viewer connected; the live process's RSS against simulated time."""
    samples: list[dict[str, float]] = []
    watcher = PoseWatcher(server.viewer_url)
    live = server.roles()["live"]
    with httpx.Client(base_url=server.url, timeout=120.0) as c:
        c.post("/api/session/load", json={"scenario": MEMORY_SCENE})
        c.put("/api/session/time-scale", json={"time_scale": time_scale})
        c.post("/api/session/play")
        next_sample = 0.0
        t = 0.0
        k = 0
        try:
            while t < sim_minutes * 60.0:
                state = c.get("/api/session").json()
                t = float(state["t"])
                x = float(state["position"][0])
                k += 1
                c.put("/api/session/obstacles/O1", json={"position": [x + 60.0, 30.0 + (k % 7), 10.0]})
                if k % 4 == 0:
                    c.put("/api/session/target", json={"position": [5000.0, float(k % 3), 10.0]})
                if t >= next_sample:
                    samples.append({"simulated min": round(t / 60.0, 2),
                                    "live MB": round(_own_rss_mb(live), 1)})
                    next_sample += sample_every * time_scale
                if state["ended"]:
                    raise RuntimeError(f"the flight ended at t = {t:.0f} s ({state.get('outcome')})")
                time.sleep(edit_every)
        finally:
            watcher.close()
    return samples


def memory_slopes(samples: list[dict[str, float]], fill_s: float = 900.0) -> dict[str, float]:
    """MB per simulated minute while the history fills (before ``fill_s``) and after it is full."""
    def slope(pts: list[tuple[float, float]]) -> float:
        if len(pts) < 3:
            return float("nan")
        mt = statistics.fmean(t for t, _ in pts)
        mm = statistics.fmean(m for _, m in pts)
        return sum((t - mt) * (m - mm) for t, m in pts) / sum((t - mt) ** 2 for t, _ in pts)

    pts = [(r["simulated min"], r["live MB"]) for r in samples]
    fill = fill_s / 60.0
    return {"filling": slope([p for p in pts if 1.0 <= p[0] < fill]),
            "full": slope([p for p in pts if p[0] >= fill + 2.0])}


def cpu_line(report: LoadReport) -> str:
    """The server's processes' CPU time over the load, per request of the API's, and the machine's."""
    c, n = report.cpu_s, max(1, report.requests)
    return (f"live {c['live']:.1f}, API {c['api']:.1f} ({c['api'] / n * 1e3:.1f} ms a request), "
            f"workers and batch {c['workers and batch']:.1f}; the machine {c['machine']:.0f} "
            f"of {c['wall'] * (os.cpu_count() or 1):.0f} core-seconds in {c['wall']:.0f} s")


def print_load(report: LoadReport) -> None:
    print(f"\nload: {report.requests} requests in {report.seconds:.0f} s = "
          f"{report.requests / report.seconds:.1f} req/s")
    head = f"{'request':<14} {'count':>6} {'req/s':>7} {'p50 ms':>8} {'p95 ms':>8} {'p99 ms':>8}  statuses"
    print(head)
    print("-" * len(head))
    allat: list[float] = []
    for kind in sorted(report.latencies):
        lat = sorted(report.latencies[kind])
        allat += lat
        q = statistics.quantiles(lat, n=100) if len(lat) >= 2 else [lat[0]] * 99
        st = " ".join(f"{s}:{n}" for s, n in sorted(report.statuses[kind].items()))
        print(f"{kind:<14} {len(lat):>6} {len(lat) / report.seconds:>7.1f} {q[49] * 1e3:>8.0f} "
              f"{q[94] * 1e3:>8.0f} {q[98] * 1e3:>8.0f}  {st}")
    if len(allat) >= 2:
        q = statistics.quantiles(sorted(allat), n=100)
        print(f"{'all':<14} {len(allat):>6} {len(allat) / report.seconds:>7.1f} {q[49] * 1e3:>8.0f} "
              f"{q[94] * 1e3:>8.0f} {q[98] * 1e3:>8.0f}")
    print(f"5xx answers: {report.server_errors}; transport errors: "
          f"{sum(1 for e in report.errors if 'Error' in e.split(':')[1])}")
    for e in report.errors[:5]:
        print("  ", e)
    print(f"batch jobs at the end: {dict(report.jobs)}; stuck: {len(report.stuck)}; "
          f"resume refused: {len(report.unresumable)}; cancelled jobs stopped within "
          f"{report.settle_s:.1f} s")
    print("CPU time over the load [s]: " + cpu_line(report))
    p = report.pose
    print(f"viewer pose updates during the load: mean {p['mean_hz']:.1f} Hz, worst second "
          f"{p['worst_1s_hz']:.0f} Hz, worst gap {p['worst_gap_s'] * 1e3:.0f} ms (counted as sent; "
          f"median arrival lag at the watching client {p['lag_s'] * 1e3:.0f} ms)")
    if report.rss:
        print("server RSS [MB] over the load (its processes): "
              + ", ".join(f"{t:.0f}s {m:.0f}" for t, m in report.rss[::5]))


SOAKED = ("live", "api")
"""The processes a soak drives, whose memory it measures: the live process (the session, its
history, the viewer and its trail) and the API's. The workers of headless runs are idle in a
soak: what they hold is the kernel their warm-up loads (or compiles, with a cold cache) at start,
which on a loaded machine goes on for minutes of wall time, and so into a stepped soak's samples
(load average 6-7: 454 MB at the first sample, 542 MB from 500 simulated s on); they are sampled
and printed beside it."""


@dataclass
class SoakReport:
    samples: list[tuple[float, float]]
    """(simulated time [s], RSS [MB] of the processes :data:`SOAKED` together)."""
    first_payload: tuple[int, int]
    """Bytes a new browser receives in its first 2 s, at the start and at the end."""
    by_process: list[dict[str, float]] = field(default_factory=list)
    """At each sample, the RSS [MB] of each role (:func:`server_rss_mb`)."""

    def growth_per_hour(self, after: float = 3600.0) -> float:
        """Least-squares slope of RSS over simulated time after ``after`` s, in [MB per simulated hour]."""
        pts = [(t, m) for t, m in self.samples if t >= after]
        if len(pts) < 3:
            return float("nan")
        ts = [t for t, _ in pts]
        ms = [m for _, m in pts]
        mt, mm = statistics.fmean(ts), statistics.fmean(ms)
        slope = sum((t - mt) * (m - mm) for t, m in pts) / sum((t - mt) ** 2 for t in ts)
        return slope * 3600.0

    def table(self) -> list[str]:
        """One line a sample: simulated time and each process's RSS."""
        return [f"{t:7.0f} s " + " ".join(f"{k} {v:7.1f}" for k, v in parts.items())
                for (t, _), parts in zip(self.samples, self.by_process, strict=True)]


def run_soak(server: Server, sim_hours: float, *, fast: bool, sample_every: float = 120.0) -> SoakReport:
    """Play the live session for ``sim_hours`` simulated hours (10x real time, or stepped)."""
    c = httpx.Client(base_url=server.url, timeout=120.0)
    watcher = PoseWatcher(server.viewer_url)  # a browser stays connected all along
    start_payload = first_payload_bytes(server.viewer_url)
    report = SoakReport([], (start_payload, 0))
    end = sim_hours * 3600.0

    def sample(t: float) -> None:
        parts = server_rss_mb(server)
        report.by_process.append(parts)
        report.samples.append((t, sum(parts[k] for k in SOAKED)))

    try:
        if fast:
            c.post("/api/session/pause")
            state = c.get("/api/session").json()
            next_sample = 0.0
            while state["t"] < end:
                # 60 simulated seconds a request, then a quarter second for the viewer to draw it
                state = c.post("/api/session/step", json={"periods": 6000}).json()
                time.sleep(0.25)
                if state["t"] >= next_sample:
                    sample(state["t"])
                    next_sample += sample_every
        else:
            c.put("/api/session/time-scale", json={"time_scale": 10.0})
            c.post("/api/session/play")
            t = 0.0
            while t < end:
                time.sleep(sample_every / 10.0)
                t = c.get("/api/session").json()["t"]
                sample(t)
        report.first_payload = (start_payload, first_payload_bytes(server.viewer_url))
    finally:
        watcher.close()
        c.close()
    return report


def print_soak(report: SoakReport) -> None:
    print(f"\nsoak: RSS [MB] against simulated time ({' and '.join(SOAKED)} processes together; "
          "each, and the idle workers)")
    every = max(1, len(report.samples) // 12)
    for (t, m), parts in list(zip(report.samples, report.by_process, strict=True))[::every]:
        print(f"  {t / 60:7.1f} min  {m:7.1f}   " + "  ".join(f"{k} {v:.1f}" for k, v in parts.items()))
    print(f"growth after the first simulated hour: {report.growth_per_hour():.2f} MB per simulated hour "
          "(target < 5)")
    a, b = report.first_payload
    print(f"a new browser's first 2 s: {a / 1e6:.2f} MB at the start, {b / 1e6:.2f} MB at the end")


def record_load(report: LoadReport, name: str, clients: int, beside: bool) -> None:
    """The load's headline figures as benchmarks/results/<name>.json (the docs' table)."""
    p95 = {k: statistics.quantiles(v, n=100)[94] * 1e3 for k, v in report.latencies.items() if len(v) >= 2}
    pose = report.pose
    session = [{"figure": f"p50 / p99 {row['requests']}, {clients} clients"
                          f"{', beside a 3000-run batch' if beside else ''}",
                "measured": f"{row['p50 [ms]']:.0f} / {row['p99 [ms]']:.0f} ms ({row['count']} requests)",
                "target": f"p99 < {row['p99 target [ms]']:g} ms"}
               for row in latency_rows(report, clients, beside)]
    rows = [*session,
        {"figure": "requests", "target": "",
         "measured": f"{report.requests} at {report.requests / report.seconds:.1f} req/s"},
        {"figure": "answers 5xx", "measured": report.server_errors, "target": 0},
        {"figure": "batch jobs at the end (cancelled, then given 120 s to stop)",
         "measured": f"{dict(report.jobs)}, {len(report.stuck)} stuck, "
                     f"stopped within {report.settle_s:.0f} s",
         "target": "0 stuck"},
        {"figure": "CPU time over the load", "measured": cpu_line(report), "target": ""},
        {"figure": "p95 per request kind",
         "measured": ", ".join(f"{k} {v:.0f} ms" for k, v in sorted(p95.items())), "target": "< 250 ms"},
        {"figure": "viewer pose updates during the load",
         "measured": f"{pose['mean_hz']:.1f} Hz mean, worst second {pose['worst_1s_hz']:.0f} Hz, "
                     f"worst gap {pose['worst_gap_s'] * 1e3:.0f} ms", "target": ">= 30 Hz"},
    ]
    print(f"written: {record(name, rows)}")


def record_soak(report: SoakReport) -> None:
    """The soak's figures as benchmarks/results/soak.json."""
    (_, m0), (t1, m1) = report.samples[0], report.samples[-1]
    a, b = report.first_payload
    rows = [
        {"figure": "RSS of the live process and the API's at the start", "measured": f"{m0:.0f} MB"},
        {"figure": f"the same at {t1 / 60:.0f} simulated minutes", "measured": f"{m1:.0f} MB"},
        {"figure": "growth after the first simulated hour",
         "measured": f"{report.growth_per_hour():.2f} MB per simulated hour", "target": "< 5 MB"},
        {"figure": "a new browser's first 2 s, at the start / the end",
         "measured": f"{a / 1e6:.2f} / {b / 1e6:.2f} MB"},
    ]
    print(f"written: {record('soak', rows)}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--clients", type=int, default=16)
    p.add_argument("--seconds", type=float, default=60.0)
    p.add_argument("--soak-hours", type=float, default=0.0, help="simulated hours of the soak (0: none)")
    p.add_argument("--fast", action="store_true", help="soak by stepping instead of 10x real time")
    p.add_argument("--compare-nice", action="store_true",
                   help="run the load twice: background threads at normal priority, then lowered")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.add_argument("--beside-batch", action="store_true",
                   help="a batch of 3000 runs flies on both cores all along the load")
    p.add_argument("--memory-minutes", type=float, default=0.0,
                   help="simulated minutes of play with edits, at 10x, measuring the live process (0: none)")
    p.add_argument("--record", action="store_true",
                   help="write the reads, edits and memory figures to benchmarks/results/server.json "
                        "(the server page's tables)")
    args = p.parse_args()
    figures: dict[str, list[dict[str, Any]]] = {}
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="quadavoid-load-") as tmp:
        rounds = [("0", "background threads at normal priority"), ("10", "background threads niced")] \
            if args.compare_nice else [(None, "")]
        for nice, what in rounds if args.seconds > 0 else []:
            env = {"QUADAVOID_BACKGROUND_NICE": nice} if nice else None
            server = Server(Path(tmp) / f"load{nice}", env=env)
            try:
                batch = start_batch(server) if args.beside_batch else None
                report = run_load(server, args.clients, args.seconds)
                if batch is not None:
                    httpx.post(f"{server.url}/api/batches/{batch}/cancel", timeout=120)
            finally:
                server.stop()
            figures.setdefault("latency", []).extend(latency_rows(report, args.clients, args.beside_batch))
            for row in figures["latency"][-2:]:
                print(row)
            if what:
                print(f"\n=== {what} ===")
            print_load(report)
            record_load(report, "load" if not nice else f"load-nice{nice}", args.clients, args.beside_batch)
            out[f"load{nice or ''}"] = {"requests": report.requests, "server_errors": report.server_errors,
                           "stuck": len(report.stuck), "pose": report.pose, "jobs": dict(report.jobs),
                           "p95_ms": {k: statistics.quantiles(v, n=100)[94] * 1e3
                                      for k, v in report.latencies.items() if len(v) >= 2}}
        if args.soak_hours > 0:
            server = Server(Path(tmp) / "soak")
            try:
                soak = run_soak(server, args.soak_hours, fast=args.fast)
            finally:
                server.stop()
            print_soak(soak)
            record_soak(soak)
            out["soak"] = {"growth_mb_per_sim_hour": soak.growth_per_hour(), "samples": soak.samples,
                           "first_payload": soak.first_payload}
        if args.memory_minutes > 0:
            server = Server(Path(tmp) / "memory")
            try:
                samples = run_memory(server, args.memory_minutes)
            finally:
                server.stop()
            slopes = memory_slopes(samples)
            every = max(1, len(samples) // 16)
            figures["memory"] = samples[::every] + ([samples[-1]] if (len(samples) - 1) % every else [])
            figures["memory growth"] = [
                {"while": "the history fills (first 15 simulated min)", "MB per simulated min":
                 round(slopes["filling"], 2)},
                {"while": "the history is full (after 17 simulated min)", "MB per simulated min":
                 round(slopes["full"], 2)}]
            print("\nlive process RSS with edits:", samples[::every])
            print("growth:", slopes)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.record and figures:
        from sitting import record

        print("recorded", record("server", figures))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
