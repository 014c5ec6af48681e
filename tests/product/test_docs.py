"""The documentation: tables made from the measurements and the models, and the README's figures."""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import pytest
from conftest import ROOT

spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
assert spec is not None and spec.loader is not None
hooks = importlib.util.module_from_spec(spec)
spec.loader.exec_module(hooks)

RESULTS = sorted((ROOT / "benchmarks" / "results").glob("*.json"))


PLACEHOLDER = re.compile(r"[<>;]|\.\.\.|\be\.g\.|\bnot recorded\b|\bcheckout of\b|\(")
"""What a command that was not run as written holds: a placeholder, two commands, a remark."""
DATE = re.compile(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC")
COMMIT = re.compile(r"[0-9a-f]{7,40}(\+changes)?")

# Files whose command does not (yet) name the script that writes them: the check must
# fail on each while it is listed (strict), so that a fixed file is taken off the list.
NOT_REPRODUCIBLE = {
    "safety-mesh": "bench_safety.py records 'safety', not this file",
    **{name: "recorded without the CPU model, the load average and a command as run"
       for name in ("stop",)},
}


def writer(command: str) -> Path | None:
    """The benchmark script a recorded command runs (``benchmarks/x.py`` or ``-m benchmarks.x``)."""
    words = command.split()
    for k, word in enumerate(words):
        if word.endswith(".py") and word.startswith("benchmarks/"):
            return ROOT / word
        if word == "-m" and k + 1 < len(words) and words[k + 1].startswith("benchmarks."):
            return ROOT / (words[k + 1].replace(".", "/") + ".py")
    return None


def reproducibility_problems(path) -> list[str]:
    """What keeps a results file from naming its machine, date and the command that wrote it."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    problems = []
    m = doc.get("machine") or {}
    cpu = str(m.get("cpu", ""))
    if not cpu or "not recorded" in cpu or cpu == "unknown":
        problems.append(f"CPU {cpu!r}")
    if m.get("vector_width") not in ("AVX-512", "AVX2", "scalar/other"):
        problems.append(f"vector width {m.get('vector_width')!r}")
    if not isinstance(m.get("cores"), int) or m["cores"] < 1:
        problems.append(f"cores {m.get('cores')!r}")
    load = m.get("load_average")
    if not (isinstance(load, list) and len(load) == 3 and all(isinstance(x, (int, float)) for x in load)):
        problems.append(f"load average {load!r}")
    if not DATE.fullmatch(str(m.get("date", ""))):
        problems.append(f"date {m.get('date')!r}")
    if not COMMIT.fullmatch(str(m.get("commit", ""))):
        problems.append(f"commit {m.get('commit')!r}")
    command = str(doc.get("command") or "")
    if PLACEHOLDER.search(command):
        problems.append(f"command {command!r} is not one command as run")
    script = writer(command)
    if script is None or not script.is_file():
        problems.append(f"command {command!r} runs no benchmark script")
    else:
        source = script.read_text(encoding="utf-8")
        if f'"{path.stem}"' not in source and f"'{path.stem}'" not in source:
            problems.append(f"{script.name} does not record {path.stem!r}")
        for option in re.findall(r"(?<!\S)(--[a-z][a-z0-9-]*)", command):
            if f'"{option}"' not in source:
                problems.append(f"{script.name} takes no {option}")
    return problems


@pytest.mark.parametrize("path", [
    pytest.param(p, id=p.stem, marks=[pytest.mark.xfail(reason=NOT_REPRODUCIBLE[p.stem], strict=True)]
                 if p.stem in NOT_REPRODUCIBLE else []) for p in RESULTS])
def test_every_results_file_names_its_machine_date_and_the_command_that_wrote_it(path):
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["benchmark"] == path.stem, path.name
    figures = doc["figures"]
    tables = figures.values() if isinstance(figures, dict) else [figures]
    for rows in tables:
        assert rows and all(isinstance(r, dict) for r in rows), path.name
    assert reproducibility_problems(path) == []


def test_the_reproducibility_check_refuses_what_a_rerun_cannot_repeat(tmp_path):
    good = {"benchmark": "realtime", "command": "python benchmarks/bench_realtime.py --repeats 5",
            "figures": [{"a": 1}], "machine": {"cpu": "AMD EPYC", "vector_width": "AVX2", "cores": 2,
                                               "load_average": [1.0, 2.0, 3.0],
                                               "date": "2026-12-25 10:00 UTC", "commit": "7c8f286"}}

    def problems(**change):
        doc = json.loads(json.dumps(good))
        for key, value in change.items():
            if key in doc["machine"]:
                doc["machine"][key] = value
            else:
                doc[key] = value
        path = tmp_path / f"{doc['benchmark']}.json"
        path.write_text(json.dumps(doc))
        return reproducibility_problems(path)

    assert problems() == []
    assert problems(cpu="the shared 2-core machine (model not recorded)")
    assert problems(load_average="0.7-1.9") and problems(commit="not recorded")
    assert problems(date="2026-12-23 20:19-20:28 UTC")
    assert problems(command="python benchmarks/bench_oracle.py --against <checkout of 0fc0474>")
    assert problems(command="quadavoid batch examples/batch-laws.json --out out/laws.csv")
    assert problems(command="python benchmarks/bench_realtime.py --repeats 5; python benchmarks/x.py")
    assert problems(command="python benchmarks/bench_realtime.py --no-such-option")
    assert problems(benchmark="safety-mesh", command="python benchmarks/bench_safety.py --families meshes")
    whole = "python benchmarks/bench_safety.py --families movers --n 2"
    assert problems(benchmark="safety", command=whole) == []
    # a family flown alone records nothing: a file naming it is not what it writes
    assert problems(benchmark="safety-altitude", command="python -m benchmarks.safety.altitude --n 2")


def test_a_results_marker_becomes_a_table_with_its_caption():
    text = hooks.on_page_markdown("before\n\n<!-- results: clutter -->\n\nafter", None, None, None)
    assert "| density | escape |" in text and "<!--" not in text
    assert text.endswith(".*\n\nafter")  # the paragraph after the caption stays its own
    doc = json.loads((ROOT / "benchmarks" / "results" / "clutter.json").read_text(encoding="utf-8"))
    assert f"commit `{doc['machine']['commit']}`" in text and f"`{doc['command']}`" in text
    assert doc["machine"]["date"] in text and doc["machine"]["cpu"] in text


def test_a_results_marker_with_a_key_shows_only_those_rows(tmp_path, monkeypatch):
    rows = [{"family": "movers", "collided": 0}, {"family": "traps", "collided": 7}]
    doc = {"benchmark": "t", "command": "python t.py", "figures": rows,
           "machine": {"cpu": "CPU", "cores": 2, "load_average": [1, 1, 1], "date": "D", "commit": "C"}}
    (tmp_path / "t.json").write_text(json.dumps(doc))
    monkeypatch.setattr(hooks, "RESULTS", tmp_path)
    text = hooks.on_page_markdown("<!-- results: t family=movers -->\n", None, None, None)
    assert "| family | collided |" in text and "| movers | 0 |" in text and "<!--" not in text
    assert "traps" not in text and "Measured on" in text
    assert "Not measured yet" in hooks.render_results("t", "family", "ahead")


def test_a_dict_of_tables_renders_one_table_each():
    tables = {"at rest": [{"law": "apf", "stuck": 152}], "moving": [{"law": "vo", "stuck": 0}]}
    doc = {"benchmark": "x", "command": "python x.py", "figures": tables,
           "machine": {"cpu": "CPU", "cores": 2, "load_average": [0.5, 1.0, 1.5], "date": "D", "commit": "C"}}
    parts = [hooks.table(rows) for rows in tables.values()]
    assert parts[0] == "| law | stuck |\n|---|---|\n| apf | 152 |"
    assert "load average 0.5 1 1.5, commit `C`, with `python x.py`" in hooks.caption(doc)


def test_every_results_marker_in_the_docs_renders_its_file_or_says_it_is_not_measured():
    for page in (ROOT / "docs").glob("*.md"):
        text = page.read_text(encoding="utf-8")
        for name, key, value in re.findall(
                r"<!--\s*results:\s*([A-Za-z0-9_.-]+)(?:\s+(\w+)=([\w.-]+))?\s*-->", text):
            shown = hooks.render_results(name, key or None, value or None)
            if (ROOT / "benchmarks" / "results" / f"{name}.json").is_file() and not (
                    key and "Not measured yet" in shown):
                assert shown.rstrip().endswith("*") and "Measured on" in shown, (page.name, name)
            else:
                assert "Not measured yet" in shown, (page.name, name)


def test_the_scenario_page_lists_every_field_the_loader_takes():
    from quadavoid_app.scenario_io import ScenarioFile

    page = hooks.render_scenario_schema()
    schema = ScenarioFile.model_json_schema()
    for model in [schema, *schema["$defs"].values()]:
        for field in model.get("properties", {}):
            assert f"| `{field}` |" in page, field
    assert "| `k1` | number | 1/s | `0.3` |" in page  # the unit and the default, from the code


def test_the_readme_figures_are_the_results_files():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert hooks.readme_with_table(readme) == readme, "run: python docs/hooks.py"


def test_the_readme_stays_short_and_links_every_docs_page():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    for page in ("getting-started", "viewer", "scenarios", "api", "batch", "python", "method"):
        assert f"(docs/{page}.md)" in readme, page


def test_the_nav_leaves_out_pages_not_written_yet_and_adds_pages_not_listed(tmp_path):
    (tmp_path / "index.md").write_text("# x")
    (tmp_path / "new-page.md").write_text("intro\n# A new page\n")
    nav = [{"Home": "index.md"}, {"Later": "later.md"}, {"Group": [{"Gone": "gone.md"}]}]
    assert hooks.on_config({"nav": nav, "docs_dir": str(tmp_path)})["nav"] == [
        {"Home": "index.md"}, {"A new page": "new-page.md"}]


def test_the_scenario_page_shows_the_validators_ranges(monkeypatch):
    import sys
    import types

    from quadavoid_app import core

    table = types.ModuleType("quadavoid_app.core.bounds")
    table.BOUNDS = (types.SimpleNamespace(field="controller.k1", range_text="(0, 10] 1/s"),)  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "quadavoid_app.core.bounds", table)
    monkeypatch.setattr(core, "bounds", table, raising=False)
    assert "| `k1` | number | 1/s | `0.3` | (0, 10] 1/s |" in hooks.render_scenario_schema()


def test_every_benchmark_records_its_figures():
    for bench in sorted((ROOT / "benchmarks").glob("bench_*.py")):
        assert "record(" in bench.read_text(encoding="utf-8"), f"{bench.name} records no figures"


def test_the_site_loads_nothing_from_another_host():
    # web fonts off, and the offline plugin's file:// worker shim a file of the site (the
    # plugin loads it from a CDN unless a polyfill of that name is given)
    config = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    assert re.search(r"^  font: false\b", config, re.MULTILINE)
    assert re.search(r"^  - offline$", config, re.MULTILINE)
    polyfills = re.search(r"^  polyfills:\n((?:    - .+\n)+)", config, re.MULTILINE)
    assert polyfills, "extra.polyfills"
    scripts = [line.strip()[2:] for line in polyfills.group(1).splitlines()]
    assert any("iframe-worker" in p for p in scripts)
    for script in scripts:
        assert "://" not in script and (ROOT / "docs" / script).is_file(), script
