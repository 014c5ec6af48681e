"""The run store: SQLite in the data folder, bounded, WAL, thread-safe, kept across reopen."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from quadavoid_app.errors import NotFound, QuadavoidError
from quadavoid_app.store import DB_FILE, RunStore, default_data_dir


def _result(i: int) -> dict:
    return {"scenario": f"s{i}", "outcome": "arrived", "arrival_time": float(i), "events": [{"t": 1.0,
            "type": "arrive"}]}


def test_add_get_recent(tmp_path):
    with RunStore.open(tmp_path) as store:
        a = store.add({"name": "s1", "sim": {"dt": 0.001}}, _result(1))
        b = store.add({"name": "s2"}, _result(2))
        assert len(a.id) == 12 and a.id != b.id
        got = store.get(a.id)
        assert got.scenario == {"name": "s1", "sim": {"dt": 0.001}} and got.result == _result(1)
        assert got.scenario_name == "s1" and got.outcome == "arrived"
        assert got.created_iso.endswith("+00:00")
        assert [r.id for r in store.recent()] == [b.id, a.id]
        assert a.id in store and "nope" not in store
        with pytest.raises(NotFound):
            store.get("nope")
        store.delete(a.id)
        with pytest.raises(NotFound):
            store.delete(a.id)
        assert len(store) == 1
    assert (tmp_path / DB_FILE).is_file()


def test_bounded_keeps_the_most_recent(tmp_path):
    with RunStore(tmp_path / "runs.db", capacity=5) as store:
        runs = [store.add({"name": f"s{i}"}, _result(i)) for i in range(8)]
        assert len(store) == 5
        for old in runs[:3]:
            with pytest.raises(NotFound):
                store.get(old.id)
        assert [r.id for r in store.recent()] == [r.id for r in reversed(runs[3:])]


def test_survives_reopen_and_a_second_connection(tmp_path):
    with RunStore.open(tmp_path) as store:
        run = store.add({"name": "s"}, _result(7))
        with RunStore.open(tmp_path) as other:  # say the CLI reading while the server writes
            assert other.get(run.id).result == _result(7)
    with RunStore.open(tmp_path) as store:
        assert store.get(run.id).result["arrival_time"] == 7.0


def test_wal_mode(tmp_path):
    RunStore.open(tmp_path).close()
    con = sqlite3.connect(tmp_path / DB_FILE)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    con.close()


def test_threads(tmp_path):
    store = RunStore.open(tmp_path, capacity=100)
    errors: list[BaseException] = []
    ids: list[str] = []
    lock = threading.Lock()

    def work(k: int) -> None:
        try:
            for i in range(25):
                run = store.add({"name": f"t{k}"}, _result(i))
                assert store.get(run.id).scenario_name == f"s{i}"
                store.recent(10)
                with lock:
                    ids.append(run.id)
        except BaseException as exc:  # noqa: B036 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(set(ids)) == 200
    assert len(store) == 100
    store.close()


def test_not_a_database(tmp_path):
    (tmp_path / DB_FILE).write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(QuadavoidError, match="not a usable run store"):
        RunStore.open(tmp_path)


def test_default_data_dir(monkeypatch, tmp_path):
    monkeypatch.setenv("QUADAVOID_DATA", str(tmp_path / "elsewhere"))
    assert default_data_dir() == tmp_path / "elsewhere"
    monkeypatch.delenv("QUADAVOID_DATA")
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "share"))
    monkeypatch.chdir(tmp_path)
    assert default_data_dir() == tmp_path / "share" / "quadavoid"  # never the working directory


def test_capacity_must_be_positive(tmp_path):
    with pytest.raises(ValueError):
        RunStore(tmp_path / "x.db", capacity=0)
