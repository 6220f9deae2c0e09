"""``GET /``: the planning page. Its files live in ``api/static/`` and are served at ``/static``.

The page needs no API key to load; it sends the key the user enters with every request it
makes to ``/v1``.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

STATIC_DIR = Path(__file__).resolve().parents[1] / "static"

router = APIRouter(tags=["page"])


@router.get("/", include_in_schema=False)
async def index() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html")
