"""The ``uniplan`` command, run as a subprocess like a user would."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import numpy as np
import pytest

from planner import Problem, plan
from planner.flat import wrap_angle
from tests.conftest import check_png
from uniplan.loopback import free_port

ROOT = Path(__file__).resolve().parents[2]
UNIPLAN = Path(sys.executable).parent / "uniplan"
QUICK = ["--start", "0,0,0", "--goal", "5,5,0", "--obstacle", "2.5,2.5,1", "--samples", "21"]


def run(*args: str, stdin: str | None = None, module: bool = False) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "uniplan"] if module else [str(UNIPLAN)]
    return subprocess.run(
        [*command, *args], input=stdin, capture_output=True, text=True, cwd=ROOT, timeout=300
    )


@pytest.fixture(scope="module")
def plan_json() -> dict:
    done = run("plan", *QUICK)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_plan_from_flags_is_the_library_plan(plan_json: dict) -> None:
    expected = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0, "theta": 0},
                "goal": {"x": 5, "y": 5, "theta": 0},
                "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1}],
                "samples": 21,
            }
        )
    )
    assert plan_json["status"] == "optimal"
    assert plan_json["cost"]["total"] == pytest.approx(expected.cost, rel=1e-9)
    assert plan_json["final_time"] == pytest.approx(expected.final_time, rel=1e-9)
    assert plan_json["clearance"]["certified_lower_bound"] >= 0
    traj = plan_json["trajectory"]
    assert len(traj["t"]) == 21
    assert (traj["x"][-1], traj["y"][-1]) == pytest.approx((5, 5), abs=1e-9)


@pytest.mark.slow
def test_python_m_uniplan_and_stdin_give_the_same_plan(plan_json: dict) -> None:
    problem = {
        "start": {"x": 0, "y": 0, "theta": 0},
        "goal": {"x": 5, "y": 5, "theta": 0},
        "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1}],
        "samples": 21,
    }
    done = run("plan", stdin=json.dumps(problem), module=True)
    assert done.returncode == 0, done.stderr
    again = json.loads(done.stdout)
    assert again["cost"] == pytest.approx(plan_json["cost"], rel=1e-12)
    # A file, with flags overriding it: the method switches to the cubic.
    done = run("plan", "-", "--method", "cubic", "--final-time", "8", stdin=json.dumps(problem))
    cubic = json.loads(done.stdout)
    assert cubic["method"] == "cubic" and cubic["final_time"] == 8.0


def test_csv_reads_back_as_the_plan_trajectory(tmp_path: Path, plan_json: dict) -> None:
    out = tmp_path / "plan.csv"
    done = run("plan", *QUICK, "--format", "csv", "--output", str(out))
    assert done.returncode == 0, done.stderr
    rows = list(csv.reader(io.StringIO(out.read_text())))
    assert rows[0] == ["t", "x", "y", "theta", "v", "omega"]
    table = np.array(rows[1:], dtype=float)
    traj = plan_json["trajectory"]
    for column, name in enumerate(rows[0]):
        # 17 significant digits: the numbers read back exactly.
        np.testing.assert_array_equal(table[:, column], traj[name])


def test_tum_reads_back_with_the_yaw_as_a_quaternion(plan_json: dict) -> None:
    done = run("plan", *QUICK, "--format", "tum")
    lines = [line for line in done.stdout.splitlines() if not line.startswith("#")]
    table = np.array([line.split(" ") for line in lines], dtype=float)
    assert table.shape == (21, 8)
    traj = plan_json["trajectory"]
    np.testing.assert_array_equal(table[:, 0], traj["t"])
    np.testing.assert_array_equal(table[:, 1], traj["x"])
    np.testing.assert_array_equal(table[:, 2], traj["y"])
    assert np.all(table[:, 3] == 0) and np.all(table[:, 4:6] == 0)
    np.testing.assert_allclose(np.linalg.norm(table[:, 4:], axis=1), 1.0, atol=1e-15)
    yaw = 2 * np.arctan2(table[:, 6], table[:, 7])
    np.testing.assert_allclose(wrap_angle(yaw - np.array(traj["theta"])), 0.0, atol=1e-12)


def test_ros_is_shaped_like_a_trajectory_message(plan_json: dict) -> None:
    done = run("plan", *QUICK, "--format", "ros", "--frame-id", "odom")
    message = json.loads(done.stdout)
    assert message["header"]["frame_id"] == "odom"
    traj = plan_json["trajectory"]
    assert len(message["points"]) == len(traj["t"])
    for k, point in enumerate(message["points"]):
        stamp = point["time_from_start"]
        assert 0 <= stamp["nanosec"] < 1_000_000_000
        assert stamp["sec"] + 1e-9 * stamp["nanosec"] == pytest.approx(traj["t"][k], abs=1e-9)
        assert point["pose"]["position"] == {"x": traj["x"][k], "y": traj["y"][k], "z": 0.0}
        q = point["pose"]["orientation"]
        assert q["x"] == q["y"] == 0.0
        yaw = 2 * math.atan2(q["z"], q["w"])
        assert wrap_angle(yaw - traj["theta"][k]) == pytest.approx(0, abs=1e-12)
        assert point["twist"]["linear"] == {"x": traj["v"][k], "y": 0.0, "z": 0.0}
        assert point["twist"]["angular"] == {"x": 0.0, "y": 0.0, "z": traj["omega"][k]}


@pytest.mark.parametrize(
    ("args", "stdin", "field"),
    [
        (["--start", "0,0,0", "--goal", "5,5,0", "--obstacle", "0,0,1"], None, "start:"),
        (["--start", "0,x,0", "--goal", "5,5,0"], None, "--start: y must be a number"),
        (["--start", "0,0,0", "--goal", "5"], None, "--goal: expected 2 to 4"),
        (["--start", "0,0,0", "--goal", "0,0,0"], None, "goal:"),
        (
            ["--start", "0,0,0", "--goal", "5,5,0", "--obstacle", "2,2,-1"],
            None,
            "obstacles.0.radius",
        ),
        (["--start", "0,0,0", "--goal", "5,5,0", "--method", "cubic"], None, "final_time"),
        (["-"], '{"start": {"x": NaN, "y": 0}, "goal": {"x": 5, "y": 5}}', "start.x"),
        (["-"], '{"start": {"x": 0, "y": 0}, "goal": {"x": 5, "y": 5}, "colour": 1}', "colour"),
        (["-"], "{not json", "problem: - is not JSON"),
        (["/nonexistent/problem.json"], None, "problem: cannot read"),
        (["--start", "0,0,0", "--goal", "1,1,0", "-o", "/nonexistent/p.json"], None, "--output"),
    ],
)
def test_invalid_input_exits_2_naming_the_field(
    args: list[str], stdin: str | None, field: str
) -> None:
    done = run("plan", *args, stdin=stdin)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert field in done.stderr
    assert "Traceback" not in done.stderr
    assert done.stdout == ""


def test_an_unsafe_plan_is_written_and_exits_1() -> None:
    # The cubic cannot hold heading at rest: it says so, and the exit code tells scripts.
    done = run(
        "plan", "--start", "0,0,0", "--goal", "5,5,0", "--method", "cubic", "--final-time", "1"
    )
    assert done.returncode == 1
    assert json.loads(done.stdout)["status"] == "infeasible"
    assert "infeasible" in done.stderr and "start.theta" in done.stderr


def test_rollout_prints_metrics_and_writes_the_run(tmp_path: Path, plan_json: dict) -> None:
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan_json))
    problem_file = tmp_path / "problem.json"
    problem_file.write_text(json.dumps({"obstacles": [{"x": 2.5, "y": 2.5, "radius": 1}]}))
    out = tmp_path / "run.csv"
    done = run(
        "rollout", str(plan_file), "--initial-error", "0.2,0,0", "--gain", "3",
        "--problem", str(problem_file), "--output", str(out), "--format", "csv",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    metrics = json.loads(done.stdout)
    assert metrics["max_position_error"] == pytest.approx(0.2, abs=1e-9)
    assert metrics["final_position_error"] < 1e-4
    assert metrics["min_clearance"] is not None
    rows = list(csv.reader(io.StringIO(out.read_text())))
    assert rows[0] == ["t", "x", "y", "theta", "v", "omega"]
    table = np.array(rows[1:], dtype=float)
    assert table[0, 1] == pytest.approx(0.2) and table[0, 2] == pytest.approx(0.0)
    # Default duration: the plan's T_f plus 5 / gain.
    assert table[-1, 0] == pytest.approx(plan_json["final_time"] + 5 / 3, abs=0.011)
    # The robot ends at the goal.
    assert table[-1, 1:3] == pytest.approx((5.0, 5.0), abs=1e-3)


@pytest.mark.slow
def test_rollout_errors_name_the_field(tmp_path: Path, plan_json: dict) -> None:
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan_json))
    done = run("rollout", str(plan_file), "--gain=-1")
    assert done.returncode == 2 and "controller.gain" in done.stderr
    done = run("rollout", str(plan_file), "--initial-error", "1,2")
    assert done.returncode == 2 and "--initial-error" in done.stderr
    plan_file.write_text(json.dumps({"final_time": 1.0}))
    done = run("rollout", str(plan_file))
    assert done.returncode == 2 and "plan.flat_outputs" in done.stderr


@pytest.mark.service
def test_serve_answers_on_the_given_port_and_opens_the_page(tmp_path: Path) -> None:
    port = free_port()
    opened = tmp_path / "opened.txt"
    # webbrowser runs $BROWSER with the URL for %s: a stand-in that writes it down.
    browser = (
        f"{sys.executable} -c \"import sys; open({str(opened)!r}, 'w').write(sys.argv[1])\" %s"
    )
    env = {**os.environ, "UNIPLAN_WARM_SLOTS": "0", "BROWSER": browser}
    server = subprocess.Popen(
        [str(UNIPLAN), "serve", "--port", str(port), "--workers", "1", "--open"],
        cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/readyz").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        else:
            pytest.fail("uniplan serve never became ready")
        body = {"start": {"x": 0, "y": 0}, "goal": {"x": 2, "y": 1}}
        answer = httpx.post(f"http://127.0.0.1:{port}/v1/plans", json=body, timeout=30)
        assert answer.status_code == 200 and answer.json()["status"] == "optimal"
        while time.monotonic() < deadline and not opened.exists():
            time.sleep(0.1)
        assert opened.read_text() == f"http://127.0.0.1:{port}/"
    finally:
        server.terminate()
        server.wait(timeout=30)


@pytest.mark.slow
def test_bench_generate_is_reproducible(tmp_path: Path) -> None:
    first, second, other = (tmp_path / n for n in ("a.jsonl", "b.jsonl", "c.jsonl"))
    for path, seed in ((first, "3"), (second, "3"), (other, "4")):
        done = run("bench", "generate", "--count", "2", "--seed", seed, "--output", str(path))
        assert done.returncode == 0, done.stderr
    assert first.read_bytes() == second.read_bytes()
    assert first.read_bytes() != other.read_bytes()
    lines = [json.loads(line) for line in first.read_text().splitlines()]
    assert {line["scenario"]["suite"] for line in lines} == {
        "seed", "random-sparse", "random-medium", "random-dense", "narrow", "turnaround",
    }  # fmt: skip
    for line in lines:
        assert line["scenario"]["format"] == 1
        Problem.from_dict({k: v for k, v in line.items() if k != "scenario"})
    done = run("bench", "generate", "--suites", "seed,mars")
    assert done.returncode == 2 and "mars" in done.stderr


@pytest.mark.slow
def test_help_everywhere() -> None:
    for args in (
        [], ["plan"], ["rollout"], ["serve"], ["bench"], ["bench", "generate"],
        ["bench", "run"], ["bench", "summary"], ["demo"],
    ):  # fmt: skip
        done = run(*args, "--help")
        assert done.returncode == 0, args
        assert "usage: uniplan" in done.stdout


@pytest.mark.slow
def test_plot_flags_write_figures(tmp_path: Path, plan_json: dict) -> None:
    picture = tmp_path / "plan.png"
    done = run("plan", *QUICK, "--plot", str(picture))
    assert done.returncode == 0, done.stderr
    check_png(picture, (10.0, 4.8), 150)  # the plan and its profiles
    plan_file = tmp_path / "plan.json"
    plan_file.write_text(json.dumps(plan_json))
    picture = tmp_path / "rollout.png"
    done = run("rollout", str(plan_file), "--initial-error", "0.2,0,0", "--plot", str(picture))
    assert done.returncode == 0, done.stderr
    check_png(picture, (9.0, 4.0), 150)


@pytest.mark.parametrize(
    ("missing", "args", "message"),
    [
        ("uvicorn", ["serve"],
         "serve needs uvicorn, an optional extra: pip install 'uniplan[service]'"),
        ("distributed", ["bench", "run", "--output", "r.jsonl", "--scheduler", "local"],
         "--scheduler needs distributed, an optional extra: pip install 'uniplan[batch]'"),
        ("httpx", ["bench", "run", "--output", "r.jsonl", "--url", "http://127.0.0.1:1"],
         "--url needs httpx, an optional extra: pip install 'uniplan[batch]'"),
        ("matplotlib", ["plan", *QUICK, "--output", "plan.json", "--plot", "plan.png"],
         "uniplan.plot needs matplotlib, an optional extra: pip install 'uniplan[plot]'"),
    ],
)  # fmt: skip
def test_a_missing_extra_is_named_not_a_traceback(
    tmp_path: Path, missing: str, args: list[str], message: str
) -> None:
    code = (
        f"import sys; sys.modules[{missing!r}] = None\n"
        f"from uniplan.cli import main\nsys.exit(main({args!r}))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 2
    assert done.stderr.strip() == f"uniplan: {message}"
    assert not (tmp_path / "r.jsonl").exists()


@pytest.mark.slow
def test_demo_prints_the_exercise_and_draws_it(tmp_path: Path) -> None:
    picture = tmp_path / "demo.png"
    done = run("demo", "--output", str(picture))
    assert done.returncode == 0, done.stderr
    out = done.stdout
    assert "x(t) = 15 t^2 -10 t^3,  y(t) = 15 t^2 -10 t^3" in out
    assert "heading error at the ends: 0.7854 rad" in out
    assert "T_f = 7.7460 s (sqrt(60) = 7.7460), cost 15.4919 (2 sqrt(60) = 15.4919)" in out
    assert out.count("status optimal") == 2
    assert "proven lower bound" in out and "P error max" in out
    check_png(picture, (15.0, 5.8), 150)


@pytest.mark.slow
def test_negative_values_need_no_equals_sign_and_theta_defaults_to_zero() -> None:
    done = run("plan", "--start", "-1,0", "--goal", "-4,2,3", "--obstacle", "-2,1,0.5",
               "--samples", "3")  # fmt: skip
    assert done.returncode == 0, done.stderr
    plan = json.loads(done.stdout)
    traj = plan["trajectory"]
    assert (traj["x"][0], traj["y"][0], traj["theta"][0]) == (-1.0, 0.0, 0.0)
    assert (traj["x"][-1], traj["y"][-1]) == pytest.approx((-4.0, 2.0), abs=1e-9)
    assert traj["theta"][-1] == pytest.approx(3.0, abs=1e-6)
    assert plan["clearance"]["certified_lower_bound"] >= 0


@pytest.mark.slow
def test_limit_and_weight_flags_reach_the_problem(tmp_path: Path) -> None:
    source = tmp_path / "p.json"
    source.write_text(json.dumps({"start": {"x": 0, "y": 0}, "goal": {"x": 4, "y": 1}}))
    done = run("plan", str(source), "--v-max", "0.5", "--omega-max", "1.2", "--omega-weight", "0.3")
    assert done.returncode == 0, done.stderr
    margins = json.loads(done.stdout)["limit_margins"]
    assert {name: m["bound"] for name, m in margins.items()} == {"v_max": 0.5, "omega_max": 1.2}
    expected = plan(
        Problem.from_dict(
            {
                "start": {"x": 0, "y": 0},
                "goal": {"x": 4, "y": 1},
                "limits": {"v_max": 0.5, "omega_max": 1.2},
                "weights": {"omega": 0.3},
            }
        )
    )
    assert json.loads(done.stdout)["cost"]["total"] == pytest.approx(expected.cost, rel=1e-9)


def test_a_problem_given_to_rollout_says_how_to_make_a_plan() -> None:
    done = run("rollout", "examples/problem.json")
    assert done.returncode == 2
    assert "is a Problem, not a Plan" in done.stderr
    assert "uniplan plan examples/problem.json --output plan.json" in done.stderr


def test_a_pretty_printed_suite_is_said_to_need_json_lines(tmp_path: Path) -> None:
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps({"start": {"x": 0, "y": 0}, "goal": {"x": 1, "y": 1}}, indent=2))
    done = run("bench", "run", str(suite), "--output", str(tmp_path / "r.jsonl"))
    assert done.returncode == 2
    assert "JSON Lines" in done.stderr


def test_a_closed_pipe_ends_quietly() -> None:
    """Like ``uniplan plan ... | head -1`` once head has gone: writing to a pipe whose reader
    is closed ends with SIGPIPE's status and nothing on stderr, not a traceback."""
    read_end, write_end = os.pipe()
    os.close(read_end)
    try:
        done = subprocess.run(
            [str(UNIPLAN), "plan", "--start", "0,0", "--goal", "5,5", "--format", "csv"],
            stdout=write_end,
            stderr=subprocess.PIPE,
            cwd=ROOT,
            timeout=300,
        )
    finally:
        os.close(write_end)
    assert done.returncode == 141
    assert done.stderr == b""
