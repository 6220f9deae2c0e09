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


@router.get("/favicon.ico", include_in_schema=False)
async def favicon() -> FileResponse:
    """Browsers ask for it on any page, the page's own icon link notwithstanding."""
    return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml")
