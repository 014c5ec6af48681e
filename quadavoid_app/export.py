"""Trajectory exports: CSV text and a JSON-ready dict, shared by the API and the CLI.

CSV, JSON and Parquet carry the same columns (:func:`export_header`): those
of :data:`~quadavoid_app.core.TRAJECTORY_COLUMNS` in export units (degrees
for angles), one row per logged sample, followed by the distance Dt to each
obstacle (``dist_O1`` [m]) and, when any obstacle moves, every obstacle's
centre (``O1_x``, ``O1_y``, ``O1_z`` [m]). Non-finite numbers (an angle with no
obstacle in view, the clearance of a scene without obstacles) are empty
cells in CSV and ``null`` in JSON and Parquet, so the JSON is always strict JSON.

The live session may fly a ghost beside the vehicle (another law through the
same scene): :func:`flights_csv` and :func:`flights_json` export both, each
labelled by the law it flies.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .core import TRAJECTORY_COLUMNS, Scenario, SceneResult, Trajectory

__all__ = [
    "DISTANCE_PREFIX",
    "export_columns",
    "trajectory_csv",
    "trajectory_json",
    "LABEL_COLUMNS",
    "scene_flights",
    "scene_json",
    "Flight",
    "FlightLaw",
    "flights_csv",
    "flights_json",
    "export_header",
    "trajectory_parquet",
    "flights_parquet",
    "PARQUET_MEDIA_TYPE",
    "every_nth",
    "every_nth_flight",
]

DISTANCE_PREFIX = "dist_"
"""Name of the column holding Dt to obstacle ``O1``: ``dist_O1`` [m]."""

LABEL_COLUMNS = ("vehicle", "law")
"""The columns :func:`flights_csv` ends each row with: which vehicle (``vehicle`` or
``ghost``) and the law it flies."""

FlightLaw = str | tuple[str, Sequence[str]]
Flight = tuple[str, FlightLaw, Trajectory]
"""One vehicle of a flight: its label (``vehicle``, ``ghost``), its law, its trajectory. The
law is the one it flies, or, when the law was changed in flight, (the one it flies now,
the one each sample was flown under)."""

PARQUET_MEDIA_TYPE = "application/vnd.apache.parquet"
"""The media type of a Parquet file (registered with IANA)."""

_UNITS = dict(TRAJECTORY_COLUMNS)
_TEXT_COLUMNS = frozenset(("mode", "obstacle", *LABEL_COLUMNS))
"""Columns of strings; every other column holds numbers."""
_DECIMALS = 6


def export_columns(columns: Sequence[str] | None = None) -> list[str]:
    """The trajectory columns exported, all of them by default; unknown names raise ValueError."""
    names = list(columns) if columns is not None else [c for c, _ in TRAJECTORY_COLUMNS]
    unknown = [c for c in names if c not in _UNITS]
    if unknown:
        raise ValueError(f"unknown trajectory column(s): {', '.join(unknown)}")
    return names


def _numbers(values: np.ndarray) -> list[float | None]:
    """Rounded floats, None for non-finite values."""
    a = np.round(np.asarray(values, dtype=float), _DECIMALS)
    out: list[float | None] = a.tolist()
    finite = np.isfinite(a)
    if not finite.all():
        out = [v if ok else None for v, ok in zip(out, finite.tolist(), strict=True)]
    return out


def _column_lists(traj: Trajectory, names: Sequence[str], distances: bool) -> list[list[Any]]:
    cols: list[list[Any]] = []
    for name in names:
        col = traj.column(name)
        cols.append(list(col) if isinstance(col, list) else _numbers(col))
    if distances:
        for j in range(len(traj.obstacle_ids)):
            cols.append(_numbers(traj.distances[:, j]))
        if traj.obstacle_positions is not None:
            for j in range(len(traj.obstacle_ids)):
                for c in range(3):
                    cols.append(_numbers(traj.obstacle_positions[:, j, c]))
    return cols


def _position_names(traj: Trajectory) -> list[str]:
    if traj.obstacle_positions is None:
        return []
    return [f"{i}_{c}" for i in traj.obstacle_ids for c in "xyz"]


def export_header(traj: Trajectory, columns: Sequence[str] | None = None, *,
                  distances: bool = True) -> tuple[list[str], list[str]]:
    """The names and units of the exported columns of ``traj``, as every format writes them:
    the trajectory columns, then ``dist_<id>`` per obstacle and, when any obstacle moves,
    ``<id>_x``, ``<id>_y``, ``<id>_z`` per obstacle (all [m])."""
    names = export_columns(columns)
    header = _csv_header(traj, names, distances)
    return header, [_UNITS[c] for c in names] + ["m"] * (len(header) - len(names))


def trajectory_csv(traj: Trajectory, columns: Sequence[str] | None = None, *,
                   distances: bool = True) -> str:
    """The trajectory as CSV text: a header row, then one row per sample.

    Args:
        traj: The trajectory.
        columns: Trajectory columns to write, in order (default: all of
            :data:`~quadavoid_app.core.TRAJECTORY_COLUMNS`).
        distances: Append a ``dist_<id>`` column per obstacle (Dt in [m]).
    """
    names = export_columns(columns)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_csv_header(traj, names, distances))
    _write_rows(writer, traj, names, distances, ())
    return buf.getvalue()


def _csv_header(traj: Trajectory, names: list[str], distances: bool) -> list[str]:
    return names + ([DISTANCE_PREFIX + i for i in traj.obstacle_ids] + _position_names(traj)
                    if distances else [])


def _write_rows(writer: Any, traj: Trajectory, names: list[str], distances: bool,
                tail: tuple[str, ...], laws: Sequence[str] | None = None) -> None:
    cols = _column_lists(traj, names, distances)
    for k, row in enumerate(zip(*cols, strict=True)):
        end = list(tail) if laws is None else [*tail, laws[k]]
        writer.writerow(["" if v is None else v for v in row] + end)


def _row_laws(law: FlightLaw, n: int) -> list[str]:
    """The law of each of ``n`` samples."""
    return [law] * n if isinstance(law, str) else list(law[1])


def _law_now(law: FlightLaw) -> str:
    return law if isinstance(law, str) else law[0]


def every_nth_flight(flight: Flight, n: int) -> Flight:
    """Every ``n``-th sample of one vehicle's flight, as :func:`every_nth`."""
    label, law, traj = flight
    thinned = law if isinstance(law, str) else (law[0], list(law[1])[::n])
    return label, thinned, every_nth(traj, n)


def flights_csv(flights: Sequence[Flight], columns: Sequence[str] | None = None) -> str:
    """The vehicles flown through one scene (the live session's vehicle and its ghost) as
    one CSV: the header of :func:`trajectory_csv` plus :data:`LABEL_COLUMNS`, then the
    rows of each vehicle in turn, each ending with its label and the law it was flown under.

    Args:
        flights: (label, law, trajectory) of each vehicle, the vehicle first; they share
            the scene, so their obstacles are the same.
        columns: As for :func:`trajectory_csv`.
    """
    names = export_columns(columns)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(_csv_header(flights[0][2], names, True) + list(LABEL_COLUMNS))
    for label, law, traj in flights:
        _write_rows(writer, traj, names, True, (label,), _row_laws(law, len(traj)))
    return buf.getvalue()


def flights_json(flights: Sequence[Flight], columns: Sequence[str] | None = None) -> dict[str, Any]:
    """The vehicles flown through one scene as one JSON-ready dict: the vehicle's trajectory
    as :func:`trajectory_json` gives it, with its ``law`` (the one it flies now),
    ``laws`` (the law each row was flown under) and ``ghost``: null, or the ghost's
    trajectory in the same shape with its ``law`` and ``laws``."""
    def one(label: str, law: FlightLaw, traj: Trajectory) -> dict[str, Any]:
        laws = _row_laws(law, len(traj))
        body = trajectory_json(traj, columns)
        # the columns of flights_csv: each row ends with its vehicle and law
        body["columns"] += list(LABEL_COLUMNS)
        body["units"] += [""] * len(LABEL_COLUMNS)
        for row, row_law in zip(body["rows"], laws, strict=True):
            row += [label, row_law]
        return {"law": _law_now(law), "laws": laws, **body}

    out = one(*flights[0])
    out["ghost"] = None
    if len(flights) > 1:
        out["ghost"] = one(*flights[1])
    return out


def trajectory_json(traj: Trajectory, columns: Sequence[str] | None = None) -> dict[str, Any]:
    """The trajectory as a JSON-ready dict.

    Shape::

        {"columns": ["t", "x", ..., "dist_O1"], "units": ["s", "m", ..., "m"],
         "rows": [[0.0, 1.0, ..., 15.65], ...],   # one list per sample, the CSV's columns
         "obstacles": ["O1", ...],
         "distances": [[15.65, ...], ...],        # Dt [m] per sample, per obstacle
         "samples": 1020}

    plus, when any obstacle moves, ``"obstacle_positions"``: per sample, per
    obstacle, its centre [x, y, z] [m] (also in the rows, as the CSV's
    ``O1_x``, ``O1_y``, ``O1_z`` columns).

    ``mode`` and ``obstacle`` cells are strings (``obstacle`` is "" when none
    is in focus); every other cell is a number or null.
    """
    names = export_columns(columns)
    header, units = export_header(traj, names)
    cols = _column_lists(traj, names, distances=True)
    dist_cols = cols[len(names):len(names) + len(traj.obstacle_ids)]
    n = len(traj)
    dist_rows = [list(r) for r in zip(*dist_cols, strict=True)] if dist_cols else [[] for _ in range(n)]
    out: dict[str, Any] = {
        "columns": header,
        "units": units,
        "rows": [list(r) for r in zip(*cols, strict=True)] if cols else [],
        "obstacles": list(traj.obstacle_ids),
        "distances": dist_rows,
        "samples": len(traj),
    }
    if traj.obstacle_positions is not None:
        # null where an obstacle was not in the scene (added or removed in a live flight)
        pos = np.round(traj.obstacle_positions, _DECIMALS)
        listed = pos.tolist()
        if not np.isfinite(pos).all():
            listed = [[[c if math.isfinite(c) else None for c in p] for p in row] for row in listed]
        out["obstacle_positions"] = listed
    return out


def _parquet(header: list[str], units: list[str], cols: list[list[Any]]) -> bytes:
    """A Parquet file of the columns ``cols`` named ``header``: strings for the text columns,
    float64 (null for an undefined value) for the others; each column's unit in its field's
    metadata (``unit``)."""
    import pyarrow as pa  # a dependency; imported here so that CSV and JSON never load it
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name, unit, col in zip(header, units, cols, strict=True):
        kind = pa.string() if name in _TEXT_COLUMNS else pa.float64()
        fields.append(pa.field(name, kind, metadata={"unit": unit}))
        arrays.append(pa.array(col, type=kind))
    sink = pa.BufferOutputStream()
    pq.write_table(pa.Table.from_arrays(arrays, schema=pa.schema(fields)), sink)
    return bytes(sink.getvalue().to_pybytes())


def trajectory_parquet(traj: Trajectory, columns: Sequence[str] | None = None) -> bytes:
    """The trajectory as a Parquet file: the columns of :func:`trajectory_csv`, one row per sample."""
    names = export_columns(columns)
    header, units = export_header(traj, names)
    return _parquet(header, units, _column_lists(traj, names, distances=True))


def flights_parquet(flights: Sequence[Flight], columns: Sequence[str] | None = None) -> bytes:
    """The vehicles flown through one scene as one Parquet file: the columns and rows of
    :func:`flights_csv` (each row ending with its vehicle and the law it was flown under)."""
    names = export_columns(columns)
    header, units = export_header(flights[0][2], names)
    cols: list[list[Any]] = [[] for _ in range(len(header) + len(LABEL_COLUMNS))]
    for label, law, traj in flights:
        for col, values in zip(cols, _column_lists(traj, names, distances=True), strict=False):
            col += values
        cols[-2] += [label] * len(traj)
        cols[-1] += _row_laws(law, len(traj))
    return _parquet(header + list(LABEL_COLUMNS), units + [""] * len(LABEL_COLUMNS), cols)


def every_nth(traj: Trajectory, n: int) -> Trajectory:
    """Every ``n``-th sample of ``traj`` (the first one included), for a lower sampling rate."""
    if n < 1 or not math.isfinite(n):
        raise ValueError("n must be a positive integer")
    if n == 1:
        return traj
    positions = None if traj.obstacle_positions is None else traj.obstacle_positions[::n]
    return Trajectory(traj.samples[::n], traj.distances[::n], traj.obstacle_ids, positions,
                      traj.vehicle, traj.vehicle_ids)


def scene_flights(scenario: Scenario, result: SceneResult) -> list[Flight]:
    """A scene's vehicles as flights for :func:`flights_csv` and :func:`scene_json`:
    (vehicle id, its law, its trajectory) each, in the scenario's order."""
    laws = {f.vehicle_id: f.controller.law for f in scenario.flights()}
    return [(r.vehicle, laws.get(r.vehicle, scenario.controller.law), r.trajectory)
            for r in result.vehicles]


def scene_json(flights: Sequence[Flight], columns: Sequence[str] | None = None) -> dict[str, Any]:
    """The vehicles of a scene as one JSON-ready dict: the columns of :func:`flights_csv`
    (each row ending with its ``vehicle`` and ``law``), every vehicle's rows in turn,
    ``vehicles`` their ids and ``samples`` the rows' count; ``obstacles`` and
    ``distances`` (a row per row) as in :func:`trajectory_json`."""
    rows: list[list[Any]] = []
    distances: list[list[Any]] = []
    head: dict[str, Any] = {}
    for label, law, traj in flights:
        body = trajectory_json(traj, columns)
        if not head:
            head = {"columns": body["columns"] + list(LABEL_COLUMNS),
                    "units": body["units"] + [""] * len(LABEL_COLUMNS),
                    "obstacles": body["obstacles"]}
        for row, row_law in zip(body["rows"], _row_laws(law, len(traj)), strict=True):
            rows.append(row + [label, row_law])
        distances += body["distances"]
    return {**head, "rows": rows, "distances": distances,
            "vehicles": [label for label, _, _ in flights], "samples": len(rows)}
