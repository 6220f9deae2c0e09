"""``python -m api``: serve api.main:app with uvicorn on UNIPLAN_HOST:UNIPLAN_PORT, with the
connection limits of the settings (:meth:`api.settings.Settings.uvicorn_options`)."""

from __future__ import annotations

import uvicorn

from api.settings import get_settings


def main() -> None:
    settings = get_settings()
    uvicorn.run("api.main:app", log_level="info", **settings.uvicorn_options())


if __name__ == "__main__":
    main()
