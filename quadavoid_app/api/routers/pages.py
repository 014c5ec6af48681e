"""The landing page at / and the plotting library it ships with (no network needed).

The page's own files come from ``static/`` (mounted at /static by the app);
plotly.js comes from inside the plotly Python package, so nothing is
vendored into this repository and the page works offline.
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.responses import FileResponse, JSONResponse, Response

router = APIRouter(tags=["pages"], include_in_schema=False)


@lru_cache(maxsize=1)
def plotly_js() -> Path | None:
    """``plotly.min.js`` of the installed plotly package, or None without plotly."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or spec.origin is None:
        return None
    path = Path(spec.origin).parent / "package_data" / "plotly.min.js"
    return path if path.is_file() else None


@router.get("/")
def landing_page(request: Request) -> Response:
    index = request.app.state.static_dir / "index.html"
    if not index.is_file():
        return JSONResponse({"detail": f"landing page not found in {index.parent}"}, status_code=404)
    return FileResponse(index, media_type="text/html")


@router.get("/vendor/plotly.min.js")
def plotly_bundle() -> Response:
    path = plotly_js()
    if path is None:
        return JSONResponse({"detail": "plotly is not installed (pip install plotly)"}, status_code=404)
    return FileResponse(path, media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=86400"})
