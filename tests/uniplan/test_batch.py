"""The batch runner: identical records on every backend, resumable, failures recorded."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

import planner
from tests.conftest import check_png
from uniplan.batch import (
    DaskBackend,
    ProcessBackend,
    RecordsFileError,
    RecordsMismatch,
    ServiceBackend,
    Task,
    read_records,
    run_batch,
    run_task,
    summarise,
    summary_table,
    tasks_for,
)
from uniplan.loopback import LoopbackServer, free_port
from uniplan.suites import (
    SuiteFormatError,
    generate,
    parse_suite,
    read_suite,
    write_suite,
)

ROOT = Path(__file__).resolve().parents[2]
UNIPLAN = Path(sys.executable).parent / "uniplan"
INSIDE = {
    "start": {"x": 0, "y": 0},
    "goal": {"x": 4, "y": 0},
    "obstacles": [{"x": 0, "y": 0, "radius": 1}],
}


@pytest.fixture(scope="module")
def small_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Four scenarios of the standard generator, and one whose start is inside a disc."""
    scenarios = generate(["seed", "narrow", "turnaround"], seed=5, count=1)
    scenarios = [s for s in scenarios if s.id in ("seed/001", "narrow/000", "turnaround/000")]
    path = tmp_path_factory.mktemp("suite") / "small.jsonl"
    write_suite(path, scenarios)
    with path.open("a") as handle:
        header = {"format": 1, "suite": "broken", "id": "broken/000"}
        handle.write(json.dumps({"scenario": header, **INSIDE}) + "\n")
    return path


def _by_key(records: list[dict]) -> dict[tuple[str, str], dict]:
    keys = [(r["scenario"], r["method"]) for r in records]
    assert len(keys) == len(set(keys)), "a task was recorded twice"
    return dict(zip(keys, records, strict=True))


@pytest.fixture(scope="module")
def process_records(small_suite: Path, tmp_path_factory: pytest.TempPathFactory) -> list[dict]:
    out = tmp_path_factory.mktemp("process") / "records.jsonl"
    tasks = tasks_for(read_suite(small_suite), ["optimal", "seed"])
    outcome = run_batch(tasks, out, ProcessBackend(2), progress=False)
    assert not outcome.interrupted and outcome.skipped == 0
    records = read_records(out)
    assert len(records) == len(tasks) == 8
    assert outcome.records == records  # what the run hands back is the file's content
    return records


def test_records_hold_what_the_issue_names(process_records: list[dict]) -> None:
    by_key = _by_key(process_records)
    seed = by_key["seed/001", "optimal"]
    # The exam's problem with its disc, planned here in-process for comparison.
    direct = planner.plan(planner.Problem.from_dict(read_problem("seed/001")))
    assert seed["status"] == "optimal" == direct.status
    assert seed["cost"] == pytest.approx(direct.cost, rel=1e-9)
    assert seed["final_time"] == pytest.approx(direct.final_time, rel=1e-9)
    assert seed["certified_clearance"] == pytest.approx(direct.assessment.certified_lower_bound)
    assert seed["iterations"] == direct.solver.iterations
    assert seed["wall_time_ms"] > 0 and seed["worker"].count(":") == 1
    cubic = planner.plan(
        planner.Problem.from_dict(
            {**read_problem("seed/001"), "method": "cubic", "final_time": direct.final_time}
        )
    )
    assert seed["cubic_cost"] == pytest.approx(cubic.cost, rel=1e-12)
    assert by_key["seed/001", "seed"]["status"] == "infeasible"  # no heading at rest


def read_problem(scenario: str) -> dict:
    return next(s.problem for s in generate(["seed"], seed=5) if s.id == scenario)


def test_a_failing_scenario_is_recorded_and_the_batch_goes_on(process_records: list[dict]) -> None:
    by_key = _by_key(process_records)
    broken = by_key["broken/000", "optimal"]
    assert broken["status"] == "invalid"
    assert broken["error"].startswith("start: lies inside obstacle 0")
    assert broken["cost"] is None and broken["flat_outputs"] is None
    others = [r for r in process_records if r["suite"] != "broken" and r["method"] == "optimal"]
    assert {r["status"] for r in others} == {"optimal"}


def test_a_planner_crash_is_recorded_as_an_error(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(problem: object) -> None:
        raise RuntimeError("solver exploded")

    monkeypatch.setattr(planner, "plan", broken)
    record = run_task(
        Task("s", "s/0", "optimal", {"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 0}})
    )
    assert record["status"] == "error"
    assert record["error"] == "RuntimeError: solver exploded"
    assert record["cost"] is None


def _assert_same_results(expected: list[dict], actual: list[dict]) -> None:
    ours, theirs = _by_key(expected), _by_key(actual)
    assert ours.keys() == theirs.keys()
    for key, record in ours.items():
        other = theirs[key]
        assert other["status"] == record["status"], key
        for field in ("cost", "final_time", "cubic_cost"):
            if record[field] is None:
                assert other[field] is None, (key, field)
            else:
                assert other[field] == pytest.approx(record[field], rel=0, abs=1e-6), (key, field)


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_records(
    small_suite: Path, process_records: list[dict], tmp_path: Path
) -> None:
    from distributed import LocalCluster

    out = tmp_path / "dask.jsonl"
    tasks = tasks_for(read_suite(small_suite), ["optimal", "seed"])
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        run_batch(tasks, out, DaskBackend(cluster.scheduler_address), progress=False)
        workers = {w.worker_address for w in cluster.workers.values()}
    records = read_records(out)
    _assert_same_results(process_records, records)
    assert {r["worker"] for r in records} <= workers


@pytest.mark.service
def test_service_gives_the_same_records(
    small_suite: Path, process_records: list[dict], tmp_path: Path
) -> None:
    out = tmp_path / "service.jsonl"
    tasks = tasks_for(read_suite(small_suite), ["optimal", "seed"])
    with LoopbackServer() as server:
        run_batch(tasks, out, ServiceBackend(server.url, jobs=2), progress=False)
    records = read_records(out)
    _assert_same_results(process_records, records)
    assert {r["worker"] for r in records} == {server.url}
    broken = _by_key(records)["broken/000", "optimal"]
    assert broken["status"] == "invalid" and "start" in broken["error"]


@pytest.mark.slow
def test_interrupted_run_resumes_without_duplicates(tmp_path: Path) -> None:
    suite, out = tmp_path / "suite.jsonl", tmp_path / "records.jsonl"
    # Enough plans that the interrupt lands mid-run on a busy machine too.
    count = 48
    write_suite(suite, generate(["random-dense"], seed=1, count=count))
    command = [str(UNIPLAN), "bench", "run", str(suite), "-o", str(out), "--workers", "1",
               "--methods", "optimal", "--no-progress"]  # fmt: skip
    first = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out.exists() and out.read_text().count("\n") >= 2):
        time.sleep(0.02)
    first.send_signal(signal.SIGINT)  # what Ctrl-C sends
    _, stderr = first.communicate(timeout=120)
    assert first.returncode == 130, stderr
    assert "interrupted; rerun to resume" in stderr
    kept = read_records(out)
    assert 2 <= len(kept) < count
    _by_key(kept)

    # A torn write at the end (as if killed mid-line) is dropped, not read or kept.
    with out.open("a") as handle:
        handle.write('{"suite": "random-dense", "scenario": "random-de')
    plots = tmp_path / "plots"
    second = subprocess.run(
        [*command, "--plots", str(plots)], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert second.returncode == 0, second.stderr
    assert f"{count - len(kept)} plans run, {len(kept)} already in" in second.stderr
    records = read_records(out)
    assert len(records) == count
    assert _by_key(records).keys() == {(f"random-dense/{k:03d}", "optimal") for k in range(count)}
    assert [r["scenario"] for r in records[: len(kept)]] == [r["scenario"] for r in kept]
    assert f"| random-dense | optimal | {count} |" in second.stdout
    # Time and cost distributions, and 12 of the plans drawn over their discs (4 x 3).
    check_png(plots / "distributions.png", (7.0, 7.0), 150, min_coloured=0.0005)  # a dot a plan
    check_png(plots / "plans.png", (4 * 2.7, 3 * 2.7 + 0.6), 150)  # + its title line
    # The summary of a records file alone is the table the run printed.
    summary = subprocess.run(
        [str(UNIPLAN), "bench", "summary", str(out)], capture_output=True, text=True, timeout=60
    )
    assert summary.returncode == 0 and summary.stdout == second.stdout


@pytest.mark.slow
def test_bench_run_refuses_bad_flags_naming_them(tmp_path: Path) -> None:
    suite = tmp_path / "suite.jsonl"
    write_suite(suite, generate(["seed"])[:1])
    out = str(tmp_path / "records.jsonl")
    for args, message in (
        (["--methods", "optimal,rrt"], "--methods: 'rrt' is not one of optimal, seed, cubic"),
        (["--scheduler", "local", "--url", "http://127.0.0.1:1"], "--scheduler and --url"),
        (["--suites", "mars"], "--suites: unknown suite 'mars'"),
        (["--workers", "0"], "--workers: must be >= 1, got 0"),
        (["-o", "/nonexistent/records.jsonl"], "--output: cannot write /nonexistent/records.jsonl"),
    ):
        target = [] if args[0] == "--suites" else [str(suite)]
        done = subprocess.run(
            [str(UNIPLAN), "bench", "run", *target, "-o", out, "--no-progress", *args],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert done.returncode == 2, (args, done.stderr)
        assert message in done.stderr
    suite.write_text('{"scenario": {"format": 9, "suite": "s", "id": "s/0"}}\n')
    done = subprocess.run(
        [str(UNIPLAN), "bench", "run", str(suite), "-o", out], capture_output=True, text=True
    )
    assert done.returncode == 2 and "suite.jsonl:1: scenario.format: 9" in done.stderr


@pytest.mark.service
def test_service_deadline_is_recorded_as_timeout(tmp_path: Path) -> None:
    # A walled-off goal with heavy options: every attempt runs to Ipopt's iteration cap, far
    # past the server's 1 s deadline, so the service answers 504 and the record says timeout.
    walled = _walled_problem()
    tasks = [
        *tasks_for(generate(["seed"])[:1], ["optimal"]),
        Task("walled", "walled/000", "optimal", walled),
    ]
    out = tmp_path / "records.jsonl"
    with LoopbackServer(deadline_s="1", workers="1") as server:
        run_batch(tasks, out, ServiceBackend(server.url, jobs=1), progress=False)
    by_key = _by_key(read_records(out))
    assert by_key["seed/000", "optimal"]["status"] == "optimal"
    late = by_key["walled/000", "optimal"]
    assert late["status"] == "timeout" and late["cost"] is None
    assert "1 s" in late["error"]
    assert 900 < late["wall_time_ms"] < 5000


def _walled_problem() -> dict:
    """A walled-off goal with heavy options: every attempt runs to Ipopt's iteration cap."""
    ring = [
        {"x": 5 + 1.6 * np.cos(a), "y": 5 + 1.6 * np.sin(a), "radius": 0.75}
        for a in np.linspace(0, 2 * np.pi, 12, endpoint=False)
    ]
    heavy = {"max_attempts": 20, "degree": 20, "disc_samples": 40, "max_wall_time": 600}
    return {**read_problem("seed/000"), "obstacles": ring, "options": heavy}


@pytest.mark.service
def test_bench_run_timeout_is_the_request_deadline(tmp_path: Path) -> None:
    # The server's default deadline is 1 s; --timeout 3 asks for 3 s in each request
    # (timeout_s), so the slow scene is cut at 3 s, not 1 s, and still recorded as timeout.
    suite, out = tmp_path / "suite.jsonl", tmp_path / "records.jsonl"
    header = {"format": 1, "suite": "walled", "id": "walled/000"}
    suite.write_text(json.dumps({"scenario": header, **_walled_problem()}) + "\n")
    with LoopbackServer(deadline_s="1", workers="1") as server:
        done = subprocess.run(
            [str(UNIPLAN), "bench", "run", str(suite), "-o", str(out), "--url", server.url,
             "--methods", "optimal", "--timeout", "3", "--no-progress"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    assert done.returncode == 0, done.stderr
    (record,) = read_records(out)
    assert record["status"] == "timeout" and record["cost"] is None
    assert record["error"].endswith("no answer within 3 s")
    assert 2900 < record["wall_time_ms"] < 8000
    assert "timeout_s" not in record["problem"]  # a deadline is not part of the problem


@pytest.mark.slow
def test_bench_run_timeout_needs_the_service_and_a_sane_value(tmp_path: Path) -> None:
    suite = tmp_path / "suite.jsonl"
    write_suite(suite, generate(["seed"])[:1])
    out = str(tmp_path / "records.jsonl")
    for args, message in (
        (["--timeout", "5"], "--timeout: only with --url"),
        (["--url", "http://127.0.0.1:1", "--timeout", "0.01"], "--timeout: must be >= 0.1 s"),
        (["--url", "http://127.0.0.1:1", "--timeout", "nan"], "--timeout: must be >= 0.1 s"),
    ):
        done = subprocess.run(
            [str(UNIPLAN), "bench", "run", str(suite), "-o", out, "--no-progress", *args],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert done.returncode == 2, (args, done.stderr)
        assert message in done.stderr, done.stderr
    assert not Path(out).exists()  # refused before anything ran


def test_resume_refuses_another_problem_under_the_same_id(tmp_path: Path) -> None:
    out = tmp_path / "records.jsonl"
    scenarios = generate(["seed"], count=1)[:1]
    tasks = tasks_for(scenarios, ["cubic"])
    changed = [
        Task(t.suite, t.scenario, t.method, {**t.problem, "robot_radius": 0.3}) for t in tasks
    ]
    run_batch(tasks, out, _InProcess(), progress=False)
    with pytest.raises(RecordsMismatch, match="seed/000"):
        run_batch(changed, out, _InProcess(), progress=False)


class _InProcess:
    """A backend that runs tasks in the test's own process (for file-handling tests)."""

    def __init__(self) -> None:
        self.finished_after_stop: list[dict] = []

    def run(self, tasks: list[Task]) -> Iterator[dict]:
        for task in tasks:
            yield run_task(task)


def test_summary_statistics_by_hand() -> None:
    def record(
        suite: str, status: str, ms: float, cost: float | None, cubic: float | None, build=None
    ) -> dict:
        return {
            "suite": suite,
            "scenario": f"{suite}/{ms}",
            "method": "optimal",
            "status": status,
            "wall_time_ms": ms,
            "cost": cost,
            "cubic_cost": cubic,
            "build_ms": build,
        }

    records = [
        record("narrow", "optimal", 10.0, 9.0, 10.0),
        record("narrow", "feasible", 20.0, 8.0, 10.0, build=4.0),
        record("narrow", "infeasible", 30.0, 12.0, 10.0),
        record("narrow", "invalid", 1.0, None, None),
        record("seed", "optimal", 5.0, 14.0, 15.0),
    ]
    rows = {row.suite: row for row in summarise(records)}
    narrow = rows["narrow"]
    assert narrow.count == 4 and narrow.success == 0.5
    assert narrow.median_ms == 20.0  # invalid records never reached the planner
    assert narrow.warm_median_ms == 16.0  # of 10, 20 - 4 and 30
    assert narrow.p95_ms == pytest.approx(np.percentile([10.0, 20.0, 30.0], 95))
    assert narrow.cost_ratio == pytest.approx(0.9)  # median of 0.9, 0.8, 1.2
    assert narrow.statuses == {"optimal": 1, "feasible": 1, "infeasible": 1, "invalid": 1}
    assert rows["all"].count == 5 and rows["all"].success == pytest.approx(3 / 5)
    table = summary_table(summarise(records)).splitlines()
    assert table[0].startswith("| suite | method | scenarios | success | median ms | p95 ms |")
    assert "| median ms without builds |" in table[0]
    assert table[3] == (
        "| narrow | optimal | 4 | 50% | 20.0 | 29.0 | 16.0 | 0.900 | "
        "feasible 1, infeasible 1, invalid 1, optimal 1 |"
    )
    assert [line.split(" | ")[0] for line in table[2:]] == [
        "| seed",
        "| narrow",
        "| all",
    ]  # SUITES order


def test_suite_files_round_trip_and_refuse_unknown_formats(tmp_path: Path) -> None:
    scenarios = generate(seed=7, count=2)
    path = tmp_path / "suite.jsonl"
    write_suite(path, scenarios)
    assert read_suite(path) == scenarios
    assert generate(seed=7, count=2) == scenarios  # reproducible
    # Each suite has its own random stream: generating one alone gives the same scenarios.
    assert generate(["narrow"], seed=7, count=2) == [s for s in scenarios if s.suite == "narrow"]
    line = json.loads(scenarios[0].to_json())
    for bad, message in (  # messages are regular expressions
        ({**line, "scenario": {**line["scenario"], "format": 2}}, "scenario.format: 2"),
        ({k: v for k, v in line.items() if k != "scenario"}, "scenario: field required"),
        ({**line, "scenario": {**line["scenario"], "id": ""}}, "scenario.id"),
    ):
        with pytest.raises(SuiteFormatError, match=message):
            parse_suite(json.dumps(bad), "x.jsonl")
    with pytest.raises(
        SuiteFormatError, match=re.escape("x.jsonl:2: scenario.id: 'seed/000' repeats")
    ):
        parse_suite(scenarios[0].to_json() + "\n" + scenarios[0].to_json(), "x.jsonl")
    with pytest.raises(SuiteFormatError, match=re.escape("x.jsonl:1: not JSON")):
        parse_suite("{oops", "x.jsonl")


def test_generated_scenes_are_what_their_suite_says() -> None:
    scenarios = generate(seed=0, count=8)
    for s in scenarios:
        problem = planner.Problem.from_dict(s.problem)  # every generated problem is valid
        if s.suite.startswith("random-"):
            expected = {"random-sparse": 4, "random-medium": 8, "random-dense": 14}[s.suite]
            assert len(problem.obstacles) == expected
        if s.suite == "narrow":
            # The free gap between inflated discs is 0.5 to 1.2 m wide somewhere near x = 5.
            centres = np.array([[d.x, d.y] for d in problem.obstacles])
            radii = np.array(problem.inflated_radii)
            column = np.abs(centres[:, 0] - 5.0) < 1e-9
            ys, rs = centres[column, 1], radii[column]
            order = np.argsort(ys)
            gap = (ys[order][1] - rs[order][1]) - (ys[order][0] + rs[order][0])
            assert 0.5 - 1e-9 <= gap <= 1.2 + 1e-9
        if s.suite == "turnaround":
            goal, start = problem.goal, problem.start
            if start.v == 0:  # the goal lies behind the start, facing back
                assert goal.x < start.x and goal.theta == pytest.approx(np.pi)
            else:  # moving away from the goal direction by 0.5 to 2.1 rad
                away = abs(start.theta - np.arctan2(goal.y - start.y, goal.x - start.x))
                assert 0.5 - 1e-9 <= away <= 2.1 + 1e-9


@pytest.mark.slow  # about a second: a batch run, torn and resumed
def test_only_a_torn_last_line_is_dropped_and_a_bad_line_elsewhere_is_refused(
    tmp_path: Path,
) -> None:
    out = tmp_path / "records.jsonl"
    run_batch(tasks_for(generate(["seed"])[:3], ["cubic"]), out, _InProcess(), progress=False)
    good = out.read_bytes()
    lines = good.splitlines(keepends=True)
    # A torn last line: dropped on reading, cut from the file only when repairing.
    out.write_bytes(good + b'{"suite": "seed", "scen')
    assert len(read_records(out)) == 3 and out.read_bytes() != good
    assert len(read_records(out, repair=True)) == 3 and out.read_bytes() == good
    # A broken line in the middle (a hand edit, a null) is an error naming it; nothing is cut.
    for bad in (b'{"suite": oops}\n', b"null\n", b'{"suite": "seed"}\n'):
        edited = lines[0] + bad + b"".join(lines[1:])
        out.write_bytes(edited)
        with pytest.raises(RecordsFileError, match=re.escape(f"{out}:2: not a record")):
            read_records(out, repair=True)
        assert out.read_bytes() == edited
    done = subprocess.run(
        [str(UNIPLAN), "bench", "summary", str(out)], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 2 and f"records: {out}:2: not a record" in done.stderr
    done = subprocess.run(
        [str(UNIPLAN), "bench", "summary", str(tmp_path)], capture_output=True, text=True
    )
    assert done.returncode == 2 and "is not a file" in done.stderr


def test_a_method_named_twice_runs_once() -> None:
    tasks = tasks_for(generate(["seed"])[:2], ["cubic", "cubic"])
    assert [t.key for t in tasks] == [("seed/000", "cubic"), ("seed/001", "cubic")]


@pytest.mark.slow
def test_an_unreachable_service_stops_the_batch_and_records_nothing(tmp_path: Path) -> None:
    out = tmp_path / "records.jsonl"
    url = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    done = subprocess.run(
        [str(UNIPLAN), "bench", "run", "--suites", "seed", "-o", str(out), "--url", url,
         "--no-progress"],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert "the batch stopped: ServiceUnavailable" in done.stderr
    assert read_records(out) == []  # a rerun, once the service is up, plans everything


def test_a_suite_file_that_is_not_text_is_refused(tmp_path: Path) -> None:
    suite = tmp_path / "suite.jsonl"
    suite.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(SuiteFormatError, match="not UTF-8"):
        read_suite(suite)


def test_a_whole_last_record_without_its_newline_is_kept_on_resume(tmp_path: Path) -> None:
    # A file ending in a complete record but no newline (a hand edit, another writer):
    # resume must not append the next record onto that line.
    out = tmp_path / "records.jsonl"
    tasks = tasks_for(generate(["seed"])[:3], ["cubic"])
    run_batch(tasks[:2], out, _InProcess(), progress=False)
    out.write_bytes(out.read_bytes().rstrip(b"\n"))
    outcome = run_batch(tasks, out, _InProcess(), progress=False)
    assert outcome.skipped == 2 and len(outcome.written) == 1
    lines = out.read_bytes().splitlines(keepends=True)
    assert len(lines) == 3 and all(line.endswith(b"\n") for line in lines)
    records = read_records(out)
    assert [r["scenario"] for r in records] == ["seed/000", "seed/001", "seed/002"]
    # A second resume finds every task done and loses nothing.
    again = run_batch(tasks, out, _InProcess(), progress=False)
    assert again.skipped == 3 and again.written == [] and len(read_records(out)) == 3


class _Blocking(_InProcess):
    """A backend whose first record waits for ``release``: a runner caught mid-run."""

    def __init__(self) -> None:
        super().__init__()
        self.started, self.release = threading.Event(), threading.Event()

    def run(self, tasks: list[Task]) -> Iterator[dict]:
        self.started.set()
        self.release.wait(timeout=60)
        yield from super().run(tasks)


def test_a_second_runner_on_the_same_output_refuses(tmp_path: Path) -> None:
    suite, out = tmp_path / "suite.jsonl", tmp_path / "records.jsonl"
    write_suite(suite, generate(["seed"])[:3])
    tasks = tasks_for(read_suite(suite), ["cubic"])
    first = _Blocking()
    runner = threading.Thread(
        target=run_batch, args=(tasks, out, first), kwargs={"progress": False}, daemon=True
    )
    runner.start()
    assert first.started.wait(timeout=30)
    try:
        second = subprocess.run(
            [str(UNIPLAN), "bench", "run", str(suite), "-o", str(out), "--methods", "cubic",
             "--workers", "1", "--no-progress"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
    finally:
        first.release.set()
        runner.join(timeout=60)
    assert second.returncode == 2, second.stderr
    assert f"--output: {out} is in use by another runner" in second.stderr
    assert "plans run" not in second.stderr  # it ran nothing
    records = read_records(out)
    assert len(records) == 3  # each task once, by the first runner
    _by_key(records)


def _workers_of(pid: int) -> set[int]:
    """Pids of the process pool workers that ``pid`` spawned (and that are not zombies)."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes()
        except OSError:  # gone meanwhile
            continue
        state, ppid = stat.rsplit(")", 1)[1].split()[:2]
        if int(ppid) == pid and state != "Z" and b"spawn_main" in command:
            found.add(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.slow
def test_workers_die_with_a_killed_runner(tmp_path: Path) -> None:
    # Two long solves (a walled-off goal with heavy options), so the workers are busy when
    # the runner is killed: SIGKILL leaves it no time to stop them itself.
    walled = _walled_problem()
    suite, out = tmp_path / "suite.jsonl", tmp_path / "records.jsonl"
    with suite.open("w") as handle:
        for k in range(2):
            header = {"format": 1, "suite": "walled", "id": f"walled/{k:03d}"}
            handle.write(json.dumps({"scenario": header, **walled}) + "\n")
    runner = subprocess.Popen(
        [str(UNIPLAN), "bench", "run", str(suite), "-o", str(out), "--workers", "2",
         "--methods", "optimal", "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while time.monotonic() < deadline and len(workers) < 2:
            time.sleep(0.1)
            workers = _workers_of(runner.pid)
        assert len(workers) == 2, "the runner started no workers"
        time.sleep(3.0)  # into their solves
        assert all(_alive(pid) for pid in workers)
    finally:
        runner.kill()
        runner.wait(timeout=30)
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.1)
    left = [pid for pid in workers if _alive(pid)]
    for pid in left:  # do not leave them behind for the rest of the suite
        os.kill(pid, signal.SIGKILL)
    assert not left, f"workers {left} outlived their runner"
    assert read_records(out) == []  # nothing finished, nothing recorded
