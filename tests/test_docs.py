"""The README and docs/ pages link to files and headings that exist; CI runs the README's tests."""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import check_png
from uniplan.loopback import free_port

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def anchors(page: Path) -> set[str]:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    headings = re.findall(r"^#+ (.+)$", text, re.M)
    return {re.sub(r"[^\w\- ]", "", h.lower()).replace(" ", "-") for h in headings}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_links_resolve(page: Path) -> None:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    for target in LINK.findall(text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        linked = (page.parent / path).resolve() if path else page
        assert linked.exists(), f"{page.name}: {target}"
        if anchor:
            assert anchor in anchors(linked), f"{page.name}: {target}"


def test_every_docs_page_is_linked_from_the_readme() -> None:
    readme = (ROOT / "README.md").read_text()
    for page in PAGES[1:]:
        assert f"(docs/{page.name}" in readme, page.name


def test_ci_runs_the_quick_start_test_command() -> None:
    quick = (ROOT / "README.md").read_text().split("## Quick start", 1)[1]
    block = re.search(r"```bash\n(.*?)```", quick, re.S).group(1).splitlines()
    ci = (ROOT / ".ci/run").read_text().strip().splitlines()[-1]
    assert len(block) == 2 and block[1] == ci
    assert block[0].endswith(".venv/bin/uniplan demo")


# --- every README block a user would copy, run from a clean copy of the tree --------------
#
# Each fenced block of the README is keyed by its section ("Command line", or "Quick start
# #2" for a section's second block). A block is run as written, or in a reduced form by the
# substitutions listed with it (each must still match the README, or the test fails), or it
# is listed in NOT_RUN with the reason. Blocks run in a copy of the tracked files (what a
# clone of the tree holds, without .venv, outputs or caches), whose .venv links to the venv
# running the tests, and with PYTHONPATH on the copy so that its own code is the one run.

FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.M | re.S)
HEADING = re.compile(r"^#+ (.+)$", re.M)
#: Files the README's blocks write in the folder they run in: none may appear in the checkout.
WRITTEN = ("plan.json", "plan.csv", "plan.png", "uniplan-demo.png", "suite.jsonl",
           "records.jsonl", "bench")  # fmt: skip

NOT_RUN = {
    "Docker": "needs a Docker daemon; tests/api/test_docker.py runs the image's install step "
    "into a venv and serves from it",
    "Test tiers": "the fast tier of this very suite (docs/testing.md lists what it runs)",
}
#: A venv made and filled from the package index: the copy's .venv is the tests' own.
PIP_REASON = "the copy's .venv is the one running the tests, with every extra installed"


def readme_blocks() -> dict[str, tuple[str, str]]:
    """Every fenced block of the README: {"Section" or "Section #k": (language, text)}."""
    text = (ROOT / "README.md").read_text()
    headings = [(m.start(), m.group(1)) for m in HEADING.finditer(FENCE.sub("", text))]
    blocks: dict[str, tuple[str, str]] = {}
    seen: dict[str, int] = {}
    fenced_away = 0  # characters of fences before here, for positions in the unfenced text
    for match in FENCE.finditer(text):
        where = match.start() - fenced_away
        fenced_away += match.end() - match.start()
        section = max((h for h in headings if h[0] <= where), default=(0, "top"))[1]
        seen[section] = seen.get(section, 0) + 1
        key = section if seen[section] == 1 else f"{section} #{seen[section]}"
        blocks[key] = (match.group(1), match.group(2))
    return blocks


def reduced(key: str, substitutions: tuple[tuple[str, str, str], ...]) -> str:
    """The block's text with each substitution made; each must match the README."""
    text = readme_blocks()[key][1]
    for old, new, reason in substitutions:
        assert old in text, f"README {key!r} no longer has {old!r} ({reason})"
        text = text.replace(old, new)
    return text


@pytest.fixture
def clean_copy(tmp_path: Path) -> Path:
    """The tracked files of the tree, copied; .venv links to the venv running the tests."""
    folder = tmp_path / "uniplan"
    listed = subprocess.run(
        ["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True
    ).stdout.decode()
    for name in filter(None, listed.split("\0")):
        source = ROOT / name
        if source.is_file():  # a tracked file deleted in the working tree is not copied
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, folder / name)
    (folder / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    return folder


@pytest.fixture(autouse=True)
def _nothing_written_into_the_checkout() -> Iterator[None]:
    def stamp() -> dict[str, float]:
        return {n: (ROOT / n).stat().st_mtime for n in WRITTEN if (ROOT / n).exists()}

    before = stamp()
    yield
    assert stamp() == before, "a README block wrote into the checkout"


def run_block(
    folder: Path, script: str, language: str = "bash", timeout: float = 300, **env: str
) -> subprocess.CompletedProcess[str]:
    """Run a block's text in ``folder`` with the folder's own code first on the path."""
    command = ["bash", "-e", "-c", script] if language == "bash" else [sys.executable, "-c", script]
    done = subprocess.run(
        command, cwd=folder, capture_output=True, text=True, timeout=timeout,
        env={**os.environ, "PYTHONPATH": str(folder), **env},
    )  # fmt: skip
    assert done.returncode == 0, f"exit {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr}"
    return done


def json_documents(text: str) -> list[Any]:
    """The JSON documents printed one after another on a stream."""
    decoder, found, at = json.JSONDecoder(), [], 0
    while at < len(text):
        if text[at].isspace():
            at += 1
            continue
        document, at = decoder.raw_decode(text, at)
        found.append(document)
    return found


#: The README's blocks each test runs (so that the list below is checked against the README).
RUN = {
    "Quick start": "test_quick_start_demo",
    "Plan from Python": "test_python_blocks",
    "Simulate the robot tracking a plan": "test_python_blocks",
    "Command line": "test_command_line_block",
    "Batch studies": "test_batch_block",
    "Plan over HTTP": "test_http_and_client_blocks",
    "Python client": "test_http_and_client_blocks",
    "Plan in the browser": "test_browser_block",
}


def test_every_readme_block_is_run_or_listed_with_a_reason() -> None:
    blocks = readme_blocks()
    assert not set(RUN) & set(NOT_RUN)
    assert set(blocks) == set(RUN) | set(NOT_RUN), "a README block neither run nor listed"
    names = {name for name in globals() if name.startswith("test_")}
    assert set(RUN.values()) <= names
    assert all(language in ("bash", "python") for language, _ in blocks.values())


@pytest.mark.slow
def test_quick_start_demo(clean_copy: Path) -> None:
    script = reduced("Quick start", (
        ("python3.11 -m venv .venv && .venv/bin/pip install -e '.[plot]' && ", "", PIP_REASON),
        (".venv/bin/python -m pytest", "true",
         "the whole test suite, this test among them; CI runs exactly it "
         "(test_ci_runs_the_quick_start_test_command)"),
        ("python3.11 -m venv .venv && .venv/bin/pip install -e '.[test]' && ", "", PIP_REASON),
    ))  # fmt: skip
    out = run_block(clean_copy, script).stdout
    assert "T_f = 7.7460 s (sqrt(60) = 7.7460), cost 15.4919" in out  # the exam's numbers
    assert out.count("status optimal") == 2 and "proven lower bound" in out
    assert re.search(r"passes the disc on the (left|right); the other side costs the same", out)
    check_png(clean_copy / "uniplan-demo.png", (15.0, 5.8), 150)


def test_python_blocks(clean_copy: Path) -> None:
    """The two Python blocks run in one session, as a reader pastes them (the second uses
    the first's ``result``)."""
    script = readme_blocks()["Plan from Python"][1] + readme_blocks()[
        "Simulate the robot tracking a plan"][1]  # fmt: skip
    lines = run_block(clean_copy, script, "python").stdout.splitlines()
    status, final_time, cost = lines[0].split()
    assert status == "optimal" and 6 < float(final_time) < 10 and 14.5 < float(cost) < 17
    assert 0 <= float(lines[1]) < 0.2  # the proven clearance, m
    metrics = ast.literal_eval(lines[2])  # a printed dict of floats (and None)
    assert 0.3 < metrics["max_position_error"] < 0.6  # the offset is ~0.42 m
    assert metrics["final_position_error"] < 1e-3 and metrics["min_clearance"] is None


@pytest.mark.slow
def test_command_line_block(clean_copy: Path) -> None:
    out = run_block(clean_copy, readme_blocks()["Command line"][1]).stdout
    plan = json.loads((clean_copy / "plan.json").read_text())
    assert plan["status"] == "optimal" and plan["clearance"]["certified_lower_bound"] >= 0
    check_png(clean_copy / "plan.png", (10.0, 4.8), 150)
    metrics, limited = json_documents(out)  # the rollout's metrics, then the last plan
    assert metrics["max_position_error"] > 0.3 and metrics["final_position_error"] < 1e-3
    assert limited["status"] == "optimal"
    assert max(limited["trajectory"]["v"]) <= 0.5 + 1e-6
    assert max(abs(w) for w in limited["trajectory"]["omega"]) <= 1 + 1e-6
    rows = (clean_copy / "plan.csv").read_text().splitlines()
    assert rows[0] == "t,x,y,theta,v,omega" and len(rows) > 10


@pytest.mark.slow
def test_batch_block(clean_copy: Path) -> None:
    script = reduced("Batch studies", (
        (".venv/bin/pip install -e '.[batch,plot]' && ", "", PIP_REASON),
        ("--count 8", "--count 1", "one scenario a suite shows every step, 8 take ~15 s"),
    ))  # fmt: skip
    out = run_block(clean_copy, script).stdout
    suite = (clean_copy / "suite.jsonl").read_text().splitlines()
    records = [json.loads(r) for r in (clean_copy / "records.jsonl").read_text().splitlines()]
    suites = {json.loads(line)["scenario"]["suite"] for line in suite}
    assert suites == {"seed", "random-sparse", "random-medium", "random-dense", "narrow",
                      "turnaround"}  # fmt: skip
    assert len(records) == 2 * len(suite)  # the optimal and seed methods each
    assert {r["method"] for r in records} == {"optimal", "seed"}
    assert all(r["status"] == "optimal" for r in records if r["method"] == "optimal")
    assert f"| all | optimal | {len(suite)} | 100% |" in out
    for picture in ("distributions.png", "plans.png"):
        assert (clean_copy / "bench" / picture).stat().st_size > 20_000


def wait_ready(url: str, process: subprocess.Popen[str], timeout: float = 120) -> None:
    from uniplan.loopback import wait_ready as poll

    assert poll(url, process, timeout) == "ready", "the server exited or never became ready"


@pytest.mark.service
def test_http_and_client_blocks(clean_copy: Path) -> None:
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    block = reduced("Plan over HTTP", (
        (".venv/bin/pip install -e '.[service]'\n", "", PIP_REASON),
        ("localhost:8000", f"127.0.0.1:{port}", "a free port: 8000 may be taken"),
    )).splitlines()  # fmt: skip
    server_line = next(line for line in block if "python -m api" in line)
    serve = server_line.split("#")[0].strip()  # the comment names the other way
    env = {**os.environ, "PYTHONPATH": str(clean_copy), "UNIPLAN_PORT": str(port),
           "UNIPLAN_WORKERS": "1"}  # fmt: skip
    server = subprocess.Popen(
        ["bash", "-c", f"exec {serve}"], cwd=clean_copy, env=env, text=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_ready(url, server)
        curl = "\n".join(line for line in block if line != server_line)
        answer = json.loads(run_block(clean_copy, curl).stdout)
        assert answer["status"] == "optimal" and answer["clearance"]["certified_lower_bound"] >= 0
        client = reduced("Python client", (
            ("http://127.0.0.1:8000", url, "the server this test started, on a free port"),
        ))  # fmt: skip
        first, second = run_block(clean_copy, client, "python").stdout.splitlines()
        status, total, clearance = first.split(" ", 2)
        assert status == "optimal" and 14.5 < float(total) < 17 and clearance == "None"
        assert second.startswith("[('goal', ") and "start" in second
    finally:
        server.terminate()
        server.wait(timeout=20)


@pytest.mark.service
def test_browser_block(clean_copy: Path) -> None:
    """``uniplan serve --open`` serves the page and opens it once ready; the browser it
    opens is ``$BROWSER``, here a command that records the address."""
    import httpx

    port = free_port()
    opened = clean_copy / "opened.txt"
    browser = clean_copy / "record-url"  # webbrowser runs $BROWSER with the address
    browser.write_text(f'#!/bin/sh\necho "$1" > {opened}\n')
    browser.chmod(0o755)
    command = readme_blocks()["Plan in the browser"][1].split("#")[0].strip()
    env = {**os.environ, "PYTHONPATH": str(clean_copy), "UNIPLAN_PORT": str(port),
           "UNIPLAN_WORKERS": "1", "BROWSER": str(browser)}  # fmt: skip
    server = subprocess.Popen(
        ["bash", "-c", f"exec {command}"], cwd=clean_copy, env=env, text=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (opened.exists() and opened.read_text().strip()):
            assert server.poll() is None and time.monotonic() < deadline, "the page was not opened"
            time.sleep(0.2)
        url = opened.read_text().strip()
        assert url == f"http://127.0.0.1:{port}/"
        page = httpx.get(url, timeout=10)
        assert page.status_code == 200 and "/static/app.js" in page.text
    finally:
        server.terminate()
        server.wait(timeout=20)
