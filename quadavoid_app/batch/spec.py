"""The batch description (JSON), and its expansion into runs.

A batch is one or more base scenarios, optionally changed for every run
(``overrides``), multiplied by a grid over named parameters and/or by a set
of seeded random obstacle fields::

    {
      "name": "k1-k2-grid",
      "base": ["paper-single-left", "paper-single-right"],
      "overrides": {"sim.duration": 60},
      "grid": {"controller.k1": [0.1, 0.2, 0.3], "controller.k2": [0.2, 0.4]},
      "random": {"fields": 100, "seed": 7, "obstacles": [3, 6],
                 "radius": [0.5, 2.0], "spacing": 0.5}
    }

- ``base``: a scenario name (a file of the scenarios folder), a path to a
  scenario file (command line only), an inline scenario object, or a list of
  these. Required.
- ``overrides``: dotted paths set on every base first, as ``quadavoid run
  --set`` does (``k1`` alone means ``controller.k1``; ``obstacles.0.radius``
  picks a list item).
- ``grid``: dotted path -> list of values; the runs are the Cartesian
  product, the first key varying slowest.
- ``random``: a generator of obstacle fields (:mod:`.fields`). Each field
  replaces the base's obstacles; the base keeps its start and target. The
  grid may sweep the generator's ``random.speed`` (``[[0, 0], [0, 1]]``: each
  field at rest, then the same field moving), ``random.shape`` (``["sphere",
  "cylinder"]``: the same layout as spheres, then as a forest) and
  ``random.height`` (``[[5, 5], [20, 20]]``), so that laws and shapes meet the
  very same fields.

Runs are numbered base by base, then field by field, then grid point by grid
point. Every run's scenario is validated before anything flies: a grid point
or a field that makes an invalid scenario is an error naming the field, not a
failed run. :class:`BatchLimits` bounds the size of one batch.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..core import LIMITS, Scenario, SimParams, check_name
from ..errors import InvalidInput, NotFound
from ..scenario_io import (
    MAX_FILE_BYTES,
    ScenarioFile,
    apply_overrides,
    default_scenario_dir,
    find_scenario_file,
    read_json_file,
    scenario_from_dict,
)
from ..validation import invalid_input
from .fields import FieldSpec, field_obstacles

__all__ = [
    "BatchLimits",
    "CLI_LIMITS",
    "API_LIMITS",
    "RandomFieldsModel",
    "BatchFile",
    "RunSpec",
    "BatchPlan",
    "parse_batch",
    "load_batch_file",
    "expand",
    "check",
    "BatchCheck",
    "plan_batch",
    "full_path",
]


@dataclass(frozen=True)
class BatchLimits:
    """Bounds on the size of one batch."""

    max_runs: int = 200_000
    """Most runs in one batch."""
    max_vehicle_steps: int = 20_000_000_000
    """Most physics steps summed over all runs (each run counted at its full duration)."""
    max_bases: int = 64
    """Most base scenarios."""
    max_grid_axes: int = 8
    """Most swept parameters."""
    max_grid_values: int = 1000
    """Most values of one swept parameter."""
    max_fields: int = 100_000
    """Most random fields."""
    max_description_bytes: int = MAX_FILE_BYTES
    """Largest batch description in [bytes]."""


CLI_LIMITS = BatchLimits()
"""The command line's limits: generous, the user owns the machine."""
API_LIMITS = BatchLimits(max_runs=20_000, max_vehicle_steps=1_000_000_000, max_bases=16,
                         max_grid_values=200, max_fields=20_000)
"""Per request on the API: at most about two minutes of both cores."""
NO_LIMITS = BatchLimits(max_runs=10**12, max_vehicle_steps=10**18, max_bases=10**6, max_grid_axes=10**3,
                        max_grid_values=10**9, max_fields=10**9, max_description_bytes=10**12)
"""Bounds nothing: for expanding again a batch that was checked when it was submitted."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RandomFieldsModel(_Strict):
    """Seeded random obstacle fields (see :mod:`.fields`)."""

    fields: int = Field(ge=1, description="Number of fields.", examples=[1000])
    seed: int = Field(0, ge=0, description="Seed (>= 0); field k uses numpy's default_rng([seed, k]).")
    obstacles: int | tuple[int, int] = Field(
        description="Obstacles per field, or [least, most] drawn uniformly.", examples=[[3, 6]])
    radius: tuple[float, float] = Field(
        description="[least, largest] obstacle radius R_ob [m], within the base's "
                    "controller.radius_min/radius_max.", examples=[[0.5, 2.0]])
    spacing: float = Field(0.5, ge=0, allow_inf_nan=False,
                           description="Least gap between obstacle surfaces [m].")
    clearance: float = Field(0.5, ge=0, allow_inf_nan=False,
                             description="Least gap between start or target and a boundary sphere [m].")
    region: tuple[tuple[float, float], tuple[float, float]] | None = Field(
        None, description="[[x_min, y_min], [x_max, y_max]] of the obstacle centres [m]; "
                          "default: the box spanned by start and target.")
    shape: Literal["sphere", "cylinder", "mixed"] = Field(
        "sphere", description="sphere, cylinder (a forest standing on z = 0) or mixed.")
    height: tuple[float, float] = Field(
        (20.0, 20.0), description="[least, largest] cylinder height [m].")
    dz: tuple[float, float] = Field(
        (0.0, 0.0), description="[least, largest] height of a sphere's centre above the "
                                "flight plane [m].")
    speed: tuple[float, float] | None = Field(
        None, description="[least, largest] obstacle speed [m/s]: each obstacle moves at a "
                          "constant horizontal velocity in a uniform direction; default: at rest.")


class BatchFile(_Strict):
    """A batch description: base scenario(s), overrides, a grid and/or random fields."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{
            "name": "k1-k2-grid",
            "base": ["paper-single-left", "paper-single-right"],
            "grid": {"controller.k1": [0.2, 0.3], "controller.k2": [0.3, 0.4]},
        }]},
    )

    name: str = Field("batch", description="Plain name of the batch.")
    title: str = ""
    base: str | dict[str, Any] | list[str | dict[str, Any]] = Field(
        description="Scenario name, inline scenario, or a list of them.")
    overrides: dict[str, Any] = Field(default_factory=dict,
                                      description="Dotted path -> value, set on every base.")
    grid: dict[str, list[Any]] = Field(default_factory=dict,
                                       description="Dotted path -> values; the product is swept.")
    random: RandomFieldsModel | None = None
    oracle: bool = Field(
        True, description="Give each row the oracles' columns (solvable, avoidable, "
                          "shortest_path, path_ratio); false leaves them empty, for sweeps "
                          "that need only the flights.")


@dataclass(frozen=True)
class RunSpec:
    """One run of a batch."""

    index: int
    """Run number, 0-based, in expansion order."""
    scenario: Scenario
    """The validated scenario it flies."""
    base: str
    """Name of its base scenario."""
    params: dict[str, Any] = field(default_factory=dict)
    """Its grid point: dotted path -> value."""
    field_seed: int | None = None
    """Seed of its random field, None without one."""
    field_index: int | None = None
    """Index of its random field, None without one."""


@dataclass(frozen=True)
class BatchPlan:
    """A batch expanded into runs."""

    name: str
    """The batch's name."""
    runs: tuple[RunSpec, ...]
    """Every run, in index order."""
    grid_keys: tuple[str, ...]
    """The swept parameters (full dotted paths), in grid order."""
    description: dict[str, Any]
    """The batch description with every base inline: expanding it again gives the same runs."""

    def __len__(self) -> int:
        return len(self.runs)

    @property
    def vehicle_steps(self) -> int:
        """Physics steps of all runs at their full durations (an upper bound)."""
        return sum(r.scenario.sim.n_steps for r in self.runs)


def full_path(key: str) -> str:
    """The dotted path a grid or override key stands for (``k1`` -> ``controller.k1``)."""
    return key if "." in key or key in ScenarioFile.model_fields else f"controller.{key}"


def parse_batch(data: Any) -> BatchFile:
    """Parse a batch description (types, unknown fields) or raise InvalidInput naming the field."""
    if not isinstance(data, dict):
        raise InvalidInput("", "a batch description must be a JSON object")
    try:
        batch = BatchFile.model_validate(data)
    except ValidationError as exc:
        raise invalid_input(exc) from None
    check_name(batch.name, "name")
    return batch


def load_batch_file(path: str | os.PathLike[str]) -> BatchFile:
    """Read and parse a batch description file."""
    p = Path(path)
    if not p.is_file():
        raise NotFound("batch file", str(path))
    return parse_batch(read_json_file(p))


RANDOM_SPEED = "random.speed"
RANDOM_SHAPE = "random.shape"
RANDOM_HEIGHT = "random.height"
GENERATOR_KEYS = (RANDOM_SPEED, RANDOM_SHAPE, RANDOM_HEIGHT)
"""The grid keys that sweep the field generator rather than the scenario."""
FIELD_SHAPES = ("sphere", "cylinder", "mixed")


def _speed_range(value: Any, where: str) -> tuple[float, float] | None:
    """[least, largest] obstacle speed [m/s] checked; None for [0, 0] (at rest)."""
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))
    if ok:
        lo, hi = float(value[0]), float(value[1])
        ok = math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi <= LIMITS.max_obstacle_speed
    if not ok:
        raise InvalidInput(where, "must be [least, largest] obstacle speed with 0 <= least <= "
                           f"largest <= {LIMITS.max_obstacle_speed:g} m/s")
    return None if hi == 0.0 else (lo, hi)


def _height_range(value: Any, where: str) -> tuple[float, float]:
    """[least, largest] cylinder height [m] checked."""
    ok = (isinstance(value, (list, tuple)) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))
    if ok:
        lo, hi = float(value[0]), float(value[1])
        ok = math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi <= LIMITS.max_coordinate
    if not ok:
        raise InvalidInput(where, "must be [least, largest] height with 0 < least <= largest "
                           f"<= {LIMITS.max_coordinate:g} m")
    return lo, hi


def _generator_change(key: str, value: Any, where: str) -> dict[str, Any]:
    """The FieldSpec fields a grid value of a generator key sets, checked."""
    if key == RANDOM_SPEED:
        return {"speed": _speed_range(value, where)}
    if key == RANDOM_HEIGHT:
        return {"height": _height_range(value, where)}
    if not (isinstance(value, str) and value in FIELD_SHAPES):
        raise InvalidInput(where, f"must be one of {', '.join(FIELD_SHAPES)}")
    return {"shape": value}


def _field_spec(m: RandomFieldsModel, limits: BatchLimits) -> FieldSpec:
    if m.fields > limits.max_fields:
        raise InvalidInput("random.fields", f"at most {limits.max_fields} fields")
    lo, hi = (m.obstacles, m.obstacles) if isinstance(m.obstacles, int) else m.obstacles
    if not 0 <= lo <= hi <= LIMITS.max_obstacles:
        raise InvalidInput("random.obstacles", "must be a count or [least, most] with "
                           f"0 <= least <= most <= {LIMITS.max_obstacles}")
    r_lo, r_hi = m.radius
    if not (math.isfinite(r_lo) and math.isfinite(r_hi) and 0.0 < r_lo <= r_hi):
        raise InvalidInput("random.radius", "must be [least, largest] with 0 < least <= largest")
    if m.region is not None:
        (x0, y0), (x1, y1) = m.region
        if not all(math.isfinite(v) and abs(v) <= LIMITS.max_coordinate for v in (x0, y0, x1, y1)):
            raise InvalidInput("random.region", f"must be finite, within +/-{LIMITS.max_coordinate:g}")
        if not (x0 < x1 and y0 < y1):
            raise InvalidInput("random.region", "must be [[x_min, y_min], [x_max, y_max]] with min < max")
    h_lo, h_hi = _height_range(m.height, "random.height")
    dz_lo, dz_hi = m.dz
    if not (math.isfinite(dz_lo) and math.isfinite(dz_hi) and dz_lo <= dz_hi
            and max(abs(dz_lo), abs(dz_hi)) <= LIMITS.max_coordinate):
        raise InvalidInput("random.dz", "must be [least, largest] with least <= largest, finite")
    speed = None if m.speed is None else _speed_range(m.speed, "random.speed")
    return FieldSpec(fields=m.fields, obstacles=(lo, hi), radius=(r_lo, r_hi), spacing=m.spacing,
                     clearance=m.clearance, region=m.region, seed=m.seed, shape=m.shape,
                     height=(h_lo, h_hi), dz=(dz_lo, dz_hi), speed=speed)


def _resolve_base(entry: str | dict[str, Any], where: str, scenario_dir: Path,
                  allow_paths: bool) -> dict[str, Any]:
    """The file dict of one base entry."""
    if isinstance(entry, dict):
        return entry
    p = Path(entry)
    if allow_paths and (p.suffix == ".json" or os.sep in entry or p.is_file()):
        if not p.is_file():
            raise NotFound("scenario file", entry)
        data = read_json_file(p)
    else:
        data = read_json_file(find_scenario_file(entry, scenario_dir, where))
    if not isinstance(data, dict):
        raise InvalidInput(where, f"{entry}: a scenario must be a JSON object")
    return data


def _describe(params: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {json.dumps(v)}" for k, v in params.items())


@dataclass(frozen=True)
class _Base:
    name: str
    data: dict[str, Any]
    scenario: Scenario


@dataclass(frozen=True)
class _Prepared:
    batch: BatchFile
    bases: tuple[_Base, ...]
    grid: dict[str, list[Any]]
    fspec: FieldSpec | None
    n_runs: int
    folder: Path | None = None
    """Where mesh files resolve (the scenarios folder)."""

    @property
    def n_fields(self) -> int:
        return self.fspec.fields if self.fspec is not None else 1

    @property
    def description(self) -> dict[str, Any]:
        return {**self.batch.model_dump(mode="json"), "base": [b.data for b in self.bases], "overrides": {}}

    def points(self) -> list[dict[str, Any]]:
        keys = list(self.grid)
        return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*self.grid.values())]

    def field_data(self, base: _Base, f: int, point: dict[str, Any] | None = None) -> dict[str, Any]:
        if self.fspec is None:
            return base.data
        fspec = self.fspec
        for key in GENERATOR_KEYS:
            if point and key in point:
                fspec = replace(fspec, **_generator_change(key, point[key], f"grid.{key}"))
        try:
            obstacles = field_obstacles(fspec, f, base.data)
        except InvalidInput as exc:
            raise InvalidInput(exc.field, f"{base.name}: {exc.message}") from None
        return {**base.data, "obstacles": obstacles}

    def scenario(self, base: _Base, f: int, data: dict[str, Any], point: dict[str, Any]) -> Scenario:
        point = {k: v for k, v in point.items() if k not in GENERATOR_KEYS}
        if not point and self.fspec is None:
            return base.scenario
        try:
            return scenario_from_dict(apply_overrides(data, point) if point else data, self.folder)
        except InvalidInput as exc:
            where = "grid" if point else "random"
            what = f"{_describe(point)} on {base.name}" if point else f"field {f} of {base.name}"
            if point and self.fspec is not None:
                what += f", field {f}"
            raise InvalidInput(where, f"{what} gives an invalid scenario: {exc}") from None


def _steps(sim: SimParams, point: dict[str, Any]) -> int:
    try:
        return replace(sim, duration=float(point.get("sim.duration", sim.duration)),
                       dt=float(point.get("sim.dt", sim.dt))).n_steps
    except (TypeError, ValueError, ZeroDivisionError, OverflowError):
        return 0  # not a number: validation will say so


def _prepare(batch: BatchFile, scenario_dir: Path | None, allow_paths: bool,
             limits: BatchLimits) -> _Prepared:
    """Everything but the product: sizes, limits, the bases validated."""
    folder = Path(scenario_dir) if scenario_dir is not None else default_scenario_dir()
    entries = batch.base if isinstance(batch.base, list) else [batch.base]
    if not entries:
        raise InvalidInput("base", "must name at least one scenario")
    if len(entries) > limits.max_bases:
        raise InvalidInput("base", f"at most {limits.max_bases} base scenarios")

    grid: dict[str, list[Any]] = {}
    for key, values in batch.grid.items():
        path = full_path(key)
        if path in grid:
            raise InvalidInput(f"grid.{key}", f"names {path} twice")
        if not values:
            raise InvalidInput(f"grid.{key}", "must list at least one value")
        if len(values) > limits.max_grid_values:
            raise InvalidInput(f"grid.{key}", f"at most {limits.max_grid_values} values")
        if path in GENERATOR_KEYS:
            if batch.random is None:
                raise InvalidInput(f"grid.{key}", "sweeps the random fields: give random too")
            for v in values:
                _generator_change(path, v, f"grid.{key}")
        grid[path] = list(values)
    if len(grid) > limits.max_grid_axes:
        raise InvalidInput("grid", f"at most {limits.max_grid_axes} swept parameters")
    fspec = _field_spec(batch.random, limits) if batch.random is not None else None

    n_points = math.prod(len(v) for v in grid.values())
    n_fields = fspec.fields if fspec is not None else 1
    n_runs = len(entries) * n_fields * n_points
    if n_runs > limits.max_runs:
        raise InvalidInput("grid" if grid else "random.fields",
                           f"the batch has {n_runs} runs; at most {limits.max_runs} are allowed")

    bases: list[_Base] = []
    for b, entry in enumerate(entries):
        where = f"base[{b}]" if isinstance(batch.base, list) else "base"
        data = _resolve_base(entry, where, folder, allow_paths)
        try:
            sc = scenario_from_dict(data, folder)
        except InvalidInput as exc:
            raise InvalidInput(f"{where}.{exc.field}" if exc.field else where, exc.message) from None
        if batch.overrides:
            try:
                data = apply_overrides(data, {full_path(k): v for k, v in batch.overrides.items()})
                sc = scenario_from_dict(data, folder)
            except InvalidInput as exc:
                raise InvalidInput("overrides", f"on {sc.name}: {exc}") from None
        if fspec is not None:
            c = sc.controller
            if not c.radius_min <= fspec.radius[0] <= fspec.radius[1] <= c.radius_max:
                raise InvalidInput("random.radius",
                                   f"must lie within [{c.radius_min:g}, {c.radius_max:g}] m, the "
                                   f"controller.radius_min/radius_max of {sc.name}")
        bases.append(_Base(sc.name, data, sc))

    prepared = _Prepared(batch, tuple(bases), grid, fspec, n_runs, folder)
    # duration and dt are the only fields that change a run's length: the total is exact
    sim_keys = [k for k in grid if k in ("sim.duration", "sim.dt")]
    sim_grid = [dict(zip(sim_keys, combo, strict=True))
                for combo in itertools.product(*(grid[k] for k in sim_keys))]
    per_sim_point = n_points // max(1, len(sim_grid))
    steps = n_fields * per_sim_point * sum(_steps(b.scenario.sim, pt) for b in bases for pt in sim_grid)
    if steps > limits.max_vehicle_steps:
        raise InvalidInput("sim.duration", f"the batch would take up to {steps:.3g} vehicle-steps; "
                           f"at most {limits.max_vehicle_steps:.3g} are allowed")
    return prepared


def expand(batch: BatchFile, *, scenario_dir: Path | None = None, allow_paths: bool = True,
           limits: BatchLimits = CLI_LIMITS) -> BatchPlan:
    """Expand a parsed batch into validated runs.

    Args:
        batch: The parsed description.
        scenario_dir: Where base names are looked up (default: the scenarios folder).
        allow_paths: Whether a base may be a file path (the API says no).
        limits: Size limits.

    Raises:
        InvalidInput: naming the field (``grid.controller.k1``, ``base[1].obstacles[0].radius``,
            ``random.radius`` ...) when the batch is malformed, too large, or makes an
            invalid scenario.
        NotFound: for a base scenario that does not exist.
    """
    prep = _prepare(batch, scenario_dir, allow_paths, limits)
    points = prep.points()
    runs: list[RunSpec] = []
    for base in prep.bases:
        for f in range(prep.n_fields):
            data = prep.field_data(base, f)
            for point in points:
                if any(key in point for key in GENERATOR_KEYS):
                    data = prep.field_data(base, f, point)
                runs.append(RunSpec(
                    index=len(runs), scenario=prep.scenario(base, f, data, point), base=base.name,
                    params=dict(point),
                    field_seed=prep.fspec.seed if prep.fspec is not None else None,
                    field_index=f if prep.fspec is not None else None,
                ))
    return BatchPlan(name=batch.name, runs=tuple(runs), grid_keys=tuple(prep.grid),
                     description=prep.description)


@dataclass(frozen=True)
class BatchCheck:
    """What :func:`check` found: enough to accept a batch before expanding it."""

    name: str
    """The batch's name."""
    total: int
    """Runs it will have."""
    grid_keys: tuple[str, ...]
    """The swept parameters (full dotted paths)."""
    description: dict[str, Any]
    """The description with every base inline (what :func:`expand` will be given)."""


PROBE_FIELDS = 4
"""Random fields :func:`check` builds and validates per base."""


def check(batch: BatchFile, *, scenario_dir: Path | None = None, allow_paths: bool = True,
          limits: BatchLimits = CLI_LIMITS) -> BatchCheck:
    """Check a batch quickly, without building every run.

    Sizes and limits are checked exactly and the bases validated; then each
    value of each swept parameter is tried on every base (the other
    parameters at their first value), on the first :data:`PROBE_FIELDS`
    fields. That finds a bad value at the cost of the sum of the axis
    lengths, not their product; :func:`expand` still validates every run.
    """
    prep = _prepare(batch, scenario_dir, allow_paths, limits)
    first = {k: v[0] for k, v in prep.grid.items()}
    probes = [dict(first)] + [{**first, k: v} for k, values in prep.grid.items() for v in values[1:]]
    for base in prep.bases:
        for f in range(min(prep.n_fields, PROBE_FIELDS)):
            for point in probes:
                prep.scenario(base, f, prep.field_data(base, f, point), point)
    return BatchCheck(name=batch.name, total=prep.n_runs, grid_keys=tuple(prep.grid),
                      description=prep.description)


def plan_batch(data: Any, *, scenario_dir: Path | None = None, allow_paths: bool = True,
               limits: BatchLimits = CLI_LIMITS) -> BatchPlan:
    """:func:`parse_batch` then :func:`expand`."""
    size = len(json.dumps(data)) if not isinstance(data, BatchFile) else 0
    if size > limits.max_description_bytes:
        raise InvalidInput("", f"the batch description is larger than {limits.max_description_bytes} bytes")
    batch = data if isinstance(data, BatchFile) else parse_batch(data)
    return expand(batch, scenario_dir=scenario_dir, allow_paths=allow_paths, limits=limits)
