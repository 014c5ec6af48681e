"""Property-based fuzz of the OpenAPI contract by a real client (schemathesis) against a real
uvicorn server: no request gets a 5xx, and every answer has a documented status, content type,
headers (an ``Allow`` listing every method of a 405) and body schema.

The server has its own live session, scenarios folder and run store in a temporary folder,
so its writes and session edits touch nothing else; runs and batch jobs are kept small so that
the whole fuzz stays within a few minutes. ``QUADAVOID_FUZZ_EXAMPLES`` raises the examples per
operation for a longer hunt.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from conftest import SCENARIOS
from hypothesis import HealthCheck, settings
from schemathesis.checks import (
    allow_header_conformance,
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from quadavoid_app.api import create_app
from quadavoid_app.api.services import ApiLimits
from quadavoid_app.batch import BatchLimits
from quadavoid_app.batch.jobs import JobManager
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.server import BackgroundServer
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

EXAMPLES = int(os.environ.get("QUADAVOID_FUZZ_EXAMPLES", "25"))
"""Examples per operation; raise it for a longer hunt (the suite keeps it small)."""
CHECKS = [not_a_server_error, response_schema_conformance, status_code_conformance,
          content_type_conformance, response_headers_conformance, allow_header_conformance]


_ROOT = Path(tempfile.mkdtemp(prefix="quadavoid-fuzz-"))
shutil.copytree(SCENARIOS, _ROOT / "scenarios")
SESSION = LiveSession(load_scenario("paper-single-left", _ROOT / "scenarios"))
STORE = RunStore.open(_ROOT / "data", capacity=50)
# batch jobs fly in the background: this manager keeps any one the fuzz starts small
JOBS = JobManager(STORE.path, scenario_dir=_ROOT / "scenarios", threads=1,
                  limits=BatchLimits(max_runs=8, max_vehicle_steps=400_000, max_bases=2,
                                     max_grid_values=4, max_fields=4))
# headless runs of at most 200 s at 1 ms, so that a few dozen of them take seconds
APP = create_app(SESSION, scenario_dir=_ROOT / "scenarios", store=STORE, jobs=JOBS,
                 limits=ApiLimits(max_steps=200_000, max_concurrent_runs=1))
# The operations are read from the app's own description (schemathesis reads them when this
# module is collected); the requests go over TCP to the server the fixture below starts.
schema = schemathesis.openapi.from_dict(APP.openapi())


@pytest.fixture(scope="module")
def served():
    server = BackgroundServer(APP).start()
    yield server.url
    server.stop()
    APP.state.runner.close()
    JOBS.close()
    STORE.close()
    shutil.rmtree(_ROOT, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=True)
def test_fuzz(case, served):
    case.call_and_validate(base_url=served, checks=CHECKS, timeout=120)


def test_the_fuzz_left_the_session_consistent(served):
    state = SESSION.state()
    assert state.scenario == SESSION.scenario.name
    assert [o.id for o in state.obstacles] == [o.id for o in SESSION.scenario.obstacles]
