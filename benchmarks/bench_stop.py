"""How long ``quadavoid serve`` takes to stop on SIGTERM: from the signal to the exit of both processes.

A real ``quadavoid serve`` (the checkout's, or ``--other`` checkouts' for a
before/after in one sitting, alternating) is started on loopback ports from
``--port``, played, and either left idle or loaded for ``--load-seconds`` by
``--clients`` threads (headless runs, trajectory downloads, state reads; the
requests in flight when the signal comes are part of what the stop waits
for). Then SIGTERM; printed per run: the seconds until the live process
exits, its exit code, whether the API's process was still alive two seconds
later, and whether stderr held a traceback; then the median per checkout
and case. The machine may be shared: the load average is printed with it.

    .venv/bin/python benchmarks/bench_stop.py [--runs 3] [--other /path/to/another/checkout]
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
from sitting import ROOT, header, load, record


def _client(url: str, kind: int, stop: threading.Event) -> None:
    with httpx.Client(base_url=url, timeout=120) as c:
        while not stop.is_set():
            try:
                if kind % 4 == 0:
                    c.post("/api/runs", json={"name": "paper-single-left"})
                elif kind % 4 == 1:
                    c.get("/api/session/trajectory", params={"format": "csv"})
                else:
                    c.get("/api/session")
            except httpx.HTTPError:
                pass


def one_stop(checkout: Path, port: int, clients: int, load_seconds: float) -> tuple[float, int, bool, bool]:
    """Seconds from SIGTERM to the live process's exit, its exit code, whether the API's
    process outlived it by two seconds, whether stderr held a traceback."""
    data = Path(tempfile.mkdtemp(prefix="bench-stop-"))
    proc = subprocess.Popen([str(checkout / ".venv/bin/quadavoid"), "serve", "--port", str(port),
                             "--viser-port", str(port + 1), "--data", str(data)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SystemExit(f"{checkout}: serve did not start")
            time.sleep(0.1)
        httpx.post(url + "/api/session/play", timeout=120)
        stop = threading.Event()
        threads = [threading.Thread(target=_client, args=(url, k, stop), daemon=True) for k in range(clients)]
        for t in threads:
            t.start()
        time.sleep(load_seconds if clients else 2.0)
        children = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                                  text=True).stdout.split()
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _, err = proc.communicate()
        seconds = time.monotonic() - t0
        stop.set()
        time.sleep(2.0)
        api_left = any(Path(f"/proc/{pid}").exists() and "spawn_main" in
                       Path(f"/proc/{pid}/cmdline").read_text(errors="replace") for pid in children)
        return seconds, proc.returncode, api_left, "Traceback" in err
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
        shutil.rmtree(data, ignore_errors=True)


def _commit(checkout: Path) -> str:
    """The checkout's commit (``+changes`` if its tree differs), which names its rows."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(checkout), *args], capture_output=True,
                              text=True).stdout.strip()
    return git("rev-parse", "--short", "HEAD") + ("+changes" if git("status", "--porcelain", "-uno") else "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--load-seconds", type=float, default=10.0)
    ap.add_argument("--port", type=int, default=25100)
    ap.add_argument("--other", type=Path, action="append", default=[],
                    help="another checkout (with its .venv) to measure in the same sitting")
    args = ap.parse_args()
    print(header())
    checkouts = [ROOT, *args.other]
    times: dict[tuple[str, str], list[float]] = {}
    for k in range(args.runs):
        for case, clients in (("idle", 0), ("load", args.clients)):
            for checkout in checkouts:
                s, code, api_left, tb = one_stop(checkout, args.port, clients, args.load_seconds)
                times.setdefault((str(checkout), case), []).append(s)
                print(f"  run {k + 1} {case:4} {checkout}: {s:5.2f} s, exit {code}, API's process left "
                      f"{api_left}, traceback {tb}, load {load()}", flush=True)
    rows = []
    for (checkout, case), values in times.items():
        print(f"{checkout} {case}: median {statistics.median(values):.2f} s "
              f"({', '.join(f'{v:.2f}' for v in values)})")
        rows.append({"build": _commit(Path(checkout)), "case": "idle" if case == "idle" else
                     f"after {args.load_seconds:g} s of {args.clients} clients",
                     "median [s]": round(statistics.median(values), 2),
                     "runs [s]": ", ".join(f"{v:.2f}" for v in values)})
    print(f"written: {record('stop', rows)}")


if __name__ == "__main__":
    sys.exit(main())
