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


# The modules outside the core that still read the kernel's packed arrays by their columns
# (core/layout.py): the exports and the oracles. This list only shrinks: the session, the
# viewer and the API read the fleet through its typed readout (core/readout.py).
STILL_READING_COLUMNS = {"mcap_export.py", "rerun_export.py", "oracle.py", "avoidability.py", "animation.py"}


def test_no_module_outside_the_core_names_a_kernel_column():
    import re
    from pathlib import Path

    import quadavoid_app

    root = Path(quadavoid_app.__file__).parent
    column = re.compile(r"\blayout\b.*import|\bimport\b.*\blayout\b|from \.+core\.layout")
    reading = set()
    for path in root.rglob("*.py"):
        rel = path.relative_to(root)
        if rel.parts[0] == "core":
            continue
        if any(column.search(line) for line in path.read_text().splitlines()):
            reading.add(str(rel))
    assert reading == STILL_READING_COLUMNS, (
        f"these modules outside the core import the kernel's layout: {sorted(reading)}; read "
        "the fleet through its readout (Fleet.view/save, Trajectory) instead")
