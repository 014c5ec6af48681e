"""The documentation: tables made from the measurements and the models, and the README's figures."""

from __future__ import annotations

import importlib.util
import json
import re

from conftest import ROOT

spec = importlib.util.spec_from_file_location("docs_hooks", ROOT / "docs" / "hooks.py")
assert spec is not None and spec.loader is not None
hooks = importlib.util.module_from_spec(spec)
spec.loader.exec_module(hooks)

RESULTS = sorted((ROOT / "benchmarks" / "results").glob("*.json"))


def test_every_results_file_names_its_machine_date_commit_and_command():
    assert RESULTS
    for path in RESULTS:
        doc = json.loads(path.read_text(encoding="utf-8"))
        assert doc["benchmark"] == path.stem and doc["command"], path.name
        assert {"cpu", "cores", "load_average", "date", "commit"} <= set(doc["machine"]), path.name
        figures = doc["figures"]
        tables = figures.values() if isinstance(figures, dict) else [figures]
        for rows in tables:
            assert rows and all(isinstance(r, dict) for r in rows), path.name


def test_a_results_marker_becomes_a_table_with_its_caption():
    text = hooks.on_page_markdown("before\n\n<!-- results: clutter -->\n\nafter", None, None, None)
    assert "| density | escape |" in text and "<!--" not in text
    assert text.endswith(".*\n\nafter")  # the paragraph after the caption stays its own
    assert "commit `fd2b68c`" in text and "bench_clutter.py --fields 1000" in text
    assert "2026-12-23" in text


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
