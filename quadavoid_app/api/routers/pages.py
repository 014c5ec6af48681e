"""The landing page at /, its favicon, the ReDoc page, and the plotting library the
landing page ships with (no network needed).

The page's own files come from ``static/`` (mounted at /static by the app);
plotly.js comes from inside the plotly Python package, so nothing is
vendored into this repository and the page works offline. ReDoc comes from
fastapi-offline's package files; its page forbids images from elsewhere
(ReDoc's bundle shows a logo from its makers' site), so /redoc reaches for
nothing online either.
"""

from __future__ import annotations

import importlib.util
from functools import lru_cache
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_redoc_html
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response

router = APIRouter(tags=["pages"], include_in_schema=False)

OFFLINE_DOCS = "/static-offline-docs"
"""Where fastapi-offline serves Swagger UI's and ReDoc's files."""
_NOTHING_FROM_ELSEWHERE = ('<meta http-equiv="Content-Security-Policy" '
                           "content=\"img-src 'self' data: blob:\">")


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


@router.get("/favicon.ico")
def favicon(request: Request) -> Response:
    icon = request.app.state.static_dir / "favicon.ico"
    if not icon.is_file():
        return JSONResponse({"detail": "favicon.ico not found"}, status_code=404)
    return FileResponse(icon, media_type="image/x-icon", headers={"Cache-Control": "public, max-age=86400"})


@router.get("/redoc")
def redoc(request: Request) -> HTMLResponse:
    root = request.scope.get("root_path", "")
    page = get_redoc_html(openapi_url=f"{root}/openapi.json", title=f"{request.app.title} - ReDoc",
                          redoc_js_url=f"{root}{OFFLINE_DOCS}/redoc.standalone.js",
                          redoc_favicon_url=f"{root}/favicon.ico", with_google_fonts=False)
    html = bytes(page.body).decode().replace("<head>", "<head>\n" + _NOTHING_FROM_ELSEWHERE, 1)
    return HTMLResponse(html)
