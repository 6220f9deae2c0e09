"""The three layers: the library (planner/) imports neither the service (api/) nor the tools
(uniplan/), nor the packages of their extras; the service does not import the tools."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Packages of the service, client, plot and batch extras: never loaded by the library.
HEAVY = ("fastapi", "uvicorn", "starlette", "httpx", "matplotlib", "dask", "distributed", "tqdm")

LIBRARY_RUN = f"""
import importlib, pkgutil, sys
import planner
for module in pkgutil.walk_packages(planner.__path__, "planner."):
    importlib.import_module(module.name)
from planner import Problem, plan
problem = {{"start": {{"x": 0, "y": 0}}, "goal": {{"x": 3, "y": 1}},
           "obstacles": [{{"x": 1.5, "y": 0.5, "radius": 0.3}}]}}
assert plan(Problem.from_dict(problem)).status == "optimal"
loaded = sorted({{name.partition(".")[0] for name in sys.modules}})
print(" ".join(name for name in loaded if name in {(*HEAVY, "api", "uniplan")!r}))
"""


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, anywhere in it (functions included), by its full name."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def offending(folder: str, forbidden: tuple[str, ...]) -> list[str]:
    """``file: module`` for each import under ``folder`` of a forbidden top-level package."""
    return [
        f"{path.relative_to(ROOT)}: {name}"
        for path in sorted((ROOT / folder).rglob("*.py"))
        for name in sorted(imported_modules(path))
        if name.partition(".")[0] in forbidden
    ]


def test_the_library_loads_no_service_no_tool_and_no_extra():
    done = subprocess.run(
        [sys.executable, "-c", LIBRARY_RUN], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"import planner loaded: {done.stdout.strip()}"


@pytest.mark.parametrize(
    ("folder", "forbidden"),
    [("planner", ("api", "uniplan", *HEAVY)), ("api", ("uniplan",))],
)
def test_no_file_imports_a_layer_above(folder: str, forbidden: tuple[str, ...]):
    assert offending(folder, forbidden) == []
