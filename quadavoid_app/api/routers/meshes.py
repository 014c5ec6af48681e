"""/api/meshes: mesh files for mesh obstacles, in the scenarios folder's ``meshes/``.

A scenario names a mesh as ``meshes/<name>``; it is uploaded here as the
file's raw bytes (``Content-Type: application/octet-stream``), checked by
loading and covering it, and written atomically. Names are plain file names
with a mesh suffix; nothing is read or written outside ``meshes/``.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Request, Response, status
from starlette.concurrency import run_in_threadpool

from ...core import check_name
from ...errors import NotFound
from ...scenario_io import scenario_folders
from ...shapes import MESH_FOLDER, MESH_SUFFIXES, save_mesh
from ..deps import LimitsDep, ScenarioDirDep
from ..errors import ERROR_RESPONSES

router = APIRouter(prefix="/api/meshes", tags=["meshes"], responses=ERROR_RESPONSES)

MeshName = Annotated[str, Path(description="Plain file name ending in .stl, .obj, .ply or .glb.",
                               examples=["block.stl"])]


@router.get("", summary="List the mesh files")
def list_meshes(scenario_dir: ScenarioDirDep) -> list[dict[str, Any]]:
    """Name (as a scenario refers to it), size and source (``user`` or ``shipped``) of every
    mesh file; a user's file shadows a shipped one of the same name."""
    found: dict[str, dict[str, Any]] = {}
    for folder, source in zip(scenario_folders(scenario_dir), ("user", "shipped"), strict=True):
        meshes = folder / MESH_FOLDER
        for p in sorted(meshes.iterdir()) if meshes.is_dir() else []:
            if p.suffix.lower() in MESH_SUFFIXES and p.name not in found:
                found[p.name] = {"name": p.name, "mesh": f"{MESH_FOLDER}/{p.name}",
                                 "bytes": p.stat().st_size, "source": source}
    return [found[n] for n in sorted(found)]


@router.put("/{name}", summary="Upload or replace a mesh file",
            responses={201: {"description": "Created"}},
            openapi_extra={"requestBody": {"required": True, "content": {
                "application/octet-stream": {"schema": {"type": "string", "format": "binary"}}}}})
async def put_mesh(name: MeshName, request: Request, response: Response, scenario_dir: ScenarioDirDep,
                   limits: LimitsDep) -> dict[str, Any]:
    """The body is the file itself. It must load as a closed (watertight) triangle mesh
    within the size limits; the request's body limit applies."""
    content = await request.body()
    # the check (load, cover) takes seconds for a large mesh: in a thread, so that the event loop
    # goes on answering every other request meanwhile
    path, created = await run_in_threadpool(save_mesh, name, content, scenario_dir,
                                            max_bytes=limits.max_body)
    response.status_code = status.HTTP_201_CREATED if created else status.HTTP_200_OK
    return {"name": path.name, "mesh": f"{MESH_FOLDER}/{path.name}", "bytes": path.stat().st_size}


@router.delete("/{name}", status_code=status.HTTP_204_NO_CONTENT, summary="Delete a mesh file")
def delete_mesh(name: MeshName, scenario_dir: ScenarioDirDep) -> Response:
    check_name(name, "name")
    path = scenario_dir / MESH_FOLDER / name
    if not path.is_file():
        raise NotFound("mesh", name)
    path.unlink()
    return Response(status_code=status.HTTP_204_NO_CONTENT)
