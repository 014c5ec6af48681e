"""Where files are found and kept: package data by importlib.resources, the user's own folders."""

from __future__ import annotations

import json
import os
import pwd
import subprocess
import sys
import warnings

import pytest
from conftest import ROOT, SCENARIOS

from quadavoid_app.errors import InvalidInput, NotFound
from quadavoid_app.paths import data_dir, shipped_scenario_dir, static_dir, user_scenario_dir
from quadavoid_app.scenario_io import (
    delete_scenario,
    find_scenario_file,
    list_scenarios,
    load_named_scenario,
    save_scenario,
)

PAPER = {"paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"}


def test_package_data_is_found_by_importlib_resources():
    assert {p.stem for p in shipped_scenario_dir().glob("*.json")} >= PAPER
    for name in ("index.html", "app.js", "style.css"):
        assert (static_dir() / name).is_file()


def test_the_shipped_folders_do_not_depend_on_the_working_directory(tmp_path):
    code = ("from quadavoid_app.paths import shipped_scenario_dir, static_dir;"
            "print(shipped_scenario_dir()); print(static_dir())")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                         check=True).stdout.split()
    assert [os.path.realpath(p) for p in out] == [os.path.realpath(shipped_scenario_dir()),
                                                  os.path.realpath(static_dir())]


def test_user_folders_follow_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADAVOID_DATA", str(tmp_path / "d"))
    monkeypatch.delenv("QUADAVOID_SCENARIOS", raising=False)
    assert data_dir() == tmp_path / "d"
    assert user_scenario_dir() == tmp_path / "d" / "scenarios"
    assert user_scenario_dir(tmp_path / "other") == tmp_path / "other" / "scenarios"
    monkeypatch.setenv("QUADAVOID_SCENARIOS", str(tmp_path / "mine"))
    assert user_scenario_dir(tmp_path / "other") == tmp_path / "mine"


def test_the_conftest_keeps_tests_out_of_the_real_home():
    real_home = pwd.getpwuid(os.getuid()).pw_dir
    assert not os.path.realpath(data_dir()).startswith(os.path.realpath(real_home) + os.sep)
    assert not os.path.expanduser("~").startswith(os.path.realpath(real_home) + os.sep)


@pytest.fixture
def mine(tmp_path):
    """An empty user scenarios folder."""
    return tmp_path / "mine"


def test_an_empty_user_folder_lists_the_shipped_scenarios(mine):
    items = list_scenarios(mine)
    assert {i["name"] for i in items} == {p.stem for p in shipped_scenario_dir().glob("*.json")}
    assert {i["source"] for i in items} == {"shipped"}
    assert not mine.exists()  # listing creates nothing
    assert load_named_scenario("paper-single-left", mine).name == "paper-single-left"


def test_a_saved_scenario_goes_to_the_user_folder_and_shadows_the_shipped_one(mine):
    shipped_bytes = (shipped_scenario_dir() / "paper-single-left.json").read_bytes()
    sc = load_named_scenario("paper-single-left", mine)
    from dataclasses import replace

    mod = replace(sc, title="mine now")
    path = save_scenario(mod, mine)
    assert path == mine / "paper-single-left.json"
    assert (shipped_scenario_dir() / "paper-single-left.json").read_bytes() == shipped_bytes
    assert find_scenario_file("paper-single-left", mine) == path
    assert load_named_scenario("paper-single-left", mine).title == "mine now"
    save_scenario(replace(sc, name="brand-new"), mine)
    items = {i["name"]: i for i in list_scenarios(mine)}
    assert items["paper-single-left"]["source"] == "user"
    assert items["paper-single-left"]["shadows"] == "shipped"
    assert items["paper-single-left"]["title"] == "mine now"
    assert items["brand-new"]["source"] == "user" and "shadows" not in items["brand-new"]
    assert items["paper-single-right"]["source"] == "shipped"
    assert [i["name"] for i in list_scenarios(mine)] == sorted(items)
    # deleting the user's file brings the shipped one back; the shipped one cannot go
    delete_scenario("paper-single-left", mine)
    assert load_named_scenario("paper-single-left", mine).title == sc.title
    with pytest.raises(InvalidInput, match="shipped scenario") as exc:
        delete_scenario("paper-single-left", mine)
    assert exc.value.field == "name"
    assert (shipped_scenario_dir() / "paper-single-left.json").read_bytes() == shipped_bytes
    with pytest.raises(NotFound):
        delete_scenario("no-such", mine)


def test_a_name_is_checked_before_any_folder_is_read(mine):
    with pytest.raises(InvalidInput) as exc:
        find_scenario_file("../scenarios/paper-single-left", mine, "base")
    assert exc.value.field == "base"
    with pytest.raises(NotFound):
        find_scenario_file("no-such-scenario", mine)


def test_api_lists_both_folders_and_writes_only_the_users(tmp_path, mine):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from fastapi.testclient import TestClient

    from quadavoid_app.api import create_app
    from quadavoid_app.session import LiveSession
    from quadavoid_app.store import RunStore

    store = RunStore.open(tmp_path / "data")
    app = create_app(LiveSession(load_named_scenario("paper-single-left", mine)), scenario_dir=mine,
                     store=store)
    try:
        with TestClient(app, base_url="http://127.0.0.1") as c:  # a name the server answers to
            items = c.get("/api/scenarios").json()
            assert {i["name"] for i in items} >= PAPER and {i["source"] for i in items} == {"shipped"}
            doc = c.get("/api/scenarios/paper-multi-18-24").json()
            r = c.put("/api/scenarios/paper-multi-18-24", json=dict(doc, title="moved"))
            assert r.status_code == 201, r.text  # new in the user's folder
            assert json.loads((mine / "paper-multi-18-24.json").read_text())["title"] == "moved"
            items = {i["name"]: i for i in c.get("/api/scenarios").json()}
            assert items["paper-multi-18-24"] == {"name": "paper-multi-18-24", "title": "moved",
                                                  "obstacles": 3, "source": "user", "shadows": "shipped"}
            assert c.post("/api/runs", json={"name": "paper-multi-18-24"}).status_code in (200, 201)
            assert c.delete("/api/scenarios/paper-multi-18-24").status_code == 204
            r = c.delete("/api/scenarios/paper-multi-18-24")
            assert r.status_code == 422 and "shipped" in r.json()["detail"], r.text
            assert c.get("/api/scenarios/paper-multi-18-24").json()["title"] != "moved"
    finally:
        store.close()


def _cli(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "quadavoid_app", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120, env={**os.environ, **(env or {})})


def test_cli_from_another_folder_uses_the_package_and_the_user_folder(tmp_path):
    data = tmp_path / "data"
    p = _cli("scenarios", "--json", cwd=tmp_path, env={"QUADAVOID_DATA": str(data)})
    assert p.returncode == 0, p.stderr
    assert {i["name"] for i in json.loads(p.stdout)} >= PAPER
    mine = data / "scenarios"
    mine.mkdir(parents=True)
    doc = json.loads((SCENARIOS / "paper-single-right.json").read_text())
    doc.update(name="right-again", title="a copy")
    (mine / "right-again.json").write_text(json.dumps(doc))
    p = _cli("scenarios", cwd=tmp_path, env={"QUADAVOID_DATA": str(data)})
    assert p.returncode == 0, p.stderr
    assert "right-again" in p.stdout and "[yours]" in p.stdout and str(mine) in p.stdout
    # --data and --scenario-dir name the folders on the command line
    other = tmp_path / "other"
    p = _cli("scenarios", "--json", "--data", str(other), cwd=tmp_path)
    assert "right-again" not in p.stdout
    p = _cli("scenarios", "--json", "--scenario-dir", str(mine), cwd=tmp_path)
    assert "right-again" in p.stdout
    p = _cli("run", "right-again", "--json", "--scenario-dir", str(mine), cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["scenario"] == "right-again"
    assert not (tmp_path / "data" / "runs.sqlite3").exists()  # a headless run stores nothing
    assert sorted(os.listdir(tmp_path)) == ["data"]  # nothing made in the working directory


def test_the_editable_install_reads_the_repository_folders():
    """`make` installs the repository in editable mode: its package data is the top-level
    scenarios/ and static/, edited in place (the wheel is tested in test_wheel.py)."""
    assert os.path.samefile(shipped_scenario_dir(), SCENARIOS)
    assert os.path.samefile(static_dir(), ROOT / "static")
