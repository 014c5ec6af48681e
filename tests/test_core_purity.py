"""The core imports numpy, numba and the standard library only, so it runs anywhere numba does."""

from __future__ import annotations

import json
import subprocess
import sys

FORBIDDEN = ("viser", "fastapi", "starlette", "pydantic", "uvicorn", "matplotlib", "trimesh",
             "dask", "distributed", "tqdm", "plotly")


def test_core_imports_no_adapter_library():
    code = (
        "import sys, json; import quadavoid_app.core as c; "
        "c.simulate; print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    top = set(json.loads(out.stdout))
    assert "numpy" in top
    leaked = [m for m in FORBIDDEN if m in top]
    assert not leaked, f"the core pulled in {leaked}"
