"""How long ``quadavoid serve`` takes to serve again after ``kill -9`` of one of its processes.

A real server (bench_load's :class:`Server`) with its workers ready; then, ``--times`` times
each, the live process or the API's process is killed outright and the clock runs until the
server serves again:

- the live process: ``GET /api/session`` answers 200 from a new live process with its kernel
  loaded (``warming`` false) and the viewer's port answers;
- the API's process: ``GET /api/health`` answers 200 from a new API process.

Also checked each time: nothing of the killed process's tree is left running. Printed: each
time, the median and the worst, with the load average; ``--record`` writes
benchmarks/results/restart.json (docs/server.md's table).

    .venv/bin/python benchmarks/bench_restart.py [--times 3] [--record]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_load import Server, _children  # noqa: E402
from sitting import record  # noqa: E402

TIMEOUT_S = 180.0
"""Give up waiting for the server after this long [s]."""


def _tree(pid: int) -> list[int]:
    out = [pid]
    for child in _children(pid):
        out += _tree(child)
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def _health(server: Server) -> dict | None:
    try:
        r = httpx.get(server.url + "/api/health", timeout=5)
    except httpx.HTTPError:
        return None
    return r.json() if r.status_code == 200 else None


def _live_serves(server: Server, killed: int) -> bool:
    health = _health(server)
    if health is None or health["processes"]["live"]["pid"] in (None, killed):
        return False
    try:
        state = httpx.get(server.url + "/api/session", timeout=5)
        viewer = httpx.get(server.viewer_url + "/", timeout=5)
    except httpx.HTTPError:
        return False
    return state.status_code == 200 and not state.json()["warming"] and viewer.status_code == 200


def _api_serves(server: Server, killed: int) -> bool:
    health = _health(server)
    return health is not None and health["processes"]["api"]["pid"] not in (None, killed)


def _ready(server: Server) -> None:
    end = time.monotonic() + TIMEOUT_S
    while time.monotonic() < end:
        health = _health(server)
        if health is not None and health["status"] == "ok" and health["workers"]["ready"]:
            try:
                if not httpx.get(server.url + "/api/session", timeout=5).json()["warming"]:
                    return
            except httpx.HTTPError:
                pass
        time.sleep(0.2)
    raise RuntimeError("the server did not get ready")


def kill_and_time(server: Server, role: str) -> tuple[float, int]:
    """Kill ``role``'s process; seconds until the server serves again, and what of the killed
    process's tree is still running then (waited up to 30 s more)."""
    _ready(server)
    pid = server.roles()[role]
    doomed = _tree(pid)
    t0 = time.monotonic()
    os.kill(pid, signal.SIGKILL)
    serves = _live_serves if role == "live" else _api_serves
    while not serves(server, pid):
        if time.monotonic() - t0 > TIMEOUT_S:
            raise RuntimeError(f"the server did not serve again within {TIMEOUT_S:g} s")
        time.sleep(0.05)
    took = time.monotonic() - t0
    end = time.monotonic() + 30.0
    while any(_alive(p) for p in doomed) and time.monotonic() < end:
        time.sleep(0.1)
    return took, sum(_alive(p) for p in doomed)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--times", type=int, default=3, help="kills of each process")
    p.add_argument("--record", action="store_true", help="write benchmarks/results/restart.json")
    args = p.parse_args()
    before = os.getloadavg()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in before)}")
    took: dict[str, list[float]] = {"live": [], "api": []}
    left = 0
    with tempfile.TemporaryDirectory(prefix="quadavoid-restart-") as tmp:
        server = Server(Path(tmp))
        try:
            for k in range(args.times):
                for role in ("live", "api"):
                    seconds, alive = kill_and_time(server, role)
                    took[role].append(seconds)
                    left += alive
                    print(f"{role} #{k + 1}: serving again after {seconds:.2f} s; "
                          f"left running of its tree: {alive}; load {os.getloadavg()[0]:.1f}", flush=True)
        finally:
            server.stop()
    after = os.getloadavg()
    print(f"load average after: {' '.join(f'{x:.2f}' for x in after)}")
    rows = []
    for role, what in (("live", "the live process"), ("api", "the API's process")):
        t = took[role]
        rows.append({"kill -9 of": what, "times": len(t), "median [s]": round(statistics.median(t), 2),
                     "worst [s]": round(max(t), 2), "target [s]": 10.0})
        print(rows[-1])
    rows.append({"kill -9 of": "either: processes of the killed tree left running", "times": 2 * args.times,
                 "median [s]": "", "worst [s]": left, "target [s]": 0})
    if args.record:
        print("written:", record("restart", rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
