"""MkDocs hooks of quadavoid's documentation: tables made from the code and the measurements.

Markers a page may hold, each on a line of its own:

- ``<!-- results: NAME -->``: the figures of ``benchmarks/results/NAME.json``
  (written by ``benchmarks/sitting.py: record``) as Markdown tables, with a
  caption naming the machine, the date, the commit and the command;
  ``<!-- results: NAME KEY=VALUE -->`` shows only the rows whose KEY is VALUE
  (one family of the safety table, say);
- ``<!-- scenario-schema -->``: every field of a scenario file, its unit,
  default and bounds, from the pydantic models the loader validates with
  (``quadavoid_app.scenario_io.ScenarioFile``), so that the page and the
  validator cannot disagree; the JSON Schema itself is a file of the site,
  ``scenario.schema.json``;
- ``<!-- api-endpoints -->``: the HTTP API's endpoints from its OpenAPI
  document, a file of the site too, ``openapi.json``.

Pages listed in ``nav`` that do not exist (yet) are left out of it; pages of
``docs/`` that ``nav`` does not list are added at its end, by their title.
"""

from __future__ import annotations

import ast
import json
import logging
import math
import re
from pathlib import Path
from typing import Any

log = logging.getLogger("mkdocs.hooks.quadavoid")

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
MARKER = re.compile(r"^<!--[ \t]*(results:[ \t]*(?P<name>[A-Za-z0-9_.-]+)"
                    r"(?:[ \t]+(?P<key>[A-Za-z0-9_]+)=(?P<value>[A-Za-z0-9_.-]+))?"
                    r"|(?P<kind>scenario-schema|api-endpoints))[ \t]*-->[ \t]*$", re.MULTILINE)

# --- nav: only the pages there are ----------------------------------------------------------


def _prune(items: list[Any], docs_dir: Path) -> list[Any]:
    out: list[Any] = []
    for item in items:
        if isinstance(item, dict):
            (title, value), = item.items()
            if isinstance(value, list):
                kept = _prune(value, docs_dir)
                if kept:
                    out.append({title: kept})
            elif isinstance(value, str) and not value.startswith(("http:", "https:")) \
                    and not (docs_dir / value).is_file():
                log.warning("nav: %s (%s) does not exist, left out", title, value)
            else:
                out.append(item)
        elif isinstance(item, str) and not (docs_dir / item).is_file():
            log.warning("nav: %s does not exist, left out", item)
        else:
            out.append(item)
    return out


def _listed(items: list[Any]) -> set[str]:
    out: set[str] = set()
    for item in items:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        if isinstance(value, list):
            out |= _listed(value)
        elif isinstance(value, str):
            out.add(value)
    return out


def _title(page: Path) -> str:
    for line in page.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return page.stem.replace("-", " ").capitalize()


def on_config(config: Any) -> Any:
    if config.get("nav"):
        docs_dir = Path(config["docs_dir"])
        nav = _prune(config["nav"], docs_dir)
        # a page written but not listed yet still gets a place, by its title, at the end
        listed = _listed(nav)
        for page in sorted(docs_dir.glob("*.md")):
            if page.name not in listed:
                log.info("nav: %s is not listed in mkdocs.yml, added at the end", page.name)
                nav.append({_title(page): page.name})
        config["nav"] = nav
    return config


# --- results tables ---------------------------------------------------------------------------


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return ", ".join(_cell(x) for x in v)
    if isinstance(v, dict):
        return ", ".join(f"{k} {_cell(x)}" for k, x in v.items())
    return str(v).replace("|", "\\|").replace("\n", " ")


def table(rows: list[dict[str, Any]]) -> str:
    """Rows of flat dicts as one Markdown table, the columns in order of first appearance."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(row.get(c)) for c in columns) + " |" for row in rows]
    return "\n".join(lines)


def caption(doc: dict[str, Any]) -> str:
    """Where a results file's figures were measured: machine, load, date, commit, command."""
    m = doc.get("machine") or {}
    load = m.get("load_average")
    load_text = " ".join(f"{x:g}" for x in load) if isinstance(load, list) else (load or "not recorded")
    parts = [f"{m.get('cpu', 'unknown CPU')}"]
    if m.get("vector_width") and m["vector_width"] != "not recorded":
        parts.append(f"{m['vector_width']}")
    if m.get("cores"):
        parts.append(f"{m['cores']} cores")
    text = (f"Measured on {m.get('date', 'an unrecorded date')} on {', '.join(parts)}, "
            f"load average {load_text}, commit `{m.get('commit', 'unknown')}`, with "
            f"`{doc.get('command', 'an unrecorded command')}`.")
    if doc.get("note"):
        text += f" {doc['note']}"
    return f"*{text}*"


def render_results(name: str, key: str | None = None, value: str | None = None) -> str:
    """The Markdown of ``benchmarks/results/<name>.json``: its tables and their caption
    (with ``key``, only the rows whose ``key`` is ``value``)."""
    path = RESULTS / f"{name}.json"
    if not path.is_file():
        return (f"!!! note \"Not measured yet\"\n    No results recorded: `benchmarks/results/{name}.json` "
                "is written by the benchmark when it runs.")
    doc = json.loads(path.read_text(encoding="utf-8"))
    figures = doc.get("figures")
    if key is not None:
        def keep(rows: Any) -> Any:
            if not isinstance(rows, list):
                return rows
            return [r for r in rows if isinstance(r, dict) and str(r.get(key)) == value]
        figures = (keep(figures) if not isinstance(figures, dict)
                   else {title: keep(rows) for title, rows in figures.items()})
        if not figures or (isinstance(figures, dict) and not any(figures.values())):
            return (f"!!! note \"Not measured yet\"\n    `benchmarks/results/{name}.json` holds no "
                    f"rows with {key} {value} yet: they are written by the benchmark when it runs "
                    f"them (`{doc.get('command', 'its command')}` did not).")
    parts: list[str] = []
    if isinstance(figures, list):
        parts.append(table(figures))
    elif isinstance(figures, dict):
        for title, rows in figures.items():
            parts.append(f"**{title}**\n\n" + (table(rows) if isinstance(rows, list) else _cell(rows)))
    else:
        parts.append(_cell(figures))
    parts.append(caption(doc))
    return "\n\n".join(parts)


# --- the scenario file's fields ---------------------------------------------------------------


def _dataclass_docs() -> dict[str, dict[str, str]]:
    """Attribute docstrings of the parameter dataclasses (quadavoid_app/core/params.py), by class."""
    tree = ast.parse((ROOT / "quadavoid_app" / "core" / "params.py").read_text(encoding="utf-8"))
    out: dict[str, dict[str, str]] = {}
    for node in tree.body:
        if not isinstance(node, ast.ClassDef):
            continue
        docs: dict[str, str] = {}
        body = node.body
        for a, b in zip(body, body[1:], strict=False):
            if isinstance(a, ast.AnnAssign) and isinstance(a.target, ast.Name) and isinstance(b, ast.Expr) \
                    and isinstance(b.value, ast.Constant) and isinstance(b.value.value, str):
                docs[a.target.id] = " ".join(b.value.value.split())
        out[node.name] = docs
    return out


_SECTION_CLASS = {"controller": "ControllerParams", "vehicle": "VehicleParams", "inner": "InnerLoopGains",
                  "sim": "SimParams", "environment.wind": "WindParams", "perception": "PerceptionParams"}


def _resolve(schema: dict[str, Any], node: dict[str, Any]) -> dict[str, Any]:
    ref = node.get("$ref")
    if ref:
        return schema["$defs"][ref.rsplit("/", 1)[1]]
    for key in ("anyOf", "allOf"):
        for sub in node.get(key, []):
            if "$ref" in sub:
                return schema["$defs"][sub["$ref"].rsplit("/", 1)[1]]
            if sub.get("type") == "array" and "$ref" in sub.get("items", {}):
                return schema["$defs"][sub["items"]["$ref"].rsplit("/", 1)[1]]
    if node.get("type") == "array" and "$ref" in node.get("items", {}):
        return schema["$defs"][node["items"]["$ref"].rsplit("/", 1)[1]]
    return {}


def _type(node: dict[str, Any]) -> str:
    if "enum" in node:
        return " or ".join(json.dumps(v) for v in node["enum"])
    if "const" in node:
        return json.dumps(node["const"])
    if "anyOf" in node:
        kinds = [_type(s) for s in node["anyOf"] if s.get("type") != "null"]
        return " or ".join(dict.fromkeys(kinds))
    kind = node.get("type")
    if kind == "array":
        items = node.get("prefixItems") or []
        if items:
            return f"[{len(items)} numbers]"
        return f"list of {_type(node.get('items', {}))}"
    if "$ref" in node:
        return "object"
    return {"number": "number", "integer": "integer", "string": "text", "boolean": "true/false",
            "object": "object", None: "any"}.get(kind, str(kind))


def _bounds(node: dict[str, Any]) -> str:
    nodes = [node] + [s for s in node.get("anyOf", []) if isinstance(s, dict)]
    nodes += [n.get("items", {}) for n in list(nodes) if isinstance(n.get("items"), dict)]
    lo = hi = ""
    for n in nodes:
        if "minimum" in n:
            lo = f">= {n['minimum']:g}"
        if "exclusiveMinimum" in n:
            lo = f"> {n['exclusiveMinimum']:g}"
        if "maximum" in n:
            hi = f"<= {n['maximum']:g}"
        if "exclusiveMaximum" in n:
            hi = f"< {n['exclusiveMaximum']:g}"
        if "minItems" in n and n.get("type") == "array" and not n.get("prefixItems"):
            lo = lo or f"at least {n['minItems']} items"
        if "maxItems" in n and n.get("type") == "array" and not n.get("prefixItems"):
            hi = hi or f"at most {n['maxItems']} items"
        if "pattern" in n:
            lo = lo or f"matches `{n['pattern']}`"
    return ", ".join(x for x in (lo, hi) if x) or "-"


_UNIT = re.compile(r"(?:in )?\[([^\]]+)\]")


def _unit(text: str, name: str) -> str:
    m = _UNIT.search(text)
    if m:
        return m.group(1)
    if name.endswith("_deg"):
        return "deg"
    return ""


def _default(node: dict[str, Any]) -> str:
    if "default" not in node:
        return "its section's defaults" if "$ref" in node else "-"
    v = node["default"]
    return "-" if v is None else f"`{json.dumps(v)}`"


_TOP = {
    "name": "The scenario's name: its file is NAME.json (letters, digits, '.', '_', '-'; at most 64).",
    "title": "A human-readable title.",
    "start": "Where and how the vehicle starts (below).",
    "target": "The target T (below).",
    "obstacles": "The obstacles, each one object (below).",
    "controller": "The guidance: the paper's gains and ranges, and the choices beyond it (below).",
    "vehicle": "The quadcopter's rigid body and rotors (below).",
    "inner": "The inner loops' gains (below).",
    "sim": "Step, duration and rates of the simulation (below).",
}
"""What the file's top-level fields hold, where the model gives no description."""


def physical_bounds() -> dict[str, str]:
    """``{"controller.k1": "(0, 10] 1/s", ...}``: the ranges the validator holds scenarios to
    (``quadavoid_app.core.bounds.BOUNDS``), where that table exists."""
    try:
        from quadavoid_app.core import bounds
    except ImportError:
        return {}
    return {b.field: b.range_text for b in getattr(bounds, "BOUNDS", ())}


def _rows(schema: dict[str, Any], model: dict[str, Any], docs: dict[str, str],
          section: str = "", ranges: dict[str, str] | None = None) -> list[str]:
    ranges = ranges or {}
    required = set(model.get("required", []))
    lines = ["| field | type | unit | default | bounds | meaning |", "|---|---|---|---|---|---|"]
    for name, node in model.get("properties", {}).items():
        text = node.get("description") or docs.get(name.removesuffix("_deg")) or docs.get(name) or ""
        text = re.sub(r"\s*\[(T1|B07|INNER|CG98|K86|FS98|MIL|H65)\]", "", text)
        default = "required" if name in required else _default(node)
        unit = _unit(text, name)
        if name.endswith("_deg"):
            unit = unit.replace("rad", "deg")
            text = text.replace("[rad", "[deg")
        limits = ranges.get(f"{section}.{name}") or _bounds(node)
        lines.append(f"| `{name}` | {_type(node)} | {unit or '-'} | {default} | {limits} | "
                     f"{text.replace('|', '/')} |")
    return lines


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema of a scenario file, from the model the loader validates with."""
    from quadavoid_app.scenario_io import ScenarioFile

    return ScenarioFile.model_json_schema()


def render_scenario_schema(docs_dir: Path | None = None) -> str:
    schema = scenario_schema()
    docs = _dataclass_docs()
    ranges = physical_bounds()
    out = []
    if ranges and docs_dir is not None and (docs_dir / "limits.md").is_file():
        out += ["Each range is explained, with the rules that tie two fields together, on "
                "[the limits page](limits.md).", ""]
    out += ["### The file", "", *_rows(schema, schema, _TOP)]
    props = schema["properties"]
    for section in ("start", "target", "obstacles", "controller", "vehicle", "inner", "sim",
                    "environment", "environment.wind", "perception"):
        model = _resolve(schema, props[section.split(".")[0]])
        if "." in section:  # a section within a section: environment.wind
            model = _resolve(schema, model["properties"][section.split(".")[1]])
        if not model:
            continue
        out += ["", f"### `{section}`", ""]
        if model.get("description"):
            out += [model["description"], ""]
        out += _rows(schema, model, docs.get(_SECTION_CLASS.get(section, ""), {}), section, ranges)
        if section == "obstacles":
            path = _resolve(schema, model["properties"].get("path", {}))
            if path:
                out += ["", "### `obstacles[].path`", "", *_rows(schema, path, {})]
    return "\n".join(out)


# --- the HTTP API's endpoints -----------------------------------------------------------------


def openapi_document() -> dict[str, Any]:
    """The API's OpenAPI document, from its routers (no server, no live session needed)."""
    from fastapi import FastAPI

    from quadavoid_app import __version__
    from quadavoid_app.api.app import DESCRIPTION
    from quadavoid_app.api.routers import batches, health, meshes, runs, scenarios
    from quadavoid_app.api.routers import session as session_routes

    app = FastAPI(title="quadavoid", version=__version__, description=DESCRIPTION)
    for module in (health, scenarios, meshes, runs, session_routes, batches):
        app.include_router(module.router)
    return app.openapi()


def render_api_endpoints() -> str:
    doc = openapi_document()
    by_tag: dict[str, list[str]] = {}
    for path, ops in doc["paths"].items():
        for method, op in ops.items():
            tag = (op.get("tags") or ["other"])[0]
            summary = (op.get("summary") or "").replace("|", "/")
            by_tag.setdefault(tag, []).append(f"| `{method.upper()}` | `{path}` | {summary} |")
    out: list[str] = []
    for tag, rows in by_tag.items():
        out += [f"### {tag}", "", "| method | path | what it does |", "|---|---|---|", *rows, ""]
    return "\n".join(out)


# --- the hooks --------------------------------------------------------------------------------


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    def replace(m: re.Match[str]) -> str:
        if m.group("name"):
            return render_results(m.group("name"), m.group("key"), m.group("value"))
        if m.group("kind") == "scenario-schema":
            return render_scenario_schema(Path(config["docs_dir"]))
        return render_api_endpoints()

    return MARKER.sub(replace, markdown)


def on_files(files: Any, config: Any) -> Any:
    # the generated documents are files of the site, so that pages link to them like any other
    from mkdocs.structure.files import File

    documents = {"scenario.schema.json": scenario_schema, "openapi.json": openapi_document}
    for name, make in documents.items():
        files.append(File.generated(config, name, content=json.dumps(make(), indent=2) + "\n"))
    return files


# --- the README's table of where the figures stand ------------------------------------------

README_FIGURES = [
    # (what, results file, rows by their values (None: all), column, "sum", "range" or "first", page)
    ("collisions in the clutter runs, escape on and off", "clutter", None, "collided", "sum",
     "clutter.md"),
    ("arrival with the escape, 30-50 obstacles", "clutter", {"density": "30-50", "escape": "follow"},
     "arrived on solvable", "first", "clutter.md"),
    ("collisions, relative law, moving obstacles", "laws",
     {"obstacles": "moving, 0-1 m/s", "law": "thanh2018-relative"}, "collided", "first", "clutter.md"),
    ("`quadavoid batch` end to end, CPU time of an older build over this one's", "sitting",
     {"build": "new"}, "x old (CPU)", "first", "speed.md"),
    ("batch of 1000 random fields, M vehicle-steps per CPU s", "fleet", {"N": 1000, "path": "lockstep"},
     "M per CPU s", "first", "speed.md"),
    ("one vehicle, simulated s per CPU s", "realtime", None, "cpu x", "range", "speed.md"),
    ("viewer pose updates under 32 API clients beside a batch", "load",
     {"figure": "viewer pose updates during the load"}, "measured", "first", "speed.md"),
]
"""The figures the README shows, each read from its results file."""


def readme_table(docs_url: str = "docs/") -> str:
    """The README's table: a few figures from benchmarks/results/*.json, each with its date."""
    lines = ["| figure | measured | on | details |", "|---|---|---|---|"]
    for what, name, where, column, how, page in README_FIGURES:
        if not (RESULTS / f"{name}.json").is_file():
            link = f"[{page.removesuffix('.md')}]({docs_url}{page})"
            lines.append(f"| {what} | not measured yet | - | {link} |")
            continue
        doc = json.loads((RESULTS / f"{name}.json").read_text(encoding="utf-8"))
        rows = [r for r in doc["figures"] if all(r.get(k) == v for k, v in (where or {}).items())]
        values = [r[column] for r in rows if r.get(column) is not None]
        if not values:
            value: Any = "not measured"
        elif how == "sum":
            value = sum(values)
        elif how == "range":
            value = f"{min(values):g}-{max(values):g}"
        else:
            value = values[0]
        date = (doc.get("machine") or {}).get("date", "")[:10]
        lines.append(f"| {what} | {_cell(value)} | {date} | [{page.removesuffix('.md')}]({docs_url}{page}) |")
    return "\n".join(lines)


README_BEGIN = "<!-- figures: generated from benchmarks/results by `python docs/hooks.py` -->"
README_END = "<!-- /figures -->"


def readme_with_table(text: str) -> str:
    """``text`` (the README) with the block between the figure markers made anew."""
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    return f"{head}{README_BEGIN}\n{readme_table()}\n{README_END}{tail}"


if __name__ == "__main__":
    readme = ROOT / "README.md"
    readme.write_text(readme_with_table(readme.read_text(encoding="utf-8")), encoding="utf-8")
    print(f"updated the figures of {readme}")
