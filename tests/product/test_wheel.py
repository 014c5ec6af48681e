"""The package as a user installs it: the wheel (built from the sdist, as ``python -m build``
makes both) in a fresh virtual environment outside the repository, used from another folder
with a home folder of its own, so nothing of the repository or the test run is in reach."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tarfile
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest
from conftest import ROOT, free_port

from quadavoid_app import __version__

pytestmark = pytest.mark.slow

PAPER = {"paper-single-left", "paper-single-right", "paper-multi-18-24", "paper-multi-20-22"}


def _check(cmd: list[str], **kw) -> subprocess.CompletedProcess[str]:
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert p.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p


def _tree() -> list[str]:
    """The files of the working tree that git does not ignore (no .venv, build/ or caches)."""
    files = _check(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                   cwd=ROOT).stdout.split("\0")
    return [name for name in files if name and (ROOT / name).is_file()]


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    """The sdist and the wheel, built by ``python -m build`` from a copy of the working tree."""
    out = tmp_path_factory.mktemp("dist")
    src = tmp_path_factory.mktemp("src") / "quadavoid"
    for name in _tree():
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, src / name)
    built = _check([sys.executable, "-m", "build", "--outdir", str(out), str(src)], timeout=600)
    (out / "build.log").write_text(built.stdout + built.stderr)
    return out


def test_the_build_has_no_packaging_warning(dist):
    # a data folder inside a package (scenarios/meshes) not listed as a package made setuptools
    # print about 40 lines of warning on every install, `make run` included
    log = (dist / "build.log").read_text()
    assert "absent from the `packages` configuration" not in log, log[-3000:]


def _one(folder: Path, pattern: str) -> Path:
    found = sorted(folder.glob(pattern))
    assert len(found) == 1, f"{pattern}: {found}"
    return found[0]


def test_the_wheel_holds_every_package_and_its_data(dist):
    names = set(zipfile.ZipFile(_one(dist, "*.whl")).namelist())
    tree = _tree()
    missing = sorted(n.removesuffix("/__init__.py").replace("/", ".") for n in tree
                     if n.startswith("quadavoid_app/") and n.endswith("/__init__.py") and n not in names)
    assert not missing, f"add {missing} to [tool.setuptools] packages in pyproject.toml"
    for name in tree:
        if name.startswith("quadavoid_app/") and name.endswith(".py"):
            assert name in names
        if name.startswith(("scenarios/", "static/")):  # every file, or a package-data glob misses it
            assert f"quadavoid_app/{name}" in names, \
                f"{name} is not in the wheel: add its kind to package-data in pyproject.toml"
    assert not [n for n in names if n.startswith(("tests/", "scenarios/", "static/"))]
    meta = zipfile.ZipFile(_one(dist, "*.whl")).read(f"quadavoid-{__version__}.dist-info/METADATA").decode()
    assert "License-Expression: MIT" in meta
    assert "License-File: LICENSE" in meta
    assert f"quadavoid-{__version__}.dist-info/licenses/LICENSE" in names


def test_the_sdist_can_rebuild_everything(dist):
    with tarfile.open(_one(dist, "*.tar.gz")) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for needed in ("pyproject.toml", "README.md", "Makefile", "scenarios/paper-single-left.json",
                   "static/index.html", "static/app.js", "quadavoid_app/cli.py", "tests/conftest.py",
                   "docs/method.md", "examples/01_headless_run.py", "LICENSE"):
        assert needed in names


@pytest.fixture(scope="module")
def user(dist, tmp_path_factory) -> dict:
    """A fresh venv with the wheel installed, a home folder and a working folder of its own."""
    base = tmp_path_factory.mktemp("user")
    venv = base / "venv"
    _check([sys.executable, "-m", "venv", str(venv)], timeout=300)
    t0 = time.perf_counter()
    # --no-compile: no .pyc files for the dependencies up front (Python writes them on import)
    _check([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "--no-compile",
            str(_one(dist, "*.whl"))], timeout=900)
    print(f"\nwheel test: pip install of the wheel and its dependencies {time.perf_counter() - t0:.0f} s")
    home, work = base / "home", base / "work"
    home.mkdir()
    work.mkdir()
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("QUADAVOID_", "XDG_", "PYTHON", "VIRTUAL_ENV"))}
    env.update(HOME=str(home), PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    return {"exe": str(venv / "bin" / "quadavoid"), "python": str(venv / "bin" / "python"),
            "home": home, "work": work, "env": env}


def _quadavoid(user: dict, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return _check([user["exe"], *args], cwd=user["work"], env=user["env"], timeout=timeout)


def test_the_installed_package_is_the_wheel_not_the_repository(user):
    code = ("import quadavoid_app, quadavoid_app.paths as p;"
            "print(quadavoid_app.__file__); print(p.shipped_scenario_dir()); print(p.static_dir());"
            "print(p.data_dir())")
    out = _check([user["python"], "-c", code], cwd=user["work"], env=user["env"]).stdout.split()
    for path in out[:3]:
        assert "site-packages" in path and not path.startswith(str(ROOT)), out
    assert out[3] == str(user["home"] / ".local" / "share" / "quadavoid")
    assert _quadavoid(user, "--version").stdout.strip() == f"quadavoid {__version__}"


def test_scenarios_lists_the_shipped_paper_scenarios(user):
    out = _quadavoid(user, "scenarios").stdout
    for name in PAPER:
        assert name in out
    items = json.loads(_quadavoid(user, "scenarios", "--json").stdout)
    assert {i["name"] for i in items} >= PAPER and {i["source"] for i in items} == {"shipped"}


def test_a_headless_run_flies_a_shipped_scenario(user):
    d = json.loads(_quadavoid(user, "run", "paper-single-left", "--json", timeout=600).stdout)
    assert d["scenario"] == "paper-single-left" and d["outcome"] == "arrived"
    assert [e["type"] for e in d["events"]] == ["detect", "activate", "leave_cone", "complete", "arrive"]
    assert not list(user["work"].iterdir())  # nothing written where the command was started


def _get(url: str) -> tuple[int, str, bytes]:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status, r.headers.get("content-type", ""), r.read()


def _wait_for(url: str, proc: subprocess.Popen, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise AssertionError(f"serve exited with {proc.returncode}: {proc.stderr.read()}")
        try:
            _get(url)
            return
        except OSError:
            time.sleep(0.3)
    raise AssertionError(f"serve did not answer {url} within {timeout} s")


def test_serve_gives_the_landing_page_the_api_and_the_viewer(user):
    port, viser_port = free_port(), free_port()
    proc = subprocess.Popen([user["exe"], "serve", "--port", str(port), "--viser-port", str(viser_port)],
                            cwd=user["work"], env=user["env"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        api = f"http://127.0.0.1:{port}"
        _wait_for(f"{api}/api/health", proc, timeout=300)
        status, _, body = _get(f"{api}/")
        page = body.decode()
        assert status == 200 and "<html" in page.lower()
        scripts = re.findall(r'<script src="(/[^"]+)"', page)
        assert "/static/app.js" in scripts
        for src in scripts + re.findall(r'<link rel="stylesheet" href="(/[^"]+)"', page):
            status, ctype, content = _get(api + src)
            assert status == 200 and content, src
        assert "javascript" in _get(f"{api}/static/app.js")[1]
        status, _, body = _get(f"{api}/api/scenarios")
        assert status == 200 and {i["name"] for i in json.loads(body)} >= PAPER
        status, _, body = _get(f"{api}/docs")
        assert status == 200
        viewer = json.loads(_get(f"{api}/api/health")[2])["viewer_url"]
        status, _, body = _get(viewer)
        assert status == 200 and b"<html" in body.lower()
        body = json.dumps({"name": "paper-single-right"}).encode()
        req = urllib.request.Request(f"{api}/api/runs", data=body, method="POST",
                                     headers={"content-type": "application/json"})
        with urllib.request.urlopen(req, timeout=120) as r:
            assert r.status == 201 and json.loads(r.read())["outcome"] == "arrived"
    finally:
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "quadavoid: stopped" in out
    data = user["home"] / ".local" / "share" / "quadavoid"
    assert (data / "runs.sqlite3").is_file()  # the run store is in the per-user data folder
    assert not list(user["work"].iterdir())
