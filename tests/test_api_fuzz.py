"""Property-based fuzz of the OpenAPI schema (schemathesis): no request gets a 5xx, and
every answer has a documented status, content type and body schema.

The fuzz has its own live session, scenarios folder and run store (in a
temporary folder made at import, as schemathesis reads the schema then), so
its writes and session edits touch nothing else.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_schema_conformance,
    status_code_conformance,
)

from quadavoid_app.api import create_app
from quadavoid_app.batch import BatchLimits
from quadavoid_app.batch.jobs import JobManager
from quadavoid_app.scenario_io import load_scenario
from quadavoid_app.security import AccessPolicy
from quadavoid_app.session import LiveSession
from quadavoid_app.store import RunStore

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
EXAMPLES = int(os.environ.get("QUADAVOID_FUZZ_EXAMPLES", "30"))
"""Examples per operation; raise it for a longer hunt (the suite keeps it small)."""

_ROOT = Path(tempfile.mkdtemp(prefix="quadavoid-fuzz-"))
shutil.copytree(SCENARIOS, _ROOT / "scenarios")
SESSION = LiveSession(load_scenario("paper-single-left", _ROOT / "scenarios"))
STORE = RunStore.open(_ROOT / "data", capacity=50)
# Batch jobs fly in the background: this manager keeps any one the fuzz starts small.
JOBS = JobManager(STORE.path, scenario_dir=_ROOT / "scenarios", threads=1,
                  limits=BatchLimits(max_runs=8, max_vehicle_steps=400_000, max_bases=2,
                                     max_grid_values=4, max_fields=4))
# schemathesis's ASGI client calls itself "testserver"
APP = create_app(SESSION, scenario_dir=_ROOT / "scenarios", store=STORE, jobs=JOBS,
                 policy=AccessPolicy(frozenset({"127.0.0.1", "localhost", "testserver"})))

schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(scope="module", autouse=True)
def _cleanup():
    yield
    JOBS.close()
    STORE.close()
    shutil.rmtree(_ROOT, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
          derandomize=EXAMPLES <= 30)
def test_fuzz(case):
    response = case.call()
    case.validate_response(response, checks=[not_a_server_error, response_schema_conformance,
                                             status_code_conformance, content_type_conformance])


def test_the_fuzz_left_the_session_consistent():
    state = SESSION.state()
    assert state.scenario == SESSION.scenario.name
    assert [o.id for o in state.obstacles] == [o.id for o in SESSION.scenario.obstacles]
