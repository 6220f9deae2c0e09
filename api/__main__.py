"""``python -m api``: serve api.main:app with uvicorn on UNIPLAN_HOST:UNIPLAN_PORT."""

from __future__ import annotations

import uvicorn

from api.settings import get_settings


def main() -> None:
    settings = get_settings()
    uvicorn.run("api.main:app", host=settings.host, port=settings.port, log_level="info")


if __name__ == "__main__":
    main()
