"""Batch runs: parameter sweeps and random obstacle fields, in-process or on Dask.

- :mod:`.spec`: the batch description (JSON) and its expansion into runs;
- :mod:`.fields`: seeded random obstacle fields;
- :mod:`.runner`: flying the runs on every core, or on a Dask cluster;
- :mod:`.aggregate`: counts, success rate, percentiles, tables, row files;
- :mod:`.plots`: heat maps and the worst runs' paths (matplotlib);
- :mod:`.jobs`: batches as background jobs kept in SQLite (the API's);
- :mod:`.cli`: the ``quadavoid batch`` command.
"""

from .aggregate import Aggregate, aggregate, write_rows
from .fields import FieldSpec, random_field
from .runner import BatchResult, row_columns, run_batch
from .spec import (
    API_LIMITS,
    CLI_LIMITS,
    BatchFile,
    BatchLimits,
    BatchPlan,
    RunSpec,
    expand,
    parse_batch,
    plan_batch,
)

__all__ = [
    "Aggregate", "aggregate", "write_rows",
    "FieldSpec", "random_field",
    "BatchResult", "row_columns", "run_batch",
    "API_LIMITS", "CLI_LIMITS", "BatchFile", "BatchLimits", "BatchPlan", "RunSpec",
    "expand", "parse_batch", "plan_batch",
]
