"""The quadavoid command: serve, run, batch, scenarios.

Errors in input are one line on stderr naming the field, exit status 2,
never a traceback.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from . import __version__
from .errors import InvalidInput, QuadavoidError
from .paths import scenario_dir

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _port(text: str) -> int:
    """A TCP port number for argparse: 1 to 65535."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port number (1 to 65535)")
    return port


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    """``["k1=0.5", "sim.duration=60"]`` -> ``{"k1": 0.5, "sim.duration": 60}`` (values as JSON)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InvalidInput("--set", f"{item!r} is not KEY=VALUE")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        out[key] = value
    return out


def _load_with_overrides(name: str, overrides: dict[str, Any], scenario_dir: Path | None):
    from .scenario_io import (
        apply_overrides,
        find_scenario_file,
        load_scenario,
        read_json_file,
        scenario_from_dict,
    )

    if not overrides:
        return load_scenario(name, scenario_dir)
    p = Path(name)
    by_path = p.suffix == ".json" or p.exists()
    data = read_json_file(p if by_path else find_scenario_file(name, scenario_dir))
    folder = p.parent if by_path else scenario_dir
    if not isinstance(data, dict):
        raise InvalidInput("", "a scenario must be a JSON object")
    return scenario_from_dict(apply_overrides(data, overrides), folder)


def _format_event(ev: Any) -> str:
    detail = []
    if ev.side:
        detail.append(f"side {ev.side}")
    if ev.distance is not None:
        detail.append(f"Dt {ev.distance:.3f} m")
    if ev.alpha_deg is not None:
        detail.append(f"alpha {ev.alpha_deg:.1f} deg")
    return f"  {ev.t:8.2f}  {ev.type:<11} {ev.obstacle or '':<8} {', '.join(detail)}"


GRAZE_M = 0.0005
"""A least clearance under this [m] (half a millimetre) is reported as grazing."""


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def distance_to_target(result: Any, scenario: Any) -> float | None:
    """Horizontal distance from the last logged position to the target [m]."""
    traj = result.trajectory
    if len(traj) == 0:
        return None
    x, y = float(traj.raw("x")[-1]), float(traj.raw("y")[-1])
    return float(((x - scenario.target[0]) ** 2 + (y - scenario.target[1]) ** 2) ** 0.5)


def _closest_obstacle(result: Any, scenario: Any) -> str | None:
    """The obstacle whose boundary sphere the flight came closest to."""
    traj = result.trajectory
    if len(traj) == 0 or not traj.obstacle_ids:
        return None
    import numpy as np

    radii = np.array([scenario.obstacle(i).radius + scenario.vehicle.radius for i in traj.obstacle_ids])
    gaps = traj.distances - radii
    if not np.isfinite(gaps).any():
        return None
    return traj.obstacle_ids[int(np.nanargmin(np.nanmin(gaps, axis=0)))]


def _summary(result: Any, scenario: Any, overrides: dict[str, Any] | None = None) -> str:
    d = result.to_dict()
    when = d["arrival_time"] if d["arrival_time"] is not None else d["end_time"]
    head = f"{result.scenario}: {d['outcome']} at t = {when:.2f} s"
    if d["outcome"] != "arrived":
        left = distance_to_target(result, scenario)
        if left is not None:
            head += f", {left:.2f} m from T"
    lines = [head]
    if overrides:
        lines.append("  overrides     " + ", ".join(f"{k}={json.dumps(v)}" for k, v in overrides.items()))
    clear = d["min_clearance"]
    if clear is None:
        lines.append("  no obstacles")
    else:
        text = f"  least clearance {1000.0 * clear:.2f} mm (Dt - R at its smallest)"
        if 0.0 <= clear < GRAZE_M:
            near = _closest_obstacle(result, scenario)
            text += (f": grazed the boundary sphere{' of ' + near if near else ''} "
                     "(touched it, did not enter it)")
        lines.append(text)
    from .oracle import solvability  # scipy is loaded only for this line

    found = None if any(o.moving for o in scenario.obstacles) else solvability(scenario)
    if found is None:
        lines.append(f"  path length   {d['path_length']:.2f} m")
    elif found.shortest is None:
        lines.append(f"  path length   {d['path_length']:.2f} m (no path to the target: unsolvable)")
    else:
        lines.append(f"  path length   {d['path_length']:.2f} m (shortest {found.shortest:.2f} m, "
                     f"ratio {d['path_length'] / found.shortest:.2f})")
    if "max_speed" in d:
        lines.append(f"  max speed     {d['max_speed']:.2f} m/s, "
                     f"max yaw rate {d['max_yaw_rate_deg']:.1f} deg/s")
    lines.append("  events:")
    lines.append(f"  {'t [s]':>8}  {'type':<11} {'obstacle':<8} detail")
    lines.extend(_format_event(e) for e in result.events)
    for w in result.warnings:
        lines.append(f"  warning: {w}")
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .core import simulate

    overrides = _parse_set(args.set or [])
    sc = _load_with_overrides(args.scenario, overrides, scenario_dir(args))
    if args.rate is not None:
        from .core import LIMITS

        if not 0 < args.rate <= min(LIMITS.max_log_rate, 1.0 / sc.sim.dt):
            raise InvalidInput("--rate", f"must be in (0, {min(LIMITS.max_log_rate, 1.0 / sc.sim.dt):g}] Hz")
        sc = replace(sc, sim=replace(sc.sim, log_rate=args.rate))
    out_path = Path(args.out) if args.out else None
    if out_path is not None and out_path.suffix.lower() not in (".csv", ".json", ".mcap", ".rrd"):
        raise InvalidInput("--out", "must end in .csv, .json, .mcap or .rrd")
    anim_path = Path(args.animate) if args.animate else None
    if anim_path is not None and anim_path.suffix.lower() not in (".gif", ".mp4"):
        raise InvalidInput("--animate", "must end in .gif or .mp4")
    if sc.vehicles:
        return _run_scene(args, sc, out_path, anim_path)
    result = simulate(sc)
    if out_path is not None:
        from .export import trajectory_csv, trajectory_json

        out_path.parent.mkdir(parents=True, exist_ok=True)
        if out_path.suffix.lower() == ".mcap":
            from .mcap_export import write_mcap

            write_mcap(out_path, sc, result.trajectory, result.events)
        elif out_path.suffix.lower() == ".rrd":
            from .rerun_export import write_rrd

            try:
                write_rrd(out_path, sc, result.trajectory, result.events)
            except ImportError as exc:
                raise InvalidInput("--out", str(exc)) from exc
        elif out_path.suffix.lower() == ".csv":
            out_path.write_text(trajectory_csv(result.trajectory), encoding="utf-8")
        else:
            out_path.write_text(json.dumps(trajectory_json(result.trajectory)), encoding="utf-8")
    plots: list[str] = []
    if args.plot:
        from .plots import plot_run

        plots = plot_run(result, args.plot, sc)
    if anim_path is not None:
        from .animation import animate_run

        animate_run(result, sc, anim_path)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(_summary(result, sc, overrides))
        if out_path is not None:
            print(f"  trajectory: {out_path} ({len(result.trajectory)} samples at {sc.sim.log_rate:g} Hz)")
        if plots:
            print(f"  plots: {len(plots)} PNG files in {args.plot}")
        if anim_path is not None:
            print(f"  animation: {anim_path} (top-down, real time)")
    return 0


def _run_scene(args: argparse.Namespace, sc: Any, out_path: Path | None,
               anim_path: Path | None) -> int:
    """``run`` on a scenario of several vehicles: every vehicle's outcome; one file for all."""
    from .core import simulate_scene

    if args.plot:
        raise InvalidInput("--plot", "draws one vehicle's run; this scenario has several "
                           "(export them with --out)")
    if anim_path is not None:
        raise InvalidInput("--animate", "draws one vehicle's run; this scenario has several "
                           "(export them with --out)")
    result = simulate_scene(sc)
    if out_path is not None:
        from .export import flights_csv, scene_flights, scene_json

        out_path.parent.mkdir(parents=True, exist_ok=True)
        flights = scene_flights(sc, result)
        suffix = out_path.suffix.lower()
        if suffix == ".mcap":
            from .mcap_export import write_scene_mcap

            write_scene_mcap(out_path, sc, result)
        elif suffix == ".csv":
            out_path.write_text(flights_csv(flights), encoding="utf-8")
        else:
            out_path.write_text(json.dumps(scene_json(flights)), encoding="utf-8")
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
        return 0
    d = result.to_dict()
    span = d["makespan"]
    head = f"{result.scenario}: {d['outcome']}, {d['arrived']} of {d['n_vehicles']} vehicles arrived"
    lines = [head + (f", the last at t = {span:.2f} s" if span is not None else "")]
    sep = d["min_separation"]
    if sep is not None:
        lines.append(f"  least separation {sep:.3f} m (between two vehicles' surfaces, 3D)")
    hit = d["first_collision"]
    if hit is not None:
        lines.append(f"  first collision at t = {hit['t']:.2f} s: {hit['vehicle']} with {hit['with']}")
    lines.append(f"  {'vehicle':<10} {'outcome':<9} {'t [s]':>8} {'path [m]':>9} {'clearance [m]':>14}")
    for r in result.vehicles:
        v = r.to_dict()
        when = v["arrival_time"] if v["arrival_time"] is not None else v["end_time"]
        clear = "-" if v["min_clearance"] is None else f"{v['min_clearance']:.3f}"
        lines.append(f"  {r.vehicle:<10} {v['outcome']:<9} {when:8.2f} {v['path_length']:9.2f} "
                     f"{clear:>14}")
    print("\n".join(lines))
    if out_path is not None:
        samples = sum(len(r.trajectory) for r in result.vehicles)
        print(f"  trajectories: {out_path} ({samples} samples of {len(result.vehicles)} vehicles "
              f"at {sc.sim.log_rate:g} Hz)")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from .paths import shipped_scenario_dir
    from .scenario_io import list_scenarios

    directory = scenario_dir(args)
    items = list_scenarios(directory)
    if args.json:
        print(json.dumps(items, indent=2))
        return 0
    if not items:
        print(f"no scenarios in {directory} or {shipped_scenario_dir()}")
        return 0
    width = max(len(i["name"]) for i in items)
    for item in items:
        extra = f"  (error: {item['error']})" if "error" in item else ""
        mine = "  [yours, in place of the shipped one]" if "shadows" in item else (
            "  [yours]" if item["source"] == "user" else "")
        count = _plural(item["obstacles"], "obstacle")
        print(f"{item['name']:<{width}}  {count:>12}  {item['title']}{mine}{extra}")
    print(f"\nyour scenarios: {directory}")
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from .server import serve

    if args.replay is not None and args.scenario is not None:
        raise InvalidInput("--replay", "give a scenario or --replay RUN_ID, not both")
    serve(args.scenario, host=args.host, port=args.port, viser_port=args.viser_port,
          scenario_dir=scenario_dir(args), data_dir=args.data, scheduler=args.scheduler, replay=args.replay,
          token=args.token or os.environ.get("QUADAVOID_TOKEN") or None,
          allowed_hosts=args.allowed_host or (), max_queued_jobs=args.max_queued_jobs)
    return 0


def add_folder_options(sp: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--data`` and ``--scenario-dir``: where the user's files are (see :mod:`quadavoid_app.paths`)."""
    sp.add_argument("--data", type=Path, default=None, metavar="DIR",
                    help="your data folder: stored runs, batch jobs and scenarios/ "
                         "(default: $QUADAVOID_DATA or ~/.local/share/quadavoid)")
    sp.add_argument("--scenario-dir", "--scenarios", dest="scenario_dir", type=Path, default=None,
                    metavar="DIR", help="your scenarios, listed beside the shipped ones (the server "
                                        "saves there; default: $QUADAVOID_SCENARIOS or scenarios/ in "
                                        "the data folder)")
    return sp


def _did_you_mean(exc: QuadavoidError, args: argparse.Namespace) -> str:
    """" (did you mean 'paper-single-left'?)" for a scenario name with a close match."""
    from .errors import NotFound

    if not (isinstance(exc, NotFound) and exc.kind.startswith("scenario")):
        return ""
    import difflib

    from .scenario_io import list_scenarios

    try:
        folder = scenario_dir(args) if hasattr(args, "scenario_dir") else None
        names = [item["name"] for item in list_scenarios(folder)]
    except (OSError, QuadavoidError):
        return ""
    wanted = Path(exc.name).stem
    close = difflib.get_close_matches(wanted, names, n=3, cutoff=0.6)
    if not close:
        return f" (see 'quadavoid scenarios' for the {len(names)} there are)"
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``quadavoid`` command."""
    p = _Parser(prog="quadavoid", description=__doc__.splitlines()[0],
                formatter_class=argparse.RawDescriptionHelpFormatter,
                epilog=("examples:\n"
                        "  quadavoid serve                    # the live viewer and the API\n"
                        "  quadavoid run paper-single-left    # one headless run\n"
                        "  quadavoid COMMAND --help           # each command's options"))
    p.add_argument("--version", action="version", version=f"quadavoid {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser(
        "serve", help="the live flight in a 3D viewer, with the JSON API and its landing page",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=(
            "Fly a scenario live and serve it. Two processes under a supervisor: the live\n"
            "process flies the scenario in real time and serves the 3D viewer (--viser-port,\n"
            "default 8080); the API's process serves the JSON API, its landing page and the\n"
            "OpenAPI docs at /docs (--port, default 8000) on the same live flight, and flies\n"
            "headless runs and batch jobs in processes of its own at a lower priority (they\n"
            "end with it).\n"
            "The supervisor starts again a process that ends: the live one with the scene it\n"
            "last had, the API's with its batch jobs marked interrupted and resumable; it says\n"
            "so on stderr and in GET /api/health. Both listen on 127.0.0.1 unless --host says\n"
            "otherwise; beyond loopback a --token is required. Stored runs, batch jobs and\n"
            "your scenarios live in the data folder (--data). The flight starts when a browser\n"
            "has first drawn the viewer, or at Play. Ctrl-C or SIGTERM stops everything.\n"
            "From a checkout: make run PORT=8000 VISER_PORT=8080 DATA=./data"),
        epilog=("examples:\n"
                "  quadavoid serve                            # paper-single-left, on 127.0.0.1\n"
                "  quadavoid serve paper-multi-18-24 --data ./data\n"
                "  quadavoid serve --host 0.0.0.0 --token \"$(openssl rand -hex 16)\"\n"
                "  quadavoid serve --replay RUN_ID            # scrub a stored run, read-only"))
    s.add_argument("scenario", nargs="?", default=None,
                   help="file path or scenario name (default: paper-single-left)")
    s.add_argument("--host", default="127.0.0.1",
                   help="interface both processes listen on (default: 127.0.0.1, this machine only)")
    s.add_argument("--port", type=_port, default=8000,
                   help="port of the API's process: JSON API, landing page, /docs (default: 8000)")
    s.add_argument("--viser-port", type=_port, default=8080,
                   help="port of the live process's 3D viewer (default: 8080)")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler for the batch jobs, tcp://HOST:8786 (default: a process of their "
                        "own on this machine, on every core)")
    s.add_argument("--token", default=None, metavar="SECRET",
                   help="secret every request must present (Authorization: Bearer SECRET; the printed "
                        "links set a cookie for the page and the viewer); required to listen beyond "
                        "loopback (default: $QUADAVOID_TOKEN)")
    s.add_argument("--allowed-host", action="append", metavar="NAME",
                   help="another host name the server answers to, besides loopback (repeatable)")
    s.add_argument("--max-queued-jobs", type=int, default=8, metavar="N",
                   help="batch jobs queued or running at once; more are refused (429) (default: 8)")
    s.add_argument("--replay", default=None, metavar="RUN_ID",
                   help="replay a stored run read-only (its timeline to scrub) instead of a scenario")
    add_folder_options(s)
    s.set_defaults(func=_cmd_serve)

    r = sub.add_parser(
        "run", help="one headless run: the outcome, the events, files on request",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Fly one scenario to its end without a viewer and print the outcome, the least "
                    "clearance, the path length and the event table.",
        epilog=("examples:\n"
                "  quadavoid run paper-single-left\n"
                "  quadavoid run scenarios/paper-single-left.json --json\n"
                "  quadavoid run paper-multi-18-24 --set k1=0.5 --set sim.duration=60 --out traj.csv\n"
                "  quadavoid run paper-single-left --plot figures/ --animate flight.gif"))
    r.add_argument("scenario", help="file path or scenario name (see `quadavoid scenarios`)")
    r.add_argument("--json", action="store_true", help="print the run result as JSON")
    r.add_argument("--out", metavar="FILE",
                   help="write the trajectory (.csv or .json), or the whole run for Foxglove (.mcap) "
                        "or Rerun (.rrd, with the rerun extra)")
    r.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a field, e.g. k1=0.5 or sim.duration=60 (repeatable)")
    r.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="trajectory sampling rate (default: the scenario's, 50 Hz)")
    r.add_argument("--plot", metavar="DIR", help="write the paper's figures as PNG files")
    r.add_argument("--animate", metavar="FILE",
                   help="write a top-down animation of the flight with its cones (.gif; .mp4 needs ffmpeg)")
    add_folder_options(r)
    r.set_defaults(func=_cmd_run)

    ls = sub.add_parser(
        "scenarios", help="list the shipped scenarios and yours",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="List every scenario a name can load: the shipped ones and those in your "
                    "scenarios folder (yours first where the names meet).",
        epilog="examples:\n  quadavoid scenarios\n  quadavoid scenarios --json --data ./data")
    ls.add_argument("--json", action="store_true", help="print the list as JSON")
    add_folder_options(ls)
    ls.set_defaults(func=_cmd_scenarios)

    from .batch.cli import add_batch_parser, run_batch_command

    add_folder_options(add_batch_parser(sub)).set_defaults(func=run_batch_command)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``quadavoid`` command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except QuadavoidError as exc:
        print(f"quadavoid: error: {exc}{_did_you_mean(exc, args)}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"quadavoid: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
