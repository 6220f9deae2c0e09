"""Fixtures for the browser tests: a real server on 127.0.0.1 and Debian's headless Chromium.

The browser is Debian's ``chromium`` driven through its matching ``chromium-driver`` (both
installed by ``.ci/run``); Selenium is pointed at both, so it never tries to download one.
Without them the tests fail under CI (``CI`` set) and are skipped elsewhere.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.options import Options
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.support.ui import WebDriverWait

from uniplan.loopback import LoopbackServer

CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
#: Flags for a closed network: no background requests, no first-run pages.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1400,900",  # the window of issue 15's "first ten minutes"
)
API_KEY = "browser-test-key"
#: Where the screenshot is kept after the run (gitignored, like every PNG outside docs/).
ARTIFACTS = Path(__file__).resolve().parent / "artifacts"


def require_browser() -> None:
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if not missing:
        return
    reason = f"{', '.join(missing)} missing: apt-get install chromium chromium-driver"
    if os.environ.get("CI"):
        pytest.fail(reason)
    pytest.skip(reason)


@pytest.fixture(scope="module")
def server() -> Iterator[LoopbackServer]:
    """The service with an API key, as a deployment with one would run."""
    with LoopbackServer(api_key=API_KEY) as s:
        yield s


@pytest.fixture(scope="module")
def downloads() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="uniplan-downloads-") as folder:
        yield Path(folder)


@pytest.fixture(scope="module")
def driver(downloads: Path) -> Iterator[webdriver.Chrome]:
    require_browser()
    options = Options()
    options.binary_location = str(CHROMIUM)
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    profile = tempfile.TemporaryDirectory(prefix="uniplan-chromium-")
    options.add_argument(f"--user-data-dir={profile.name}")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    options.add_experimental_option(
        "prefs",
        {"download.default_directory": str(downloads), "download.prompt_for_download": False},
    )
    browser = webdriver.Chrome(options=options, service=Service(str(CHROMEDRIVER)))
    try:
        yield browser
    finally:
        browser.quit()
        profile.cleanup()


def wait_for(browser: webdriver.Chrome, script: str, timeout: float = 20.0, *args: Any) -> Any:
    """Wait until ``script`` (a JS expression) is truthy; return its value."""
    return WebDriverWait(browser, timeout, poll_frequency=0.05).until(
        lambda b: b.execute_script(f"return {script};", *args),
        message=f"timed out waiting for: {script}",
    )


def console_errors(browser: webdriver.Chrome) -> list[dict[str, Any]]:
    """Console entries at error level since the last call."""
    return [entry for entry in browser.get_log("browser") if entry["level"] == "SEVERE"]


@pytest.fixture
def page(driver: webdriver.Chrome, server: LoopbackServer) -> Callable[..., webdriver.Chrome]:
    """Open the page fresh, with the API key stored as a user who typed it before would have."""

    def open_page(api_key: str | None = API_KEY) -> webdriver.Chrome:
        driver.get(f"{server.url}/static/style.css")  # same origin, for localStorage
        driver.execute_script("localStorage.clear();")
        if api_key is not None:
            driver.execute_script("localStorage.setItem('uniplan.apiKey', arguments[0]);", api_key)
        console_errors(driver)  # drop what came before
        driver.get(f"{server.url}/")
        return driver

    return open_page


@pytest.fixture
def artifacts() -> Path:
    ARTIFACTS.mkdir(exist_ok=True)
    return ARTIFACTS
